// libFuzzer target: scenario text (TOML) through the parser and the
// validator. Bad input must end in InputError; anything else (a crash, a
// sanitizer report, another exception) is a finding. Files named by the
// input (road.file, network.*.trace) are not opened: fuzz_csv covers them.
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/errors.hpp"
#include "common/scenario.hpp"

namespace {

bool names_a_file(const qcar::ScenarioValues& values) {
  for (const char* key : {"road.file", "network.sensor.trace", "network.command.trace"}) {
    const auto* text = std::get_if<std::string>(&values.entry(key).value);
    if (text != nullptr && !text->empty()) return true;
  }
  return false;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    qcar::ScenarioValues values;
    qcar::load_toml_text(values, text, "fuzz.toml");
    if (names_a_file(values)) return 0;
    const qcar::Scenario scenario = qcar::resolve(values);
    // What resolves must render and reload to the same values.
    qcar::ScenarioValues again;
    qcar::load_toml_text(again, qcar::to_toml(scenario.values), "rendered.toml");
    if (qcar::to_toml(again) != qcar::to_toml(scenario.values)) __builtin_trap();
  } catch (const qcar::InputError&) {
  }
  return 0;
}
