#include "orchestrator/sweep.hpp"

#include "orchestrator/progress.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <sstream>
#include <thread>

#include "common/errors.hpp"

namespace qcar {
namespace {

std::vector<std::string> split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  std::stringstream stream(text);
  std::string part;
  while (std::getline(stream, part, separator)) parts.push_back(part);
  if (!text.empty() && text.back() == separator) parts.emplace_back();
  return parts;
}

bool parse_double(const std::string& text, double& out) {
  char* end = nullptr;
  out = std::strtod(text.c_str(), &end);
  return !text.empty() && end == text.c_str() + text.size() && std::isfinite(out);
}

std::string number_text(double v) {
  char buffer[40];
  std::snprintf(buffer, sizeof buffer, "%.12g", v);
  return buffer;
}

// The columns of sweep.csv after the varied keys.
constexpr const char* kResultColumns =
    "status,diverged,diverged_at,rms_body_acc,rms_body_acc_wk,peak_body_disp,peak_susp_travel,rms_tire_load,stable,"
    "spectral_radius,delay_modelled,delay_actuator,delay_sensor_mean,delay_command_mean,lost_sensor,"
    "lost_command,delay_effective_mean,delay_mismatch,run_dir";

std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
  return quoted + "\"";
}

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
  row += std::string(",") + (s->stability.stable ? "true" : "false") + "," + num(s->stability.spectral_radius);
  row += "," + num(to_seconds(scenario->controller.model_delay_ns)) + "," + num(to_seconds(scenario->actuator.delay_ns));
  row += "," + num(o.sensor_link.mean_delay_steps() * h) + "," + num(o.command_link.mean_delay_steps() * h);
  row += "," + std::to_string(o.sensor_link.lost) + "," + std::to_string(o.command_link.lost);
  row += "," + (e.count > 0 ? num(e.mean_steps() * h) : std::string());
  row += "," + (e.count > 0 ? num(e.mean_steps() * h - to_seconds(scenario->controller.model_delay_ns)) : std::string());
  return row + "," + run_dir;
}

}  // namespace

SweepAxis parse_vary(const std::string& text) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size())
    throw InputError("--vary " + text + ": expected KEY=START:STOP:STEP or KEY=V1,V2,...");
  SweepAxis axis;
  axis.keys = split(text.substr(0, eq), ',');
  for (const auto& key : axis.keys)
    if (find_key(key) == nullptr) ScenarioValues().set(key, 0.0, "--vary " + text);  // throws, naming the key
  const std::string spec = text.substr(eq + 1);
  const auto range = split(spec, ':');
  std::vector<std::string> values;
  if (range.size() == 3) {
    double start, stop, step;
    if (!parse_double(range[0], start) || !parse_double(range[1], stop) || !parse_double(range[2], step))
      throw InputError("--vary " + text + ": START:STOP:STEP must be three numbers");
    if (!(step > 0) || stop < start)
      throw InputError("--vary " + text + ": needs STEP > 0 and STOP >= START");
    const double count = std::floor((stop - start) / step + 1e-9) + 1;
    if (count > 1e6) throw InputError("--vary " + text + ": more than a million values");
    for (long i = 0; i < static_cast<long>(count); ++i)
      values.push_back(number_text(start + static_cast<double>(i) * step));
  } else if (range.size() == 1) {
    values = split(spec, ',');
    for (const auto& v : values)
      if (v.empty()) throw InputError("--vary " + text + ": empty value in the list");
  } else {
    throw InputError("--vary " + text + ": expected START:STOP:STEP or a comma-separated list");
  }
  // Wrong types fail the whole sweep now; range and cross-key problems become rows.
  for (const auto& v : values) {
    for (const auto& key : axis.keys) {
      ScenarioValues probe;
      try {
        apply_override(probe, key + "=" + v);
      } catch (const InputError& e) {
        throw InputError("--vary " + text + ": " + e.what());
      }
    }
    axis.tuples.emplace_back(axis.keys.size(), v);
  }
  return axis;
}

