// Issue #12: no run touches another run, no result is mixed, stale or lost,
// and every input ends in bounded time. Real programs, real files.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mount.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "command_helpers.hpp"
#include "common/child_processes.hpp"

namespace {

using Result = qcar::testing::CommandResult;
using qcar::testing::read_file;

const std::string kBin = QCAR_BIN_DIR;
const std::string kPaper = std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml";

Result sh(const std::string& command) { return qcar::testing::run_command(command, 60); }
Result qcar(const std::string& args) { return sh(kBin + "/qcar " + args); }

std::string dir(const std::string& name) {
  const std::string d = ::testing::TempDir() + "/qcar_rel_" + name;
  std::filesystem::remove_all(d);
  return d;
}

nlohmann::json summary(const std::string& d) { return nlohmann::json::parse(read_file(d + "/summary.json")); }

std::int64_t lines(const std::string& path) {
  const std::string text = read_file(path);
  return static_cast<std::int64_t>(std::count(text.begin(), text.end(), '\n'));
}

using qcar::testing::eventually;

// A long in-process run into `out`, in the background; returns once it has
// recorded rows (DIR may hold an earlier run's files until then).
void start_long_simulate(qcar::ChildProcesses& children, const std::string& out, const std::string& log) {
  children.spawn("qcar", kBin + "/qcar",
                 {"simulate", kPaper, "--set", "run.duration=600", "--set", "run.record_every=100", "--out", out},
                 log);
  const auto started = [&] {
    try {
      return summary(out)["scenario"]["run"]["duration"].get<double>() == 600.0;
    } catch (const std::exception&) {
      return false;  // not there yet, or an earlier run's
    }
  };
  ASSERT_TRUE(eventually(started)) << read_file(log);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // thousands of rows
  ASSERT_GT(lines(out + "/timeseries.csv"), 3) << read_file(log);
}

// ---- A. Run names ---------------------------------------------------------

struct BadName {
  const char* name;
  std::string command;
};
void PrintTo(const BadName& b, std::ostream* os) { *os << b.name; }

class RunNameRefused : public ::testing::TestWithParam<BadName> {};

// '*' and '?' are DDS partition wildcards: such a run joined other runs.
TEST_P(RunNameRefused, WithExitCode2NamingTheOption) {
  const Result r = sh(GetParam().command);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--run"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("the run name"), std::string::npos) << r.output;
  EXPECT_LT(r.seconds, 5.0);
}

INSTANTIATE_TEST_SUITE_P(
    Everywhere, RunNameRefused,
    ::testing::Values(
        BadName{"QcarRunStar", kBin + "/qcar run " + kPaper + " --run '*' --out /tmp/qcar_rel_never"},
        BadName{"QcarRunQuestion", kBin + "/qcar run " + kPaper + " --attach --run 'lab?' --out /tmp/qcar_rel_never"},
        BadName{"QcarRunTooLong", kBin + "/qcar run " + kPaper + " --run " + std::string(65, 'a') +
                                      " --out /tmp/qcar_rel_never"},
        BadName{"QcarWatchStar", kBin + "/qcar watch --run '*' --timeout 1"},
        BadName{"PlantStar", kBin + "/qcar-plant --run '*' --config-timeout 1"},
        BadName{"ControllerBracket", kBin + "/qcar-controller --run 'a[b]' --config-timeout 1"},
        BadName{"ActuatorSpace", kBin + "/qcar-actuator --run 'a b' --config-timeout 1"},
        BadName{"PlantFromEnvironment", "env QCAR_RUN='*' " + kBin + "/qcar-plant --config-timeout 1"},
        BadName{"LinkStar", kBin + "/qcar-link --link sensor --run '*' --config-timeout 1"},
        BadName{"CExampleStar", kBin + "/byo_controller --run '*'"},
        BadName{"FastDdsControllerStar", kBin + "/fastdds_controller --run '*'"},
        BadName{"FastDdsObserverStar", kBin + "/fastdds_observer --run '*' --out /tmp/qcar_rel_never.csv"}),
    [](const auto& test) { return std::string(test.param.name); });

TEST(RunName, TheSafeAlphabetIsAccepted) {
  // A name of every allowed kind of character reaches DDS: no run appears within the timeout.
  const Result r = qcar("watch --run Lab-1.run_2 --timeout 0.3");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("no run 'Lab-1.run_2' appeared"), std::string::npos) << r.output;
}

