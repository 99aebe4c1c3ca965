/* An actuator on libqcar-participant (docs/participant-library.md): the
 * transport delay as the exact shift u_k = U_{k-d} (d = actuator.delay in
 * steps, U_j = 0 for j < 0), what qcar-actuator computes at Courant number
 * 1 without lag or limit. Its output at step k needs only the commands
 * through k - d, so it declares that lead and is pipelined as qcar-actuator is.
 *   c_actuator --run NAME &   then: qcar run SCENARIO --attach --run NAME --out DIR */
#include <qcar/participant.h>
#include <stdlib.h>

typedef struct {
  qcar_participant* p;
  int64_t d;        /* the delay in steps */
  double* commands; /* U_j at j modulo d + 1: what is still in the line */
} line;

static int consume(void* user, const qcar_grant* grant, const qcar_force* in) {
  line* l = user;
  l->commands[grant->step % (l->d + 1)] = in->force_n;
  return QCAR_OK;
}

static int produce(void* user, const qcar_grant* grant, qcar_force* out) {
  line* l = user;
  const int64_t j = grant->step - l->d; /* consumed already: the library waits for it */
  out->force_n = j < 0 ? 0.0 : l->commands[j % (l->d + 1)];
  return QCAR_OK;
}

static int prepare(void* user, const qcar_config* config) {
  line* l = user;
  double delay, courant, lag, limit;
  int64_t cells;
  if (qcar_config_double(config, "actuator.delay", &delay) ||
      qcar_config_double(config, "actuator.courant", &courant) || qcar_config_double(config, "actuator.lag", &lag) ||
      qcar_config_double(config, "actuator.limit", &limit) || qcar_config_int(config, "actuator.cells", &cells))
    return QCAR_BAD_INPUT;
  if (courant != 1 || lag != 0 || limit != 0 || cells != 0) {
    qcar_participant_set_error(l->p,
                               "this example is the exact shift: actuator.courant = 1, cells = 0, lag = 0, limit = 0");
    return QCAR_BAD_INPUT;
  }
  l->d = (int64_t)(delay * 1e9 + 0.5) / qcar_config_step_ns(config); /* whole steps, as qcar checks */
  l->commands = calloc((size_t)l->d + 1, sizeof(double));
  if (l->commands == NULL) return QCAR_FAILED;
  return qcar_participant_pipeline_force(l->p, l->d, consume, produce, l);
}

int main(int argc, char** argv) {
  line l = {qcar_participant_create(QCAR_ROLE_ACTUATOR), 0, NULL};
  qcar_result r = qcar_participant_parse_args(l.p, argc, argv);
  if (r == QCAR_OK) {
    qcar_participant_on_prepare(l.p, prepare, &l);
    r = qcar_participant_run(l.p);
  }
  const int code = qcar_participant_exit_code(r, l.p);
  qcar_participant_destroy(l.p);
  free(l.commands);
  return code;
}
