// The main of a component's program: its command line (the options every
// participant shares, dds/node_options.hpp) and the generic node serving
// its binding (dds/component_node.hpp), with the bounded teardown.
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "dds/component_node.hpp"

namespace qcar::dds {

// The process main of a role: serves `binding` with the options parsed.
template <typename InputWire, typename OutputWire>
int serve(const std::string& program, const NodeOptions& options,
          std::function<std::unique_ptr<Binding<InputWire, OutputWire>>()> make_binding) {
  return run_participant(program, [&]() -> std::unique_ptr<Participant> {
    return std::make_unique<ComponentNode<InputWire, OutputWire>>(make_binding(), options);
  });
}

// The main of a component's program: parses the shared participant
// options (--help describes them) and serves the binding.
template <typename InputWire, typename OutputWire>
int participant_main(std::int32_t role, int argc, char** argv,
                     std::function<std::unique_ptr<Binding<InputWire, OutputWire>>()> make_binding) {
  const std::string program = role_info(role).program;
  NodeOptions options;
  CLI::App app{program + ": the " + role_name(role) + " participant of a qcar lockstep run over DDS"};
  add_participant_options(app, options);
  app.footer("Example:\n  " + program + " --run lab1     # then: qcar run SCENARIO --attach --run lab1 --out DIR");
  if (const int code = parse_command_line(app, argc, argv); code >= 0) return code;
  return serve(program, options, std::move(make_binding));
}

}  // namespace qcar::dds
