// C++ over libqcar-participant's C API (qcar/participant.h), header-only
// so that the library's ABI stays C's. qcar's own plant, controller and
// actuator are written on it (plant/plant_node.cpp, ...): an outside
// participant on the library is served by the very code they are.
// Callbacks are std::functions; an exception in one ends the run with its
// what() as the words (BadInput, or what is_bad_input says: exit 2; any
// other: exit 1).
#pragma once

#include <qcar/participant.h>

#include <cstdint>
#include <exception>
#include <functional>
#include <new>
#include <stdexcept>
#include <string>
#include <utility>

namespace qcar::participant {

class BadInput : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Config {
 public:
  explicit Config(const qcar_config* c) : c_(c) {}
  // The whole resolved scenario, as TOML (qcar_config_scenario_toml).
  std::string scenario_toml() const {
    const char* text = nullptr;
    std::size_t size = 0;
    if (qcar_config_scenario_toml(c_, &text, &size) != QCAR_OK) throw std::logic_error("no run configuration");
    return std::string(text, size);
  }
  std::int64_t step_ns() const { return qcar_config_step_ns(c_); }
  const qcar_config* get() const { return c_; }

 private:
  const qcar_config* c_;
};

class Participant {
 public:
  explicit Participant(qcar_role role) : p_(qcar_participant_create(role)) {
    if (p_ == nullptr) throw std::bad_alloc();
  }
  ~Participant() { qcar_participant_destroy(p_); }
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  // Which exceptions of the callbacks are bad input (exit 2).
  std::function<bool(const std::exception&)> is_bad_input = [](const std::exception& e) {
    return dynamic_cast<const BadInput*>(&e) != nullptr;
  };

  void on_prepare(std::function<void(const Config&)> f) {
    prepare_ = std::move(f);
    qcar_participant_on_prepare(p_, &Participant::prepare_trampoline, this);
  }
  // Controller: the command for a state.
  void on_state(std::function<double(const qcar_grant&, const qcar_state&)> f) {
    state_step_ = std::move(f);
    qcar_participant_on_state(p_, &Participant::state_trampoline, this);
  }
  // Actuator: the applied force for a command.
  void on_force(std::function<double(const qcar_grant&, const qcar_force&)> f) {
    force_step_ = std::move(f);
    qcar_participant_on_force(p_, &Participant::force_trampoline, this);
  }
  // Actuator with a lead, from the prepare callback (qcar_participant_pipeline_force).
  void pipeline_force(std::int64_t lead_steps, std::function<void(const qcar_grant&, const qcar_force&)> consume,
                      std::function<double(const qcar_grant&)> produce) {
    consume_ = std::move(consume);
    produce_ = std::move(produce);
    if (qcar_participant_pipeline_force(p_, lead_steps, &Participant::consume_trampoline,
                                        &Participant::produce_trampoline, this) != QCAR_OK)
      throw std::logic_error(qcar_participant_error(p_));
  }
  // Plant: the state at a SAMPLE grant, and an ADVANCE by the applied force.
  void on_plant(std::function<void(const qcar_grant&, qcar_state&)> sample,
                std::function<void(const qcar_grant&, const qcar_force&)> advance) {
    sample_ = std::move(sample);
    advance_ = std::move(advance);
    qcar_participant_on_plant(p_, &Participant::sample_trampoline, &Participant::advance_trampoline, this);
  }
  void on_road_ahead(std::function<qcar_road(std::int64_t step)> f) {
    road_ahead_ = std::move(f);
    qcar_participant_on_road_ahead(p_, &Participant::road_ahead_trampoline, this);
  }
  void on_road_preview(std::function<void(const qcar_road&)> f) {
    road_preview_ = std::move(f);
    qcar_participant_on_road_preview(p_, &Participant::road_preview_trampoline, this);
  }
  // In a callback.
  void set_count(const char* name, std::int64_t value) { qcar_participant_set_count(p_, name, value); }

  // A program's main: its options, the run, its exit code. A program (not
  // a library) also wants the signals caught and a bounded teardown.
  int main(int argc, char** argv, bool as_program = true) {
    qcar_result r = qcar_participant_parse_args(p_, argc, argv);
    if (r == QCAR_OK && as_program) {
      qcar_participant_catch_signals(p_);
      qcar_participant_leave_within(p_, 5);
    }
    if (r == QCAR_OK) r = qcar_participant_run(p_);
    return qcar_participant_exit_code(r, p_);
  }
  qcar_participant* get() { return p_; }

 private:
  template <typename F>
  int guarded(F&& f) noexcept {
    try {
      f();
      return QCAR_OK;
    } catch (const std::exception& e) {
      qcar_participant_set_error(p_, e.what());
      return is_bad_input(e) ? QCAR_BAD_INPUT : QCAR_FAILED;
    } catch (...) {
      qcar_participant_set_error(p_, "a callback threw something that is not a std::exception");
      return QCAR_FAILED;
    }
  }
  static Participant& self(void* user) { return *static_cast<Participant*>(user); }
  static int prepare_trampoline(void* user, const qcar_config* c) {
    return self(user).guarded([&] { self(user).prepare_(Config(c)); });
  }
  static int state_trampoline(void* user, const qcar_grant* g, const qcar_state* in, qcar_force* out) {
    return self(user).guarded([&] { out->force_n = self(user).state_step_(*g, *in); });
  }
  static int force_trampoline(void* user, const qcar_grant* g, const qcar_force* in, qcar_force* out) {
    return self(user).guarded([&] { out->force_n = self(user).force_step_(*g, *in); });
  }
  static int consume_trampoline(void* user, const qcar_grant* g, const qcar_force* in) {
    return self(user).guarded([&] { self(user).consume_(*g, *in); });
  }
  static int produce_trampoline(void* user, const qcar_grant* g, qcar_force* out) {
    return self(user).guarded([&] { out->force_n = self(user).produce_(*g); });
  }
  static int sample_trampoline(void* user, const qcar_grant* g, qcar_state* out) {
    return self(user).guarded([&] { self(user).sample_(*g, *out); });
  }
  static int advance_trampoline(void* user, const qcar_grant* g, const qcar_force* in) {
    return self(user).guarded([&] { self(user).advance_(*g, *in); });
  }
  static int road_ahead_trampoline(void* user, std::int64_t step, qcar_road* out) {
    return self(user).guarded([&] { *out = self(user).road_ahead_(step); });
  }
  static int road_preview_trampoline(void* user, const qcar_road* in) {
    return self(user).guarded([&] { self(user).road_preview_(*in); });
  }

  qcar_participant* p_;
  std::function<void(const Config&)> prepare_;
  std::function<double(const qcar_grant&, const qcar_state&)> state_step_;
  std::function<double(const qcar_grant&, const qcar_force&)> force_step_;
  std::function<void(const qcar_grant&, const qcar_force&)> consume_;
  std::function<double(const qcar_grant&)> produce_;
  std::function<void(const qcar_grant&, qcar_state&)> sample_;
  std::function<void(const qcar_grant&, const qcar_force&)> advance_;
  std::function<qcar_road(std::int64_t)> road_ahead_;
  std::function<void(const qcar_road&)> road_preview_;
};

}  // namespace qcar::participant
