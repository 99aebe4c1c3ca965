#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <toml++/toml.h>

#include "common/errors.hpp"
#include "common/scenario.hpp"
#include "common/scenario_detail.hpp"
#include "common/text_file.hpp"
#include "common/utf8.hpp"

namespace qcar {
namespace {

using detail::fail_unknown_key;
using detail::is_table;
using detail::table_of;
using detail::type_name;

// Converts a TOML node to the key's type, or throws naming what was wrong.
Value value_from_node(const KeySpec& spec, const toml::node& node, const std::string& origin) {
  const std::string key = spec.key;
  auto wrong_type = [&](const std::string& got) -> Value {
    throw InputError(origin + ": " + key + " must be " + type_name(spec.type) + ", got " + got);
  };
  switch (spec.type) {
    case ValueType::kFloat:
      if (node.is_integer()) return static_cast<double>(node.as_integer()->get());
      if (node.is_floating_point()) return node.as_floating_point()->get();
      break;
    case ValueType::kInteger:
      if (node.is_integer()) return node.as_integer()->get();
      break;
    case ValueType::kString:
      if (node.is_string()) return node.as_string()->get();
      break;
    case ValueType::kFloatArray:
      if (const auto* array = node.as_array()) {
        std::vector<double> numbers;
        for (const auto& element : *array) {
          if (element.is_integer())
            numbers.push_back(static_cast<double>(element.as_integer()->get()));
          else if (element.is_floating_point())
            numbers.push_back(element.as_floating_point()->get());
          else
            return wrong_type("an array with a non-numeric element");
        }
        return numbers;
      }
      break;
  }
  std::ostringstream shown;
  shown << "a " << node.type();
  if (const auto* str = node.as_string()) shown << " \"" << str->get() << "\"";
  return wrong_type(shown.str());
}

void overlay_table(ScenarioValues& values, const toml::table& table, const std::string& prefix,
                   const std::string& source_name) {
  for (const auto& [name, node] : table) {
    const std::string key = prefix.empty() ? std::string(name.str()) : prefix + "." + std::string(name.str());
    const std::string origin = source_name + ":" + std::to_string(node.source().begin.line);
    if (const auto* sub = node.as_table()) {
      if (!is_table(key)) fail_unknown_key(origin, key);
      overlay_table(values, *sub, key, source_name);
      continue;
    }
    const KeySpec* spec = find_key(key);
    if (spec == nullptr) fail_unknown_key(origin, key);
    values.set(key, value_from_node(*spec, node, origin), origin);
  }
}

constexpr const char* kDataFilesTable = "data_files";

// A run configuration's [data_files."KEY"] tables, checked: a copy that is
// torn or altered on its way is refused, naming the key.
void read_data_files(ScenarioValues& values, const toml::table& files, const std::string& source_name) {
  for (const auto& [name, node] : files) {
    const std::string key(name.str());
    const std::string where = source_name + ":" + std::to_string(node.source().begin.line) + ": " +
                              kDataFilesTable + "." + key;
    const auto* file = node.as_table();
    const KeySpec* spec = find_key(key);
    if (spec == nullptr || spec->unit != "path" || key == "run.security" || file == nullptr)
      throw InputError(where + ": not a data file of the scenario");
    const auto path = (*file)["path"].value<std::string>();
    const auto bytes = (*file)["bytes"].value<std::int64_t>();
    const auto checksum = (*file)["fnv1a64"].value<std::string>();
    const auto encoded = (*file)["base64"].value<std::string>();
    if (!path || !bytes || !checksum || !encoded)
      throw InputError(where + ": needs path, bytes, fnv1a64 and base64");
    DataFile data{*path, base64_decode(*encoded, where)};
    const std::string hex = fnv1a64_hex(data.content);
    if (static_cast<std::int64_t>(data.content.size()) != *bytes || *checksum != hex)
      throw InputError(where + ": the content of " + *path + " arrived altered (" +
                       std::to_string(data.content.size()) + " bytes, fnv1a64 " + hex + "; sent: " +
                       std::to_string(*bytes) + " bytes, fnv1a64 " + *checksum + ")");
    values.data_files[key] = std::move(data);
  }
}

void overlay_parsed(ScenarioValues& values, const std::string& text, const std::string& source_name,
                    bool with_data_files) {
  toml::table table;
  try {
    table = toml::parse(std::string_view(text), std::string_view(source_name));
  } catch (const toml::parse_error& e) {
    throw InputError(source_name + ":" + std::to_string(e.source().begin.line) + ": " +
                     std::string(e.description()));
  }
  if (with_data_files) {
    if (const auto* files = table[kDataFilesTable].as_table()) read_data_files(values, *files, source_name);
    table.erase(kDataFilesTable);
  }
  overlay_table(values, table, "", source_name);
}


std::string quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

}  // namespace

ScenarioValues::ScenarioValues() {
  for (const auto& spec : scenario_keys()) {
    keys_.emplace_back(spec.key);
    entries_[spec.key] = {spec.default_value, "default"};
  }
}

const ScenarioEntry& ScenarioValues::entry(const std::string& key) const {
  const auto it = entries_.find(key);
  QCAR_DEMAND(it != entries_.end());
  return it->second;
}

void ScenarioValues::set(const std::string& key, Value value, std::string origin) {
  const auto it = entries_.find(key);
  if (it == entries_.end()) fail_unknown_key(origin, key);
  // TOML strings are UTF-8, and the run's configuration travels as TOML.
  if (const auto* text = std::get_if<std::string>(&value))
    if (const auto bad = first_invalid_utf8(*text)) {
      char byte[8];
      std::snprintf(byte, sizeof byte, "0x%02x", static_cast<unsigned>(static_cast<unsigned char>((*text)[*bad])));
      throw InputError(origin + ": " + key + " = \"" + escape_invalid_utf8(*text) + "\": not UTF-8 (byte " + byte +
                       " at offset " + std::to_string(*bad) +
                       "); scenario strings must be UTF-8, as TOML's are (rename the file, or name it through a "
                       "link whose name is UTF-8)");
    }
  it->second = {std::move(value), std::move(origin)};
}

void load_toml_file(ScenarioValues& values, const std::string& path) {
  const std::string text = read_text_file(path, "scenario file");
  values.base_directory = std::filesystem::path(path).parent_path().string();
  if (values.base_directory.empty()) values.base_directory = ".";
  overlay_parsed(values, text, path, false);
}

void load_toml_text(ScenarioValues& values, const std::string& text, const std::string& source_name) {
  overlay_parsed(values, text, source_name, true);
}

void apply_override(ScenarioValues& values, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw InputError("--set " + assignment + ": expected key=value");
  // "vehicle.m1 = 50" as well as "vehicle.m1=50".
  const std::string key = trim(assignment.substr(0, eq));
  const std::string text = trim(assignment.substr(eq + 1));
  const KeySpec* spec = find_key(key);
  if (spec == nullptr) fail_unknown_key("--set", key);
  toml::table parsed;
  bool parsed_ok = true;
  try {
    const std::string document = "v = " + text;
    parsed = toml::parse(std::string_view(document), std::string_view("--set"));
  } catch (const toml::parse_error&) {
    parsed_ok = false;
  }
  if (!parsed_ok || parsed.size() != 1) {
    // Bare words are accepted as strings: --set controller.type=sfc.
    if (spec->type == ValueType::kString) {
      values.set(key, text, "--set");
      return;
    }
    throw InputError("--set " + assignment + ": " + key + " must be " + type_name(spec->type) + ", got '" + text +
                     "'");
  }
  values.set(key, value_from_node(*spec, *parsed.get("v"), "--set " + key), "--set");
}

std::string format_double(double v) {
  char buffer[64];
  for (int precision = 15; precision <= 17; ++precision) {
    std::snprintf(buffer, sizeof buffer, "%.*g", precision, v);
    if (std::strtod(buffer, nullptr) == v) break;
  }
  std::string s = buffer;
  // Keep TOML's float type visible: 45 -> 45.0.
  if (std::isfinite(v) && s.find_first_of(".eE") == std::string::npos) s += ".0";
  if (std::isnan(v)) s = "nan";
  if (std::isinf(v)) s = v > 0 ? "inf" : "-inf";
  return s;
}

std::string format_value(const Value& value) {
  struct Formatter {
    std::string operator()(double v) const { return format_double(v); }
    std::string operator()(std::int64_t v) const { return std::to_string(v); }
    std::string operator()(const std::string& v) const { return quote(v); }
    std::string operator()(const std::vector<double>& v) const {
      std::string s = "[";
      for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + format_double(v[i]);
      return s + "]";
    }
  };
  return std::visit(Formatter{}, value);
}

std::string to_toml(const ScenarioValues& values) {
  std::string out;
  std::string section;
  for (const auto& key : values.keys()) {
    const std::string this_section = table_of(key);
    if (this_section != section) {
      out += (section.empty() ? "[" : "\n[") + this_section + "]\n";
      section = this_section;
    }
    out += key.substr(this_section.size() + 1) + " = " + format_value(values.entry(key).value) + "\n";
  }
  return out;
}

std::string to_run_config_toml(const ScenarioValues& values) {
  ScenarioValues sent = values;
  for (const auto& [key, file] : values.data_files) sent.set(key, file.path, "resolved");
  std::string out = to_toml(sent);
  for (const auto& [key, file] : values.data_files) {
    out += std::string("\n[") + kDataFilesTable + "." + quote(key) + "]\npath = " + quote(file.path) +
           "\nbytes = " + std::to_string(file.content.size()) + "\nfnv1a64 = \"" + fnv1a64_hex(file.content) +
           "\"\nbase64 = \"" +
           base64_encode(file.content) + "\"\n";
  }
  return out;
}

}  // namespace qcar
