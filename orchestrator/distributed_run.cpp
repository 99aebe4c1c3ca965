#include "orchestrator/distributed_run.hpp"

#include <signal.h>
#include <unistd.h>

#include <exception>
#include <filesystem>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "common/errors.hpp"
#include "common/termination.hpp"
#include "dds/connections.hpp"
#include "dds/process.hpp"
#include "dds/roles.hpp"
#include "dds/signals.hpp"
#include "common/child_processes.hpp"
#include "orchestrator/live_stream.hpp"
#include "results/recorded_run.hpp"

namespace qcar::orchestrator {
namespace {

std::string fresh_run_name() {
  std::random_device device;
  char name[48];
  std::snprintf(name, sizeof name, "run-%d-%08x", static_cast<int>(getpid()), device());
  return name;
}

std::string seconds_text(double s) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", s);
  return text;
}

// The roles' programs (common/run_graph.cpp), each run with the run's options; a
// relay's log is named for its link (logs/qcar-link-sensor.log).
void start_participants(ChildProcesses& children, const RunRequest& request, const std::vector<std::int32_t>& roles,
                        std::uint64_t run_id) {
  const std::string bin = executable_directory();
  const std::string logs = request.out_dir + "/logs";
  std::filesystem::create_directories(logs);
  // The participants must outlive the orchestrator's longest wait.
  const double grant_timeout = request.dds.discovery_timeout_s + request.dds.step_timeout_s + 5;
  char run_id_hex[17];
  std::snprintf(run_id_hex, sizeof run_id_hex, "%016llx", static_cast<unsigned long long>(run_id));
  // --run-id: our children join our run only, whoever else uses the name.
  std::vector<std::string> args = {"--run", request.dds.run_name, "--run-id", run_id_hex,
                                   "--domain", std::to_string(request.dds.domain),
                                   "--config-timeout", seconds_text(request.dds.discovery_timeout_s),
                                   "--grant-timeout", seconds_text(grant_timeout)};
  if (request.dds.lease_s > 0) {
    args.push_back("--lease");
    args.push_back(seconds_text(request.dds.lease_s));
  }
  if (!request.dds.dds_config.empty()) {
    args.push_back("--dds-config");
    args.push_back(request.dds.dds_config);
  }
  if (!request.dds.security_dir.empty()) {
    args.push_back("--secure");
    args.push_back(std::filesystem::absolute(request.dds.security_dir).string());
  }
  for (std::int32_t role : roles) {
    std::istringstream words(dds::role_info(role).program);  // "qcar-plant", "qcar-link --link sensor"
    std::string executable;
    words >> executable;
    std::vector<std::string> role_args;
    for (std::string word; words >> word;) role_args.push_back(word);
    role_args.insert(role_args.end(), args.begin(), args.end());
    std::string name = executable;
    for (const dds::Connection& c : dds::connections())
      if (c.relay == role) name += std::string("-") + c.name;
    children.spawn(name, bin + "/" + executable, role_args, logs + "/" + name + ".log");
  }
}

// --serve: `qcar watch --serve` beside the run, in its own process, so that
// a slow browser costs the run nothing. Starts before the participants; a
// watcher that cannot listen ends the start-up (exit 2, its words).
class LiveViewer {
 public:
  LiveViewer(const RunRequest& request) {
    const std::string logs = request.out_dir + "/logs";
    std::filesystem::create_directories(logs);
    // Its own name until the run has taken DIR (keep_log): an earlier run's
    // log stays if the start-up is refused.
    log_ = logs + "/.qcar-watch." + std::to_string(getpid()) + ".log";
    kept_log_ = logs + "/qcar-watch.log";
    try {
      start(request);
    } catch (...) {
      process_.stop_all(0.5);
      std::error_code ec;
      std::filesystem::remove(log_, ec);
      throw;
    }
  }
  ~LiveViewer() {
    std::error_code ec;
    if (log_ != kept_log_) std::filesystem::remove(log_, ec);
  }
  LiveViewer(const LiveViewer&) = delete;
  LiveViewer& operator=(const LiveViewer&) = delete;
  // The run has taken DIR: the watcher's log gets its name there.
  void keep_log() {
    std::error_code ec;
    std::filesystem::rename(log_, kept_log_, ec);
    if (!ec) log_ = kept_log_;
  }
  // After the run: the watcher serves its last state for --linger, or
  // until SIGINT (which it gets as well, from the terminal or from us).
  void serve_after_run(double linger_s) {
    if (terminating_signal() == 0)
      std::fprintf(stderr, "qcar: serving the run's last state at %s %s\n", url_.c_str(),
                   linger_s >= 0 ? ("for " + seconds_text(linger_s) + " s").c_str() : "until SIGINT");
    while (!process_.wait_for_exit(0.2))
      if (terminating_signal() != 0) {
        process_.kill_all(SIGINT);
        process_.wait_for_exit(2);
        break;
      }
    process_.stop_all(1.0);
  }

