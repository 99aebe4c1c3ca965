// `qcar sweep`: the cross product of varied keys, each combination one run,
// several at a time. A combination that is invalid, fails or diverges is a
// row with its status; it never stops the sweep.
//
// OUT is the sweep's (orchestrator/output_dir.hpp). OUT/sweep.json holds the
// plan (scenario, --set, --vary) and OUT/sweep.csv always has one row per
// planned run, written before the first run and again at the end: "pending"
// until a run is done, then "ok", "diverged", "invalid: ...", "failed: ..."
// or "interrupted". A terminating signal lets the runs in progress stop
// cleanly and starts no others; --resume then runs only the runs that are
// not ok, diverged or invalid, and the result equals an uninterrupted sweep.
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
#include "orchestrator/recorder.hpp"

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

std::vector<SweepPoint> cross_product(const std::vector<SweepAxis>& axes);

// Runs one resolved scenario into a directory and returns its summary.
using SweepRunner = std::function<RunSummary(const Scenario& scenario, const std::string& out_dir)>;

struct SweepOptions {
  std::string scenario_path;
  std::vector<std::string> base_overrides;
  std::vector<std::string> varies;  // the --vary texts, for the plan file
  std::vector<SweepAxis> axes;      // parsed from `varies`
  std::string out_dir;
  int jobs = 2;
  bool progress = false;  // draw a progress bar with ETA on stderr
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

}  // namespace qcar
