// Issue "Reliability 4" (the third hostile pass): the defects of the command
// line, the output directory, the stability analysis, the live view's
// watcher and the link model. Real programs over real DDS on loopback;
// every command is bounded by a timeout.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "command_helpers.hpp"
#include "common/child_processes.hpp"

namespace {

namespace fs = std::filesystem;
using Result = qcar::testing::CommandResult;
using qcar::testing::read_file;

const std::string kBin = QCAR_BIN_DIR;
const std::string kPaper = std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml";

Result sh(const std::string& command, int timeout_s = 60) { return qcar::testing::run_command(command, timeout_s); }
Result qcar(const std::string& args, int timeout_s = 60) { return qcar::testing::run_qcar(args, timeout_s); }
std::string fresh_dir(const std::string& name) { return qcar::testing::fresh_dir_named("qcar_cli4_" + name); }
using qcar::testing::output_has;


nlohmann::json summary_of(const std::string& dir) { return nlohmann::json::parse(read_file(dir + "/summary.json")); }

// ---- 1. A scenario string that is not UTF-8 ---------------------------------

// TOML strings are UTF-8 and the run's configuration travels as TOML: such
// a path is refused at once, naming the key and the byte, not lost later in
// the summary writer (exit 1 with nlohmann's words).
TEST(NotUtf8, AScenarioStringIsRefusedWithExitCode2NamingTheKey) {
  const std::string out = fresh_dir("latin1") + "/o";
  const Result r = qcar("simulate " + kPaper + " --set \"road.file=$(printf 'x\\351t\\351.csv')\" --out " + out);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(output_has(r, "road.file")) << r.output;
  EXPECT_TRUE(output_has(r, "not UTF-8")) << r.output;
  EXPECT_TRUE(output_has(r, "x\\xe9t\\xe9.csv")) << r.output;
  EXPECT_FALSE(output_has(r, "type_error")) << r.output;
  EXPECT_FALSE(fs::exists(out)) << "refused before --out was taken";
}

// ---- 2. Bad input found after --out DIR was taken ---------------------------

// A listening socket on 127.0.0.1 that holds a port; its number.
class HeldPort {
 public:
  HeldPort() {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t size = sizeof a;
    if (bind(fd_, reinterpret_cast<sockaddr*>(&a), size) != 0 || listen(fd_, 1) != 0 ||
        getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &size) != 0)
      ADD_FAILURE() << "cannot hold a port";
    port_ = ntohs(a.sin_port);
  }
  ~HeldPort() { close(fd_); }
  int port() const { return port_; }

 private:
  int fd_ = -1;
  int port_ = 0;
};

// Each of the seven triggers of the hostile pass exits 2 and leaves the
// earlier run's summary.json, timeseries.csv and logs as they were.
TEST(OutputDirectory, BadInputThatQcarRunFindsLeavesTheEarlierResultsAsTheyWere) {
  const std::string base = fresh_dir("kept");
  const std::string out = base + "/d";
  const Result first = qcar("run " + kPaper + " --set run.duration=0.05 --out " + out, 120);
  ASSERT_EQ(first.exit_code, 0) << first.output;
  const std::string summary = read_file(out + "/summary.json");
  const std::string timeseries = read_file(out + "/timeseries.csv");
  ASSERT_NE(summary.find("\"complete\": true"), std::string::npos);
  ASSERT_GT(timeseries.size(), 1000u);
  const std::string plant_log = read_file(out + "/logs/qcar-plant.log");
  std::ofstream(base + "/bad.xml") << "<CycloneDDS><Domain><General><NoSuchElement/>";
  std::ofstream(out + "/logs/qcar-watch.log") << "an earlier watcher's log\n";
  const HeldPort held;
  const std::string triggers[] = {
      "--serve 127.0.0.1:99999",
      "--serve 127.0.0.1:" + std::to_string(held.port()),
      "--serve 192.0.2.1:8080",  // TEST-NET-1: no address of this host
      "--secure " + base + "/no-pki",
      "--set run.security=" + base + "/no-pki",
      "--dds-config " + base + "/missing.xml",
      "--dds-config " + base + "/bad.xml",
  };
  for (const std::string& trigger : triggers) {
    const Result r = qcar("run " + kPaper + " " + trigger + " --out " + out, 60);
    EXPECT_EQ(r.exit_code, 2) << trigger << ":\n" << r.output;
    EXPECT_EQ(read_file(out + "/summary.json"), summary) << trigger << ": summary.json changed";
    EXPECT_EQ(read_file(out + "/timeseries.csv"), timeseries) << trigger << ": timeseries.csv changed";
    EXPECT_EQ(read_file(out + "/logs/qcar-plant.log"), plant_log) << trigger;
    EXPECT_EQ(read_file(out + "/logs/qcar-watch.log"), "an earlier watcher's log\n") << trigger;
    for (const auto& entry : fs::directory_iterator(out + "/logs"))
      EXPECT_EQ(entry.path().filename().string().rfind(".qcar-watch.", 0), std::string::npos)
          << trigger << ": left " << entry.path();
  }
}

