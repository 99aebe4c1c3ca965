// A sweep directory's files: its plan (sweep.json) and its table
// (sweep.csv), shared by the sweep's execution and its merge.
#include "studies/sweep_table.hpp"

#include <algorithm>
#include <filesystem>
#include <map>
#include <sstream>
#include <utility>

#include <nlohmann/json.hpp>

#include "common/data_files.hpp"
#include "common/errors.hpp"
#include "common/text_file.hpp"
#include "results/json_text.hpp"

namespace qcar::sweep_table {
namespace {

// The columns of sweep.csv after the varied keys.
constexpr const char* kResultColumns =
    "status,diverged,diverged_at,rms_body_acc,rms_body_acc_wk,peak_body_disp,peak_susp_travel,rms_tire_load,stable,"
    "spectral_radius,delay_modelled,delay_actuator,delay_sensor_mean,delay_command_mean,lost_sensor,"
    "lost_command,delay_effective_mean,delay_mismatch,run_dir";

// One CSV field, quoted when it must be (quotes doubled).
std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
  return quoted + "\"";
}

}  // namespace

std::string result_row(const Scenario* scenario, const RunSummary* s, const std::string& status,
                       const std::string& run_dir) {
  const auto num = format_double;  // round-trip exact
  std::string row = csv_field(status);
  if (s == nullptr || scenario == nullptr) return row + std::string(18, ',') + run_dir;
  const double h = to_seconds(scenario->run.step_ns);
  const auto& o = s->outcome;
  const auto& e = o.effective_delay;
  row += std::string(",") + (o.diverged ? "true" : "false");
  row += "," + (o.diverged_at_ns ? num(to_seconds(*o.diverged_at_ns)) : std::string());
  row += "," + num(s->metrics.rms_body_acc) + "," + num(s->metrics.rms_body_acc_wk) + "," +
         num(s->metrics.peak_body_disp) + "," +
         num(s->metrics.peak_susp_travel) + "," + num(s->metrics.rms_tire_load);
  if (s->stability.analysed)
    row += std::string(",") + (s->stability.stable ? "true" : "false") + "," + num(s->stability.spectral_radius);
  else
    row += ",,";  // not analysed (its summary.json says why)
  row += "," + num(to_seconds(scenario->controller.model_delay_ns)) + "," + num(to_seconds(scenario->actuator.delay_ns));
  row += "," + num(o.sensor_link.mean_delay_steps() * h) + "," + num(o.command_link.mean_delay_steps() * h);
  row += "," + std::to_string(o.sensor_link.lost) + "," + std::to_string(o.command_link.lost);
  row += "," + (e.count > 0 ? num(e.mean_steps() * h) : std::string());
  row += "," + (e.count > 0 ? num(e.mean_steps() * h - to_seconds(scenario->controller.model_delay_ns)) : std::string());
  return row + "," + run_dir;
}

std::string shard_name(const SweepShard& s) { return std::to_string(s.index) + "/" + std::to_string(s.count); }

// Run i's directory inside the sweep's: "runs/0012".
std::string run_dir_name(std::size_t i) {
  char name[32];
  std::snprintf(name, sizeof name, "runs/%04zu", i);
  return name;
}

// The indices of the runs in `shard`, of `runs` in all, in order.
std::vector<std::size_t> runs_of(const SweepShard& shard, std::size_t runs) {
  std::vector<std::size_t> mine;
  for (std::size_t i = 0; i < runs; ++i)
    if (shard.contains(i)) mine.push_back(i);
  return mine;
}

namespace {

// The fields of one CSV line as csv_field() writes them (quotes doubled).
std::vector<std::string> csv_fields(const std::string& line) {
  std::vector<std::string> fields(1);
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted && c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
      fields.back() += '"';
      ++i;
    } else if (c == '"') {
      quoted = !quoted;
    } else if (c == ',' && !quoted) {
      fields.emplace_back();
    } else {
      fields.back() += c;
    }
  }
  return fields;
}

Outcome outcome_of(const std::string& status) {
  if (status == "ok") return Outcome::kOk;
  if (status == "diverged") return Outcome::kDiverged;
  if (status.rfind("invalid: ", 0) == 0) return Outcome::kInvalid;
  if (status.rfind("failed: ", 0) == 0) return Outcome::kFailed;
  return Outcome::kNotDone;  // pending or interrupted
}

}  // namespace

