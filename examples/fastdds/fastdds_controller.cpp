// A qcar controller participant on eProsima Fast DDS: it takes
// qcar-controller's place in a run of Cyclone DDS processes and implements
// docs/protocol.md with nothing of Cyclone in it. The control law (passive,
// SFC, DBC with either predictor form) is qcar's own DDS-free controller
// library, so the run is byte-identical to one with qcar-controller.
//   fastdds_controller --run NAME &   then: qcar run SCENARIO --attach --run NAME --out DIR
// Exit codes: 0 done, 1 failure (reported as STATE_ERROR), 2 bad input.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <deque>
#include <map>
#include <memory>
#include <optional>

#include "controller/controller.hpp"
#include "qcar_fastdds.hpp"

namespace {

using namespace qcar_fastdds;
using std::chrono::milliseconds;
using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;

constexpr std::int64_t kWaitNs = 30'000'000'000;        // for the configuration and the matches
constexpr std::int64_t kGrantTimeoutNs = 120'000'000'000;
constexpr std::int64_t kAnnouncementPeriodNs = 500'000'000;

// An error to report and leave with; bad_input: the run's data was wrong (exit 2).
struct Failure {
  std::string message;
  bool bad_input = false;
};

class FastDdsController {
 public:
  explicit FastDdsController(const Options& options)
      : participant_(options, "qcar-fastdds-controller"),
        config_reader_(participant_.reader(participant_.topic<RunConfig>("qcar_run_config", 1 << 20),
                                           config_reader_qos())),
        grant_reader_(participant_.reader(participant_.topic<StepGrant>("qcar_grant_controller", 256),
                                          lockstep_reader_qos())),
        sensor_reader_(participant_.reader(participant_.topic<SensorSample>("qcar_sensor", 256),
                                           lockstep_reader_qos())),
        command_writer_(participant_.writer(participant_.topic<ForceSample>("qcar_force_command", 256),
                                            lockstep_writer_qos())),
        status_writer_(participant_.writer(participant_.topic<ParticipantStatus>("qcar_status", 1024),
                                           status_writer_qos())) {
    status_.role = kRoleController;
    status_.pid = getpid();
    status_.guid = participant_.guid();  // the orchestrator takes commands only from this participant
    char host[64] = "";
    gethostname(host, sizeof host - 1);
    status_.host.value = host;
  }

  // The participant life cycle of docs/protocol.md; returns at ACTION_END.
  void run() {
    join();
    await_matches();
    report(kStateReady);
    step();
  }

  void report_failure(const Failure& failure) {
    status_.message.value = failure.message;
    report(kStateError);
    status_writer_->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(1, 0));
  }

 private:
  void join() {
    DataWaiter waiter;
    waiter.attach(config_reader_);
    const std::int64_t deadline = wall_clock_ns() + kWaitNs;
    RunConfig config;
    while (!take_next(config_reader_, config)) {
      if (wall_clock_ns() > deadline) throw Failure{"no run configuration within 30 s"};
      waiter.wait(milliseconds(100));
    }
    status_.run_id = config.run_id;
    try {
      qcar::ScenarioValues values;
      qcar::load_toml_text(values, config.scenario_toml, "run configuration");
      scenario_ = std::make_unique<qcar::Scenario>(qcar::resolve(values));
      controller_ = qcar::make_controller(*scenario_);
    } catch (const std::exception& e) {
      throw Failure{std::string("the run configuration was refused: ") + e.what(), true};
    }
    if (scenario_->run.pacing == qcar::Pacing::kRealtime)
      throw Failure{"this example implements lockstep pacing only (run.pacing)", true};
    const auto& link = scenario_->network.sensor;
    retention_steps_ = link.max_delay_ns / scenario_->run.step_ns + 1;
    std::printf("fastdds_controller: joined run %llu (%s)\n", static_cast<unsigned long long>(config.run_id),
                qcar::to_string(scenario_->controller.type));
    report(kStateJoined);
  }

