// A sweep directory's files, shared by the sweep's execution (sweep.cpp)
// and its merge (sweep_merge.cpp): the plan, sweep.json, and the table,
// sweep.csv, whose rows hold each run's status and results.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "common/scenario.hpp"
#include "results/recorder.hpp"
#include "studies/sweep.hpp"

namespace qcar::sweep_table {

inline constexpr const char* kPlanFile = "sweep.json";

// "K/N".
std::string shard_name(const SweepShard& s);
// Run i's directory inside the sweep's: "runs/0012".
std::string run_dir_name(std::size_t i);
// The indices of the runs in `shard`, of `runs` in all, in order.
std::vector<std::size_t> runs_of(const SweepShard& shard, std::size_t runs);

// A run's row without its varied values: its status, then its results from
// `s` (none when `s` or `scenario` is null), then its directory.
std::string result_row(const Scenario* scenario, const RunSummary* s, const std::string& status,
                       const std::string& run_dir);

// What a row's status says of its run.
enum class Outcome { kOk, kFailed, kDiverged, kInvalid, kNotDone };
// A row's outcome, from its status; an empty row never started.
Outcome row_outcome(const std::string& row);
// A run that --resume keeps: it is done and would come out the same.
bool is_done(Outcome o);
// Counts one run of `o` into `result`.
void tally(SweepResult& result, Outcome o);

// A data file a sweep's runs read (road.file, network.*.trace), by its key,
// its path as resolved and its content's fnv1a64. The scenario names only
// the path: a file edited since the sweep started gives its runs other
// results, so --resume and --merge compare the contents too.
struct SweepDataFile {
  std::string key, path, fnv1a64;
};
// Those of the base scenario and of each value of a varied path key, in
// (key, path) order. A value that does not load is left out: its runs are
// invalid, and their rows say why.
std::vector<SweepDataFile> sweep_data_files(const SweepOptions& o, const Scenario& base);
// "" when `now` reads what `then` did; else the first file that differs,
// in words ("road.file /data/road.csv").
std::string data_files_difference(const std::vector<SweepDataFile>& then, const std::vector<SweepDataFile>& now);

std::string plan_json(const SweepOptions& o, const std::string& base_toml, const std::vector<SweepDataFile>& files);

// A sweep directory's plan, as sweep.json holds it.
struct Plan {
  SweepOptions options;
  std::string base_toml;
  // Absent in a plan written before qcar compared the contents.
  std::optional<std::vector<SweepDataFile>> data_files;
};
// InputError, naming `flag` ("--resume", "--merge"), when DIR has no
// readable plan.
Plan read_plan(const std::string& dir, const std::string& flag);

// The rows of DIR/sweep.csv, without their varied values, one per run of
// `mine` (the shard's runs, in order; empty for a row not written yet).
// InputError naming the file and line for a header that is not this
// sweep's, a row torn or edited, or a row too many.
std::vector<std::string> read_rows(const std::string& dir, const SweepOptions& options, const CrossProduct& points,
                                   const std::vector<std::size_t>& mine, const std::string& flag);
// One row per planned run of the shard, in combination order; an empty row
// is pending.
std::string sweep_csv(const SweepOptions& options, const CrossProduct& points, const std::vector<std::string>& rows);

}  // namespace qcar::sweep_table