bool is_done(Outcome o) { return o == Outcome::kOk || o == Outcome::kDiverged || o == Outcome::kInvalid; }

std::vector<SweepDataFile> sweep_data_files(const SweepOptions& o, const Scenario& base) {
  std::map<std::pair<std::string, std::string>, std::string> read;  // (key, path) -> fnv1a64
  const auto add = [&](const Scenario& s) {
    for (const auto& [key, file] : s.values.data_files) read[{key, file.path}] = fnv1a64_hex(file.content);
  };
  add(base);
  for (const SweepAxis& axis : o.axes) {
    const bool names_a_file = std::any_of(axis.keys.begin(), axis.keys.end(), [](const std::string& key) {
      const KeySpec* spec = find_key(key);
      return spec != nullptr && spec->unit == "path";
    });
    if (!names_a_file) continue;
    for (const auto& tuple : axis.tuples) {
      std::vector<std::string> overrides = o.base_overrides;
      for (std::size_t k = 0; k < axis.keys.size(); ++k) overrides.push_back(axis.keys[k] + "=" + tuple[k]);
      try {
        add(load_scenario(o.scenario_path, overrides));
      } catch (const InputError&) {
      }
    }
  }
  std::vector<SweepDataFile> files;
  for (const auto& [key_path, fnv] : read) files.push_back({key_path.first, key_path.second, fnv});
  return files;
}

std::string data_files_difference(const std::vector<SweepDataFile>& then, const std::vector<SweepDataFile>& now) {
  const auto named = [](const SweepDataFile& f) { return f.key + " " + f.path; };
  for (const SweepDataFile& t : then) {
    const auto same = std::find_if(now.begin(), now.end(),
                                   [&](const SweepDataFile& n) { return n.key == t.key && n.path == t.path; });
    if (same == now.end()) return named(t) + " (no longer read)";
    if (same->fnv1a64 != t.fnv1a64) return named(t);
  }
  for (const SweepDataFile& n : now)
    if (std::none_of(then.begin(), then.end(),
                     [&](const SweepDataFile& t) { return n.key == t.key && n.path == t.path; }))
      return named(n) + " (not read before)";
  return "";
}

std::string plan_json(const SweepOptions& o, const std::string& base_toml, const std::vector<SweepDataFile>& files) {
  nlohmann::ordered_json j;
  j["qcar_sweep_plan"] = 1;
  j["scenario"] = o.scenario_path;
  j["set"] = o.base_overrides;
  j["vary"] = o.varies;  // as given; the axes below are what runs
  auto& axes = j["axes"] = nlohmann::ordered_json::array();
  for (const auto& a : o.axes) axes.push_back({{"keys", a.keys}, {"values", a.tuples}});
  j["base_scenario_toml"] = base_toml;  // the resolved base: a changed scenario file is refused on resume
  auto& data = j["data_files"] = nlohmann::ordered_json::array();  // and so is a data file with other contents
  for (const SweepDataFile& f : files) data.push_back({{"key", f.key}, {"path", f.path}, {"fnv1a64", f.fnv1a64}});
  if (o.shard.count > 1) j["shard"] = {{"index", o.shard.index}, {"count", o.shard.count}};
  return json_text(j, 2) + "\n";
}

Plan read_plan(const std::string& dir, const std::string& flag) {
  const std::string plan_path = dir + "/" + kPlanFile;
  if (!std::filesystem::is_regular_file(plan_path))
    throw InputError(flag + " " + dir + ": no " + kPlanFile + " (not a sweep directory of this qcar version)");
  Plan plan;
  SweepOptions& options = plan.options;
  try {
    const auto j = nlohmann::json::parse(read_text_file(plan_path, flag));
    options.scenario_path = j.at("scenario").get<std::string>();
    options.base_overrides = j.at("set").get<std::vector<std::string>>();
    options.varies = j.at("vary").get<std::vector<std::string>>();
    for (const auto& a : j.at("axes"))
      options.axes.push_back({a.at("keys").get<std::vector<std::string>>(),
                              a.at("values").get<std::vector<std::vector<std::string>>>()});
    plan.base_toml = j.at("base_scenario_toml").get<std::string>();
    if (j.contains("data_files")) {
      plan.data_files.emplace();
      for (const auto& f : j.at("data_files"))
        plan.data_files->push_back(
            {f.at("key").get<std::string>(), f.at("path").get<std::string>(), f.at("fnv1a64").get<std::string>()});
    }
    if (j.contains("shard")) {
      options.shard = {j.at("shard").at("index").get<int>(), j.at("shard").at("count").get<int>()};
      if (options.shard.count < 1 || options.shard.index < 0 || options.shard.index >= options.shard.count)
        throw InputError(flag + " " + dir + ": " + kPlanFile + " names an impossible shard");
    }
  } catch (const nlohmann::json::exception& e) {
    throw InputError(flag + " " + dir + ": " + kPlanFile + " is unreadable: " + e.what());
  }
  options.out_dir = dir;
  return plan;
}

