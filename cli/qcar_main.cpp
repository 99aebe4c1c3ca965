// qcar: the user-facing program. Exit codes: 0 success (a diverged run is
// a result, not a failure), 1 the run failed, 2 bad input, 128+N signal N.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <vector>

#include "cli/subcommand.hpp"
#include "common/errors.hpp"
#include "qcar_version.hpp"

using qcar::cli::Subcommand;

int main(int argc, char** argv) {
  CLI::App app{"qcar: co-simulation of a quarter-car active suspension with actuator delay"};
  app.set_version_flag("--version", QCAR_VERSION);
  app.require_subcommand(1);
  app.footer(
      "Examples:\n"
      "  qcar run scenarios/paper.toml --out out/dbc          # four processes over DDS\n"
      "  qcar watch --run lab1                               # live progress of run lab1\n"
      "  qcar simulate scenarios/paper.toml --out out/dbc     # the same, in one process\n"
      "  qcar simulate scenarios/paper.toml --set controller.type=sfc --set actuator.delay=0 --out out/sfc0\n"
      "  qcar sweep scenarios/paper.toml --vary actuator.delay=0:0.04:0.001 --set controller.type=sfc --out out/sfc\n"
      "  qcar paper --out out/figures                       # every figure of the paper, and summary.md\n"
      "  qcar report out/dbc                                 # PNG figures of a run or sweep\n"
      "  qcar margin scenarios/paper.toml --set controller.type=sfc\n"
      "  qcar scenario show scenarios/paper.toml\n"
      "  qcar scenario keys                                  # every key, default, unit and range\n"
      "Exit codes: 0 success (a diverged run is a result), 1 the run failed, 2 bad input,\n"
      "128+N stopped by signal N. Each subcommand has --help with examples.");
  std::vector<Subcommand> subcommands = {
      qcar::cli::add_simulate(app), qcar::cli::add_run(app),    qcar::cli::add_watch(app), qcar::cli::add_sweep(app),
      qcar::cli::add_paper(app),    qcar::cli::add_report(app), qcar::cli::add_margin(app)};
  for (Subcommand& s : qcar::cli::add_scenario(app)) subcommands.push_back(std::move(s));

  // CLI11 reports a mistyped subcommand only as "a subcommand is required".
  if (argc > 1 && argv[1][0] != '-') {
    bool known = false;
    for (const auto* sub : app.get_subcommands({})) known = known || sub->get_name() == argv[1];
    if (!known) {
      std::fprintf(stderr,
                   "qcar: error: unknown subcommand '%s' (expected simulate, run, watch, sweep, paper, report, margin "
                   "or scenario)\n",
                   argv[1]);
      return qcar::kExitBadInput;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : qcar::kExitBadInput;
  }

  try {
    for (const Subcommand& s : subcommands)
      if (s.sub->parsed()) return s.run();
  } catch (const std::exception& e) {
    const int code = qcar::exit_code_for(e);
    const char* what = code == qcar::kExitBadInput ? "error: " : code == qcar::kExitFailed ? "run failed: " : "";
    std::fprintf(stderr, "qcar: %s%s\n", what, e.what());
    return code;
  }
  return qcar::kExitBadInput;
}