std::vector<SweepPoint> cross_product(const std::vector<SweepAxis>& axes) {
  std::vector<SweepPoint> points(1);
  for (const auto& axis : axes) {
    std::vector<SweepPoint> next;
    for (const auto& p : points)
      for (const auto& tuple : axis.tuples) {
        QCAR_DEMAND(tuple.size() == axis.keys.size());
        SweepPoint q = p;
        for (std::size_t i = 0; i < tuple.size(); ++i) q.overrides.push_back(axis.keys[i] + "=" + tuple[i]);
        next.push_back(std::move(q));
      }
    points = std::move(next);
  }
  return points;
}

SweepResult run_sweep(const SweepOptions& options, const SweepRunner& runner) {
  // The base must be valid on its own: a broken file is an input error, not a row.
  load_scenario(options.scenario_path, options.base_overrides);
  const auto points = cross_product(options.axes);
  std::error_code ec;
  std::filesystem::create_directories(options.out_dir + "/runs", ec);
  if (ec) throw InputError("--out " + options.out_dir + ": cannot create directory: " + ec.message());

  std::vector<std::string> rows(points.size());
  std::vector<int> outcome(points.size(), 0);  // 0 ok, 1 failed, 2 diverged
  std::atomic<std::size_t> next{0}, done{0};
  std::mutex progress_mutex;
  Progress bar(static_cast<std::int64_t>(points.size()), "runs",
               options.progress ? Progress::Style::kBar : Progress::Style::kNone);
  auto worker = [&] {
    for (std::size_t i = next++; i < points.size(); i = next++) {
      char name[32];
      std::snprintf(name, sizeof name, "%04zu", i);
      const std::string run_dir = "runs/" + std::string(name);
      auto overrides = options.base_overrides;
      overrides.insert(overrides.end(), points[i].overrides.begin(), points[i].overrides.end());
      try {
        const Scenario scenario = load_scenario(options.scenario_path, overrides);
        const RunSummary summary = runner(scenario, options.out_dir + "/" + run_dir);
        // One line per row: the full error, with logs, is in the run's summary.json.
        const std::string first_line = summary.error.substr(0, summary.error.find('\n'));
        const std::string status = !summary.complete ? "failed: " + first_line
                                   : summary.outcome.diverged ? "diverged"
                                                              : "ok";
        outcome[i] = !summary.complete ? 1 : summary.outcome.diverged ? 2 : 0;
        rows[i] = result_row(&scenario, &summary, status, run_dir);
      } catch (const InputError& e) {
        outcome[i] = 1;
        rows[i] = result_row(nullptr, nullptr, std::string("invalid: ") + e.what(), run_dir);
      } catch (const std::exception& e) {
        outcome[i] = 1;
        rows[i] = result_row(nullptr, nullptr, std::string("failed: ") + e.what(), run_dir);
      }
      std::lock_guard<std::mutex> lock(progress_mutex);
      bar.update(++done);
    }
  };
  std::vector<std::thread> threads;
  for (int j = 0; j < std::max(1, options.jobs); ++j) threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  bar.finish(static_cast<std::int64_t>(done));

  const std::string path = options.out_dir + "/sweep.csv";
  std::FILE* out = std::fopen(path.c_str(), "w");
  if (out == nullptr) throw InputError("--out " + options.out_dir + ": cannot write " + path);
  std::string header;
  for (const auto& axis : options.axes)
    for (const auto& key : axis.keys) header += key + ",";
  std::fprintf(out, "%s%s\n", header.c_str(), kResultColumns);
  SweepResult result;
  result.runs = points.size();
  for (std::size_t i = 0; i < points.size(); ++i) {
    std::string values;
    for (const auto& o : points[i].overrides) values += csv_field(o.substr(o.find('=') + 1)) + ",";
    std::fprintf(out, "%s%s\n", values.c_str(), rows[i].c_str());
    result.failed += outcome[i] == 1;
    result.diverged += outcome[i] == 2;
  }
  std::fclose(out);
  return result;
}

}  // namespace qcar
