/* A controller on libqcar-participant (docs/participant-library.md):
 * passive (U = 0) or state feedback (U = K X), by the run's
 * controller.type and controller.gain. It takes qcar-controller's place:
 *   c_controller --run NAME &   then: qcar run SCENARIO --attach --run NAME --out DIR */
#include <qcar/participant.h>
#include <string.h>

typedef struct {
  qcar_participant* p;
  int sfc;
  double k[4];
} law;

static int prepare(void* user, const qcar_config* config) {
  law* l = user;
  const char* type;
  size_t n;
  if (qcar_config_string(config, "controller.type", &type) ||
      qcar_config_doubles(config, "controller.gain", l->k, 4, &n))
    return QCAR_BAD_INPUT; /* the library has the words */
  l->sfc = strcmp(type, "sfc") == 0;
  if (l->sfc || strcmp(type, "passive") == 0) return QCAR_OK;
  qcar_participant_set_error(l->p, "this example implements controller.type passive and sfc");
  return QCAR_BAD_INPUT;
}

/* Before the first state arrives, in->x is all zeros, as qcar-controller sees it. */
static int step(void* user, const qcar_grant* grant, const qcar_state* in, qcar_force* out) {
  const law* l = user;
  const double* x = in->x;
  (void)grant;
  /* Summed in the order qcar's Eigen build uses: bit for bit qcar-controller's. */
  out->force_n = l->sfc ? (l->k[0] * x[0] + l->k[2] * x[2]) + (l->k[1] * x[1] + l->k[3] * x[3]) : 0.0;
  return QCAR_OK;
}

int main(int argc, char** argv) {
  law l = {qcar_participant_create(QCAR_ROLE_CONTROLLER), 0, {0}};
  qcar_result r = qcar_participant_parse_args(l.p, argc, argv);
  if (r == QCAR_OK) {
    qcar_participant_on_prepare(l.p, prepare, &l);
    qcar_participant_on_state(l.p, step, &l);
    r = qcar_participant_run(l.p);
  }
  const int code = qcar_participant_exit_code(r, l.p);
  qcar_participant_destroy(l.p);
  return code;
}
