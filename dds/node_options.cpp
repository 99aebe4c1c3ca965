#include "dds/node_options.hpp"

#include <cstdlib>

#include "common/cli_checks.hpp"

namespace qcar::dds {

void add_domain_options(CLI::App& app, DdsOptions& options) {
  // envname: a value from the environment passes the same checks as one given as an option.
  app.add_option("--domain", options.domain, "DDS domain id; env QCAR_DOMAIN")
      ->envname("QCAR_DOMAIN")
      ->check(CLI::Range(0, 230))
      ->capture_default_str();
  app.add_option("--dds-config", options.dds_config,
                 "Cyclone DDS XML file; env QCAR_DDS_CONFIG; default: the compiled-in loopback configuration");
}

void add_dds_options(CLI::App& app, DdsOptions& options) {
  add_domain_options(app, options);
  app.add_option("--lease", options.lease_s,
                 "DDS participant lease in seconds: how long a process may be silent before the others count it "
                 "lost (default: the configuration's, 1 s compiled in; longer on a loaded machine)")
      ->check(seconds_validator(0.1, 3600));
  app.add_option("--secure", options.security_dir,
                 "DDS Security: authenticate, access-control and encrypt with the PKI in DIR "
                 "(deploy/security/make-pki.sh DIR)")
      ->option_text("DIR");
}

void add_participant_options(CLI::App& app, NodeOptions& options) {
  app.add_option("--run", options.run_name,
                 "Run name to join (partition qcar.NAME): 1-64 letters, digits, '.', '_', '-'; env QCAR_RUN")
      ->envname("QCAR_RUN")
      ->check(run_name_validator())
      ->capture_default_str();
  add_dds_options(app, options.dds);
  app.add_option_function<std::string>(
         "--run-id",
         [&options](const std::string& hex) {
           char* end = nullptr;
           options.run_id = std::strtoull(hex.c_str(), &end, 16);
           if (hex.empty() || *end != '\0' || options.run_id == 0)
             throw CLI::ValidationError("--run-id", "'" + hex + "' is not a non-zero hexadecimal run id");
         },
         "Join only the run with this id (hex, as qcar run passes it to the participants it starts)")
      ->option_text("HEX");
  app.add_option("--config-timeout", options.config_timeout_s, "Seconds to wait for the run configuration")
      ->check(seconds_validator(0.001, kMaxTimeoutS))
      ->capture_default_str();
  app.add_option("--grant-timeout", options.grant_timeout_s, "Seconds without a step grant before giving up")
      ->check(seconds_validator(0.001, kMaxTimeoutS))
      ->capture_default_str();
}

int parse_command_line(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  return -1;
}

}  // namespace qcar::dds
