// UTF-8 checks for text that crosses a boundary: scenario strings (TOML
// requires UTF-8), and words from outside (a participant's error, a count
// name, a stranger's status) that reach JSON files, pages and terminals.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

namespace qcar {

// The offset of the first byte that does not begin a valid UTF-8 sequence
// (overlong forms, surrogates and code points over U+10FFFF are invalid),
// or nullopt when `text` is valid UTF-8.
std::optional<std::size_t> first_invalid_utf8(std::string_view text);

// `text` with each byte of an invalid sequence written as "\xNN" (the
// shell's and C's notation), so that Latin-1 "\xe9chec" stays readable and
// every byte is kept. Valid text is returned as it is.
std::string escape_invalid_utf8(std::string_view text);

// For a terminal: escape_invalid_utf8, and every control character but tab
// written as "\xNN" too, so that a stranger's words cannot move the cursor
// or change the terminal's state.
std::string printable_text(std::string_view text);

}  // namespace qcar
