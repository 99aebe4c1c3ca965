// qcar run: the run over DDS; qcar watch: following one.
#include <cstdio>
#include <iostream>
#include <memory>

#include "cli/subcommand.hpp"
#include "common/cli_checks.hpp"
#include "common/scenario.hpp"
#include "orchestrator/distributed_run.hpp"
#include "orchestrator/watch.hpp"
#include "results/recorded_run.hpp"

namespace qcar::cli {
namespace {

// --serve and --linger, as qcar run and qcar watch share them.
void add_live_view_options(CLI::App& app, const std::string& what, std::string& serve, double& linger_s,
                           std::vector<std::string>& allow_hosts) {
  app.add_option("--serve", serve,
                 what +
                     ", on [ADDR:]PORT: ADDR is 127.0.0.1 unless given, port 0 picks a free one, the URL is "
                     "printed. After the run it serves the last state until SIGINT, or for --linger seconds")
      ->type_name("[ADDR:]PORT");
  app.add_option("--linger", linger_s,
                 "With --serve: after the run's end, serve its last state for SECONDS, then exit (default: until "
                 "SIGINT)")
      ->check(qcar::seconds_validator(0, qcar::kMaxTimeoutS, true));
  app.add_option("--allow-host", allow_hosts,
                 "With --serve: a host name (or address) browsers may reach the page by, beside 127.0.0.1, "
                 "localhost and the --serve address; other Host headers get 403 (DNS rebinding). Repeatable")
      ->type_name("NAME");
}

int run(const ScenarioArgs& args, qcar::orchestrator::RunRequest request) {
  const qcar::Scenario scenario = qcar::load_scenario(args.path, args.overrides);
  if (request.dds.security_dir.empty()) request.dds.security_dir = scenario.run.security_dir;  // run.security
  request.bounded_teardown = true;  // this process does just this run
  const auto result = qcar::orchestrator::run_distributed(scenario, request);
  std::cout << qcar::human_summary(scenario, result.summary);
  if (const auto& d = result.summary.distributed) {
    std::printf("  run               %s, %zu participants\n", d->run_name.c_str(), d->participants.size());
    std::printf("  wall time         %.3f s, %.1f us per step\n", d->wall_time_s, d->wall_time_per_step_us);
    for (const auto& [link, l] : d->link_latency)
      if (l.count > 0)
        std::printf("  %-8s latency  median %.1f us, p99 %.1f us, max %.1f us\n", link.c_str(), l.median_us, l.p99_us,
                    l.max_us);
      else
        std::printf("  %-8s latency  none (no sample carried an input)\n", link.c_str());
  }
  std::printf("  wrote %s/summary.json%s\n", request.out_dir.c_str(),
              scenario.run.record_every > 0 ? " and timeseries.csv" : "");
  return qcar::orchestrator::exit_code(result);
}

}  // namespace

Subcommand add_run(CLI::App& app) {
  auto args = std::make_shared<ScenarioArgs>();
  auto request = std::make_shared<qcar::orchestrator::RunRequest>();
  auto* runc = app.add_subcommand("run", "Run plant, actuator and controller as separate processes over DDS");
  add_scenario_args(runc, *args, true);
  runc->add_option("--out", request->out_dir, "Output directory for timeseries.csv, summary.json and logs/")
      ->required();
  runc->add_flag("--attach", request->attach,
                 "Start no participants: wait for qcar-plant, qcar-controller and qcar-actuator (or your own) "
                 "started elsewhere with the same --run");
  runc->add_option("--run", request->dds.run_name,
                   "Run name (DDS partition qcar.NAME): 1-64 letters, digits, '.', '_', '-'; default: unique per "
                   "run, or 'qcar' with --attach")
      ->check(qcar::run_name_validator());
  // The participants' own DDS options: qcar run passes them on to those it starts.
  qcar::dds::add_dds_options(*runc, request->dds);
  runc->add_option("--discovery-timeout", request->dds.discovery_timeout_s,
                   "Seconds to wait for every participant to be ready")
      ->check(qcar::seconds_validator(0.001, qcar::kMaxTimeoutS))
      ->capture_default_str();
  runc->add_option("--step-timeout", request->dds.step_timeout_s, "Seconds to wait for any one reply in a step")
      ->check(qcar::seconds_validator(0.001, qcar::kMaxTimeoutS))
      ->capture_default_str();
  runc->add_option("--progress", request->progress_interval_s,
                   "Without a terminal, print a progress line (steps, rate, ETA) every SECONDS; 0: never. "
                   "On a terminal a progress bar is always drawn")
      ->check(qcar::seconds_validator(0.01, qcar::kMaxTimeoutS, true))
      ->capture_default_str();
  add_live_view_options(*runc, "Serve the live view of the run in a browser (qcar watch --serve beside it)",
                        request->serve, request->linger_s, request->allow_hosts);
  runc->footer(
      "Examples:\n"
      "  qcar run scenarios/paper.toml --out out/dbc\n"
      "  qcar run scenarios/paper.toml --set run.pacing=realtime --serve 8080 --out out/live\n"
      "  qcar run scenarios/paper.toml --set controller.type=sfc --out out/sfc\n"
      "  qcar-plant --run lab1 & qcar-actuator --run lab1 & my-controller --run lab1 &\n"
      "  qcar run scenarios/paper.toml --attach --run lab1 --discovery-timeout 60 --out out/lab1");
  return {runc, [=] { return run(*args, *request); }};
}

Subcommand add_watch(CLI::App& app) {
  auto request = std::make_shared<qcar::orchestrator::WatchRequest>();
  auto* wat =
      app.add_subcommand("watch", "Follow a running run over DDS: progress bar, step rate, ETA, latest metrics");
  auto* run = wat->add_option("--run", request->run_name,
                              "Run name, as given to qcar run --run; with --serve and no --run, the page lists "
                              "the domain's runs and a user picks one")
                  ->check(qcar::run_name_validator())
                  ->capture_default_str();
  qcar::dds::add_domain_options(*wat, *request);
  wat->add_option("--secure", request->security_dir,
                  "Watch a secured run: DDS Security with the PKI in DIR, the same as qcar run --secure (its "
                  "identity 'watcher' may only read the run's configuration, progress, statuses and live view; "
                  "deploy/security/make-pki.sh DIR adds it to an older PKI)")
      ->option_text("DIR");
  wat->add_option("--timeout", request->timeout_s,
                  "Seconds to wait for the run to appear, and at most between two progress reports")
      ->check(qcar::seconds_validator(0.001, qcar::kMaxTimeoutS))
      ->capture_default_str();
  wat->add_option("--interval", request->interval_s,
                  "Without a terminal, print a progress line every SECONDS (on a terminal the bar is redrawn)")
      ->check(qcar::seconds_validator(0.01, qcar::kMaxTimeoutS))
      ->capture_default_str();
  wat->add_option("--exit-with-parent", request->exit_with_parent,
                  "(for qcar run --serve) End when the process PID ends")
      ->group("")  // internal: not in --help
      ->check(CLI::PositiveNumber);
  add_live_view_options(*wat,
                        "Serve the live view in a browser instead: plots of the body, the suspension, the forces, "
                        "the effective delay against D and the links' latency, and the participants",
                        request->serve, request->linger_s, request->allow_hosts);
  wat->footer(
      "It reads only what the orchestrator publishes for watchers, so it may start before the run or\n"
      "during it, and stop at any time. Exit codes: 0 the run completed, 1 it failed or the orchestrator\n"
      "left or went silent (or no run appeared within --timeout), 2 bad input (also an address --serve\n"
      "cannot listen on). The live view (--serve) is read-only: GET /, /api/runs, /api/state,\n"
      "/api/buckets?since=N, /api/events (server-sent events, at most 4 clients), each ?run=NAME\n"
      "without --run; docs/protocol.md, \"LiveRows\". Without --run it serves until SIGINT (exit 0)\n"
      "and follows at most 8 runs at once.\n"
      "Examples:\n"
      "  qcar run scenarios/paper.toml --run lab1 --set run.duration=600 --out out/long &\n"
      "  qcar watch --run lab1\n"
      "  qcar watch --run lab1 --interval 10 > watch.log   # one line every 10 s\n"
      "  qcar watch --run lab1 --serve 8080                 # then open http://127.0.0.1:8080/\n"
      "  qcar watch --serve 8080                            # the domain's runs, to pick one");
  return {wat, [=] {
            if (!request->serve.empty() && run->count() == 0) request->run_name.clear();  // the list of runs
            return qcar::orchestrator::watch_run(*request, stdout);
          }};
}

}  // namespace qcar::cli
