/* libqcar-participant: your own participant of a qcar run, in C.
 *
 * The library speaks qcar's whole protocol (docs/protocol.md): the DDS
 * configuration (loopback unless told otherwise), the run name and the
 * participant's identity, its statuses, the grants, the input buffering
 * and the checks of untrusted samples, records in batches, pipelining
 * through a declared lead, the lease, errors and END. It is the code
 * qcar's own nodes run, so a participant written on it is served exactly
 * as they are. The caller writes the step.
 *
 *   qcar_participant* p = qcar_participant_create(QCAR_ROLE_CONTROLLER);
 *   qcar_participant_parse_args(p, argc, argv);      // --run NAME, --domain, ... (--help lists them)
 *   qcar_participant_on_state(p, my_step, my_data);  // a state in, a force out
 *   int code = qcar_participant_exit_code(qcar_participant_run(p), p);
 *   qcar_participant_destroy(p);
 *
 * Threads. A handle belongs to the thread that created it: every call but
 * qcar_participant_interrupt() and the callbacks' own calls must come from
 * it, or fails with QCAR_BAD_USE. qcar_participant_run() blocks that thread
 * until the run ends. The callbacks run one at a time, never concurrently,
 * on a thread of the library's (Cyclone DDS's receive thread, or the
 * caller's): keep them short, since the run waits for them, and longer
 * than --grant-timeout fails the run.
 *
 * Errors. Every call returns a qcar_result; qcar_participant_error() says
 * why in words. The library never exits the process and installs no signal
 * handler unless asked (qcar_participant_leave_within,
 * qcar_participant_catch_signals). Every wait it does has a deadline.
 *
 * Full reference and examples: docs/participant-library.md. */
#ifndef QCAR_PARTICIPANT_H
#define QCAR_PARTICIPANT_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(__GNUC__)
#define QCAR_PARTICIPANT_API __attribute__((visibility("default")))
#else
#define QCAR_PARTICIPANT_API
#endif

/* The ABI's major version is the library's SONAME (libqcar-participant.so.1). */
#define QCAR_PARTICIPANT_VERSION_MAJOR 1
#define QCAR_PARTICIPANT_VERSION_MINOR 0

typedef enum qcar_result {
  QCAR_OK = 0,
  QCAR_FAILED = 1,      /* the run failed: a peer lost, a timeout, the orchestrator aborted it */
  QCAR_BAD_INPUT = 2,   /* an option, a key, a value, a sample or a callback's QCAR_BAD_INPUT */
  QCAR_INTERRUPTED = 3, /* qcar_participant_interrupt() or a terminating signal */
  QCAR_BAD_USE = 4,     /* the API called wrongly: NULL, another thread, out of order */
  QCAR_DONE = 5         /* nothing more to do: --help was printed (exit code 0) */
} qcar_result;

/* The roles of the lockstep (docs/protocol.md, "Roles"). */
typedef enum qcar_role { QCAR_ROLE_PLANT = 1, QCAR_ROLE_CONTROLLER = 2, QCAR_ROLE_ACTUATOR = 3 } qcar_role;

/* What a grant asks for: step k and its simulated time. */
typedef struct qcar_grant {
  int64_t step;
  int64_t time_ns;
} qcar_grant;

/* The plant's state as the controller receives it (qcar_sensor). */
typedef struct qcar_state {
  int64_t step;    /* the step it was sampled at; -1: none yet, all zeros (the equilibrium) */
  int64_t time_ns; /* its simulated time */
  double x[4];     /* x1, x2, x1', x2' in m, m, m/s, m/s */
  double road_height;
  double road_vertical_speed;
} qcar_state;

/* A force: the controller's command, or the actuator's applied force. */
typedef struct qcar_force {
  int64_t step; /* the step of the command it is; -1: none yet (0 N) */
  int64_t time_ns;
  double force_n; /* positive pushes the body up and the wheel down */
} qcar_force;

/* The road at one step, measured ahead of the car (the road preview). */
typedef struct qcar_road {
  int64_t step;
  int64_t time_ns;
  double height;         /* m */
  double vertical_speed; /* m/s */
} qcar_road;

typedef struct qcar_participant qcar_participant;
/* The run's configuration: every scenario key, resolved. Valid in the callbacks. */
typedef struct qcar_config qcar_config;

