// Runs the real qcar binary: exit codes, messages, files and the paper's
// qualitative results.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "command_helpers.hpp"

namespace {

using Result = qcar::testing::CommandResult;
using qcar::testing::read_file;

Result qcar(const std::string& args) { return qcar::testing::run_command(std::string(QCAR_BIN) + " " + args); }

const std::string kPaper = std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml";

std::string out_dir(const std::string& name) { return ::testing::TempDir() + "/qcar_cli_" + name; }

std::string read(const std::string& path) { return read_file(path); }

nlohmann::json summary(const std::string& dir) { return nlohmann::json::parse(read(dir + "/summary.json")); }

int count_lines(const std::string& text) {
  int n = 0;
  for (char c : text) n += c == '\n';
  return n;
}

nlohmann::json simulate(const std::string& name, const std::string& sets) {
  const std::string dir = out_dir(name);
  const Result r = qcar("simulate " + kPaper + " " + sets + " --out " + dir);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return summary(dir);
}

TEST(QcarSimulate, WritesTimeseriesAndSummary) {
  const std::string dir = out_dir("paper");
  const Result r = qcar("simulate " + kPaper + " --out " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("rms body acc"), std::string::npos);
  const std::string csv = read(dir + "/timeseries.csv");
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "t,road_disp,wheel_disp,body_disp,wheel_vel,body_vel,force_cmd,force_applied,body_acc,susp_travel,"
            "tire_load");
  EXPECT_EQ(count_lines(csv), 3002);  // header + rows k = 0..3000
  EXPECT_NE(csv.find("\n3,"), std::string::npos) << "t = 3 s is the last row";
  const auto s = summary(dir);
  EXPECT_TRUE(s["complete"].get<bool>());
  EXPECT_FALSE(s["diverged"].get<bool>());
  EXPECT_TRUE(s["diverged_at"].is_null());
  for (const char* m : {"rms_body_acc", "peak_body_disp", "peak_susp_travel", "rms_tire_load"})
    EXPECT_GT(s["metrics"][m].get<double>(), 0.0) << m;
  EXPECT_TRUE(s["stability"]["stable"].get<bool>());
  EXPECT_EQ(s["scenario"]["vehicle"]["m2"].get<double>(), 320.0);
  EXPECT_EQ(s["scenario"]["controller"]["type"].get<std::string>(), "dbc");
  EXPECT_TRUE(s.contains("qcar_version"));
}

TEST(QcarSimulate, RunsAreByteIdentical) {
  const Result a = qcar("simulate " + kPaper + " --out " + out_dir("repeat_a"));
  const Result b = qcar("simulate " + kPaper + " --out " + out_dir("repeat_b"));
  ASSERT_EQ(a.exit_code, 0);
  ASSERT_EQ(b.exit_code, 0);
  EXPECT_EQ(read(out_dir("repeat_a") + "/timeseries.csv"), read(out_dir("repeat_b") + "/timeseries.csv"));
  EXPECT_EQ(read(out_dir("repeat_a") + "/summary.json"), read(out_dir("repeat_b") + "/summary.json"));
}

TEST(QcarSimulate, ReproducesThePapersQualitativeResults) {
  const auto passive = simulate("passive", "--set controller.type=passive");
  const auto sfc0 = simulate("sfc0", "--set controller.type=sfc --set actuator.delay=0");
  const auto sfc35 = simulate("sfc35", "--set controller.type=sfc");
  const auto dbc35 = simulate("dbc35", "--set controller.type=dbc");
  auto metric = [](const nlohmann::json& s, const char* m) { return s["metrics"][m].get<double>(); };

  // SFC without delay suppresses body motion.
  EXPECT_TRUE(sfc0["stability"]["stable"].get<bool>());
  EXPECT_LT(metric(sfc0, "peak_body_disp"), 0.5 * metric(passive, "peak_body_disp"));
  EXPECT_LT(metric(sfc0, "rms_body_acc"), 0.5 * metric(passive, "rms_body_acc"));
  // SFC with 35 ms grows without bound.
  EXPECT_FALSE(sfc35["stability"]["stable"].get<bool>());
  EXPECT_GT(metric(sfc35, "peak_body_disp"), 10 * metric(passive, "peak_body_disp"));
  // DBC with 35 ms is stable and beats passive on both comfort and road holding.
  EXPECT_TRUE(dbc35["stability"]["stable"].get<bool>());
  EXPECT_FALSE(dbc35["diverged"].get<bool>());
  EXPECT_LT(metric(dbc35, "rms_body_acc"), metric(passive, "rms_body_acc"));
  EXPECT_LT(metric(dbc35, "rms_tire_load"), metric(passive, "rms_tire_load"));
}

