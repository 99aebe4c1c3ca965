#include "common/scenario.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <toml++/toml.h>

#include "common/csv.hpp"
#include "common/errors.hpp"
#include "common/text_file.hpp"

namespace qcar {
namespace {

constexpr double kInf = 1e300;

std::vector<KeySpec> build_base_keys();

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

std::vector<KeySpec> build_key_table() {
  auto table = build_base_keys();
  add_link_keys(table, "sensor", "plant -> controller");
  add_link_keys(table, "command", "controller -> actuator");
  return table;
}

std::vector<KeySpec> build_base_keys() {
  using V = std::vector<double>;
  const std::vector<std::string> road_types = {"none", "bump", "step", "sine", "iso8608", "csv"};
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
      {"run.lookahead", ValueType::kInteger, std::int64_t{32}, "steps",
       "Lockstep over DDS: how many steps ahead the orchestrator grants, so the participants pass samples straight "
       "to each other; 0 grants each step as it starts (docs/protocol.md)", 0, 100000},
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
       "cvode: SUNDIALS CVODE with the road continuous inside the RHS; exact: the linear plant's exact "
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
  };
}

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

// The TOML table a key lives in: everything before its last dot.
std::string table_of(const std::string& key) { return key.substr(0, key.rfind('.')); }

std::string table_keys(const std::string& table) {
  std::string list;
  for (const auto& spec : scenario_keys())
    if (table_of(spec.key) == table) list += (list.empty() ? "" : ", ") + spec.key.substr(table.size() + 1);
  return list;
}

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

// Converts a TOML node to the key's type, or throws naming what was wrong.
Value value_from_node(const KeySpec& spec, const toml::node& node, const std::string& origin) {
  const std::string key = spec.key;
  auto wrong_type = [&](const std::string& got) -> Value {
    throw InputError(origin + ": " + key + " must be " + type_name(spec.type) + ", got " + got);
  };
  switch (spec.type) {
    case ValueType::kFloat:
      if (node.is_integer()) return static_cast<double>(node.as_integer()->get());
      if (node.is_floating_point()) return node.as_floating_point()->get();
      break;
    case ValueType::kInteger:
      if (node.is_integer()) return node.as_integer()->get();
      break;
    case ValueType::kString:
      if (node.is_string()) return node.as_string()->get();
      break;
    case ValueType::kFloatArray:
      if (const auto* array = node.as_array()) {
        std::vector<double> numbers;
        for (const auto& element : *array) {
          if (element.is_integer())
            numbers.push_back(static_cast<double>(element.as_integer()->get()));
          else if (element.is_floating_point())
            numbers.push_back(element.as_floating_point()->get());
          else
            return wrong_type("an array with a non-numeric element");
        }
        return numbers;
      }
      break;
  }
  std::ostringstream shown;
  shown << "a " << node.type();
  if (const auto* str = node.as_string()) shown << " \"" << str->get() << "\"";
  return wrong_type(shown.str());
}

void overlay_table(ScenarioValues& values, const toml::table& table, const std::string& prefix,
                   const std::string& source_name) {
  for (const auto& [name, node] : table) {
    const std::string key = prefix.empty() ? std::string(name.str()) : prefix + "." + std::string(name.str());
    const std::string origin = source_name + ":" + std::to_string(node.source().begin.line);
    if (const auto* sub = node.as_table()) {
      if (!is_table(key)) fail_unknown_key(origin, key);
      overlay_table(values, *sub, key, source_name);
      continue;
    }
    const KeySpec* spec = find_key(key);
    if (spec == nullptr) fail_unknown_key(origin, key);
    values.set(key, value_from_node(*spec, node, origin), origin);
  }
}

void overlay_parsed(ScenarioValues& values, const std::string& text, const std::string& source_name) {
  toml::table table;
  try {
    table = toml::parse(std::string_view(text), std::string_view(source_name));
  } catch (const toml::parse_error& e) {
    throw InputError(source_name + ":" + std::to_string(e.source().begin.line) + ": " +
                     std::string(e.description()));
  }
  overlay_table(values, table, "", source_name);
}


std::string steps_text(double steps) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.6g", steps);
  return buffer;
}

