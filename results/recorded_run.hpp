// `qcar simulate`: the lockstep loop over the in-process transport,
// recorded to a directory. Errors during the run are caught and recorded
// (summary.json "complete": false with the reason); rows already recorded
// are kept. A terminating signal (common/termination.hpp, once the program
// catches them) ends the run after the current row in the same way.
#pragma once

#include <functional>

#include <string>
#include <vector>

#include "common/scenario.hpp"
#include "engine/lockstep.hpp"
#include "results/progress.hpp"
#include "results/recorder.hpp"

namespace qcar {

// The lockstep loop over any transport, watched in this order by the
// effective delay, the check for a terminating signal, `recorder`,
// `progress` (if given) and `observers`. An exception from the transport or
// an observer ends the run as incomplete; it is not rethrown. The stability
// analysis is the caller's, after its transport is done: participants must
// not wait for it (they gave up after 25 s on a long one).
RunSummary execute_run(const Scenario& scenario, LockstepTransport& transport, RunRecorder& recorder,
                       Progress* progress = nullptr, const std::vector<LockstepObserver*>& observers = {});

// summary.stability, after the run. A terminating signal during the
// analysis ends it at once: the run is then incomplete (not everything asked
// for was done), interrupted by that signal, with every row kept.
void analyse_after_run(const Scenario& scenario, RunSummary& summary);

RunSummary simulate_in_process(const Scenario& scenario, const std::string& out_dir);

// A few lines for people: case, metrics, stability, divergence.
std::string human_summary(const Scenario& scenario, const RunSummary& summary);

}  // namespace qcar
