// `qcar watch`: follows a run over DDS from outside it. It reads only the
// run configuration and the orchestrator's qcar_progress topic, which no
// participant reads, so it can start and stop at any time without touching
// the run. On a terminal it redraws a progress bar with the step rate, the
// ETA and the latest metrics; elsewhere it prints a line every interval.
#pragma once

#include <cstdio>
#include <string>
#include <vector>

#include "dds/node_options.hpp"

namespace qcar::orchestrator {

struct WatchRequest : dds::DdsOptions {  // the domain, configuration and security; no lease of its own
  std::string run_name = "qcar";
  double timeout_s = 30;   // for the run to appear, and between two progress samples
  double interval_s = 1;   // without a terminal: a line this often
  // --serve [ADDR:]PORT: the live view in a browser instead (live_server.hpp);
  // empty: none. After the run's end it serves its last state until SIGINT,
  // or for linger_s seconds when that is >= 0.
  std::string serve;
  double linger_s = -1;
  std::vector<std::string> allow_hosts;  // --allow-host: more Host names the server answers
  // qcar run --serve's watcher: the pid of that qcar run, whose death (even
  // by SIGKILL) ends the watcher too, so that it never holds the port on
  // its own. 0: none.
  long exit_with_parent = 0;
};

// Exit codes: 0 the run completed, 1 it failed, or the orchestrator left or
// went silent, or no run appeared within the timeout; 128+N on signal N
// (with --serve: only while the run has not ended); 2 bad input (an address
// that cannot be listened on).
int watch_run(const WatchRequest& request, std::FILE* out);

}  // namespace qcar::orchestrator
