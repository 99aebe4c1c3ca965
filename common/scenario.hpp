// Scenario: every key the project accepts, its type, unit, default and
// allowed range, in one table (scenario_keys()). The TOML loader, the
// --set parser, the validator and the documentation all read that table.
//
// Resolution order: table defaults, then the TOML file, then --set
// overrides; resolve() then validates every value and the cross-key rules
// (delays are whole steps, ...). Every failure throws InputError naming
// where the value came from (file:line or --set), the key, the value and
// what is allowed.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <variant>
#include <vector>

#include "common/data_files.hpp"
#include "common/time.hpp"

namespace qcar {

enum class ValueType { kFloat, kInteger, kString, kFloatArray };

using Value = std::variant<double, std::int64_t, std::string, std::vector<double>>;

struct KeySpec {
  std::string key;
  ValueType type;
  Value default_value;
  std::string unit;
  std::string description;
  double min = -1e300;  // numeric keys: allowed closed or open interval
  double max = 1e300;
  bool min_exclusive = false;
  std::vector<std::string> choices = {};  // string keys with a fixed set
  std::size_t array_length = 0;           // kFloatArray
  // What the docs and errors call allowed, where min and max alone would
  // mislead (a hole in the range: record_batch 0, preview -1 < P < 0).
  std::string allowed = "";
};

const std::vector<KeySpec>& scenario_keys();
const KeySpec* find_key(const std::string& key);

struct ScenarioEntry {
  Value value;
  std::string origin;  // "default", "file.toml:12" or "--set"
};

// Key -> value, ordered as the key table.
class ScenarioValues {
 public:
  ScenarioValues();  // all defaults
  const ScenarioEntry& entry(const std::string& key) const;
  void set(const std::string& key, Value value, std::string origin);
  const std::vector<std::string>& keys() const { return keys_; }
  // Directory that relative paths (road.file) are resolved against.
  std::string base_directory = ".";
  // Key -> the data file it names, as read by resolve() or received in a
  // run configuration. resolve() uses a file's content only while the key
  // still resolves to its path, so a changed key reads its new file.
  std::map<std::string, DataFile> data_files;

