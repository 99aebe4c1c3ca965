/* libqcar-participant used wrongly, one way per mode; tests/integration/participant_library.sh
 * checks what each ends with:
 *   participant_misuse MODE [participant options]
 * MODE: wrong-type, unknown-key (prepare reads a key badly), step-error (the
 * step fails at step 10), slow (the step sleeps 3 s at step 5), second-thread
 * (a call from another thread), interrupt (qcar_participant_interrupt while
 * waiting for a run), data-file (a passive controller that reports the
 * road.file the run configuration carries), stale-words (prepare reads an
 * optional key that is not there and goes on; the step fails at step 10
 * without words of its own), null-key (prepare reads a NULL key), destroy-in-step (the step destroys
 * the handle at step 3, which must be refused; the run goes on), slow-prepare (prepare sleeps 6 s). */
#include <pthread.h>
#include <qcar/participant.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

static const char* mode;
static qcar_participant* p;

static int prepare(void* user, const qcar_config* config) {
  double gain;
  int64_t n;
  (void)user;
  if (strcmp(mode, "wrong-type") == 0 && qcar_config_double(config, "controller.gain", &gain) != QCAR_OK) {
    fprintf(stderr, "participant_misuse: %s\n", qcar_participant_error(p));
    return QCAR_BAD_INPUT;
  }
  if (strcmp(mode, "unknown-key") == 0) return qcar_config_int(config, "controller.no_such_key", &n);
  if (strcmp(mode, "slow-prepare") == 0) sleep(6);
  if (strcmp(mode, "null-key") == 0) {
    const qcar_result r = qcar_config_int(config, NULL, &n);
    char words[300];
    snprintf(words, sizeof words, "null-key: result %d: %s", (int)r, qcar_participant_error(p));
    qcar_participant_set_error(p, words);
    return QCAR_BAD_INPUT;
  }
  if (strcmp(mode, "stale-words") == 0 && qcar_config_int(config, "controller.optional_key", &n) != QCAR_OK)
    n = 0; /* an optional key: its default */
  if (strcmp(mode, "data-file") == 0) {
    const char* content;
    size_t size;
    if (qcar_config_data_file(config, "road.file", &content, &size) != QCAR_OK) return QCAR_BAD_INPUT;
    fprintf(stderr, "participant_misuse: road.file: %zu bytes, first line '%.*s'\n", size, (int)strcspn(content, "\n"),
            content);
  }
  return QCAR_OK;
}

static int step(void* user, const qcar_grant* grant, const qcar_state* in, qcar_force* out) {
  (void)user, (void)in;
  out->force_n = 0.0;
  if (strcmp(mode, "slow") == 0 && grant->step == 5) sleep(3);
  if (strcmp(mode, "step-error") == 0 && grant->step == 10) {
    qcar_participant_set_error(p, "the test's controller failed at step 10");
    return QCAR_FAILED;
  }
  if (strcmp(mode, "stale-words") == 0 && grant->step == 10) return QCAR_FAILED;
  if (strcmp(mode, "destroy-in-step") == 0 && grant->step == 3) qcar_participant_destroy(p);
  return QCAR_OK;
}

static void* from_another_thread(void* arg) {
  *(qcar_result*)arg = qcar_participant_set_run(p, "elsewhere");
  fprintf(stderr, "participant_misuse: from another thread: %s\n", qcar_participant_error(p));
  return NULL;
}

static void* interrupt_soon(void* arg) {
  (void)arg;
  usleep(300000);
  qcar_participant_interrupt(p, 15);
  return NULL;
}

int main(int argc, char** argv) {
  if (argc < 2) return 2;
  mode = argv[1];
  p = qcar_participant_create(QCAR_ROLE_CONTROLLER);
  argv[1] = argv[0];
  qcar_result r = qcar_participant_parse_args(p, argc - 1, argv + 1);
  if (r != QCAR_OK) return qcar_participant_exit_code(r, p);
  pthread_t thread;
  if (strcmp(mode, "second-thread") == 0) {
    qcar_result other = QCAR_OK;
    pthread_create(&thread, NULL, from_another_thread, &other);
    pthread_join(thread, NULL);
    qcar_participant_destroy(p);
    return other == QCAR_BAD_USE ? 0 : 1;
  }
  if (strcmp(mode, "interrupt") == 0) pthread_create(&thread, NULL, interrupt_soon, NULL);
  qcar_participant_on_prepare(p, prepare, NULL);
  qcar_participant_on_state(p, step, NULL);
  r = qcar_participant_run(p);
  if (strcmp(mode, "interrupt") == 0) pthread_join(thread, NULL);
  fprintf(stderr, "participant_misuse: run: result %d: %s\n", (int)r, qcar_participant_error(p));
  const int code = qcar_participant_exit_code(r, p);
  qcar_participant_destroy(p);
  return code;
}
