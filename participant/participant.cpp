// libqcar-participant (participant/include/qcar/participant.h): the C API
// over qcar's own generic node (dds/component_node.hpp). The caller's
// callbacks become a Binding, so an outside participant is served by the
// same code as qcar-controller and qcar-actuator: identity, records in
// batches, pipelining, parked writes and the checks of what arrives.
#include "qcar/participant.h"

#include <libgen.h>

#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "common/errors.hpp"
#include "dds/component_node.hpp"

static_assert(QCAR_ROLE_CONTROLLER == qcar_ROLE_CONTROLLER && QCAR_ROLE_ACTUATOR == qcar_ROLE_ACTUATOR,
              "qcar/participant.h's roles are qcar.idl's");

struct qcar_config {
  qcar_participant* owner = nullptr;
  const qcar::Scenario* scenario = nullptr;
};

struct qcar_participant {
  qcar_role role;
  std::thread::id owner = std::this_thread::get_id();
  qcar::dds::NodeOptions options;
  qcar_prepare_fn prepare = nullptr;
  void* prepare_user = nullptr;
  qcar_state_step_fn state_step = nullptr;
  qcar_force_step_fn force_step = nullptr;
  void* step_user = nullptr;
  std::int64_t lead_steps = 0;
  qcar_force_consume_fn consume = nullptr;
  qcar_force_produce_fn produce = nullptr;
  void* pipeline_user = nullptr;
  bool running = false;

  std::string error;                  // qcar_participant_error(), for the owner's thread
  std::string callback_error;         // set_error() and the getters, in the callbacks
  qcar_result last_result = QCAR_OK;  // of the last parse_args() or run()
  int exit_code = 0;                  // its exit code
  qcar_config config;

  std::mutex node_mutex;  // node and pending_interrupt: interrupt() comes from any thread
  qcar::dds::Participant* node = nullptr;
  int pending_interrupt = 0;
};

namespace {

using qcar::dds::Delivered;

// A call from another thread than the handle's: its words are that thread's.
thread_local std::string t_wrong_thread_error;

qcar_result fail(qcar_participant* p, qcar_result result, const std::string& words) {
  p->error = words;
  return result;
}

// Whether `p` may be used for `call` here and now; the error otherwise.
qcar_result check_use(qcar_participant* p, const char* call) {
  if (p == nullptr) return QCAR_BAD_USE;
  if (std::this_thread::get_id() != p->owner) {
    t_wrong_thread_error = std::string(call) +
                           ": called from another thread than the one that created the participant (only "
                           "qcar_participant_interrupt() may be)";
    std::fprintf(stderr, "qcar-participant: error: %s\n", t_wrong_thread_error.c_str());
    return QCAR_BAD_USE;
  }
  if (p->running) return fail(p, QCAR_BAD_USE, std::string(call) + ": the participant is running");
  return QCAR_OK;
}

// A callback's non-zero result, as the run's failure.
[[noreturn]] void throw_callback_error(qcar_participant* p, const char* callback, int result) {
  std::string words = p->callback_error.empty()
                          ? std::string("the ") + callback + " callback returned " + std::to_string(result)
                          : p->callback_error;
  if (result == QCAR_BAD_INPUT) throw qcar::InputError(words);
  if (result == QCAR_INTERRUPTED) throw qcar::Interrupted(SIGINT);
  throw qcar::Error(words);
}

void call_prepare(qcar_participant* p, const qcar::Scenario& scenario) {
  p->config.owner = p;
  p->config.scenario = &scenario;
  p->callback_error.clear();
  if (p->prepare != nullptr)
    if (const int r = p->prepare(p->prepare_user, &p->config); r != 0) throw_callback_error(p, "prepare", r);
  const bool has_step =
      p->role == QCAR_ROLE_CONTROLLER ? p->state_step != nullptr : p->force_step != nullptr || p->consume != nullptr;
  if (!has_step)
    throw qcar::Error(p->role == QCAR_ROLE_CONTROLLER
                          ? "no step callback: qcar_participant_on_state() before the run"
                          : "no step callback: qcar_participant_on_force(), or _pipeline_force() in prepare");
}

qcar_grant grant_of(const qcar_StepGrant& g) { return {g.grant_step, g.sim_time_ns}; }

template <typename InputWire>
qcar_ForceSample force_wire(const qcar_StepGrant& g, const qcar_force& out, const Delivered<InputWire>& in) {
  return qcar::dds::force_output(qcar::ForceSample{g.grant_step, g.sim_time_ns, out.force_n, in.step}, in);
}

class ControllerCallbacks final : public qcar::dds::Binding<qcar_SensorSample, qcar_ForceSample> {
 public:
  explicit ControllerCallbacks(qcar_participant* p) : p_(p) {}
  std::int32_t role() const override { return qcar_ROLE_CONTROLLER; }
  void prepare(const qcar::Scenario& scenario) override { call_prepare(p_, scenario); }

