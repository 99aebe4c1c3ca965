// Real-time pacing over real DDS: steps are released on the wall clock and
// each receiver takes what has arrived by its deadline. A 10 ms wall-clock
// delay on the command link must show up in the measured effective delay.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "command_helpers.hpp"

namespace {

const std::string kBin = QCAR_BIN_DIR;
const std::string kPaper = std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml";

// Effective delay error allowed on a loaded 2-core machine: a few steps.
constexpr double kDelayTolerance_s = 0.003;

// At nice -10, as the README advises for real-time runs on a busy machine:
// pacing measures the network only while the run's processes get the CPU
// The participants inherit it from qcar run. Measured with the 10 ms
// command delay under stress-ng --cpu 2, as in CI's loaded pass, 10
// alternating pairs: nice 0 -1.66..+1.88 ms, 3316-4002 late phases of
// 4004; nice -10 +0.14..+0.53 ms in 9 runs and +2.01 ms in one, 420-3560.
nlohmann::json run_realtime(const std::string& name, const std::string& sets) {
  const std::string out = ::testing::TempDir() + "/qcar_rt_" + name;
  const auto r = qcar::testing::run_command("nice -n -10 " + kBin + "/qcar run " + kPaper +
                                            " --set run.pacing=realtime --set run.duration=1 " + sets + " --out " + out,
                                            60);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return nlohmann::json::parse(qcar::testing::read_file(out + "/summary.json"));
}

void expect_effective_delay(const nlohmann::json& s, double expected_s) {
  const double measured = s["delay"]["effective"]["mean"].get<double>();
  const double error = measured - expected_s;
  std::printf("effective delay %.6f s, expected %.6f s, error %+.6f s, wall %.3f s for 1 s, %lld late phases\n",
              measured, expected_s, error, s["transport"]["wall_time_s"].get<double>(),
              static_cast<long long>(s["transport"]["overruns"].get<int>()));
  ::testing::Test::RecordProperty("effective_delay_error_s", std::to_string(error));
  EXPECT_NEAR(measured, expected_s, kDelayTolerance_s);
  EXPECT_EQ(s["transport"]["pacing"], "realtime");
}

TEST(Realtime, WithoutInjectionTheEffectiveDelayIsTheActuatorDelay) {
  expect_effective_delay(run_realtime("plain", ""), 0.035);
}

TEST(Realtime, TenMillisecondWallClockCommandDelayIsMeasured) {
  expect_effective_delay(run_realtime("command10", "--set network.command.delay=0.01"), 0.045);
}

// The same 10 ms, applied by qcar-link relays between the participants:
// one more DDS hop per link, still near the modelled delay. What it bounds:
// the mean effective delay of a 1 s run, within kDelayTolerance_s (3 steps)
// of 45 ms. Each hop that misses its step's deadline adds one step to one
// sample's delay; with every core busy a process waits for a core for up
// to a scheduler slice, which delays some samples by a step, never most of
// them. Measured (#17): idle +0.14..+0.46 ms in 6 runs; under stress-ng
// --cpu 2, as in CI's loaded pass, +0.68..+1.03 ms in 12 runs: a third of
// the bound.
TEST(Realtime, QcarLinkRelaysATenMillisecondCommandDelay) {
  const auto s = run_realtime("relay10", "--set run.wall_clock_links=qcar-link --set network.command.delay=0.01");
  expect_effective_delay(s, 0.045);
  ASSERT_EQ(s["participants"].size(), 5u);
  EXPECT_EQ(s["participants"][4]["name"], "command link");
  EXPECT_EQ(s["delay"]["network"]["command"]["applied_in"], "wall clock, by the qcar-link relay");
}

// The relay draws the link's seeded stream one sample at a time, exactly as
// the lockstep delivery schedule does: the same samples are lost.
TEST(Realtime, QcarLinkLosesWhatTheLockstepLinkLoses) {
  const std::string loss = "--set network.sensor.loss=bernoulli --set network.sensor.loss_probability=0.2";
  const auto s = run_realtime("relay_loss", "--set run.wall_clock_links=qcar-link " + loss);
  const std::string lockstep = ::testing::TempDir() + "/qcar_rt_relay_loss_lockstep";
  const auto sim = qcar::testing::run_command(
      kBin + "/qcar simulate " + kPaper + " --set run.duration=1 " + loss + " --out " + lockstep, 60);
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  const auto lockstep_summary = nlohmann::json::parse(qcar::testing::read_file(lockstep + "/summary.json"));
  const int lost = lockstep_summary["delay"]["network"]["sensor"]["lost"].get<int>();
  EXPECT_GT(lost, 150);
  ASSERT_EQ(s["participants"].size(), 5u);
  const auto& relay = s["participants"][3];
  EXPECT_EQ(relay["counts"]["relayed"], 1001 - lost) << relay.dump();
  EXPECT_EQ(relay["counts"]["dropped"], lost) << relay.dump();
  EXPECT_EQ(relay["counts"]["in_flight"], 0) << relay.dump();
  EXPECT_EQ(relay["exit_message"], "relayed " + std::to_string(1001 - lost) + " samples, dropped " + std::to_string(lost))
      << relay.dump();
}

}  // namespace

