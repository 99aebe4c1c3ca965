#include "dds/grant_server.hpp"

#include <algorithm>
#include <cstdio>
#include <mutex>

#include "common/errors.hpp"

namespace qcar::dds {
namespace {

// Sets, and on leaving removes, the data-available listener of readers;
// removing one waits for a callback in progress.
class ListenerScope {
 public:
  ListenerScope(void* node, dds_on_data_available_fn callback, std::vector<dds_entity_t> readers)
      : readers_(std::move(readers)) {
    dds_listener_t* listener = dds_create_listener(node);
    dds_lset_data_available(listener, callback);
    for (dds_entity_t r : readers_) check(dds_set_listener(r, listener), "dds_set_listener");
    dds_delete_listener(listener);
  }
  ~ListenerScope() {
    for (dds_entity_t r : readers_) dds_set_listener(r, nullptr);
  }
  ListenerScope(const ListenerScope&) = delete;
  ListenerScope& operator=(const ListenerScope&) = delete;

 private:
  std::vector<dds_entity_t> readers_;
};

}  // namespace

dds_duration_t GrantServer::grant_timeout() const {
  return static_cast<dds_duration_t>(options_.grant_timeout_s * 1e9);
}

void GrantServer::serve() {
  const std::vector<dds_entity_t> readers = listened_readers();
  for (dds_entity_t r : readers) waiter_.detach_data(r);
  {
    const std::lock_guard<std::mutex> lock(state_mutex_);
    last_activity_ = dds_time();
  }
  const ListenerScope listening(this, &GrantServer::on_data_available, readers);
  on_data_available(0, this);  // what arrived before the listeners
  for (;;) {
    dds_time_t deadline = 0;
    bool recheck = false, parked = false, unparked = false;
    int64_t last = -1;
    {
      const std::lock_guard<std::mutex> lock(state_mutex_);
      if (failure_) {
        send_records_now();  // the rows before the failure are the orchestrator's to record
        std::rethrow_exception(failure_);
      }
      if (ended_) {
        send_records_now();
        return;
      }
      deadline = last_activity_ + grant_timeout();
      recheck = recheck_matches_;
      last = last_step_;
      if (!parked_.empty()) {
        unparked = parked_.retry();
        parked = !unparked;
        if (unparked) last_activity_ = dds_time();
      }
    }
    if (unparked) {  // carry on with the grants that waited behind it
      on_data_available(0, this);
      continue;
    }
    if (parked) {  // the readers have not acknowledged enough yet: retry shortly
      if (dds_time() >= deadline) {
        char what[160];
        std::snprintf(what, sizeof what,
                      "could not publish the output of step %lld for %.3g s: its readers do not acknowledge",
                      static_cast<long long>(last), options_.grant_timeout_s);
        throw RunAborted(what);
      }
      wake_by(std::min<dds_time_t>(deadline, dds_time() + DDS_MSECS(1)));
      continue;
    }
    if (recheck) {
      await_matches();  // here, not in the listener: matching needs the receive thread
      {
        const std::lock_guard<std::mutex> lock(state_mutex_);
        recheck_matches_ = false;
        matches_rechecked_ = true;
      }
      on_data_available(0, this);
      continue;
    }
    if (dds_time() >= deadline) {
      char what[96];
      std::snprintf(what, sizeof what, "after %.3g s without a step grant (last step %lld)",
                    options_.grant_timeout_s, static_cast<long long>(last));
      throw RunAborted(what);
    }
    wake_by(deadline);
  }
}

void GrantServer::on_data_available(dds_entity_t, void* arg) {
  GrantServer& node = *static_cast<GrantServer*>(arg);
  const std::lock_guard<std::mutex> lock(node.state_mutex_);
  if (node.failure_ || node.ended_) return;
  try {
    node.act_while_ready();
    node.send_records_if_due();
  } catch (...) {
    node.failure_ = std::current_exception();
  }
  // A write parked here is the node thread's to retry: wake it, or it sleeps
  // to the next grant, and after the last one to the grant timeout.
  if (node.failure_ || node.ended_ || !node.parked_.empty()) dds_set_guardcondition(node.guard_, true);
}

bool GrantServer::may_write() {
  if (!matches_rechecked_ && !matched()) {
    recheck_matches_ = true;
    dds_set_guardcondition(guard_, true);
    return false;
  }
  matches_rechecked_ = true;
  return true;
}

}  // namespace qcar::dds
