#include "common/text_file.hpp"

#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "common/errors.hpp"

namespace qcar {

std::string trim(const std::string& text) {
  const auto first = text.find_first_not_of(" \t\r");
  if (first == std::string::npos) return "";
  return text.substr(first, text.find_last_not_of(" \t\r") - first + 1);
}

std::string read_text_file(const std::string& path, const std::string& what, std::size_t max_bytes) {
  const std::string where = path + ": " + what;
  struct stat info {};
  if (::stat(path.c_str(), &info) != 0) throw InputError(where + ": cannot open: " + std::strerror(errno));
  if (S_ISDIR(info.st_mode)) throw InputError(where + ": is a directory, not a file");
  if (!S_ISREG(info.st_mode)) throw InputError(where + ": is not a regular file (a device, FIFO or socket)");
  if (static_cast<std::size_t>(info.st_size) > max_bytes)
    throw InputError(where + ": is " + std::to_string(info.st_size) + " bytes, more than the limit of " +
                     std::to_string(max_bytes));
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) throw InputError(where + ": cannot open: " + std::strerror(errno));
  std::string text;
  char buffer[1 << 16];
  std::size_t n = 0;
  // Bounded even if the file grows while it is read.
  while ((n = std::fread(buffer, 1, sizeof buffer, f)) > 0 && text.size() <= max_bytes) text.append(buffer, n);
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) throw InputError(where + ": cannot read");
  if (text.size() > max_bytes)
    throw InputError(where + ": is more than the limit of " + std::to_string(max_bytes) + " bytes");
  return text;
}

}  // namespace qcar