  std::optional<qcar_ForceSample> act(const qcar_StepGrant& g, const Delivered<qcar_SensorSample>& in) override {
    qcar_state state{in.step, in.sample.sim_time_ns, {}, in.sample.road_height, in.sample.road_vertical_speed};
    std::memcpy(state.x, in.sample.state, sizeof state.x);
    const qcar_grant grant = grant_of(g);
    qcar_force out{g.grant_step, g.sim_time_ns, 0.0};
    if (const int r = p_->state_step(p_->step_user, &grant, &state, &out); r != 0) throw_callback_error(p_, "step", r);
    return force_wire(g, out, in);
  }

 private:
  qcar_participant* p_;
};

class ActuatorCallbacks final : public qcar::dds::Binding<qcar_ForceSample, qcar_ForceSample> {
 public:
  explicit ActuatorCallbacks(qcar_participant* p) : p_(p) {}
  std::int32_t role() const override { return qcar_ROLE_ACTUATOR; }
  void prepare(const qcar::Scenario& scenario) override { call_prepare(p_, scenario); }
  std::int64_t lead_steps() const override { return p_->consume != nullptr ? p_->lead_steps : 0; }
  bool pipelines() const override { return lead_steps() > 0; }

  std::optional<qcar_ForceSample> act(const qcar_StepGrant& g, const Delivered<qcar_ForceSample>& in) override {
    const qcar_grant grant = grant_of(g);
    const qcar_force command = command_of(in);
    qcar_force out{g.grant_step, g.sim_time_ns, 0.0};
    if (p_->consume != nullptr) {  // a pipelined actuator served step by step (run.schedule, real time)
      consume(g, in);
      if (const int r = p_->produce(p_->pipeline_user, &grant, &out); r != 0) throw_callback_error(p_, "produce", r);
    } else if (const int r = p_->force_step(p_->step_user, &grant, &command, &out); r != 0) {
      throw_callback_error(p_, "step", r);
    }
    return force_wire(g, out, in);
  }

  void consume(const qcar_StepGrant& g, const Delivered<qcar_ForceSample>& in) override {
    const qcar_grant grant = grant_of(g);
    const qcar_force command = command_of(in);
    if (const int r = p_->consume(p_->pipeline_user, &grant, &command); r != 0) throw_callback_error(p_, "consume", r);
    last_latency_ns_ = in.latency_ns;
  }
  // As qcar-actuator's: input_step is the grant's command, the latency that
  // of the last command consumed, which released this output.
  std::optional<qcar_ForceSample> output(const qcar_StepGrant& g) override {
    const qcar_grant grant = grant_of(g);
    qcar_force out{g.grant_step, g.sim_time_ns, 0.0};
    if (const int r = p_->produce(p_->pipeline_user, &grant, &out); r != 0) throw_callback_error(p_, "produce", r);
    const Delivered<qcar_ForceSample> named{{}, g.input_step < 0 ? -1 : g.input_step, last_latency_ns_};
    return force_wire(g, out, named);
  }

