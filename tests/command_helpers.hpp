// Running programs from tests: every command is bounded by `timeout`, and
// its output (stdout and stderr) is returned with its exit code.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>

namespace qcar::testing {

struct CommandResult {
  int exit_code;  // -1 when it did not exit normally
  std::string output;
  double seconds;
};

inline CommandResult run_command(const std::string& command, int timeout_s = 120) {
  const auto start = std::chrono::steady_clock::now();
  const std::string line = "timeout -k 2 " + std::to_string(timeout_s) + " " + command + " 2>&1";
  FILE* pipe = popen(line.c_str(), "r");
  std::string output;
  char buffer[4096];
  while (pipe != nullptr && std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  const int status = pipe != nullptr ? pclose(pipe) : -1;
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, output, seconds};
}

// How much slower than a plain Release build the programs run: the
// sanitizer build sets QCAR_TEST_TIME_SCALE (deploy/sanitize.sh), and the
// few tests that bound a reaction time multiply their bound by it.
inline double time_scale() {
  const char* text = std::getenv("QCAR_TEST_TIME_SCALE");
  const double scale = text != nullptr ? std::atof(text) : 1.0;
  return scale >= 1.0 ? scale : 1.0;
}

// Whether done() holds within `seconds`, asked every 10 ms.
inline bool eventually(const std::function<bool()>& done, double seconds = 10) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < until) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return done();
}

// The pid of the process running `program` for run `run` (its --run), or 0.
inline int find_process(const std::string& program, const std::string& run) {
  const CommandResult r = run_command("pgrep -f -- '" + program + " .*[-]-run " + run + " ' || true", 10);
  return std::atoi(r.output.c_str());
}

// qcar ARGS, from the build's program folder (QCAR_BIN_DIR), bounded.
inline CommandResult run_qcar(const std::string& args, int timeout_s = 60) {
  return run_command(std::string(QCAR_BIN_DIR) + "/qcar " + args, timeout_s);
}

// Whether the command printed `text`.
inline bool output_has(const CommandResult& r, const std::string& text) {
  return r.output.find(text) != std::string::npos;
}

// The empty folder NAME in GoogleTest's temp folder, made anew.
inline std::string fresh_dir_named(const std::string& name) {
  const std::string d = ::testing::TempDir() + "/" + name;
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

inline std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace qcar::testing
