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
#include <set>
#include <string>
#include <tuple>
#include <thread>

#include "common/errors.hpp"
#include "common/utf8.hpp"
#include "dds/process.hpp"
#include "participant/handle.hpp"

static_assert(QCAR_ROLE_PLANT == qcar_ROLE_PLANT && QCAR_ROLE_CONTROLLER == qcar_ROLE_CONTROLLER &&
                  QCAR_ROLE_ACTUATOR == qcar_ROLE_ACTUATOR,
              "qcar/participant.h's roles are qcar.idl's");
namespace {

using qcar::participant_library::make_node;

// A count's name, and the room for the caller's counts in the last status
// (255 bytes, with the library's own counts after them).
constexpr std::size_t kMaxCountNameBytes = 64;
constexpr std::size_t kMaxCountsBytes = 160;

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

bool is_role(qcar_role role) {
  return role == QCAR_ROLE_PLANT || role == QCAR_ROLE_CONTROLLER || role == QCAR_ROLE_ACTUATOR;
}

// The roles this process runs now, by domain and run: two handles of one
// role in one run share the process's DDS participant, so the run could
// not tell them apart (which one drove it was chance).
std::mutex g_running_mutex;
std::set<std::tuple<int, int, std::string>> g_running;

class RoleInProcess {
 public:
  explicit RoleInProcess(const qcar_participant* p)
      : key_(static_cast<int>(p->role), p->options.dds.domain, p->options.run_name) {
    const std::lock_guard<std::mutex> lock(g_running_mutex);
    taken_ = !g_running.insert(key_).second;
  }
  ~RoleInProcess() {
    if (taken_) return;
    const std::lock_guard<std::mutex> lock(g_running_mutex);
    g_running.erase(key_);
  }
  RoleInProcess(const RoleInProcess&) = delete;
  RoleInProcess& operator=(const RoleInProcess&) = delete;
  bool taken() const { return taken_; }

 private:
  std::tuple<int, int, std::string> key_;
  bool taken_ = false;
};

qcar_result result_for_exit_code(int code) {
  if (code == 0) return QCAR_OK;
  if (code == qcar::kExitBadInput) return QCAR_BAD_INPUT;
  if (code >= 128) return QCAR_INTERRUPTED;
  return QCAR_FAILED;
}

}  // namespace

