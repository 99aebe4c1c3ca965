// What a DDS process knows of itself and of the processes it runs with:
// its host name, whether a lost peer on this host is still alive, and a
// bounded way out of DDS.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <string>

namespace qcar::dds {

std::string host_name();

// What a lost participant on this host is doing: "alive, pid N, stopped"
// or "alive, pid N, running"; empty when it is gone or on another host.
std::string describe_if_alive(const std::string& host, std::int64_t pid);
// Whether the process `pid` on `host` is known to have ended: `host` is
// this host, and the pid is gone or a zombie. False when it cannot be known
// (another host).
bool known_dead(const std::string& host, std::int64_t pid);

// How long leaving DDS may take before leave_dds_within() gives up.
inline constexpr std::chrono::seconds kTeardownDeadline{5};

// Runs `teardown` (deleting the process's DDS entities). Cyclone stops its
// receive threads by sending a packet to their own sockets; when the network
// interface has gone, that packet never arrives and the deletion blocks for
// ever. So if `teardown` has not returned within `deadline`, this says why
// on stderr and ends the process with `exit_code`, the outcome already
// decided and reported. `teardown` must not throw.
void leave_dds_within(std::chrono::seconds deadline, const std::string& program, int exit_code,
                      const std::function<void()>& teardown);

}  // namespace qcar::dds
