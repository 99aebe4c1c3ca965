#include <sstream>
#include <string>
#include <vector>

#include "common/errors.hpp"
#include "common/scenario.hpp"
#include "common/scenario_detail.hpp"

namespace qcar {
namespace detail {
namespace {

// The keys of one network link, network.<link>.*.
void add_link_keys(std::vector<KeySpec>& table, const std::string& link, const std::string& path) {
  const std::string p = "network." + link + ".";
  const std::string on = " (" + path + ")";
  table.insert(table.end(), {
      {p + "delay", ValueType::kFloat, 0.0, "s", "Constant delay of every sample, whole steps" + on, 0, 10},
      {p + "jitter", ValueType::kString, std::string("none"), "", "Random extra delay per sample, quantised to steps",
       -kInf, kInf, false, {"none", "uniform", "normal", "exponential", "lognormal", "gamma"}},
      {p + "jitter_mean", ValueType::kFloat, 0.0, "s", "Mean of the jitter (normal: before truncation at 0)", 0, 10},
      {p + "jitter_std", ValueType::kFloat, 0.0, "s", "Standard deviation of the jitter (exponential: unused)", 0,
       10},
      {p + "trace", ValueType::kString, std::string(""), "path",
       "CSV of delays in s added per sample; relative to the scenario file"},
      {p + "trace_mode", ValueType::kString, std::string("sequence"), "",
       "sequence: one delay per sample, repeated; histogram: delay,weight rows to draw from", -kInf, kInf, false,
       {"sequence", "histogram"}},
      {p + "loss", ValueType::kString, std::string("none"), "", "Loss model", -kInf, kInf, false,
       {"none", "bernoulli", "gilbert_elliott"}},
      {p + "loss_probability", ValueType::kFloat, 0.0, "", "bernoulli: probability a sample is lost", 0, 1},
      {p + "ge_good_to_bad", ValueType::kFloat, 0.0, "", "gilbert_elliott: P(good -> bad) per sample", 0, 1},
      {p + "ge_bad_to_good", ValueType::kFloat, 1.0, "", "gilbert_elliott: P(bad -> good) per sample", 0, 1},
      {p + "ge_loss_good", ValueType::kFloat, 0.0, "", "gilbert_elliott: loss probability in the good state", 0, 1},
      {p + "ge_loss_bad", ValueType::kFloat, 1.0, "", "gilbert_elliott: loss probability in the bad state", 0, 1},
      {p + "on_missing", ValueType::kString, std::string("hold"), "",
       "No new sample at a step: hold the last one or use zero", -kInf, kInf, false, {"hold", "zero"}},
      {p + "out_of_order", ValueType::kString, std::string("drop"), "",
       "A sample older than one already used: drop it or use it", -kInf, kInf, false, {"drop", "use"}},
      {p + "max_delay", ValueType::kFloat, 1.0, "s", "Samples delayed beyond this are lost (whole steps)", 0, 10},
  });
}

std::vector<KeySpec> build_base_keys() {
  using V = std::vector<double>;
  std::vector<std::string> road_types;
  for (const auto& [type, name] : kRoadTypes) road_types.push_back(name);
  return {
      {"run.duration", ValueType::kFloat, 3.0, "s", "Simulated time T; rows are k = 0..T/h", 0, 1e5, true},
      {"run.step", ValueType::kFloat, 0.001, "s", "Lockstep period h", 1e-6, 1.0},
      {"run.seed", ValueType::kInteger, std::int64_t{1}, "", "Seed of every random stream (iso8608 road)", 0, kInf},
      {"run.abort_above", ValueType::kFloat, 10.0, "m",
       "Stop cleanly and mark the run diverged when |x1| or |x2| exceeds this", 0, kInf, true},
      {"run.pacing", ValueType::kString, std::string("lockstep"), "",
       "lockstep: virtual time, deterministic; realtime: steps released on the wall clock (qcar run only)", -kInf,
       kInf, false, {"lockstep", "realtime"}},
      {"run.realtime_scale", ValueType::kFloat, 1.0, "wall s per s",
       "realtime: wall-clock seconds per simulated second", 0.01, 1000},
      {"run.security", ValueType::kString, std::string(""), "path",
       "qcar run: DDS Security with the PKI in this directory (deploy/security/make-pki.sh), as --secure does; "
       "relative to the scenario file; empty: off"},
      {"run.wall_clock_links", ValueType::kString, std::string("receiver"), "",
       "realtime: where the network.* models act: in the receiving participant, or in one qcar-link relay "
       "process per link that republishes each sample after its delay",
       -kInf, kInf, false, {"receiver", "qcar-link"}},
      {"run.lookahead", ValueType::kInteger, std::int64_t{-1}, "steps",
       "Lockstep over DDS: how many steps ahead the orchestrator grants, so the participants pass samples straight "
       "to each other; 0 grants each step as it starts; -1: derived, max(64, 16 (2 + d + the links' nominal "
       "delays (delay + mean jitter) in steps)), sixteen times the longest cycle of run.schedule = \"dependencies\" "
       "(docs/protocol.md)",
       -1, 100000},
      {"run.schedule", ValueType::kString, std::string("dependencies"), "",
       "Lockstep over DDS: dependencies: each role acts once what its output depends on has arrived (the actuator "
       "publishes u_k once it holds the commands up to k - its lead, so it runs its lead ahead of its input); "
       "step_order: every role waits for its own step's input, as before (to rule pipelining out). The numbers "
       "are the same",
       -kInf, kInf, false, {"dependencies", "step_order"}},
      {"run.record_batch", ValueType::kInteger, std::int64_t{-1}, "steps",
       "Lockstep over DDS: how many steps of its outputs a qcar participant sends the orchestrator in one "
       "records sample, so that each output crosses the network once per consumer rather than twice; 1: each "
       "output on its own, as before (and always in real-time pacing); -1: derived, run.lookahead / 4 within "
       "1..64 (docs/protocol.md, \"Records in batches\"). The numbers are the same",
       -1, 64, false, {}, 0, "-1 (derived) or 1..64 steps"},
      {"run.block", ValueType::kInteger, std::int64_t{-1}, "steps",
       "Lockstep over DDS: a qcar participant sends its outputs to a qcar consumer, and to the orchestrator, in "
       "blocks of this many steps (steps k with (k - p) / B the same, p the role's phase), each one sample; 1: "
       "each output on its own, as before (and always in real-time pacing, with run.record_batch = 1 or "
       "run.schedule = \"step_order\", and where a reader of the output "
       "topic reads no blocks); -1: derived, the loop's span (1 plus the actuator's lead plus the sensor and "
       "command links' base delays, in steps), at most run.record_batch and run.lookahead / 4 (docs/protocol.md, "
       "\"Blocks\"). A "
       "larger block is not wrong, only slower: a block the loop does not let a participant finish leaves "
       "unfinished once it stopped growing for 1 ms. The numbers are the same",
       -1, 64, false, {}, 0, "-1 (derived) or 1..64 steps"},
      {"run.record_every", ValueType::kInteger, std::int64_t{1}, "rows",
       "Write every Nth row to timeseries.csv; 0 writes none (metrics still cover every step)", 0, kInf},

      {"vehicle.m1", ValueType::kFloat, 45.0, "kg", "Wheel (unsprung) mass", 0, kInf, true},
      {"vehicle.m2", ValueType::kFloat, 320.0, "kg", "Body (sprung) mass", 0, kInf, true},
      {"vehicle.k1", ValueType::kFloat, 211180.0, "N/m", "Tire stiffness", 0, kInf, true},
      {"vehicle.k2", ValueType::kFloat, 27000.0, "N/m", "Suspension stiffness", 0, kInf, true},
      {"vehicle.b1", ValueType::kFloat, 20.0, "N s/m", "Tire damping", 0, kInf},
      {"vehicle.b2", ValueType::kFloat, 935.0, "N s/m", "Suspension damping", 0, kInf},
      {"vehicle.speed", ValueType::kFloat, 20.0, "m/s", "Travel speed v; road position s = v t - road.start", 0,
       1000},

      {"plant.initial_state", ValueType::kFloatArray, V{0, 0, 0, 0}, "m, m, m/s, m/s",
       "Initial [x1, x2, x1', x2']", -kInf, kInf, false, {}, 4},
      {"plant.integrator", ValueType::kString, std::string("cvode"), "",
       "cvode: the held forces' response exact, the road's by SUNDIALS CVODE with the road continuous inside "
       "the RHS, one trajectory for the run in internal steps of at most run.step; exact: the linear plant's exact "
       "discretisation with u held and the road as the cubic through x0 and x0' at both ends of each step",
       -kInf, kInf, false, {"cvode", "exact"}},
      {"plant.rtol", ValueType::kFloat, 1e-10, "", "CVODE relative tolerance", 0, 1e-2, true},
      {"plant.atol", ValueType::kFloat, 1e-12, "m, m/s", "CVODE absolute tolerance", 0, 1.0, true},
      {"plant.max_internal_steps", ValueType::kInteger, std::int64_t{100000}, "",
       "CVODE internal step limit per lockstep step", 1, 1e9},

      {"road.type", ValueType::kString, std::string("bump"), "", "Road profile", -kInf, kInf, false, road_types},
      {"road.height", ValueType::kFloat, 0.05, "m", "bump/step height H", -10, 10},
      {"road.length", ValueType::kFloat, 5.0, "m", "bump/step length L", 0, 1e5, true},
      {"road.start", ValueType::kFloat, 5.0, "m", "Distance to the road origin at t = 0: s = v t - start", -1e6, 1e6},
      {"road.amplitude", ValueType::kFloat, 0.01, "m", "sine amplitude", -10, 10},
      {"road.wavelength", ValueType::kFloat, 10.0, "m", "sine wavelength", 0, 1e5, true},
      {"road.class", ValueType::kString, std::string("C"), "", "iso8608 road class", -kInf, kInf, false,
       {"A", "B", "C", "D", "E", "F", "G", "H"}},
      {"road.components", ValueType::kInteger, std::int64_t{200}, "", "iso8608 number of sinusoids", 1, 100000},
      {"road.n_min", ValueType::kFloat, 0.011, "cycles/m", "iso8608 lowest spatial frequency", 0, 100, true},
      {"road.n_max", ValueType::kFloat, 2.83, "cycles/m", "iso8608 highest spatial frequency", 0, 100, true},
      {"road.fade_in", ValueType::kFloat, 2.0, "m", "iso8608 half-cosine fade-in length from s = 0", 0, 1e5},
      {"road.file", ValueType::kString, std::string(""), "path",
       "csv: distance,height file; relative paths are relative to the scenario file"},

      {"actuator.delay", ValueType::kFloat, 0.035, "s", "Actuator transport delay D (whole steps)", 0, 10},
      {"actuator.cells", ValueType::kInteger, std::int64_t{0}, "",
       "Transport PDE grid cells; 0 = one per step (Courant 1, exact shift)", 0, 100000},
      {"actuator.courant", ValueType::kFloat, 1.0, "", "Largest Courant number of the upwind scheme", 0, 1, true},
      {"actuator.lag", ValueType::kFloat, 0.0, "s", "First-order actuator lag tau; 0 = none", 0, 10},
      {"actuator.limit", ValueType::kFloat, 0.0, "N", "Force saturation |u| <= limit; 0 = none", 0, kInf},

      {"controller.type", ValueType::kString, std::string("dbc"), "", "Control law", -kInf, kInf, false,
       {"passive", "sfc", "dbc"}},
      {"controller.gain", ValueType::kFloatArray, V{-5000, -5000, -300, -15500}, "N/m, N/m, N s/m, N s/m",
       "Feedback gain K in U = K X", -kInf, kInf, false, {}, 4},
      {"controller.model_delay", ValueType::kFloat, 0.035, "s", "Delay D the DBC predictor models (whole steps)",
       0, 10},
      {"controller.predictor", ValueType::kString, std::string("exact"), "",
       "DBC integral term: exact discrete sum or the paper's ODE", -kInf, kInf, false, {"exact", "ode"}},
      {"controller.rtol", ValueType::kFloat, 1e-10, "", "CVODE relative tolerance of the ODE predictor", 0, 1e-2,
       true},
      {"controller.atol", ValueType::kFloat, 1e-12, "", "CVODE absolute tolerance of the ODE predictor", 0, 1.0,
       true},
      {"controller.compensate", ValueType::kString, std::string("none"), "",
       "network: the DBC models D = actuator.delay + nominal network delays instead of model_delay", -kInf, kInf,
       false, {"none", "network"}},
      {"controller.road", ValueType::kString, std::string("ignore"), "",
       "The DBC's road term: ignore (the paper's), estimate (the road's part of the one-step residual of its "
       "own model, held over the horizon), estimate_raw (the whole residual, the first form; it "
       "tolerates no delay mismatch) or preview (the road ahead, measured by the plant); docs/road-aware-dbc.md",
       -kInf, kInf, false, {"ignore", "estimate", "estimate_raw", "preview"}},
      {"controller.preview", ValueType::kFloat, -1.0, "s",
       "Preview horizon P of controller.road = preview (whole steps); past P the estimate; -1: the modelled "
       "delay D",
       -1, 10, false, {}, 0, "-1 (the modelled delay D), or 0 to 10 s (whole steps)"},
  };
}

std::vector<KeySpec> build_key_table() {
  auto table = build_base_keys();
  add_link_keys(table, "sensor", "plant -> controller");
  add_link_keys(table, "command", "controller -> actuator");
  return table;
}

}  // namespace

const char* type_name(ValueType type) {
  switch (type) {
    case ValueType::kFloat: return "a number";
    case ValueType::kInteger: return "an integer";
    case ValueType::kString: return "a string";
    case ValueType::kFloatArray: return "an array of numbers";
  }
  return "?";
}

std::string describe_allowed(const KeySpec& spec) {
  if (!spec.allowed.empty()) return spec.allowed;
  std::ostringstream out;
  if (!spec.choices.empty()) {
    out << "one of";
    for (const auto& c : spec.choices) out << " " << c;
    return out.str();
  }
  if (spec.type == ValueType::kFloatArray) {
    out << spec.array_length << " finite numbers";
    return out.str();
  }
  const auto bound = [&spec](double v) {
    return format_value(spec.type == ValueType::kInteger ? Value(static_cast<std::int64_t>(v)) : Value(v));
  };
  out << (spec.min_exclusive ? "> " : ">= ") << bound(spec.min);
  if (spec.max < kInf) out << " and <= " << bound(spec.max);
  if (!spec.unit.empty()) out << " " << spec.unit;
  return out.str();
}

[[noreturn]] void fail_value(const std::string& origin, const std::string& key, const Value& value,
                             const std::string& problem) {
  throw InputError(origin + ": " + key + " = " + format_value(value) + ": " + problem);
}

std::string table_of(const std::string& key) { return key.substr(0, key.rfind('.')); }

namespace {

std::string table_keys(const std::string& table) {
  std::string list;
  for (const auto& spec : scenario_keys())
    if (table_of(spec.key) == table) list += (list.empty() ? "" : ", ") + spec.key.substr(table.size() + 1);
  return list;
}

}  // namespace

bool is_table(const std::string& name) {
  for (const auto& spec : scenario_keys())
    if (spec.key.rfind(name + ".", 0) == 0) return true;
  return false;
}

[[noreturn]] void fail_unknown_key(const std::string& origin, const std::string& key) {
  std::string hint;
  if (key.find('.') != std::string::npos) {
    const std::string keys = table_keys(table_of(key));
    if (!keys.empty()) hint = " (keys in [" + table_of(key) + "]: " + keys + ")";
  }
  if (hint.empty()) {
    std::string tables;
    for (const auto& spec : scenario_keys()) {
      const std::string t = table_of(spec.key);
      if (tables.find("[" + t + "]") == std::string::npos) tables += (tables.empty() ? "" : " ") + ("[" + t + "]");
    }
    hint = " (tables: " + tables + ")";
  }
  throw InputError(origin + ": unknown key '" + key + "'" + hint);
}

}  // namespace detail

using detail::describe_allowed;
using detail::kInf;

const std::vector<KeySpec>& scenario_keys() {
  static const std::vector<KeySpec> table = detail::build_key_table();
  return table;
}

const KeySpec* find_key(const std::string& key) {
  for (const auto& spec : scenario_keys())
    if (key == spec.key) return &spec;
  return nullptr;
}

std::string key_reference_markdown() {
  std::string out = "| key | type | default | unit | allowed | meaning |\n|---|---|---|---|---|---|\n";
  for (const auto& spec : scenario_keys()) {
    std::string allowed = spec.type == ValueType::kString && spec.choices.empty() ? "any" : describe_allowed(spec);
    const std::string unit = spec.unit;
    if (!unit.empty() && allowed.size() > unit.size() &&
        allowed.compare(allowed.size() - unit.size(), unit.size(), unit) == 0)
      allowed.erase(allowed.size() - unit.size() - 1);  // the unit has its own column
    const char* type = spec.type == ValueType::kFloat     ? "float"
                       : spec.type == ValueType::kInteger ? "integer"
                       : spec.type == ValueType::kString  ? "string"
                                                          : "float array";
    std::string meaning;
    for (char c : spec.description) meaning += c == '|' ? std::string("\\|") : std::string(1, c);
    out += std::string("| `") + spec.key + "` | " + type + " | `" + format_value(spec.default_value) + "` | " + unit +
           " | " + allowed + " | " + meaning + " |\n";
  }
  return out;
}

const char* to_string(ControllerType type) {
  switch (type) {
    case ControllerType::kPassive: return "passive";
    case ControllerType::kSfc: return "sfc";
    case ControllerType::kDbc: return "dbc";
  }
  return "?";
}

const char* to_string(PredictorForm form) { return form == PredictorForm::kOde ? "ode" : "exact"; }

const char* to_string(RoadTerm road) {
  switch (road) {
    case RoadTerm::kIgnore: return "ignore";
    case RoadTerm::kEstimate: return "estimate";
    case RoadTerm::kEstimateRaw: return "estimate_raw";
    case RoadTerm::kPreview: return "preview";
  }
  return "?";
}

const char* to_string(RoadType type) {
  for (const auto& [t, name] : detail::kRoadTypes)
    if (t == type) return name;
  return "?";
}
}  // namespace qcar
