// What needs no run: qcar margin (the linear analysis), qcar scenario show and keys.
#include <cstdio>
#include <iostream>
#include <memory>

#include "analysis/margin_report.hpp"
#include "cli/subcommand.hpp"
#include "common/scenario.hpp"

namespace qcar::cli {
namespace {

int margin(const ScenarioArgs& args, std::int64_t max_steps) {
  const qcar::Scenario s = qcar::load_scenario(args.path, args.overrides);
  std::fputs(qcar::margin_report(s, max_steps).c_str(), stdout);
  return 0;
}

int show_scenario(const ScenarioArgs& args) {
  const qcar::Scenario s = qcar::load_scenario(args.path, args.overrides);
  std::cout << qcar::to_toml(s.values);
  return 0;
}

}  // namespace

void add_scenario_args(CLI::App* cmd, ScenarioArgs& args, bool required) {
  auto* opt = cmd->add_option("scenario", args.path, "Scenario TOML file (keys not given take their defaults)");
  if (required) opt->required();
  cmd->add_option("--set", args.overrides, "Override one key, KEY=VALUE; repeatable")
      ->type_name("KEY=VALUE")
      ->allow_extra_args(false);
}

Subcommand add_margin(CLI::App& app) {
  auto args = std::make_shared<ScenarioArgs>();
  auto max_steps = std::make_shared<std::int64_t>(200);
  auto* mar = app.add_subcommand("margin", "Delay margins of the scenario's controller (linear analysis)");
  add_scenario_args(mar, *args, true);
  mar->add_option("--max-delay-steps", *max_steps, "Largest actuator delay to scan, in steps")
      ->check(CLI::Range(0, 100000))
      ->capture_default_str();
  mar->footer("Example:\n  qcar margin scenarios/paper.toml --set controller.type=dbc");
  return {mar, [=] { return margin(*args, *max_steps); }};
}

// `qcar scenario show` and `qcar scenario keys`.
std::vector<Subcommand> add_scenario(CLI::App& app) {
  auto args = std::make_shared<ScenarioArgs>();
  auto* scen = app.add_subcommand("scenario", "Inspect scenarios");
  scen->require_subcommand(1);
  auto* show = scen->add_subcommand("show", "Print the resolved scenario, defaults included, as TOML");
  add_scenario_args(show, *args, false);
  auto* keys = scen->add_subcommand("keys", "Print every scenario key: type, default, unit, allowed range, meaning");
  scen->footer(
      "Examples:\n"
      "  qcar scenario show                                   # every key at its default\n"
      "  qcar scenario show scenarios/paper.toml --set controller.type=sfc\n"
      "  qcar scenario keys > keys.md                         # the reference table (docs/scenario-keys.md)");
  show->footer(
      "Examples:\n"
      "  qcar scenario show                                   # every key at its default\n"
      "  qcar scenario show scenarios/paper.toml --set actuator.delay=0.02 > my.toml");
  keys->footer("Example:\n  qcar scenario keys | grep network.sensor");
  const auto print_keys = [] {
    std::cout << qcar::key_reference_markdown();
    return 0;
  };
  return {{show, [=] { return show_scenario(*args); }}, {keys, print_keys}};
}

}  // namespace qcar::cli