  // READY only once the actuator and the orchestrator read the commands,
  // the orchestrator the status, and the plant's sensor writer is known:
  // volatile samples are then never lost.
  void await_matches() {
    const std::int64_t deadline = wall_clock_ns() + kWaitNs;
    for (;;) {
      fdds::PublicationMatchedStatus commands, statuses;
      fdds::SubscriptionMatchedStatus sensors;
      command_writer_->get_publication_matched_status(commands);
      status_writer_->get_publication_matched_status(statuses);
      sensor_reader_->get_subscription_matched_status(sensors);
      if (commands.current_count >= 2 && statuses.current_count >= 1 && sensors.current_count >= 1) return;
      if (wall_clock_ns() > deadline)
        throw Failure{"the plant, the actuator and the orchestrator did not match within 30 s"};
      repeat_announcement();
      usleep(10'000);
    }
  }

  void step() {
    DataWaiter waiter;
    waiter.attach(grant_reader_);
    waiter.attach(sensor_reader_);
    std::int64_t last_grant_ns = wall_clock_ns();
    bool orchestrator_seen = false;
    for (;;) {
      waiter.wait(milliseconds(100));
      StepGrant grant;
      while (take_next(grant_reader_, grant)) {
        if (grant.run_id != status_.run_id || grant.role != kRoleController) continue;
        grants_.push_back(grant);
        last_grant_ns = wall_clock_ns();
      }
      SensorSample sensor;
      while (take_next(sensor_reader_, sensor)) buffer(sensor);
      while (!grants_.empty()) {
        if (grants_.front().action == kActionEnd) {
          // Every command is recorded before END is granted; only EXITING
          // must still arrive. The orchestrator may leave before it
          // acknowledges, and Fast DDS notices that only at the lease's
          // end, so the wait is bounded at 1 s.
          report(kStateExiting);
          status_writer_->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(1, 0));
          return;
        }
        if (!act(grants_.front())) break;  // its input is not here yet
        grants_.pop_front();
        announcing_ = false;  // the orchestrator has seen us
      }
      repeat_announcement();
      fdds::SubscriptionMatchedStatus orchestrator;
      grant_reader_->get_subscription_matched_status(orchestrator);
      orchestrator_seen = orchestrator_seen || orchestrator.current_count > 0;
      if (orchestrator_seen && orchestrator.current_count == 0)
        throw Failure{"the orchestrator disappeared (its grant writer is gone)"};
      if (wall_clock_ns() - last_grant_ns > kGrantTimeoutNs) throw Failure{"no step grant for 120 s"};
    }
  }

  // Untrusted input: another run's samples and repeated steps are dropped and counted.
  void buffer(const SensorSample& s) {
    if (s.run_id != status_.run_id) {
      ++status_.rejected_wrong_run;
    } else if (s.sample_step < 0) {
      ++status_.rejected_unexpected;
    } else if (sensors_.count(s.sample_step) > 0 || s.sample_step == held_step_) {
      ++status_.rejected_duplicate;
    } else if (s.sample_step < status_.at_step + 1 - retention_steps_) {
      ++status_.rejected_stale;
    } else {
      for (const double v : {s.state[0], s.state[1], s.state[2], s.state[3], s.road_height, s.road_vertical_speed})
        if (!std::isfinite(v))
          throw Failure{"sensor sample for step " + std::to_string(s.sample_step) + " has a non-finite value", true};
      sensors_.emplace(s.sample_step, Received{s, wall_clock_ns()});
    }
  }

