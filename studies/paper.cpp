#include "studies/paper.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <cstdlib>
#include <filesystem>
#include <cmath>
#include <fstream>
#include <optional>

#include <nlohmann/json.hpp>

#include "common/errors.hpp"
#include "common/termination.hpp"
#include "results/output_dir.hpp"

#include <sstream>
#include "common/child_processes.hpp"
#include "analysis/stability.hpp"

namespace qcar {
namespace {

struct Case {
  const char* name;
  const char* label;
  std::vector<std::string> overrides;
};

const std::vector<Case>& paper_cases() {
  static const std::vector<Case> cases = {
      {"passive", "passive", {"controller.type=passive"}},
      {"sfc-no-delay", "SFC, no delay", {"controller.type=sfc", "actuator.delay=0"}},
      {"sfc-35ms", "SFC, D = 35 ms", {"controller.type=sfc"}},
      {"dbc-35ms", "DBC, D = 35 ms", {"controller.type=dbc"}},
  };
  return cases;
}

std::string fmt(const char* format, double v) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, format, v);
  return buffer;
}

std::string with_ratio(double v, double passive) {
  return fmt("%.4g", v) + (passive > 0 ? " (" + fmt("%.2f", v / passive) + ")" : "");
}

SweepAxis axis(std::vector<std::string> keys, std::vector<std::vector<std::string>> tuples) {
  return {std::move(keys), std::move(tuples)};
}

// Beyond the paper: the 0.05 m step road, where the paper's DBC settles far
// off (docs/road-aware-dbc.md).
struct StepRoadCase {
  const char* label;
  std::vector<std::string> values;  // controller.type, actuator.delay, controller.model_delay, controller.road
};

const std::vector<StepRoadCase>& step_road_cases() {
  static const std::vector<StepRoadCase> cases = {
      {"passive", {"passive", "0.035", "0.035", "ignore"}},
      {"SFC, D = 0", {"sfc", "0", "0", "ignore"}},
      {"DBC, D = 35 ms (the paper's)", {"dbc", "0.035", "0.035", "ignore"}},
      {"DBC with the road estimate", {"dbc", "0.035", "0.035", "estimate"}},
      {"DBC with the road preview, P = D", {"dbc", "0.035", "0.035", "preview"}},
  };
  return cases;
}

// The metrics of a completed run, from its summary.json.
std::optional<RunMetrics> read_run_summary(const std::string& run_dir) {
  std::ifstream in(run_dir + "/summary.json");
  const auto j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.value("complete", false) || !j.contains("metrics")) return std::nullopt;
  RunMetrics m;
  m.rms_body_acc = j["metrics"].value("rms_body_acc", std::nan(""));
  m.peak_susp_travel = j["metrics"].value("peak_susp_travel", std::nan(""));
  return m;
}

// The body height of a run's last row (timeseries.csv column body_disp); NaN if unreadable.
double settled_body_height(const std::string& run_dir) {
  std::ifstream in(run_dir + "/timeseries.csv");
  std::string header, line, last;
  if (!std::getline(in, header)) return std::nan("");
  while (std::getline(in, line))
    if (!line.empty()) last = line;
  std::istringstream names(header), values(last);
  std::string name, value;
  while (std::getline(names, name, ',') && std::getline(values, value, ','))
    if (name == "body_disp") return std::strtod(value.c_str(), nullptr);
  return std::nan("");
}

}  // namespace

// Every figure qcar paper promises, as qcar_report.py names them.
constexpr const char* kPaperFigures[] = {
    "fig2_road.png",      "fig3_body_disp.png", "fig4_body_disp_dbc.png", "fig5_body_acc.png",
    "fig6_control.png",   "fig7_tire_load.png", "fig8_susp_travel.png",   "fig9_rms_vs_delay.png",
    "mismatch.png",       "jitter.png",         "step_road.png",          "preview_horizon.png",
    "actuator_mismatch.png"};

std::string report_script_path() {
  if (const char* env = std::getenv("QCAR_REPORT_SCRIPT")) return env;
  const std::string source = QCAR_REPORT_SCRIPT_SOURCE;
  if (std::filesystem::exists(source)) return source;
  return executable_directory() + "/../share/qcar/qcar_report.py";
}

