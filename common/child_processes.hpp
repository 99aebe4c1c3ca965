// Child processes: the participants `qcar run` starts, and the report
// script `qcar paper` runs. Each child's stdout and stderr go to its own
// log file. Nothing outlives the owner: the destructor
// terminates whatever still runs (SIGTERM, then SIGKILL after a grace period).
#pragma once

#include <sys/types.h>

#include <functional>
#include <string>
#include <thread>
#include <vector>

namespace qcar {

class ChildProcesses {
 public:
  ChildProcesses() = default;
  ~ChildProcesses();
  ChildProcesses(const ChildProcesses&) = delete;
  ChildProcesses& operator=(const ChildProcesses&) = delete;

  // Throws Error when the program cannot be started.
  void spawn(const std::string& name, const std::string& program, const std::vector<std::string>& args,
             const std::string& log_path);

  // From now on, calls `notify` on a background thread as soon as a child
  // exits (once per child), so that a waiting owner wakes at once instead of
  // at its next timeout. Spawn every child first. Ends in stop_watching()
  // or stop_all().
  void notify_on_exit(std::function<void()> notify);
  void stop_watching();

  // Reaps exited children; throws RunAborted naming the first one
  // that failed (non-zero exit or killed by a signal), with its log's tail.
  void check_failures();

  // Waits up to `seconds` for every child to exit; true if all have.
  bool wait_for_exit(double seconds);

  // Waits up to grace_s for every child to exit, then SIGTERMs, and after
  // another grace_s SIGKILLs what is left. Returns when all are reaped.
  void stop_all(double grace_s);

  // Sends `signal` to every child still running.
  void kill_all(int signal);

  // One paragraph per child still running: its pid and its log's tail. For
  // errors where a child is alive but silent (e.g. it never discovered us).
  std::string describe_running(int lines);

  // The exit code of a reaped child that exited normally; -1 otherwise.
  int exit_code(const std::string& name) const;

  // The pid of the child started under `name`; -1 if there is none.
  pid_t pid(const std::string& name) const;

 private:
  struct Child {
    std::string name, log_path;
    pid_t pid;
    int pidfd = -1;
    bool reaped = false;
    int status = 0;
  };
  bool reap(Child& child, bool block);
  std::vector<Child> children_;
  std::thread watcher_;
  int watcher_stop_fd_ = -1;  // an eventfd that ends the watcher
};

// Directory of the running executable (where the participant programs are).
std::string executable_directory();

// The last `lines` lines of a text file, for error messages.
std::string tail_of_file(const std::string& path, int lines);

}  // namespace qcar
