// Reads a user's input file whole, refusing what is not a regular file (a
// directory, /dev/zero, a FIFO) and anything larger than `max_bytes`, so
// that every input ends in bounded time and memory.
#pragma once

#include <cstddef>
#include <string>

namespace qcar {

inline constexpr std::size_t kMaxInputFileBytes = 64u << 20;  // 64 MiB

// `text` without leading and trailing blanks (space, tab, CR).
std::string trim(const std::string& text);

// Throws InputError naming `path` (prefixed by `what`, e.g. "scenario file")
// and the problem.
std::string read_text_file(const std::string& path, const std::string& what,
                           std::size_t max_bytes = kMaxInputFileBytes);

}  // namespace qcar
