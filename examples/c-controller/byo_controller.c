/* A bring-your-own controller for qcar in plain C on the Cyclone DDS C API,
 * from docs/protocol.md and the IDL alone: the template to copy for a lab's
 * own control law. It implements passive (U = 0) and state feedback
 * (U = K X, K from the run configuration) and takes qcar-controller's place:
 *   byo_controller --run NAME &   then: qcar run SCENARIO --attach --run NAME --out DIR
 * DDS stays on loopback unless QCAR_DDS_CONFIG names another configuration. */
#include <dds/dds.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "qcar.h"

#define BUFFERED 1024 /* sensor samples kept, by step modulo */
#define MAX_GRANTS 4096
static const char* kLoopback =
    "<General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces><AllowMulticast>false</AllowMulticast>"
    "</General><Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>100"
    "</MaxAutoParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers><LeaseDuration>1s</LeaseDuration>"
    "</Discovery>";

static dds_entity_t status_wr, command_wr;
static qcar_ParticipantStatus status;

static void fail(const char* what) {
  fprintf(stderr, "byo_controller: error: %s\n", what);
  if (status_wr > 0) { /* tell the orchestrator, then leave */
    status.state = qcar_STATE_ERROR;
    snprintf(status.message, sizeof status.message, "%s", what);
    status.seq_no++;
    status.send_time_ns = dds_time();
    dds_write(status_wr, &status);
    dds_wait_for_acks(status_wr, DDS_SECS(1));
  }
  exit(2);
}

static void report(int32_t state) {
  status.state = state;
  status.seq_no++;
  status.send_time_ns = dds_time();
  if (dds_write(status_wr, &status) < 0) fail("cannot write the status");
}

