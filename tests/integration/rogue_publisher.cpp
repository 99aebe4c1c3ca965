// qcar_rogue: a test-only intruder in a run's partition. It learns the run id
// from the run configuration, watches the sensor and force-command topics,
// and answers every legitimate sample with samples a receiver must not use:
//   --mode untrusted  another run's id, a step from the distant past, a step
//                     far ahead, and an exact duplicate (all finite, and
//                     harmful if applied), also as records samples on the
//                     plant's and the controller's records topics, one of
//                     this run and one of another;
//   --mode nan        a force command stamped with the next step, holding NaN;
//   --mode protocol2  an orchestrator of a wire protocol to come: publishes
//                     a run configuration whose writer announces
//                     "qcar.protocol=2", which a participant must refuse;
//   --mode badconfig  a stranger's run (a progress writer announces it) whose
//                     configuration, of wire protocol 1, is not TOML, which
//                     qcar watch must skip, and name;
//   --mode strayerror once it has the run's configuration, an ERROR status
//                     of the run with a role the run does not have (9),
//                     which the orchestrator must ignore and count;
//   --mode earlier    another orchestrator of the run's name, heard late: once
//                     it has the run's configuration, it publishes one of
//                     another run id, first published 1 ms before the run's;
//   --mode tie        the same, first published at the very same nanosecond,
//                     with a run id above any other (so it comes second);
//   --mode vanish     an orchestrator that publishes the run configuration
//                     of --scenario FILE and leaves once a participant has
//                     joined (exit 0; 1 if none did within --seconds),
//                     without having created a grant writer;
//   --mode observe    writes nothing: readers of the sensor and command
//                     topics and a silent applied-force writer, present
//                     before the run, that a count of matches would take
//                     for the plant's consumer and producer.
// It leaves when the run configuration's writer is gone or after --seconds.
// With --secure DIR --identity ROLE it joins with that role's credentials;
// --domain D (default: QCAR_DOMAIN, else 0) as qcar's programs.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <type_traits>

#include "dds/config.hpp"
#include "dds/entities.hpp"
#include "dds/roles.hpp"
#include "qcar.h"

using namespace qcar::dds;

