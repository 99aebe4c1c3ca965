// `qcar sweep`: the cross product of varied keys, each combination one run,
// several at a time. A combination that is invalid, fails or diverges is a
// row with its status; it never stops the sweep.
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
  std::vector<SweepAxis> axes;
  std::string out_dir;
  int jobs = 2;
  bool progress = false;  // draw a progress bar with ETA on stderr
};

struct SweepResult {
  std::size_t runs = 0, failed = 0, diverged = 0;
};

// Writes OUT/sweep.csv (rows in combination order) and OUT/runs/NNNN/.
SweepResult run_sweep(const SweepOptions& options, const SweepRunner& runner);

}  // namespace qcar
