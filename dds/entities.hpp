// The Cyclone DDS C API behind owning handles and bounded waits:
//   - DdsError: a failing call, named, with dds_strretcode(-rc);
//   - RunPartition: one run's share of the process's DDS participant (its
//     own publisher and subscriber in its partition, its topics and guard
//     conditions, all deleted with it), on a domain created with the
//     first RunPartition's configuration;
//   - Waiter: a waitset whose every wait has a deadline;
//   - take_all(): drains a reader through a loan;
//   - the matched counts, and GUIDs as the statuses carry them.
#pragma once

#include <dds/dds.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "common/errors.hpp"

namespace qcar::dds {

class DdsError : public Error {
 public:
  DdsError(const std::string& call, dds_return_t rc);
};

dds_return_t check(dds_return_t rc, const char* call);

class RunPartition {
 public:
  RunPartition(dds_domainid_t domain, const std::string& config, const std::string& partition);
  ~RunPartition();
  RunPartition(const RunPartition&) = delete;
  RunPartition& operator=(const RunPartition&) = delete;

  dds_entity_t dds_participant() const { return participant_; }  // the process's, shared

  dds_entity_t topic(const dds_topic_descriptor_t* type, const char* name);
  dds_entity_t guard_condition();
  dds_entity_t writer(dds_entity_t topic, const dds_qos_t* qos);
  dds_entity_t reader(dds_entity_t topic, const dds_qos_t* qos);
  // An entity a run can do without (in a secure run whose permissions
  // predate its topic, even the topic may be refused): the entity, or -1
  // once `refused` has been told why.
  dds_entity_t optional_writer(const dds_topic_descriptor_t* type, const char* name, const dds_qos_t* qos,
                               const std::function<void(const char* why)>& refused);
  dds_entity_t optional_reader(dds_entity_t topic, const dds_qos_t* qos,
                               const std::function<void(const char* why)>& refused);

 private:
  // The process's one DDS participant and its domain, deleted with the last
  // RunPartition (left to Cyclone's exit handler, the domain's teardown
  // crashed now and then in the "gc" thread).
  std::shared_ptr<const dds_entity_t> shared_;
  dds_entity_t participant_ = 0;
  dds_entity_t publisher_ = 0;
  dds_entity_t subscriber_ = 0;
  std::vector<dds_entity_t> owned_;  // topics and guard conditions
};

// Waits on a waitset; every attached entity is named by a token.
class Waiter {
 public:
  explicit Waiter(const RunPartition& partition);
  ~Waiter();
  Waiter(const Waiter&) = delete;
  Waiter& operator=(const Waiter&) = delete;

  void attach_data(dds_entity_t reader);                   // any sample state
  void detach_data(dds_entity_t reader);                   // what attach_data(reader) attached
  void attach_status(dds_entity_t entity, uint32_t mask);  // e.g. DDS_SUBSCRIPTION_MATCHED_STATUS
  void attach_guard(dds_entity_t guard);
  // Blocks until something triggers or the relative timeout passes; the
  // callers check what they wait for themselves.
  void wait(dds_duration_t timeout);

 private:
  dds_entity_t waitset_;
  std::vector<dds_entity_t> conditions_;
};

namespace detail {
// Calls f for each valid sample that `get` (dds_take, or a read of the
// samples not read yet) loans, in batches until none is left.
template <typename T, typename Get, typename F>
void each_loaned(dds_entity_t reader, Get&& get, const char* call, F&& f) {
  constexpr int kBatch = 64;
  void* samples[kBatch];
  dds_sample_info_t infos[kBatch];
  for (;;) {
    samples[0] = nullptr;  // loan
    const dds_return_t n = get(samples, infos, kBatch);
    check(n, call);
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
}  // namespace detail

// Takes every available sample of type T, calling f for each valid one.
template <typename T, typename F>
void take_all(dds_entity_t reader, F&& f) {
  detail::each_loaned<T>(
      reader, [reader](void** s, dds_sample_info_t* i, int n) { return dds_take(reader, s, i, n, n); }, "dds_take",
      std::forward<F>(f));
}

// Reads, without taking, every sample of type T not read before: for a
// thread that must look at a reader another thread takes from.
template <typename T, typename F>
void read_unread(dds_entity_t reader, F&& f) {
  detail::each_loaned<T>(
      reader,
      [reader](void** s, dds_sample_info_t* i, int n) {
        return dds_read_mask(reader, s, i, n, n, DDS_NOT_READ_SAMPLE_STATE);
      },
      "dds_read_mask", std::forward<F>(f));
}

int32_t publication_matched(dds_entity_t writer);
int32_t subscription_matched(dds_entity_t reader);
// Wall clock, ns since the epoch, as carried in send_time_ns.
inline int64_t wall_clock_ns() { return dds_time(); }

}  // namespace qcar::dds
