// `qcar sweep`: the cross product of varied keys, each combination one run,
// several at a time. A combination that is invalid, fails or diverges is a
// row with its status; it never stops the sweep.
//
// OUT is the sweep's (results/output_dir.hpp). OUT/sweep.json holds the
// plan (scenario, --set, --vary) and OUT/sweep.csv always has one row per
// planned run, written before the first run and again at the end: "pending"
// until a run is done, then "ok", "diverged", "invalid: ...", "failed: ..."
// or "interrupted". A terminating signal lets the runs in progress stop
// cleanly and starts no others; --resume then runs only the runs that are
// not ok, diverged or invalid, and the result equals an uninterrupted sweep.
//
// --shard K/N runs slice K (from 0, as SLURM_ARRAY_TASK_ID) of N: the runs
// whose index i has i mod N = K, with their index, directory name and seed
// as in the whole sweep; its sweep.csv has only those rows. --merge then
// assembles OUT/sweep.csv, byte for byte the whole sweep's, from the N
// shard directories, and moves their runs into OUT/runs/.
//
// A --vary takes one of:
//   KEY=START:STOP:STEP    numbers START, START+STEP, ... up to STOP inclusive
//   KEY=V1,V2,...          a list, each value read as by --set
//   KEY1,KEY2=...          several keys that take the same values together
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "common/scenario.hpp"
#include "results/recorder.hpp"

namespace qcar {

// Keys varied together; each tuple holds one value (as text, for --set) per key.
struct SweepAxis {
  std::vector<std::string> keys;
  std::vector<std::vector<std::string>> tuples;
};

// Throws InputError naming the --vary that is malformed or has an unknown key.
SweepAxis parse_vary(const std::string& text);

struct SweepPoint {
  std::vector<std::string> overrides;  // key=value, one per varied key
};

// A sweep plans at most this many runs, whatever its axes: the plan, the
// rows and sweep.csv stay within bounded memory.
inline constexpr std::size_t kMaxSweepRuns = 1'000'000;

// The combinations of the axes in order, the first axis varying slowest,
// each made when asked for: a plan holds its axes, not its points.
class CrossProduct {
 public:
  // InputError naming the product when it exceeds kMaxSweepRuns.
  explicit CrossProduct(std::vector<SweepAxis> axes);
  std::size_t size() const { return size_; }
  SweepPoint operator[](std::size_t i) const;

 private:
  std::vector<SweepAxis> axes_;
  std::size_t size_ = 1;
};

// Runs one resolved scenario into a directory and returns its summary.
using SweepRunner = std::function<RunSummary(const Scenario& scenario, const std::string& out_dir)>;

// Slice `index` of `count`: the runs i with i % count == index.
struct SweepShard {
  int index = 0;
  int count = 1;
  bool contains(std::size_t run) const { return static_cast<int>(run % static_cast<std::size_t>(count)) == index; }
};

// "K/N" with 0 <= K < N; InputError naming what is wrong otherwise.
SweepShard parse_shard(const std::string& text);

struct SweepOptions {
  std::string scenario_path;
  std::vector<std::string> base_overrides;
  std::vector<std::string> varies;  // the --vary texts, for the plan file
  std::vector<SweepAxis> axes;      // parsed from `varies`
  std::string out_dir;
  int jobs = 2;
  bool progress = false;  // draw a progress bar with ETA on stderr
  SweepShard shard;       // the whole sweep by default
};

struct SweepResult {
  std::size_t runs = 0, failed = 0, diverged = 0, invalid = 0;
  std::size_t not_done = 0;  // interrupted or never started
  std::size_t resumed = 0;   // with --resume: runs kept from before
  int signal = 0;            // the terminating signal that stopped the sweep, or 0
};

// Writes OUT/sweep.json, OUT/sweep.csv (rows in combination order) and
// OUT/runs/NNNN/. `options.axes` is parsed from `options.varies` when empty.
SweepResult run_sweep(SweepOptions options, const SweepRunner& runner);

// Reads the plan of the sweep in `out_dir` (InputError when there is none
// or it is unreadable) and completes it: the runs already ok, diverged or
// invalid are kept, the others run again.
SweepResult resume_sweep(const std::string& out_dir, int jobs, bool progress, const SweepRunner& runner);

// Assembles the sweep of the shard directories `shard_dirs` (one per slice
// K/N, each complete) into `out_dir`: sweep.json (the plan, unsharded),
// sweep.csv (byte for byte the unsharded sweep's) and runs/, moved there
// from the shards. InputError, before anything is written or moved, for a
// directory that is not a shard of the same sweep (the resolved scenario,
// --set, --vary and N must match), a slice given twice or missing; Error
// for a shard with runs not done. The result counts as the sweep's would.
SweepResult merge_sweeps(const std::vector<std::string>& shard_dirs, const std::string& out_dir);

}  // namespace qcar
