// `qcar run`: the lockstep loop over DDS. Publishes the run configuration,
// starts qcar-plant, qcar-controller and qcar-actuator (unless attaching to
// participants started elsewhere), waits until all are ready, runs,
// records, and shuts everything down. The recorded results are those of
// `qcar simulate`, plus wall-clock sections in summary.json.
#pragma once

#include <string>
#include <vector>

#include "common/scenario.hpp"
#include "orchestrator/dds_transport.hpp"
#include "results/recorder.hpp"

namespace qcar::orchestrator {

struct RunRequest {
  DistributedOptions dds;
  bool attach = false;
  std::string out_dir;
  double progress_interval_s = 0;  // without a terminal: a progress line this often (0: none)
  // Leaving DDS may take at most kTeardownDeadline; then the process exits
  // with the run's exit code (see leave_dds_within). Only for a process
  // that does this one run: a sweep's other runs would end with it.
  bool bounded_teardown = false;
  // --serve [ADDR:]PORT: a `qcar watch --serve` beside the run (its log:
  // logs/qcar-watch.log); after the run it serves the last state until
  // SIGINT, or for linger_s seconds when that is >= 0.
  std::string serve;
  double linger_s = -1;
  std::vector<std::string> allow_hosts;  // --allow-host, passed on to the watcher
};

struct DistributedResult {
  RunSummary summary;
  int signal = 0;  // SIGINT/SIGTERM that stopped the run, or 0
};

DistributedResult run_distributed(const Scenario& scenario, RunRequest request);

// qcar run's exit code for a result: 128+signal when stopped by one, else
// 0 when complete, else 1.
int exit_code(const DistributedResult& result);

}  // namespace qcar::orchestrator