TEST(QcarSimulate, DivergenceStopsCleanlyWithoutNaN) {
  const std::string dir = out_dir("diverge");
  const Result r =
      qcar("simulate " + kPaper + " --set controller.type=sfc --set run.abort_above=0.1 --out " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("DIVERGED"), std::string::npos);
  const auto s = summary(dir);
  EXPECT_TRUE(s["diverged"].get<bool>());
  const double at = s["diverged_at"].get<double>();
  EXPECT_GT(at, 0.0);
  EXPECT_LT(at, 3.0);
  const std::string csv = read(dir + "/timeseries.csv");
  EXPECT_EQ(csv.find("nan"), std::string::npos);
  EXPECT_EQ(csv.find("inf"), std::string::npos);
  EXPECT_EQ(count_lines(csv), s["rows"].get<int>() + 1);
}

TEST(QcarSimulate, RecordEveryThinsRowsButNotMetrics) {
  const auto full = simulate("every1", "");
  const auto thinned = simulate("every10", "--set run.record_every=10");
  const auto none = simulate("every0", "--set run.record_every=0");
  EXPECT_EQ(count_lines(read(out_dir("every10") + "/timeseries.csv")), 302);
  EXPECT_FALSE(std::ifstream(out_dir("every0") + "/timeseries.csv").good());
  EXPECT_EQ(full["metrics"], thinned["metrics"]);
  EXPECT_EQ(full["metrics"], none["metrics"]);
}

struct BadCommand {
  const char* name;
  std::string args;
  std::string must_mention;
};

void PrintTo(const BadCommand& b, std::ostream* os) { *os << b.name; }

class QcarRejects : public ::testing::TestWithParam<BadCommand> {};

TEST_P(QcarRejects, WithExitCode2AndANamedCause) {
  const Result r = qcar(GetParam().args);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find(GetParam().must_mention), std::string::npos) << r.output;
}

INSTANTIATE_TEST_SUITE_P(
    Table, QcarRejects,
    ::testing::Values(
        BadCommand{"UnknownKey", "simulate " + kPaper + " --set vehicle.mass=3 --out /tmp/qcar_x", "vehicle.mass"},
        BadCommand{"WrongType", "simulate " + kPaper + " --set run.seed=abc --out /tmp/qcar_x", "run.seed"},
        BadCommand{"DelayNotMultiple", "simulate " + kPaper + " --set actuator.delay=0.0005 --out /tmp/qcar_x",
                   "actuator.delay"},
        BadCommand{"NegativeMass", "simulate " + kPaper + " --set vehicle.m1=-45 --out /tmp/qcar_x", "vehicle.m1"},
        BadCommand{"MissingScenario", "simulate /nonexistent.toml --out /tmp/qcar_x", "/nonexistent.toml"},
        BadCommand{"MissingOut", "simulate " + kPaper, "--out"},
        BadCommand{"NoSubcommand", "", "subcommand"},
        BadCommand{"UnknownSubcommand", "fly", "fly"},
        BadCommand{"PreviewNotThroughRelays",
                   "run " + kPaper +
                       " --set controller.road=preview --set run.pacing=realtime --set run.wall_clock_links=qcar-link"
                       " --out /tmp/qcar_x",
                   "the relays do not carry the road preview"},
        BadCommand{"RealtimeNeedsDds", "simulate " + kPaper + " --set run.pacing=realtime --out /tmp/qcar_x",
                   "use qcar run"},
        BadCommand{"RunBadDdsConfig", "run " + kPaper + " --dds-config /nonexistent/dds.xml --out /tmp/qcar_x",
                   "DDS configuration"},
        BadCommand{"MarginBadKey", "margin " + kPaper + " --set controller.kind=sfc", "controller.kind"},
        BadCommand{"LinkRelaysNeedRealtime", "run " + kPaper + " --set run.wall_clock_links=qcar-link --out /tmp/qcar_x",
                   "run.wall_clock_links = \"qcar-link\": needs run.pacing = \"realtime\""}),
    [](const auto& test) { return std::string(test.param.name); });