int main(int argc, char** argv) {
  std::string run, mode = "untrusted", secure, identity = "controller", scenario;
  double seconds = 30;
  const char* domain_env = std::getenv("QCAR_DOMAIN");
  int domain = domain_env != nullptr ? std::atoi(domain_env) : 0;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag == "--run") run = argv[i + 1];
    else if (flag == "--mode") mode = argv[i + 1];
    else if (flag == "--seconds") seconds = std::atof(argv[i + 1]);
    else if (flag == "--scenario")
      scenario = argv[i + 1];
    else if (flag == "--secure") secure = argv[i + 1];      // a PKI directory: join with credentials
    else if (flag == "--identity") identity = argv[i + 1];  // ... as this role
    else if (flag == "--domain")
      domain = std::atoi(argv[i + 1]);
  }
  if (run.empty() ||
      (mode != "untrusted" && mode != "nan" && mode != "observe" && mode != "protocol2" && mode != "badconfig" && mode != "strayerror" && mode != "earlier" &&
       mode != "tie" && mode != "vanish") ||
      (mode == "vanish") != !scenario.empty()) {
    std::fprintf(
        stderr,
        "usage: qcar_rogue --run NAME [--mode untrusted|nan|observe|protocol2|badconfig|strayerror|earlier|tie|vanish] [--seconds S] "
        "[--scenario FILE (vanish only)] [--secure DIR --identity ROLE] [--domain D]\n");
    return 2;
  }
  RunPartition p(domain, secured_config(select_config(""), secure, identity), partition_for(run));
  if (mode == "protocol2" || mode == "badconfig") {
    Qos qos = run_config_qos();
    const std::string version = std::string("qcar.protocol=") + (mode == "protocol2" ? "2" : "1");
    dds_qset_userdata(qos.get(), version.data(), version.size());
    const dds_entity_t writer = p.writer(p.topic(&qcar_RunConfig_desc, kRunConfigTopic), qos.get());
    qcar_RunConfig c{};
    c.run_id = 0x2222;
    c.seq_no = 1;
    c.step_ns = 1000000;
    c.last_step = 10;
    // A stranger's orchestrator announces its run as qcar's does: by a progress writer.
    if (mode == "badconfig") p.writer(p.topic(&qcar_RunProgress_desc, kProgressTopic), run_config_qos().get());
    c.scenario_toml = const_cast<char*>(mode == "protocol2" ? "" : "this is [not toml");
    dds_write(writer, &c);
    std::printf("qcar_rogue: published a %s run configuration\n", mode == "protocol2" ? "protocol-2" : "bad");
    std::fflush(stdout);
    const dds_time_t until = dds_time() + static_cast<dds_duration_t>(seconds * 1e9);
    while (dds_time() < until) dds_sleepfor(DDS_MSECS(50));
    return 0;
  }
  if (mode == "vanish") {
    std::ifstream in(scenario);
    std::stringstream text;
    text << in.rdbuf();
    if (!in) {
      std::fprintf(stderr, "qcar_rogue: cannot read %s\n", scenario.c_str());
      return 2;
    }
    const std::string toml = text.str();
    const dds_entity_t writer = p.writer(p.topic(&qcar_RunConfig_desc, kRunConfigTopic), run_config_writer_qos().get());
    qcar_RunConfig c{};
    c.run_id = 0x3333;
    c.seq_no = 1;
    c.send_time_ns = wall_clock_ns();
    c.step_ns = 1000000;
    c.scenario_toml = const_cast<char*>(toml.c_str());
    dds_write(writer, &c);
    std::printf("qcar_rogue: published a run configuration\n");
    std::fflush(stdout);
    // Leaves once a participant has joined (its JOINED status), so that the
    // participant has taken the configuration, however slow its start.
    const dds_entity_t statuses = p.reader(p.topic(&qcar_ParticipantStatus_desc, kStatusTopic), status_qos().get());
    const dds_time_t until = dds_time() + static_cast<dds_duration_t>(seconds * 1e9);
    bool joined = false;
    while (!joined && dds_time() < until) {
      take_all<qcar_ParticipantStatus>(statuses, [&](const qcar_ParticipantStatus& st, const dds_sample_info_t&) {
        joined = joined || (st.run_id == c.run_id && st.state == qcar_STATE_JOINED);
      });
      dds_sleepfor(DDS_MSECS(5));
    }
    std::printf("qcar_rogue: %s, leaving\n", joined ? "a participant joined" : "nobody joined");
    return joined ? 0 : 1;
  }
  if (mode == "strayerror") {
    const dds_entity_t reader = p.reader(p.topic(&qcar_RunConfig_desc, kRunConfigTopic), run_config_qos().get());
    const dds_entity_t writer = p.writer(p.topic(&qcar_ParticipantStatus_desc, kStatusTopic), status_qos().get());
    const dds_time_t until = dds_time() + static_cast<dds_duration_t>(seconds * 1e9);
    int sent = 0;
    while (dds_time() < until) {
      take_all<qcar_RunConfig>(reader, [&](const qcar_RunConfig& c, const dds_sample_info_t&) {
        qcar_ParticipantStatus st{};
        st.run_id = c.run_id;
        st.role = 9;
        st.seq_no = 1;
        st.state = qcar_STATE_ERROR;
        st.pid = 1;
        std::snprintf(st.host, sizeof st.host, "stranger");
        std::snprintf(st.message, sizeof st.message, "a stranger's error");
        dds_write(writer, &st);
        std::printf("qcar_rogue: published an ERROR status of role 9 in run %016llx\n",
                    static_cast<unsigned long long>(c.run_id));
        std::fflush(stdout);
        ++sent;
      });
      dds_sleepfor(DDS_MSECS(10));
    }
    return sent > 0 ? 0 : 1;
  }
  if (mode == "earlier" || mode == "tie") {
    const dds_entity_t topic = p.topic(&qcar_RunConfig_desc, kRunConfigTopic);
    const dds_entity_t reader = p.reader(topic, run_config_qos().get());
    const dds_entity_t writer = p.writer(topic, run_config_writer_qos().get());
    const dds_time_t until = dds_time() + static_cast<dds_duration_t>(seconds * 1e9);
    bool published = false;
    while (dds_time() < until) {
      take_all<qcar_RunConfig>(reader, [&](const qcar_RunConfig& c, const dds_sample_info_t&) {
        if (published) return;
        qcar_RunConfig other = c;
        other.run_id = mode == "tie" ? ~0ULL : c.run_id ^ 0x5a5a;
        other.send_time_ns = mode == "tie" ? c.send_time_ns : c.send_time_ns - 1'000'000;
        dds_write(writer, &other);
        published = true;
        std::printf("qcar_rogue: published run id %016llx, first published %s run %016llx\n",
                    static_cast<unsigned long long>(other.run_id), mode == "tie" ? "with" : "1 ms before",
                    static_cast<unsigned long long>(c.run_id));
        std::fflush(stdout);
      });
      dds_sleepfor(DDS_MSECS(10));
    }
    return published ? 0 : 1;
  }
  const Qos lockstep = lockstep_qos();
  // The writers first: with credentials of another role, access control
  // refuses them (exit 3, with Cyclone's reason).
  dds_entity_t sensor_topic = 0, command_topic = 0, command_out = 0, sensor_out = 0;
  try {
    command_topic = p.topic(&qcar_ForceSample_desc, "qcar_force_command");
    command_out = p.writer(command_topic, lockstep.get());
    sensor_topic = p.topic(&qcar_SensorSample_desc, "qcar_sensor");
    sensor_out = p.writer(sensor_topic, lockstep.get());
  } catch (const DdsError& e) {
    std::printf("qcar_rogue: cannot write: %s\n", e.what());
    return 3;
  }
  const dds_entity_t config = p.reader(p.topic(&qcar_RunConfig_desc, kRunConfigTopic), run_config_qos().get());
  if (mode == "observe") {
    p.writer(p.topic(&qcar_ForceSample_desc, "qcar_applied_force"), lockstep.get());
    const dds_entity_t sensors = p.reader(sensor_topic, lockstep.get());
    p.reader(command_topic, lockstep.get());
    std::printf("qcar_rogue: observing\n");
    std::fflush(stdout);
    // Reads nothing on purpose until the end (its history holds what comes).
    const dds_time_t until = dds_time() + static_cast<dds_duration_t>(seconds * 1e9);
    while (dds_time() < until) dds_sleepfor(DDS_MSECS(50));
    long long seen = 0;
    take_all<qcar_SensorSample>(sensors, [&](const qcar_SensorSample&, const dds_sample_info_t&) { ++seen; });
    std::printf("qcar_rogue: observed %lld sensor samples\n", seen);
    return 0;
  }
  const dds_entity_t sensor_in = p.reader(sensor_topic, lockstep.get());
  const dds_entity_t command_in = p.reader(command_topic, lockstep.get());
  // The orchestrator records qcar's participants from their records topics
  // (docs/protocol.md, "Records in batches"): the same variants go there.
  const dds_entity_t sensor_records =
      p.writer(p.topic(&qcar_SensorRecords_desc, role_info(qcar_ROLE_PLANT).records_topic), lockstep.get());
  const dds_entity_t command_records =
      p.writer(p.topic(&qcar_ForceRecords_desc, role_info(qcar_ROLE_CONTROLLER).records_topic), lockstep.get());
  Waiter waiter(p);
  const dds_entity_t sensor_records_in =
      p.reader(p.topic(&qcar_SensorRecords_desc, role_info(qcar_ROLE_PLANT).records_topic), lockstep.get());
  for (dds_entity_t r : {config, sensor_in, command_in, sensor_records_in}) waiter.attach_data(r);

  // Our own samples come back to our readers: answer only the run's.
  dds_instance_handle_t own_sensor = 0, own_command = 0;
  dds_get_instance_handle(sensor_out, &own_sensor);
  dds_get_instance_handle(command_out, &own_command);
  dds_instance_handle_t own_sensor_records = 0;
  dds_get_instance_handle(sensor_records, &own_sensor_records);
  uint64_t run_id = 0;
  bool config_seen = false;
  long long sent = 0;
  const dds_time_t end = dds_time() + static_cast<dds_duration_t>(seconds * 1e9);
  // Variants of a legitimate sample that a receiver must drop.
  const auto answer = [&](auto sample, dds_entity_t writer, dds_entity_t records_writer) {
    if (mode == "nan") {
      if constexpr (std::is_same_v<decltype(sample), qcar_ForceSample>) {
        sample.sample_step += 1;
        sample.force_n = std::nan("");
        dds_write(writer, &sample);
        ++sent;
      }
      return;
    }
    decltype(sample) variants[4] = {sample, sample, sample, sample};  // [0]: a duplicate
    variants[1].run_id = run_id + 1;  // another run
    variants[1].sample_step = sample.sample_step + 1;
    variants[2].sample_step = -1000000;  // the distant past
    variants[3].sample_step = sample.sample_step + 1000;  // far ahead
    for (const auto& v : variants) dds_write(writer, &v);
    using Records = std::conditional_t<std::is_same_v<decltype(sample), qcar_ForceSample>, qcar_ForceRecords,
                                       qcar_SensorRecords>;
    Records records{};
    records.run_id = run_id;
    records.samples._maximum = records.samples._length = 4;
    records.samples._buffer = variants;
    dds_write(records_writer, &records);
    records.run_id = run_id + 1;  // all of another run
    dds_write(records_writer, &records);
    sent += 6;
  };
  while (dds_time() < end) {
    waiter.wait(DDS_MSECS(100));
    take_all<qcar_RunConfig>(config, [&](const qcar_RunConfig& c, const dds_sample_info_t&) {
      run_id = c.run_id;
      config_seen = true;
    });
    if (!config_seen) continue;
    dds_subscription_matched_status_t m;
    dds_get_subscription_matched_status(config, &m);
    if (m.current_count == 0) break;  // the orchestrator left: the run is over
    const auto on_sensor = [&](const qcar_SensorSample& s) {
      answer(s, sensor_out, sensor_records);
      // Commands of that step too, for the actuator: the controller's own
      // reach this reader only while it sends per-step samples, which it
      // does not once it has chosen blocks before this reader matched (a
      // late discovery under load: the actuator then saw no intruder).
      if (mode != "untrusted") return;
      qcar_ForceSample command{};
      command.run_id = s.run_id;
      command.sample_step = s.sample_step;
      command.sim_time_ns = s.sim_time_ns;
      command.seq_no = s.seq_no;
      command.send_time_ns = s.send_time_ns;
      command.input_step = s.sample_step;
      answer(command, command_out, command_records);
    };
    take_all<qcar_SensorSample>(sensor_in, [&](const qcar_SensorSample& s, const dds_sample_info_t& info) {
      if (s.run_id == run_id && info.publication_handle != own_sensor) on_sensor(s);
    });
    // The plant's blocks as well: a producer that chose blocks before our
    // sensor reader matched sends no per-step samples to it.
    take_all<qcar_SensorRecords>(sensor_records_in, [&](const qcar_SensorRecords& r, const dds_sample_info_t& info) {
      if (r.run_id != run_id || info.publication_handle == own_sensor_records) return;
      for (uint32_t i = 0; i < r.samples._length; ++i) on_sensor(r.samples._buffer[i]);
    });
    take_all<qcar_ForceSample>(command_in, [&](const qcar_ForceSample& s, const dds_sample_info_t& info) {
      if (s.run_id == run_id && info.publication_handle != own_command) answer(s, command_out, command_records);
    });
  }
  std::printf("qcar_rogue: sent %lld samples\n", sent);
  return 0;
}