 private:
  static qcar_force command_of(const Delivered<qcar_ForceSample>& in) {
    return {in.step, in.sample.sim_time_ns, in.sample.force_n};
  }
  qcar_participant* p_;
  std::int64_t last_latency_ns_ = -1;
};

std::unique_ptr<qcar::dds::Participant> make_node(qcar_participant* p) {
  using qcar::dds::ComponentNode;
  if (p->role == QCAR_ROLE_CONTROLLER)
    return std::make_unique<ComponentNode<qcar_SensorSample, qcar_ForceSample>>(
        std::make_unique<ControllerCallbacks>(p), p->options);
  return std::make_unique<ComponentNode<qcar_ForceSample, qcar_ForceSample>>(std::make_unique<ActuatorCallbacks>(p),
                                                                             p->options);
}

qcar_result result_for_exit_code(int code) {
  if (code == 0) return QCAR_OK;
  if (code == qcar::kExitBadInput) return QCAR_BAD_INPUT;
  if (code >= 128) return QCAR_INTERRUPTED;
  return QCAR_FAILED;
}

// The entry of `key` if it exists and has `type`; else the words, and null.
const qcar::ScenarioEntry* config_entry(const qcar_config* c, const char* key, qcar::ValueType type) {
  if (c->scenario == nullptr || key == nullptr) return nullptr;
  static const char* const kTypeNames[] = {"a float", "an integer", "a string", "a float array"};
  const qcar::KeySpec* spec = qcar::find_key(key);
  std::string& words = c->owner->callback_error;
  if (spec == nullptr) {
    words = std::string("the configuration has no key '") + key + "' (docs/scenario-keys.md lists them)";
    return nullptr;
  }
  if (spec->type != type) {
    words = std::string("the configuration's ") + key + " is " + kTypeNames[static_cast<int>(spec->type)] + ", not " +
            kTypeNames[static_cast<int>(type)];
    return nullptr;
  }
  return &c->scenario->values.entry(key);
}

}  // namespace

