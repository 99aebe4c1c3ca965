#include "analysis/margin_report.hpp"

#include <cstdarg>
#include <cstdio>

#include "analysis/stability.hpp"

namespace qcar {
namespace {

// Appends printf-formatted text to `out`.
struct Printer {
  std::string& out;
  void operator()(const char* format, ...) const __attribute__((format(printf, 2, 3))) {
    char line[512];
    va_list args;
    va_start(args, format);
    std::vsnprintf(line, sizeof line, format, args);
    va_end(args);
    out += line;
  }
};

}  // namespace

std::string margin_report(const Scenario& s, std::int64_t max_steps) {
  std::string out;
  const Printer say{out};
  const double h = to_seconds(s.run.step_ns);
  const auto report = discrete_delay_margin(s, max_steps);
  say("controller %s, controller.model_delay %.6g s, run.step %.6g s, actuator.delay %.6g s (%lld steps)\n",
      to_string(s.controller.type), to_seconds(s.controller.model_delay_ns), h, to_seconds(s.actuator.delay_ns),
      static_cast<long long>(report.scenario_delay_steps));
  say("stable actuator delays (scanned 0..%lld steps):", static_cast<long long>(max_steps));
  if (report.stable_intervals.empty()) say(" none");
  for (const auto& i : report.stable_intervals)
    say(" [%lld, %lld]", static_cast<long long>(i.first_steps), static_cast<long long>(i.last_steps));
  say(" steps\n");
  if (!report.stable_intervals.empty()) {
    const std::int64_t largest = report.stable_intervals.back().last_steps;
    say("largest stable actuator delay: %lld steps = %.6g s%s\n", static_cast<long long>(largest),
        static_cast<double>(largest) * h, largest == max_steps ? " (or more: raise --max-delay-steps)" : "");
  }
  // "a..b steps = x..y s"
  const auto steps_and_seconds = [h](std::int64_t first, std::int64_t last) {
    char text[96];
    std::snprintf(text, sizeof text, "%lld..%lld steps = %.6g..%.6g s", static_cast<long long>(first),
                  static_cast<long long>(last), static_cast<double>(first) * h, static_cast<double>(last) * h);
    return std::string(text);
  };
  if (report.around_scenario) {
    say("stable around the scenario's delay: %s\n",
        steps_and_seconds(report.around_scenario->first_steps, report.around_scenario->last_steps).c_str());
  } else if (report.scenario_delay_steps > max_steps) {
    say("the scenario's actuator delay (%lld steps) lies beyond the scan (0..%lld steps): raise "
        "--max-delay-steps to %lld or more to analyse it\n",
        static_cast<long long>(report.scenario_delay_steps), static_cast<long long>(max_steps),
        static_cast<long long>(report.scenario_delay_steps));
  } else {
    say("the scenario's actuator delay (%lld steps) is unstable\n",
        static_cast<long long>(report.scenario_delay_steps));
  }
  // A road term changes the loop: the paper's DBC beside it, for its tolerance of a delay mismatch.
  if (s.controller.type == ControllerType::kDbc && s.controller.road != RoadTerm::kIgnore) {
    Scenario paper = s;
    paper.controller.road = RoadTerm::kIgnore;
    const auto beside = discrete_delay_margin(paper, max_steps);
    if (beside.around_scenario)
      say("the paper's DBC (controller.road = ignore), for comparison: stable %s\n",
          steps_and_seconds(beside.around_scenario->first_steps, beside.around_scenario->last_steps).c_str());
    else
      say("the paper's DBC (controller.road = ignore), for comparison: unstable at the scenario's delay\n");
  }
  for (const char* link : {"sensor", "command"}) {
    const std::int64_t extra = extra_link_delay_tolerated(s, link, max_steps);
    if (extra < 0) continue;
    say("extra network delay tolerated on the %s link: %lld steps = %.6g s%s\n", link, static_cast<long long>(extra),
        static_cast<double>(extra) * h, extra == max_steps ? " (or more: raise --max-delay-steps)" : "");
  }
  if (s.controller.type == ControllerType::kSfc) {
    const auto c = continuous_sfc_delay_margin(s);
    if (!c.stable_without_delay)
      say("continuous SFC: unstable even without delay\n");
    else if (!c.has_crossover)
      say("continuous SFC: |L(jw)| < 1 at all frequencies, stable for any delay\n");
    else
      say("continuous SFC: crossover %.6g rad/s, phase margin %.6g deg, delay margin %.6g s\n", c.crossover_rad_per_s,
          c.phase_margin_deg, c.delay_margin_s);
  }
  return out;
}

}  // namespace qcar
