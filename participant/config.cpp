// The C API's configuration getters: a scenario key by name, typed.
#include <string>
#include <variant>
#include <vector>

#include "participant/handle.hpp"

namespace {

// The entry of `key` if it exists and has `type`; else the words, and null.
// QCAR_BAD_USE with words when an argument the getter needs is NULL.
qcar_result null_argument(const qcar_config* c, const char* getter, const char* argument) {
  if (c != nullptr && c->owner != nullptr)
    c->owner->callback_error = std::string(getter) + ": " + argument + " is NULL";
  return QCAR_BAD_USE;
}

const qcar::ScenarioEntry* config_entry(const qcar_config* c, const char* key, qcar::ValueType type) {
  if (c->scenario == nullptr || key == nullptr) return nullptr;
  static const char* const kTypeNames[] = {"a float", "an integer", "a string", "a float array"};
  const qcar::KeySpec* spec = qcar::find_key(key);
  std::string& words = c->owner->callback_error;
  if (spec == nullptr) {
    words = std::string("the configuration has no key '") + key + "' (docs/scenario-keys.md lists them)";
    return nullptr;
  }
  if (spec->type != type) {
    words = std::string("the configuration's ") + key + " is " + kTypeNames[static_cast<int>(spec->type)] + ", not " +
            kTypeNames[static_cast<int>(type)];
    return nullptr;
  }
  return &c->scenario->values.entry(key);
}

}  // namespace

extern "C" {

qcar_result qcar_config_int(const qcar_config* c, const char* key, int64_t* out) {
  if (c == nullptr || out == nullptr) return QCAR_BAD_USE;
  if (key == nullptr) return null_argument(c, "qcar_config_int", "key");
  const qcar::ScenarioEntry* e = config_entry(c, key, qcar::ValueType::kInteger);
  if (e == nullptr) return QCAR_BAD_INPUT;
  *out = std::get<std::int64_t>(e->value);
  return QCAR_OK;
}

qcar_result qcar_config_double(const qcar_config* c, const char* key, double* out) {
  if (c == nullptr || out == nullptr) return QCAR_BAD_USE;
  if (key == nullptr) return null_argument(c, "qcar_config_double", "key");
  const qcar::ScenarioEntry* e = config_entry(c, key, qcar::ValueType::kFloat);
  if (e == nullptr) return QCAR_BAD_INPUT;
  *out = std::get<double>(e->value);
  return QCAR_OK;
}

qcar_result qcar_config_string(const qcar_config* c, const char* key, const char** out) {
  if (c == nullptr || out == nullptr) return QCAR_BAD_USE;
  if (key == nullptr) return null_argument(c, "qcar_config_string", "key");
  const qcar::ScenarioEntry* e = config_entry(c, key, qcar::ValueType::kString);
  if (e == nullptr) return QCAR_BAD_INPUT;
  *out = std::get<std::string>(e->value).c_str();
  return QCAR_OK;
}

qcar_result qcar_config_doubles(const qcar_config* c, const char* key, double* out, size_t capacity, size_t* count) {
  if (c == nullptr || count == nullptr || (out == nullptr && capacity > 0)) return QCAR_BAD_USE;
  if (key == nullptr) return null_argument(c, "qcar_config_doubles", "key");
  const qcar::ScenarioEntry* e = config_entry(c, key, qcar::ValueType::kFloatArray);
  if (e == nullptr) return QCAR_BAD_INPUT;
  const std::vector<double>& values = std::get<std::vector<double>>(e->value);
  for (std::size_t i = 0; i < values.size() && i < capacity; ++i) out[i] = values[i];
  *count = values.size();
  return QCAR_OK;
}

qcar_result qcar_config_data_file(const qcar_config* c, const char* key, const char** content, size_t* size) {
  if (c == nullptr || content == nullptr || size == nullptr) return QCAR_BAD_USE;
  if (key == nullptr) return null_argument(c, "qcar_config_data_file", "key");
  const qcar::ScenarioEntry* e = config_entry(c, key, qcar::ValueType::kString);
  if (e == nullptr) return QCAR_BAD_INPUT;
  const auto& files = c->scenario->values.data_files;
  const auto it = files.find(key);
  if (it == files.end()) {
    c->owner->callback_error = std::string("the configuration's ") + key + " names no data file";
    return QCAR_BAD_INPUT;
  }
  *content = it->second.content.data();
  *size = it->second.content.size();
  return QCAR_OK;
}

qcar_result qcar_config_scenario_toml(const qcar_config* c, const char** text, size_t* size) {
  if (c == nullptr || c->scenario == nullptr || text == nullptr || size == nullptr) return QCAR_BAD_USE;
  auto& config = const_cast<qcar_config&>(*c);  // the handle's own cache
  try {  // nothing may cross into C
    if (config.toml.empty()) config.toml = qcar::to_run_config_toml(c->scenario->values);
  } catch (const std::exception& e) {
    c->owner->callback_error = std::string("qcar_config_scenario_toml: ") + e.what();
    return QCAR_FAILED;
  }
  *text = config.toml.c_str();
  *size = config.toml.size();
  return QCAR_OK;
}

int64_t qcar_config_step_ns(const qcar_config* c) {
  return c == nullptr || c->scenario == nullptr ? 0 : c->scenario->run.step_ns;
}

}  // extern "C"
