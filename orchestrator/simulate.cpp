#include "orchestrator/simulate.hpp"

#include <cstdio>

#include "orchestrator/in_process_transport.hpp"
#include "orchestrator/lockstep.hpp"

namespace qcar {

RunSummary execute_run(const Scenario& scenario, LockstepTransport& transport, RunRecorder& recorder) {
  RunSummary summary;
  summary.stability = analyse_stability(scenario);
  try {
    summary.outcome = run_lockstep(scenario.run, transport, [&](const StepRecord& row) { recorder.record(row); });
    summary.complete = true;
  } catch (const std::exception& e) {
    summary.complete = false;
    summary.error = e.what();
    summary.outcome.rows = recorder.metrics().rows;
  }
  summary.metrics = recorder.metrics();
  return summary;
}

RunSummary simulate_in_process(const Scenario& scenario, const std::string& out_dir) {
  RunRecorder recorder(scenario, out_dir);
  InProcessTransport transport(scenario);
  RunSummary summary = execute_run(scenario, transport, recorder);
  recorder.finish(summary);
  return summary;
}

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
                "controller %s (predictor %s), actuator.delay %.6g s, controller.model_delay %.6g s, road %s\n"
                "  rows              %lld of %lld, %s%s\n"
                "  rms body acc      %.6g m/s^2\n"
                "  peak body disp    %.6g m\n"
                "  peak susp travel  %.6g m\n"
                "  rms tire load     %.6g N\n"
                "  spectral radius   %.9f (%s)\n",
                to_string(s.controller.type), to_string(s.controller.predictor), to_seconds(s.actuator.delay_ns),
                to_seconds(s.controller.model_delay_ns), to_string(s.road.type),
                static_cast<long long>(r.outcome.rows), static_cast<long long>(s.run.steps() + 1), status,
                diverged.c_str(), r.metrics.rms_body_acc, r.metrics.peak_body_disp, r.metrics.peak_susp_travel,
                r.metrics.rms_tire_load, r.stability.spectral_radius, r.stability.stable ? "stable" : "unstable");
  std::string out = buffer;
  if (!r.complete) out += "  error             " + r.error + "\n";
  return out;
}

}  // namespace qcar