/* "1.0.0": the library's version. */
QCAR_PARTICIPANT_API const char* qcar_participant_version(void);
/* The wire protocol it speaks (docs/protocol.md, "Versions"). It joins
 * only a run whose orchestrator speaks the same one, and refuses another
 * with words (QCAR_FAILED). */
QCAR_PARTICIPANT_API int qcar_participant_wire_protocol(void);

/* Creates a participant of `role`; NULL only when memory runs out. */
QCAR_PARTICIPANT_API qcar_participant* qcar_participant_create(qcar_role role);
/* Ends it: any thread, once qcar_participant_run() has returned (or never ran). */
QCAR_PARTICIPANT_API void qcar_participant_destroy(qcar_participant* p);

/* The options qcar's own nodes take: --run NAME (or QCAR_RUN), --domain,
 * --dds-config, --secure, --lease, --run-id, --config-timeout,
 * --grant-timeout. --help prints them and returns QCAR_DONE; a bad option
 * returns QCAR_BAD_INPUT, its message printed. */
QCAR_PARTICIPANT_API qcar_result qcar_participant_parse_args(qcar_participant* p, int argc, char** argv);
/* The run to join, as --run does. */
QCAR_PARTICIPANT_API qcar_result qcar_participant_set_run(qcar_participant* p, const char* run_name);

/* Called once, when the run's configuration has arrived and before the
 * first step: read the keys here. Returning non-zero ends the run with
 * that result (QCAR_BAD_INPUT: this participant cannot take part in it). */
typedef int (*qcar_prepare_fn)(void* user, const qcar_config* config);
QCAR_PARTICIPANT_API qcar_result qcar_participant_on_prepare(qcar_participant* p, qcar_prepare_fn fn, void* user);

/* The step of a controller: the state its grant names in, a command out.
 * Return 0, or a qcar_result that ends the run (with
 * qcar_participant_set_error() for the words). */
typedef int (*qcar_state_step_fn)(void* user, const qcar_grant* grant, const qcar_state* in, qcar_force* out);
QCAR_PARTICIPANT_API qcar_result qcar_participant_on_state(qcar_participant* p, qcar_state_step_fn fn, void* user);

/* The step of an actuator: the command its grant names in, the applied force out. */
typedef int (*qcar_force_step_fn)(void* user, const qcar_grant* grant, const qcar_force* in, qcar_force* out);
QCAR_PARTICIPANT_API qcar_result qcar_participant_on_force(qcar_participant* p, qcar_force_step_fn fn, void* user);

/* An actuator with a lead: its output at step k depends only on commands
 * through k - lead_steps (a transport delay of d steps has lead d). The
 * library then pipelines it as qcar-actuator is (docs/protocol.md,
 * "Pipelining"): `consume` takes each grant's command in grant order, and
 * `produce` gives step k's output once the commands through k - lead_steps
 * are consumed, possibly before step k's own command. `lead_steps` comes
 * from the configuration, so this is called from the prepare callback. */
typedef int (*qcar_force_consume_fn)(void* user, const qcar_grant* grant, const qcar_force* in);
typedef int (*qcar_force_produce_fn)(void* user, const qcar_grant* grant, qcar_force* out);
QCAR_PARTICIPANT_API qcar_result qcar_participant_pipeline_force(qcar_participant* p, int64_t lead_steps,
                                                                 qcar_force_consume_fn consume,
                                                                 qcar_force_produce_fn produce, void* user);

/* The plant. Its grants alternate: SAMPLE k asks for the state at step k
 * (`sample` fills x and the road; the library stamps step and time), and
 * ADVANCE k applies the force its grant names from step k to k + 1. */
typedef int (*qcar_sample_fn)(void* user, const qcar_grant* grant, qcar_state* out);
typedef int (*qcar_advance_fn)(void* user, const qcar_grant* grant, const qcar_force* in);
QCAR_PARTICIPANT_API qcar_result qcar_participant_on_plant(qcar_participant* p, qcar_sample_fn sample,
                                                           qcar_advance_fn advance, void* user);

/* The road preview, a second port beside the lockstep, used when the run
 * has controller.road = "preview" (docs/protocol.md, "Road preview"). The
 * plant gives the road at a step ahead, each step once and in order; a
 * controller is handed each one, in step order, before the step that needs it. */
