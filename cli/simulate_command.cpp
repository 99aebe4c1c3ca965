// qcar simulate: the run in this process.
#include <chrono>
#include <cstdio>
#include <iostream>

#include "cli/subcommand.hpp"
#include "common/errors.hpp"
#include "common/scenario.hpp"
#include "common/termination.hpp"
#include "results/recorded_run.hpp"

namespace qcar::cli {
namespace {

int simulate(const ScenarioArgs& args, const std::string& out_dir) {
  const qcar::Scenario scenario = qcar::load_scenario(args.path, args.overrides);
  qcar::catch_termination_signals();
  const auto start = std::chrono::steady_clock::now();
  const qcar::RunSummary summary = qcar::simulate_in_process(scenario, out_dir);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << qcar::human_summary(scenario, summary);
  std::printf("  wrote %s/summary.json%s in %.3f s\n", out_dir.c_str(),
              scenario.run.record_every > 0 ? " and timeseries.csv" : "", wall);
  if (summary.signal != 0) return qcar::exit_code_for_signal(summary.signal);
  return summary.complete ? 0 : qcar::kExitFailed;
}

}  // namespace

Subcommand add_simulate(CLI::App& app) {
  auto args = std::make_shared<ScenarioArgs>();
  auto out_dir = std::make_shared<std::string>();
  auto* sim = app.add_subcommand("simulate", "Run plant, actuator and controller in this process");
  add_scenario_args(sim, *args, true);
  sim->add_option("--out", *out_dir, "Output directory for timeseries.csv and summary.json")->required();
  sim->footer("Example:\n  qcar simulate scenarios/paper.toml --set controller.predictor=ode --out out/dbc-ode");
  return {sim, [=] { return simulate(*args, *out_dir); }};
}

}  // namespace qcar::cli
