#include "common/child_processes.hpp"

#include "common/errors.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/syscall.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <chrono>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <stdexcept>

extern char** environ;

namespace qcar {

ChildProcesses::~ChildProcesses() { stop_all(0.5); }

void ChildProcesses::notify_on_exit(std::function<void()> notify) {
  stop_watching();
  // The watcher polls its own copies of the pidfds: reap() may close ours.
  std::vector<pollfd> fds;
  for (const auto& child : children_)
    if (child.pidfd >= 0) fds.push_back({fcntl(child.pidfd, F_DUPFD_CLOEXEC, 0), POLLIN, 0});
  watcher_stop_fd_ = eventfd(0, EFD_CLOEXEC);
  fds.push_back({watcher_stop_fd_, POLLIN, 0});
  watcher_ = std::thread([fds, notify = std::move(notify)]() mutable {
    for (;;) {
      if (poll(fds.data(), fds.size(), -1) < 0 && errno != EINTR) break;
      if (fds.back().revents != 0) break;
      for (std::size_t i = 0; i + 1 < fds.size(); ++i) {
        if (fds[i].fd < 0 || fds[i].revents == 0) continue;
        close(fds[i].fd);
        fds[i].fd = -1;  // poll() ignores it from now on
        notify();
      }
    }
    for (std::size_t i = 0; i + 1 < fds.size(); ++i)
      if (fds[i].fd >= 0) close(fds[i].fd);
  });
}

void ChildProcesses::stop_watching() {
  if (!watcher_.joinable()) return;
  const std::uint64_t one = 1;
  if (write(watcher_stop_fd_, &one, sizeof one) < 0) std::abort();  // cannot end the thread: fail loudly
  watcher_.join();
  close(watcher_stop_fd_);
  watcher_stop_fd_ = -1;
}

void ChildProcesses::spawn(const std::string& name, const std::string& program,
                           const std::vector<std::string>& args, const std::string& log_path) {
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(program.c_str()));
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  posix_spawn_file_actions_addclose(&actions, STDIN_FILENO);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, program.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw Error("cannot start " + name + " (" + program + "): " + std::strerror(rc));
  // A pidfd becomes readable when the child exits: shutdown waits on it
  // with poll() instead of sleeping.
  const int pidfd = static_cast<int>(syscall(SYS_pidfd_open, pid, 0));
  children_.push_back({name, log_path, pid, pidfd});
}

bool ChildProcesses::reap(Child& child, bool block) {
  if (child.reaped) return true;
  int status = 0;
  const pid_t r = waitpid(child.pid, &status, block ? 0 : WNOHANG);
  if (r == child.pid || (r < 0 && errno == ECHILD)) {
    child.reaped = true;
    child.status = status;
    if (child.pidfd >= 0) close(child.pidfd);
    child.pidfd = -1;
  }
  return child.reaped;
}

void ChildProcesses::check_failures() {
  for (auto& child : children_) {
    if (!reap(child, false)) continue;
    const int s = child.status;
    if (WIFEXITED(s) && WEXITSTATUS(s) == 0) continue;
    const std::string how = WIFEXITED(s) ? "exited with code " + std::to_string(WEXITSTATUS(s))
                                         : "was killed by signal " + std::to_string(WTERMSIG(s));
    throw RunAborted(child.name + " " + how + "; its log " + child.log_path + " ends:\n" +
                             tail_of_file(child.log_path, 8));
  }
}

std::string ChildProcesses::describe_running(int lines) {
  std::string out;
  for (auto& child : children_) {
    if (reap(child, false)) continue;
    out += child.name + " (pid " + std::to_string(child.pid) + ") is still running; its log " + child.log_path +
           " ends:\n" + tail_of_file(child.log_path, lines);
  }
  return out;
}

bool ChildProcesses::wait_for_exit(double seconds) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  for (;;) {
    std::vector<pollfd> fds;
    for (auto& child : children_)
      if (!reap(child, false) && child.pidfd >= 0) fds.push_back({child.pidfd, POLLIN, 0});
    bool all = true;
    for (auto& child : children_) all = all && child.reaped;
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (all || left.count() <= 0) return all;
    if (fds.empty()) return false;  // no pidfd to wait on: go straight to signals
    poll(fds.data(), fds.size(), static_cast<int>(left.count()) + 1);
  }
}

void ChildProcesses::stop_all(double grace_s) {
  stop_watching();
  if (wait_for_exit(grace_s)) return;
  for (auto& child : children_)
    if (!child.reaped) kill(child.pid, SIGTERM);
  if (wait_for_exit(grace_s)) return;
  for (auto& child : children_)
    if (!child.reaped) kill(child.pid, SIGKILL);
  for (auto& child : children_) reap(child, true);
}

void ChildProcesses::kill_all(int signal) {
  for (auto& child : children_)
    if (!reap(child, false)) kill(child.pid, signal);
}

pid_t ChildProcesses::pid(const std::string& name) const {
  for (const Child& c : children_)
    if (c.name == name) return c.pid;
  return -1;
}

int ChildProcesses::exit_code(const std::string& name) const {
  for (const auto& child : children_)
    if (child.name == name && child.reaped && WIFEXITED(child.status)) return WEXITSTATUS(child.status);
  return -1;
}

std::string executable_directory() {
  std::error_code ec;
  const auto self = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : self.parent_path().string();
}

std::string tail_of_file(const std::string& path, int lines) {
  std::ifstream in(path);
  std::deque<std::string> last;
  std::string line;
  while (std::getline(in, line)) {
    last.push_back(line);
    if (static_cast<int>(last.size()) > lines) last.pop_front();
  }
  std::string out;
  for (const auto& l : last) out += "  | " + l + "\n";
  return out.empty() ? "  | (empty)\n" : out;
}

}  // namespace qcar