// ---- C12. Durations --------------------------------------------------------

struct BadValue {
  const char* name;
  std::string command;
  std::string must_mention;
};
void PrintTo(const BadValue& b, std::ostream* os) { *os << b.name; }

class DurationRefused : public ::testing::TestWithParam<BadValue> {};

TEST_P(DurationRefused, WithExitCode2AndReadableBounds) {
  const Result r = sh(GetParam().command);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find(GetParam().must_mention), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("[0.001, 604800]"), std::string::npos) << r.output;
  EXPECT_LT(r.output.size(), 400u) << "a range error must be short and readable";
  EXPECT_LT(r.seconds, 5.0);
}

INSTANTIATE_TEST_SUITE_P(
    Table, DurationRefused,
    ::testing::Values(
        BadValue{"WatchTimeoutNan", kBin + "/qcar watch --timeout nan", "--timeout"},
        BadValue{"DiscoveryTimeoutHuge", kBin + "/qcar run " + kPaper + " --discovery-timeout 1e300 --out /tmp/qcar_rel_never",
                 "--discovery-timeout"},
        BadValue{"StepTimeoutInf", kBin + "/qcar run " + kPaper + " --step-timeout inf --out /tmp/qcar_rel_never",
                 "--step-timeout"},
        BadValue{"StepTimeoutZero", kBin + "/qcar run " + kPaper + " --step-timeout 0 --out /tmp/qcar_rel_never",
                 "--step-timeout"},
        BadValue{"GrantTimeoutNan", kBin + "/qcar-plant --grant-timeout nan", "--grant-timeout"},
        BadValue{"ConfigTimeoutHuge", kBin + "/qcar-controller --config-timeout 1e300", "--config-timeout"}),
    [](const auto& test) { return std::string(test.param.name); });

TEST(Duration, ProgressIntervalRefusesNanButTakesZero) {
  const Result r = qcar("run " + kPaper + " --progress nan --out /tmp/qcar_rel_never");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--progress: 'nan' is not 0 or a number of seconds in [0.01, 604800]"), std::string::npos)
      << r.output;
  const Result w = qcar("watch --interval nan");
  EXPECT_EQ(w.exit_code, 2) << w.output;
}

TEST(Domain, FromTheEnvironmentIsRangeChecked) {
  const Result r = sh("env QCAR_DOMAIN=999 " + kBin + "/qcar-plant --config-timeout 1");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--domain"), std::string::npos) << r.output;
  const Result text = sh("env QCAR_DOMAIN=seven " + kBin + "/qcar-plant --config-timeout 1");
  EXPECT_EQ(text.exit_code, 2) << text.output;
}

// ---- B4. One run per output directory ---------------------------------------

TEST(OutputDirectory, ASecondRunIntoItFailsAtOnceNamingTheHolder) {
  const std::string out = dir("shared");
  qcar::ChildProcesses first;
  start_long_simulate(first, out, dir("shared.log") + ".log");
  const pid_t holder = first.pid("qcar");
  for (const std::string& command : {"simulate " + kPaper + " --set controller.type=sfc --out " + out,
                                    "run " + kPaper + " --out " + out}) {
    const Result second = qcar(command);
    EXPECT_EQ(second.exit_code, 2) << second.output;
    EXPECT_NE(second.output.find("--out " + out + " is in use by another run (pid " + std::to_string(holder)),
              std::string::npos)
        << second.output;
    EXPECT_LT(second.seconds, 3.0);
  }
  first.kill_all(SIGINT);
  first.stop_all(10.0);
  EXPECT_EQ(first.exit_code("qcar"), 128 + SIGINT);
  // The first run's files are its own and agree: every recorded row is there.
  const auto s = summary(out);
  EXPECT_EQ(s["scenario"]["controller"]["type"], "dbc");
  const std::int64_t rows = s["rows"].get<std::int64_t>();
  EXPECT_EQ(lines(out + "/timeseries.csv"), 1 + (rows + 99) / 100);
  // Once it has ended, the directory is free again.
  const Result again = qcar("simulate " + kPaper + " --set run.duration=0.1 --out " + out);
  EXPECT_EQ(again.exit_code, 0) << again.output;
}

