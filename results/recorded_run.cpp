#include "results/recorded_run.hpp"

#include <cstdio>
#include <optional>

#include "common/errors.hpp"
#include "common/termination.hpp"

#include "engine/in_process_transport.hpp"
#include "engine/lockstep.hpp"

namespace qcar {

namespace {

// Ends the run after the current row once a terminating signal has come.
class StopOnSignal final : public LockstepObserver {
 public:
  void on_row(const StepRecord&, std::int64_t) override {
    if (terminating_signal() != 0) throw Interrupted(terminating_signal());
  }
};

class CountRows final : public LockstepObserver {
 public:
  explicit CountRows(Progress& progress) : progress_(progress) {}
  void on_row(const StepRecord&, std::int64_t rows) override { progress_.update(rows); }

 private:
  Progress& progress_;
};

}  // namespace

RunSummary execute_run(const Scenario& scenario, LockstepTransport& transport, RunRecorder& recorder,
                       Progress* progress, const std::vector<LockstepObserver*>& observers) {
  RunSummary summary;
  EffectiveDelayObserver effective(scenario, summary.outcome.effective_delay);
  StopOnSignal stop;
  std::optional<CountRows> counting;
  std::vector<LockstepObserver*> watching = {&effective, &stop, &recorder};
  if (progress != nullptr) watching.push_back(&counting.emplace(*progress));
  watching.insert(watching.end(), observers.begin(), observers.end());
  try {
    run_lockstep(scenario, transport, watching, &summary.outcome);
    summary.complete = true;
  } catch (const Interrupted& e) {
    summary.complete = false;
    summary.error = e.what();
    summary.signal = e.signal;
  } catch (const std::exception& e) {
    summary.complete = false;
    summary.error = e.what();
  }
  if (progress != nullptr) progress->finish(summary.outcome.rows);
  summary.metrics = recorder.metrics();
  return summary;
}

void analyse_after_run(const Scenario& scenario, RunSummary& summary) {
  try {
    summary.stability = analyse_stability(scenario);
  } catch (const Interrupted& e) {
    summary.stability = StabilityReport{};
    summary.stability.note = "not analysed: interrupted by " + signal_name(e.signal);
    if (summary.signal == 0) summary.signal = e.signal;
    if (summary.complete) {
      summary.complete = false;
      summary.error = "interrupted by " + signal_name(e.signal) + " during the stability analysis (every row was recorded)";
    }
  }
}

RunSummary simulate_in_process(const Scenario& scenario, const std::string& out_dir) {
  if (scenario.run.pacing == Pacing::kRealtime)
    throw InputError(scenario.values.entry("run.pacing").origin +
                     ": run.pacing = \"realtime\" releases steps on the wall clock over DDS: use qcar run");
  RunRecorder recorder(scenario, out_dir);
  InProcessTransport transport(scenario);
  RunSummary summary = execute_run(scenario, transport, recorder);
  analyse_after_run(scenario, summary);
  recorder.finish(summary);
  return summary;
}

namespace {
std::string stability_text(const StabilityReport& s) {
  if (!s.analysed) return s.note.empty() ? std::string("not analysed") : s.note;
  char text[64];
  std::snprintf(text, sizeof text, "%.9f (%s)", s.spectral_radius, s.stable ? "stable" : "unstable");
  return text;
}
}  // namespace

std::string human_summary(const Scenario& s, const RunSummary& r) {
  char buffer[2048];
  const char* status = !r.complete ? "FAILED" : r.outcome.diverged ? "DIVERGED" : "complete";
  std::string diverged;
  if (r.outcome.diverged_at_ns) {
    char at[64];
    std::snprintf(at, sizeof at, " at t = %.6g s", to_seconds(*r.outcome.diverged_at_ns));
    diverged = at;
  }
  std::snprintf(buffer, sizeof buffer,
                "controller %s (predictor %s%s), actuator.delay %.6g s, controller.model_delay %.6g s, road %s\n"
                "  rows              %lld of %lld, %s%s\n",
                to_string(s.controller.type), to_string(s.controller.predictor),
                s.controller.type == ControllerType::kDbc && s.controller.road != RoadTerm::kIgnore
                    ? (std::string(", road ") + to_string(s.controller.road)).c_str()
                    : "",
                to_seconds(s.actuator.delay_ns), to_seconds(s.controller.model_delay_ns), to_string(s.road.type),
                static_cast<long long>(r.outcome.rows), static_cast<long long>(s.run.steps() + 1), status,
                diverged.c_str());
  std::string out = buffer;
  // With no row there is no metric: zeros would read as a perfect ride.
  if (r.outcome.rows == 0) {
    std::snprintf(buffer, sizeof buffer, "  metrics           none (no row was recorded)\n  spectral radius   %s\n",
                  stability_text(r.stability).c_str());
  } else {
    std::snprintf(buffer, sizeof buffer,
                  "  rms body acc      %.6g m/s^2 (ISO 2631-1 Wk-weighted %.6g)\n"
                  "  peak body disp    %.6g m\n"
                  "  peak susp travel  %.6g m\n"
                  "  rms tire load     %.6g N\n"
                  "  spectral radius   %s\n",
                  r.metrics.rms_body_acc, r.metrics.rms_body_acc_wk, r.metrics.peak_body_disp,
                  r.metrics.peak_susp_travel, r.metrics.rms_tire_load, stability_text(r.stability).c_str());
  }
  out += buffer;
  const auto& e = r.outcome.effective_delay;
  const double h = to_seconds(s.run.step_ns);
  if (s.run.pacing == Pacing::kRealtime) {
    // Applied on the wall clock by the receivers or relays: the loop sees none of it.
    std::snprintf(buffer, sizeof buffer,
                  "  delay (s)         modelled %.6g, actuator %.6g, sensor link %.6g, command link %.6g (nominal, "
                  "applied on the wall clock)\n",
                  to_seconds(s.controller.model_delay_ns), to_seconds(s.actuator.delay_ns),
                  to_seconds(s.network.sensor.nominal_delay_ns(s.run.step_ns)),
                  to_seconds(s.network.command.nominal_delay_ns(s.run.step_ns)));
  } else {
    std::snprintf(buffer, sizeof buffer,
                  "  delay (s)         modelled %.6g, actuator %.6g, sensor link %.6g, command link %.6g\n",
                  to_seconds(s.controller.model_delay_ns), to_seconds(s.actuator.delay_ns),
                  r.outcome.sensor_link.mean_delay_steps() * h, r.outcome.command_link.mean_delay_steps() * h);
  }
  out += buffer;
  if (e.count > 0) {
    std::snprintf(buffer, sizeof buffer, "  effective delay   mean %.6g s [%.6g, %.6g], mismatch %+.6g s\n",
                  e.mean_steps() * h, static_cast<double>(e.min_steps) * h, static_cast<double>(e.max_steps) * h,
                  e.mean_steps() * h - to_seconds(s.controller.model_delay_ns));
    out += buffer;
  }
  if (r.outcome.sensor_link.lost + r.outcome.command_link.lost > 0) {
    std::snprintf(buffer, sizeof buffer, "  lost samples      sensor %lld of %lld, command %lld of %lld\n",
                  static_cast<long long>(r.outcome.sensor_link.lost), static_cast<long long>(r.outcome.sensor_link.sent),
                  static_cast<long long>(r.outcome.command_link.lost),
                  static_cast<long long>(r.outcome.command_link.sent));
    out += buffer;
  }
  if (!r.complete) out += "  error             " + r.error + "\n";
  return out;
}

}  // namespace qcar
