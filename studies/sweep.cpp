// A sweep's execution: its runs, several at a time, and --resume.
#include "studies/sweep.hpp"

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <mutex>
#include <thread>

#include "common/errors.hpp"
#include "common/termination.hpp"
#include "common/text_file.hpp"
#include "results/output_dir.hpp"
#include "results/progress.hpp"
#include "studies/sweep_table.hpp"

namespace qcar {
namespace {

using namespace sweep_table;  // NOLINT: this file's vocabulary

// Runs every point whose row is empty; `kept` rows stay as they are. A row
// is its status and results, without the varied values (sweep_csv() adds them).
SweepResult execute_sweep(const SweepOptions& options, const CrossProduct& points,
                          const SweepRunner& runner, std::vector<std::string> rows, std::size_t kept) {
  QCAR_DEMAND(rows.size() == points.size());
  std::error_code ec;
  std::filesystem::create_directories(options.out_dir + "/runs", ec);
  if (ec) throw OutputError("--out " + options.out_dir + ": cannot create runs/: " + ec.message());
  // The plan and every row, pending, before the first run.
  write_file_atomically(options.out_dir, "sweep.csv", sweep_csv(options, points, rows));

  std::vector<std::size_t> todo;
  for (std::size_t i : runs_of(options.shard, points.size()))
    if (rows[i].empty()) todo.push_back(i);
  std::atomic<std::size_t> next{0}, done{0};
  std::mutex progress_mutex;
  Progress bar(static_cast<std::int64_t>(todo.size()), "runs",
               options.progress ? Progress::Style::kBar : Progress::Style::kNone);
  auto worker = [&] {
    for (std::size_t t = next++; t < todo.size() && terminating_signal() == 0; t = next++) {
      const std::size_t i = todo[t];
      const std::string run_dir = run_dir_name(i);
      auto overrides = options.base_overrides;
      const SweepPoint point = points[i];
      overrides.insert(overrides.end(), point.overrides.begin(), point.overrides.end());
      try {
        const Scenario scenario = load_scenario(options.scenario_path, overrides);
        const RunSummary summary = runner(scenario, options.out_dir + "/" + run_dir);
        // One line per row: the full error, with logs, is in the run's summary.json.
        const std::string first_line = summary.error.substr(0, summary.error.find('\n'));
        const std::string status = summary.signal != 0      ? "interrupted"
                                   : !summary.complete       ? "failed: " + first_line
                                   : summary.outcome.diverged ? "diverged"
                                                              : "ok";
        rows[i] = result_row(&scenario, &summary, status, run_dir);
      } catch (const InputError& e) {
        rows[i] = result_row(nullptr, nullptr, std::string("invalid: ") + e.what(), run_dir);
      } catch (const std::exception& e) {
        rows[i] = result_row(nullptr, nullptr, std::string("failed: ") + e.what(), run_dir);
      }
      std::lock_guard<std::mutex> lock(progress_mutex);
      bar.update(++done);
    }
  };
  std::vector<std::thread> threads;
  for (int j = 0; j < std::max(1, options.jobs); ++j) threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  bar.finish(static_cast<std::int64_t>(done));

  SweepResult result;
  result.resumed = kept;
  result.signal = terminating_signal();
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (!options.shard.contains(i)) continue;
    tally(result, row_outcome(rows[i]));  // run now or kept
  }
  write_file_atomically(options.out_dir, "sweep.csv", sweep_csv(options, points, rows));
  return result;
}

}  // namespace

SweepResult run_sweep(SweepOptions options, const SweepRunner& runner) {
  if (options.axes.empty())
    for (const auto& v : options.varies) options.axes.push_back(parse_vary(v));
  const CrossProduct points(options.axes);  // refused before anything is written
  // The base must be valid on its own: a broken file is an input error, not a row.
  const Scenario base = load_scenario(options.scenario_path, options.base_overrides);
  const OutputDirectory directory(options.out_dir);
  write_file_atomically(options.out_dir, kPlanFile,
                        plan_json(options, to_toml(base.values), sweep_data_files(options, base)));
  return execute_sweep(options, points, runner, std::vector<std::string>(points.size()), 0);
}

SweepResult resume_sweep(const std::string& out_dir, int jobs, bool progress, const SweepRunner& runner) {
  Plan plan = read_plan(out_dir, "--resume");
  const OutputDirectory directory(out_dir);
  SweepOptions& options = plan.options;
  options.jobs = jobs;
  options.progress = progress;
  const Scenario base = load_scenario(options.scenario_path, options.base_overrides);
  if (to_toml(base.values) != plan.base_toml)
    throw InputError("--resume " + out_dir + ": the scenario " + options.scenario_path +
                     " has changed since the sweep started; its runs would not belong together");
  if (plan.data_files) {
    const std::string changed = data_files_difference(*plan.data_files, sweep_data_files(options, base));
    if (!changed.empty())
      throw InputError("--resume " + out_dir + ": " + changed +
                       " has changed since the sweep started; its runs would not belong together");
  }
  const CrossProduct points(options.axes);
  // The rows already done, from the last sweep.csv: one line per run of the shard.
  const std::vector<std::size_t> mine = runs_of(options.shard, points.size());
  const std::vector<std::string> written = read_rows(out_dir, options, points, mine, "--resume");
  std::vector<std::string> rows(points.size());
  std::size_t kept = 0;
  for (std::size_t m = 0; m < mine.size(); ++m) {
    if (!is_done(row_outcome(written[m]))) continue;
    rows[mine[m]] = written[m];
    ++kept;
  }
  return execute_sweep(options, points, runner, std::move(rows), kept);
}

}  // namespace qcar
