// The command line every DDS process of qcar shares, declared once: the
// orchestrator (`qcar run`, `qcar watch`) and every participant.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>

namespace qcar::dds {

// Which domain, on which configuration, how secured: as every process of a
// run must agree on it.
struct DdsOptions {
  int domain = 0;
  std::string dds_config;    // empty: $QCAR_DDS_CONFIG or the loopback default
  std::string security_dir;  // --secure: DDS Security with this PKI; empty: off
  double lease_s = 0;        // --lease; 0: the configuration's (1 s compiled in)
};

// --domain (env QCAR_DOMAIN, range-checked either way) and --dds-config.
void add_domain_options(CLI::App& app, DdsOptions& options);
// The same, and --secure and --lease.
void add_dds_options(CLI::App& app, DdsOptions& options);

// What a participant process is told.
struct NodeOptions {
  std::string run_name = "qcar";
  DdsOptions dds;
  double config_timeout_s = 30;
  double grant_timeout_s = 120;
  std::uint64_t run_id = 0;  // --run-id: join only this orchestrator's run; 0: the one run under the name
  // The terminating signals end the run (common/termination.hpp). A library
  // in someone else's process (participant/) installs no handler unasked.
  bool catch_signals = true;
  // Who logs on stderr; empty: qcar-ROLE.
  std::string program;
};

// --run (env QCAR_RUN), the DDS options, --run-id and the timeouts.
void add_participant_options(CLI::App& app, NodeOptions& options);

// Parses a participant's command line. Returns the exit code when the
// process is done already (--help: 0, bad input: 2, with CLI11's message
// printed), else -1.
int parse_command_line(CLI::App& app, int argc, char** argv);

}  // namespace qcar::dds