TEST(OutputDirectory, ASweepOwnsItsDirectory) {
  const std::string out = dir("sweep_shared");
  qcar::ChildProcesses first;
  first.spawn("qcar", kBin + "/qcar",
              {"sweep", kPaper, "--set", "run.duration=60", "--vary", "controller.type=passive,sfc,dbc", "--jobs", "1",
               "--out", out},
              dir("sweep_shared_log") + ".log");
  ASSERT_TRUE(eventually([&] { return std::filesystem::exists(out + "/runs/0000/summary.json"); }));
  const Result second = qcar("sweep " + kPaper + " --set run.duration=0.1 --vary controller.type=sfc --out " + out);
  EXPECT_EQ(second.exit_code, 2) << second.output;
  EXPECT_NE(second.output.find("is in use by another run"), std::string::npos) << second.output;
  first.stop_all(0.1);
}

// ---- B5. Interrupted runs ----------------------------------------------------

class SimulateSignal : public ::testing::TestWithParam<int> {};

// After a complete run into DIR, a second run there is stopped by a signal:
// summary.json is the second run's, says it is incomplete and why, and its
// row count matches timeseries.csv.
TEST_P(SimulateSignal, LeavesTheInterruptedRunsOwnConsistentFiles) {
  const int sig = GetParam();
  const std::string out = dir("signal" + std::to_string(sig));
  ASSERT_EQ(qcar("simulate " + kPaper + " --set run.duration=0.2 --set run.record_every=100 --out " + out).exit_code, 0);
  ASSERT_TRUE(summary(out)["complete"].get<bool>());
  qcar::ChildProcesses run;
  start_long_simulate(run, out, out + ".log");
  run.kill_all(sig);
  run.stop_all(10.0);
  EXPECT_EQ(run.exit_code("qcar"), 128 + sig) << read_file(out + ".log");
  const auto s = summary(out);
  EXPECT_FALSE(s["complete"].get<bool>());
  EXPECT_EQ(s["scenario"]["run"]["duration"].get<double>(), 600.0) << "the summary is the earlier run's";
  EXPECT_NE(s["error"].get<std::string>().find("interrupted by SIG"), std::string::npos) << s["error"];
  EXPECT_TRUE(s["interrupted_by"].is_string());
  const std::int64_t rows = s["rows"].get<std::int64_t>();
  EXPECT_GT(rows, 0);
  EXPECT_EQ(lines(out + "/timeseries.csv"), 1 + (rows + 99) / 100);
  EXPECT_NE(read_file(out + ".log").find("FAILED"), std::string::npos) << "the printed summary says so";
}

INSTANTIATE_TEST_SUITE_P(Signals, SimulateSignal, ::testing::Values(SIGINT, SIGTERM, SIGHUP, SIGQUIT));

TEST(SimulateKill, NoFileClaimsACompleteRunAfterSigkill) {
  const std::string out = dir("sigkill");
  ASSERT_EQ(qcar("simulate " + kPaper + " --set run.duration=0.2 --out " + out).exit_code, 0);
  ASSERT_TRUE(summary(out)["complete"].get<bool>());
  qcar::ChildProcesses run;
  start_long_simulate(run, out, out + ".log");
  run.kill_all(SIGKILL);
  run.stop_all(5.0);
  const auto s = summary(out);
  EXPECT_FALSE(s["complete"].get<bool>());
  EXPECT_NE(s["error"].get<std::string>().find("not finished"), std::string::npos) << s["error"];
  EXPECT_EQ(s["scenario"]["run"]["duration"].get<double>(), 600.0);
}