int run_report(const std::string& dir, std::string& log, bool html) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec))
    throw InputError(dir + ": " + (std::filesystem::exists(dir, ec) ? "not a directory" : "no such directory"));
  const std::string log_path = dir + "/report.log";
  // The log is the first thing written: a folder that takes no file fails here, named.
  const int log_fd = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (log_fd < 0) throw OutputError(log_path + ": cannot create the report's log: " + std::strerror(errno));
  ::close(log_fd);
  const char* python = std::getenv("QCAR_PYTHON");
  ChildProcesses report;
  std::string script = report_script_path();
  if (html) script = std::filesystem::path(script).replace_filename("qcar_report_html.py").string();  // its sibling
  report.spawn("qcar report", python != nullptr ? python : "/usr/bin/python3", {script, dir}, log_path);
  // The figures take seconds: a signal to qcar stops the script too.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(600);
  while (!report.wait_for_exit(0.05) && terminating_signal() == 0 && std::chrono::steady_clock::now() < deadline) {
  }
  if (const int sig = terminating_signal(); sig != 0) {
    report.kill_all(sig);
    report.stop_all(2.0);
    log = tail_of_file(log_path, 40) + "qcar report: interrupted by " + signal_name(sig) + "\n";
    return exit_code_for_signal(sig);
  }
  report.stop_all(1.0);  // past the deadline: TERM, then KILL
  log = tail_of_file(log_path, 40);
  return report.exit_code("qcar report");
}