extern "C" {

const char* qcar_participant_version(void) { return "1.0.0"; }

qcar_participant* qcar_participant_create(qcar_role role) {
  try {
    auto* p = new qcar_participant{};
    p->role = role;
    p->options.catch_signals = false;
    if (role != QCAR_ROLE_CONTROLLER && role != QCAR_ROLE_ACTUATOR)
      p->error = "qcar_participant_create: role " + std::to_string(static_cast<int>(role)) +
                 " is not one an outside participant can take (QCAR_ROLE_CONTROLLER, QCAR_ROLE_ACTUATOR)";
    return p;
  } catch (...) {
    return nullptr;
  }
}

void qcar_participant_destroy(qcar_participant* p) { delete p; }

qcar_result qcar_participant_parse_args(qcar_participant* p, int argc, char** argv) {
  if (const qcar_result r = check_use(p, "qcar_participant_parse_args"); r != QCAR_OK) return r;
  std::string program = argc > 0 && argv[0] != nullptr ? argv[0] : "participant";
  program = basename(program.data());
  p->options.program = program;
  CLI::App app{program + ": a " + qcar::dds::role_name(p->role) + " participant of a qcar run (libqcar-participant)"};
  qcar::dds::add_participant_options(app, p->options);
  const int code = qcar::dds::parse_command_line(app, argc, argv);
  if (code < 0) return QCAR_OK;
  p->exit_code = code;
  p->last_result = code == 0 ? QCAR_DONE : QCAR_BAD_INPUT;
  return fail(p, p->last_result, code == 0 ? "--help printed: nothing to run" : "bad command line (printed above)");
}

qcar_result qcar_participant_set_run(qcar_participant* p, const char* run_name) {
  if (const qcar_result r = check_use(p, "qcar_participant_set_run"); r != QCAR_OK) return r;
  if (run_name == nullptr) return fail(p, QCAR_BAD_USE, "qcar_participant_set_run: run_name is NULL");
  try {
    qcar::dds::partition_for(run_name);  // checks the name
  } catch (const std::exception& e) {
    return fail(p, QCAR_BAD_INPUT, e.what());
  }
  p->options.run_name = run_name;
  return QCAR_OK;
}

qcar_result qcar_participant_on_prepare(qcar_participant* p, qcar_prepare_fn fn, void* user) {
  if (const qcar_result r = check_use(p, "qcar_participant_on_prepare"); r != QCAR_OK) return r;
  p->prepare = fn;
  p->prepare_user = user;
  return QCAR_OK;
}

qcar_result qcar_participant_on_state(qcar_participant* p, qcar_state_step_fn fn, void* user) {
  if (const qcar_result r = check_use(p, "qcar_participant_on_state"); r != QCAR_OK) return r;
  if (p->role != QCAR_ROLE_CONTROLLER)
    return fail(p, QCAR_BAD_USE, "qcar_participant_on_state: only a controller takes a state in");
  p->state_step = fn;
  p->step_user = user;
  return QCAR_OK;
}

qcar_result qcar_participant_on_force(qcar_participant* p, qcar_force_step_fn fn, void* user) {
  if (const qcar_result r = check_use(p, "qcar_participant_on_force"); r != QCAR_OK) return r;
  if (p->role != QCAR_ROLE_ACTUATOR)
    return fail(p, QCAR_BAD_USE, "qcar_participant_on_force: only an actuator takes a force command in");
  p->force_step = fn;
  p->step_user = user;
  return QCAR_OK;
}

qcar_result qcar_participant_pipeline_force(qcar_participant* p, int64_t lead_steps, qcar_force_consume_fn consume,
                                            qcar_force_produce_fn produce, void* user) {
  // Called from the prepare callback, on the library's thread, while running.
  if (p == nullptr) return QCAR_BAD_USE;
  if (p->role != QCAR_ROLE_ACTUATOR)
    return fail(p, QCAR_BAD_USE, "qcar_participant_pipeline_force: only an actuator is pipelined");
  if (lead_steps < 0 || consume == nullptr || produce == nullptr) {
    p->callback_error = "qcar_participant_pipeline_force: the lead must be >= 0 steps, and consume and produce given";
    return fail(p, QCAR_BAD_USE, p->callback_error);
  }
  p->lead_steps = lead_steps;
  p->consume = consume;
  p->produce = produce;
  p->pipeline_user = user;
  return QCAR_OK;
}

void qcar_participant_set_error(qcar_participant* p, const char* message) {
  if (p != nullptr) p->callback_error = message != nullptr ? message : "";
}

qcar_result qcar_participant_catch_signals(qcar_participant* p) {
  if (const qcar_result r = check_use(p, "qcar_participant_catch_signals"); r != QCAR_OK) return r;
  p->options.catch_signals = true;
  return QCAR_OK;
}

void qcar_participant_interrupt(qcar_participant* p, int signal) {
  if (p == nullptr) return;
  const int sig = signal > 0 ? signal : SIGINT;
  const std::lock_guard<std::mutex> lock(p->node_mutex);
  if (p->node != nullptr)
    p->node->interrupt(sig);
  else if (p->pending_interrupt == 0)
    p->pending_interrupt = sig;
}

qcar_result qcar_participant_run(qcar_participant* p) {
  if (const qcar_result r = check_use(p, "qcar_participant_run"); r != QCAR_OK) return r;
  if (p->role != QCAR_ROLE_CONTROLLER && p->role != QCAR_ROLE_ACTUATOR) return QCAR_BAD_USE;  // error set by create
  if (p->state_step == nullptr && p->force_step == nullptr && p->prepare == nullptr)
    return fail(p, QCAR_BAD_USE,
                "qcar_participant_run: no step callback (qcar_participant_on_state, _on_force or _pipeline_force)");
  p->running = true;
  p->error.clear();
  int code = 0;
  std::unique_ptr<qcar::dds::Participant> node;
  try {
    node = make_node(p);
    {
      const std::lock_guard<std::mutex> lock(p->node_mutex);
      p->node = node.get();
      if (p->pending_interrupt != 0) node->interrupt(p->pending_interrupt);
    }
    code = node->run();
    p->error = node->outcome();
  } catch (const std::exception& e) {
    p->error = e.what();
    code = qcar::exit_code_for(e);
  }
  {
    const std::lock_guard<std::mutex> lock(p->node_mutex);
    p->node = nullptr;
    p->pending_interrupt = 0;
  }
  node.reset();  // leaves DDS: bounded by the waits for acknowledgements (1 s each)
  p->config.scenario = nullptr;
  p->running = false;
  p->exit_code = code;
  p->last_result = result_for_exit_code(code);
  if (code == 0) p->error = "the run ended normally";
  return p->last_result;
}

const char* qcar_participant_error(const qcar_participant* p) {
  if (p == nullptr) return "the participant is NULL";
  if (p->running) return p->callback_error.c_str();  // in a callback
  if (std::this_thread::get_id() != p->owner) return t_wrong_thread_error.c_str();
  return p->error.c_str();
}

int qcar_participant_exit_code(qcar_result result, const qcar_participant* p) {
  if (p != nullptr && p->last_result == result) return p->exit_code;
  switch (result) {
    case QCAR_OK:
    case QCAR_DONE:
      return 0;
    case QCAR_FAILED:
      return qcar::kExitFailed;
    case QCAR_INTERRUPTED:
      return 128 + SIGINT;
    default:
      return qcar::kExitBadInput;
  }
}

qcar_result qcar_config_int(const qcar_config* c, const char* key, int64_t* out) {
  if (c == nullptr || out == nullptr) return QCAR_BAD_USE;
  const qcar::ScenarioEntry* e = config_entry(c, key, qcar::ValueType::kInteger);
  if (e == nullptr) return QCAR_BAD_INPUT;
  *out = std::get<std::int64_t>(e->value);
  return QCAR_OK;
}

qcar_result qcar_config_double(const qcar_config* c, const char* key, double* out) {
  if (c == nullptr || out == nullptr) return QCAR_BAD_USE;
  const qcar::ScenarioEntry* e = config_entry(c, key, qcar::ValueType::kFloat);
  if (e == nullptr) return QCAR_BAD_INPUT;
  *out = std::get<double>(e->value);
  return QCAR_OK;
}

qcar_result qcar_config_string(const qcar_config* c, const char* key, const char** out) {
  if (c == nullptr || out == nullptr) return QCAR_BAD_USE;
  const qcar::ScenarioEntry* e = config_entry(c, key, qcar::ValueType::kString);
  if (e == nullptr) return QCAR_BAD_INPUT;
  *out = std::get<std::string>(e->value).c_str();
  return QCAR_OK;
}

qcar_result qcar_config_doubles(const qcar_config* c, const char* key, double* out, size_t capacity, size_t* count) {
  if (c == nullptr || count == nullptr || (out == nullptr && capacity > 0)) return QCAR_BAD_USE;
  const qcar::ScenarioEntry* e = config_entry(c, key, qcar::ValueType::kFloatArray);
  if (e == nullptr) return QCAR_BAD_INPUT;
  const std::vector<double>& values = std::get<std::vector<double>>(e->value);
  for (std::size_t i = 0; i < values.size() && i < capacity; ++i) out[i] = values[i];
  *count = values.size();
  return QCAR_OK;
}

qcar_result qcar_config_data_file(const qcar_config* c, const char* key, const char** content, size_t* size) {
  if (c == nullptr || content == nullptr || size == nullptr) return QCAR_BAD_USE;
  const qcar::ScenarioEntry* e = config_entry(c, key, qcar::ValueType::kString);
  if (e == nullptr) return QCAR_BAD_INPUT;
  const auto& files = c->scenario->values.data_files;
  const auto it = files.find(key);
  if (it == files.end()) {
    c->owner->callback_error = std::string("the configuration's ") + key + " names no data file";
    return QCAR_BAD_INPUT;
  }
  *content = it->second.content.data();
  *size = it->second.content.size();
  return QCAR_OK;
}

int64_t qcar_config_step_ns(const qcar_config* c) {
  return c == nullptr || c->scenario == nullptr ? 0 : c->scenario->run.step_ns;
}

}  // extern "C"
