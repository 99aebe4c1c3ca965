#include "orchestrator/sweep.hpp"

#include "orchestrator/progress.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <mutex>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "common/errors.hpp"
#include "common/termination.hpp"
#include "common/text_file.hpp"
#include "orchestrator/output_dir.hpp"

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
    for (long i = 0; i < static_cast<long>(count) && terminating_signal() == 0; ++i)
      values.push_back(number_text(start + static_cast<double>(i) * step));
  } else if (range.size() == 1) {
    values = split(spec, ',');
    for (const auto& v : values)
      if (v.empty()) throw InputError("--vary " + text + ": empty value in the list");
  } else {
    throw InputError("--vary " + text + ": expected START:STOP:STEP or a comma-separated list");
  }
  // Wrong types fail the whole sweep now; range and cross-key problems become rows.
  ScenarioValues probe;  // one for all: building the key table per value took 16 s for a million
  for (const auto& v : values) {
    if (terminating_signal() != 0) throw Interrupted(terminating_signal());
    for (const auto& key : axis.keys) {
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

SweepShard parse_shard(const std::string& text) {
  const auto slash = text.find('/');
  const auto whole = [](const std::string& t, long& v) {
    char* end = nullptr;
    v = std::strtol(t.c_str(), &end, 10);
    return !t.empty() && end == t.c_str() + t.size() && t.find_first_not_of("0123456789") == std::string::npos;
  };
  long k = 0, n = 0;
  if (slash == std::string::npos || !whole(text.substr(0, slash), k) || !whole(text.substr(slash + 1), n))
    throw InputError("--shard " + text + ": expected K/N, e.g. 0/4 (K from 0, as SLURM_ARRAY_TASK_ID)");
  if (n < 1 || n > 1000000) throw InputError("--shard " + text + ": N must be 1..1000000");
  if (k >= n) throw InputError("--shard " + text + ": K must be 0.." + std::to_string(n - 1) + " (it counts from 0)");
  return {static_cast<int>(k), static_cast<int>(n)};
}

CrossProduct::CrossProduct(std::vector<SweepAxis> axes) : axes_(std::move(axes)) {
  std::string factors;
  bool over = false;
  double product = 1;
  for (const auto& axis : axes_) {
    factors += (factors.empty() ? "" : " x ") + std::to_string(axis.tuples.size());
    product *= static_cast<double>(axis.tuples.size());
    over = over || product > static_cast<double>(kMaxSweepRuns);
    if (!over) size_ *= axis.tuples.size();
  }
  if (over) {
    char runs[32];
    std::snprintf(runs, sizeof runs, "%.4g", product);
    throw InputError("--vary: the cross product has " + factors + " = " + runs + " runs; a sweep plans at most " +
                     std::to_string(kMaxSweepRuns) + " (split it into several sweeps, or vary fewer values)");
  }
}

SweepPoint CrossProduct::operator[](std::size_t i) const {
  QCAR_DEMAND(i < size_);
  SweepPoint point;
  std::vector<std::size_t> digit(axes_.size());
  for (std::size_t a = axes_.size(); a-- > 0;) {  // mixed radix, the last axis fastest
    digit[a] = i % axes_[a].tuples.size();
    i /= axes_[a].tuples.size();
  }
  for (std::size_t a = 0; a < axes_.size(); ++a) {
    const auto& tuple = axes_[a].tuples[digit[a]];
    QCAR_DEMAND(tuple.size() == axes_[a].keys.size());
    for (std::size_t k = 0; k < tuple.size(); ++k) point.overrides.push_back(axes_[a].keys[k] + "=" + tuple[k]);
  }
  return point;
}

namespace {

constexpr const char* kPlanFile = "sweep.json";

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

// What a row's status says of its run.
enum class Outcome { kOk, kFailed, kDiverged, kInvalid, kNotDone };

Outcome outcome_of(const std::string& status) {
  if (status == "ok") return Outcome::kOk;
  if (status == "diverged") return Outcome::kDiverged;
  if (status.rfind("invalid: ", 0) == 0) return Outcome::kInvalid;
  if (status.rfind("failed: ", 0) == 0) return Outcome::kFailed;
  return Outcome::kNotDone;  // pending or interrupted
}

// A row that --resume keeps: its run is done and would come out the same.
bool is_done(const std::string& status) {
  const Outcome o = outcome_of(status);
  return o == Outcome::kOk || o == Outcome::kDiverged || o == Outcome::kInvalid;
}

std::string plan_json(const SweepOptions& o, const std::string& base_toml) {
  nlohmann::ordered_json j;
  j["qcar_sweep_plan"] = 1;
  j["scenario"] = o.scenario_path;
  j["set"] = o.base_overrides;
  j["vary"] = o.varies;  // as given; the axes below are what runs
  auto& axes = j["axes"] = nlohmann::ordered_json::array();
  for (const auto& a : o.axes) axes.push_back({{"keys", a.keys}, {"values", a.tuples}});
  j["base_scenario_toml"] = base_toml;  // the resolved base: a changed scenario file is refused on resume
  if (o.shard.count > 1) j["shard"] = {{"index", o.shard.index}, {"count", o.shard.count}};
  return j.dump(2) + "\n";
}

// A sweep directory's plan, as sweep.json holds it. `flag` names the option
// in errors ("--resume", "--merge").
struct Plan {
  SweepOptions options;
  std::string base_toml;
};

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

// sweep.csv's first line for `options`.
std::string csv_header(const SweepOptions& options) {
  std::string text;
  for (const auto& axis : options.axes)
    for (const auto& key : axis.keys) text += key + ",";
  return text + kResultColumns;
}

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

// Runs every point whose row is empty; `kept` rows stay as they are. A row
// is its status and results, without the varied values (sweep_csv() adds them).
SweepResult execute_sweep(const SweepOptions& options, const CrossProduct& points,
                          const SweepRunner& runner, std::vector<std::string> rows, std::size_t kept) {
  QCAR_DEMAND(rows.size() == points.size());
  std::error_code ec;
  std::filesystem::create_directories(options.out_dir + "/runs", ec);
  if (ec) throw OutputError("--out " + options.out_dir + ": cannot create runs/: " + ec.message());
  // The plan and every row, pending, before the first run.
  write_file_atomically(options.out_dir, "sweep.csv", sweep_csv(options, points, rows));

  std::vector<std::size_t> todo;
  for (std::size_t i : runs_of(options.shard, points.size()))
    if (rows[i].empty()) todo.push_back(i);
  std::atomic<std::size_t> next{0}, done{0};
  std::mutex progress_mutex;
  Progress bar(static_cast<std::int64_t>(todo.size()), "runs",
               options.progress ? Progress::Style::kBar : Progress::Style::kNone);
  auto worker = [&] {
    for (std::size_t t = next++; t < todo.size() && terminating_signal() == 0; t = next++) {
      const std::size_t i = todo[t];
      const std::string run_dir = run_dir_name(i);
      auto overrides = options.base_overrides;
      const SweepPoint point = points[i];
      overrides.insert(overrides.end(), point.overrides.begin(), point.overrides.end());
      try {
        const Scenario scenario = load_scenario(options.scenario_path, overrides);
        const RunSummary summary = runner(scenario, options.out_dir + "/" + run_dir);
        // One line per row: the full error, with logs, is in the run's summary.json.
        const std::string first_line = summary.error.substr(0, summary.error.find('\n'));
        const std::string status = summary.signal != 0      ? "interrupted"
                                   : !summary.complete       ? "failed: " + first_line
                                   : summary.outcome.diverged ? "diverged"
                                                              : "ok";
        rows[i] = result_row(&scenario, &summary, status, run_dir);
      } catch (const InputError& e) {
        rows[i] = result_row(nullptr, nullptr, std::string("invalid: ") + e.what(), run_dir);
      } catch (const std::exception& e) {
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

  SweepResult result;
  result.resumed = kept;
  result.signal = terminating_signal();
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (!options.shard.contains(i)) continue;
    const std::string& row = rows[i];
    ++result.runs;
    // An empty row never started; the others, run now or kept, say in their status.
    const Outcome o = row.empty() ? Outcome::kNotDone : outcome_of(csv_fields(row).front());
    result.failed += o == Outcome::kFailed;
    result.diverged += o == Outcome::kDiverged;
    result.invalid += o == Outcome::kInvalid;
    result.not_done += o == Outcome::kNotDone;
  }
  write_file_atomically(options.out_dir, "sweep.csv", sweep_csv(options, points, rows));
  return result;
}

}  // namespace

SweepResult run_sweep(SweepOptions options, const SweepRunner& runner) {
  if (options.axes.empty())
    for (const auto& v : options.varies) options.axes.push_back(parse_vary(v));
  const CrossProduct points(options.axes);  // refused before anything is written
  // The base must be valid on its own: a broken file is an input error, not a row.
  const Scenario base = load_scenario(options.scenario_path, options.base_overrides);
  const OutputDirectory directory(options.out_dir);
  write_file_atomically(options.out_dir, kPlanFile, plan_json(options, to_toml(base.values)));
  return execute_sweep(options, points, runner, std::vector<std::string>(points.size()), 0);
}

SweepResult resume_sweep(const std::string& out_dir, int jobs, bool progress, const SweepRunner& runner) {
  Plan plan = read_plan(out_dir, "--resume");
  const OutputDirectory directory(out_dir);
  SweepOptions& options = plan.options;
  options.jobs = jobs;
  options.progress = progress;
  const Scenario base = load_scenario(options.scenario_path, options.base_overrides);
  if (to_toml(base.values) != plan.base_toml)
    throw InputError("--resume " + out_dir + ": the scenario " + options.scenario_path +
                     " has changed since the sweep started; its runs would not belong together");
  const CrossProduct points(options.axes);
  // The rows already done, from the last sweep.csv: one line per run of the shard.
  const std::vector<std::size_t> mine = runs_of(options.shard, points.size());
  const std::vector<std::string> written = read_rows(out_dir, options, points, mine, "--resume");
  std::vector<std::string> rows(points.size());
  std::size_t kept = 0;
  for (std::size_t m = 0; m < mine.size(); ++m) {
    if (written[m].empty() || !is_done(csv_fields(written[m]).front())) continue;
    rows[mine[m]] = written[m];
    ++kept;
  }
  return execute_sweep(options, points, runner, std::move(rows), kept);
}

namespace {

// What must match for two directories to be shards of one sweep.
std::string plan_difference(const Plan& a, const Plan& b) {
  if (a.base_toml != b.base_toml) return "resolved scenario";
  const auto same_axis = [](const SweepAxis& x, const SweepAxis& y) { return x.keys == y.keys && x.tuples == y.tuples; };
  if (a.options.varies != b.options.varies ||
      !std::equal(a.options.axes.begin(), a.options.axes.end(), b.options.axes.begin(), b.options.axes.end(), same_axis))
    return "--vary";
  if (a.options.base_overrides != b.options.base_overrides) return "--set";
  if (a.options.shard.count != b.options.shard.count) return "shard count N";
  return "";
}

std::string shard_name(const SweepShard& s) { return std::to_string(s.index) + "/" + std::to_string(s.count); }

// Copies one file's bytes, so that a failure carries the system's reason
// (std::filesystem::copy reports a short sendfile, a full disk, as EIO).
void copy_file_bytes(const std::filesystem::path& from, const std::filesystem::path& to) {
  const auto fail = [&](const std::string& what, int error) {
    throw OutputError("--merge: cannot copy " + from.string() + " to " + to.string() + ": " + what + ": " +
                      std::strerror(error));
  };
  const int in = ::open(from.c_str(), O_RDONLY | O_CLOEXEC);
  if (in < 0) fail("open", errno);
  const int out = ::open(to.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (out < 0) {
    const int error = errno;
    ::close(in);
    fail("create", error);
  }
  char buffer[1 << 16];
  int error = 0;
  for (;;) {
    const ssize_t n = ::read(in, buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      error = n < 0 ? errno : 0;
      break;
    }
    for (ssize_t done = 0; done < n && error == 0;) {
      const ssize_t w = ::write(out, buffer + done, static_cast<std::size_t>(n - done));
      if (w < 0 && errno != EINTR) error = errno;
      if (w > 0) done += w;
    }
    if (error != 0) break;
  }
  ::close(in);
  if (::close(out) != 0 && error == 0) error = errno;
  if (error != 0) fail("write", error);
}

// Places a copy of the run directory FROM at TO: hard links on one file
// system, copied bytes across two. FROM is left as it is.
void place_run(const std::filesystem::path& from, const std::filesystem::path& to) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::create_directory(to, ec) || ec)
    throw OutputError("--merge: cannot create " + to.string() + ": " + (ec ? ec.message() : "exists already"));
  for (fs::recursive_directory_iterator it(from, ec), end; !ec && it != end; it.increment(ec)) {
    const fs::path target = to / fs::relative(it->path(), from);
    if (it->is_directory()) {
      fs::create_directory(target, ec);
      if (ec) throw OutputError("--merge: cannot create " + target.string() + ": " + ec.message());
    } else if (::link(it->path().c_str(), target.c_str()) != 0) {
      if (errno != EXDEV && errno != EPERM && errno != EMLINK)
        throw OutputError("--merge: cannot link " + it->path().string() + " to " + target.string() + ": " +
                          std::strerror(errno));
      copy_file_bytes(it->path(), target);
    }
  }
  if (ec) throw OutputError("--merge: cannot read " + from.string() + ": " + ec.message());
}

}  // namespace

SweepResult merge_sweeps(const std::vector<std::string>& shard_dirs, const std::string& out_dir) {
  if (shard_dirs.empty()) throw InputError("--merge needs the shard directories");
  std::vector<Plan> plans;
  for (const std::string& dir : shard_dirs) {
    if (!std::filesystem::is_directory(dir)) throw InputError("--merge " + dir + ": no such directory");
    plans.push_back(read_plan(dir, "--merge"));
  }
  for (std::size_t d = 0; d < shard_dirs.size(); ++d) {
    std::error_code ec;
    if (std::filesystem::equivalent(shard_dirs[d], out_dir, ec))
      throw InputError("--out " + out_dir + ": is one of the shard directories; merge into a new directory");
    const std::string differs = plan_difference(plans[0], plans[d]);
    if (!differs.empty())
      throw InputError("--merge " + shard_dirs[d] + ": a shard of another sweep than " + shard_dirs[0] + " (the " +
                       differs + " differs)");
  }
  const int count = plans[0].options.shard.count;
  std::vector<int> dir_of(static_cast<std::size_t>(count), -1);
  for (std::size_t d = 0; d < shard_dirs.size(); ++d) {
    const int k = plans[d].options.shard.index;
    if (dir_of[static_cast<std::size_t>(k)] >= 0)
      throw InputError("--merge: " + shard_dirs[static_cast<std::size_t>(dir_of[static_cast<std::size_t>(k)])] +
                       " and " + shard_dirs[d] + " are both shard " + shard_name(plans[d].options.shard));
    dir_of[static_cast<std::size_t>(k)] = static_cast<int>(d);
  }
  std::string missing;
  int missing_count = 0;
  for (int k = 0; k < count; ++k)
    if (dir_of[static_cast<std::size_t>(k)] < 0) {
      missing += (missing.empty() ? "" : ", ") + shard_name({k, count});
      ++missing_count;
    }
  if (!missing.empty())
    throw InputError("--merge: " + std::to_string(missing_count) + " of " + std::to_string(count) +
                     " shard(s) missing: " + missing + " (none of the given directories holds " +
                     (missing_count == 1 ? "it" : "them") + ")");

  // No shard may still be running while its runs move: take each one's lock.
  std::vector<std::unique_ptr<OutputDirectory>> shard_locks;
  for (const std::string& dir : shard_dirs) shard_locks.push_back(std::make_unique<OutputDirectory>(dir, "--merge"));

  SweepOptions options = plans[0].options;
  options.shard = {};
  options.out_dir = out_dir;
  const CrossProduct points(options.axes);
  std::vector<std::string> rows(points.size());
  for (std::size_t d = 0; d < shard_dirs.size(); ++d) {
    const SweepShard& shard = plans[d].options.shard;
    const std::vector<std::size_t> mine = runs_of(shard, points.size());
    const std::vector<std::string> written = read_rows(shard_dirs[d], plans[d].options, points, mine, "--merge");
    std::size_t not_done = 0;
    for (std::size_t m = 0; m < mine.size(); ++m) {
      const std::string status = written[m].empty() ? "" : csv_fields(written[m]).front();
      if (written[m].empty() || outcome_of(status) == Outcome::kNotDone) ++not_done;
      rows[mine[m]] = written[m];
    }
    if (not_done > 0)
      throw Error("--merge: shard " + shard_name(shard) + " (" + shard_dirs[d] + ") is not complete: " +
                  std::to_string(not_done) + " of its " + std::to_string(mine.size()) +
                  " run(s) pending, interrupted or missing; complete it with  qcar sweep --resume " + shard_dirs[d] +
                  "  and merge again");
  }

  // A run that has its results in a row must have its files: a shard merged
  // before gave them to that merge's output.
  const auto shard_of = [&](std::size_t i) -> const std::string& {
    return shard_dirs[static_cast<std::size_t>(dir_of[i % static_cast<std::size_t>(count)])];
  };
  std::string lost;
  std::size_t lost_count = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Outcome o = outcome_of(csv_fields(rows[i]).front());
    if ((o == Outcome::kOk || o == Outcome::kDiverged) &&
        !std::filesystem::is_directory(std::filesystem::path(shard_of(i)) / run_dir_name(i)) && lost_count++ < 4)
      lost += (lost.empty() ? "" : ", ") + shard_of(i) + "/" + run_dir_name(i);
  }
  if (lost_count > 0)
    throw Error("--merge: " + std::to_string(lost_count) + " run(s) with results have no directory: " + lost +
                (lost_count > 4 ? ", ..." : "") +
                " (merged before? a merge moves the shards' runs into its --out, which is then the sweep)");

  const OutputDirectory directory(out_dir);
  std::error_code ec;
  std::filesystem::create_directories(out_dir + "/runs", ec);
  if (ec) throw OutputError("--out " + out_dir + ": cannot create runs/: " + ec.message());
  for (std::size_t i = 0; i < points.size(); ++i)
    if (std::filesystem::exists(out_dir + "/" + run_dir_name(i)))
      throw InputError("--out " + out_dir + ": " + run_dir_name(i) +
                       " exists already (an earlier merge?); merge into a new directory");
  // Every run is placed in OUT before any leaves a shard: a merge that fails
  // (a full disk) removes what it placed and leaves the shards whole.
  std::vector<std::size_t> placed;
  try {
    for (std::size_t i = 0; i < points.size(); ++i) {
      const std::filesystem::path from = std::filesystem::path(shard_of(i)) / run_dir_name(i);
      if (!std::filesystem::is_directory(from)) continue;  // invalid runs have none
      if (terminating_signal() != 0) throw Interrupted(terminating_signal());
      placed.push_back(i);
      place_run(from, std::filesystem::path(out_dir) / run_dir_name(i));
    }
    write_file_atomically(out_dir, kPlanFile, plan_json(options, plans[0].base_toml));
    write_file_atomically(out_dir, "sweep.csv", sweep_csv(options, points, rows));
  } catch (...) {
    for (std::size_t i : placed) std::filesystem::remove_all(std::filesystem::path(out_dir) / run_dir_name(i), ec);
    std::filesystem::remove(std::filesystem::path(out_dir) / kPlanFile, ec);
    throw;
  }
  // OUT is the sweep now; the shards give up their copies.
  for (std::size_t i : placed) {
    const std::filesystem::path from = std::filesystem::path(shard_of(i)) / run_dir_name(i);
    std::filesystem::remove_all(from, ec);
    if (ec)
      std::fprintf(stderr, "qcar: warning: --merge: %s stays in its shard as well: %s\n", from.c_str(),
                   ec.message().c_str());
  }
  SweepResult result;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Outcome o = outcome_of(csv_fields(rows[i]).front());
    ++result.runs;
    result.failed += o == Outcome::kFailed;
    result.diverged += o == Outcome::kDiverged;
    result.invalid += o == Outcome::kInvalid;
  }
  return result;
}

}  // namespace qcar