std::string quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

// Typed accessors used by resolve(); each checks the table's range.
class Resolver {
 public:
  explicit Resolver(const ScenarioValues& values) : values_(values) {}

  double number(const std::string& key) {
    const auto& e = values_.entry(key);
    const double v = std::get<double>(e.value);
    check_range(key, e, v);
    return v;
  }
  std::int64_t integer(const std::string& key) {
    const auto& e = values_.entry(key);
    const std::int64_t v = std::get<std::int64_t>(e.value);
    check_range(key, e, static_cast<double>(v));
    return v;
  }
  std::string text(const std::string& key) {
    const auto& e = values_.entry(key);
    const auto& v = std::get<std::string>(e.value);
    const KeySpec& spec = *find_key(key);
    if (!spec.choices.empty()) {
      bool ok = false;
      for (const auto& c : spec.choices) ok = ok || c == v;
      if (!ok) fail_value(e.origin, key, e.value, "must be " + describe_allowed(spec));
    }
    return v;
  }
  std::array<double, 4> array4(const std::string& key) {
    const auto& e = values_.entry(key);
    const auto& v = std::get<std::vector<double>>(e.value);
    const KeySpec& spec = *find_key(key);
    if (v.size() != spec.array_length)
      fail_value(e.origin, key, e.value,
                 "must have " + std::to_string(spec.array_length) + " elements, has " + std::to_string(v.size()));
    std::array<double, 4> out{};
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!std::isfinite(v[i]))
        fail_value(e.origin, key, e.value, "element " + std::to_string(i + 1) + " is not finite");
      out[i] = v[i];
    }
    return out;
  }
  // A duration that must be a whole number of run.step.
  TimeNs whole_steps(const std::string& key, TimeNs step_ns) {
    const double seconds = number(key);
    const TimeNs ns = seconds_to_ns(seconds);
    if (ns % step_ns != 0) {
      const auto& e = values_.entry(key);
      fail_value(e.origin, key, e.value,
                 "must be a whole number of run.step = " + format_value(values_.entry("run.step").value) +
                     " s steps (" + steps_text(seconds / to_seconds(step_ns)) + " steps)");
    }
    return ns;
  }
  const ScenarioEntry& entry(const std::string& key) const { return values_.entry(key); }

 private:
  void check_range(const std::string& key, const ScenarioEntry& e, double v) {
    const KeySpec& spec = *find_key(key);
    const bool below = spec.min_exclusive ? !(v > spec.min) : !(v >= spec.min);
    if (!std::isfinite(v)) fail_value(e.origin, key, e.value, "must be finite");
    if (below || v > spec.max) fail_value(e.origin, key, e.value, "must be " + describe_allowed(spec));
  }
  const ScenarioValues& values_;
};

RoadType road_type_from(const std::string& s) {
  if (s == "none") return RoadType::kNone;
  if (s == "bump") return RoadType::kBump;
  if (s == "step") return RoadType::kStep;
  if (s == "sine") return RoadType::kSine;
  if (s == "iso8608") return RoadType::kIso8608;
  return RoadType::kCsv;
}

// Relative paths in a file are relative to that file; on --set, to the working directory.
std::string resolved_path(const ScenarioValues& values, const std::string& key) {
  const auto& e = values.entry(key);
  std::filesystem::path path(std::get<std::string>(e.value));
  if (path.is_relative() && e.origin != "--set") path = std::filesystem::path(values.base_directory) / path;
  return path.lexically_normal().string();
}

