// The text of a JSON document whose strings may hold words from outside (a
// participant's error, a count name, a stranger's host): nlohmann::json
// throws type_error.316 on a string that is not UTF-8, which would lose the
// whole summary. Each invalid byte is written as "\xNN" instead
// (common/utf8.hpp), in keys and values alike.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "common/utf8.hpp"

namespace qcar {

template <class Json>
Json with_valid_utf8(const Json& j) {
  if (j.is_string()) return escape_invalid_utf8(j.template get_ref<const std::string&>());
  if (j.is_array()) {
    Json out = Json::array();
    for (const auto& element : j) out.push_back(with_valid_utf8(element));
    return out;
  }
  if (j.is_object()) {
    Json out = Json::object();
    for (auto it = j.begin(); it != j.end(); ++it) out[escape_invalid_utf8(it.key())] = with_valid_utf8(it.value());
    return out;
  }
  return j;
}

// j.dump(indent), never throwing on a string's encoding.
template <class Json>
std::string json_text(const Json& j, int indent = -1) {
  try {
    return j.dump(indent);
  } catch (const nlohmann::json::type_error&) {
    return with_valid_utf8(j).dump(indent);
  }
}

}  // namespace qcar
