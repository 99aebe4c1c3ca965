// A Fast DDS observer of a qcar run: it reads the plant's sensor samples
// during the run and writes them to a CSV file, one row per sample with the
// state and the road at full precision, for comparison with the run's
// timeseries.csv (tests/integration/fastdds_interop.sh).
//   fastdds_observer --run NAME --out FILE [--timeout SECONDS]
// It subscribes to qcar_sensor at once: the participants match their peers
// by identity, so an observer present before the run neither counts nor
// stalls it (docs/protocol.md, "Identity"). It says how many participants'
// status writers it sees, and when it has matched the plant's sensor
// writer, which the plant creates once it has the run configuration: a run
// that starts after that line reaches it from its first sample. Seeing the
// participants is not enough (the run can start while the new writer is
// still being discovered: once it missed steps 0..4421), and a reader that
// joins mid-run misses what came before (docs/interop-fastdds.md).
// A step missing between the first and the last seen (the reader dropped
// it) is an error; Fast DDS's own lost and rejected counts are printed.
// Exit codes: 0 samples received, none missing; 1 none, a gap, or the run
// failed; 2 bad input.
#include <cstdio>
#include <cstdlib>
#include <memory>

#include "qcar_fastdds.hpp"

namespace {

using namespace qcar_fastdds;
using std::chrono::milliseconds;

struct Observation {
  std::int64_t received = 0, first_step = -1, last_step = -1;
  std::int64_t missed = 0;  // steps absent between the first and the last seen
  std::int64_t first_missed = -1;
  std::int64_t lost = 0, rejected = 0;  // as Fast DDS's reader counts them (lost: also before it matched)
  bool complete = false;  // saw the run's last step
};

Observation observe(Participant& participant, std::FILE* out, double timeout_s) {
  fdds::DataReader* config_reader =
      participant.reader(participant.topic<RunConfig>("qcar_run_config", 1 << 20), config_reader_qos());
  fdds::DataReader* status_reader =
      participant.reader(participant.topic<ParticipantStatus>("qcar_status", 1024), status_reader_qos());
  fdds::DataReader* sensor_reader =
      participant.reader(participant.topic<SensorSample>("qcar_sensor", 256), lockstep_reader_qos());
  DataWaiter waiter;
  waiter.attach(config_reader);
  waiter.attach(status_reader);
  waiter.attach(sensor_reader);
  const std::int64_t deadline = wall_clock_ns() + static_cast<std::int64_t>(timeout_s * 1e9);

  RunConfig config;
  Observation seen;
  bool plant_done = false;
  int status_writers = 0;
  bool matched_sensor_writer = false;
  std::int64_t quiet_since = 0;
  std::fprintf(out, "step,wheel_disp,body_disp,wheel_vel,body_vel,road_disp,road_vel\n");
  for (;;) {
    if (wall_clock_ns() > deadline) return seen;
    waiter.wait(milliseconds(100));
    // Said for a test or a user to start the run once the participants are
    // known: a reader that joins mid-run may miss samples written while it joins.
    fdds::SubscriptionMatchedStatus writers;
    status_reader->get_subscription_matched_status(writers);
    if (writers.current_count > status_writers) {
      status_writers = writers.current_count;
      std::printf("fastdds_observer: sees the status writers of %d participant(s)\n", status_writers);
      std::fflush(stdout);
    }
    // The plant creates its sensor writer once it has the run configuration.
    // A sample written before this reader has matched that writer is not
    // delivered to it, so a run observed whole starts after this line.
    fdds::SubscriptionMatchedStatus sensor_writers;
    sensor_reader->get_subscription_matched_status(sensor_writers);
    if (!matched_sensor_writer && sensor_writers.current_count > 0) {
      matched_sensor_writer = true;
      std::printf("fastdds_observer: matched the plant's sensor writer\n");
      std::fflush(stdout);
    }
    // Samples wait in the reader (keep-all) until the configuration names the run.
    if (config.run_id == 0) {
      if (!take_next(config_reader, config)) continue;
      std::printf("fastdds_observer: observing run %llu, steps 0..%lld\n",
                  static_cast<unsigned long long>(config.run_id), static_cast<long long>(config.last_step));
      std::fflush(stdout);
    }
    ParticipantStatus status;
    while (take_next(status_reader, status)) {
      if (status.run_id != config.run_id || status.role != kRolePlant) continue;
      if (status.state == kStateError) throw std::runtime_error("the plant failed: " + status.message.value);
      if (status.state == kStateExiting) plant_done = true;
    }
    SensorSample s;
    bool got = false;
    while (take_next(sensor_reader, s)) {
      if (s.run_id != config.run_id) continue;
      got = true;
      ++seen.received;
      if (seen.first_step < 0) seen.first_step = s.sample_step;
      // One writer, reliable and in order: a step skipped was dropped on the way.
      if (seen.last_step >= 0 && s.sample_step > seen.last_step + 1) {
        if (seen.first_missed < 0) seen.first_missed = seen.last_step + 1;
        seen.missed += s.sample_step - seen.last_step - 1;
      }
      seen.last_step = s.sample_step;
      std::fprintf(out, "%lld,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", static_cast<long long>(s.sample_step),
                   s.state[0], s.state[1], s.state[2], s.state[3], s.road_height, s.road_vertical_speed);
      if (s.sample_step == config.last_step) seen.complete = true;
    }
    fdds::SampleLostStatus lost;
    fdds::SampleRejectedStatus rejected;
    if (sensor_reader->get_sample_lost_status(lost) == eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) seen.lost = lost.total_count;
    if (sensor_reader->get_sample_rejected_status(rejected) == eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) seen.rejected = rejected.total_count;
    if (seen.complete) return seen;
    // The run ended early (divergence): stop once the plant has left and
    // nothing more came for a second.
    if (got || !plant_done) quiet_since = wall_clock_ns();
    if (plant_done && wall_clock_ns() - quiet_since > 1'000'000'000) return seen;
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Records the sensor samples of a running qcar run, on eProsima Fast DDS"};
  Options options;
  add_options(app, options);
  std::string path;
  double timeout_s = 60;
  app.add_option("--out", path, "CSV file to write: step, state, road")->required();
  app.add_option("--timeout", timeout_s, "Seconds to wait for the run and its samples")
      ->check(CLI::Range(0.001, 3600.0))
      ->capture_default_str();
  app.footer(
      "To see every sample, start the run once it sees the participants (attached runs).\n"
      "Exit codes: 0 samples received with no gap, 1 none, a gap or the run failed, 2 bad input.\n"
      "Example:\n"
      "  fastdds_observer --run lab1 --out sensor.csv &\n"
      "  qcar run scenarios/paper.toml --run lab1 --out out/lab1");
  if (const int stop = parse_command_line(app, argc, argv); stop >= 0) return stop;
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> out(std::fopen(path.c_str(), "w"), &std::fclose);
  if (!out) {
    std::fprintf(stderr, "fastdds_observer: error: --out %s: cannot open for writing\n", path.c_str());
    return 2;
  }
  line_buffer_stdout();
  std::unique_ptr<Participant> participant;
  int exit_code = 0;
  try {
    participant = std::make_unique<Participant>(options, "qcar-fastdds-observer");
    const Observation seen = observe(*participant, out.get(), timeout_s);
    std::printf("fastdds_observer: %lld samples, steps %lld..%lld%s; lost %lld, rejected %lld\n",
                static_cast<long long>(seen.received), static_cast<long long>(seen.first_step),
                static_cast<long long>(seen.last_step), seen.complete ? "" : " (the run's last step not seen)",
                static_cast<long long>(seen.lost), static_cast<long long>(seen.rejected));
    // Fast DDS also counts as lost the writer's samples from before this
    // reader matched: only a gap in the steps seen is an error.
    if (seen.missed > 0) {
      std::fprintf(stderr,
                   "fastdds_observer: error: %lld sample(s) missing between steps %lld and %lld (the first: step "
                   "%lld); Fast DDS counts %lld lost and %lld rejected: the CSV has gaps\n",
                   static_cast<long long>(seen.missed), static_cast<long long>(seen.first_step),
                   static_cast<long long>(seen.last_step), static_cast<long long>(seen.first_missed),
                   static_cast<long long>(seen.lost), static_cast<long long>(seen.rejected));
      exit_code = 1;
    } else {
      exit_code = seen.received > 0 ? 0 : 1;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fastdds_observer: error: %s\n", e.what());
    exit_code = 1;
  }
  std::fflush(out.get());
  return delete_participant_within("fastdds_observer", exit_code, [&] { participant.reset(); });
}