void load_road_csv(RoadConfig& road, const ScenarioValues& values) {
  const auto& e = values.entry("road.file");
  const std::string& file = std::get<std::string>(e.value);
  if (file.empty()) fail_value(e.origin, "road.file", e.value, "road.type = \"csv\" needs a file");
  road.file = resolved_path(values, "road.file");
  NumericTable table;
  try {
    table = read_numeric_csv(road.file, 2);
  } catch (const InputError& error) {
    throw InputError(e.origin + ": road.file: " + error.what());
  }
  if (table.rows() < 2) throw InputError(road.file + ": needs at least 2 rows (distance,height)");
  for (std::size_t i = 1; i < table.rows(); ++i) {
    if (!(table.columns[0][i] > table.columns[0][i - 1]))
      throw InputError(road.file + ":" + std::to_string(table.line_of_row[i]) + ": distance " +
                       format_double(table.columns[0][i]) + " does not increase (previous " +
                       format_double(table.columns[0][i - 1]) + ")");
  }
  // A road beyond a kilometre up or down is a unit mistake, and the
  // integrator would only fail on it later with a solver error.
  constexpr double kMaxRoadHeightM = 1000;
  for (std::size_t i = 0; i < table.rows(); ++i)
    if (std::abs(table.columns[1][i]) > kMaxRoadHeightM)
      throw InputError(road.file + ":" + std::to_string(table.line_of_row[i]) + ": height " +
                       format_double(table.columns[1][i]) + " m is out of range [-1000, 1000] m");
  road.csv_distance_m = table.columns[0];
  road.csv_height_m = table.columns[1];
}

NetworkLinkConfig resolve_link(Resolver& r, const ScenarioValues& values, const std::string& link,
                               const RunConfig& run) {
  const std::string p = "network." + link + ".";
  NetworkLinkConfig c;
  c.name = link;
  c.delay_ns = r.whole_steps(p + "delay", run.step_ns);
  c.max_delay_ns = r.whole_steps(p + "max_delay", run.step_ns);
  if (c.delay_ns > c.max_delay_ns)
    fail_value(r.entry(p + "delay").origin, p + "delay", r.entry(p + "delay").value,
               "exceeds " + p + "max_delay = " + format_value(r.entry(p + "max_delay").value));
  const std::string jitter = r.text(p + "jitter");
  c.jitter = jitter == "uniform"       ? JitterType::kUniform
             : jitter == "normal"      ? JitterType::kNormal
             : jitter == "exponential" ? JitterType::kExponential
             : jitter == "lognormal"   ? JitterType::kLognormal
             : jitter == "gamma"       ? JitterType::kGamma
                                       : JitterType::kNone;
  c.jitter_mean_s = r.number(p + "jitter_mean");
  c.jitter_std_s = r.number(p + "jitter_std");
  const auto& mean_entry = r.entry(p + "jitter_mean");
  if (c.jitter == JitterType::kUniform && c.jitter_mean_s < std::sqrt(3.0) * c.jitter_std_s)
    fail_value(mean_entry.origin, p + "jitter_mean", mean_entry.value,
               "uniform jitter spans mean +- sqrt(3) std and must stay >= 0: needs jitter_mean >= 1.732 * jitter_std");
  if ((c.jitter == JitterType::kExponential || c.jitter == JitterType::kLognormal ||
       c.jitter == JitterType::kGamma) &&
      !(c.jitter_mean_s > 0))
    fail_value(mean_entry.origin, p + "jitter_mean", mean_entry.value, jitter + " jitter needs jitter_mean > 0");
  if (c.jitter == JitterType::kGamma && !(c.jitter_std_s > 0))
    fail_value(r.entry(p + "jitter_std").origin, p + "jitter_std", r.entry(p + "jitter_std").value,
               "gamma jitter needs jitter_std > 0");

  c.trace_histogram = r.text(p + "trace_mode") == "histogram";
  if (!std::get<std::string>(r.entry(p + "trace").value).empty()) {
    c.trace_file = resolved_path(values, p + "trace");
    NumericTable t;
    try {
      t = read_numeric_csv(c.trace_file, c.trace_histogram ? 2 : 1);
    } catch (const InputError& e) {
      throw InputError(r.entry(p + "trace").origin + ": " + p + "trace: " + e.what());
    }
    double weight_sum = 0;
    for (std::size_t i = 0; i < t.rows(); ++i) {
      const std::string where = c.trace_file + ":" + std::to_string(t.line_of_row[i]) + ": ";
      if (t.columns[0][i] < 0) throw InputError(where + "delay " + format_double(t.columns[0][i]) + " is negative");
      if (c.trace_histogram) {
        if (t.columns[1][i] < 0) throw InputError(where + "weight " + format_double(t.columns[1][i]) + " is negative");
        weight_sum += t.columns[1][i];
      }
    }
    if (c.trace_histogram && !(weight_sum > 0)) throw InputError(c.trace_file + ": the weights sum to zero");
    c.trace_delay_s = t.columns[0];
    if (c.trace_histogram) c.trace_weight = t.columns[1];
  }

  const std::string loss = r.text(p + "loss");
  c.loss = loss == "bernoulli" ? LossType::kBernoulli : loss == "gilbert_elliott" ? LossType::kGilbertElliott
                                                                                  : LossType::kNone;
  c.loss_probability = r.number(p + "loss_probability");
  c.ge_good_to_bad = r.number(p + "ge_good_to_bad");
  c.ge_bad_to_good = r.number(p + "ge_bad_to_good");
  c.ge_loss_good = r.number(p + "ge_loss_good");
  c.ge_loss_bad = r.number(p + "ge_loss_bad");
  c.hold_on_missing = r.text(p + "on_missing") == "hold";
  c.use_out_of_order = r.text(p + "out_of_order") == "use";
  c.seed = derive_seed(run.seed, "network." + link);
  return c;
}

}  // namespace

