// qcar: the user-facing program. Exit codes: 0 success (a diverged run is
// a result, not a failure), 1 the run failed, 2 bad input.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <functional>
#include <memory>
#include <cstdio>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include "common/cli_checks.hpp"
#include "common/errors.hpp"
#include "common/scenario.hpp"
#include "common/termination.hpp"
#include "orchestrator/distributed_run.hpp"
#include "orchestrator/watch.hpp"
#include "orchestrator/paper.hpp"
#include "orchestrator/simulate.hpp"
#include "orchestrator/sweep.hpp"
#include "orchestrator/stability.hpp"
#include "qcar_version.hpp"

namespace {

constexpr int kExitRunFailed = 1;
constexpr int kExitBadInput = 2;

struct ScenarioArgs {
  std::string path;
  std::vector<std::string> overrides;
};

void add_scenario_args(CLI::App* cmd, ScenarioArgs& args, bool required) {
  auto* opt = cmd->add_option("scenario", args.path, "Scenario TOML file (keys not given take their defaults)");
  if (required) opt->required();
  cmd->add_option("--set", args.overrides, "Override one key, KEY=VALUE; repeatable")
      ->type_name("KEY=VALUE")
      ->allow_extra_args(false);
}

int simulate(const ScenarioArgs& args, const std::string& out_dir) {
  const qcar::Scenario scenario = qcar::load_scenario(args.path, args.overrides);
  qcar::catch_termination_signals();
  const auto start = std::chrono::steady_clock::now();
  const qcar::RunSummary summary = qcar::simulate_in_process(scenario, out_dir);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << qcar::human_summary(scenario, summary);
  std::printf("  wrote %s/summary.json%s in %.3f s\n", out_dir.c_str(),
              scenario.run.record_every > 0 ? " and timeseries.csv" : "", wall);
  if (summary.signal != 0) return 128 + summary.signal;
  return summary.complete ? 0 : kExitRunFailed;
}

int run(const ScenarioArgs& args, qcar::dds::RunRequest request) {
  const qcar::Scenario scenario = qcar::load_scenario(args.path, args.overrides);
  if (request.dds.security_dir.empty()) request.dds.security_dir = scenario.run.security_dir;  // run.security
  request.bounded_teardown = true;  // this process does just this run
  const auto result = qcar::dds::run_distributed(scenario, request);
  std::cout << qcar::human_summary(scenario, result.summary);
  if (const auto& d = result.summary.distributed) {
    std::printf("  run               %s, %zu participants\n", d->run_name.c_str(), d->participants.size());
    std::printf("  wall time         %.3f s, %.1f us per step\n", d->wall_time_s, d->wall_time_per_step_us);
    for (const auto& [link, l] : d->link_latency)
      if (l.count > 0)
        std::printf("  %-8s latency  median %.1f us, p99 %.1f us, max %.1f us\n", link.c_str(), l.median_us,
                    l.p99_us, l.max_us);
      else
        std::printf("  %-8s latency  none (no sample carried an input)\n", link.c_str());
  }
  std::printf("  wrote %s/summary.json%s\n", request.out_dir.c_str(),
              scenario.run.record_every > 0 ? " and timeseries.csv" : "");
  return qcar::dds::exit_code(result);
}

qcar::SweepRunner make_runner(bool distributed) {
  if (!distributed)
    return [](const qcar::Scenario& s, const std::string& dir) { return qcar::simulate_in_process(s, dir); };
  return [](const qcar::Scenario& s, const std::string& dir) {
    qcar::dds::RunRequest request;
    request.out_dir = dir;
    return qcar::dds::run_distributed(s, request).summary;
  };
}

// Exit code: 128+N when a signal stopped it, 1 when a run failed (for a
// reason other than its scenario: a diverged or invalid run is a result) or
// did not run, else 0.
// how: "in-process", "distributed" or "merged".
int report_sweep(const qcar::SweepResult& result, const std::string& out_dir, double wall_s, const char* how) {
  std::printf("sweep: %zu runs (%zu diverged, %zu invalid, %zu failed, %zu not done", result.runs, result.diverged,
              result.invalid, result.failed, result.not_done);
  if (result.resumed > 0) std::printf(", %zu kept from before", result.resumed);
  std::printf(") in %.2f s, %s\n  wrote %s/sweep.csv\n", wall_s, how, out_dir.c_str());
  if (result.signal != 0 || result.not_done > 0)
    std::printf("  interrupted: complete it with  qcar sweep --resume %s\n", out_dir.c_str());
  if (result.failed > 0)
    std::fprintf(stderr, "qcar: %zu run(s) failed; sweep.csv has the reason of each, runs/NNNN/summary.json the rest\n",
                 result.failed);
  if (result.signal != 0) return 128 + result.signal;
  return result.failed > 0 || result.not_done > 0 ? kExitRunFailed : 0;
}

int merge(const std::vector<std::string>& shard_dirs, const std::string& out_dir) {
  const auto start = std::chrono::steady_clock::now();
  const auto result = qcar::merge_sweeps(shard_dirs, out_dir);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const std::string how = "merged from " + std::to_string(shard_dirs.size()) + " shard(s)";
  return report_sweep(result, out_dir, wall, how.c_str());
}

int sweep(qcar::SweepOptions options, const std::string& resume_dir, bool distributed) {
  qcar::catch_termination_signals();
  // A distributed run is four processes that must each answer within their
  // timeouts: more runs at once than cores only starves them (16 runs on 2
  // cores all failed with discovery timeouts).
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  if (distributed && options.jobs > cores) {
    std::fprintf(stderr,
                 "qcar sweep: --jobs %d with --distributed: running %d at a time (each run is four processes, and "
                 "this machine has %d cores)\n",
                 options.jobs, cores, cores);
    options.jobs = cores;
  }
  options.progress = isatty(STDERR_FILENO) != 0;
  const qcar::SweepRunner runner = make_runner(distributed);
  const auto start = std::chrono::steady_clock::now();
  const auto result = resume_dir.empty() ? qcar::run_sweep(options, runner)
                                         : qcar::resume_sweep(resume_dir, options.jobs, options.progress, runner);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report_sweep(result, resume_dir.empty() ? options.out_dir : resume_dir, wall,
                      distributed ? "distributed" : "in-process");
}

int margin(const ScenarioArgs& args, std::int64_t max_steps) {
  const qcar::Scenario s = qcar::load_scenario(args.path, args.overrides);
  const double h = qcar::to_seconds(s.run.step_ns);
  const auto report = qcar::discrete_delay_margin(s, max_steps);
  std::printf("controller %s, controller.model_delay %.6g s, run.step %.6g s, actuator.delay %.6g s (%lld steps)\n",
              qcar::to_string(s.controller.type), qcar::to_seconds(s.controller.model_delay_ns), h,
              qcar::to_seconds(s.actuator.delay_ns), static_cast<long long>(report.scenario_delay_steps));
  std::printf("stable actuator delays (scanned 0..%lld steps):", static_cast<long long>(max_steps));
  if (report.stable_intervals.empty()) std::printf(" none");
  for (const auto& i : report.stable_intervals)
    std::printf(" [%lld, %lld]", static_cast<long long>(i.first_steps), static_cast<long long>(i.last_steps));
  std::printf(" steps\n");
  if (!report.stable_intervals.empty()) {
    const std::int64_t largest = report.stable_intervals.back().last_steps;
    std::printf("largest stable actuator delay: %lld steps = %.6g s%s\n", static_cast<long long>(largest),
                static_cast<double>(largest) * h, largest == max_steps ? " (or more: raise --max-delay-steps)" : "");
  }
  // "a..b steps = x..y s"
  const auto steps_and_seconds = [h](std::int64_t first, std::int64_t last) {
    char text[96];
    std::snprintf(text, sizeof text, "%lld..%lld steps = %.6g..%.6g s", static_cast<long long>(first),
                  static_cast<long long>(last), static_cast<double>(first) * h, static_cast<double>(last) * h);
    return std::string(text);
  };
  if (report.around_scenario) {
    std::printf("stable around the scenario's delay: %s\n",
                steps_and_seconds(report.around_scenario->first_steps, report.around_scenario->last_steps).c_str());
  } else if (report.scenario_delay_steps > max_steps) {
    std::printf("the scenario's actuator delay (%lld steps) lies beyond the scan (0..%lld steps): raise "
                "--max-delay-steps to %lld or more to analyse it\n",
                static_cast<long long>(report.scenario_delay_steps), static_cast<long long>(max_steps),
                static_cast<long long>(report.scenario_delay_steps));
  } else {
    std::printf("the scenario's actuator delay (%lld steps) is unstable\n",
                static_cast<long long>(report.scenario_delay_steps));
  }
  // A road term changes the loop: the paper's DBC beside it, for its tolerance of a delay mismatch.
  if (s.controller.type == qcar::ControllerType::kDbc && s.controller.road != qcar::RoadTerm::kIgnore) {
    qcar::Scenario paper = s;
    paper.controller.road = qcar::RoadTerm::kIgnore;
    const auto beside = qcar::discrete_delay_margin(paper, max_steps);
    if (beside.around_scenario)
      std::printf("the paper's DBC (controller.road = ignore), for comparison: stable %s\n",
                  steps_and_seconds(beside.around_scenario->first_steps, beside.around_scenario->last_steps).c_str());
    else
      std::printf("the paper's DBC (controller.road = ignore), for comparison: unstable at the scenario's delay\n");
  }
  for (const char* link : {"sensor", "command"}) {
    const std::int64_t extra = qcar::extra_link_delay_tolerated(s, link, max_steps);
    if (extra < 0) continue;
    std::printf("extra network delay tolerated on the %s link: %lld steps = %.6g s%s\n", link,
                static_cast<long long>(extra), static_cast<double>(extra) * h,
                extra == max_steps ? " (or more: raise --max-delay-steps)" : "");
  }
  if (s.controller.type == qcar::ControllerType::kSfc) {
    const auto c = qcar::continuous_sfc_delay_margin(s);
    if (!c.stable_without_delay)
      std::printf("continuous SFC: unstable even without delay\n");
    else if (!c.has_crossover)
      std::printf("continuous SFC: |L(jw)| < 1 at all frequencies, stable for any delay\n");
    else
      std::printf("continuous SFC: crossover %.6g rad/s, phase margin %.6g deg, delay margin %.6g s\n",
                  c.crossover_rad_per_s, c.phase_margin_deg, c.delay_margin_s);
  }
  return 0;
}

int show_scenario(const ScenarioArgs& args) {
  const qcar::Scenario s = qcar::load_scenario(args.path, args.overrides);
  std::cout << qcar::to_toml(s.values);
  return 0;
}

// One subcommand: its options are declared on `sub`; `run` does it once parsed.
struct Subcommand {
  CLI::App* sub;
  std::function<int()> run;
};

Subcommand add_simulate(CLI::App& app) {
  auto args = std::make_shared<ScenarioArgs>();
  auto out_dir = std::make_shared<std::string>();
  auto* sim = app.add_subcommand("simulate", "Run plant, actuator and controller in this process");
  add_scenario_args(sim, *args, true);
  sim->add_option("--out", *out_dir, "Output directory for timeseries.csv and summary.json")->required();
  sim->footer("Example:\n  qcar simulate scenarios/paper.toml --set controller.predictor=ode --out out/dbc-ode");
  return {sim, [=] { return simulate(*args, *out_dir); }};
}

Subcommand add_run(CLI::App& app) {
  auto args = std::make_shared<ScenarioArgs>();
  auto request = std::make_shared<qcar::dds::RunRequest>();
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
  runc->footer(
      "Examples:\n"
      "  qcar run scenarios/paper.toml --out out/dbc\n"
      "  qcar run scenarios/paper.toml --set controller.type=sfc --out out/sfc\n"
      "  qcar-plant --run lab1 & qcar-actuator --run lab1 & my-controller --run lab1 &\n"
      "  qcar run scenarios/paper.toml --attach --run lab1 --discovery-timeout 60 --out out/lab1");
  return {runc, [=] { return run(*args, *request); }};
}

Subcommand add_watch(CLI::App& app) {
  auto request = std::make_shared<qcar::dds::WatchRequest>();
  auto* wat = app.add_subcommand("watch", "Follow a running run over DDS: progress bar, step rate, ETA, latest metrics");
  wat->add_option("--run", request->run_name, "Run name, as given to qcar run --run")
      ->check(qcar::run_name_validator())
      ->capture_default_str();
  qcar::dds::add_domain_options(*wat, *request);
  wat->add_option("--timeout", request->timeout_s,
                  "Seconds to wait for the run to appear, and at most between two progress reports")
      ->check(qcar::seconds_validator(0.001, qcar::kMaxTimeoutS))
      ->capture_default_str();
  wat->add_option("--interval", request->interval_s,
                  "Without a terminal, print a progress line every SECONDS (on a terminal the bar is redrawn)")
      ->check(qcar::seconds_validator(0.01, qcar::kMaxTimeoutS))
      ->capture_default_str();
  wat->footer(
      "It reads only what the orchestrator publishes for watchers, so it may start before the run or\n"
      "during it, and stop at any time. Exit codes: 0 the run completed, 1 it failed or the orchestrator\n"
      "left or went silent (or no run appeared within --timeout), 2 bad input.\n"
      "Examples:\n"
      "  qcar run scenarios/paper.toml --run lab1 --set run.duration=600 --out out/long &\n"
      "  qcar watch --run lab1\n"
      "  qcar watch --run lab1 --interval 10 > watch.log   # one line every 10 s");
  return {wat, [=] { return qcar::dds::watch_run(*request, stdout); }};
}

Subcommand add_sweep(CLI::App& app) {
  auto args = std::make_shared<ScenarioArgs>();
  auto options = std::make_shared<qcar::SweepOptions>();
  auto resume = std::make_shared<std::string>();
  auto shard = std::make_shared<std::string>();
  auto merge_dirs = std::make_shared<std::vector<std::string>>();
  auto distributed = std::make_shared<bool>(false);
  auto* swp = app.add_subcommand("sweep", "Run the cross product of varied keys, several runs at a time");
  add_scenario_args(swp, *args, false);
  auto* vary = swp->add_option(
                      "--vary", options->varies,
                      "KEY=START:STOP:STEP (inclusive), KEY=V1,V2,... or KEY1,KEY2=... (varied together); repeatable")
                   ->allow_extra_args(false);
  auto* sweep_out = swp->add_option("--out", options->out_dir, "Output directory: sweep.json, sweep.csv and runs/NNNN/");
  swp->add_option("--resume", *resume,
                  "Complete the interrupted sweep in DIR: run only its runs not ok, diverged or invalid")
      ->option_text("DIR")
      ->excludes(vary)
      ->excludes(sweep_out);
  auto* shard_option =
      swp->add_option("--shard", *shard,
                      "Run only slice K of N (K from 0, as SLURM_ARRAY_TASK_ID): the runs whose index i has "
                      "i mod N = K, with their index and seed; merge the N directories with --merge")
          ->option_text("K/N");
  swp->add_option("--merge", *merge_dirs,
                  "Assemble the shards' directories into --out: sweep.csv as the unsharded sweep's, their runs "
                  "moved into OUT/runs/")
      ->option_text("DIR...")
      ->excludes(vary)
      ->excludes(shard_option);
  swp->add_option("--jobs", options->jobs, "Runs at a time")->check(CLI::Range(1, 64))->capture_default_str();
  swp->add_flag("--distributed", *distributed, "Each run as processes over DDS (qcar run) instead of in-process");
  swp->footer(
      "sweep.csv always has one row per planned run (pending, ok, diverged, invalid, failed or interrupted).\n"
      "Exit codes: 0 every run done (diverged and invalid runs are results), 1 a run failed or did not\n"
      "run, 2 bad input, 128+N stopped by signal N (then: qcar sweep --resume DIR).\n"
      "Examples:\n"
      "  qcar sweep scenarios/paper.toml --vary actuator.delay,controller.model_delay=0:0.049:0.001 \\\n"
      "      --vary controller.type=sfc,dbc --set run.record_every=0 --out out/fig9\n"
      "  qcar sweep scenarios/paper.toml --vary network.command.delay=0:0.08:0.005 \\\n"
      "      --vary controller.compensate=none,network --out out/mismatch\n"
      "  qcar sweep --resume out/fig9                      # after Ctrl-C: only the runs not done\n"
      "  qcar sweep scenarios/paper.toml --vary ... --shard 2/4 --out out/fig9.2   # slice 2 of 4\n"
      "  qcar sweep --merge out/fig9.0 out/fig9.1 out/fig9.2 out/fig9.3 --out out/fig9\n"
      "Recipes for Slurm and GNU parallel: deploy/slurm-sweep.sh, deploy/parallel-sweep.sh.");
  return {swp, [=] {
            if (!merge_dirs->empty()) {
              if (!resume->empty() || !args->path.empty() || !args->overrides.empty() || *distributed)
                throw qcar::InputError(
                    "--merge DIR... --out OUT takes the plan from the shards' sweep.json: give no scenario, --set, "
                    "--resume or --distributed");
              for (const auto& d : *merge_dirs)
                if (!d.empty() && d[0] == '-')
                  throw qcar::InputError("--merge DIR...: '" + d +
                                         "' is an option, not a shard directory; give the shard directories "
                                         "right after --merge");
              if (options->out_dir.empty()) throw qcar::InputError("--merge DIR... needs --out OUT");
              return merge(*merge_dirs, options->out_dir);
            }
            if (!shard->empty()) {
              if (!resume->empty())
                throw qcar::InputError("--resume DIR takes the shard from DIR/sweep.json: give no --shard");
              options->shard = qcar::parse_shard(*shard);
            }
            if (resume->empty() && (args->path.empty() || options->varies.empty() || options->out_dir.empty()))
              throw qcar::InputError("qcar sweep needs SCENARIO, --vary and --out, or --resume DIR alone");
            if (!resume->empty() && (!args->path.empty() || !args->overrides.empty()))
              throw qcar::InputError(
                  "--resume DIR takes the scenario, --set and --vary from DIR/sweep.json: give none of them");
            options->scenario_path = args->path;
            options->base_overrides = args->overrides;
            return sweep(*options, *resume, *distributed);
          }};
}

Subcommand add_paper(CLI::App& app) {
  auto options = std::make_shared<qcar::PaperOptions>();
  auto distributed = std::make_shared<bool>(false);
  auto* pap = app.add_subcommand("paper", "Reproduce the paper: cases, Figure 9 sweep, margins, every figure");
  pap->add_option("scenario", options->scenario_path, "Base scenario (default: the built-in paper setup)");
  pap->add_option("--set", options->overrides, "Override one key of the base, KEY=VALUE; repeatable")
      ->type_name("KEY=VALUE")
      ->allow_extra_args(false);
  pap->add_option("--out", options->out_dir, "Output directory")->required();
  pap->add_option("--jobs", options->jobs, "Runs at a time")->check(CLI::Range(1, 64))->capture_default_str();
  pap->add_flag("--distributed", *distributed, "Every run as processes over DDS");
  pap->footer("Example:\n  qcar paper --out out/paper   # then open out/paper/summary.md and *.png");
  return {pap, [=] {
            qcar::catch_termination_signals();
            return qcar::run_paper(*options, make_runner(*distributed));
          }};
}

Subcommand add_report(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  auto* rep = app.add_subcommand("report", "PNG figures of a run, sweep or paper directory");
  rep->add_option("dir", *dir, "Output directory of qcar simulate, run, sweep or paper")->required();
  rep->footer(
      "Examples:\n"
      "  qcar report out/dbc      # a run of qcar simulate or qcar run: its time series\n"
      "  qcar report out/paper    # a qcar paper directory: every figure\n"
      "  qcar sweep scenarios/paper.toml --vary actuator.delay=0:0.04:0.002 --out out/s && qcar report out/s");
  return {rep, [=] {
            qcar::catch_termination_signals();
            std::string log;
            const int rc = qcar::run_report(*dir, log);
            std::fputs(log.c_str(), rc == 0 ? stdout : stderr);
            return rc == 0 ? 0 : rc == 2 ? kExitBadInput : rc > 128 ? rc : kExitRunFailed;
          }};
}

Subcommand add_margin(CLI::App& app) {
  auto args = std::make_shared<ScenarioArgs>();
  auto max_steps = std::make_shared<std::int64_t>(200);
  auto* mar = app.add_subcommand("margin", "Delay margins of the scenario's controller (linear analysis)");
  add_scenario_args(mar, *args, true);
  mar->add_option("--max-delay-steps", *max_steps, "Largest actuator delay to scan, in steps")
      ->check(CLI::Range(0, 100000))
      ->capture_default_str();
  mar->footer("Example:\n  qcar margin scenarios/paper.toml --set controller.type=dbc");
  return {mar, [=] { return margin(*args, *max_steps); }};
}

// `qcar scenario show` and `qcar scenario keys`.
std::vector<Subcommand> add_scenario(CLI::App& app) {
  auto args = std::make_shared<ScenarioArgs>();
  auto* scen = app.add_subcommand("scenario", "Inspect scenarios");
  scen->require_subcommand(1);
  auto* show = scen->add_subcommand("show", "Print the resolved scenario, defaults included, as TOML");
  add_scenario_args(show, *args, false);
  auto* keys = scen->add_subcommand("keys", "Print every scenario key: type, default, unit, allowed range, meaning");
  scen->footer(
      "Examples:\n"
      "  qcar scenario show                                   # every key at its default\n"
      "  qcar scenario show scenarios/paper.toml --set controller.type=sfc\n"
      "  qcar scenario keys > keys.md                         # the reference table (docs/scenario-keys.md)");
  show->footer(
      "Examples:\n"
      "  qcar scenario show                                   # every key at its default\n"
      "  qcar scenario show scenarios/paper.toml --set actuator.delay=0.02 > my.toml");
  keys->footer("Example:\n  qcar scenario keys | grep network.sensor");
  const auto print_keys = [] {
    std::cout << qcar::key_reference_markdown();
    return 0;
  };
  return {{show, [=] { return show_scenario(*args); }}, {keys, print_keys}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"qcar: co-simulation of a quarter-car active suspension with actuator delay"};
  app.set_version_flag("--version", QCAR_VERSION);
  app.require_subcommand(1);
  app.footer(
      "Examples:\n"
      "  qcar run scenarios/paper.toml --out out/dbc          # four processes over DDS\n"
      "  qcar watch --run lab1                               # live progress of run lab1\n"
      "  qcar simulate scenarios/paper.toml --out out/dbc     # the same, in one process\n"
      "  qcar simulate scenarios/paper.toml --set controller.type=sfc --set actuator.delay=0 --out out/sfc0\n"
      "  qcar sweep scenarios/paper.toml --vary actuator.delay=0:0.04:0.001 --set controller.type=sfc --out out/sfc\n"
      "  qcar paper --out out/figures                       # every figure of the paper, and summary.md\n"
      "  qcar report out/dbc                                 # PNG figures of a run or sweep\n"
      "  qcar margin scenarios/paper.toml --set controller.type=sfc\n"
      "  qcar scenario show scenarios/paper.toml\n"
      "  qcar scenario keys                                  # every key, default, unit and range\n"
      "Exit codes: 0 success (a diverged run is a result), 1 the run failed, 2 bad input,\n"
      "128+N stopped by signal N. Each subcommand has --help with examples.");
  std::vector<Subcommand> subcommands = {add_simulate(app), add_run(app),    add_watch(app), add_sweep(app),
                                         add_paper(app),    add_report(app), add_margin(app)};
  for (Subcommand& s : add_scenario(app)) subcommands.push_back(std::move(s));

  // CLI11 reports a mistyped subcommand only as "a subcommand is required".
  if (argc > 1 && argv[1][0] != '-') {
    bool known = false;
    for (const auto* sub : app.get_subcommands({})) known = known || sub->get_name() == argv[1];
    if (!known) {
      std::fprintf(stderr,
                   "qcar: error: unknown subcommand '%s' (expected simulate, run, watch, sweep, paper, report, margin "
                   "or scenario)\n",
                   argv[1]);
      return kExitBadInput;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitBadInput;
  }

  try {
    for (const Subcommand& s : subcommands)
      if (s.sub->parsed()) return s.run();
  } catch (const qcar::InputError& e) {
    std::fprintf(stderr, "qcar: error: %s\n", e.what());
    return kExitBadInput;
  } catch (const qcar::Interrupted& e) {
    std::fprintf(stderr, "qcar: %s\n", e.what());
    return 128 + e.signal;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qcar: run failed: %s\n", e.what());
    return kExitRunFailed;
  }
  return kExitBadInput;
}