TEST(QcarMargin, ReportsSfcDelayMargins) {
  const Result r = qcar("margin " + kPaper + " --set controller.type=sfc --max-delay-steps 60");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("largest stable actuator delay"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("continuous SFC: crossover"), std::string::npos) << r.output;
}

// The road estimate drops the residual's part along the actuator's input,
// where a delay mismatch shows, and so holds as long as the paper's DBC:
// 0..89 steps, 54 extra on either link (issue #18). So does the preview with
// P < D, whose rest of the horizon is the estimate; the raw form holds only
// at the modelled delay. The preview over all of D is exogenous.
TEST(QcarMargin, ShowsTheRoadTermsDelayToleranceBesideThePapersDbc) {
  const auto expect_lines = [](const std::string& sets, const std::vector<std::string>& lines) {
    const Result r = qcar("margin " + kPaper + " " + sets + " --max-delay-steps 100");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    for (const auto& line : lines) EXPECT_NE(r.output.find(line), std::string::npos) << sets << ": " << line << "\n" << r.output;
  };
  const std::vector<std::string> papers = {
      "stable around the scenario's delay: 0..89 steps",
      "the paper's DBC (controller.road = ignore), for comparison: stable 0..89 steps",
      "extra network delay tolerated on the sensor link: 54 steps",
      "extra network delay tolerated on the command link: 54 steps"};
  expect_lines("--set controller.road=estimate", papers);
  expect_lines("--set controller.road=preview --set controller.preview=0.017", papers);
  expect_lines("--set controller.road=preview", papers);
  expect_lines("--set controller.road=estimate_raw",
               {"stable around the scenario's delay: 35..35 steps",
                "the paper's DBC (controller.road = ignore), for comparison: stable 0..89 steps",
                "extra network delay tolerated on the sensor link: 0 steps",
                "extra network delay tolerated on the command link: 0 steps"});
}

// summary.json names the road estimator a run used, and how much of the
// horizon it covers; none without one.
TEST(QcarSimulate, SummaryNamesTheRoadEstimator) {
  const auto estimator = [](const std::string& name, const std::string& sets) {
    return simulate("road_estimator_" + name, "--set run.duration=0.1 " + sets)["road_estimator"];
  };
  const auto separated = estimator("estimate", "--set controller.road=estimate");
  EXPECT_EQ(separated["name"], "estimate");
  EXPECT_EQ(separated["steps"], 35);
  EXPECT_NE(separated["method"].get<std::string>().find("actuator's input direction removed"), std::string::npos);
  const auto raw = estimator("raw", "--set controller.road=estimate_raw");
  EXPECT_EQ(raw["name"], "estimate_raw");
  EXPECT_NE(raw["method"].get<std::string>().find("all of it"), std::string::npos);
  const auto remainder = estimator("preview17", "--set controller.road=preview --set controller.preview=0.017");
  EXPECT_EQ(remainder["name"], "estimate");
  EXPECT_EQ(remainder["steps"], 18);
  EXPECT_TRUE(estimator("ignore", "").is_null());
  EXPECT_TRUE(estimator("preview", "--set controller.road=preview").is_null());
}

TEST(QcarScenarioShow, PrintsEveryKeyResolved) {
  const Result r = qcar("scenario show " + kPaper + " --set vehicle.m1=50");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("m1 = 50.0"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("[controller]"), std::string::npos);
  EXPECT_NE(r.output.find("abort_above = 10.0"), std::string::npos);
}

TEST(QcarLink, RefusesAnUnknownLinkWithExitCode2) {
  const Result r = qcar::testing::run_command(std::string(QCAR_BIN_DIR) + "/qcar-link --link applied --run x");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--link"), std::string::npos) << r.output;
}