const std::vector<KeySpec>& scenario_keys() {
  static const std::vector<KeySpec> table = build_key_table();
  return table;
}

const KeySpec* find_key(const std::string& key) {
  for (const auto& spec : scenario_keys())
    if (key == spec.key) return &spec;
  return nullptr;
}

ScenarioValues::ScenarioValues() {
  for (const auto& spec : scenario_keys()) {
    keys_.emplace_back(spec.key);
    entries_[spec.key] = {spec.default_value, "default"};
  }
}

const ScenarioEntry& ScenarioValues::entry(const std::string& key) const {
  const auto it = entries_.find(key);
  QCAR_DEMAND(it != entries_.end());
  return it->second;
}

void ScenarioValues::set(const std::string& key, Value value, std::string origin) {
  const auto it = entries_.find(key);
  if (it == entries_.end()) fail_unknown_key(origin, key);
  it->second = {std::move(value), std::move(origin)};
}

void load_toml_file(ScenarioValues& values, const std::string& path) {
  const std::string text = read_text_file(path, "scenario file");
  values.base_directory = std::filesystem::path(path).parent_path().string();
  if (values.base_directory.empty()) values.base_directory = ".";
  overlay_parsed(values, text, path);
}

void load_toml_text(ScenarioValues& values, const std::string& text, const std::string& source_name) {
  overlay_parsed(values, text, source_name);
}

void apply_override(ScenarioValues& values, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw InputError("--set " + assignment + ": expected key=value");
  // "vehicle.m1 = 50" as well as "vehicle.m1=50".
  const std::string key = trim(assignment.substr(0, eq));
  const std::string text = trim(assignment.substr(eq + 1));
  const KeySpec* spec = find_key(key);
  if (spec == nullptr) fail_unknown_key("--set", key);
  toml::table parsed;
  bool parsed_ok = true;
  try {
    const std::string document = "v = " + text;
    parsed = toml::parse(std::string_view(document), std::string_view("--set"));
  } catch (const toml::parse_error&) {
    parsed_ok = false;
  }
  if (!parsed_ok || parsed.size() != 1) {
    // Bare words are accepted as strings: --set controller.type=sfc.
    if (spec->type == ValueType::kString) {
      values.set(key, text, "--set");
      return;
    }
    throw InputError("--set " + assignment + ": " + key + " must be " + type_name(spec->type) + ", got '" + text +
                     "'");
  }
  values.set(key, value_from_node(*spec, *parsed.get("v"), "--set " + key), "--set");
}