 private:
  void start(const RunRequest& request) {
    std::vector<std::string> args = {"watch",    "--run",   request.dds.run_name, "--serve", request.serve,
                                     "--domain", std::to_string(request.dds.domain), "--timeout",
                                     seconds_text(request.dds.discovery_timeout_s + request.dds.step_timeout_s + 30)};
    if (!request.dds.dds_config.empty()) args.insert(args.end(), {"--dds-config", request.dds.dds_config});
    if (!request.dds.security_dir.empty())
      args.insert(args.end(), {"--secure", std::filesystem::absolute(request.dds.security_dir).string()});
    if (request.linger_s >= 0) args.insert(args.end(), {"--linger", seconds_text(request.linger_s)});
    args.insert(args.end(), {"--exit-with-parent", std::to_string(getpid())});
    for (const std::string& name : request.allow_hosts) args.insert(args.end(), {"--allow-host", name});
    process_.spawn("qcar-watch", executable_directory() + "/qcar", args, log_);
    for (int i = 0; i < 200; ++i) {  // 10 s for it to listen
      const std::string said = tail_of_file(log_, 1);
      const std::size_t at = said.find("http://");
      if (at != std::string::npos) {
        url_ = said.substr(at, said.find_first_of(" \n", at) - at);
        std::fprintf(stderr, "qcar: the live view of run '%s' is at %s\n", request.dds.run_name.c_str(), url_.c_str());
        return;
      }
      if (process_.wait_for_exit(0.05)) {
        // Its last line, "qcar: error: --serve ...: cannot listen: ...", without the quoting.
        std::string why = tail_of_file(log_, 1);
        why = why.substr(4, why.find('\n') - 4);
        const std::string prefix = "qcar: error: ";
        if (why.rfind(prefix, 0) == 0) why = why.substr(prefix.size());
        if (process_.exit_code("qcar-watch") == kExitBadInput) throw InputError(why);
        throw Error("the live view (qcar watch --serve) did not start: " + why);
      }
    }
    throw Error("the live view (qcar watch --serve) did not listen within 10 s; it said:\n" + tail_of_file(log_, 8));
  }

  ChildProcesses process_;
  std::string log_, kept_log_, url_;
};

// qcar watch's view (topic qcar_progress): the progress about five times a
// second; the run's end is published by run_distributed.
class WatchProgress final : public LockstepObserver {
 public:
  WatchProgress(DdsTransport& transport, const RunRecorder& recorder) : transport_(transport), recorder_(recorder) {}
  void on_row(const StepRecord& row, std::int64_t rows) override {
    last_row_ = row;
    if (rows % 64 != 1) return;  // the clock is read every 64 rows
    const std::int64_t now = dds::wall_clock_ns();
    if (now - last_published_ns_ < kPeriodNs) return;
    last_published_ns_ = now;
    transport_.publish_progress(qcar_PROGRESS_RUNNING, rows, &row, recorder_.metrics(), "");
  }
  const StepRecord& last_row() const { return last_row_; }

 private:
  static constexpr std::int64_t kPeriodNs = 200'000'000;
  DdsTransport& transport_;
  const RunRecorder& recorder_;
  std::int64_t last_published_ns_ = 0;
  StepRecord last_row_;
};

}  // namespace