namespace {

// sweep.csv's first line for `options`.
std::string csv_header(const SweepOptions& options) {
  std::string text;
  for (const auto& axis : options.axes)
    for (const auto& key : axis.keys) text += key + ",";
  return text + kResultColumns;
}

}  // namespace

// The rows of DIR/sweep.csv, without their varied values, one per run of
// `mine` (the shard's runs, in order; empty for a row not written yet).
// InputError naming the file and line for a header that is not this
// sweep's, a row torn or edited (its field count, varied values or run_dir
// are not its run's), or a row too many.
std::vector<std::string> read_rows(const std::string& dir, const SweepOptions& options, const CrossProduct& points,
                                   const std::vector<std::size_t>& mine, const std::string& flag) {
  std::size_t varied = 0;
  for (const auto& axis : options.axes) varied += axis.keys.size();
  const std::size_t fields_per_row = varied + csv_fields(kResultColumns).size();
  const std::string path = dir + "/sweep.csv";
  std::istringstream csv(std::filesystem::exists(path) ? read_text_file(path, flag) : std::string());
  std::vector<std::string> rows;
  std::string line;
  const auto refuse = [&](std::size_t line_number, const std::string& why) {
    throw InputError(flag + " " + dir + ": sweep.csv:" + std::to_string(line_number) + ": " + why +
                     " (a torn or edited file; qcar writes it whole)");
  };
  if (std::getline(csv, line) && line != csv_header(options))
    refuse(1, "the header is not this sweep's, expected '" + csv_header(options) + "'");
  while (std::getline(csv, line)) {
    const std::size_t line_number = rows.size() + 2;
    if (rows.size() == mine.size()) refuse(line_number, "a row beyond the " + std::to_string(mine.size()) + " planned");
    const auto fields = csv_fields(line);
    if (fields.size() != fields_per_row)
      refuse(line_number, "has " + std::to_string(fields.size()) + " fields, expected " + std::to_string(fields_per_row));
    const std::size_t run = mine[rows.size()];
    const SweepPoint point = points[run];
    for (std::size_t f = 0; f < varied; ++f) {
      const std::string& o = point.overrides[f];
      if (fields[f] != o.substr(o.find('=') + 1))
        refuse(line_number, "column " + std::to_string(f + 1) + " is '" + fields[f] + "', but run " +
                                std::to_string(run) + " has " + o);
    }
    if (fields.back() != run_dir_name(run))
      refuse(line_number, "run_dir is '" + fields.back() + "', expected " + run_dir_name(run));
    std::string row;
    // As csv_field() wrote it.
    for (std::size_t f = varied; f < fields.size(); ++f) row += (f > varied ? "," : "") + csv_field(fields[f]);
    rows.push_back(row);
  }
  rows.resize(mine.size());
  return rows;
}

// One row per planned run, in combination order; an empty row is pending.
std::string sweep_csv(const SweepOptions& options, const CrossProduct& points,
                      const std::vector<std::string>& rows) {
  std::string text = csv_header(options) + "\n";
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!options.shard.contains(i)) continue;
    for (const auto& o : points[i].overrides) text += csv_field(o.substr(o.find('=') + 1)) + ",";
    text += (rows[i].empty() ? result_row(nullptr, nullptr, "pending", run_dir_name(i)) : rows[i]) + "\n";
  }
  return text;
}

void tally(SweepResult& result, Outcome o) {
  ++result.runs;
  result.failed += o == Outcome::kFailed;
  result.diverged += o == Outcome::kDiverged;
  result.invalid += o == Outcome::kInvalid;
  result.not_done += o == Outcome::kNotDone;
}

Outcome row_outcome(const std::string& row) {
  // An empty row never started; the others say in their status.
  return row.empty() ? Outcome::kNotDone : outcome_of(csv_fields(row).front());
}

}  // namespace qcar::sweep_table
