// Real-time pacing over real DDS: steps are released on the wall clock and
// each receiver takes what has arrived by its deadline. A 10 ms wall-clock
// delay on the command link must show up in the measured effective delay.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace {

const std::string kBin = QCAR_BIN_DIR;
const std::string kPaper = std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml";

// Effective delay error allowed on a loaded 2-core machine: a few steps.
constexpr double kDelayTolerance_s = 0.003;

nlohmann::json run_realtime(const std::string& name, const std::string& sets) {
  const std::string out = ::testing::TempDir() + "/qcar_rt_" + name;
  const std::string command = "timeout -k 2 60 " + kBin + "/qcar run " + kPaper +
                              " --set run.pacing=realtime --set run.duration=1 " + sets + " --out " + out + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  std::string output;
  char buffer[4096];
  while (pipe && std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  const int status = pipe ? pclose(pipe) : -1;
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << output;
  std::ifstream in(out + "/summary.json");
  std::stringstream text;
  text << in.rdbuf();
  return nlohmann::json::parse(text.str());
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

}  // namespace
