#include "common/utf8.hpp"

#include <cstdint>
#include <cstdio>

namespace qcar {
namespace {

// The length of the valid UTF-8 sequence at text[at], or 0 when none starts there.
std::size_t valid_sequence_at(std::string_view text, std::size_t at) {
  const auto byte = [&](std::size_t i) { return static_cast<std::uint8_t>(text[i]); };
  const std::uint8_t lead = byte(at);
  if (lead < 0x80) return 1;
  std::size_t length;
  std::uint32_t code;
  std::uint32_t smallest;
  if ((lead & 0xE0) == 0xC0) {
    length = 2, code = lead & 0x1F, smallest = 0x80;
  } else if ((lead & 0xF0) == 0xE0) {
    length = 3, code = lead & 0x0F, smallest = 0x800;
  } else if ((lead & 0xF8) == 0xF0) {
    length = 4, code = lead & 0x07, smallest = 0x10000;
  } else {
    return 0;
  }
  if (at + length > text.size()) return 0;
  for (std::size_t i = 1; i < length; ++i) {
    if ((byte(at + i) & 0xC0) != 0x80) return 0;
    code = (code << 6) | (byte(at + i) & 0x3F);
  }
  if (code < smallest || code > 0x10FFFF || (code >= 0xD800 && code <= 0xDFFF)) return 0;
  return length;
}

void append_escaped_byte(std::string& out, char c) {
  char escaped[5];
  std::snprintf(escaped, sizeof escaped, "\\x%02x", static_cast<unsigned>(static_cast<std::uint8_t>(c)));
  out += escaped;
}

}  // namespace

std::optional<std::size_t> first_invalid_utf8(std::string_view text) {
  for (std::size_t at = 0; at < text.size();) {
    const std::size_t length = valid_sequence_at(text, at);
    if (length == 0) return at;
    at += length;
  }
  return std::nullopt;
}

std::string escape_invalid_utf8(std::string_view text) {
  if (!first_invalid_utf8(text)) return std::string(text);
  std::string out;
  out.reserve(text.size() + 16);
  for (std::size_t at = 0; at < text.size();) {
    const std::size_t length = valid_sequence_at(text, at);
    if (length == 0) {
      append_escaped_byte(out, text[at]);
      ++at;
    } else {
      out.append(text.substr(at, length));
      at += length;
    }
  }
  return out;
}

std::string printable_text(std::string_view text) {
  const std::string valid = escape_invalid_utf8(text);
  std::string out;
  out.reserve(valid.size());
  for (std::size_t at = 0; at < valid.size(); ++at) {
    const auto u = static_cast<std::uint8_t>(valid[at]);
    const bool c0 = (u < 0x20 && valid[at] != '\t') || u == 0x7F;
    // C1 controls (U+0080..U+009F, 0xC2 0x80..0x9F): 0x9B is a terminal's CSI.
    const bool c1 = u == 0xC2 && at + 1 < valid.size() && static_cast<std::uint8_t>(valid[at + 1]) < 0xA0;
    if (c0) {
      append_escaped_byte(out, valid[at]);
    } else if (c1) {
      char escaped[7];
      std::snprintf(escaped, sizeof escaped, "\\u%04x", static_cast<unsigned>(static_cast<std::uint8_t>(valid[++at])));
      out += escaped;
    } else {
      out += valid[at];
    }
  }
  return out;
}

}  // namespace qcar
