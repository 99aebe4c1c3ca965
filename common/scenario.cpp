#include "common/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "common/csv.hpp"
#include "common/errors.hpp"
#include "common/scenario_detail.hpp"
#include "common/text_file.hpp"

namespace qcar {
namespace {

using detail::describe_allowed;
using detail::fail_value;

std::string steps_text(double steps) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.6g", steps);
  return buffer;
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
  for (const auto& [type, name] : detail::kRoadTypes)
    if (s == name) return type;
  QCAR_DEMAND(false);  // the key's choices admit only these
  return RoadType::kNone;
}

// Relative paths in a file are relative to that file; on --set, to the working directory.
std::string resolved_path(const ScenarioValues& values, const std::string& key) {
  const auto& e = values.entry(key);
  std::filesystem::path path(std::get<std::string>(e.value));
  if (path.is_relative() && e.origin != "--set") path = std::filesystem::path(values.base_directory) / path;
  return path.lexically_normal().string();
}

// The data file `key` names, parsed. Its content is taken from `known`
// (received, or read by an earlier resolve) while `key` still names the same
// path, else read from the file. It is kept in `out`, whose files together
// stay within kMaxDataFilesBytes.
NumericTable read_data_file(std::map<std::string, DataFile>& out, const std::map<std::string, DataFile>& known,
                            const ScenarioEntry& e, const std::string& key, const std::string& path,
                            std::size_t columns) {
  std::size_t others = 0;
  for (const auto& [other, file] : out) others += file.content.size();
  const auto it = known.find(key);
  DataFile file{path, ""};
  if (it != known.end() && it->second.path == path) {
    file.content = it->second.content;
  } else {
    try {
      file.content = read_text_file(path, "CSV file");
    } catch (const InputError& error) {
      throw InputError(e.origin + ": " + key + ": " + error.what());
    }
  }
  if (others + file.content.size() > kMaxDataFilesBytes)
    throw InputError(e.origin + ": " + key + ": " + path + ": " + std::to_string(file.content.size()) +
                     " bytes; the data files of a scenario travel to the participants in the run configuration "
                     "and may total at most " +
                     std::to_string(kMaxDataFilesBytes) + " bytes (4 MiB)" +
                     (others > 0 ? ", of which its other files take " + std::to_string(others) : ""));
  try {
    const NumericTable table = parse_numeric_csv(file.content, path, columns);
    out[key] = std::move(file);
    return table;
  } catch (const InputError& error) {
    throw InputError(e.origin + ": " + key + ": " + error.what());
  }
}

void load_road_csv(RoadConfig& road, ScenarioValues& values, const std::map<std::string, DataFile>& known) {
  const auto& e = values.entry("road.file");
  const std::string& file = std::get<std::string>(e.value);
  if (file.empty()) fail_value(e.origin, "road.file", e.value, "road.type = \"csv\" needs a file");
  road.file = resolved_path(values, "road.file");
  const NumericTable table = read_data_file(values.data_files, known, e, "road.file", road.file, 2);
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

NetworkLinkConfig resolve_link(Resolver& r, ScenarioValues& values, const std::map<std::string, DataFile>& known,
                               const std::string& link, const RunConfig& run) {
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
    const NumericTable t =
        read_data_file(values.data_files, known, r.entry(p + "trace"), p + "trace", c.trace_file, c.trace_histogram ? 2 : 1);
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

std::int64_t road_preview_steps(const Scenario& s) {
  if (s.controller.type != ControllerType::kDbc || s.controller.road != RoadTerm::kPreview) return -1;
  return s.controller.preview_ns / s.run.step_ns;
}

Scenario resolve(const ScenarioValues& values) {
  Resolver r(values);
  Scenario s;
  s.values = values;
  // s.values keeps the files this scenario reads, and only those.
  ScenarioValues& files = s.values;
  const std::map<std::string, DataFile> known = std::move(files.data_files);
  files.data_files.clear();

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
  s.run.record_batch = r.integer("run.record_batch");
  s.run.block = r.integer("run.block");
  s.run.pacing = r.text("run.pacing") == "realtime" ? Pacing::kRealtime : Pacing::kLockstep;
  // Pipelining is lockstep only: in real time there is no schedule to run ahead of.
  s.run.schedule = r.text("run.schedule") == "dependencies" && s.run.pacing == Pacing::kLockstep
                       ? Schedule::kDependencies
                       : Schedule::kStepOrder;
  s.run.realtime_scale = r.number("run.realtime_scale");
  if (!r.text("run.security").empty()) s.run.security_dir = resolved_path(values, "run.security");
  s.run.wall_clock_links =
      r.text("run.wall_clock_links") == "qcar-link" ? WallClockLinks::kQcarLink : WallClockLinks::kReceiver;
  if (s.run.wall_clock_links == WallClockLinks::kQcarLink && s.run.pacing != Pacing::kRealtime)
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
  if (s.road.type == RoadType::kCsv) load_road_csv(s.road, files, known);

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

  s.network.sensor = resolve_link(r, files, known, "sensor", s.run);
  s.network.command = resolve_link(r, files, known, "command", s.run);
  s.controller.compensate_network = r.text("controller.compensate") == "network";
  const std::string road = r.text("controller.road");
  s.controller.road = road == "estimate"       ? RoadTerm::kEstimate
                      : road == "estimate_raw" ? RoadTerm::kEstimateRaw
                      : road == "preview"      ? RoadTerm::kPreview
                                               : RoadTerm::kIgnore;
  if (s.controller.compensate_network)
    s.controller.model_delay_ns = s.actuator.delay_ns + s.network.sensor.nominal_delay_ns(s.run.step_ns) +
                                  s.network.command.nominal_delay_ns(s.run.step_ns);
  if (r.number("controller.preview") == -1) {
    s.controller.preview_ns = s.controller.model_delay_ns;
  } else {
    if (r.number("controller.preview") < 0) {
      const auto& e = r.entry("controller.preview");
      fail_value(e.origin, "controller.preview", e.value, "must be " + describe_allowed(*find_key("controller.preview")));
    }
    s.controller.preview_ns = r.whole_steps("controller.preview", s.run.step_ns);
  }
  // The longest cycle plant -> controller -> actuator -> plant spans the
  // plant's step, the actuator's lead (at most d) and the links' delays. The
  // orchestrator flushes grants in halves of the lookahead and the
  // participants send records in quarters of it, so four cycles keep a
  // whole cycle of grants in hand when the records of a quarter leave
  // (measured before blocks: 2 cycles 38 us per paper step, 4 cycles 33 us,
  // 8 no better). With blocks each grant sample costs every role a
  // receive and an acknowledgement per block it covers, so sixteen: 12.6
  // against 13.7 us per paper step, faster in 10 of 12 alternating runs,
  // and 32 or 64 cycles no better.
  if (s.run.lookahead_steps == -1) {
    const std::int64_t h = s.run.step_ns;
    const std::int64_t cycle = 2 + s.actuator.delay_ns / h + s.network.sensor.nominal_delay_ns(h) / h +
                               s.network.command.nominal_delay_ns(h) / h;
    const auto most = static_cast<std::int64_t>(find_key("run.lookahead")->max);  // what a user could set
    s.run.lookahead_steps = std::clamp<std::int64_t>(16 * cycle, 64, most);
  }
  // A quarter of the lookahead: the orchestrator, which grants in halves of
  // it, always has records coming while the participants still hold grants.
  // run.record_batch and run.block: -1 or 1..64 steps a sample, more than 1 only in lockstep.
  const auto check_steps_per_sample = [&](const char* key, std::int64_t value, const char* in_real_time) {
    const ScenarioEntry& e = values.entry(key);
    if (value == 0) fail_value(e.origin, key, e.value, "must be " + describe_allowed(*find_key(key)));
    if (value > 1 && s.run.pacing == Pacing::kRealtime)
      fail_value(e.origin, key, e.value, std::string("needs run.pacing = \"lockstep\" (") + in_real_time + ")");
  };
  check_steps_per_sample("run.record_batch", s.run.record_batch, "in real time every output is recorded as it comes");
  if (s.run.record_batch == -1)
    s.run.record_batch =
        s.run.pacing == Pacing::kRealtime ? 1 : std::clamp<std::int64_t>(s.run.lookahead_steps / 4, 1, 64);
  // Blocks travel as records samples (docs/protocol.md, "Blocks"), by
  // default of the loop's span S (loop_span_steps()), each role's blocks
  // starting at its phase (graph::block_phase_steps): the plant's block b
  // needs the actuator's block b, whose last force needs the controller's
  // block b - 1, which needs the plant's block b - 1. And at most
  // run.record_batch and a quarter of the lookahead, so that the grants (in
  // halves of it) always cover the block and the orchestrator has rows
  // coming while the participants hold grants.
  check_steps_per_sample("run.block", s.run.block, "in real time every output is sent as it comes");
  const ScenarioEntry& block = values.entry("run.block");
  if (s.run.block > 1 && s.run.record_batch == 1)
    fail_value(block.origin, "run.block", block.value,
               "needs run.record_batch other than 1 (derived, it is 1 when run.lookahead < 8): a block is a records "
               "sample, which the consumer reads too");
  if (s.run.block > 1 && s.run.schedule != Schedule::kDependencies)
    fail_value(block.origin, "run.block", block.value,
               "blocks are off with run.schedule = \"step_order\" (no role runs ahead, so a block could never be "
               "whole): leave run.block unset, or 1");
  if (s.run.block == -1) {
    const std::int64_t span = loop_span_steps(s.actuator, s.network, s.run.step_ns);
    // run.schedule = "step_order": no role runs ahead, so a block is one step.
    s.run.block =
        s.run.pacing == Pacing::kRealtime || s.run.record_batch == 1 || s.run.schedule != Schedule::kDependencies
            ? 1
            : std::clamp<std::int64_t>(std::min({span, s.run.record_batch, s.run.lookahead_steps / 4}), 1, 64);
  }
  return s;
}

std::int64_t actuator_cells(const ActuatorConfig& config, TimeNs step_ns) {
  return config.cells == 0 ? config.delay_ns / step_ns : config.cells;
}

std::int64_t actuator_substeps(const ActuatorConfig& config, TimeNs step_ns) {
  const std::int64_t delay_steps = config.delay_ns / step_ns;
  if (delay_steps == 0) return 1;
  const double cells = static_cast<double>(actuator_cells(config, step_ns));
  return std::max<std::int64_t>(
      1, static_cast<std::int64_t>(std::ceil(cells / (static_cast<double>(delay_steps) * config.courant) - 1e-12)));
}

std::int64_t actuator_lead_steps(const ActuatorConfig& config, TimeNs step_ns) {
  return config.delay_ns / step_ns > 0 ? actuator_cells(config, step_ns) / actuator_substeps(config, step_ns) : 0;
}

std::int64_t loop_span_steps(const ActuatorConfig& actuator, const NetworkConfig& network, TimeNs step_ns) {
  // No lead and no delay: 1, the controller's command k needs the state k.
  return 1 + actuator_lead_steps(actuator, step_ns) + network.sensor.delay_ns / step_ns +
         network.command.delay_ns / step_ns;
}

TimeNs NetworkLinkConfig::nominal_delay_ns(TimeNs step_ns) const {
  const double jitter_steps = jitter == JitterType::kNone ? 0.0 : jitter_mean_s * 1e9 / static_cast<double>(step_ns);
  return delay_ns + std::llround(jitter_steps) * step_ns;
}

std::uint64_t derive_seed(std::int64_t run_seed, const std::string& name) {
  std::uint64_t z = static_cast<std::uint64_t>(run_seed) ^ fnv1a64(name);  // splitmix64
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

Scenario load_scenario_text(const std::string& text, const std::string& source_name) {
  ScenarioValues values;
  load_toml_text(values, text, source_name);
  return resolve(values);
}

}  // namespace qcar