// ---- 4. Signals during the stability analysis --------------------------------

// 10 000 cells: the run's 11 rows take milliseconds, the analysis about 10 s.
// SIGTERM in the analysis ends the process within 0.5 s, exit 143, with the
// rows kept and the summary saying what was not done.
TEST(StabilityAnalysis, ASignalEndsItWithinHalfASecondAndTheRunSaysSo) {
  const std::string out = fresh_dir("analysis_signal") + "/o";
  qcar::ChildProcesses run;
  run.spawn("qcar", kBin + "/qcar",
            {"simulate", kPaper, "--set", "actuator.cells=10000", "--set", "run.duration=0.01", "--out", out},
            out + ".log");
  std::this_thread::sleep_for(std::chrono::seconds(3));  // the 11 rows are long done: it is analysing
  ASSERT_FALSE(run.wait_for_exit(0)) << "the analysis ended within 3 s: the test needs a longer one\n"
                                     << read_file(out + ".log");
  const auto signalled = std::chrono::steady_clock::now();
  run.kill_all(SIGTERM);
  const bool ended = run.wait_for_exit(10);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - signalled).count();
  ASSERT_TRUE(ended) << read_file(out + ".log");
  EXPECT_LT(took, 0.5 * qcar::testing::time_scale()) << "SIGTERM answered after " << took << " s";
  EXPECT_EQ(run.exit_code("qcar"), 128 + SIGTERM) << read_file(out + ".log");
  const nlohmann::json s = summary_of(out);
  EXPECT_FALSE(s["complete"].get<bool>());
  EXPECT_EQ(s["interrupted_by"], "SIGTERM");
  EXPECT_EQ(s["rows"], 11);
  EXPECT_NE(s["error"].get<std::string>().find("during the stability analysis"), std::string::npos) << s["error"];
  EXPECT_NE(s["stability"]["note"].get<std::string>().find("interrupted by SIGTERM"), std::string::npos);
}

// An analysis that would take far longer than a minute (30 000 cells:
// about 3 minutes; 100 000: hours) is skipped before it starts, with the
// estimate and the key in its note: the run completes. (The run's own 11
// steps of 30 000 cells take 0.1 s; under AddressSanitizer 100 000 took a
// minute.)
TEST(StabilityAnalysis, OneThatWouldTakeHoursIsSkippedWithANoteNamingTheKey) {
  const std::string out = fresh_dir("analysis_skipped") + "/o";
  const int bound_s = static_cast<int>(20 * qcar::testing::time_scale());
  const Result r =
      qcar("simulate " + kPaper + " --set actuator.cells=30000 --set run.duration=0.01 --out " + out, 3 * bound_s);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_LT(r.seconds, bound_s) << "the analysis was not skipped";
  const nlohmann::json s = summary_of(out);
  EXPECT_TRUE(s["complete"].get<bool>());
  EXPECT_TRUE(s["stability"]["stable"].is_null());
  const std::string note = s["stability"]["note"].get<std::string>();
  EXPECT_NE(note.find("actuator.cells"), std::string::npos) << note;
  EXPECT_NE(note.find("would take about"), std::string::npos) << note;
}

// ---- 8. qcar run --serve killed with SIGKILL ---------------------------------

// Its watcher, a child of its own, ends with it instead of serving (and
// holding the port) for ever.
TEST(LiveView, TheWatcherOfAKilledRunEndsWithIt) {
  const std::string out = fresh_dir("pdeath") + "/o";
  const std::string run_name = "r4-pdeath-" + std::to_string(getpid());
  qcar::ChildProcesses run;
  run.spawn("qcar", kBin + "/qcar",
            {"run", kPaper, "--set", "run.pacing=realtime", "--set", "run.duration=60", "--run", run_name, "--serve",
             "127.0.0.1:0", "--out", out},
            out + ".log");
  ASSERT_TRUE(qcar::testing::eventually([&] { return read_file(out + ".log").find("http://") != std::string::npos; },
                                        30))
      << read_file(out + ".log");
  const int watcher = qcar::testing::find_process("qcar watch", run_name);
  ASSERT_GT(watcher, 0) << "no watcher of run " << run_name;
  run.kill_all(SIGKILL);
  run.stop_all(1);
  EXPECT_TRUE(qcar::testing::eventually([&] { return kill(watcher, 0) != 0; }, 2 * qcar::testing::time_scale()))
      << "the watcher (pid " << watcher << ") outlived its qcar run";
  // The participants leave once the orchestrator's lease ends; not this test's subject.
  sh("pkill -KILL -f -- '--run " + run_name + " ' || true", 10);
}

}  // namespace

