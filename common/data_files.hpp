// Data files that scenario keys name (road.file, network.*.trace). Each is
// read once, on the host that loads the scenario file, and its content then
// travels with the scenario: the participants of a distributed run, on this
// host or another, parse the same bytes instead of opening a path that is
// relative to a folder they cannot see (docs/protocol.md, "Data files").
//
// In the run configuration each file is one TOML table
//   [data_files."road.file"]  path, bytes, fnv1a64 (16 hex digits), base64
// after the scenario's own tables. Base64 keeps any byte of the file (TOML
// strings must be UTF-8); the size and checksum catch a torn or edited copy.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace qcar {

// The data files of one scenario total at most this many bytes: they are
// part of the run configuration, which is re-sent until every participant
// has joined.
inline constexpr std::size_t kMaxDataFilesBytes = 4u << 20;  // 4 MiB

struct DataFile {
  std::string path;     // as resolved where it was read
  std::string content;  // the file's bytes
};

std::uint64_t fnv1a64(const std::string& bytes);
// fnv1a64(bytes) as 16 hex digits, as the run configuration carries it.
std::string fnv1a64_hex(const std::string& bytes);
std::string base64_encode(const std::string& bytes);
// Throws InputError naming `what` on a character outside the alphabet or a bad length.
std::string base64_decode(const std::string& text, const std::string& what);

}  // namespace qcar