// Attached runs name a relay that never came by the command that starts it.
TEST(QcarLink, AMissingRelayIsNamedByItsCommandLine) {
  const Result r = qcar("run " + kPaper + " --attach --run qcar-cli-no-relays --discovery-timeout 1 " +
                        "--set run.pacing=realtime --set run.wall_clock_links=qcar-link --out " +
                        out_dir("missing_relays"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("qcar-link --link sensor (never seen), qcar-link --link command (never seen)"),
            std::string::npos)
      << r.output;
}

TEST(QcarHelp, HasExamples) {
  const Result r = qcar("--help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.output.find("Examples:"), std::string::npos);
  EXPECT_NE(r.output.find("simulate"), std::string::npos);
}

// Each subcommand's help has examples of its own, not the top-level list.
TEST(QcarHelp, EverySubcommandHasItsOwnExamples) {
  for (const std::string sub : {"simulate", "run", "watch", "sweep", "paper", "report", "margin", "scenario",
                                "scenario show", "scenario keys"}) {
    const Result r = qcar(sub + " --help");
    EXPECT_EQ(r.exit_code, 0) << sub;
    EXPECT_NE(r.output.find("Example"), std::string::npos) << sub << ":\n" << r.output;
    EXPECT_NE(r.output.find("  qcar " + sub), std::string::npos) << sub << ":\n" << r.output;
    EXPECT_EQ(r.output.find("Each subcommand has --help"), std::string::npos) << sub << " inherits the top-level help";
  }
}

}  // namespace

namespace {

TEST(QcarScenarioKeys, DocumentationMatchesTheValidatorsTable) {
  const Result r = qcar("scenario keys");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("| `actuator.delay` | float | `0.035` | s |"), std::string::npos) << r.output;
  const std::string doc = read(std::string(QCAR_SOURCE_DIR) + "/docs/scenario-keys.md");
  EXPECT_NE(doc.find(r.output), std::string::npos)
      << "docs/scenario-keys.md is stale: regenerate it from `qcar scenario keys`";
}

}  // namespace

namespace {

std::vector<std::vector<std::string>> read_csv(const std::string& path) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(read(path));
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> fields;
    std::stringstream s(line);
    std::string f;
    while (std::getline(s, f, ',')) fields.push_back(f);
    rows.push_back(fields);
  }
  return rows;
}

std::size_t column(const std::vector<std::string>& header, const std::string& name) {
  for (std::size_t i = 0; i < header.size(); ++i)
    if (header[i] == name) return i;
  ADD_FAILURE() << "no column " << name;
  return 0;
}

TEST(QcarSweep, SfcStabilityBoundaryEqualsMargin) {
  const std::string dir = out_dir("sweep_boundary");
  const Result r = qcar("sweep " + kPaper +
                        " --set controller.type=sfc --set run.record_every=0 --set run.duration=0.5"
                        " --vary actuator.delay=0:0.04:0.001 --out " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto rows = read_csv(dir + "/sweep.csv");
  ASSERT_EQ(rows.size(), 42u);
  const auto stable = column(rows[0], "stable"), delay = column(rows[0], "actuator.delay");
  double boundary = -1;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    if (rows[i][stable] != "true") break;
    boundary = std::stod(rows[i][delay]);
  }
  const Result m = qcar("margin " + kPaper + " --set controller.type=sfc --max-delay-steps 60");
  ASSERT_EQ(m.exit_code, 0) << m.output;
  char expected[96];
  std::snprintf(expected, sizeof expected, "largest stable actuator delay: %d steps", static_cast<int>(boundary * 1000 + 0.5));
  EXPECT_NE(m.output.find(expected), std::string::npos) << "sweep boundary " << boundary << " s; margin said:\n"
                                                        << m.output;
  EXPECT_NEAR(boundary, 0.029, 1e-12);
}

