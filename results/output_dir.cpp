#include "results/output_dir.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <filesystem>

#include "common/errors.hpp"

namespace qcar {
namespace {

constexpr const char* kLockFile = ".qcar-lock";

// "pid 123: qcar simulate s.toml --out d (since 2026-12-15 10:00:00 UTC)"
std::string holder_text() {
  std::string command;
  if (FILE* f = std::fopen("/proc/self/cmdline", "r")) {
    char buffer[512];
    const std::size_t n = std::fread(buffer, 1, sizeof buffer, f);
    std::fclose(f);
    for (std::size_t i = 0; i < n; ++i) command += buffer[i] == '\0' ? ' ' : buffer[i];
    while (!command.empty() && command.back() == ' ') command.pop_back();
  }
  char since[64];
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  std::strftime(since, sizeof since, "%Y-%m-%d %H:%M:%S UTC", &utc);
  return "pid " + std::to_string(getpid()) + ": " + command + " (since " + since + ")";
}

bool write_all(int fd, const std::string& text) {
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return true;
}

}  // namespace

void throw_output_error(const std::string& dir, const std::string& what, int errno_value) {
  throw OutputError("--out " + dir + ": " + what + ": " + std::strerror(errno_value));
}

OutputDirectory::OutputDirectory(const std::string& dir, const std::string& flag) : dir_(dir) {
  std::error_code ec;
  if (std::filesystem::is_symlink(dir_, ec) && !std::filesystem::exists(dir_, ec))
    throw InputError(flag + " " + dir_ + ": is a symbolic link to " + std::filesystem::read_symlink(dir_, ec).string() +
                     ", which does not exist; create that directory or choose another --out");
  std::filesystem::create_directories(dir_, ec);
  if (ec) throw OutputError(flag + " " + dir_ + ": cannot create the directory: " + ec.message());
  if (!std::filesystem::is_directory(dir_, ec))
    throw InputError(flag + " " + dir_ + ": is not a directory");
  const std::string lock = dir_ + "/" + kLockFile;
  fd_ = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw_output_error(dir_, "cannot create " + std::string(kLockFile), errno);
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int error = errno;
    char holder[600] = "";
    const ssize_t n = ::pread(fd_, holder, sizeof holder - 1, 0);
    if (n > 0) holder[n] = '\0';
    ::close(fd_);
    fd_ = -1;
    if (error != EWOULDBLOCK) throw_output_error(dir_, "cannot lock " + std::string(kLockFile), error);
    throw InputError(flag + " " + dir_ + " is in use by another run (" + (n > 0 ? std::string(holder) : "unknown") +
                     (flag == "--out" ? "): two runs must not write into one directory; wait for it or choose another --out"
                                      : "): wait for it to finish"));
  }
  const std::string text = holder_text();
  if (::ftruncate(fd_, 0) != 0 || ::pwrite(fd_, text.data(), text.size(), 0) < 0) {
    // The lock holds regardless; only the holder's description is missing.
  }
}

OutputDirectory::~OutputDirectory() {
  if (fd_ >= 0) ::close(fd_);  // releases the lock; the file stays (removing it would race a new holder)
}

void write_file_atomically(const std::string& dir, const std::string& name, const std::string& text) {
  const std::string path = dir + "/" + name;
  const std::string temp = path + ".tmp." + std::to_string(getpid());
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw_output_error(dir, "cannot write " + name, errno);
  // On any failure the temp file goes, and an older file stays.
  const auto fail = [&](int error) {
    ::unlink(temp.c_str());
    throw_output_error(dir, "cannot write " + name, error);
  };
  if (!write_all(fd, text)) {
    const int error = errno;
    ::close(fd);
    fail(error);
  }
  if (::close(fd) != 0) fail(errno);
  if (std::rename(temp.c_str(), path.c_str()) != 0) fail(errno);
}

}  // namespace qcar