// ---- B6. Disk full, read-only ------------------------------------------------

// A small tmpfs of the test's own (root only), unmounted at the end.
class SmallDisk : public ::testing::Test {
 protected:
  void SetUp() override {
    // Each test its own mount point: CTest runs them in parallel.
    mount_point_ = dir(std::string("disk_") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(mount_point_);
    if (geteuid() != 0 || ::mount("tmpfs", mount_point_.c_str(), "tmpfs", 0, "size=256k") != 0)
      GTEST_SKIP() << "needs root to mount a tmpfs";
    mounted_ = true;
  }
  void TearDown() override {
    if (mounted_) ::umount2(mount_point_.c_str(), MNT_DETACH);
  }
  // Files in the run directory whose name says they are temporary.
  static std::string temporaries(const std::string& d) {
    std::string found;
    for (const auto& e : std::filesystem::directory_iterator(d))
      if (e.path().filename().string().find(".tmp") != std::string::npos) found += e.path().string() + " ";
    return found;
  }
  std::string mount_point_;
  bool mounted_ = false;
};

TEST_F(SmallDisk, FillingUpEndsTheRunAtOnceWithExitCode1AndTheSystemsReason) {
  const std::string out = mount_point_ + "/run";
  const Result r = qcar("simulate " + kPaper + " --set run.duration=600 --out " + out);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("No space left on device"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("timeseries.csv"), std::string::npos) << r.output;
  EXPECT_LT(r.seconds, 10.0) << "it must stop at the first failed write, not after 600 s of simulated time";
  EXPECT_EQ(temporaries(out), "");
  EXPECT_FALSE(summary(out)["complete"].get<bool>());
}

TEST_F(SmallDisk, WithoutATimeseriesAFullDiskIsFoundBeforeTheRunAndTheOldPairStays) {
  const std::string out = mount_point_ + "/run";
  ASSERT_EQ(qcar("simulate " + kPaper + " --set run.duration=0.05 --out " + out).exit_code, 0);
  const std::string old_summary = read_file(out + "/summary.json");
  const std::string old_rows = read_file(out + "/timeseries.csv");
  sh("dd if=/dev/zero of=" + mount_point_ + "/filler bs=4k 2>/dev/null");  // fills the disk
  const Result r = qcar("simulate " + kPaper + " --set run.record_every=0 --set run.duration=600 --out " + out);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("No space left on device"), std::string::npos) << r.output;
  EXPECT_LT(r.seconds, 5.0);
  EXPECT_EQ(temporaries(out), "");
  EXPECT_EQ(read_file(out + "/summary.json"), old_summary);
  EXPECT_EQ(read_file(out + "/timeseries.csv"), old_rows);
}

TEST_F(SmallDisk, AReadOnlyDirectoryIsARunFailureWithTheReasonNotBadInput) {
  const std::string out = mount_point_ + "/run";
  ASSERT_EQ(qcar("simulate " + kPaper + " --set run.duration=0.05 --out " + out).exit_code, 0);
  ASSERT_EQ(::mount("tmpfs", mount_point_.c_str(), "tmpfs", MS_REMOUNT | MS_RDONLY, "size=256k"), 0);
  const Result r = qcar("simulate " + kPaper + " --set run.duration=0.05 --out " + out);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("Read-only file system"), std::string::npos) << r.output;
}

}  // namespace