TEST(QcarSweep, AnInvalidCombinationIsARowNotACrash) {
  const std::string dir = out_dir("sweep_invalid");
  const Result r = qcar("sweep " + kPaper + " --set run.duration=0.2 --vary actuator.delay=0.0305,0.03 --out " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto rows = read_csv(dir + "/sweep.csv");
  ASSERT_EQ(rows.size(), 3u);
  const auto status = column(rows[0], "status");
  EXPECT_EQ(rows[1][status].rfind("invalid: ", 0), 0u) << rows[1][status];
  EXPECT_EQ(rows[2][status], "ok");
}

TEST(QcarSweep, DistributedRowsEqualInProcessRows) {
  const std::string vary = " --set run.duration=0.3 --vary controller.type=passive,sfc,dbc --out ";
  const Result a = qcar("sweep " + kPaper + vary + out_dir("sweep_inproc"));
  const Result b = qcar("sweep " + kPaper + " --distributed" + vary + out_dir("sweep_dds"));
  ASSERT_EQ(a.exit_code, 0) << a.output;
  ASSERT_EQ(b.exit_code, 0) << b.output;
  std::string errors;  // a failed distributed row keeps its full error, with logs, in its summary.json
  for (const char* run : {"0000", "0001", "0002"}) {
    const auto summary = nlohmann::json::parse(read(out_dir("sweep_dds") + "/runs/" + run + "/summary.json"));
    if (summary["error"].is_string()) errors += summary["error"].get<std::string>() + "\n";
  }
  EXPECT_EQ(read(out_dir("sweep_inproc") + "/sweep.csv"), read(out_dir("sweep_dds") + "/sweep.csv")) << errors;
  EXPECT_EQ(read(out_dir("sweep_inproc") + "/runs/0002/timeseries.csv"),
            read(out_dir("sweep_dds") + "/runs/0002/timeseries.csv"));
}

// The sweep of the shard tests: 20 runs, unevenly divisible by 3 and 4.
const std::string kShardedSweep = " --vary actuator.delay,controller.model_delay=0:0.009:0.001"
                                  " --vary controller.type=sfc,dbc --set run.duration=0.3";

std::string shard_dir(const std::string& name, int k) { return out_dir(name + "_" + std::to_string(k)); }

// Runs the N shards of kShardedSweep into NAME_0..NAME_{N-1}; their directories.
std::vector<std::string> run_shards(const std::string& name, int n) {
  std::vector<std::string> dirs;
  for (int k = 0; k < n; ++k) {
    dirs.push_back(shard_dir(name, k));
    std::filesystem::remove_all(dirs.back());
    const Result r = qcar("sweep " + kPaper + kShardedSweep + " --shard " + std::to_string(k) + "/" +
                          std::to_string(n) + " --out " + dirs.back());
    EXPECT_EQ(r.exit_code, 0) << r.output;
  }
  return dirs;
}

std::string joined(const std::vector<std::string>& dirs) {
  std::string text;
  for (const auto& d : dirs) text += " " + d;
  return text;
}

// Slice K of N holds the runs i with i mod N = K, each with its index; the
// merge gives the unsharded sweep.csv byte for byte and every run's files.
TEST(QcarSweep, ShardsMergeIntoTheUnshardedSweepByteForByte) {
  const std::string whole = out_dir("shard_whole"), merged = out_dir("shard_merged");
  std::filesystem::remove_all(merged);
  std::filesystem::remove_all(merged + "_again");
  ASSERT_EQ(qcar("sweep " + kPaper + kShardedSweep + " --out " + whole).exit_code, 0);
  const auto dirs = run_shards("shard4", 4);
  const auto rows = read_csv(dirs[1] + "/sweep.csv");
  ASSERT_EQ(rows.size(), 1u + 5u);  // runs 1, 5, 9, 13, 17
  EXPECT_EQ(rows[2][column(rows[0], "run_dir")], "runs/0005");
  const Result m = qcar("sweep --merge" + joined(dirs) + " --out " + merged);
  ASSERT_EQ(m.exit_code, 0) << m.output;
  EXPECT_EQ(read(merged + "/sweep.csv"), read(whole + "/sweep.csv"));
  for (const char* run : {"0000", "0005", "0019"})
    EXPECT_EQ(read(merged + "/runs/" + run + "/timeseries.csv"), read(whole + "/runs/" + run + "/timeseries.csv"))
        << run;
  EXPECT_FALSE(std::filesystem::exists(dirs[1] + "/runs/0005")) << "moved, not copied";
  // Merging again: the runs went to the first merge, and a sweep.csv whose
  // rows point at no directory would say all is well (#17, defect 3).
  const Result again = qcar("sweep --merge" + joined(dirs) + " --out " + merged + "_again");
  EXPECT_EQ(again.exit_code, 1) << again.output;
  EXPECT_NE(again.output.find("20 run(s) with results have no directory: " + dirs[0] + "/runs/0000"),
            std::string::npos)
      << again.output;
  EXPECT_FALSE(std::filesystem::exists(merged + "_again/sweep.csv"));
}

// A shard from another sweep, a slice given twice or missing, and a merge
// into an earlier one: refused with exit 2, naming it, before anything moves.
TEST(QcarSweep, MergeRefusesShardsThatDoNotMakeOneSweep) {
  const auto dirs = run_shards("shard3", 3);
  const std::string other = out_dir("shard_other");
  std::filesystem::remove_all(other);
  ASSERT_EQ(qcar("sweep " + kPaper + kShardedSweep + " --set run.seed=7 --shard 1/3 --out " + other).exit_code, 0);
  const std::string out = out_dir("shard3_merged");
  std::filesystem::remove_all(out);
  const Result foreign = qcar("sweep --merge " + dirs[0] + " " + other + " " + dirs[2] + " --out " + out);
  EXPECT_EQ(foreign.exit_code, 2);
  EXPECT_NE(foreign.output.find(other + ": a shard of another sweep"), std::string::npos) << foreign.output;
  const Result missing = qcar("sweep --merge " + dirs[0] + " " + dirs[2] + " --out " + out);
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.output.find("1 of 3 shard(s) missing: 1/3"), std::string::npos) << missing.output;
  const Result twice = qcar("sweep --merge " + dirs[0] + " " + dirs[1] + " " + dirs[1] + " --out " + out);
  EXPECT_EQ(twice.exit_code, 2);
  EXPECT_NE(twice.output.find("are both shard 1/3"), std::string::npos) << twice.output;
  const Result into_shard = qcar("sweep --merge" + joined(dirs) + " --out " + dirs[0]);
  EXPECT_EQ(into_shard.exit_code, 2);
  EXPECT_NE(into_shard.output.find("is one of the shard directories"), std::string::npos) << into_shard.output;
  EXPECT_FALSE(std::filesystem::exists(out + "/sweep.csv"));
  EXPECT_TRUE(std::filesystem::exists(dirs[1] + "/runs/0001/summary.json")) << "nothing moved";
}

