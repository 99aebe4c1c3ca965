#include "results/recorder.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "common/errors.hpp"
#include "common/termination.hpp"
#include "controller/controller.hpp"
#include "qcar_version.hpp"
#include "results/json_text.hpp"

namespace qcar {
namespace {

nlohmann::ordered_json scenario_json(const ScenarioValues& values) {
  nlohmann::ordered_json out = nlohmann::ordered_json::object();
  for (const auto& key : values.keys()) {
    // network.sensor.delay -> {"network": {"sensor": {"delay": ...}}}
    nlohmann::ordered_json* slot = &out;
    std::size_t begin = 0;
    for (std::size_t dot = key.find('.'); dot != std::string::npos; dot = key.find('.', begin)) {
      slot = &(*slot)[key.substr(begin, dot - begin)];
      begin = dot + 1;
    }
    slot = &(*slot)[key.substr(begin)];
    std::visit([slot](const auto& v) { *slot = v; }, values.entry(key).value);
  }
  return out;
}

nlohmann::ordered_json rejected_json(const RejectedSamples& r) {
  return {{"wrong_run", r.wrong_run}, {"duplicate", r.duplicate}, {"stale", r.stale}, {"unexpected", r.unexpected}};
}

nlohmann::ordered_json link_json(const NetworkLinkConfig& config, const LinkStatistics& stats, double h,
                                 const RunConfig& run) {
  const bool realtime = run.pacing == Pacing::kRealtime;
  nlohmann::ordered_json j;
  j["nominal"] = to_seconds(config.nominal_delay_ns(static_cast<TimeNs>(std::llround(h * 1e9))));
  j["seed"] = std::to_string(config.seed);  // a string: 64-bit seeds exceed a JSON double
  // In real time the receiver or a qcar-link relay applies the model on the
  // wall clock; what it amounted to shows in "effective".
  j["applied_in"] = !realtime ? "virtual time, by the delivery schedule"
                    : run.wall_clock_links == WallClockLinks::kQcarLink ? "wall clock, by the qcar-link relay"
                                         : "wall clock, by the receiver";
  if (realtime) return j;
  j["sent"] = stats.sent;
  j["lost"] = stats.lost;
  j["stale_arrivals"] = stats.dropped_out_of_order;
  const bool any = stats.sent > stats.lost;
  j["applied"] = {{"mean", any ? nlohmann::ordered_json(stats.mean_delay_steps() * h) : nlohmann::ordered_json()},
                  {"min", any ? nlohmann::ordered_json(static_cast<double>(stats.delay_min_steps) * h)
                              : nlohmann::ordered_json()},
                  {"max", any ? nlohmann::ordered_json(static_cast<double>(stats.delay_max_steps) * h)
                              : nlohmann::ordered_json()}};
  return j;
}

nlohmann::ordered_json delay_json(const Scenario& s, const LockstepOutcome& o) {
  const double h = to_seconds(s.run.step_ns);
  nlohmann::ordered_json j;
  j["modelled"] = to_seconds(s.controller.model_delay_ns);
  j["actuator"] = to_seconds(s.actuator.delay_ns);
  j["network"] = {{"sensor", link_json(s.network.sensor, o.sensor_link, h, s.run)},
                  {"command", link_json(s.network.command, o.command_link, h, s.run)}};
  const auto& e = o.effective_delay;
  if (e.count > 0) {
    j["effective"] = {{"mean", e.mean_steps() * h},
                      {"min", static_cast<double>(e.min_steps) * h},
                      {"max", static_cast<double>(e.max_steps) * h},
                      {"steps", e.count}};
    j["mismatch"] = e.mean_steps() * h - to_seconds(s.controller.model_delay_ns);
  } else {
    j["effective"] = nullptr;
    j["mismatch"] = nullptr;
  }
  return j;
}

}  // namespace

RunRecorder::RunRecorder(const Scenario& scenario, const std::string& out_dir)
    : scenario_(scenario),
      model_(scenario.vehicle),
      out_dir_(out_dir),
      directory_(out_dir),
      comfort_(to_seconds(scenario.run.step_ns)) {
  // First: from now on the directory says that its run has not finished.
  RunSummary unfinished;
  unfinished.error = "not finished: the run (pid " + std::to_string(getpid()) +
                     ") is in progress, or it ended without writing its summary (killed, or the machine stopped)";
  write_file_atomically(out_dir_, "summary.json", summary_json(scenario_, unfinished) + "\n");
  std::error_code ec;
  std::filesystem::remove(out_dir_ + "/run.png", ec);  // qcar report's figure of an earlier run
  const std::string path = out_dir_ + "/timeseries.csv";
  if (scenario_.run.record_every > 0) {
    timeseries_.reset(std::fopen(path.c_str(), "w"));
    if (!timeseries_) throw_output_error(out_dir_, "cannot write timeseries.csv", errno);
    std::setvbuf(timeseries_.get(), nullptr, _IOFBF, 1 << 16);
    if (std::fprintf(timeseries_.get(), "%s\n", kTimeseriesHeader) < 0)
      throw_output_error(out_dir_, "writing timeseries.csv failed", errno);
  } else {
    std::filesystem::remove(path, ec);  // a stale file from an earlier run would mislead
  }
}

RunRecorder::~RunRecorder() = default;

void RunRecorder::record(const StepRecord& row) {
  const Vector4 x = Eigen::Map<const Vector4>(row.sensor().state.data());
  const RoadSample road{row.sensor().road_height_m, row.sensor().road_vertical_speed};
  const double body_acc = model_.body_acceleration(x, row.applied().force_N);
  const double travel = QuarterCarModel::suspension_travel(x);
  const double tire = model_.tire_load(x, road);
  sum_sq_body_acc_ += body_acc * body_acc;
  comfort_.push(body_acc);
  sum_sq_tire_load_ += tire * tire;
  peak_body_disp_ = std::max(peak_body_disp_, std::abs(x(1)));
  peak_susp_travel_ = std::max(peak_susp_travel_, std::abs(travel));
  const std::int64_t k = rows_++;
  if (timeseries_ && k % scenario_.run.record_every == 0) {
    const int n = std::fprintf(timeseries_.get(), "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n",
                               to_seconds(row.sensor().time_ns), road.height_m, x(0), x(1), x(2), x(3),
                               row.command().force_N, row.applied().force_N, body_acc, travel, tire);
    if (n < 0) {
      write_error_ = std::strerror(errno);
      throw OutputError("--out " + out_dir_ + ": writing timeseries.csv failed at row " + std::to_string(k) + ": " +
                        write_error_);
    }
  }
}

RunMetrics RunRecorder::metrics() const {
  RunMetrics m;
  m.rows = rows_;
  if (rows_ == 0) return m;
  const double n = static_cast<double>(rows_);
  m.rms_body_acc = std::sqrt(sum_sq_body_acc_ / n);
  m.rms_body_acc_wk = comfort_.rms();
  m.rms_tire_load = std::sqrt(sum_sq_tire_load_ / n);
  m.peak_body_disp = peak_body_disp_;
  m.peak_susp_travel = peak_susp_travel_;
  return m;
}

void RunRecorder::finish(RunSummary& summary) {
  if (timeseries_) {
    std::FILE* f = timeseries_.release();
    const bool flushed = std::fflush(f) == 0;
    const int error = errno;
    const bool closed = std::fclose(f) == 0;
    if ((!flushed || !closed) && write_error_.empty()) {
      write_error_ = std::strerror(flushed ? errno : error);
      summary.complete = false;
      const std::string what = "--out " + out_dir_ + ": writing timeseries.csv failed: " + write_error_;
      summary.error = summary.error.empty() ? what : summary.error + "; " + what;
    }
  }
  try {
    write_file_atomically(out_dir_, "summary.json", summary_json(scenario_, summary) + "\n");
  } catch (const OutputError& e) {
    if (summary.error.empty()) throw;
    throw OutputError(summary.error + "; and then " + e.what());  // the first failure is the one to fix
  }
}

namespace {
const double kBinRatio = std::log(1.005);
constexpr std::size_t kLatencyBins = 5200;  // up to e^(5200 * 0.005) ns, about 190 s
}  // namespace

LatencyHistogram::LatencyHistogram() : bins_(kLatencyBins, 0) {}

void LatencyHistogram::add(std::int64_t ns) {
  const double v = static_cast<double>(std::max<std::int64_t>(ns, 1));
  const auto bin = std::min(static_cast<std::size_t>(std::log(v) / kBinRatio), kLatencyBins - 1);
  ++bins_[bin];
  max_ns_ = count_ == 0 ? ns : std::max(max_ns_, ns);
  min_ns_ = count_ == 0 ? ns : std::min(min_ns_, ns);
  ++count_;
}

std::vector<std::int64_t> LatencyHistogram::counts_between(const std::vector<double>& edges_ns) const {
  if (edges_ns.size() < 2) return {};
  std::vector<std::int64_t> counts(edges_ns.size() - 1, 0);
  std::size_t edge = 0;
  for (std::size_t b = 0; b < bins_.size(); ++b) {
    if (bins_[b] == 0) continue;
    const double centre = std::exp((static_cast<double>(b) + 0.5) * kBinRatio);
    while (edge + 1 < counts.size() && centre >= edges_ns[edge + 1]) ++edge;
    counts[edge] += bins_[b];
  }
  return counts;
}

LatencyStats LatencyHistogram::stats() const {
  LatencyStats s;
  s.count = count_;
  if (count_ == 0) return s;
  // The value of the sample at quantile q: the centre of its bin.
  const auto at = [&](double q) {
    const auto rank = static_cast<std::int64_t>(q * static_cast<double>(count_ - 1));
    std::int64_t seen = 0;
    for (std::size_t b = 0; b < bins_.size(); ++b) {
      seen += bins_[b];
      if (seen > rank) return std::exp((static_cast<double>(b) + 0.5) * kBinRatio) / 1e3;
    }
    return static_cast<double>(max_ns_) / 1e3;
  };
  // A bin's centre may lie outside the samples in it: an order statistic
  // stays within [min, max] (one sample has median = p99 = max).
  const auto within = [&](double us) {
    return std::clamp(us, static_cast<double>(min_ns_) / 1e3, static_cast<double>(max_ns_) / 1e3);
  };
  s.median_us = within(at(0.5));
  s.p99_us = within(at(0.99));
  s.max_us = static_cast<double>(max_ns_) / 1e3;
  return s;
}

std::string summary_json(const Scenario& scenario, const RunSummary& s) {
  nlohmann::ordered_json j;
  j["qcar_version"] = QCAR_VERSION;
  j["complete"] = s.complete;
  j["error"] = s.error.empty() ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(s.error);
  if (s.signal != 0) j["interrupted_by"] = signal_name(s.signal);
  j["steps"] = scenario.run.steps();
  j["rows"] = s.outcome.rows;
  j["diverged"] = s.outcome.diverged;
  j["diverged_at"] = s.outcome.diverged_at_ns ? nlohmann::ordered_json(to_seconds(*s.outcome.diverged_at_ns))
                                              : nlohmann::ordered_json(nullptr);
  j["metrics"] = {{"rms_body_acc", s.metrics.rms_body_acc},
                  {"rms_body_acc_wk", s.metrics.rms_body_acc_wk},
                  {"peak_body_disp", s.metrics.peak_body_disp},
                  {"peak_susp_travel", s.metrics.peak_susp_travel},
                  {"rms_tire_load", s.metrics.rms_tire_load}};
  const bool analysed = s.stability.analysed;
  j["stability"] = {{"spectral_radius", analysed ? nlohmann::ordered_json(s.stability.spectral_radius) : nullptr},
                    {"stable", analysed ? nlohmann::ordered_json(s.stability.stable) : nullptr},
                    {"lifted_states", s.stability.lifted_states}};
  if (!s.stability.note.empty()) j["stability"]["note"] = s.stability.note;
  if (const auto estimator = road_estimator(scenario))
    j["road_estimator"] = {{"name", estimator->key}, {"method", estimator->method}, {"steps", estimator->steps}};
  else
    j["road_estimator"] = nullptr;
  j["delay"] = delay_json(scenario, s.outcome);
  j["scenario"] = scenario_json(scenario.values);
  if (s.distributed) {
    const DistributedReport& d = *s.distributed;
    auto& participants = j["participants"] = nlohmann::ordered_json::array();
    for (const auto& p : d.participants) {
      participants.push_back({{"name", p.role}, {"host", p.host}, {"pid", p.pid}, {"guid", p.guid}});
      if (!p.exit_message.empty()) participants.back()["exit_message"] = p.exit_message;
      if (!p.counts.empty()) {
        auto& counts = participants.back()["counts"] = nlohmann::ordered_json::object();
        for (const auto& [name, value] : p.counts) counts[name] = value;
      }
      if (!p.recorded_from.empty()) participants.back()["recorded_from"] = p.recorded_from;
      participants.back()["rejected_samples"] = rejected_json(p.rejected);
      participants.back()["joined_s"] = p.joined_s;
      participants.back()["ready_s"] = p.ready_s;
    }
    auto& transport = j["transport"];
    transport["run_name"] = d.run_name;
    char run_id[17];
    std::snprintf(run_id, sizeof run_id, "%016llx", static_cast<unsigned long long>(d.run_id));
    transport["run_id"] = run_id;  // hex string: 64 bits exceed a JSON double
    transport["wall_time_s"] = d.wall_time_s;
    transport["wall_time_per_step_us"] = d.wall_time_per_step_us;
    transport["start_up_s"] = d.start_up_s;
    transport["teardown_s"] = d.teardown_s;
    if (d.step_time.count > 0)
      transport["step_time_us"] = {{"samples", d.step_time.count}, {"median", d.step_time.median_us},
                                   {"p99", d.step_time.p99_us}, {"max", d.step_time.max_us}};
    transport["pacing"] = d.realtime ? "realtime" : "lockstep";
    transport["block"] = d.block;
    if (d.realtime) transport["overruns"] = d.overruns;
    if (!d.realtime) transport["waits_over_5ms"] = d.long_waits;
    transport["live_samples"] = {{"sent", d.live_samples}, {"dropped", d.live_samples_dropped}};
    transport["rejected_samples"] = rejected_json(d.rejected);
    auto& links = transport["latency_us"] = nlohmann::ordered_json::object();
    for (const auto& [name, l] : d.link_latency)
      links[name] = l.count > 0 ? nlohmann::ordered_json{{"samples", l.count}, {"median", l.median_us},
                                                         {"p99", l.p99_us}, {"max", l.max_us}}
                                : nlohmann::ordered_json{{"samples", 0}, {"median", nullptr}, {"p99", nullptr},
                                                         {"max", nullptr}};
  }
  return json_text(j, 2);
}

}  // namespace qcar
