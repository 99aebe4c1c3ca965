// The process main shared by qcar-plant, qcar-controller and qcar-actuator
// (docs/protocol.md, "Participant life cycle"):
//   1. join the domain on the loopback configuration (or --dds-config);
//   2. wait for the run configuration of run --run NAME (--config-timeout);
//   3. build the component from it, wait until the writers are matched,
//      announce READY;
//   4. act on step grants addressed to the role, each on the input sample
//      the grant names, until ACTION_END; then report EXITING and exit 0.
// Exits by itself with an error when the orchestrator disappears (its grant
// writer unmatches) or no grant arrives within --grant-timeout.
// Exit codes: 0 done, 1 failure (reported as STATE_ERROR), 2 bad input,
// 128+signal when interrupted.
#pragma once

#include <cstdint>

namespace qcar::dds {

int participant_main(int32_t role, int argc, char** argv);

// qcar-link: the same life cycle for a relay of the sensor or the command
// link (run.wall_clock_links = "qcar-link"); it serves until ACTION_END.
int link_main(int argc, char** argv);

}  // namespace qcar::dds