 private:
  std::vector<std::string> keys_;
  std::map<std::string, ScenarioEntry> entries_;
};

// Overlays a TOML file. Throws InputError with file:line on a syntax error,
// an unknown key or a value of the wrong type.
void load_toml_file(ScenarioValues& values, const std::string& path);
// Overlays TOML text (e.g. a run configuration received from elsewhere).
void load_toml_text(ScenarioValues& values, const std::string& text, const std::string& source_name);
// Applies one "key=value" override.
void apply_override(ScenarioValues& values, const std::string& assignment);

// The key table as a Markdown table: key, type, default, unit, allowed, meaning.
std::string key_reference_markdown();

// Round-trip exact TOML rendering of every key (defaults included).
std::string to_toml(const ScenarioValues& values);
// What the participants of a distributed run receive: to_toml() with each
// data file's key set to its resolved path, then the files' contents
// (common/data_files.hpp). load_toml_text() reads both back.
std::string to_run_config_toml(const ScenarioValues& values);
std::string format_value(const Value& value);
// The shortest %g text that reads back as the same double ("45.0" for 45).
std::string format_double(double v);

// run.pacing: the orchestrator's steps (lockstep) or the wall clock's.
enum class Pacing { kLockstep, kRealtime };
// run.schedule: may a role with a lead publish ahead of its input?
enum class Schedule { kDependencies, kStepOrder };
// run.wall_clock_links: in real time, the receivers apply the links'
// delays, or a qcar-link relay process per link does.
enum class WallClockLinks { kReceiver, kQcarLink };

struct RunConfig {
  TimeNs duration_ns;
  TimeNs step_ns;
  std::int64_t seed;
  double abort_above_m;
  std::int64_t record_every;
  std::int64_t lookahead_steps;  // lockstep: steps granted ahead of the current one (run.lookahead = -1 resolved)
  // kDependencies: a role with a lead publishes ahead of its input
  // (docs/protocol.md, "Pipelining"); resolved to kStepOrder in real time.
  Schedule schedule;
  // Lockstep over DDS: steps of a participant's outputs sent to the
  // orchestrator in one records sample (run.record_batch = -1 resolved; 1:
  // each output to the orchestrator on its own, as in real-time pacing).
  std::int64_t record_batch;
  // Lockstep over DDS: the most steps of a producer's outputs that reach its
  // consumer in one block sample (run.block = -1 resolved; 1: each output
  // on its own, as in real-time pacing; docs/protocol.md, "Blocks").
  std::int64_t block;
  Pacing pacing;
  double realtime_scale;  // wall seconds per simulated second
  WallClockLinks wall_clock_links;  // in real time, who applies the links' delays
  std::string security_dir;  // run.security, resolved; empty: off
  std::int64_t steps() const { return duration_ns / step_ns; }  // rows are 0..steps()
};

struct VehicleParams {
  double m1_kg, m2_kg;        // wheel, body
  double k1_N_per_m;          // tire
  double k2_N_per_m;          // suspension
  double b1_Ns_per_m;         // tire
  double b2_Ns_per_m;         // suspension
  double speed_m_per_s;
};

enum class PlantIntegrator { kCvode, kExact };

struct PlantConfig {
  std::array<double, 4> initial_state;  // x1, x2, x1', x2'
  PlantIntegrator integrator;
  double rtol, atol;
  std::int64_t max_internal_steps;
};

enum class RoadType { kNone, kBump, kStep, kSine, kIso8608, kCsv };

struct RoadConfig {
  RoadType type;
  double height_m, length_m, start_m;
  double amplitude_m, wavelength_m;
  char iso_class;
  std::int64_t components;
  double fade_in_m;
  double n_min_cycles_per_m, n_max_cycles_per_m;
  std::uint64_t seed;
  std::string file;  // resolved path, csv only
  std::vector<double> csv_distance_m, csv_height_m;
};

struct ActuatorConfig {
  TimeNs delay_ns;
  std::int64_t cells;  // 0: one cell per step (Courant 1, exact shift)
  double courant;
  double lag_s;    // 0: no lag
  double limit_N;  // 0: no saturation
};

// The transport-delay PDE's upwind grid (actuator/transport_delay.hpp): its
// cells, the fewest sub-steps per step that keep the Courant number at or
// below actuator.courant, and so the steps by which the actuator's output
// runs ahead of its input (cells / sub-steps; 0 without delay).
std::int64_t actuator_cells(const ActuatorConfig& config, TimeNs step_ns);
std::int64_t actuator_substeps(const ActuatorConfig& config, TimeNs step_ns);
std::int64_t actuator_lead_steps(const ActuatorConfig& config, TimeNs step_ns);

enum class ControllerType { kPassive, kSfc, kDbc };
enum class PredictorForm { kExact, kOde };
// What the DBC's prediction does with the road (controller.road).
// kEstimate separates the road from actuator error in the residual;
// kEstimateRaw takes the whole residual for road (docs/road-aware-dbc.md).
enum class RoadTerm { kIgnore, kEstimate, kEstimateRaw, kPreview };

struct ControllerConfig {
  ControllerType type;
  std::array<double, 4> gain;
  TimeNs model_delay_ns;  // resolved: with compensate = network, actuator + nominal network delays
  PredictorForm predictor;
  double rtol, atol;
  bool compensate_network;
  RoadTerm road;  // for the DBC; the other laws predict nothing
  TimeNs preview_ns;  // road = preview: how far ahead the road is known (resolved; default model_delay_ns)
};

enum class JitterType { kNone, kUniform, kNormal, kExponential, kLognormal, kGamma };
enum class LossType { kNone, kBernoulli, kGilbertElliott };

// One network link of the delivery schedule (network.sensor, network.command).
struct NetworkLinkConfig {
  std::string name;
  TimeNs delay_ns = 0;
  JitterType jitter = JitterType::kNone;
  double jitter_mean_s = 0, jitter_std_s = 0;
  std::string trace_file;  // resolved path; empty: none
  bool trace_histogram = false;
  std::vector<double> trace_delay_s, trace_weight;
  LossType loss = LossType::kNone;
  double loss_probability = 0;
  double ge_good_to_bad = 0, ge_bad_to_good = 1, ge_loss_good = 0, ge_loss_bad = 1;
  bool hold_on_missing = true;
  bool use_out_of_order = false;
  TimeNs max_delay_ns = 1'000'000'000;
  std::uint64_t seed = 0;  // derived from run.seed and the link name
  // The constant delay plus the jitter's mean, rounded to whole steps.
  TimeNs nominal_delay_ns(TimeNs step_ns) const;
  // Delivers sample k at step k: no delay, jitter, trace or loss.
  bool ideal() const {
    return delay_ns == 0 && jitter == JitterType::kNone && trace_file.empty() && trace_delay_s.empty() &&
           loss == LossType::kNone;
  }
};

struct NetworkConfig {
  NetworkLinkConfig sensor, command;
};

// The loop plant -> controller -> actuator -> plant in steps, at the links'
// base delays: the plant's step, the sensor and command links' delays and
// the actuator's lead. run.block's default: blocks that long, each role's
// starting at its phase (graph::block_phase_steps), are whole for all.
std::int64_t loop_span_steps(const ActuatorConfig& actuator, const NetworkConfig& network, TimeNs step_ns);

struct Scenario {
  ScenarioValues values;
  RunConfig run;
  VehicleParams vehicle;
  PlantConfig plant;
  RoadConfig road;
  ActuatorConfig actuator;
  ControllerConfig controller;
  NetworkConfig network;
};

// The road preview's horizon P in steps when the controller takes one (a
// DBC with controller.road = "preview"), else -1.
std::int64_t road_preview_steps(const Scenario& scenario);

// Seed of a named random stream: run.seed mixed with the name (splitmix64 of FNV-1a).
std::uint64_t derive_seed(std::int64_t run_seed, const std::string& stream_name);

Scenario resolve(const ScenarioValues& values);

// Defaults, then the file (if non-empty), then the overrides; resolved.
Scenario load_scenario(const std::string& path, const std::vector<std::string>& overrides);
// Defaults, then TOML text (a run configuration's, named `source_name` in errors); resolved.
Scenario load_scenario_text(const std::string& text, const std::string& source_name);

const char* to_string(ControllerType type);
const char* to_string(PredictorForm form);
const char* to_string(RoadTerm road);
const char* to_string(RoadType type);

}  // namespace qcar
