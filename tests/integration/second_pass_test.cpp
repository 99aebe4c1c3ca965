// Issue #17 (the second hostile pass): the defects that need real
// processes over real DDS on loopback. Every command is bounded by a timeout.
#include <gtest/gtest.h>

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "command_helpers.hpp"
#include "common/child_processes.hpp"

namespace {

namespace fs = std::filesystem;
using Result = qcar::testing::CommandResult;
using qcar::testing::read_file;

const std::string kBin = QCAR_BIN_DIR;

Result sh(const std::string& command, int timeout_s = 60) { return qcar::testing::run_command(command, timeout_s); }

std::string fresh_dir(const std::string& name) {
  const std::string d = ::testing::TempDir() + "/qcar_pass2_" + name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// `command` run from folder `d` (timeout runs a program, not a shell's cd).
std::string in_folder(const std::string& d, const std::string& command) {
  return "bash -c 'cd " + d + " && " + command + "'";
}

void write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

// A scenario in D/scn whose road and both traces are relative to it, and an
// empty D/elsewhere to run from: nothing there has those names.
std::string relative_scenario(const std::string& d, const std::string& extra = "") {
  fs::create_directories(d + "/scn");
  fs::create_directories(d + "/elsewhere");
  write(d + "/scn/plain.csv", "0,0\n10,0.05\n20,0\n");
  write(d + "/scn/sensor.csv", "0.001\n0.003\n0.002\n");
  write(d + "/scn/command.csv", "delay,weight\n0.001,1\n0.004,3\n");
  write(d + "/scn/s.toml",
        "[run]\nduration = 1.0\n" + extra +
            "[road]\ntype = \"csv\"\nfile = \"plain.csv\"\n"
            "[network.sensor]\ntrace = \"sensor.csv\"\n"
            "[network.command]\ntrace = \"command.csv\"\ntrace_mode = \"histogram\"\n");
  return "../scn/s.toml";  // from D/elsewhere
}

// ---- 1. Relative data files reach every participant -----------------------

TEST(RelativeDataFiles, ARunFromAnotherFolderReadsTheScenariosFilesAndEqualsSimulate) {
  const std::string d = fresh_dir("relative_run");
  const std::string scenario = relative_scenario(d);
  const Result sim = sh(in_folder(d + "/elsewhere", kBin + "/qcar simulate " + scenario + " --out ../sim"));
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  const Result run = sh(in_folder(d + "/elsewhere", kBin + "/qcar run " + scenario + " --out ../run"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const std::string a = read_file(d + "/sim/timeseries.csv");
  ASSERT_GT(a.size(), 1000u);
  EXPECT_TRUE(a == read_file(d + "/run/timeseries.csv")) << "timeseries.csv differs between simulate and run";
  const auto summary = nlohmann::json::parse(read_file(d + "/run/summary.json"));
  EXPECT_GT(summary["delay"]["network"]["sensor"]["applied"]["mean"].get<double>(), 0.0);
}

TEST(RelativeDataFiles, ADistributedSweepOfSuchAScenarioRunsEveryRun) {
  const std::string d = fresh_dir("relative_sweep");
  const std::string scenario = relative_scenario(d);
  const Result sweep = sh(in_folder(d + "/elsewhere", kBin + "/qcar sweep " + scenario +
                                                         " --vary vehicle.speed=10,20 --distributed --out ../sweep"));
  ASSERT_EQ(sweep.exit_code, 0) << sweep.output;
  const std::string csv = read_file(d + "/sweep/sweep.csv");
  EXPECT_EQ(csv.find("failed"), std::string::npos) << csv;
}

TEST(RelativeDataFiles, AFailedRunPrintsNoMetricsForRowsItNeverRecorded) {
  const std::string d = fresh_dir("no_rows");
  fs::create_directories(d + "/scn");
  // Attached, with nobody to attach: the run ends before its first row.
  write(d + "/scn/s.toml", "[run]\nduration = 1.0\n");
  const Result run = sh(kBin + "/qcar run " + d + "/scn/s.toml --attach --run pass2-norows --discovery-timeout 0.5 --out " +
                        d + "/out");
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find("rows              0 of"), std::string::npos) << run.output;
  EXPECT_EQ(run.output.find("rms body acc      0 m/s^2"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("metrics           none"), std::string::npos) << run.output;
}

// ---- 6. Two participants of one role ----------------------------------------

TEST(DuplicateRole, ASecondControllerIsRefusedNamingBoth) {
  const std::string d = fresh_dir("duplicate_role");
  for (int attempt = 0; attempt < 3; ++attempt) {  // refused every time, not by luck of timing
    const std::string run = "pass2-dup-" + std::to_string(::getpid()) + "-" + std::to_string(attempt);
    qcar::ChildProcesses participants;
    for (const char* name : {"plant", "actuator", "controller", "controller2"}) {
      const std::string program = std::string("qcar-") + (std::string(name) == "controller2" ? "controller" : name);
      participants.spawn(name, kBin + "/" + program, {"--run", run, "--config-timeout", "20"},
                         d + "/" + name + std::to_string(attempt) + ".log");
    }
    const Result r = sh(kBin + "/qcar run " + std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml --attach --run " +
                            run + " --discovery-timeout 20 --out " + d + "/out" + std::to_string(attempt),
                        60);
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("two participants joined run '" + run + "' as the controller"), std::string::npos)
        << r.output;
    for (const char* name : {"controller", "controller2"})
      EXPECT_NE(r.output.find(" pid " + std::to_string(participants.pid(name))), std::string::npos)
          << name << ":\n" << r.output;
    EXPECT_NE(r.output.find("a run takes one per role"), std::string::npos) << r.output;
    participants.kill_all(SIGTERM);
  }
}

// ---- 8. After kill -9 of a participant, everyone leaves at once ---------------

struct QuickExitCase {
  const char* role;
  const char* record_batch;
};
void PrintTo(const QuickExitCase& c, std::ostream* os) { *os << c.role << " record_batch " << c.record_batch; }
class QuickExit : public ::testing::TestWithParam<QuickExitCase> {};

// The survivors are told why (the orchestrator's ACTION_END of an aborted
// run carries it) and leave without waiting on the dead peer, so qcar run
// exits within a fraction of a second, not after the 1 s lease.
TEST_P(QuickExit, AfterKillMinus9QcarRunExitsWithinHalfASecondAndTheSurvivorsAreToldWhy) {
  const QuickExitCase c = GetParam();
  const std::string d = fresh_dir(std::string("quick_") + c.role + c.record_batch);
  const std::string run = "pass2-quick-" + std::to_string(::getpid()) + "-" + std::string(c.role).substr(5) +
                          (std::string(c.record_batch) == "1" ? "-b1" : "");
  qcar::ChildProcesses orchestrator;
  orchestrator.spawn("qcar", kBin + "/qcar",
                     {"run", std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml", "--run", run, "--set",
                      "run.duration=600", "--set", "run.record_every=0", "--set",
                      std::string("run.record_batch=") + c.record_batch, "--progress", "0.05", "--out", d + "/out"},
                     d + "/qcar.log");
  const auto stepping = [&] { return read_file(d + "/qcar.log").find("progress:") != std::string::npos; };
  for (int i = 0; i < 1500 && !stepping(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_TRUE(stepping()) << read_file(d + "/qcar.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const int victim = qcar::testing::find_process(c.role, run);
  ASSERT_GT(victim, 0);
  const auto killed = std::chrono::steady_clock::now();
  ASSERT_EQ(::kill(victim, SIGKILL), 0);
  ASSERT_TRUE(orchestrator.wait_for_exit(10));
  const double exit_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - killed).count();
  std::printf("%s killed (record_batch %s): qcar run exited %.3f s later\n", c.role, c.record_batch, exit_s);
  ::testing::Test::RecordProperty("exit_after_kill_s", std::to_string(exit_s));
  EXPECT_EQ(orchestrator.exit_code("qcar"), 1) << read_file(d + "/qcar.log");
  EXPECT_LT(exit_s, 0.5 * qcar::testing::time_scale());
  for (const char* other : {"qcar-plant", "qcar-controller", "qcar-actuator"}) {
    if (std::string(other) == c.role) continue;
    const std::string log = read_file(d + "/out/logs/" + other + ".log");
    EXPECT_NE(log.find("the orchestrator aborted the run at step "), std::string::npos) << other << ": " << log;
    EXPECT_NE(log.find(std::string(c.role).substr(5)), std::string::npos) << other << " was not told which: " << log;
    EXPECT_EQ(log.find("the orchestrator disappeared"), std::string::npos) << other << ": " << log;
    EXPECT_EQ(qcar::testing::find_process(other, run), 0) << other << " is still running";
  }
}

INSTANTIATE_TEST_SUITE_P(Roles, QuickExit,
                         ::testing::Values(QuickExitCase{"qcar-plant", "-1"}, QuickExitCase{"qcar-controller", "-1"},
                                           QuickExitCase{"qcar-actuator", "-1"}, QuickExitCase{"qcar-controller", "1"}),
                         [](const auto& test) {
                           return std::string(test.param.role).substr(5) +
                                  (std::string(test.param.record_batch) == "1" ? "BatchOfOne" : "Batched");
                         });

// ---- 9. An orchestrator in teardown does not hold its run name ---------------

// The refusal of a name in use says how long to wait for it.
TEST(RunName, TheRefusalOfANameInUseSaysHowLongItMayStayTaken) {
  const std::string d = fresh_dir("name_wait");
  const std::string run = "pass2-wait-" + std::to_string(::getpid());
  const std::string paper = std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml";
  qcar::ChildProcesses first;  // attached, with nobody to attach: it holds the name for 20 s
  first.spawn("A", kBin + "/qcar", {"run", paper, "--attach", "--run", run, "--discovery-timeout", "20", "--out", d + "/a"},
              d + "/a.log");
  // Its configuration is out once it says what it waits for.
  const auto waiting = [&] { return read_file(d + "/a.log").find("qcar: waiting up to 20 s") != std::string::npos; };
  for (int i = 0; i < 1500 && !waiting(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_TRUE(waiting()) << read_file(d + "/a.log");
  const Result b = sh(kBin + "/qcar run " + paper + " --run " + run + " --set run.duration=0.2 --out " + d + "/b", 60);
  EXPECT_EQ(b.exit_code, 1) << b.output << "\nA:\n" << read_file(d + "/a.log");
  EXPECT_NE(b.output.find("another orchestrator is already running run '" + run + "'"), std::string::npos) << b.output;
  EXPECT_NE(b.output.find("or wait: an orchestrator gives its name up as its run ends, within 5 s of it even if its "
                          "teardown hangs, and within its lease (1 s) if it dies"),
            std::string::npos)
      << b.output;
  first.kill_all(SIGTERM);
}

// Participants already waiting are ready within milliseconds of an attached
// orchestrator's configuration, sooner than it can be sure to have heard
// another orchestrator under the name: the run still waits for that.
TEST(RunName, AnOrchestratorListensForTheNameBeforeItsRunStarts) {
  const std::string d = fresh_dir("name_listen");
  const std::string run = "pass2-listen-" + std::to_string(::getpid());
  qcar::ChildProcesses participants;
  for (const char* program : {"qcar-plant", "qcar-controller", "qcar-actuator"})
    participants.spawn(program, kBin + "/" + program, {"--run", run, "--config-timeout", "30"},
                       d + "/" + program + ".log");
  for (const char* program : {"qcar-plant", "qcar-controller", "qcar-actuator"})
    for (int i = 0; i < 500 && qcar::testing::find_process(program, run) == 0; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // their DDS participants are up
  const Result r = sh(kBin + "/qcar run " + std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml --attach --run " +
                          run + " --set run.duration=0.2 --out " + d + "/out",
                      60);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto summary = nlohmann::json::parse(read_file(d + "/out/summary.json"));
  ASSERT_TRUE(summary["transport"]["start_up_s"].is_number()) << summary["transport"].dump();
  EXPECT_GE(summary["transport"]["start_up_s"].get<double>(), 0.3);
  EXPECT_GE(r.seconds, 0.3);
  participants.stop_all(5.0);
}

// The name is given up before the rest of the teardown.

// Run A loses its plant (stopped: its lease runs out), and its teardown then
// waits for the stopped process (grace, SIGTERM, grace, SIGKILL: about 2 s).
// Run B of the same name starts meanwhile and runs.
TEST(RunName, AFinishedRunInItsTeardownDoesNotHoldTheName) {
  const std::string d = fresh_dir("name_in_teardown");
  const std::string run = "pass2-teardown-" + std::to_string(::getpid());
  const std::string paper = std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml";
  qcar::ChildProcesses a;
  a.spawn("A", kBin + "/qcar",
          {"run", paper, "--run", run, "--set", "run.duration=600", "--set", "run.record_every=0", "--progress",
           "0.05", "--out", d + "/a"},
          d + "/a.log");
  const auto stepping = [&] { return read_file(d + "/a.log").find("progress:") != std::string::npos; };
  for (int i = 0; i < 1500 && !stepping(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_TRUE(stepping()) << read_file(d + "/a.log");
  const int plant = qcar::testing::find_process("qcar-plant", run);
  ASSERT_GT(plant, 0);
  ASSERT_EQ(::kill(plant, SIGSTOP), 0);
  const auto failed = [&] {
    try {
      const auto error = nlohmann::json::parse(read_file(d + "/a/summary.json"))["error"];
      return error.is_string() && error.get<std::string>().find("lost the plant") != std::string::npos;
    } catch (const std::exception&) {
      return false;
    }
  };
  for (int i = 0; i < 2000 && !failed(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_TRUE(failed()) << read_file(d + "/a.log");
  ASSERT_FALSE(a.wait_for_exit(0.0)) << "A must still be in its teardown";
  const Result b = sh(kBin + "/qcar run " + paper + " --run " + run + " --set run.duration=0.2 --out " + d + "/b", 60);
  EXPECT_EQ(b.exit_code, 0) << b.output;
  EXPECT_EQ(b.output.find("another orchestrator is already running"), std::string::npos) << b.output;
  ::kill(plant, SIGCONT);
  a.wait_for_exit(10);
}

// ---- 10. A link latency with no sample is "none" ----------------------------

TEST(LatencyPrintout, ALinkWithNoSampleSaysNoneNotMinusZero) {
  const std::string d = fresh_dir("latency_none");
  const Result run = sh(kBin + "/qcar run " + std::string(QCAR_SOURCE_DIR) +
                        "/scenarios/paper.toml --set run.duration=0.001 --set network.sensor.delay=0.002 "
                        "--set network.command.delay=0.002 --out " + d + "/out");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_EQ(run.output.find("-0.0 us"), std::string::npos) << run.output;
  // Both links deliver nothing within 2 rows: every input_step is -1.
  for (const char* link : {"sensor", "command"}) {
    const std::string padded = (std::string(link) + "        ").substr(0, 8);  // as printed: %-8s
    EXPECT_NE(run.output.find(padded + " latency  none (no sample carried an input)"), std::string::npos)
        << run.output;
    const auto summary = nlohmann::json::parse(read_file(d + "/out/summary.json"));
    EXPECT_EQ(summary["transport"]["latency_us"][link]["samples"].get<int>(), 0) << link;
    EXPECT_TRUE(summary["transport"]["latency_us"][link]["median"].is_null()) << link;
  }
}

}  // namespace
