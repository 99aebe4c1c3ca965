// libFuzzer target: one --set KEY=VALUE assignment, then the validator.
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/errors.hpp"
#include "common/scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string assignment(reinterpret_cast<const char*>(data), size);
  try {
    qcar::ScenarioValues values;
    qcar::apply_override(values, assignment);
    for (const char* key : {"road.file", "network.sensor.trace", "network.command.trace"}) {
      const auto* text = std::get_if<std::string>(&values.entry(key).value);
      if (text != nullptr && !text->empty()) return 0;  // fuzz_csv covers files
    }
    qcar::resolve(values);
  } catch (const qcar::InputError&) {
  }
  return 0;
}
