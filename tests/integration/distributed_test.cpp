// Real processes over real DDS on loopback (the compiled-in configuration):
// the distributed run against the in-process one, attach mode, concurrent
// runs and failures. Every process is bounded by a timeout.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <thread>

#include "command_helpers.hpp"
#include "common/child_processes.hpp"
#include "dds/config.hpp"
#include "dds/entities.hpp"
#include "dds/roles.hpp"
#include "qcar.h"

namespace {

const std::string kBin = QCAR_BIN_DIR;
const std::string kPaper = std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml";

using Result = qcar::testing::CommandResult;

// Every command runs under `timeout`, so that no test can hang.
Result sh(const std::string& command) { return qcar::testing::run_command(command, 60); }

std::string read(const std::string& path) { return qcar::testing::read_file(path); }

std::string dir(const std::string& name) { return ::testing::TempDir() + "/qcar_it_" + name; }

// The deterministic part of a summary: everything but the wall-clock sections.
nlohmann::json deterministic(const std::string& out) {
  auto j = nlohmann::json::parse(read(out + "/summary.json"));
  j.erase("participants");
  j.erase("transport");
  return j;
}

void expect_distributed_equals_in_process(const std::string& name, const std::string& sets) {
  const Result sim = sh(kBin + "/qcar simulate " + kPaper + " " + sets + " --out " + dir(name + "_sim"));
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  const Result run = sh(kBin + "/qcar run " + kPaper + " " + sets + " --out " + dir(name + "_dds"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const std::string a = read(dir(name + "_sim") + "/timeseries.csv");
  const std::string b = read(dir(name + "_dds") + "/timeseries.csv");
  ASSERT_GT(a.size(), 1000u);
  EXPECT_TRUE(a == b) << "timeseries.csv differs between qcar simulate and qcar run";
  EXPECT_EQ(deterministic(dir(name + "_sim")), deterministic(dir(name + "_dds")));
  const auto summary = nlohmann::json::parse(read(dir(name + "_dds") + "/summary.json"));
  EXPECT_EQ(summary["participants"].size(), 3u);
  // Where the start went: each participant heard, then ready, by the run's start.
  const double start_up = summary["transport"]["start_up_s"].get<double>();
  for (const auto& p : summary["participants"]) {
    EXPECT_GT(p["pid"].get<int>(), 0);
    EXPECT_EQ(p["guid"].get<std::string>().size(), 32u);
    EXPECT_GT(p["joined_s"].get<double>(), 0.0) << p.dump();
    EXPECT_LE(p["joined_s"].get<double>(), p["ready_s"].get<double>()) << p.dump();
    EXPECT_LE(p["ready_s"].get<double>(), start_up) << p.dump();
  }
  EXPECT_GE(summary["transport"]["teardown_s"].get<double>(), 0.0);
  EXPECT_GT(summary["transport"]["latency_us"]["sensor"]["samples"].get<int>(), 0);
  EXPECT_GT(summary["transport"]["wall_time_per_step_us"].get<double>(), 0.0);
}

TEST(Distributed, PassiveEqualsInProcess) { expect_distributed_equals_in_process("passive", "--set controller.type=passive"); }

TEST(Distributed, SfcWithoutDelayEqualsInProcess) {
  expect_distributed_equals_in_process("sfc0", "--set controller.type=sfc --set actuator.delay=0");
}

TEST(Distributed, DivergingSfcEqualsInProcess) {
  // abort_above makes the unstable loop stop inside the run.
  expect_distributed_equals_in_process("sfc35", "--set controller.type=sfc --set run.abort_above=0.2");
  EXPECT_TRUE(deterministic(dir("sfc35_dds"))["diverged"].get<bool>());
}

TEST(Distributed, DbcEqualsInProcess) { expect_distributed_equals_in_process("dbc35", "--set controller.type=dbc"); }

TEST(Distributed, DbcWithTheRoadEstimateEqualsInProcess) {
  expect_distributed_equals_in_process("dbc35_estimate",
                                       "--set controller.road=estimate --set road.type=step --set road.height=0.05");
}

// The road preview crosses the wire on its own topic (qcar_road_preview),
// ahead of the lockstep.
TEST(Distributed, DbcWithTheRoadPreviewEqualsInProcess) {
  expect_distributed_equals_in_process("dbc35_preview",
                                       "--set controller.road=preview --set road.type=step --set road.height=0.05");
}

TEST(Distributed, DbcWithAShortPreviewOverADelayedJitteredSensorLinkEqualsInProcess) {
  expect_distributed_equals_in_process(
      "dbc35_preview_link",
      "--set controller.road=preview --set controller.preview=0.02 --set network.sensor.delay=0.002 "
      "--set network.sensor.jitter=exponential --set network.sensor.jitter_mean=0.002 --set run.duration=1.5");
}

TEST(Distributed, DbcWithTheRoadEstimateOverADelayedJitteredSensorLinkEqualsInProcess) {
  expect_distributed_equals_in_process(
      "dbc35_estimate_link",
      "--set controller.road=estimate --set network.sensor.delay=0.002 --set network.sensor.jitter=exponential "
      "--set network.sensor.jitter_mean=0.002 --set run.duration=1.5");
}

// A 2 ms sensor link that the model leaves out (issue #18): the raw road
// estimate diverged within 1.4 s; the estimate stays stable, the whole run,
// over DDS byte for byte as in process.
TEST(Distributed, DbcWithTheRoadEstimateStaysStableOverA2msSensorLinkAndEqualsInProcess) {
  expect_distributed_equals_in_process("dbc35_estimate_sensor2ms",
                                       "--set controller.road=estimate --set network.sensor.delay=0.002");
  const auto summary = deterministic(dir("dbc35_estimate_sensor2ms_dds"));
  EXPECT_FALSE(summary["diverged"].get<bool>());
  EXPECT_EQ(summary["rows"].get<int>(), summary["steps"].get<int>() + 1);
  EXPECT_TRUE(summary["stability"]["stable"].get<bool>());
  EXPECT_EQ(summary["road_estimator"]["name"], "estimate");
  EXPECT_LT(summary["metrics"]["rms_body_acc"].get<double>(), 0.6);
}

TEST(Distributed, ExactPlantIntegratorEqualsInProcess) {
  expect_distributed_equals_in_process("dbcexact", "--set plant.integrator=exact");
}

// The participants write from Cyclone's receive thread, so a write must not
// block there: with a tiny writer history they hold writes back instead,
// and the run is still the in-process one, byte for byte.
TEST(Distributed, FullWriterHistoryHoldsWritesBackAndEqualsInProcess) {
  const std::string sets = " --set run.duration=1 --set run.record_every=1";
  const Result sim = sh(kBin + "/qcar simulate " + kPaper + sets + " --out " + dir("tinywhc_sim"));
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  const Result run = sh(kBin + "/qcar run " + kPaper + sets + " --dds-config " + std::string(QCAR_SOURCE_DIR) +
                        "/tests/integration/cyclonedds-tiny-history.xml --out " + dir("tinywhc_dds"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(read(dir("tinywhc_sim") + "/timeseries.csv") == read(dir("tinywhc_dds") + "/timeseries.csv"));
  const auto summary = nlohmann::json::parse(read(dir("tinywhc_dds") + "/summary.json"));
  int holding = 0;
  for (const auto& p : summary["participants"])
    if (p.contains("counts") && p["counts"].value("held_back", 0) > 0) ++holding;
  EXPECT_GT(holding, 0) << "no participant found its writer history full: the test does not test that path";
}

TEST(Distributed, StrictLockstepWithoutLookaheadEqualsInProcess) {
  expect_distributed_equals_in_process("nolookahead", "--set run.lookahead=0 --set run.duration=1");
}

TEST(Distributed, DbcOdePredictorEqualsInProcess) {
  expect_distributed_equals_in_process("dbcode", "--set controller.predictor=ode --set run.duration=1");
}

TEST(Distributed, InjectedDelayJitterAndLossEqualInProcess) {
  // Zero deliveries (-1), held samples and out-of-order arrivals all cross the wire.
  expect_distributed_equals_in_process(
      "network",
      "--set network.sensor.jitter=exponential --set network.sensor.jitter_mean=0.003 "
      "--set network.sensor.loss=bernoulli --set network.sensor.loss_probability=0.2 "
      "--set network.sensor.out_of_order=use --set network.command.delay=0.004 "
      "--set network.command.loss=gilbert_elliott --set network.command.ge_good_to_bad=0.05 "
      "--set network.command.on_missing=zero --set run.duration=1.5");
}

std::string unique_run(const std::string& what) { return what + "-" + std::to_string(getpid()); }

// pid of the process whose command line is `program ... --run RUN ...`; 0 when none.
using qcar::testing::find_process;

// A 600 s attached run of `run` in the background (stopped by the test),
// its log in `log`.
void spawn_long_attached_run(qcar::ChildProcesses& orchestrator, const std::string& run, const std::string& out,
                             const std::string& log) {
  orchestrator.spawn("qcar", kBin + "/qcar",
                     {"run", kPaper, "--attach", "--run", run, "--set", "run.duration=600", "--set",
                      "run.record_every=0", "--progress", "0.05", "--out", out},
                     log);
}

bool wait_for_text(const std::string& path, const std::string& text, double seconds);

// Starts participants of `run` by hand, as a user on other hosts would.
void start_participants(qcar::ChildProcesses& children, const std::string& run, std::vector<std::string> roles,
                        const std::string& logs, const std::string& config_timeout, const std::string& grant_timeout) {
  std::system(("mkdir -p " + logs).c_str());
  for (const auto& role : roles)
    children.spawn(role, kBin + "/" + role,
                   {"--run", run, "--config-timeout", config_timeout, "--grant-timeout", grant_timeout},
                   logs + "/" + role + ".log");
}

TEST(Distributed, AttachToParticipantsStartedSeparately) {
  const std::string run = unique_run("attach");
  qcar::ChildProcesses participants;
  start_participants(participants, run, {"qcar-plant", "qcar-controller", "qcar-actuator"}, dir("attach_logs"), "30",
                     "30");
  const Result r = sh(kBin + "/qcar run " + kPaper + " --attach --run " + run + " --out " + dir("attach"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  participants.stop_all(5.0);
  EXPECT_NO_THROW(participants.check_failures()) << "the participants must exit 0 after the run";
  const Result sim = sh(kBin + "/qcar simulate " + kPaper + " --out " + dir("attach_sim"));
  ASSERT_EQ(sim.exit_code, 0);
  EXPECT_TRUE(read(dir("attach") + "/timeseries.csv") == read(dir("attach_sim") + "/timeseries.csv"));
}

// Eight runs at once in one domain, each with its own scenario: each
// equals the same scenario run alone (in process, one after another).
TEST(Distributed, EightConcurrentRunsEqualTheSameRunsOneByOne) {
  const char* controllers[] = {"passive", "sfc", "dbc"};
  // 32 processes start at once: here their start-ups took up to 2.4 s in
  // the Release build and 8.3 s under ASan (summary.json's start_up_s),
  // against the default discovery timeout of 10 s (CI's ASan suite: one run
  // timed out). The timeout guards; it is not what the test tests.
  const std::string discovery = " --discovery-timeout " + std::to_string(10 * qcar::testing::time_scale());
  std::vector<std::string> sets;
  for (int i = 0; i < 8; ++i)
    sets.push_back(std::string("--set run.duration=0.5 --set controller.type=") + controllers[i % 3] +
                   " --set actuator.delay=" + std::to_string(0.030 + 0.001 * i).substr(0, 5));
  std::vector<Result> runs(sets.size());
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < sets.size(); ++i)
    threads.emplace_back([&, i] {
      runs[i] =
          sh(kBin + "/qcar run " + kPaper + " " + sets[i] + discovery + " --out " + dir("eight_" + std::to_string(i)));
    });
  for (auto& t : threads) t.join();
  for (std::size_t i = 0; i < sets.size(); ++i) {
    ASSERT_EQ(runs[i].exit_code, 0) << sets[i] << "\n" << runs[i].output;
    const std::string alone = dir("eight_alone_" + std::to_string(i));
    ASSERT_EQ(sh(kBin + "/qcar simulate " + kPaper + " " + sets[i] + " --out " + alone).exit_code, 0);
    EXPECT_TRUE(read(dir("eight_" + std::to_string(i)) + "/timeseries.csv") == read(alone + "/timeseries.csv"))
        << "run " << i << " (" << sets[i] << ") differs from the same run alone";
    EXPECT_EQ(deterministic(dir("eight_" + std::to_string(i))), deterministic(alone)) << sets[i];
  }
}

// A participant left over from an earlier run of the same name (here: one
// that hung, SIGSTOP, and wakes up while the next run starts) cannot join
// the new run or change its result.
TEST(Distributed, AStaleParticipantOfAnEarlierRunNeitherJoinsNorDisturbs) {
  const std::string run = unique_run("stale");
  qcar::ChildProcesses earlier;
  start_participants(earlier, run, {"qcar-plant", "qcar-controller", "qcar-actuator"}, dir("stale_earlier"), "30",
                     "30");
  qcar::ChildProcesses first;
  spawn_long_attached_run(first, run, dir("stale_first"), dir("stale_first.log"));
  // Until it steps (under ASan its start took more than the 1.5 s slept here
  // before: the controller was stopped before the run began, and the run
  // waited out its discovery timeout instead of losing it).
  ASSERT_TRUE(wait_for_text(dir("stale_first.log"), "progress:", 30)) << read(dir("stale_first.log"));
  const pid_t stale = find_process("qcar-controller", run);
  ASSERT_GT(stale, 0);
  ASSERT_EQ(kill(stale, SIGSTOP), 0);
  first.stop_all(10.0);  // the first run aborts: it lost its controller
  EXPECT_EQ(first.exit_code("qcar"), 1);

  qcar::ChildProcesses fresh;
  start_participants(fresh, run, {"qcar-plant", "qcar-controller", "qcar-actuator"}, dir("stale_fresh"), "30", "30");
  kill(stale, SIGCONT);  // wakes while the new run discovers its participants
  const Result r = sh(kBin + "/qcar run " + kPaper + " --attach --run " + run + " --out " + dir("stale_second"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  fresh.stop_all(5.0);
  earlier.stop_all(5.0);
  const Result sim = sh(kBin + "/qcar simulate " + kPaper + " --out " + dir("stale_sim"));
  ASSERT_EQ(sim.exit_code, 0);
  EXPECT_TRUE(read(dir("stale_second") + "/timeseries.csv") == read(dir("stale_sim") + "/timeseries.csv"));
  const auto summary = nlohmann::json::parse(read(dir("stale_second") + "/summary.json"));
  for (const auto& p : summary["participants"]) EXPECT_NE(p["pid"].get<int>(), stale) << "the stale one joined";
}

// A participant that is alive but silent (it never discovered the
// orchestrator) is described by its pid and the tail of its log.
TEST(Distributed, ARunningButSilentChildIsDescribedWithItsLog) {
  qcar::ChildProcesses children;
  const std::string log = dir("silent_child.log");
  children.spawn("qcar-controller", "/bin/sh", {"-c", "echo still waiting for the run configuration; exec sleep 30"},
                 log);
  std::string text;
  for (int i = 0; i < 200 && text.find("still waiting") == std::string::npos; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    text = children.describe_running(4);
  }
  EXPECT_NE(text.find("qcar-controller (pid "), std::string::npos) << text;
  EXPECT_NE(text.find("is still running; its log " + log), std::string::npos) << text;
  EXPECT_NE(text.find("| still waiting for the run configuration"), std::string::npos) << text;
  children.stop_all(0.1);
  EXPECT_EQ(children.describe_running(4), "");
}

TEST(Distributed, MissingParticipantFailsWithinTheDiscoveryTimeoutNamingIt) {
  const std::string run = unique_run("missing");
  qcar::ChildProcesses participants;
  start_participants(participants, run, {"qcar-plant", "qcar-actuator"}, dir("missing_logs"), "20", "20");
  const Result r = sh(kBin + "/qcar run " + kPaper + " --attach --run " + run + " --discovery-timeout 2 --out " +
                      dir("missing"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("qcar-controller (never seen)"), std::string::npos) << r.output;
  // Each participant that joined says what it waits for; the plant's
  // consumer is the missing controller.
  EXPECT_NE(r.output.find("qcar-plant (joined, waiting for qcar-controller to read our qcar_sensor)"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("qcar-actuator (joined, waiting for "), std::string::npos) << r.output;
  EXPECT_LT(r.seconds, 10.0);
  const auto summary = nlohmann::json::parse(read(dir("missing") + "/summary.json"));
  EXPECT_FALSE(summary["complete"].get<bool>());
  // The orchestrator left: the participants must leave by themselves, with an error.
  participants.stop_all(8.0);
  EXPECT_THROW(participants.check_failures(), std::runtime_error);
}

TEST(Distributed, ParticipantsExitWhenTheOrchestratorIsKilled) {
  const std::string run = unique_run("orphan");
  qcar::ChildProcesses participants;
  start_participants(participants, run, {"qcar-plant", "qcar-controller", "qcar-actuator"}, dir("orphan_logs"), "30",
                     "60");
  qcar::ChildProcesses orchestrator;
  spawn_long_attached_run(orchestrator, run, dir("orphan"), dir("orphan_logs") + "/qcar.log");
  // Let the run get going, then kill the orchestrator without warning.
  std::this_thread::sleep_for(std::chrono::seconds(2));
  const auto killed = std::chrono::steady_clock::now();
  orchestrator.kill_all(SIGKILL);
  participants.stop_all(6.0);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - killed).count();
  EXPECT_LT(seconds, 6.0) << "participants must notice the orchestrator is gone within a few seconds";
  EXPECT_THROW(participants.check_failures(), std::runtime_error) << "an orphaned participant exits with an error";
  EXPECT_NE(qcar::tail_of_file(dir("orphan_logs") + "/qcar-plant.log", 3).find("orchestrator"), std::string::npos);
}

// An orchestrator that dies after its participants joined, but before
// their grant readers heard it (here a stand-in that never had a grant
// writer): they leave once it has gone, not at their config-timeout (30 s;
// before, the participant library's tests waited it out when a run failed
// at its start).
TEST(Distributed, AParticipantLeavesWhenItsOrchestratorVanishesBeforeItsGrantsMatch) {
  const std::string run = unique_run("vanish");
  qcar::ChildProcesses orchestrator, plant;
  orchestrator.spawn("qcar_rogue", kBin + "/qcar_rogue",
                     {"--run", run, "--mode", "vanish", "--scenario", kPaper, "--seconds", "30"},
                     dir("vanish_rogue.log"));
  start_participants(plant, run, {"qcar-plant"}, dir("vanish_logs"), "30", "30");
  const std::string log = dir("vanish_logs") + "/qcar-plant.log";
  ASSERT_TRUE(wait_for_text(log, "joined run", 10 * qcar::testing::time_scale())) << read(log);
  ASSERT_TRUE(orchestrator.wait_for_exit(10 * qcar::testing::time_scale()));  // it leaves once the plant joined
  ASSERT_EQ(orchestrator.exit_code("qcar_rogue"), 0) << read(dir("vanish_rogue.log"));
  const auto gone = std::chrono::steady_clock::now();
  ASSERT_TRUE(plant.wait_for_exit(3 * qcar::testing::time_scale())) << "still waiting:\n" << read(log);
  const double after_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - gone).count();
  EXPECT_EQ(plant.exit_code("qcar-plant"), 1) << read(log);
  EXPECT_NE(read(log).find("the orchestrator disappeared"), std::string::npos) << read(log);
  std::printf("the plant left %.2f s after its orchestrator\n", after_s);
}

// Whether `text` appears in the file at `path` within `seconds`.
bool wait_for_text(const std::string& path, const std::string& text, double seconds) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < until) {
    if (read(path).find(text) != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

struct KillCase {
  const char* role;  // qcar-plant, qcar-controller, qcar-actuator
  bool attach;       // started by hand: only DDS can tell the orchestrator
};

void PrintTo(const KillCase& k, std::ostream* os) { *os << k.role << (k.attach ? " attached" : " spawned"); }

class DistributedKill : public ::testing::TestWithParam<KillCase> {};

// SIGKILL of one participant at a random moment of a long run: the
// orchestrator names it and the step within 2 s, keeps what it recorded,
// and the other participants leave by themselves.
TEST_P(DistributedKill, IsNamedWithTheStepWithinTwoSecondsAndTheRestIsKept) {
  const KillCase k = GetParam();
  const std::string name = std::string("kill_") + k.role + (k.attach ? "_attached" : "");
  const std::string run = unique_run(name);
  const std::string out = dir(name);
  std::system(("rm -rf " + out + " && mkdir -p " + out).c_str());
  qcar::ChildProcesses participants;
  if (k.attach)
    start_participants(participants, run, {"qcar-plant", "qcar-controller", "qcar-actuator"}, out + "_logs", "30",
                       "60");
  qcar::ChildProcesses orchestrator;
  std::vector<std::string> args = {"run", kPaper, "--run", run, "--set", "run.duration=600", "--set",
                                   "run.record_every=10", "--progress", "0.05", "--out", out};
  if (k.attach) args.push_back("--attach");
  orchestrator.spawn("qcar", kBin + "/qcar", args, out + "_qcar.log");
  // A random moment 0-1.2 s after the run has started stepping (its first
  // progress line): the discovery's own time varies (beyond 0.9 s once
  // under the sanitizers), and the 600 s run is still going long after.
  ASSERT_TRUE(wait_for_text(out + "_qcar.log", "progress:", 30.0)) << qcar::tail_of_file(out + "_qcar.log", 20);
  std::random_device device;
  const int after_ms = static_cast<int>(device() % 1200);
  std::this_thread::sleep_for(std::chrono::milliseconds(after_ms));
  const pid_t victim = find_process(k.role, run);
  ASSERT_GT(victim, 0) << "no " << k.role << " for run " << run;
  const auto killed = std::chrono::steady_clock::now();
  ASSERT_EQ(kill(victim, SIGKILL), 0);
  orchestrator.stop_all(10.0);
  const double detect_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - killed).count();
  std::printf("%s killed %d ms after the first step: qcar run exited %.3f s later\n", k.role, after_ms, detect_s);
  ::testing::Test::RecordProperty("time_to_detect_s", std::to_string(detect_s));
  EXPECT_LT(detect_s, 2.0 * qcar::testing::time_scale());
  EXPECT_EQ(orchestrator.exit_code("qcar"), 1) << qcar::tail_of_file(out + "_qcar.log", 20);
  const auto summary = nlohmann::json::parse(read(out + "/summary.json"));
  EXPECT_FALSE(summary["complete"].get<bool>());
  const std::string error = summary["error"].get<std::string>();
  const std::string role = std::string(k.role).substr(5);
  EXPECT_NE(error.find(role), std::string::npos) << error;
  EXPECT_NE(error.find("at step " + std::to_string(summary["rows"].get<int>())), std::string::npos) << error;
  // Every row it completed is on disk (one in ten: run.record_every = 10).
  const int rows = summary["rows"].get<int>();
  EXPECT_GT(rows, 0);
  const std::string csv = read(out + "/timeseries.csv");
  EXPECT_GE(static_cast<int>(std::count(csv.begin(), csv.end(), '\n')) - 1, rows / 10);
  // The survivors leave by themselves, with an error.
  const auto left_by = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  for (const char* other : {"qcar-plant", "qcar-controller", "qcar-actuator"}) {
    while (find_process(other, run) != 0 && std::chrono::steady_clock::now() < left_by)
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    EXPECT_EQ(find_process(other, run), 0) << other << " is still running";
  }
}

INSTANTIATE_TEST_SUITE_P(Roles, DistributedKill,
                         ::testing::Values(KillCase{"qcar-plant", false}, KillCase{"qcar-controller", false},
                                           KillCase{"qcar-actuator", false}, KillCase{"qcar-controller", true}),
                         [](const auto& test) {
                           return std::string(test.param.role).substr(5) + (test.param.attach ? "Attached" : "Spawned");
                         });

// The intruder joins once the run steps (its progress lines show): its
// readers must not count as the protocol's readers at start-up, which
// checks matched counts, not identities (see the notes on issue #5).
// The intruded runs' simulated seconds: enough wall time for the intruder
// to be heard by every receiver. 30 s take about 1 s here, and stay well
// inside the 60 s bounds below under the sanitizers.
const std::string kIntrudedRunDuration = "30";

// The intruder starts first and waits for the run's configuration, so that
// it is discovered while the run starts: started once the run stepped, a
// run of 1 s was sometimes over before the actuator heard it. Start-up
// matches the protocol's participants by identity, so it does not count.
void start_intruder_and_run(qcar::ChildProcesses& orchestrator, qcar::ChildProcesses& rogue, const std::string& run,
                            const std::string& mode, const std::string& out, const std::string& duration) {
  rogue.spawn("qcar_rogue", kBin + "/qcar_rogue", {"--run", run, "--mode", mode, "--seconds", "60"},
              out + "_rogue.log");
  orchestrator.spawn("qcar", kBin + "/qcar",
                     {"run", kPaper, "--run", run, "--set", "run.duration=" + duration, "--progress", "0.05",
                      "--out", out},
                     out + "_qcar.log");
}

// An intruder in the run's partition answers every sample with another
// run's id, a step from the distant past, one far ahead and a duplicate:
// every receiver drops and counts them, and the result does not change.
TEST(Distributed, UntrustedSamplesAreDroppedCountedAndChangeNothing) {
  const std::string run = unique_run("untrusted");
  const std::string out = dir("untrusted");
  qcar::ChildProcesses orchestrator, rogue;
  start_intruder_and_run(orchestrator, rogue, run, "untrusted", out, kIntrudedRunDuration);
  orchestrator.stop_all(60.0);
  rogue.stop_all(5.0);
  ASSERT_EQ(orchestrator.exit_code("qcar"), 0) << read(out + "_qcar.log");
  const Result sim = sh(kBin + "/qcar simulate " + kPaper + " --set run.duration=" + kIntrudedRunDuration +
                         " --out " + dir("untrusted_sim"));
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  EXPECT_TRUE(read(out + "/timeseries.csv") == read(dir("untrusted_sim") + "/timeseries.csv"));
  const auto summary = nlohmann::json::parse(read(out + "/summary.json"));
  for (const auto& p : summary["participants"]) {
    if (p["name"] == "plant") continue;  // the rogue does not write applied forces
    // Inputs are pinned to the producer's writer (issue #12 A3): the
    // rogue's samples of this run are unexpected whatever their step.
    for (const char* reason : {"wrong_run", "unexpected"})
      EXPECT_GT(p["rejected_samples"][reason].get<int>(), 0) << p["name"] << " " << reason;
  }
  EXPECT_GT(summary["transport"]["rejected_samples"]["wrong_run"].get<int>(), 0);
  EXPECT_GT(summary["transport"]["rejected_samples"]["unexpected"].get<int>(), 0);
  std::printf("rejected by the controller: %s; by the orchestrator: %s\n",
              summary["participants"][1]["rejected_samples"].dump().c_str(),
              summary["transport"]["rejected_samples"].dump().c_str());
}

// A stranger's NaN force command for the next step, inside the lookahead
// window: the actuator takes inputs only from the controller's writer
// (issue #12 A3), so it is dropped and counted and the run is exact. (A
// non-finite value from a real producer ends the run naming it:
// SimulateAndRunStopAlikeOnANonFiniteCommand.)
TEST(Distributed, AStrangersNonFiniteSampleIsDroppedAndTheRunIsExact) {
  const std::string run = unique_run("nan");
  const std::string out = dir("nan");
  qcar::ChildProcesses orchestrator, rogue;
  start_intruder_and_run(orchestrator, rogue, run, "nan", out, kIntrudedRunDuration);
  orchestrator.stop_all(60.0);
  rogue.stop_all(5.0);
  ASSERT_EQ(orchestrator.exit_code("qcar"), 0) << read(out + "_qcar.log");
  const Result sim = sh(kBin + "/qcar simulate " + kPaper + " --set run.duration=" + kIntrudedRunDuration +
                         " --out " + dir("stranger_nan_sim"));
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  EXPECT_TRUE(read(out + "/timeseries.csv") == read(dir("stranger_nan_sim") + "/timeseries.csv"));
  const auto summary = nlohmann::json::parse(read(out + "/summary.json"));
  for (const auto& p : summary["participants"]) {
    if (p["name"] == "actuator") {
      EXPECT_GT(p["rejected_samples"]["unexpected"].get<int>(), 0);
    }
  }
}

// CVODE fails inside the plant process: the run ends with the plant's own
// message and the step, and what was recorded is kept.
TEST(Distributed, AParticipantsErrorAbortsTheRunWithItsMessageAndStep) {
  const std::string out = dir("plant_error");
  const Result r = sh(kBin + "/qcar run " + kPaper + " --set plant.max_internal_steps=1 --out " + out);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  const auto summary = nlohmann::json::parse(read(out + "/summary.json"));
  EXPECT_FALSE(summary["complete"].get<bool>());
  EXPECT_NE(summary["error"].get<std::string>().find("the plant reported an error at step 0: CVode failed"),
            std::string::npos)
      << summary["error"];
  EXPECT_LT(r.seconds, 10.0);
}

class DistributedSignal : public ::testing::TestWithParam<int> {};

TEST_P(DistributedSignal, StopsEveryProcessKeepsResultsAndExitsWith128PlusSignal) {
  const int sig = GetParam();
  const std::string out = dir("signal" + std::to_string(sig));
  const std::string run = unique_run("signal" + std::to_string(sig));
  qcar::ChildProcesses orchestrator;
  std::filesystem::remove_all(out);  // no timeseries.csv of an earlier run
  std::filesystem::create_directories(out);
  orchestrator.spawn("qcar", kBin + "/qcar",
                     {"run", kPaper, "--run", run, "--set", "run.duration=600", "--set", "run.record_every=100",
                      "--out", out},
                     out + "/qcar.log");
  // Until the lockstep has recorded a row: a fixed 1.5 s was not always
  // enough under stress-ng (CI on 8cf8969: 0 rows at SIGTERM).
  const auto lines_on_disk = [&] {
    std::ifstream in(out + "/timeseries.csv");
    return std::count(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>(), '\n');
  };
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (lines_on_disk() < 2 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  orchestrator.kill_all(sig);
  orchestrator.stop_all(10.0);
  EXPECT_EQ(orchestrator.exit_code("qcar"), 128 + sig) << qcar::tail_of_file(out + "/qcar.log", 20);
  const auto summary = nlohmann::json::parse(read(out + "/summary.json"));
  EXPECT_FALSE(summary["complete"].get<bool>());
  EXPECT_NE(summary["error"].get<std::string>().find("interrupted"), std::string::npos);
  EXPECT_GT(summary["rows"].get<int>(), 0);
  // Every participant it started is gone.
  // [-] keeps pgrep's own command line (and its shell's) from matching.
  const Result left = sh("pgrep -f -- '[-]-run " + run + " ' || true");
  EXPECT_EQ(left.output, "") << "participants still running";
}

INSTANTIATE_TEST_SUITE_P(Signals, DistributedSignal, ::testing::Values(SIGINT, SIGTERM, SIGHUP, SIGQUIT));

// Issue #12 D13: a command that is not a number stops qcar simulate as it
// stops qcar run: the same rows, the same message, and no NaN recorded.
// Six runs over DDS: the controller fails about 250 steps ahead of the rows
// (it runs ahead on its grants) and leaves at once. The rows before its step
// were lost in about one run of three (0 rows instead of 251), when the
// orchestrator saw it leave before it had taken its records.
TEST(Distributed, SimulateAndRunStopAlikeOnANonFiniteCommand) {
  const std::string gain = " --set 'controller.gain=[-1e308,-1e308,-1e308,-1e308]' --out ";
  const Result sim = sh(kBin + "/qcar simulate " + kPaper + gain + dir("nonfinite_sim"));
  EXPECT_EQ(sim.exit_code, 1) << sim.output;
  const auto error = [](const std::string& out) {
    return nlohmann::json::parse(read(out + "/summary.json"))["error"].get<std::string>();
  };
  // The step where the numbers overflow is floating-point detail (about 250).
  EXPECT_TRUE(std::regex_search(error(dir("nonfinite_sim")),
                                std::regex("the controller reported an error at step ([0-9]+): its output for step \\1 "
                                           "has a non-finite value: force_n = ")))
      << error(dir("nonfinite_sim"));
  const std::string rows = read(dir("nonfinite_sim") + "/timeseries.csv");
  EXPECT_EQ(rows.find("nan"), std::string::npos);
  EXPECT_EQ(rows.find("inf"), std::string::npos);
  const auto lines = [](const std::string& text) { return std::count(text.begin(), text.end(), '\n'); };
  for (int attempt = 0; attempt < 6; ++attempt) {
    const Result run = sh(kBin + "/qcar run " + kPaper + gain + dir("nonfinite_dds"));
    EXPECT_EQ(run.exit_code, 1) << run.output;
    EXPECT_EQ(error(dir("nonfinite_sim")), error(dir("nonfinite_dds"))) << "run " << attempt;
    const std::string dds_rows = read(dir("nonfinite_dds") + "/timeseries.csv");
    EXPECT_TRUE(rows == dds_rows) << "run " << attempt << ": " << lines(rows) << " lines in process, "
                                  << lines(dds_rows) << " over DDS\n"
                                  << run.output;
    if (rows != dds_rows) break;
  }
}

// Issue #12 D16: a participant that is alive but frozen (SIGSTOP) is named
// as such, with its pid, once its lease (here --lease 0.5, passed on to the
// participants qcar run starts) runs out; not as "died or left".
TEST(Lease, AFrozenParticipantIsNamedAliveAndStoppedWithItsPid) {
  const std::string run = unique_run("frozen");
  const std::string out = dir("frozen");
  qcar::ChildProcesses orchestrator;
  std::system(("mkdir -p " + out).c_str());
  orchestrator.spawn("qcar", kBin + "/qcar",
                     {"run", kPaper, "--run", run, "--lease", "0.5", "--set", "run.duration=600", "--set",
                      "run.record_every=0", "--progress", "0.05", "--out", out},
                     out + ".log");
  ASSERT_TRUE(wait_for_text(out + ".log", "progress:", 30)) << read(out + ".log");
  const pid_t controller = find_process("qcar-controller", run);
  ASSERT_GT(controller, 0);
  ASSERT_EQ(kill(controller, SIGSTOP), 0);
  orchestrator.stop_all(20.0);
  kill(controller, SIGCONT);
  kill(controller, SIGKILL);
  EXPECT_EQ(orchestrator.exit_code("qcar"), 1) << read(out + ".log");
  const std::string error = nlohmann::json::parse(read(out + "/summary.json"))["error"].get<std::string>();
  EXPECT_NE(error.find("lost the controller at step "), std::string::npos) << error;
  EXPECT_NE(error.find("not responding: alive, pid " + std::to_string(controller) + ", stopped"), std::string::npos)
      << error;
}

// The participant `role` of OUT/summary.json; null when it is not there.
nlohmann::json participant_in(const std::string& out, const std::string& role) {
  const auto summary = nlohmann::json::parse(read(out + "/summary.json"));
  for (const auto& p : summary["participants"])
    if (p["name"].get<std::string>() == role) return p;
  return nullptr;
}

std::string exit_message_of(const std::string& out, const std::string& role) {
  const nlohmann::json p = participant_in(out, role);
  return p.is_null() ? "(no " + role + " in summary.json)" : p.value("exit_message", "");
}

// A participant's count NAME in summary.json, or -1 when it did not report it.
std::int64_t count_of(const std::string& out, const std::string& role, const std::string& name) {
  const nlohmann::json p = participant_in(out, role);
  return p.is_null() || !p.contains("counts") ? -1 : p["counts"].value(name, std::int64_t{-1});
}

// Issue #12 A3: a reader and writer present before the run (here a silent
// observer) must not stand in for the plant's real consumer and producer:
// matching is by identity, so the plant is not READY until the controller
// and the actuator themselves have matched; with them, the run is exact.
TEST(Identity, AnObserverPresentBeforeTheRunNeitherCountsNorStallsIt) {
  const std::string run = unique_run("observed");
  qcar::ChildProcesses observer, plant_only;
  observer.spawn("qcar_rogue", kBin + "/qcar_rogue", {"--run", run, "--mode", "observe", "--seconds", "30"},
                 dir("observed_rogue.log"));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  start_participants(plant_only, run, {"qcar-plant"}, dir("observed_plant_logs"), "20", "20");
  const Result alone = sh(kBin + "/qcar run " + kPaper + " --attach --run " + run + " --discovery-timeout 3 --out " +
                          dir("observed_alone"));
  EXPECT_EQ(alone.exit_code, 1) << alone.output;
  EXPECT_NE(alone.output.find("qcar-plant (joined, waiting for qcar-controller to read our qcar_sensor)"),
            std::string::npos)
      << "the observer must not make the plant READY:\n"
      << alone.output;
  plant_only.stop_all(8.0);

  qcar::ChildProcesses all;
  start_participants(all, run, {"qcar-plant", "qcar-controller", "qcar-actuator"}, dir("observed_logs"), "30", "30");
  const Result r = sh(kBin + "/qcar run " + kPaper + " --attach --run " + run + " --out " + dir("observed"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  all.stop_all(5.0);
  EXPECT_NO_THROW(all.check_failures());
  observer.stop_all(0.1);
  const Result sim = sh(kBin + "/qcar simulate " + kPaper + " --out " + dir("observed_sim"));
  ASSERT_EQ(sim.exit_code, 0);
  EXPECT_TRUE(read(dir("observed") + "/timeseries.csv") == read(dir("observed_sim") + "/timeseries.csv"));
  // It reads the sensor and command topics, and no blocks: those two
  // producers send it (and their consumers) every output on its own, and
  // say why; the actuator, whose output it does not read, sends blocks.
  for (const char* role : {"plant", "controller"}) {
    EXPECT_EQ(count_of(dir("observed"), role, "block_steps"), -1) << exit_message_of(dir("observed"), role);
    EXPECT_EQ(count_of(dir("observed"), role, "per_step_readers"), 1) << exit_message_of(dir("observed"), role);
    EXPECT_NE(exit_message_of(dir("observed"), role).find("1 reader(s) of its output topic read no blocks"),
              std::string::npos)
        << exit_message_of(dir("observed"), role);
  }
  EXPECT_EQ(count_of(dir("observed"), "actuator", "block_steps"), 36) << exit_message_of(dir("observed"), "actuator");
}

// Issue #12 A2: a second orchestrator under a run name already in use
// refuses within about a second, naming the clash; the first run is
// untouched and equals the same run in process.
TEST(RunNameClash, TheLaterOrchestratorRefusesAtOnceAndTheEarlierRunIsUntouched) {
  const std::string run = unique_run("clash");
  qcar::ChildProcesses first;
  const std::string out = dir("clash_first");
  std::system(("mkdir -p " + out).c_str());
  // 600 000 steps, 5-8 s of wall time here: long enough for both tries
  // below (with blocks and the lookahead of #21, 60 000 steps took 0.6 s,
  // and the first run had ended before the second try).
  first.spawn("qcar", kBin + "/qcar",
              {"run", kPaper, "--run", run, "--set", "run.duration=600", "--set", "run.record_every=100", "--out", out},
              out + ".log");
  // Until it runs: its progress shows in summary.json only at the end, so wait for its participants.
  for (int i = 0; i < 300 && find_process("qcar-actuator", run) == 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  for (const std::string mode : {"spawned", "attach"}) {
    const Result second = sh(kBin + "/qcar run " + kPaper + " --run " + run + (mode == "attach" ? " --attach" : "") +
                             " --set controller.type=sfc --out " + dir("clash_second_" + mode));
    EXPECT_EQ(second.exit_code, 1) << mode << "\n" << second.output;
    EXPECT_NE(second.output.find("another orchestrator is already running run '" + run + "'"), std::string::npos)
        << mode << "\n" << second.output;
    EXPECT_LT(second.seconds, 3.0 * qcar::testing::time_scale()) << mode;
  }
  EXPECT_GT(find_process("qcar-actuator", run), 0) << "the first run must still be going";
  first.stop_all(40.0 * qcar::testing::time_scale());  // 600 000 steps under the sanitizers: about a minute
  EXPECT_EQ(first.exit_code("qcar"), 0) << qcar::tail_of_file(out + ".log", 20);
  const std::string alone = dir("clash_alone");
  ASSERT_EQ(sh(kBin + "/qcar simulate " + kPaper + " --set run.duration=600 --set run.record_every=100 --out " + alone)
                .exit_code,
            0);
  EXPECT_TRUE(read(out + "/timeseries.csv") == read(alone + "/timeseries.csv"));
}

// On a loaded host a second orchestrator may hear the first only after its
// own run has started (CI saw both runs go on, the later one saying the
// first had started "after this one"). It must stop as soon as it hears
// it, naming the clash and the step, and keep its rows. Here the earlier
// orchestrator is qcar_rogue, which announces itself once the run is going.
TEST(RunNameClash, ARunThatHearsAnEarlierOneOnlyOnceRunningStopsAndKeepsItsRows) {
  const std::string run = unique_run("heardlate");
  const std::string out = dir("heardlate");
  std::system(("mkdir -p " + out).c_str());
  qcar::ChildProcesses later, earlier;
  later.spawn("qcar", kBin + "/qcar",
              {"run", kPaper, "--run", run, "--set", "run.duration=600", "--set", "run.record_every=10", "--progress",
               "0.05", "--out", out},
              out + ".log");
  ASSERT_TRUE(wait_for_text(out + ".log", "progress:", 30)) << read(out + ".log");
  earlier.spawn("qcar_rogue", kBin + "/qcar_rogue", {"--run", run, "--mode", "earlier", "--seconds", "20"},
                out + "_rogue.log");
  const bool stopped = later.wait_for_exit(10.0 * qcar::testing::time_scale());
  later.stop_all(5.0);
  earlier.stop_all(0.1);
  ASSERT_TRUE(stopped) << "the later run went on:\n" << qcar::tail_of_file(out + ".log", 20);
  EXPECT_EQ(later.exit_code("qcar"), 1) << read(out + ".log");
  const nlohmann::json summary = nlohmann::json::parse(read(out + "/summary.json"));
  const std::string error = summary["error"].get<std::string>();
  EXPECT_NE(error.find("another orchestrator is already running run '" + run + "'"), std::string::npos) << error;
  EXPECT_EQ(error.rfind("at step ", 0), 0u) << error;
  EXPECT_FALSE(summary["complete"].get<bool>());
  EXPECT_GT(summary["rows"].get<int>(), 0) << "its rows are kept";
  EXPECT_EQ(read(out + ".log").find("after this one"), std::string::npos) << read(out + ".log");
  EXPECT_EQ(sh("pgrep -f -- '[-]-run " + run + " ' || true").output, "") << "participants left behind";
}

// Two orchestrators whose configurations were first published at the same
// nanosecond still agree which is first (the lower run id): the one with
// the lower id is not stopped by the other. Here the other is qcar_rogue,
// with the highest run id; the run, attached, waits for participants that
// never come, and so ends by its discovery timeout, not by the clash.
TEST(RunNameClash, OfTwoPublishedAtTheSameInstantTheLowerRunIdGoesOn) {
  const std::string run = unique_run("tie");
  qcar::ChildProcesses other;
  other.spawn("qcar_rogue", kBin + "/qcar_rogue", {"--run", run, "--mode", "tie", "--seconds", "20"},
              dir("tie_rogue.log"));
  const Result r =
      sh(kBin + "/qcar run " + kPaper + " --attach --run " + run + " --discovery-timeout 2 --out " + dir("tie"));
  other.stop_all(0.1);
  EXPECT_NE(read(dir("tie_rogue.log")).find("qcar_rogue: published run id ffffffffffffffff"), std::string::npos)
      << read(dir("tie_rogue.log"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_EQ(r.output.find("another orchestrator is already running"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("after this one"), std::string::npos) << "it warns of the other:\n" << r.output;
  EXPECT_NE(r.output.find("timed out after 2 s"), std::string::npos) << r.output;
}

// Six orchestrators under one name at once: at most one runs; the others
// fail within a few seconds, and each says why.
TEST(RunNameClash, OfSixConcurrentSameNameRunsAtMostOneRuns) {
  const std::string run = unique_run("same");
  std::vector<Result> runs(6);
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < runs.size(); ++i)
    threads.emplace_back([&, i] {
      runs[i] = sh(kBin + "/qcar run " + kPaper + " --run " + run + " --set run.duration=1 --out " +
                   dir("same_" + std::to_string(i)));
    });
  for (auto& t : threads) t.join();
  int succeeded = 0;
  for (const auto& r : runs) {
    if (r.exit_code == 0) {
      ++succeeded;
      continue;
    }
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("another orchestrator is already running run"), std::string::npos) << r.output;
    EXPECT_LT(r.seconds, 5.0 * qcar::testing::time_scale()) << r.output;
  }
  std::string all_output;
  for (const auto& r : runs) all_output += "exit " + std::to_string(r.exit_code) + ":\n" + r.output + "\n";
  EXPECT_LE(succeeded, 1) << all_output;
  EXPECT_EQ(sh("pgrep -f -- '[-]-run " + run + " ' || true").output, "") << "participants left behind";
}

}  // namespace

// ---- One DDS participant per process ----------------------------------------
// Cyclone DDS 0.10.2 (cyclonedds#1874): in a process with two participants,
// a newcomer's discovery data reaches the newer one only through the older
// one's catch-up; deleting the older participant just then leaves the newer
// one blind to the newcomer's endpoints for good. A parallel distributed
// sweep did exactly that when one run ended as the next run's processes
// appeared: "timed out ... qcar-plant (never seen)". Here the older
// participant goes the moment it sees a newcomer (a qcar-plant waiting for
// its configuration); the newer one must still match the newcomer.
TEST(OneParticipantPerProcess, DroppingAnOlderOneNeverHidesANewcomerFromTheRest) {
  using namespace qcar::dds;
  int unmatched = 0;
  constexpr int kRounds = 8;
  for (int round = 0; round < kRounds; ++round) {
    const std::string run = unique_run("newcomer" + std::to_string(round));
    auto older = std::make_unique<RunPartition>(0, loopback_config_xml(), partition_for(run + "-older"));
    const dds_entity_t participants =
        check(dds_create_reader(older->dds_participant(), DDS_BUILTIN_TOPIC_DCPSPARTICIPANT, nullptr, nullptr),
              "dds_create_reader");
    RunPartition newer(0, loopback_config_xml(), partition_for(run));
    const dds_entity_t config_writer =
        newer.writer(newer.topic(&qcar_RunConfig_desc, kRunConfigTopic), run_config_qos().get());
    qcar::ChildProcesses plant;
    plant.spawn("qcar-plant", kBin + "/qcar-plant", {"--run", run, "--config-timeout", "4"},
                dir("newcomer_plant.log"));
    const std::string pid = std::to_string(plant.pid("qcar-plant"));
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(3);
    bool seen = false;
    while (!seen && std::chrono::steady_clock::now() < deadline) {
      void* samples[8] = {};
      dds_sample_info_t infos[8];
      const dds_return_t n = dds_take(participants, samples, infos, 8, 8);
      for (dds_return_t i = 0; i < n; ++i) {
        char* value = nullptr;
        const auto* p = static_cast<const dds_builtintopic_participant_t*>(samples[i]);
        if (infos[i].valid_data && dds_qget_prop(p->qos, "__Pid", &value) && pid == value) seen = true;
        dds_free(value);
      }
      if (n > 0) dds_return_loan(participants, samples, n);
      if (!seen) std::this_thread::sleep_for(std::chrono::microseconds(100));
    }
    ASSERT_TRUE(seen) << "the older participant never saw the qcar-plant";
    older.reset();
    while (publication_matched(config_writer) < 1 && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    if (publication_matched(config_writer) < 1) ++unmatched;
    plant.stop_all(0.1);
  }
  EXPECT_EQ(unmatched, 0) << "of " << kRounds << " newcomers, " << unmatched << " stayed unmatched";
}

// Issue #15: with run.schedule = "dependencies" (the default) the actuator
// publishes u_k once it holds the commands through k - lead, before command
// k arrives; with "step_order" it waits for command k as before. Both are
// the in-process run, byte for byte.
std::int64_t outputs_published_ahead(const std::string& out) { return count_of(out, "actuator", "published_ahead"); }

TEST(Pipelining, TheActuatorPublishesAheadOfItsInputAndTheRunIsExact) {
  expect_distributed_equals_in_process("pipelined", "--set run.duration=1");
  EXPECT_EQ(count_of(dir("pipelined_dds"), "actuator", "pipeline_lead"), 35)
      << exit_message_of(dir("pipelined_dds"), "actuator");
  // Said in words, too.
  EXPECT_NE(exit_message_of(dir("pipelined_dds"), "actuator").find("pipelined with lead 35"), std::string::npos)
      << exit_message_of(dir("pipelined_dds"), "actuator");
  // Of 1001 outputs, all but a few (those whose command came first) leave ahead.
  EXPECT_GT(outputs_published_ahead(dir("pipelined_dds")), 900) << exit_message_of(dir("pipelined_dds"), "actuator");
}

TEST(Pipelining, TheOldScheduleWaitsForEachStepsCommandAndIsExactToo) {
  expect_distributed_equals_in_process("step_order", "--set run.duration=1 --set run.schedule=step_order");
  EXPECT_EQ(count_of(dir("step_order_dds"), "actuator", "pipeline_lead"), -1)
      << exit_message_of(dir("step_order_dds"), "actuator");
}

// The upwind grid has a shorter lead (floor(N / m) steps); the lag and the
// limit keep it; a delayed, lossy command link lengthens the cycle.
TEST(Pipelining, AnUpwindActuatorWithLagAndLimitOverADelayedLossyCommandLinkIsExact) {
  expect_distributed_equals_in_process(
      "pipelined_upwind",
      "--set actuator.cells=35 --set actuator.courant=0.6 --set actuator.lag=0.005 --set actuator.limit=600 "
      "--set network.command.delay=0.01 --set network.command.loss=bernoulli "
      "--set network.command.loss_probability=0.1 --set run.duration=1");
  const std::string message = exit_message_of(dir("pipelined_upwind_dds"), "actuator");
  EXPECT_GT(count_of(dir("pipelined_upwind_dds"), "actuator", "pipeline_lead"), 0) << message;
  EXPECT_GT(outputs_published_ahead(dir("pipelined_upwind_dds")), 500) << message;
}

// Without a delay the actuator has no lead and is not pipelined.
TEST(Pipelining, AnActuatorWithoutDelayHasNoLeadAndWaitsForItsCommand) {
  expect_distributed_equals_in_process("pipelined_d0",
                                       "--set controller.type=sfc --set actuator.delay=0 --set run.duration=0.5");
  EXPECT_EQ(count_of(dir("pipelined_d0_dds"), "actuator", "pipeline_lead"), -1)
      << exit_message_of(dir("pipelined_d0_dds"), "actuator");
}

// Records in batches (docs/protocol.md): how many records samples the
// participant sent, of up to how many steps; -1 when it sent none.
std::int64_t records_samples_sent(const std::string& out, const std::string& role, std::int64_t* batch = nullptr) {
  if (batch != nullptr) *batch = count_of(out, role, "records_batch");
  return count_of(out, role, "records_samples");
}

std::string recorded_from(const std::string& out, const std::string& role) {
  const nlohmann::json p = participant_in(out, role);
  return p.is_null() ? "(no " + role + ")" : p.value("recorded_from", "(none)");
}

// Without blocks each participant sends the orchestrator its outputs a
// quarter of the lookahead at a time, at most 64 (16 x 37 steps / 4 = 148
// for the paper), and the orchestrator reads no output topic: each output
// crosses the network once per reader.
TEST(RecordsInBatches, EachParticipantSendsItsOutputsInBatchesAndTheRunIsExact) {
  expect_distributed_equals_in_process("records", "--set run.duration=1 --set run.block=1");
  const std::string out = dir("records_dds");
  for (const char* role : {"plant", "controller", "actuator"}) {
    std::int64_t batch = 0;
    const std::int64_t sent = records_samples_sent(out, role, &batch);
    EXPECT_EQ(batch, 64) << exit_message_of(out, role);
    // 1001 outputs: at least 15 full batches' worth of samples, and far fewer than one per output.
    EXPECT_GE(sent, 1001 / 64) << exit_message_of(out, role);
    EXPECT_LE(sent, 1001 / 10) << exit_message_of(out, role);
    EXPECT_EQ(recorded_from(out, role), std::string("qcar_records_") + role);
  }
}

// run.record_batch = 1 is the protocol as before: every output on its own,
// read from the output topics.
TEST(RecordsInBatches, ABatchOfOneRecordsEachOutputFromItsTopic) {
  expect_distributed_equals_in_process("records_one", "--set run.duration=0.5 --set run.record_batch=1");
  const std::string out = dir("records_one_dds");
  for (const char* role : {"plant", "controller", "actuator"})
    EXPECT_EQ(records_samples_sent(out, role), -1) << exit_message_of(out, role);
  EXPECT_EQ(recorded_from(out, "plant"), "qcar_sensor");
  EXPECT_EQ(recorded_from(out, "controller"), "qcar_force_command");
  EXPECT_EQ(recorded_from(out, "actuator"), "qcar_applied_force");
}

// Batches larger than half the lookahead, and a lookahead of one step: the
// participants still send what the orchestrator waits for (it grants in
// halves of the lookahead), so the run neither stalls nor changes. Before
// the orchestrator flushed its batched grant writers during long waits
// (DdsTransport::kFlushAfter), a lost grant's retransmission waited in
// Cyclone's write batch and the run stalled: 3 of these 6 runs in a
// fresh-clone CI, 5 of 22 under stress-ng, 1 in 8 on a quiet machine.
TEST(RecordsInBatches, BatchesBeyondHalfTheLookaheadNeverStallTheRun) {
  for (int i = 0; i < 6; ++i) {
    const std::string name = "records_short" + std::to_string(i);
    expect_distributed_equals_in_process(name, "--set run.duration=0.5 --set run.lookahead=8 --set run.record_batch=64");
    EXPECT_GT(records_samples_sent(dir(name + "_dds"), "actuator"), 0);
  }
  expect_distributed_equals_in_process(
      "records_one_ahead",
      "--set run.duration=0.3 --set run.lookahead=1 --set run.record_batch=64 --set network.command.delay=0.01");
  EXPECT_GT(records_samples_sent(dir("records_one_ahead_dds"), "plant"), 0);
}

// Blocks (docs/protocol.md, "Blocks"): by default every qcar producer
// sends its consumer, and the orchestrator, its outputs in blocks of the
// loop's span (the plant's step and the actuator's lead of 35 steps, 36
// for the paper), one sample each, each role's from its phase; the run is
// the in-process one, byte for byte.
TEST(Blocks, EachProducerSendsBlocksOfTheLoopsSpanAndTheRunIsExact) {
  expect_distributed_equals_in_process("blocks", "--set run.duration=1");
  const std::string out = dir("blocks_dds");
  EXPECT_EQ(nlohmann::json::parse(read(out + "/summary.json"))["transport"]["block"].get<int>(), 36);
  for (const char* role : {"plant", "controller", "actuator"}) {
    EXPECT_EQ(count_of(out, role, "block_steps"), 36) << exit_message_of(out, role);
    EXPECT_NE(exit_message_of(out, role).find("sent its outputs in blocks of 36 steps"), std::string::npos)
        << exit_message_of(out, role);
    // 1001 outputs: at least 27 blocks; one sent unfinished now and then (a
    // block that stopped growing for 1 ms on a loaded host), far fewer than
    // one per output.
    const std::int64_t sent = records_samples_sent(out, role);
    EXPECT_GE(sent, 1001 / 36) << exit_message_of(out, role);
    EXPECT_LE(sent, 1001 / 5) << exit_message_of(out, role);
    EXPECT_EQ(count_of(out, role, "per_step_readers"), -1) << exit_message_of(out, role);
    // Its grants came in blocks too: the orchestrator flushes them in halves
    // of the lookahead (296 steps), so about 1001 / 296 of them, and the END.
    EXPECT_GE(count_of(out, role, "grant_blocks"), 1001 / 296) << exit_message_of(out, role);
    EXPECT_LE(count_of(out, role, "grant_blocks"), 1001 / 10) << exit_message_of(out, role);
  }
}

// run.block = 1 is the protocol as before: outputs to the consumer one by
// one, and records in batches of 64.
TEST(Blocks, ABlockOfOneSendsEachOutputToItsConsumerOnItsOwn) {
  expect_distributed_equals_in_process("blocks_one", "--set run.duration=0.5 --set run.block=1");
  const std::string out = dir("blocks_one_dds");
  EXPECT_EQ(nlohmann::json::parse(read(out + "/summary.json"))["transport"]["block"].get<int>(), 1);
  for (const char* role : {"plant", "controller", "actuator"}) {
    EXPECT_EQ(count_of(out, role, "block_steps"), -1) << exit_message_of(out, role);
    EXPECT_EQ(count_of(out, role, "grant_blocks"), -1) << exit_message_of(out, role);
    EXPECT_EQ(count_of(out, role, "records_batch"), 64) << exit_message_of(out, role);
  }
}

// Blocks longer than the loop lets a participant finish (here 64 steps,
// against the actuator's lead of 35; or blocks the grants cannot cover):
// each leaves unfinished once it stopped growing for 1 ms. Slower, still
// exact, never stuck. The sensor and command links' delays change the
// cycle from step to step.
TEST(Blocks, BlocksLongerThanTheLoopAllowsLeaveUnfinishedAndTheRunIsExact) {
  expect_distributed_equals_in_process("blocks_long", "--set run.duration=0.2 --set run.block=64");
  EXPECT_EQ(count_of(dir("blocks_long_dds"), "plant", "block_steps"), 64);
  expect_distributed_equals_in_process(
      "blocks_short_lookahead",
      "--set run.duration=0.2 --set run.block=32 --set run.lookahead=8 --set network.sensor.jitter=uniform "
      "--set network.sensor.jitter_mean=0.002 --set network.sensor.jitter_std=0.001");
  EXPECT_EQ(count_of(dir("blocks_short_lookahead_dds"), "controller", "block_steps"), 32);
}

// A measured delay trace on each link (played back in sequence, out of
// order used): the cycle's length changes from step to step.
TEST(Pipelining, TraceDrivenLinkDelaysAreExact) {
  const std::string sequence = dir("pipelined_trace.csv"), histogram = dir("pipelined_histogram.csv");
  std::ofstream(sequence) << "0.003\n0\n0.007\n0.001\n0.012\n0.002\n0\n0.004\n";
  std::ofstream(histogram) << "0.001,3\n0.004,1\n0,2\n";
  expect_distributed_equals_in_process(
      "pipelined_trace", "--set network.command.trace=" + sequence + " --set network.command.out_of_order=use" +
                             " --set network.sensor.trace=" + histogram +
                             " --set network.sensor.trace_mode=histogram --set run.duration=1");
  EXPECT_GT(outputs_published_ahead(dir("pipelined_trace_dds")), 500)
      << exit_message_of(dir("pipelined_trace_dds"), "actuator");
}
