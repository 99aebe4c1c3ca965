// Which Cyclone DDS configuration a process runs on, and the QoS of each
// topic role. With none given, every qcar process uses the compiled-in
// loopback configuration (interface lo, no multicast, unicast peer
// 127.0.0.1): without one Cyclone would multicast on the real interface.
#pragma once

#include <dds/dds.h>

#include <memory>
#include <string>

namespace qcar::dds {

// The compiled-in default: interface lo, no multicast, unicast peer
// 127.0.0.1, automatic participant index, 1 s participant lease.
const char* loopback_config_xml();

// Which configuration to use: the option if given, else $QCAR_DDS_CONFIG,
// else the loopback default. A path becomes a file:// URI.
std::string select_config(const std::string& option);

// `config` with its participant lease set to lease_s (> 0); 0: unchanged (the
// compiled-in default is 1 s). How long a silent participant still counts
// as alive: docs/protocol.md, "Lease".
std::string with_lease(const std::string& config, double lease_s);

// `config` with Cyclone's write batching: a write waits in its writer's
// packet until dds_write_flush(writer) (the orchestrator's grants, a batch
// per role in one packet).
std::string with_write_batching(const std::string& config);

// DDS Security (authentication, access control, encryption): `config`
// (as select_config gives it) with a Security section for one identity of
// the PKI that deploy/security/make-pki.sh writes into `dir`: "orchestrator",
// "plant", "controller", "actuator" or "link". `dir` empty: `config`
// unchanged. Throws InputError naming a missing file.
std::string secured_config(const std::string& config, const std::string& dir, const std::string& identity);

// Partition that isolates one run: "qcar.<run name>".
std::string partition_for(const std::string& run_name);

struct QosDeleter {
  void operator()(dds_qos_t* q) const { dds_delete_qos(q); }
};
using Qos = std::unique_ptr<dds_qos_t, QosDeleter>;

Qos lockstep_qos();    // reliable, keep-all, volatile
// The same for a writer whose write must not block (a component's, which
// writes in the receive thread: ParkedWrites, dds/grant_server.hpp).
Qos nonblocking_lockstep_qos();
Qos run_config_qos();  // reliable, transient-local, keep-last 1
// The wire protocol's version (docs/protocol.md, "Versions"). The
// orchestrator's run-configuration writer carries it in its user data as
// "qcar.protocol=N"; a participant of another version refuses the run.
inline constexpr int kWireProtocol = 1;
inline constexpr const char* kProtocolUserDataPrefix = "qcar.protocol=";
Qos run_config_writer_qos();  // run_config_qos() with the version in its user data
Qos status_qos();      // reliable, transient-local, keep-all (bounded durability history)

}  // namespace qcar::dds
