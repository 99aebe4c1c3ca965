// `qcar run`: the lockstep loop over DDS. Publishes the run configuration,
// starts qcar-plant, qcar-controller and qcar-actuator (unless attaching to
// participants started elsewhere), waits until all are ready, runs,
// records, and shuts everything down. The recorded results are those of
// `qcar simulate`, plus wall-clock sections in summary.json.
#pragma once

#include <string>

#include "common/scenario.hpp"
#include "dds/dds_transport.hpp"
#include "orchestrator/recorder.hpp"

namespace qcar::dds {

struct RunRequest {
  DistributedOptions dds;
  bool attach = false;
  std::string out_dir;
  double progress_interval_s = 0;  // without a terminal: a progress line this often (0: none)
};

struct DistributedResult {
  RunSummary summary;
  int signal = 0;  // SIGINT/SIGTERM that stopped the run, or 0
};

DistributedResult run_distributed(const Scenario& scenario, RunRequest request);

}  // namespace qcar::dds