std::string format_double(double v) {
  char buffer[64];
  for (int precision = 15; precision <= 17; ++precision) {
    std::snprintf(buffer, sizeof buffer, "%.*g", precision, v);
    if (std::strtod(buffer, nullptr) == v) break;
  }
  std::string s = buffer;
  // Keep TOML's float type visible: 45 -> 45.0.
  if (std::isfinite(v) && s.find_first_of(".eE") == std::string::npos) s += ".0";
  if (std::isnan(v)) s = "nan";
  if (std::isinf(v)) s = v > 0 ? "inf" : "-inf";
  return s;
}

std::string format_value(const Value& value) {
  struct Formatter {
    std::string operator()(double v) const { return format_double(v); }
    std::string operator()(std::int64_t v) const { return std::to_string(v); }
    std::string operator()(const std::string& v) const { return quote(v); }
    std::string operator()(const std::vector<double>& v) const {
      std::string s = "[";
      for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + format_double(v[i]);
      return s + "]";
    }
  };
  return std::visit(Formatter{}, value);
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

std::string to_toml(const ScenarioValues& values) {
  std::string out;
  std::string section;
  for (const auto& key : values.keys()) {
    const std::string this_section = table_of(key);
    if (this_section != section) {
      out += (section.empty() ? "[" : "\n[") + this_section + "]\n";
      section = this_section;
    }
    out += key.substr(this_section.size() + 1) + " = " + format_value(values.entry(key).value) + "\n";
  }
  return out;
}

Scenario resolve(const ScenarioValues& values) {
  Resolver r(values);
  Scenario s;
  s.values = values;

  const double step_s = r.number("run.step");
  s.run.step_ns = seconds_to_ns(step_s);
  if (std::abs(step_s * 1e9 - static_cast<double>(s.run.step_ns)) > 1e-6)
    fail_value(r.entry("run.step").origin, "run.step", r.entry("run.step").value,
               "must be a whole number of nanoseconds");
  s.run.duration_ns = r.whole_steps("run.duration", s.run.step_ns);
  s.run.seed = r.integer("run.seed");
  s.run.abort_above_m = r.number("run.abort_above");
  s.run.record_every = r.integer("run.record_every");
  s.run.lookahead_steps = r.integer("run.lookahead");
  s.run.realtime = r.text("run.pacing") == "realtime";
  s.run.realtime_scale = r.number("run.realtime_scale");
  if (!r.text("run.security").empty()) s.run.security_dir = resolved_path(values, "run.security");
  s.run.link_processes = r.text("run.wall_clock_links") == "qcar-link";
  if (s.run.link_processes && !s.run.realtime)
    fail_value(r.entry("run.wall_clock_links").origin, "run.wall_clock_links", r.entry("run.wall_clock_links").value,
               "needs run.pacing = \"realtime\" (in lockstep pacing the orchestrator's delivery schedule applies "
               "the links)");

  s.vehicle.m1_kg = r.number("vehicle.m1");
  s.vehicle.m2_kg = r.number("vehicle.m2");
  s.vehicle.k1_N_per_m = r.number("vehicle.k1");
  s.vehicle.k2_N_per_m = r.number("vehicle.k2");
  s.vehicle.b1_Ns_per_m = r.number("vehicle.b1");
  s.vehicle.b2_Ns_per_m = r.number("vehicle.b2");
  s.vehicle.speed_m_per_s = r.number("vehicle.speed");

  s.plant.initial_state = r.array4("plant.initial_state");
  s.plant.integrator = r.text("plant.integrator") == "exact" ? PlantIntegrator::kExact : PlantIntegrator::kCvode;
  s.plant.rtol = r.number("plant.rtol");
  s.plant.atol = r.number("plant.atol");
  s.plant.max_internal_steps = r.integer("plant.max_internal_steps");

  s.road.type = road_type_from(r.text("road.type"));
  s.road.height_m = r.number("road.height");
  s.road.length_m = r.number("road.length");
  s.road.start_m = r.number("road.start");
  s.road.amplitude_m = r.number("road.amplitude");
  s.road.wavelength_m = r.number("road.wavelength");
  s.road.iso_class = r.text("road.class")[0];
  s.road.components = r.integer("road.components");
  s.road.fade_in_m = r.number("road.fade_in");
  s.road.n_min_cycles_per_m = r.number("road.n_min");
  s.road.n_max_cycles_per_m = r.number("road.n_max");
  if (!(s.road.n_min_cycles_per_m < s.road.n_max_cycles_per_m))
    fail_value(r.entry("road.n_max").origin, "road.n_max", r.entry("road.n_max").value,
               "must be greater than road.n_min = " + format_value(r.entry("road.n_min").value));
  s.road.seed = static_cast<std::uint64_t>(s.run.seed);
  if (s.road.type == RoadType::kCsv) load_road_csv(s.road, values);

  s.actuator.delay_ns = r.whole_steps("actuator.delay", s.run.step_ns);
  s.actuator.cells = r.integer("actuator.cells");
  s.actuator.courant = r.number("actuator.courant");
  s.actuator.lag_s = r.number("actuator.lag");
  s.actuator.limit_N = r.number("actuator.limit");
  if (s.actuator.delay_ns == 0 && s.actuator.cells != 0)
    fail_value(r.entry("actuator.cells").origin, "actuator.cells", r.entry("actuator.cells").value,
               "must be 0 when actuator.delay = 0 (there is no transport line to discretise)");

  s.controller.type = r.text("controller.type") == "passive" ? ControllerType::kPassive
                      : r.text("controller.type") == "sfc"   ? ControllerType::kSfc
                                                             : ControllerType::kDbc;
  s.controller.gain = r.array4("controller.gain");
  s.controller.model_delay_ns = r.whole_steps("controller.model_delay", s.run.step_ns);
  s.controller.predictor = r.text("controller.predictor") == "ode" ? PredictorForm::kOde : PredictorForm::kExact;
  s.controller.rtol = r.number("controller.rtol");
  s.controller.atol = r.number("controller.atol");

  s.network.sensor = resolve_link(r, values, "sensor", s.run);
  s.network.command = resolve_link(r, values, "command", s.run);
  s.controller.compensate_network = r.text("controller.compensate") == "network";
  if (s.controller.compensate_network)
    s.controller.model_delay_ns = s.actuator.delay_ns + s.network.sensor.nominal_delay_ns(s.run.step_ns) +
                                  s.network.command.nominal_delay_ns(s.run.step_ns);
  return s;
}

TimeNs NetworkLinkConfig::nominal_delay_ns(TimeNs step_ns) const {
  const double jitter_steps = jitter == JitterType::kNone ? 0.0 : jitter_mean_s * 1e9 / static_cast<double>(step_ns);
  return delay_ns + std::llround(jitter_steps) * step_ns;
}

std::uint64_t derive_seed(std::int64_t run_seed, const std::string& name) {
  std::uint64_t h = 14695981039346656037ull;  // FNV-1a
  for (unsigned char c : name) h = (h ^ c) * 1099511628211ull;
  std::uint64_t z = static_cast<std::uint64_t>(run_seed) ^ h;  // splitmix64
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

Scenario load_scenario(const std::string& path, const std::vector<std::string>& overrides) {
  ScenarioValues values;
  if (!path.empty()) load_toml_file(values, path);
  for (const auto& o : overrides) apply_override(values, o);
  return resolve(values);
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

const char* to_string(RoadType type) {
  switch (type) {
    case RoadType::kNone: return "none";
    case RoadType::kBump: return "bump";
    case RoadType::kStep: return "step";
    case RoadType::kSine: return "sine";
    case RoadType::kIso8608: return "iso8608";
    case RoadType::kCsv: return "csv";
  }
  return "?";
}

}  // namespace qcar