// A shard with runs not done is named with the command that completes it;
// --resume of a shard runs only that shard's missing runs, and the merge is
// then the whole sweep.
TEST(QcarSweep, AnIncompleteShardIsNamedAndItsResumeCompletesTheMerge) {
  const std::string whole = out_dir("shard_whole2"), out = out_dir("shard2_merged");
  std::filesystem::remove_all(out);
  ASSERT_EQ(qcar("sweep " + kPaper + kShardedSweep + " --out " + whole).exit_code, 0);
  const auto dirs = run_shards("shard2", 2);
  // As if shard 1 had been stopped: one run interrupted.
  std::string csv = read(dirs[1] + "/sweep.csv");
  const std::size_t status = csv.find(",ok,");  // the first run's status, after its varied values
  ASSERT_NE(status, std::string::npos);
  csv.replace(status, 4, ",interrupted,");
  std::ofstream(dirs[1] + "/sweep.csv") << csv;
  const Result incomplete = qcar("sweep --merge" + joined(dirs) + " --out " + out);
  EXPECT_EQ(incomplete.exit_code, 1);
  EXPECT_NE(incomplete.output.find("shard 1/2 (" + dirs[1] + ") is not complete: 1 of its 10 run(s)"),
            std::string::npos)
      << incomplete.output;
  EXPECT_NE(incomplete.output.find("qcar sweep --resume " + dirs[1]), std::string::npos) << incomplete.output;
  const Result resumed = qcar("sweep --resume " + dirs[1]);
  ASSERT_EQ(resumed.exit_code, 0) << resumed.output;
  EXPECT_NE(resumed.output.find("10 runs (0 diverged, 0 invalid, 0 failed, 0 not done, 9 kept from before)"),
            std::string::npos)
      << resumed.output;
  const Result merged = qcar("sweep --merge" + joined(dirs) + " --out " + out);
  ASSERT_EQ(merged.exit_code, 0) << merged.output;
  EXPECT_EQ(read(out + "/sweep.csv"), read(whole + "/sweep.csv"));
}

INSTANTIATE_TEST_SUITE_P(
    Sweep, QcarRejects,
    ::testing::Values(
        BadCommand{"SweepUnknownKey", "sweep " + kPaper + " --vary vehicle.mass=1,2 --out /tmp/qcar_x", "vehicle.mass"},
        BadCommand{"SweepWrongType", "sweep " + kPaper + " --vary run.seed=1,x --out /tmp/qcar_x", "run.seed"},
        BadCommand{"SweepBadRange", "sweep " + kPaper + " --vary actuator.delay=0:1 --out /tmp/qcar_x",
                   "actuator.delay=0:1"},
        BadCommand{"SweepNegativeStep", "sweep " + kPaper + " --vary actuator.delay=0:0.1:-0.01 --out /tmp/qcar_x",
                   "STEP > 0"},
        BadCommand{"ShardBeyondN", "sweep " + kPaper + " --vary run.seed=1,2 --shard 4/4 --out /tmp/qcar_x",
                   "--shard 4/4: K must be 0..3 (it counts from 0)"},
        BadCommand{"ShardNotKOverN", "sweep " + kPaper + " --vary run.seed=1,2 --shard 1 --out /tmp/qcar_x",
                   "--shard 1: expected K/N"},
        BadCommand{"ShardOfNone", "sweep " + kPaper + " --vary run.seed=1,2 --shard 0/0 --out /tmp/qcar_x",
                   "N must be 1..1000000"},
        BadCommand{"MergeWithoutOut", "sweep --merge /tmp", "--merge DIR... needs --out OUT"},
        BadCommand{"MergeOfNoSweep", "sweep --merge /tmp --out /tmp/qcar_merge_x", "--merge /tmp: no sweep.json"}),
    [](const auto& test) { return std::string(test.param.name); });

}  // namespace

