// What a run does to its output directory (README, "Output directories"):
//  - it owns DIR for its lifetime: an flock on DIR/.qcar-lock, which the
//    kernel releases when the process ends, even by SIGKILL. A second run
//    into DIR fails at once, naming the holder;
//  - its files are written atomically (temp file + rename) or streamed, and
//    a failing write is an OutputError carrying the system's reason, never
//    silent and never an input error.
#pragma once

#include <stdexcept>
#include <string>

#include "common/errors.hpp"

namespace qcar {

// A result could not be written (disk full, read-only, ...): the run failed
// (exit code 1). The message names the file and the system's reason.
class OutputError : public Error {
 public:
  using Error::Error;
};

// "--out DIR: <what>: <strerror(errno)>"
[[noreturn]] void throw_output_error(const std::string& dir, const std::string& what, int errno_value);

class OutputDirectory {
 public:
  // Creates DIR if needed and takes it. Throws InputError when another
  // process holds it (naming that process), OutputError when it cannot be
  // created or locked. `flag` names the option that gave DIR in messages
  // (a merge takes its input shards with "--merge").
  explicit OutputDirectory(const std::string& dir, const std::string& flag = "--out");
  ~OutputDirectory();
  OutputDirectory(const OutputDirectory&) = delete;
  OutputDirectory& operator=(const OutputDirectory&) = delete;

  const std::string& path() const { return dir_; }

 private:
  std::string dir_;
  int fd_ = -1;
};

// Writes DIR/name atomically: a temp file beside it, then rename. On failure
// the temp file is removed and OutputError thrown; an older file stays.
void write_file_atomically(const std::string& dir, const std::string& name, const std::string& text);

}  // namespace qcar