extern "C" {

#define QCAR_STRINGIFY_(x) #x
#define QCAR_STRINGIFY(x) QCAR_STRINGIFY_(x)
const char* qcar_participant_version(void) {
  return QCAR_STRINGIFY(QCAR_PARTICIPANT_VERSION_MAJOR) "." QCAR_STRINGIFY(QCAR_PARTICIPANT_VERSION_MINOR) ".0";
}

int qcar_participant_wire_protocol(void) { return qcar::dds::kWireProtocol; }

qcar_participant* qcar_participant_create(qcar_role role) {
  try {
    auto* p = new qcar_participant{};
    p->role = role;
    p->options.catch_signals = false;
    p->options.program = "qcar-participant";  // parse_args() names it after argv[0]
    if (!is_role(role))
      p->error = "qcar_participant_create: role " + std::to_string(static_cast<int>(role)) +
                 " is none of QCAR_ROLE_PLANT, QCAR_ROLE_CONTROLLER and QCAR_ROLE_ACTUATOR";
    return p;
  } catch (...) {
    return nullptr;
  }
}

void qcar_participant_destroy(qcar_participant* p) {
  if (p == nullptr) return;
  // The run is using the handle: freeing it there would crash the run.
  if (p->running || qcar::participant_library::t_in_callback) {
    std::fprintf(stderr,
                 "qcar-participant: error: qcar_participant_destroy: called while the participant runs (in a "
                 "callback, or before qcar_participant_run() returned); ignored\n");
    return;
  }
  delete p;
}

qcar_result qcar_participant_parse_args(qcar_participant* p, int argc, char** argv) {
  if (const qcar_result r = check_use(p, "qcar_participant_parse_args"); r != QCAR_OK) return r;
  if (argc < 1 || argv == nullptr)
    return fail(p, QCAR_BAD_USE, "qcar_participant_parse_args: argc must be >= 1 and argv given (argv[0] is the "
                                 "program), got argc " + std::to_string(argc) + (argv == nullptr ? " and argv NULL" : ""));
  for (int i = 0; i < argc; ++i)
    if (argv[i] == nullptr)
      return fail(p, QCAR_BAD_USE, "qcar_participant_parse_args: argv[" + std::to_string(i) + "] is NULL (argc " +
                                       std::to_string(argc) + ")");
  int code = 0;
  try {  // nothing may cross into C
    std::string program = argv[0];
    program = basename(program.data());
    p->options.program = program;
    CLI::App app{program + ": a " + qcar::dds::role_name(p->role) + " participant of a qcar run (libqcar-participant)"};
    qcar::dds::add_participant_options(app, p->options);
    code = qcar::dds::parse_command_line(app, argc, argv);
  } catch (const std::exception& e) {
    return fail(p, QCAR_FAILED, std::string("qcar_participant_parse_args: ") + e.what());
  }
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

qcar_result qcar_participant_on_plant(qcar_participant* p, qcar_sample_fn sample, qcar_advance_fn advance, void* user) {
  if (const qcar_result r = check_use(p, "qcar_participant_on_plant"); r != QCAR_OK) return r;
  if (p->role != QCAR_ROLE_PLANT) return fail(p, QCAR_BAD_USE, "qcar_participant_on_plant: only the plant samples");
  p->sample = sample;
  p->advance = advance;
  p->plant_user = user;
  return QCAR_OK;
}

qcar_result qcar_participant_on_road_ahead(qcar_participant* p, qcar_road_ahead_fn fn, void* user) {
  if (const qcar_result r = check_use(p, "qcar_participant_on_road_ahead"); r != QCAR_OK) return r;
  if (p->role != QCAR_ROLE_PLANT)
    return fail(p, QCAR_BAD_USE, "qcar_participant_on_road_ahead: only the plant gives the road ahead");
  p->road_ahead = fn;
  p->road_ahead_user = user;
  return QCAR_OK;
}

qcar_result qcar_participant_on_road_preview(qcar_participant* p, qcar_road_preview_fn fn, void* user) {
  if (const qcar_result r = check_use(p, "qcar_participant_on_road_preview"); r != QCAR_OK) return r;
  if (p->role != QCAR_ROLE_CONTROLLER)
    return fail(p, QCAR_BAD_USE, "qcar_participant_on_road_preview: only a controller takes the road preview");
  p->road_preview = fn;
  p->road_preview_user = user;
  return QCAR_OK;
}

qcar_result qcar_participant_set_count(qcar_participant* p, const char* name, int64_t value) {
  if (p == nullptr || name == nullptr) return QCAR_BAD_USE;
  // The counts travel as "counts NAME=VALUE ..." in a status of 255 bytes.
  const std::string candidate = name;
  const bool well_formed =
      !candidate.empty() && candidate.size() <= kMaxCountNameBytes &&
      candidate.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.-") ==
          std::string::npos;
  if (!well_formed) {
    p->callback_error = "qcar_participant_set_count: the name '" + qcar::printable_text(candidate) +
                        "' must be 1 to " + std::to_string(kMaxCountNameBytes) +
                        " letters, digits, '_', '.' or '-' (no space or '=')";
    return QCAR_BAD_USE;
  }
  std::size_t used = 0;
  bool known = false;
  for (const auto& [n, v] : p->counts) {
    used += n.size() + 22;  // " NAME=" and the longest int64
    known = known || n == candidate;
  }
  if (!known && used + candidate.size() + 22 > kMaxCountsBytes) {
    p->callback_error = "qcar_participant_set_count: no room for the count '" + candidate + "': the counts of a " +
                        "participant fit in " + std::to_string(kMaxCountsBytes) + " bytes (fewer or shorter names)";
    return QCAR_BAD_USE;
  }
  for (auto& [n, v] : p->counts)
    if (n == name) {
      v = value;
      return QCAR_OK;
    }
  p->counts.emplace_back(name, value);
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

qcar_result qcar_participant_leave_within(qcar_participant* p, double seconds) {
  if (const qcar_result r = check_use(p, "qcar_participant_leave_within"); r != QCAR_OK) return r;
  if (!(seconds >= 0 && seconds <= 3600))
    return fail(p, QCAR_BAD_USE, "qcar_participant_leave_within: seconds must be in [0, 3600]");
  p->leave_within_s = seconds;
  return QCAR_OK;
}

void qcar_participant_interrupt(qcar_participant* p, int signal) {
  if (p == nullptr) return;
  if (signal < 0 || signal >= NSIG) {
    std::fprintf(stderr, "qcar-participant: error: qcar_participant_interrupt: %d is not a signal (1 to %d, or 0 for "
                         "SIGINT); ignored\n", signal, NSIG - 1);
    return;
  }
  const int sig = signal > 0 ? signal : SIGINT;
  const std::lock_guard<std::mutex> lock(p->node_mutex);
  if (p->node != nullptr)
    p->node->interrupt(sig);
  else if (p->pending_interrupt == 0)
    p->pending_interrupt = sig;
}

qcar_result qcar_participant_run(qcar_participant* p) {
  if (const qcar_result r = check_use(p, "qcar_participant_run"); r != QCAR_OK) return r;
  if (!is_role(p->role)) return QCAR_BAD_USE;  // error set by create
  // What each role must compute; an actuator may instead pipeline its
  // force, which its prepare callback sets up.
  const char* missing = nullptr;
  if (p->role == QCAR_ROLE_PLANT && (p->sample == nullptr || p->advance == nullptr))
    missing = "a plant needs qcar_participant_on_plant with both a sample and an advance callback";
  if (p->role == QCAR_ROLE_CONTROLLER && p->state_step == nullptr)
    missing = "a controller needs qcar_participant_on_state";
  if (p->role == QCAR_ROLE_ACTUATOR && p->force_step == nullptr && p->prepare == nullptr)
    missing = "an actuator needs qcar_participant_on_force, or a prepare callback that calls "
              "qcar_participant_pipeline_force";
  if (missing != nullptr) return fail(p, QCAR_BAD_USE, std::string("qcar_participant_run: no step callback: ") + missing);
  const RoleInProcess role_in_process(p);
  if (role_in_process.taken())
    return fail(p, QCAR_BAD_USE,
                std::string("qcar_participant_run: this process runs a ") + qcar::dds::role_name(p->role) + " of run '" +
                    p->options.run_name + "' already (another handle): a run takes one participant per role");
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
  if (p->leave_within_s > 0) {
    const std::string program = p->options.program.empty() ? "qcar-participant" : p->options.program;
    qcar::dds::leave_dds_within(std::chrono::seconds(static_cast<long>(std::ceil(p->leave_within_s))), program, code,
                                [&] { node.reset(); });
  } else {
    node.reset();  // leaves DDS: bounded by the waits for acknowledgements (1 s each)
  }
  p->config.scenario = nullptr;
  p->running = false;
  p->exit_code = code;
  p->last_result = result_for_exit_code(code);
  if (code == 0) p->error = "the run ended normally";
  return p->last_result;
}

const char* qcar_participant_error(const qcar_participant* p) {
  if (p == nullptr) return "the participant is NULL";
  if (qcar::participant_library::t_in_callback) return p->callback_error.c_str();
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

}  // extern "C"
