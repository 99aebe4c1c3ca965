// `qcar paper`: everything the paper shows, and the experiments beyond it,
// from one command. Runs the four cases, the Figure 9 sweep, a
// delay-mismatch sweep and a jitter sweep, computes the margins, writes
// OUT/summary.md, and draws every figure with the report script.
#pragma once

#include <string>

#include "studies/sweep.hpp"

namespace qcar {

struct PaperOptions {
  std::string scenario_path;  // empty: the built-in defaults, which are the paper's
  std::vector<std::string> overrides;
  std::string out_dir;
  int jobs = 2;
};

// Returns the process exit code (0, or the report script's failure).
int run_paper(const PaperOptions& options, const SweepRunner& runner);

// The report script: $QCAR_REPORT_SCRIPT, the source tree's, or the installed one.
std::string report_script_path();

// Runs the report script on DIR; returns its exit code, its output in `log`.
// html: the static page of qcar_report_html.py (a run or a sweep) instead of the PNGs.
int run_report(const std::string& dir, std::string& log, bool html = false);

}  // namespace qcar