namespace {

// ---- B7. Sweeps ------------------------------------------------------------

std::vector<std::string> statuses(const std::string& sweep_csv) {
  std::vector<std::string> out;
  std::istringstream in(read_file(sweep_csv));
  std::string line;
  std::getline(in, line);
  const std::size_t column = static_cast<std::size_t>(std::count(line.begin(), line.begin() + line.find(",status"), ',')) + 1;
  while (std::getline(in, line)) {
    std::size_t at = 0;
    for (std::size_t f = 0; f < column; ++f) at = line.find(',', at) + 1;
    out.push_back(line.substr(at, line.find(',', at) - at));
  }
  return out;
}

const std::string kSweepPlan = " --set run.duration=3 --vary actuator.delay=0:0.04:0.002 --vary controller.type=sfc,dbc ";

// SIGINT stops a sweep with every planned run as a row; --resume completes
// it, running only what was not done, into the same sweep.csv as a sweep
// that was never interrupted.
TEST(Sweep, InterruptedThenResumedEqualsUninterrupted) {
  const std::string whole = dir("sweep_whole"), parts = dir("sweep_parts");
  const Result a = qcar("sweep " + kPaper + kSweepPlan + "--out " + whole);
  ASSERT_EQ(a.exit_code, 0) << a.output;
  qcar::ChildProcesses sweep;
  sweep.spawn("qcar", kBin + "/qcar",
              {"sweep", kPaper, "--set", "run.duration=3", "--vary", "actuator.delay=0:0.04:0.002", "--vary",
               "controller.type=sfc,dbc", "--jobs", "1", "--out", parts},
              parts + ".log");
  ASSERT_TRUE(eventually([&] { return std::filesystem::exists(parts + "/runs/0003/summary.json"); }));
  sweep.kill_all(SIGINT);
  sweep.stop_all(10.0);
  EXPECT_EQ(sweep.exit_code("qcar"), 128 + SIGINT) << read_file(parts + ".log");
  EXPECT_NE(read_file(parts + ".log").find("qcar sweep --resume " + parts), std::string::npos);
  const auto interrupted = statuses(parts + "/sweep.csv");
  ASSERT_EQ(interrupted.size(), 42u) << "every planned run is a row";
  const auto count = [&](const std::string& s) { return std::count(interrupted.begin(), interrupted.end(), s); };
  EXPECT_GT(count("ok"), 0);
  EXPECT_GT(count("pending") + count("interrupted"), 0);
  EXPECT_EQ(count("ok") + count("diverged") + count("pending") + count("interrupted"), 42);

  const Result resumed = qcar("sweep --resume " + parts);
  ASSERT_EQ(resumed.exit_code, 0) << resumed.output;
  EXPECT_NE(resumed.output.find("kept from before"), std::string::npos) << resumed.output;
  EXPECT_TRUE(read_file(whole + "/sweep.csv") == read_file(parts + "/sweep.csv"))
      << "a resumed sweep must equal an uninterrupted one";
}

TEST(Sweep, ResumeRefusesAChangedScenarioAndANonSweepDirectory) {
  const std::string out = dir("sweep_changed");
  const std::string scenario = dir("sweep_changed_scenario") + ".toml";
  std::ofstream(scenario) << "[run]\nduration = 0.1\n";
  ASSERT_EQ(qcar("sweep " + scenario + " --vary controller.type=sfc,dbc --out " + out).exit_code, 0);
  std::ofstream(scenario) << "[run]\nduration = 0.2\n";
  const Result r = qcar("sweep --resume " + out);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("has changed since the sweep started"), std::string::npos) << r.output;
  const Result none = qcar("sweep --resume " + dir("sweep_none"));
  EXPECT_EQ(none.exit_code, 2) << none.output;
  EXPECT_NE(none.output.find("no sweep.json"), std::string::npos) << none.output;
  const Result both = qcar("sweep " + kPaper + " --resume " + out);
  EXPECT_EQ(both.exit_code, 2) << both.output;
}

TEST_F(SmallDisk, ASweepThatFillsTheDiskFailsAndKeepsEveryPlannedRow) {
  const std::string out = mount_point_ + "/sweep";
  const Result r = qcar("sweep " + kPaper + " --vary actuator.delay=0:0.039:0.001 --out " + out);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("No space left on device"), std::string::npos) << r.output;
  EXPECT_EQ(statuses(out + "/sweep.csv").size(), 40u);
  EXPECT_EQ(temporaries(out), "");
}

}  // namespace

