// Thin C++ layer over the Cyclone DDS C API, shared by the nodes and the
// orchestrator:
//   - DdsError: a failing call, named, with dds_strretcode(-rc);
//   - Participant: the one owning handle (dds_delete frees its children),
//     created on the project's loopback configuration unless another is given;
//   - one QoS function per topic role;
//   - Waiter: a waitset whose wait always has a deadline;
//   - take_all(): drains a reader through a loan.
#pragma once

#include <dds/dds.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "qcar.h"

namespace qcar::dds {

class DdsError : public std::runtime_error {
 public:
  DdsError(const std::string& call, dds_return_t rc);
};

dds_return_t check(dds_return_t rc, const char* call);

// Topic names; the type names are what idlc gives them (qcar::RunConfig, ...).
inline constexpr const char* kRunConfigTopic = "qcar_run_config";
// One grant topic per role, so that a grant wakes only the process it is for.
// "qcar_grant_plant", "qcar_grant_controller", "qcar_grant_actuator",
// "qcar_grant_sensor_link", "qcar_grant_command_link".
const char* step_grant_topic(int32_t role);
inline constexpr const char* kSensorTopic = "qcar_sensor";
inline constexpr const char* kForceCommandTopic = "qcar_force_command";
inline constexpr const char* kAppliedForceTopic = "qcar_applied_force";
// What the qcar-link relays republish, for the receiving role to read instead.
inline constexpr const char* kSensorDeliveredTopic = "qcar_sensor_delivered";
inline constexpr const char* kForceCommandDeliveredTopic = "qcar_force_command_delivered";
inline constexpr const char* kStatusTopic = "qcar_status";
inline constexpr const char* kProgressTopic = "qcar_progress";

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

// What a lost participant on this host is doing: "alive, pid N, stopped"
// or "alive, pid N, running"; empty when it is gone or on another host.
std::string describe_if_alive(const std::string& host, std::int64_t pid);

// DDS Security (authentication, access control, encryption): `config`
// (as select_config gives it) with a Security section for one identity of
// the PKI that deploy/security/make-pki.sh writes into `dir`: "orchestrator",
// "plant", "controller", "actuator" or "link". `dir` empty: `config`
// unchanged. Throws InputError naming a missing file.
std::string secured_config(const std::string& config, const std::string& dir, const std::string& identity);

// A participant's 16-byte GUID as 32 hex digits, as ParticipantStatus.guid
// and summary.json give it; a matched endpoint's participant_key compares
// equal to its participant's status GUID.
std::string hex_guid(const std::uint8_t* v);

// Partition that isolates one run: "qcar.<run name>".
std::string partition_for(const std::string& run_name);

struct QosDeleter {
  void operator()(dds_qos_t* q) const { dds_delete_qos(q); }
};
using Qos = std::unique_ptr<dds_qos_t, QosDeleter>;

Qos lockstep_qos();    // reliable, keep-all, volatile
Qos run_config_qos();  // reliable, transient-local, keep-last 1
Qos status_qos();      // reliable, transient-local, keep-all (bounded durability history)
Qos partition_qos(const std::string& partition);

class Participant {
 public:
  Participant(dds_domainid_t domain, const std::string& config, const std::string& partition);
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  dds_entity_t handle() const { return participant_; }

  dds_entity_t topic(const dds_topic_descriptor_t* type, const char* name);
  dds_entity_t writer(dds_entity_t topic, const dds_qos_t* qos);
  dds_entity_t reader(dds_entity_t topic, const dds_qos_t* qos);

 private:
  // The domain this process created, shared by its participants and deleted
  // with the last: left to Cyclone's exit handler, its teardown crashed now
  // and then in the "gc" thread.
  std::shared_ptr<dds_entity_t> domain_;
  dds_entity_t participant_ = 0;
  dds_entity_t publisher_ = 0;
  dds_entity_t subscriber_ = 0;
};

// Waits on a waitset; every attached entity is named by a token.
class Waiter {
 public:
  explicit Waiter(const Participant& participant);
  ~Waiter();
  Waiter(const Waiter&) = delete;
  Waiter& operator=(const Waiter&) = delete;

  void attach_data(dds_entity_t reader);                      // any sample state
  void detach_data(dds_entity_t reader);                      // what attach_data(reader) attached
  void attach_status(dds_entity_t entity, uint32_t mask);     // e.g. DDS_SUBSCRIPTION_MATCHED_STATUS
  void attach_guard(dds_entity_t guard);
  // Blocks until something triggers or the relative timeout passes; returns
  // false on timeout.
  bool wait(dds_duration_t timeout);

 private:
  dds_entity_t waitset_;
  std::vector<dds_entity_t> conditions_;
};

// Takes every available sample of type T, calling f for each valid one.
template <typename T, typename F>
void take_all(dds_entity_t reader, F&& f) {
  constexpr int kBatch = 64;
  void* samples[kBatch];
  dds_sample_info_t infos[kBatch];
  for (;;) {
    samples[0] = nullptr;  // loan
    const dds_return_t n = dds_take(reader, samples, infos, kBatch, kBatch);
    check(n, "dds_take");
    // Returned even when f throws (a rejected sample ends the run).
    struct Loan {
      dds_entity_t reader;
      void** samples;
      dds_return_t n;
      ~Loan() {
        if (n > 0) dds_return_loan(reader, samples, n);
      }
    } loan{reader, samples, n};
    for (dds_return_t i = 0; i < n; ++i)
      if (infos[i].valid_data) f(*static_cast<const T*>(samples[i]), infos[i]);
    if (n < kBatch) return;
  }
}

// The first non-finite value of a sample, as "state[2] = nan"; empty when all are finite.
std::string first_non_finite(const qcar_SensorSample& s);
std::string first_non_finite(const qcar_ForceSample& s);

int32_t publication_matched(dds_entity_t writer);
int32_t subscription_matched(dds_entity_t reader);

// Wall clock, ns since the epoch, as carried in send_time_ns.
inline int64_t wall_clock_ns() { return dds_time(); }

std::string host_name();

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