  // CONTROLLER_COMMAND: U_k from the sensor sample the grant names.
  bool act(const StepGrant& g) {
    if (g.action != kActionControllerCommand)
      throw Failure{"step grant with action " + std::to_string(g.action) + ", which a controller does not perform",
                    true};
    if (g.grant_step != status_.at_step + 1)
      throw Failure{"step grant for step " + std::to_string(g.grant_step) + " out of order: expected step " +
                        std::to_string(status_.at_step + 1),
                    true};
    if (g.input_step >= 0 && g.input_step != held_step_) {
      const auto it = sensors_.find(g.input_step);
      if (it == sensors_.end()) return false;
      held_ = it->second;
      held_step_ = g.input_step;
    }
    qcar::SensorSample in;  // -1: zero, the equilibrium
    in.step = g.grant_step;
    in.measured_step = g.input_step;  // the road estimate pairs samples measured one step apart
    in.time_ns = g.sim_time_ns;
    std::int64_t latency_ns = -1;
    if (g.input_step >= 0) {
      in.state = held_->sample.state;
      in.road_height_m = held_->sample.road_height;
      in.road_vertical_speed = held_->sample.road_vertical_speed;
      latency_ns = held_->received_ns - held_->sample.send_time_ns;
    }
    const qcar::ForceSample command = controller_->command(in);
    ForceSample out;
    out.run_id = status_.run_id;
    out.sample_step = g.grant_step;
    out.sim_time_ns = g.sim_time_ns;
    out.seq_no = ++command_seq_;
    out.force_n = command.force_N;
    out.input_step = g.input_step;
    out.input_latency_ns = latency_ns;
    out.send_time_ns = wall_clock_ns();
    if (!command_writer_->write(&out)) throw Failure{"cannot write command " + std::to_string(g.grant_step)};
    status_.at_step = g.grant_step;
    sensors_.erase(sensors_.begin(), sensors_.lower_bound(g.grant_step - retention_steps_));
    return true;
  }

  void report(std::int32_t state) {
    status_.state = state;
    status_.seq_no++;
    status_.send_time_ns = wall_clock_ns();
    announcing_ = state == kStateJoined || state == kStateReady;
    next_announcement_ns_ = status_.send_time_ns + kAnnouncementPeriodNs;
    if (!status_writer_->write(&status_)) throw Failure{"cannot write the status"};
  }

  // JOINED and READY are repeated until the first grant: a lost
  // announcement must not stall the start.
  void repeat_announcement() {
    if (announcing_ && wall_clock_ns() > next_announcement_ns_) report(status_.state);
  }

  struct Received {
    SensorSample sample;
    std::int64_t received_ns;
  };

  Participant participant_;
  fdds::DataReader* config_reader_;
  fdds::DataReader* grant_reader_;
  fdds::DataReader* sensor_reader_;
  fdds::DataWriter* command_writer_;
  fdds::DataWriter* status_writer_;
  ParticipantStatus status_;
  std::unique_ptr<qcar::Scenario> scenario_;
  std::unique_ptr<qcar::Controller> controller_;
  std::deque<StepGrant> grants_;
  std::map<std::int64_t, Received> sensors_;
  std::optional<Received> held_;  // the last sample consumed: a grant may name it again
  std::int64_t held_step_ = -1;
  std::int64_t retention_steps_ = 1;
  std::uint64_t command_seq_ = 0;
  bool announcing_ = false;
  std::int64_t next_announcement_ns_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"A qcar controller participant on eProsima Fast DDS: takes qcar-controller's place in a run"};
  Options options;
  add_options(app, options);
  app.footer(
      "Exit codes: 0 done, 1 failure (reported to the orchestrator), 2 bad input.\n"
      "Example:\n"
      "  fastdds_controller --run lab1 &\n"
      "  qcar-plant --run lab1 & qcar-actuator --run lab1 &\n"
      "  qcar run scenarios/paper.toml --attach --run lab1 --out out/fastdds");
  if (const int stop = parse_command_line(app, argc, argv); stop >= 0) return stop;
  line_buffer_stdout();
  std::unique_ptr<FastDdsController> controller;
  int exit_code = 0;
  try {
    controller = std::make_unique<FastDdsController>(options);
    controller->run();
    std::printf("fastdds_controller: run over\n");
  } catch (const Failure& failure) {
    std::fprintf(stderr, "fastdds_controller: error: %s\n", failure.message.c_str());
    try {
      if (controller) controller->report_failure(failure);
    } catch (const Failure&) {
    }
    exit_code = failure.bad_input ? 2 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fastdds_controller: error: %s\n", e.what());
    exit_code = 1;
  }
  return delete_participant_within("fastdds_controller", exit_code, [&] { controller.reset(); });
}
