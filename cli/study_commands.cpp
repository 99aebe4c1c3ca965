// Many runs: qcar sweep (plan, shards, merge, resume), qcar paper, qcar report.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <thread>

#include "cli/subcommand.hpp"
#include "common/errors.hpp"
#include "common/termination.hpp"
#include "orchestrator/distributed_run.hpp"
#include "results/recorded_run.hpp"
#include "studies/paper.hpp"
#include "studies/sweep.hpp"

namespace qcar::cli {
namespace {

qcar::SweepRunner make_runner(bool distributed) {
  if (!distributed)
    return [](const qcar::Scenario& s, const std::string& dir) { return qcar::simulate_in_process(s, dir); };
  return [](const qcar::Scenario& s, const std::string& dir) {
    qcar::orchestrator::RunRequest request;
    request.out_dir = dir;
    return qcar::orchestrator::run_distributed(s, request).summary;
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
  if (result.signal != 0) return qcar::exit_code_for_signal(result.signal);
  return result.failed > 0 || result.not_done > 0 ? qcar::kExitFailed : 0;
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

}  // namespace

Subcommand add_sweep(CLI::App& app) {
  auto args = std::make_shared<ScenarioArgs>();
  auto options = std::make_shared<qcar::SweepOptions>();
  auto resume = std::make_shared<std::string>();
  auto shard = std::make_shared<std::string>();
  auto merge_dirs = std::make_shared<std::vector<std::string>>();
  auto distributed = std::make_shared<bool>(false);
  auto* swp = app.add_subcommand("sweep", "Run the cross product of varied keys, several runs at a time");
  add_scenario_args(swp, *args, false);
  auto* vary =
      swp->add_option("--vary", options->varies,
                      "KEY=START:STOP:STEP (inclusive), KEY=V1,V2,... or KEY1,KEY2=... (varied together); repeatable")
          ->allow_extra_args(false);
  auto* sweep_out =
      swp->add_option("--out", options->out_dir, "Output directory: sweep.json, sweep.csv and runs/NNNN/");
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
  auto html = std::make_shared<bool>(false);
  auto* rep = app.add_subcommand("report", "PNG figures of a run, sweep or paper directory, or its HTML page");
  rep->add_option("dir", *dir, "Output directory of qcar simulate, run, sweep or paper")->required();
  rep->add_flag("--html", *html,
                "Write DIR/report.html instead, with zoomable plots (a run's time series, a sweep's metrics "
                "against its varied keys and a page per run), its data and Debian's dygraphs beside it: it "
                "opens from the file system");
  rep->footer(
      "Examples:\n"
      "  qcar report out/dbc      # a run of qcar simulate or qcar run: its time series\n"
      "  qcar report out/paper    # a qcar paper directory: every figure\n"
      "  qcar report --html out/dbc && chromium out/dbc/report.html\n"
      "  qcar sweep scenarios/paper.toml --vary actuator.delay=0:0.04:0.002 --out out/s && qcar report out/s");
  return {rep, [=] {
            qcar::catch_termination_signals();
            std::string log;
            const int rc = qcar::run_report(*dir, log, *html);
            std::fputs(log.c_str(), rc == 0 ? stdout : stderr);
            return rc == 0 ? 0 : rc == 2 ? kExitBadInput : rc > 128 ? rc : qcar::kExitFailed;
          }};
}

}  // namespace qcar::cli