typedef int (*qcar_road_ahead_fn)(void* user, int64_t step, qcar_road* out);
QCAR_PARTICIPANT_API qcar_result qcar_participant_on_road_ahead(qcar_participant* p, qcar_road_ahead_fn fn, void* user);
typedef int (*qcar_road_preview_fn)(void* user, const qcar_road* in);
QCAR_PARTICIPANT_API qcar_result qcar_participant_on_road_preview(qcar_participant* p, qcar_road_preview_fn fn,
                                                                  void* user);

/* In a callback: a count the participant reports in its last status
 * (summary.json, participants[].counts); set again, it is replaced. */
QCAR_PARTICIPANT_API qcar_result qcar_participant_set_count(qcar_participant* p, const char* name, int64_t value);

/* In a callback: the words for the error it is about to return. */
QCAR_PARTICIPANT_API void qcar_participant_set_error(qcar_participant* p, const char* message);

/* SIGINT, SIGTERM, SIGHUP and SIGQUIT then end the run (QCAR_INTERRUPTED,
 * exit code 128 + the signal). Off by default. */
QCAR_PARTICIPANT_API qcar_result qcar_participant_catch_signals(qcar_participant* p);
/* A program's choice, not a library's: if leaving DDS at the end of the run
 * has not finished within `seconds` (a vanished network interface blocks
 * Cyclone's teardown for ever), print why and end the process with the
 * run's exit code. Off by default. */
QCAR_PARTICIPANT_API qcar_result qcar_participant_leave_within(qcar_participant* p, double seconds);
/* From any thread (not from a signal handler): ends the run as if `signal`
 * had arrived (QCAR_INTERRUPTED, exit code 128 + signal; 0 counts as SIGINT). */
QCAR_PARTICIPANT_API void qcar_participant_interrupt(qcar_participant* p, int signal);

/* Joins the run, serves it until its END and leaves. Blocks. */
QCAR_PARTICIPANT_API qcar_result qcar_participant_run(qcar_participant* p);
/* Why the last call failed, or how the run ended; never NULL. */
QCAR_PARTICIPANT_API const char* qcar_participant_error(const qcar_participant* p);
/* The process exit code for a result, as qcar's own nodes exit: 0 (QCAR_OK,
 * QCAR_DONE), 1, 2 (bad input or use) or 128 + the signal. */
QCAR_PARTICIPANT_API int qcar_participant_exit_code(qcar_result result, const qcar_participant* p);

/* The configuration's keys, by name ("controller.gain"). A key that does
 * not exist, or has another type, gives QCAR_BAD_INPUT and the words for
 * it in qcar_participant_error(); *out is then untouched. */
QCAR_PARTICIPANT_API qcar_result qcar_config_int(const qcar_config* c, const char* key, int64_t* out);
QCAR_PARTICIPANT_API qcar_result qcar_config_double(const qcar_config* c, const char* key, double* out);
/* The string stays valid until the run ends. */
QCAR_PARTICIPANT_API qcar_result qcar_config_string(const qcar_config* c, const char* key, const char** out);
/* Copies up to `capacity` values; *count is the array's length. */
QCAR_PARTICIPANT_API qcar_result qcar_config_doubles(const qcar_config* c, const char* key, double* out,
                                                     size_t capacity, size_t* count);
/* The content of the data file a key names (road.file = "profile.csv"),
 * as the orchestrator sent it; valid until the run ends. */
QCAR_PARTICIPANT_API qcar_result qcar_config_data_file(const qcar_config* c, const char* key, const char** content,
                                                       size_t* size);
/* The whole resolved scenario as the orchestrator sent it: TOML with every
 * key, and the data files' contents (docs/protocol.md, "Run configuration").
 * Valid until the run ends. */
QCAR_PARTICIPANT_API qcar_result qcar_config_scenario_toml(const qcar_config* c, const char** text, size_t* size);
/* The simulated time of one step, in ns (run.step). */
QCAR_PARTICIPANT_API int64_t qcar_config_step_ns(const qcar_config* c);

#ifdef __cplusplus
}
#endif

#endif /* QCAR_PARTICIPANT_H */