namespace {

// ---- 3 and 14. A run configuration that qcar watch cannot follow ---------------

// A stranger's configuration whose scenario is not TOML, and one of another
// wire protocol: the watcher skips each, naming why, and goes on waiting for
// the run (it exited 2 on the first, and followed the second).
TEST(Watch, AConfigurationItCannotFollowIsSkippedAndNamed) {
  for (const std::string mode : {"badconfig", "protocol2"}) {
    const std::string run_name = "r4-watch-" + mode + "-" + std::to_string(getpid());
    const std::string log = fresh_dir("watch_" + mode) + "/rogue.log";
    qcar::ChildProcesses rogue;
    rogue.spawn("qcar_rogue", kBin + "/qcar_rogue", {"--run", run_name, "--mode", mode, "--seconds", "20"}, log);
    ASSERT_TRUE(qcar::testing::eventually([&] { return read_file(log).find("published") != std::string::npos; }, 20))
        << read_file(log);
    const Result r = qcar("watch --run " + run_name + " --timeout 3 --interval 1", 30);
    EXPECT_EQ(r.exit_code, 1) << mode << ":\n" << r.output;
    EXPECT_TRUE(output_has(r, "skipped a configuration of run '" + run_name + "' that this qcar cannot read")) << r.output;
    EXPECT_TRUE(output_has(r, mode == "badconfig" ? "run configuration" : "speaks wire protocol 2")) << r.output;
    EXPECT_TRUE(output_has(r, "no run '" + run_name + "' appeared")) << r.output;
    rogue.stop_all(0.5);
  }
}

}  // namespace

namespace {

// ---- 5. A stray participant cannot break a run --------------------------------

// A second qcar-controller, started 1.5 s into a healthy real-time run:
// the run goes on to its end, and the late one is refused itself.
TEST(StrayParticipant, ALateSecondControllerIsRefusedAndTheRunGoesOn) {
  const std::string out = fresh_dir("late_duplicate") + "/o";
  const std::string run_name = "r4-late-" + std::to_string(getpid());
  qcar::ChildProcesses run;
  run.spawn("qcar", kBin + "/qcar",
            {"run", kPaper, "--set", "run.pacing=realtime", "--set", "run.duration=4", "--run", run_name, "--out", out},
            out + ".log");
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  qcar::ChildProcesses late;
  late.spawn("late", kBin + "/qcar-controller", {"--run", run_name, "--config-timeout", "10"}, out + "-late.log");
  ASSERT_TRUE(late.wait_for_exit(20)) << read_file(out + "-late.log");
  EXPECT_NE(late.exit_code("late"), 0);
  EXPECT_NE(read_file(out + "-late.log").find("after it had started"), std::string::npos) << read_file(out + "-late.log");
  ASSERT_TRUE(run.wait_for_exit(30)) << read_file(out + ".log");
  EXPECT_EQ(run.exit_code("qcar"), 0) << read_file(out + ".log");
  const nlohmann::json s = summary_of(out);
  EXPECT_TRUE(s["complete"].get<bool>()) << s["error"];
}

// A stranger's ERROR status for a role the run does not have is ignored and
// counted, as a stranger's samples are (it aborted an unsecured run).
TEST(StrayParticipant, AStrangersErrorStatusOfAnotherRoleIsIgnoredAndCounted) {
  const std::string out = fresh_dir("stray_error") + "/o";
  const std::string run_name = "r4-stray-" + std::to_string(getpid());
  qcar::ChildProcesses rogue;
  rogue.spawn("qcar_rogue", kBin + "/qcar_rogue", {"--run", run_name, "--mode", "strayerror", "--seconds", "15"},
              out + "-rogue.log");
  const Result r = qcar("run " + kPaper + " --set run.pacing=realtime --set run.duration=2 --run " + run_name +
                            " --out " + out,
                        60);
  rogue.stop_all(0.5);
  ASSERT_NE(read_file(out + "-rogue.log").find("published an ERROR status"), std::string::npos)
      << read_file(out + "-rogue.log");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json s = summary_of(out);
  EXPECT_TRUE(s["complete"].get<bool>()) << s["error"];
  EXPECT_GE(s["transport"]["rejected_samples"]["unexpected"].get<int>(), 1) << s["transport"]["rejected_samples"];
}

}  // namespace