namespace {

// ---- C11. Inputs that are not files, or too large --------------------------

TEST(ScenarioInput, ADirectoryOrADeviceIsRefusedAtOnce) {
  for (const std::string& path : {std::string(QCAR_SOURCE_DIR) + "/scenarios", std::string("/dev/zero")}) {
    const Result r = qcar("simulate " + path + " --out " + dir("not_a_file"));
    EXPECT_EQ(r.exit_code, 2) << path << "\n" << r.output;
    EXPECT_NE(r.output.find(path + ": scenario file: is"), std::string::npos) << r.output;
    EXPECT_LT(r.seconds, 5.0) << path;
  }
  const std::string big = dir("big") + ".toml";
  {
    std::ofstream out(big);
    const std::string comment(1 << 20, '#');
    for (int i = 0; i < 70; ++i) out << comment << "\n";  // 70 MiB of comments
  }
  const Result r = qcar("simulate " + big + " --out " + dir("big_out"));
  std::filesystem::remove(big);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("more than the limit"), std::string::npos) << r.output;
}

TEST(ScenarioInput, RoadCsvHeightsAreRangeChecked) {
  const std::string csv = dir("tall_road") + ".csv";
  std::ofstream(csv) << "distance,height\n0,0\n1,1e300\n";
  const Result r = qcar("simulate " + kPaper + " --set road.type=csv --set road.file=" + csv + " --out " + dir("tall"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("qcar_rel_tall_road.csv:3: height 1e+300 m is out of range"), std::string::npos) << r.output;
}

// ---- D14, D17. What is printed ----------------------------------------------

TEST(Margin, ADelayBeyondTheScanIsNotCalledUnstable) {
  const Result r = qcar("margin " + kPaper + " --max-delay-steps 20");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(r.output.find("is unstable"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("the scenario's actuator delay (35 steps) lies beyond the scan (0..20 steps)"),
            std::string::npos)
      << r.output;
}

TEST(SetOption, SpacesAroundTheEqualsSignAreAllowed) {
  const Result r = qcar("scenario show " + kPaper + " --set 'vehicle.m1 = 50' --set ' controller.type= sfc'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("m1 = 50.0"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("type = \"sfc\""), std::string::npos) << r.output;
}

}  // namespace

namespace {

// ---- B8. qcar paper whose runs fail ----------------------------------------

TEST(Paper, EveryRunFailingIsAFailureEverywhere) {
  const std::string out = dir("paper_failing");
  const Result r = qcar("paper --set plant.max_internal_steps=1 --set plant.rtol=1e-12 --out " + out);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("qcar paper: FAILED"), std::string::npos) << r.output;
  const std::string md = read_file(out + "/summary.md");
  EXPECT_NE(md.find("**FAILED: 10 part(s)"), std::string::npos) << md;  // 4 cases and 6 sweeps
  EXPECT_NE(md.find("| DBC with the road estimate | **did not complete** |"), std::string::npos) << md;
  EXPECT_NE(md.find("| passive | **FAILED**: the plant reported an error at step 0: CVode failed"), std::string::npos)
      << md;
  EXPECT_EQ(md.find("| passive | 0 "), std::string::npos) << "a failed case must not show zeros as metrics";
  EXPECT_FALSE(std::filesystem::exists(out + "/fig4_body_disp_dbc.png")) << "no figure from failed runs";
  EXPECT_FALSE(std::filesystem::exists(out + "/fig9_rms_vs_delay.png"));
  EXPECT_FALSE(std::filesystem::exists(out + "/actuator_mismatch.png"));
}

// ---- B9. qcar report ---------------------------------------------------------

