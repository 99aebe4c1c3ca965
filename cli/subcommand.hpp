// What the subcommands of qcar share: the scenario arguments, and the shape
// of a subcommand (its options declared, then what it runs). One file per
// subcommand, or per family of them, defines its add_NAME().
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace qcar::cli {

struct ScenarioArgs {
  std::string path;
  std::vector<std::string> overrides;
};

// The positional SCENARIO and its repeatable --set KEY=VALUE.
void add_scenario_args(CLI::App* cmd, ScenarioArgs& args, bool required);  // scenario_commands.cpp

// One subcommand: its options are declared on `sub`; `run` does it once
// parsed and returns the exit code.
struct Subcommand {
  CLI::App* sub;
  std::function<int()> run;
};

Subcommand add_simulate(CLI::App& app);  // simulate_command.cpp
Subcommand add_run(CLI::App& app);       // run_command.cpp
Subcommand add_watch(CLI::App& app);     // run_command.cpp
Subcommand add_sweep(CLI::App& app);     // study_commands.cpp
Subcommand add_paper(CLI::App& app);     // study_commands.cpp
Subcommand add_report(CLI::App& app);    // study_commands.cpp
Subcommand add_margin(CLI::App& app);    // scenario_commands.cpp
// `qcar scenario show` and `qcar scenario keys`.
std::vector<Subcommand> add_scenario(CLI::App& app);  // scenario_commands.cpp

}  // namespace qcar::cli