static dds_qos_t* qos(dds_history_kind_t history, int32_t depth, int transient) {
  dds_qos_t* q = dds_create_qos();
  dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
  dds_qset_history(q, history, depth);
  dds_qset_durability(q, transient ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  if (transient) dds_qset_durability_service(q, 0, DDS_HISTORY_KEEP_LAST, transient, -1, -1, -1);
  dds_qset_data_representation(q, 1, &xcdr1);
  return q;
}

/* The [controller] section's `key = value` line of the resolved scenario. */
static const char* controller_key(const char* toml, const char* key) {
  const char* section = strstr(toml, "\n[controller]\n");
  char pattern[64];
  snprintf(pattern, sizeof pattern, "\n%s = ", key);
  const char* at = section ? strstr(section, pattern) : NULL;
  return at ? at + strlen(pattern) : NULL;
}

int main(int argc, char** argv) {
  char partition[160] = "qcar.qcar";
  if (argc == 3 && strcmp(argv[1], "--run") == 0) {
    /* A partition name: '*' or '?' would be wildcards that join other runs (docs/protocol.md, "Run names"). */
    const size_t n = strlen(argv[2]);
    if (n == 0 || n > 64 || strspn(argv[2], "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789._-") != n) {
      fprintf(stderr, "byo_controller: error: --run '%s': the run name must be 1 to 64 letters, digits, '.', '_' or '-'\n",
              argv[2]);
      return 2;
    }
    snprintf(partition, sizeof partition, "qcar.%s", argv[2]);
  } else if (argc != 1) { fprintf(stderr, "usage: byo_controller [--run NAME]\n"); return 2; }
  const char* config = getenv("QCAR_DDS_CONFIG");
  char uri[1024];
  snprintf(uri, sizeof uri, "%s%s", config ? "file://" : "", config ? config : kLoopback);
  if (dds_create_domain(0, uri) < 0) fail("the DDS configuration was refused");
  const dds_entity_t pp = dds_create_participant(0, NULL, NULL);
  dds_qos_t* part = dds_create_qos();
  const char* names[1] = {partition};
  dds_qset_partition(part, 1, names);
  const dds_entity_t pub = dds_create_publisher(pp, part, NULL), sub = dds_create_subscriber(pp, part, NULL);
  dds_qos_t *lockstep = qos(DDS_HISTORY_KEEP_ALL, 0, 0), *config_qos = qos(DDS_HISTORY_KEEP_LAST, 1, 1),
            *status_qos = qos(DDS_HISTORY_KEEP_ALL, 0, 16);
  const dds_entity_t config_rd = dds_create_reader(
      sub, dds_create_topic(pp, &qcar_RunConfig_desc, "qcar_run_config", NULL, NULL), config_qos, NULL);
  const dds_entity_t grant_rd = dds_create_reader(
      sub, dds_create_topic(pp, &qcar_StepGrant_desc, "qcar_grant_controller", NULL, NULL), lockstep, NULL);
  const dds_entity_t sensor_rd = dds_create_reader(
      sub, dds_create_topic(pp, &qcar_SensorSample_desc, "qcar_sensor", NULL, NULL), lockstep, NULL);
  command_wr = dds_create_writer(
      pub, dds_create_topic(pp, &qcar_ForceSample_desc, "qcar_force_command", NULL, NULL), lockstep, NULL);
  status_wr = dds_create_writer(
      pub, dds_create_topic(pp, &qcar_ParticipantStatus_desc, "qcar_status", NULL, NULL), status_qos, NULL);
  if (config_rd < 0 || grant_rd < 0 || sensor_rd < 0 || command_wr < 0 || status_wr < 0) fail("cannot create DDS entities");
  dds_delete_qos(part), dds_delete_qos(lockstep), dds_delete_qos(config_qos), dds_delete_qos(status_qos);
  status.role = qcar_ROLE_CONTROLLER;
  status.at_step = -1;
  status.pid = getpid();
  dds_guid_t guid; /* the orchestrator takes our commands only from this participant */
  if (dds_get_guid(pp, &guid) == DDS_RETCODE_OK) memcpy(status.guid, guid.v, sizeof status.guid);
  snprintf(status.host, sizeof status.host, "byo");

  /* 1. The run configuration: the run id and the gain. */
  double gain[4] = {0, 0, 0, 0};
  void* sample = NULL;
  dds_sample_info_t info;
  for (int tries = 0;; ++tries) {
    if (tries == 300) fail("no run configuration within 30 s");
    if (dds_take(config_rd, &sample, &info, 1, 1) > 0 && info.valid_data) break;
    dds_sleepfor(DDS_MSECS(100));
  }
  const qcar_RunConfig* run = sample;
  status.run_id = run->run_id;
  const char* type = controller_key(run->scenario_toml, "type");
  const char* k = controller_key(run->scenario_toml, "gain");
  if (!type || !k || sscanf(k, "[%lf, %lf, %lf, %lf]", &gain[0], &gain[1], &gain[2], &gain[3]) != 4)
    fail("the run configuration has no controller.type or controller.gain");
  const int sfc = strncmp(type, "\"sfc\"", 5) == 0;
  if (!sfc && strncmp(type, "\"passive\"", 9) != 0) fail("this example implements controller.type passive and sfc");
  dds_return_loan(config_rd, &sample, 1);
  report(qcar_STATE_JOINED);

  /* 2. READY once the actuator and the orchestrator read our commands and we know the plant's writer. */
  dds_publication_matched_status_t matched, status_matched;
  dds_subscription_matched_status_t sensor_matched;
  for (int tries = 0;; ++tries) {
    dds_get_publication_matched_status(command_wr, &matched);
    dds_get_publication_matched_status(status_wr, &status_matched);
    dds_get_subscription_matched_status(sensor_rd, &sensor_matched);
    if (matched.current_count >= 2 && status_matched.current_count >= 1 && sensor_matched.current_count >= 1) break;
    if (tries == 3000) fail("the actuator and the orchestrator did not match within 30 s");
    dds_sleepfor(DDS_MSECS(10));
  }
  report(qcar_STATE_READY);

  /* 3. Act on each grant, in order, once the sensor sample it names is here. */
  static qcar_SensorSample sensors[BUFFERED];
  static qcar_StepGrant grants[MAX_GRANTS];
  for (int i = 0; i < BUFFERED; ++i) sensors[i].sample_step = -1;
  size_t head = 0, tail = 0;
  const dds_entity_t ws = dds_create_waitset(pp);
  dds_waitset_attach(ws, dds_create_readcondition(grant_rd, DDS_ANY_STATE), 0);
  dds_waitset_attach(ws, dds_create_readcondition(sensor_rd, DDS_ANY_STATE), 0);
  uint64_t seq = 0;
  dds_time_t last_grant = dds_time(), next_ready = dds_time() + DDS_MSECS(500);
  for (;;) {
    dds_waitset_wait(ws, NULL, 0, DDS_MSECS(100));
    while (dds_take(grant_rd, &sample, &info, 1, 1) > 0) {
      const qcar_StepGrant* g = sample;
      if (info.valid_data && g->run_id == status.run_id && g->role == qcar_ROLE_CONTROLLER) {
        if (tail - head == MAX_GRANTS) fail("too many grants queued");
        grants[tail++ % MAX_GRANTS] = *g;
      }
      dds_return_loan(grant_rd, &sample, 1);
    }
    while (dds_take(sensor_rd, &sample, &info, 1, 1) > 0) {
      const qcar_SensorSample* s = sample;
      if (info.valid_data && s->run_id == status.run_id && s->sample_step >= 0) sensors[s->sample_step % BUFFERED] = *s;
      dds_return_loan(sensor_rd, &sample, 1);
    }
    while (head < tail) {
      const qcar_StepGrant g = grants[head % MAX_GRANTS];
      if (g.action == qcar_ACTION_END) {
        report(qcar_STATE_EXITING);
        dds_wait_for_acks(command_wr, DDS_SECS(1));
        dds_wait_for_acks(status_wr, DDS_SECS(1));
        dds_delete(DDS_CYCLONEDDS_HANDLE);
        return 0;
      }
      if (g.action != qcar_ACTION_CONTROLLER_COMMAND) fail("a grant with an action a controller does not perform");
      const qcar_SensorSample* in = g.input_step >= 0 ? &sensors[g.input_step % BUFFERED] : NULL;
      if (in && in->sample_step != g.input_step) break; /* not here yet */
      /* Before its first sample a controller sees the state 0, as qcar-controller does (K * 0 is -0 for a negative gain). */
      static const double no_state[4] = {0, 0, 0, 0};
      const double* x = in ? in->state : no_state;
      /* Summed in the order qcar's Eigen build uses, so the run is bit for bit qcar-controller's. */
      const double u = sfc ? (gain[0] * x[0] + gain[2] * x[2]) + (gain[1] * x[1] + gain[3] * x[3]) : 0.0;
      qcar_ForceSample out = {status.run_id, g.grant_step, g.sim_time_ns, ++seq, dds_time(), u, g.input_step,
                              in ? dds_time() - in->send_time_ns : -1};
#ifdef QCAR_TEST_MISREPORT_INPUT_STEP /* tests/: a copy that reports the step before, which qcar run must refuse */
      if (out.input_step > 0) out.input_step -= 1;
#endif
      if (dds_write(command_wr, &out) < 0) fail("cannot write the command");
      status.at_step = g.grant_step;
      last_grant = dds_time();
      next_ready = DDS_NEVER; /* the orchestrator has seen us */
      ++head;
    }
    if (dds_time() > next_ready) {
      report(qcar_STATE_READY); /* repeated until the first grant */
      next_ready = dds_time() + DDS_MSECS(500);
    }
    dds_subscription_matched_status_t orchestrator;
    dds_get_subscription_matched_status(grant_rd, &orchestrator);
    if (orchestrator.current_count == 0 && status.at_step >= 0) fail("the orchestrator disappeared");
    if (dds_time() - last_grant > DDS_SECS(120)) fail("no step grant for 120 s");
  }
}