TEST(Report, ABadDirectoryOrATornTimeseriesIsAClearErrorNotATraceback) {
  const Result missing = qcar("report /nonexistent/qcar");
  EXPECT_EQ(missing.exit_code, 2) << missing.output;
  EXPECT_NE(missing.output.find("/nonexistent/qcar: no such directory"), std::string::npos) << missing.output;

  const std::string run = dir("report_torn");
  ASSERT_EQ(qcar("simulate " + kPaper + " --set run.duration=0.5 --out " + run).exit_code, 0);
  const std::string csv = read_file(run + "/timeseries.csv");
  std::string torn_text = csv.substr(0, csv.size() / 2);  // a line torn in the middle
  if (torn_text.back() == '\n') torn_text.pop_back();
  std::ofstream(run + "/timeseries.csv") << torn_text;
  const Result torn = qcar("report " + run);
  EXPECT_EQ(torn.exit_code, 2) << torn.output;
  EXPECT_NE(torn.output.find("timeseries.csv: not a complete qcar timeseries"), std::string::npos) << torn.output;
  EXPECT_EQ(torn.output.find("Traceback"), std::string::npos) << torn.output;
}

// Without python3-matplotlib (the paper set of deploy/install-deps.sh has
// none) it names the package to install, with no traceback. A matplotlib
// that cannot be imported stands in for a missing one.
TEST(Report, WithoutMatplotlibItNamesThePackageToInstall) {
  const std::string run = dir("report_no_matplotlib");
  ASSERT_EQ(qcar("simulate " + kPaper + " --set run.duration=0.1 --out " + run).exit_code, 0);
  const std::string shadow = dir("report_no_matplotlib_modules");
  std::filesystem::create_directories(shadow + "/matplotlib");
  std::ofstream(shadow + "/matplotlib/__init__.py") << "raise ImportError('No module named matplotlib')\n";
  const Result r = sh("env PYTHONPATH=" + shadow + " " + kBin + "/qcar report " + run);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("the figures need Debian's python3-matplotlib"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("bash deploy/install-deps.sh test"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("Traceback"), std::string::npos) << r.output;
}

TEST(Report, AnInterruptedSweepIsDrawnFromItsDoneRunsAndSaysWhatIsLeftOut) {
  const std::string out = dir("report_sweep");
  ASSERT_EQ(qcar("sweep " + kPaper + " --set run.duration=0.2 --set run.record_every=0 "
                 "--vary actuator.delay=0:0.004:0.001 --out " + out)
                .exit_code,
            0);
  // As an interrupted sweep leaves it: the last two runs pending.
  std::string text = read_file(out + "/sweep.csv");
  for (int i = 0; i < 2; ++i) {
    const auto line = text.rfind('\n', text.size() - 2);
    text = text.substr(0, line + 1);
  }
  text += "0.003,pending,,,,,,,,,,,,,,,,,,runs/0003\n0.004,pending,,,,,,,,,,,,,,,,,,runs/0004\n";
  std::ofstream(out + "/sweep.csv") << text;
  const Result r = qcar("report " + out);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_GT(read_file(out + "/sweep.png").size(), 10000u);
}

// ---- D17. A solver's failure names where it happened ------------------------

TEST(SolverFailure, NamesTheRoleTheStepAndTheTimes) {
  const std::string out = dir("cvode_fails");
  const Result r = qcar("simulate " + kPaper + " --set plant.max_internal_steps=1 --set plant.rtol=1e-12 --out " + out);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("the plant reported an error at step 0: CVode failed with code -1 (CV_TOO_MUCH_WORK: "),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("integrating t = 0 s to 0.001 s"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("[CVODE ERROR]"), std::string::npos) << "CVODE's own print is replaced by the message";
}

}  // namespace

namespace {

// ---- D17. Distributed sweeps within what the machine can hold ---------------

TEST(Sweep, DistributedJobsAreBoundedToTheCoresAndSaySo) {
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  const std::string out = dir("sweep_jobs");
  const Result r = qcar("sweep " + kPaper + " --distributed --jobs 16 --set run.duration=0.2 --set run.record_every=0 "
                        "--vary controller.type=passive,sfc,dbc --out " + out);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("--jobs 16 with --distributed: running " + std::to_string(cores) + " at a time"),
            std::string::npos)
      << r.output;
  EXPECT_EQ(statuses(out + "/sweep.csv"), (std::vector<std::string>{"ok", "ok", "ok"}));
}

}  // namespace
