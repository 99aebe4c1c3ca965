#include "dds/process.hpp"

#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <fstream>
#include <iterator>

#include "common/termination.hpp"

namespace qcar::dds {

namespace {

// /proc/PID/stat: "pid (comm) S ...": the state letter after the name; '?'
// when it cannot be read.
char process_state(std::int64_t pid) {
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string text((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
  const auto close = text.rfind(')');
  return close != std::string::npos && close + 2 < text.size() ? text[close + 2] : '?';
}

}  // namespace

std::string describe_if_alive(const std::string& host, std::int64_t pid) {
  if (pid <= 0 || host != host_name() || ::kill(static_cast<pid_t>(pid), 0) != 0) return "";
  const char state = process_state(pid);
  return "alive, pid " + std::to_string(pid) +
         (state == 'T' || state == 't' ? ", stopped (SIGSTOP or a debugger)" : ", running but silent");
}

bool known_dead(const std::string& host, std::int64_t pid) {
  if (pid <= 0 || host != host_name()) return false;
  if (::kill(static_cast<pid_t>(pid), 0) != 0) return errno == ESRCH;
  return process_state(pid) == 'Z';
}

std::string host_name() {
  char name[256] = {0};
  if (gethostname(name, sizeof name - 1) != 0) return "unknown";
  return name;
}

void leave_dds_within(std::chrono::seconds deadline, const std::string& program, int exit_code,
                      const std::function<void()>& teardown) {
  finish_within(deadline,
                program + ": leaving DDS did not finish within " + std::to_string(deadline.count()) +
                    " s (has the network interface gone?); exiting",
                exit_code, teardown);
}

}  // namespace qcar::dds
