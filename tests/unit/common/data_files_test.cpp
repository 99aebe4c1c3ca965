// Data files travel with the scenario (issue #17, defect 1): a participant
// that receives the run configuration parses the orchestrator's bytes and
// never opens a path, which on another host or in another working
// directory names a file it cannot see.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "common/csv.hpp"
#include "common/data_files.hpp"
#include "common/errors.hpp"
#include "common/scenario.hpp"
#include "test_support.hpp"

namespace qcar {
namespace {

namespace fs = std::filesystem;
using testing::input_error;

std::string folder(const std::string& name) {
  const std::string d = testing::fresh_temp_dir("data_files_" + name);
  fs::create_directories(d);
  return d;
}

void write(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

// A scenario in `d` whose road and both traces are relative to it.
std::string relative_scenario(const std::string& d) {
  write(d + "/road.csv", "distance,height\n0,0\n10,0.05\n20,0\n");
  write(d + "/sensor.csv", "0.001\n0.003\n0.002\n");
  write(d + "/command.csv", "delay,weight\n0.001,1\n0.004,3\n");
  write(d + "/s.toml",
        "[road]\ntype = \"csv\"\nfile = \"road.csv\"\n"
        "[network.sensor]\ntrace = \"sensor.csv\"\n"
        "[network.command]\ntrace = \"command.csv\"\ntrace_mode = \"histogram\"\n");
  return d + "/s.toml";
}

TEST(Base64, RoundTripsEveryByteAndEveryPadding) {
  std::string all;
  for (int c = 0; c < 256; ++c) all += static_cast<char>(c);
  for (std::size_t n = 0; n <= 7; ++n) EXPECT_EQ(base64_decode(base64_encode(all.substr(0, n)), "t"), all.substr(0, n));
  EXPECT_EQ(base64_decode(base64_encode(all), "t"), all);
  EXPECT_EQ(base64_encode("foobar"), "Zm9vYmFy");  // RFC 4648, section 10
  EXPECT_EQ(base64_encode("fo"), "Zm8=");
  EXPECT_NE(input_error([] { base64_decode("Zm9", "x"); }).find("multiple of 4"), std::string::npos);
  EXPECT_NE(input_error([] { base64_decode("Zm!v", "x"); }).find("character 3"), std::string::npos);
}

TEST(DataFiles, TheRunConfigurationCarriesThemToAParticipantThatCannotOpenThem) {
  const std::string d = folder("carried");
  const Scenario sent = load_scenario(relative_scenario(d), {});
  ASSERT_EQ(sent.values.data_files.size(), 3u);
  const std::string toml = to_run_config_toml(sent.values);
  fs::remove_all(d);  // the participant's host has none of the files

  ScenarioValues values;
  load_toml_text(values, toml, "run configuration");
  const Scenario received = resolve(values);
  EXPECT_EQ(received.road.csv_distance_m, sent.road.csv_distance_m);
  EXPECT_EQ(received.road.csv_height_m, sent.road.csv_height_m);
  EXPECT_EQ(received.network.sensor.trace_delay_s, sent.network.sensor.trace_delay_s);
  EXPECT_EQ(received.network.command.trace_delay_s, sent.network.command.trace_delay_s);
  EXPECT_EQ(received.network.command.trace_weight, sent.network.command.trace_weight);
  EXPECT_EQ(received.road.file, sent.road.file);
}

TEST(DataFiles, AnAlteredCopyIsRefusedNamingTheKey) {
  const std::string d = folder("altered");
  const Scenario sent = load_scenario(relative_scenario(d), {});
  std::string toml = to_run_config_toml(sent.values);
  // One byte of road.csv's content changed on the way: "0,0" -> "0,1".
  const std::string good = base64_encode("distance,height\n0,0\n10,0.05\n20,0\n");
  const std::string bad = base64_encode("distance,height\n0,1\n10,0.05\n20,0\n");
  const auto at = toml.find(good);
  ASSERT_NE(at, std::string::npos);
  toml.replace(at, good.size(), bad);
  ScenarioValues values;
  const std::string message = input_error([&] { load_toml_text(values, toml, "run configuration"); });
  EXPECT_NE(message.find("data_files.road.file"), std::string::npos) << message;
  EXPECT_NE(message.find("arrived altered"), std::string::npos) << message;
}

TEST(DataFiles, AScenarioFileCannotSmuggleContentForAPath) {
  const std::string d = folder("smuggle");
  write(d + "/s.toml", "[data_files.\"road.file\"]\npath = \"x\"\nbytes = 0\nfnv1a64 = \"0\"\nbase64 = \"\"\n");
  const std::string message = input_error([&] { load_scenario(d + "/s.toml", {}); });
  EXPECT_NE(message.find("data_files"), std::string::npos) << message;
}

TEST(DataFiles, AChangedKeyReadsItsNewFileNotTheOldContent) {
  const std::string d = folder("changed");
  const Scenario first = load_scenario(relative_scenario(d), {});
  write(d + "/other.csv", "0,0\n5,0.2\n");
  ScenarioValues values = first.values;  // holds road.csv's content
  values.set("road.file", d + "/other.csv", "--set");
  const Scenario second = resolve(values);
  EXPECT_EQ(second.road.csv_height_m, (std::vector<double>{0, 0.2}));
  values.set("road.type", std::string("bump"), "--set");
  values.set("network.sensor.trace", std::string(""), "--set");
  EXPECT_EQ(resolve(values).values.data_files.size(), 1u);  // only the command trace is still read
}

TEST(DataFiles, TheirTotalIsBoundedAndTheFileThatCrossesTheBoundIsNamed) {
  const std::string d = folder("bounded");
  std::string big = "0,0\n";
  while (big.size() <= kMaxDataFilesBytes) big += "1,0.01\n";  // not increasing: never parsed
  write(d + "/big.csv", big);
  write(d + "/s.toml", "[road]\ntype = \"csv\"\nfile = \"big.csv\"\n");
  const std::string message = input_error([&] { load_scenario(d + "/s.toml", {}); });
  EXPECT_NE(message.find("road.file"), std::string::npos) << message;
  EXPECT_NE(message.find("big.csv"), std::string::npos) << message;
  EXPECT_NE(message.find("4194304"), std::string::npos) << message;
}

TEST(Csv, AUtf8ByteOrderMarkIsNotTakenForAHeader) {
  const NumericTable with = parse_numeric_csv("\xEF\xBB\xBF" "5,0.02\n10,0.05\n20,0\n", "bom.csv", 2);
  EXPECT_TRUE(with.header.empty());
  EXPECT_EQ(with.columns[0], (std::vector<double>{5, 10, 20}));
  const NumericTable header = parse_numeric_csv("\xEF\xBB\xBF" "distance,height\n5,0.02\n", "bom.csv", 2);
  EXPECT_EQ(header.header, (std::vector<std::string>{"distance", "height"}));
  EXPECT_EQ(header.rows(), 1u);
  const NumericTable trace = parse_numeric_csv("\xEF\xBB\xBF" "0.001\n0.002\n0.005\n", "trace.csv", 1);
  EXPECT_EQ(trace.rows(), 3u);
}

// 1e-400 underflows to 0 (strtod says ERANGE): a number, not "not a number";
// 1e400 overflows and stays refused, naming the column.
TEST(Csv, AnUnderflowIsANumberAndAnOverflowIsNot) {
  const NumericTable t = parse_numeric_csv("0,1e-400\n5,0.02\n", "tiny.csv", 2);
  EXPECT_EQ(t.columns[1][0], 0.0);
  const std::string message = input_error([] { parse_numeric_csv("distance,height\n0,1e400\n5,0.02\n", "huge.csv", 2); });
  EXPECT_NE(message.find("huge.csv"), std::string::npos) << message;
  EXPECT_NE(message.find("column 2"), std::string::npos) << message;
}

}  // namespace
}  // namespace qcar