int run_paper(const PaperOptions& options, const SweepRunner& runner) {
  const std::string& out = options.out_dir;
  const OutputDirectory directory(out);
  // Each case and sweep fails on its own; the paper then says so everywhere
  // and exits non-zero (its figures leave the failed runs out and say so).
  std::vector<std::string> failures;

  std::vector<std::pair<const Case*, RunSummary>> results;
  for (const auto& c : paper_cases()) {
    auto overrides = options.overrides;
    overrides.insert(overrides.end(), c.overrides.begin(), c.overrides.end());
    const Scenario s = load_scenario(options.scenario_path, overrides);
    results.emplace_back(&c, runner(s, out + "/cases/" + c.name));
    const RunSummary& r = results.back().second;
    std::printf("case %-13s rms body acc %.4g m/s^2%s\n", c.name, r.metrics.rms_body_acc,
                r.complete ? "" : ("  FAILED: " + r.error.substr(0, r.error.find('\n'))).c_str());
    if (!r.complete) failures.push_back(std::string("case ") + c.name + ": " + r.error.substr(0, r.error.find('\n')));
    if (terminating_signal() != 0) return exit_code_for_signal(terminating_signal());
  }

  auto sweep = [&](const std::string& name, std::vector<SweepAxis> axes, std::vector<std::string> extra) {
    SweepOptions o;
    o.scenario_path = options.scenario_path;
    o.base_overrides = options.overrides;
    o.base_overrides.insert(o.base_overrides.end(), extra.begin(), extra.end());
    o.axes = std::move(axes);
    o.out_dir = out + "/" + name;
    o.jobs = options.jobs;
    const auto r = run_sweep(std::move(o), runner);
    std::printf("sweep %-9s %zu runs, %zu diverged, %zu failed, %zu not done\n", name.c_str(), r.runs, r.diverged,
                r.failed, r.not_done);
    if (r.failed + r.not_done > 0)
      failures.push_back("sweep " + name + ": " + std::to_string(r.failed) + " of " + std::to_string(r.runs) +
                         " runs failed, " + std::to_string(r.not_done) + " not done (" + name + "/sweep.csv)");
  };
  std::vector<std::vector<std::string>> delays, mismatch_delays, seeds;
  for (int ms = 0; ms < 50; ++ms) delays.push_back(std::vector<std::string>(2, fmt("%g", ms * 1e-3)));
  for (int ms = 0; ms <= 80; ms += 5) mismatch_delays.push_back({fmt("%g", ms * 1e-3)});
  for (int seed = 1; seed <= 10; ++seed) seeds.push_back({std::to_string(seed)});
  // Figure 9: RMS body acceleration against D, with the DBC modelling the
  // actual D; beyond the paper, the DBC with its road term.
  sweep("fig9",
        {axis({"actuator.delay", "controller.model_delay"}, delays),
         axis({"controller.type", "controller.road"},
              {{"sfc", "ignore"}, {"dbc", "ignore"}, {"dbc", "estimate"}, {"dbc", "preview"}})},
        {"run.record_every=0"});
  // The step road, and the preview horizon P from 0 to D.
  std::vector<std::vector<std::string>> step_cases, horizons;
  for (const auto& c : step_road_cases()) step_cases.push_back(c.values);
  for (int ms = 0; ms <= 35; ++ms) horizons.push_back({fmt("%g", ms * 1e-3)});
  sweep("step_road",
        {axis({"controller.type", "actuator.delay", "controller.model_delay", "controller.road"}, step_cases)},
        {"road.type=step", "road.height=0.05", "run.duration=6"});
  sweep("preview_horizon", {axis({"controller.preview"}, horizons)},
        {"run.record_every=0", "controller.type=dbc", "controller.road=preview"});
  // Beyond the paper: network delay the controller does not model, and jitter.
  sweep("mismatch",
        {axis({"network.command.delay"}, mismatch_delays),
         axis({"controller.type", "controller.compensate"}, {{"dbc", "none"}, {"dbc", "network"}, {"sfc", "none"}})},
        {"run.record_every=0", "network.command.max_delay=0.2"});
  // The study users run: the actual actuator delay off the modelled 35 ms,
  // for the paper's DBC and both road estimates (docs/road-aware-dbc.md).
  std::vector<std::vector<std::string>> actual_delays;
  for (int ms = 0; ms <= 90; ms += ms >= 30 && ms < 40 ? 1 : 5) actual_delays.push_back({fmt("%g", ms * 1e-3)});
  sweep("actuator_mismatch",
        {axis({"actuator.delay"}, actual_delays),
         axis({"controller.road"}, {{"ignore"}, {"estimate_raw"}, {"estimate"}})},
        {"run.record_every=0", "controller.type=dbc", "controller.model_delay=0.035"});
  sweep("jitter",
        {axis({"network.command.jitter", "network.command.jitter_mean"},
              {{"none", "0"}, {"exponential", "0.002"}, {"exponential", "0.005"}, {"exponential", "0.01"}}),
         axis({"run.seed"}, seeds)},
        {"run.record_every=0", "controller.type=dbc"});
  if (terminating_signal() != 0) return exit_code_for_signal(terminating_signal());

  // Margins for the summary.
  const auto with = [&](std::vector<std::string> extra) {
    auto overrides = options.overrides;
    overrides.insert(overrides.end(), extra.begin(), extra.end());
    return load_scenario(options.scenario_path, overrides);
  };
  const Scenario sfc_s = with({"controller.type=sfc"});
  const double h_ms = to_seconds(sfc_s.run.step_ns) * 1e3;
  const auto sfc_scan = discrete_delay_margin(sfc_s, 200);
  const auto continuous = continuous_sfc_delay_margin(sfc_s);
  // "- **LABEL, D fixed at 35 ms:** stable for actuator delays a–b ms; extra network delay tolerated ..."
  const auto dbc_margins = [&](const std::string& label, const Scenario& dbc_s) {
    const auto scan = discrete_delay_margin(dbc_s, 200);
    if (!scan.around_scenario) return "- **" + label + ":** unstable at the scenario's delay.\n";
    const auto ms = [&](std::int64_t steps) { return fmt("%g", static_cast<double>(steps) * h_ms); };
    return "- **" + label + ", D fixed at " + fmt("%g", to_seconds(dbc_s.controller.model_delay_ns) * 1e3) +
           " ms:** stable for actuator delays " + ms(scan.around_scenario->first_steps) + "–" +
           ms(scan.around_scenario->last_steps) + " ms; extra network delay tolerated " +
           ms(extra_link_delay_tolerated(dbc_s, "sensor", 200)) + " ms on the sensor link, " +
           ms(extra_link_delay_tolerated(dbc_s, "command", 200)) + " ms on the command link.\n";
  };

  std::ostringstream md;
  md << "# qcar paper: quarter car with actuator delay\n\n";
  if (!failures.empty()) {
    md << "**FAILED: " << failures.size() << " part(s) of this reproduction did not complete; their numbers are "
          "missing below and their figures leave them out.**\n\n";
    for (const auto& f : failures) md << "- " << f << "\n";
    md << "\n";
  }
  md
     << "Metrics over the run; in parentheses, the ratio to passive.\n\n"
     << "| case | rms body acc (m/s²) | Wk-weighted rms (m/s²) | peak body disp (m) | peak susp travel (m) | "
        "rms tire load (N) | stable | spectral radius |\n|---|---|---|---|---|---|---|---|\n";
  // Ratios only to a passive run that completed.
  const RunMetrics p = results.front().second.complete ? results.front().second.metrics : RunMetrics{};
  for (const auto& [c, r] : results) {
    if (!r.complete) {
      md << "| " << c->label << " | **FAILED**: " << r.error.substr(0, r.error.find('\n')) << " | | | | | | |\n";
      continue;
    }
    const RunMetrics& m = r.metrics;
    md << "| " << c->label << " | " << with_ratio(m.rms_body_acc, p.rms_body_acc) << " | "
       << with_ratio(m.rms_body_acc_wk, p.rms_body_acc_wk) << " | " << with_ratio(m.peak_body_disp, p.peak_body_disp)
       << " | " << with_ratio(m.peak_susp_travel, p.peak_susp_travel) << " | "
       << with_ratio(m.rms_tire_load, p.rms_tire_load) << " | " << (r.stability.stable ? "yes" : "**no**") << " | "
       << fmt("%.6f", r.stability.spectral_radius) << " |\n";
  }
  md << "\n## Delay margins (linear analysis)\n\n";
  if (!sfc_scan.stable_intervals.empty() && sfc_scan.stable_intervals.front().first_steps == 0) {
    const auto last = sfc_scan.stable_intervals.front().last_steps;
    md << "- **SFC critical delay:** stable up to " << last << " steps (" << fmt("%g", static_cast<double>(last) * h_ms)
       << " ms) of actuator delay, unstable from " << last + 1 << " steps.";
  }
  if (continuous.has_crossover)
    md << " Continuous time: phase margin " << fmt("%.3g", continuous.phase_margin_deg) << "° at "
       << fmt("%.4g", continuous.crossover_rad_per_s) << " rad/s, delay margin "
       << fmt("%.4g", continuous.delay_margin_s * 1e3) << " ms.\n";
  md << dbc_margins("DBC", with({"controller.type=dbc"}))
     << dbc_margins("DBC with the road estimate", with({"controller.type=dbc", "controller.road=estimate"}))
     << dbc_margins("DBC with the raw road estimate (`estimate_raw`)",
                    with({"controller.type=dbc", "controller.road=estimate_raw"}));
  md << "\n## Beyond the paper: the 0.05 m step road\n\n"
     << "Where the body settles (t = 6 s) and the largest suspension travel (docs/road-aware-dbc.md).\n\n"
     << "| case | body height at t = 6 s (m) | peak susp travel (m) | rms body acc (m/s²) |\n|---|---|---|---|\n";
  for (std::size_t i = 0; i < step_road_cases().size(); ++i) {
    char run[24];
    std::snprintf(run, sizeof run, "%04zu", i);
    const std::string run_dir = out + "/step_road/runs/" + run;
    md << "| " << step_road_cases()[i].label << " | ";
    const auto summary = read_run_summary(run_dir);
    if (!summary) {
      md << "**did not complete** | | |\n";
      continue;
    }
    md << fmt("%.4f", settled_body_height(run_dir)) << " | " << fmt("%.4f", summary->peak_susp_travel) << " | "
       << fmt("%.4g", summary->rms_body_acc) << " |\n";
  }
  md << "\n## Figures\n\n";
  // Until the report has run, summary.md says so; then it lists what is
  // there, and an earlier paper's figures must not pass for this one's.
  std::error_code ec;
  for (const char* figure : kPaperFigures) std::filesystem::remove(out + "/" + figure, ec);
  write_file_atomically(out, "summary.md", md.str() + "Being drawn by qcar report (not finished).\n");
  std::string log;
  const int rc = run_report(out, log);
  std::string drawn, missing;
  for (const char* figure : kPaperFigures)
    (std::filesystem::exists(out + "/" + figure) ? drawn : missing) += std::string(figure) + ", ";
  const auto list = [](std::string s) { return s.empty() ? std::string("none") : s.substr(0, s.size() - 2); };
  if (rc > 128)
    md << "**INTERRUPTED by " << signal_name(rc - 128) << " while drawing the figures.** ";
  else if (rc != 0)
    md << "**The report script failed (exit " << rc << "); see report.log.** ";
  md << "Drawn: " << list(drawn) << ".";
  if (!missing.empty()) md << " **Missing: " << list(missing) << ".**";
  md << "\n";
  write_file_atomically(out, "summary.md", md.str());
  if (rc > 128) {
    std::fprintf(stderr, "qcar paper: interrupted by %s while drawing the figures (%s/summary.md says which are missing)\n",
                 signal_name(rc - 128).c_str(), out.c_str());
    return rc;
  }
  if (rc != 0)
    std::fprintf(stderr, "qcar paper: the report script failed (exit %d):\n%s", rc, log.c_str());
  else
    std::printf("wrote %s/summary.md and the figures:\n%s", out.c_str(), log.c_str());
  if (!failures.empty()) {
    std::fprintf(stderr, "qcar paper: FAILED: %zu part(s) did not complete (see %s/summary.md):\n", failures.size(),
                 out.c_str());
    for (const auto& f : failures) std::fprintf(stderr, "  %s\n", f.c_str());
  }
  return failures.empty() && rc == 0 ? 0 : 1;
}

}  // namespace qcar