namespace {

TEST(QcarPaper, ProducesEveryFigureAndTheSummary) {
  const std::string dir = out_dir("paper_all");
  const Result r = qcar("paper --out " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* figure : {"fig2_road.png", "fig3_body_disp.png", "fig4_body_disp_dbc.png", "fig5_body_acc.png",
                             "fig6_control.png", "fig7_tire_load.png", "fig8_susp_travel.png",
                             "fig9_rms_vs_delay.png", "mismatch.png", "jitter.png", "step_road.png",
                             "preview_horizon.png", "actuator_mismatch.png"}) {
    const std::string png = read(dir + "/" + figure);
    EXPECT_GT(png.size(), 10000u) << figure;
    ASSERT_EQ(png.substr(1, 3), "PNG") << figure;
    // The promised size, 960 x 540 px (README): the IHDR chunk's width and height, big-endian.
    const auto be32 = [&](std::size_t at) {
      std::uint32_t v = 0;
      for (std::size_t i = 0; i < 4; ++i) v = (v << 8) | static_cast<unsigned char>(png.at(at + i));
      return v;
    };
    EXPECT_EQ(be32(16), 960u) << figure << ": width";
    EXPECT_EQ(be32(20), 540u) << figure << ": height";
  }
  const std::string md = read(dir + "/summary.md");
  EXPECT_NE(md.find("| DBC, D = 35 ms |"), std::string::npos) << md;
  EXPECT_NE(md.find("SFC critical delay:** stable up to 29 steps"), std::string::npos) << md;
  EXPECT_NE(md.find("extra network delay tolerated"), std::string::npos) << md;
  // Beyond the paper: the step-road table, with qcar's own numbers.
  EXPECT_NE(md.find("| DBC, D = 35 ms (the paper's) | 0.1891 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| DBC with the road estimate | 0.0344 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| DBC with the road preview, P = D | 0.0344 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| SFC, D = 0 | 0.0344 |"), std::string::npos) << md;
  // The road estimate keeps the paper's DBC's margins; the raw form has none.
  EXPECT_NE(md.find("- **DBC with the road estimate, D fixed at 35 ms:** stable for actuator delays 0–89 ms; extra "
                    "network delay tolerated 54 ms on the sensor link, 54 ms on the command link."),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("(`estimate_raw`), D fixed at 35 ms:** stable for actuator delays 35–35 ms; extra network "
                    "delay tolerated 0 ms on the sensor link, 0 ms on the command link."),
            std::string::npos)
      << md;
  // The mismatch study: the model at 35 ms, the actual delay off it.
  const std::string mismatch = read(dir + "/actuator_mismatch/sweep.csv");
  for (const char* row : {"0.03,estimate,ok,", "0.04,estimate,ok,", "0.03,estimate_raw,diverged,",
                          "0.035,estimate_raw,ok,", "0.03,ignore,ok,"})
    EXPECT_NE(mismatch.find(std::string("\n") + row), std::string::npos) << row << "\n" << mismatch;
}

TEST(QcarReport, DrawsARunAndRefusesAnEmptyDirectory) {
  const std::string run = out_dir("report_run");
  ASSERT_EQ(qcar("simulate " + kPaper + " --set run.duration=0.5 --out " + run).exit_code, 0);
  const Result r = qcar("report " + run);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_GT(read(run + "/run.png").size(), 10000u);
  const std::string empty = out_dir("report_empty");
  std::system(("mkdir -p " + empty).c_str());
  const Result bad = qcar("report " + empty);
  EXPECT_EQ(bad.exit_code, 2) << bad.output;
  EXPECT_NE(bad.output.find("no timeseries.csv"), std::string::npos) << bad.output;
}

}  // namespace
