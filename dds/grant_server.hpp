// How a component serves its grants, whatever its types: the steps are
// taken in Cyclone's receive thread, in the data-available listeners of its
// readers, so that each hop of a step costs one thread hand-off fewer. The
// node's own thread only watches signals, the orchestrator leaving and the
// grant timeout, finishes what a listener cannot do there (re-checking
// matches, a write that has to wait: ParkedWrites), and reports what the
// listeners ended with. dds/component_node.hpp derives from it.
#pragma once

#include <exception>
#include <vector>

#include "dds/node_flow.hpp"
#include "dds/participant.hpp"

namespace qcar::dds {

class GrantServer : public Participant {
 protected:
  using Participant::Participant;

  // Until ACTION_END, or the failure a listener ended with.
  void serve() final;

  // In a listener, with state_mutex_ held: takes what has arrived and acts
  // on every grant that is ready; sets ended_ at ACTION_END.
  virtual void act_while_ready() = 0;
  // After act_while_ready(), and on the way out (state_mutex_ held).
  virtual void send_records_if_due() = 0;
  virtual void send_records_now() = 0;
  // The readers whose data wake the listener.
  virtual std::vector<dds_entity_t> listened_readers() const = 0;
  // Whether the protocol's readers and writers have matched ours.
  virtual bool matched() = 0;

  // The first write checks the matches again: a stale reader (another
  // run's process in the partition) may have counted at READY and left.
  // false: serve() re-checks them (that needs the receive thread) and
  // calls the listener again. state_mutex_ held.
  bool may_write();

  // Shared by the listeners and serve(), under state_mutex_.
  bool ended_ = false;
  dds_time_t last_activity_ = 0;
  ParkedWrites parked_;  // writes the histories could not take yet

 private:
  static void on_data_available(dds_entity_t, void* arg);
  dds_duration_t grant_timeout() const;

  bool recheck_matches_ = false, matches_rechecked_ = false;
  std::exception_ptr failure_;
};

}  // namespace qcar::dds
