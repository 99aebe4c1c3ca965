// The handles behind qcar/participant.h's opaque types, and what the C
// API's files share (participant.cpp: the calls; callback_bindings.cpp:
// the callbacks as the generic node's bindings; config.cpp: the getters).
#pragma once

#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "common/scenario.hpp"
#include "dds/exit_counts.hpp"
#include "dds/node_options.hpp"
#include "dds/participant.hpp"
#include "qcar/participant.h"

struct qcar_config {
  qcar_participant* owner = nullptr;
  const qcar::Scenario* scenario = nullptr;
  std::string toml;  // qcar_config_scenario_toml(), made when first asked
};

struct qcar_participant {
  qcar_role role;
  std::thread::id owner = std::this_thread::get_id();
  qcar::dds::NodeOptions options;
  qcar_prepare_fn prepare = nullptr;
  void* prepare_user = nullptr;
  qcar_sample_fn sample = nullptr;
  qcar_advance_fn advance = nullptr;
  void* plant_user = nullptr;
  qcar_road_ahead_fn road_ahead = nullptr;
  void* road_ahead_user = nullptr;
  qcar_road_preview_fn road_preview = nullptr;
  void* road_preview_user = nullptr;
  qcar::dds::ExitCounts counts;  // set_count()
  qcar_state_step_fn state_step = nullptr;
  qcar_force_step_fn force_step = nullptr;
  void* step_user = nullptr;
  std::int64_t lead_steps = 0;
  qcar_force_consume_fn consume = nullptr;
  qcar_force_produce_fn produce = nullptr;
  void* pipeline_user = nullptr;
  bool running = false;
  double leave_within_s = 0;  // 0: never ends the process

  std::string error;                  // qcar_participant_error(), for the owner's thread
  std::string callback_error;         // set_error() and the getters, in the callbacks
  qcar_result last_result = QCAR_OK;  // of the last parse_args() or run()
  int exit_code = 0;                  // its exit code
  qcar_config config;

  std::mutex node_mutex;  // node and pending_interrupt: interrupt() comes from any thread
  qcar::dds::Participant* node = nullptr;
  int pending_interrupt = 0;
};

namespace qcar::participant_library {

// Whether this thread is in one of the caller's callbacks now: there
// qcar_participant_error() gives the callback's words (a getter's).
extern thread_local bool t_in_callback;
class InCallback {  // nests: act() of a pipelined actuator calls consume()
 public:
  InCallback() : was_(t_in_callback) { t_in_callback = true; }
  ~InCallback() { t_in_callback = was_; }
  InCallback(const InCallback&) = delete;
  InCallback& operator=(const InCallback&) = delete;

 private:
  bool was_;
};

// A callback's non-zero result, as the run's failure (words: the
// callback's set_error(), or what a getter said).
[[noreturn]] void throw_callback_error(qcar_participant* p, const char* callback, int result);

// The generic node serving `p`'s callbacks as its role's binding.
std::unique_ptr<qcar::dds::Participant> make_node(qcar_participant* p);

}  // namespace qcar::participant_library