namespace {

// Issue #12 D17: the printed summary of a real-time run showed "command
// link 0" while summary.json had the nominal 0.007 s: it must say what the
// run applied, and where.
TEST(Realtime, ThePrintedSummaryShowsTheNominalWallClockDelays) {
  const std::string out = ::testing::TempDir() + "/qcar_rt_printed";
  const auto r = qcar::testing::run_command(
      kBin + "/qcar run " + kPaper +
          " --set run.pacing=realtime --set run.duration=0.3 --set network.command.delay=0.005"
          " --set network.command.jitter=exponential --set network.command.jitter_mean=0.002"
          " --set network.command.max_delay=0.05 --out " + out,
      60);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto s = nlohmann::json::parse(qcar::testing::read_file(out + "/summary.json"));
  char expected[64];
  std::snprintf(expected, sizeof expected, "command link %.6g (nominal, applied on the wall clock)",
                s["delay"]["network"]["command"]["nominal"].get<double>());
  EXPECT_NE(r.output.find(expected), std::string::npos) << expected << "\n" << r.output;
  EXPECT_EQ(r.output.find("command link 0,"), std::string::npos) << r.output;
}

}  // namespace

namespace {

// The controller's counts: of how many commands, how many had less of the
// preview arrived than their horizon; -1 when it did not count them.
std::pair<long, long> shortened_previews(const nlohmann::json& s) {
  for (const auto& p : s["participants"]) {
    if (p["name"] != "controller" || !p.contains("counts")) continue;
    const auto& counts = p["counts"];
    return {counts.value("preview_short", -1L), counts.value("preview_commands", -1L)};
  }
  return {-1, -1};
}

// On the wall clock the preview crosses the sensor link like the sensor
// samples. Without a link delay it arrives ahead of every command, and the
// run is the lockstep one.
TEST(Realtime, TheRoadPreviewArrivesAheadOfEveryCommand) {
  const auto s = run_realtime("preview", "--set controller.road=preview");
  const auto [shortened, commands] = shortened_previews(s);
  EXPECT_EQ(commands, 1001);
  EXPECT_LE(shortened, commands / 10) << "of " << commands;  // late only where the sensor sample is late too
  const auto lockstep = qcar::testing::run_command(
      kBin + "/qcar simulate " + kPaper + " --set run.duration=1 --set controller.road=preview --out " +
          ::testing::TempDir() + "/qcar_rt_preview_lockstep",
      60);
  ASSERT_EQ(lockstep.exit_code, 0) << lockstep.output;
  const auto in_process = nlohmann::json::parse(
      qcar::testing::read_file(::testing::TempDir() + "/qcar_rt_preview_lockstep/summary.json"));
  EXPECT_NEAR(s["metrics"]["rms_body_acc"].get<double>(), in_process["metrics"]["rms_body_acc"].get<double>(), 0.02);
}

// A 10 ms wall-clock sensor delay holds the last 10 ms of the horizon back:
// every command previews 35 of its 45 steps and estimates the rest. (Its
// comfort depends on the machine's load, through the estimate: 0.42 m/s²
// idle, 0.45 to 0.53 under stress-ng; recorded, not asserted. The raw
// estimate, which paired held samples too, gave 0.46 to 0.77 there.)
TEST(Realtime, ALateRoadPreviewFallsBackToTheEstimatePastWhatHasArrived) {
  const auto s = run_realtime("preview_late", "--set controller.road=preview --set network.sensor.delay=0.01 "
                                              "--set controller.compensate=network");
  const auto [shortened, commands] = shortened_previews(s);
  EXPECT_EQ(commands, 1001);
  EXPECT_GE(shortened, 990) << "of " << commands;
  EXPECT_FALSE(s["diverged"].get<bool>());
  ::testing::Test::RecordProperty("rms_body_acc", std::to_string(s["metrics"]["rms_body_acc"].get<double>()));
}

}  // namespace

// Issue #17: a trace relative to the scenario file reaches the relays and
// the receivers, whatever folder the run starts in (they never open it).
TEST(Realtime, RelaysAndReceiversUseATraceRelativeToTheScenarioFromAnyFolder) {
  const std::string d = ::testing::TempDir() + "/qcar_rt_relative_trace";
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d + "/scn");
  std::filesystem::create_directories(d + "/elsewhere");
  std::ofstream(d + "/scn/command.csv") << "0.002\n0.004\n";
  std::ofstream(d + "/scn/s.toml") << "[network.command]\ntrace = \"command.csv\"\n";
  for (const char* links : {"receiver", "qcar-link"}) {
    const auto r = qcar::testing::run_command("bash -c 'cd " + d + "/elsewhere && " + kBin +
                                                  "/qcar run ../scn/s.toml --set run.pacing=realtime "
                                                  "--set run.duration=0.3 --set run.wall_clock_links=" +
                                                  links + " --out ../out_" + links + "'",
                                              60);
    EXPECT_EQ(r.exit_code, 0) << links << ":\n" << r.output;
  }
}