DistributedResult run_distributed(const Scenario& scenario, RunRequest request) {
  if (road_preview_steps(scenario) >= 0 && scenario.run.wall_clock_links == WallClockLinks::kQcarLink)
    throw InputError(scenario.values.entry("controller.road").origin +
                     ": controller.road = \"preview\" does not run with run.wall_clock_links = \"qcar-link\" yet: "
                     "the relays do not carry the road preview (the receivers' wall-clock links do)");
  if (request.dds.run_name.empty()) {
    request.dds.run_name = request.attach ? "qcar" : fresh_run_name();
    request.dds.run_name_is_fresh = !request.attach;
  }
  // Everything that can refuse the run's input (the live view's address, the
  // DDS configuration, the PKI) comes before the recorder takes DIR, so that
  // bad input leaves an earlier run's results as they were.
  std::optional<LiveViewer> viewer;
  if (!request.serve.empty()) viewer.emplace(request);
  ChildProcesses children;
  auto owned_transport =
      std::make_unique<DdsTransport>(scenario, request.dds, [&children] { children.check_failures(); });
  DdsTransport& transport = *owned_transport;
  RunRecorder recorder(scenario, request.out_dir);
  if (viewer) viewer->keep_log();
  const dds::SignalGuard signals(transport.guard(), !request.attach);

  DistributedResult result;
  std::optional<LiveStream> live;  // the live view's data, once the run starts
  bool started = false;
  try {
    transport.publish_config();
    if (!request.attach) {
      start_participants(children, request, dds::run_roles(scenario), transport.run_id());
      // A child that dies wakes the orchestrator's wait at once (it then
      // checks its children), rather than when DDS notices the lost peer.
      children.notify_on_exit([guard = transport.guard()] { dds_set_guardcondition(guard, true); });
    } else {
      // Attached, qcar run may wait long and quietly: say for what.
      std::fprintf(stderr, "qcar: waiting up to %g s for the participants of run '%s' (start each with --run %s)\n",
                   request.dds.discovery_timeout_s, request.dds.run_name.c_str(), request.dds.run_name.c_str());
    }
    transport.await_participants();
    started = true;
  } catch (const std::exception& e) {
    result.summary.error = e.what();
    const std::string running = children.describe_running(4);
    if (!running.empty()) result.summary.error += "\n" + running;
    analyse_after_run(scenario, result.summary);
    transport.publish_progress(qcar_PROGRESS_FAILED, 0, nullptr, RunMetrics{}, result.summary.error);
    transport.withdraw_config();
  }
  if (started) {
    // execute_run records its own failures; only the shutdown can still throw.
    Progress progress(scenario.run.steps() + 1, "steps", Progress::for_stderr(request.progress_interval_s),
                      request.progress_interval_s);
    WatchProgress watch_progress(transport, recorder);
    live.emplace(scenario, transport);
    transport.publish_progress(qcar_PROGRESS_RUNNING, 0, nullptr, recorder.metrics(), "");
    result.summary = execute_run(scenario, transport, recorder, &progress, {&watch_progress, &*live});
    live->finish();
    if (result.summary.complete) {
      try {
        transport.finish();
      } catch (const std::exception& e) {
        result.summary.complete = false;
        result.summary.error = std::string("every row was recorded, but the shutdown failed: ") + e.what();
      }
    }
    analyse_after_run(scenario, result.summary);  // the participants have left
    const std::int64_t rows = result.summary.outcome.rows;
    transport.publish_progress(result.summary.complete ? qcar_PROGRESS_COMPLETE : qcar_PROGRESS_FAILED, rows,
                               rows > 0 ? &watch_progress.last_row() : nullptr, result.summary.metrics, result.summary.error);
    // The survivors of a failed run leave now, told why, not when they
    // notice that we left.
    if (!result.summary.complete) transport.abort_run();
    transport.withdraw_config();
  }
  result.signal = terminating_signal();
  result.summary.signal = result.signal;
  result.summary.distributed = transport.report(result.summary.outcome.rows);
  if (live) {
    result.summary.distributed->live_samples = live->samples_sent();
    result.summary.distributed->live_samples_dropped = live->samples_dropped();
  }
  // A summary that cannot be written fails the run, after the teardown.
  std::exception_ptr write_failure;
  try {
    recorder.finish(result.summary);
  } catch (const OutputError&) {
    write_failure = std::current_exception();
    result.summary.complete = false;
  }
  if (viewer) viewer->serve_after_run(request.linger_s);
  // Leaving the domain tells every participant at once that the run is
  // over (their grant readers unmatch), so that after an abort they exit
  // by themselves instead of waiting for a timeout or our SIGTERM.
  children.stop_watching();
  if (request.bounded_teardown) {
    // Should the deadline pass, the participants we started leave by
    // themselves once our lease expires.
    dds::leave_dds_within(dds::kTeardownDeadline, "qcar", exit_code(result), [&] { owned_transport.reset(); });
  } else {
    owned_transport.reset();
  }
  // Before the start (e.g. a name clash) our children, pinned to our run id,
  // have nothing to finish: no grace.
  children.stop_all(!started ? 0.1 : result.summary.complete ? 2.0 : 1.0);
  if (write_failure) std::rethrow_exception(write_failure);
  return result;
}

int exit_code(const DistributedResult& result) {
  if (result.signal != 0) return exit_code_for_signal(result.signal);
  return result.summary.complete ? 0 : kExitFailed;
}

}  // namespace qcar::orchestrator
