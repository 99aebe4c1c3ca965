// The sweep's plan (axes, cross product, shards) and its tables (merge,
// resume), with real in-process runs of a short scenario.
#include "studies/sweep.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "results/recorded_run.hpp"
#include "test_support.hpp"

namespace qcar {
namespace {

namespace fs = std::filesystem;

std::string read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string fresh_dir(const std::string& name) { return testing::fresh_temp_dir("sweep_unit_" + name); }

RunSummary run_in_process(const Scenario& s, const std::string& dir) { return simulate_in_process(s, dir); }

// A short sweep of the paper scenario: 3 delays x 2 controllers = 6 runs.
SweepOptions six_runs(const std::string& out_dir) {
  SweepOptions o;
  o.scenario_path = testing::paper_scenario_path();
  o.base_overrides = {"run.duration=0.05", "run.record_every=0"};
  o.varies = {"actuator.delay=0.01:0.03:0.01", "controller.type=sfc,dbc"};
  o.out_dir = out_dir;
  o.jobs = 2;
  return o;
}

TEST(SweepPlan, ARangeIsInclusiveAndAListKeepsItsOrder) {
  const SweepAxis range = parse_vary("actuator.delay=0:0.002:0.001");
  ASSERT_EQ(range.keys, std::vector<std::string>{"actuator.delay"});
  ASSERT_EQ(range.tuples.size(), 3u);
  const SweepAxis list = parse_vary("controller.type=dbc,sfc,passive");
  ASSERT_EQ(list.tuples.size(), 3u);
  EXPECT_EQ(list.tuples[0][0], "dbc");
  EXPECT_EQ(list.tuples[2][0], "passive");
}

TEST(SweepPlan, KeysVariedTogetherTakeOneValueEach) {
  const SweepAxis joint = parse_vary("actuator.delay,controller.model_delay=0.01,0.02");
  ASSERT_EQ(joint.keys.size(), 2u);
  ASSERT_EQ(joint.tuples.size(), 2u);
  EXPECT_EQ(joint.tuples[1].size(), 2u);
  EXPECT_EQ(joint.tuples[1][0], joint.tuples[1][1]);
}

TEST(SweepPlan, AMalformedOrUnknownVaryIsNamed) {
  EXPECT_NE(testing::input_error([] { parse_vary("actuator.delay"); }).find("actuator.delay"), std::string::npos);
  EXPECT_NE(testing::input_error([] { parse_vary("no.such_key=1,2"); }).find("no.such_key"), std::string::npos);
  EXPECT_NE(testing::input_error([] { parse_vary("actuator.delay=0:1:0"); }).find("actuator.delay"),
            std::string::npos);
}

TEST(SweepPlan, TheFirstAxisVariesSlowest) {
  const CrossProduct plan({parse_vary("actuator.delay=0.01,0.02"), parse_vary("controller.type=sfc,dbc,passive")});
  ASSERT_EQ(plan.size(), 6u);
  EXPECT_EQ(plan[0].overrides, (std::vector<std::string>{"actuator.delay=0.01", "controller.type=sfc"}));
  EXPECT_EQ(plan[1].overrides, (std::vector<std::string>{"actuator.delay=0.01", "controller.type=dbc"}));
  EXPECT_EQ(plan[3].overrides, (std::vector<std::string>{"actuator.delay=0.02", "controller.type=sfc"}));
}

TEST(SweepPlan, APlanBeyondTheBoundIsRefusedBeforeAnyRun) {
  // 1001 x 1001 > kMaxSweepRuns
  const std::string message = testing::input_error([] {
    CrossProduct({parse_vary("actuator.delay=0:1:0.001"), parse_vary("controller.model_delay=0:1:0.001")});
  });
  EXPECT_NE(message.find(std::to_string(kMaxSweepRuns)), std::string::npos) << message;
}

TEST(SweepShards, EachRunBelongsToExactlyOneSlice) {
  std::set<std::size_t> seen;
  for (int k = 0; k < 3; ++k) {
    const SweepShard shard = parse_shard(std::to_string(k) + "/3");
    for (std::size_t i = 0; i < 10; ++i) {
      if (shard.contains(i)) {
        EXPECT_TRUE(seen.insert(i).second) << i;
      }
    }
  }
  EXPECT_EQ(seen.size(), 10u);
}

TEST(SweepShards, ABadSliceIsNamed) {
  for (const char* bad : {"3/3", "0/0", "-1/2", "a/b", "1", "1/2/3"})
    EXPECT_NE(testing::input_error([&] { parse_shard(bad); }).find(bad), std::string::npos) << bad;
}

TEST(SweepMerge, TheMergedShardsEqualTheWholeSweepByteForByte) {
  const std::string whole = fresh_dir("whole");
  const SweepResult all = run_sweep(six_runs(whole), run_in_process);
  ASSERT_EQ(all.runs, 6u);
  ASSERT_EQ(all.failed + all.not_done, 0u);
  std::vector<std::string> shards;
  for (int k = 0; k < 2; ++k) {
    shards.push_back(fresh_dir("shard" + std::to_string(k)));
    SweepOptions o = six_runs(shards.back());
    o.shard = parse_shard(std::to_string(k) + "/2");
    const SweepResult part = run_sweep(o, run_in_process);
    EXPECT_EQ(part.runs, 3u);
  }
  const std::string merged = fresh_dir("merged");
  const SweepResult m = merge_sweeps(shards, merged);
  EXPECT_EQ(m.runs, 6u);
  EXPECT_EQ(m.diverged, all.diverged);
  EXPECT_EQ(read(merged + "/sweep.csv"), read(whole + "/sweep.csv"));
  EXPECT_TRUE(fs::exists(merged + "/runs/0005/summary.json"));
}

TEST(SweepMerge, AMissingSliceIsRefusedBeforeAnythingIsWritten) {
  const std::string shard = fresh_dir("lone_shard");
  SweepOptions o = six_runs(shard);
  o.shard = parse_shard("0/2");
  run_sweep(o, run_in_process);
  const std::string merged = fresh_dir("lone_merged");
  const std::string message = testing::input_error([&] { merge_sweeps({shard}, merged); });
  EXPECT_NE(message.find("1/2"), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(merged + "/sweep.csv"));
  EXPECT_TRUE(fs::exists(shard + "/runs/0000/summary.json")) << "the shard's runs stay where they were";
}

TEST(SweepResume, AFailedRunRunsAgainAndTheTableEqualsAnUninterruptedSweep) {
  const std::string whole = fresh_dir("resume_whole");
  run_sweep(six_runs(whole), run_in_process);
  const std::string dir = fresh_dir("resume");
  int calls = 0;
  const SweepRunner failing_once = [&](const Scenario& s, const std::string& out) {
    if (++calls == 1) throw Error("injected failure");
    return run_in_process(s, out);
  };
  SweepOptions o = six_runs(dir);
  o.jobs = 1;  // the first call is run 0
  const SweepResult first = run_sweep(o, failing_once);
  EXPECT_EQ(first.failed, 1u);
  EXPECT_NE(read(dir + "/sweep.csv").find("failed: injected failure"), std::string::npos);
  const SweepResult again = resume_sweep(dir, 1, false, run_in_process);
  EXPECT_EQ(again.failed, 0u);
  EXPECT_EQ(again.resumed, 5u);
  EXPECT_EQ(read(dir + "/sweep.csv"), read(whole + "/sweep.csv"));
}

// A sweep over a road read from a CSV file, two controllers; with
// `vary_file`, also over the file itself (two roads).
SweepOptions sweep_over_road_file(const std::string& out_dir, const std::string& road, const std::string& other_road,
                                  bool vary_file) {
  SweepOptions o;
  o.scenario_path = testing::paper_scenario_path();
  o.base_overrides = {"run.duration=0.05", "run.record_every=0", "road.type=csv", "road.start=0", "road.file=" + road};
  o.varies = {"controller.type=sfc,dbc"};
  if (vary_file) o.varies.push_back("road.file=" + road + "," + other_road);
  o.out_dir = out_dir;
  o.jobs = 1;
  return o;
}

void write_road(const std::string& path, double height_m) {
  std::ofstream(path) << "distance,height\n0,0\n0.5," << height_m << "\n5,0\n";
}

TEST(SweepResume, ADataFileEditedSinceTheSweepStartedIsRefusedNamingIt) {
  const std::string dir = fresh_dir("resume_edited_road");
  const std::string road = fresh_dir("resume_edited_road_file") + ".csv";
  write_road(road, 0.05);
  run_sweep(sweep_over_road_file(dir, road, road, false), run_in_process);
  const std::string table = read(dir + "/sweep.csv");
  // The same path, other bytes: the runs kept would not be the runs the
  // file now gives. Before, they were kept, beside any new ones.
  write_road(road, 0.08);
  const std::string message = testing::input_error([&] { resume_sweep(dir, 1, false, run_in_process); });
  EXPECT_NE(message.find("road.file"), std::string::npos) << message;
  EXPECT_NE(message.find(road), std::string::npos) << message;
  EXPECT_NE(message.find("changed since the sweep started"), std::string::npos) << message;
  EXPECT_EQ(read(dir + "/sweep.csv"), table);  // nothing rewritten
  // Put back as it was, the sweep resumes, keeping its runs.
  write_road(road, 0.05);
  EXPECT_EQ(resume_sweep(dir, 1, false, run_in_process).resumed, 2u);
}

TEST(SweepResume, APlanFromBeforeTheContentsWereKeptStillResumes) {
  const std::string dir = fresh_dir("resume_old_plan");
  const std::string road = fresh_dir("resume_old_plan_road") + ".csv";
  write_road(road, 0.05);
  run_sweep(sweep_over_road_file(dir, road, road, false), run_in_process);
  // sweep.json as qcar wrote it before: no "data_files".
  nlohmann::json plan = nlohmann::json::parse(read(dir + "/sweep.json"));
  ASSERT_TRUE(plan.contains("data_files"));
  plan.erase("data_files");
  std::ofstream(dir + "/sweep.json") << plan.dump(2) << "\n";
  EXPECT_EQ(resume_sweep(dir, 1, false, run_in_process).resumed, 2u);
}

TEST(SweepResume, AVariedDataFileEditedSinceTheSweepStartedIsRefusedToo) {
  const std::string dir = fresh_dir("resume_edited_varied_road");
  const std::string road = fresh_dir("resume_varied_road_a") + ".csv";
  const std::string other = fresh_dir("resume_varied_road_b") + ".csv";
  write_road(road, 0.05);
  write_road(other, 0.03);
  run_sweep(sweep_over_road_file(dir, road, other, true), run_in_process);
  write_road(other, 0.04);  // only runs of the second value read it
  const std::string message = testing::input_error([&] { resume_sweep(dir, 1, false, run_in_process); });
  EXPECT_NE(message.find(other), std::string::npos) << message;
}

TEST(SweepMerge, ShardsThatReadDifferentDataFileContentsAreNotOneSweep) {
  const std::string road = fresh_dir("merge_road_file") + ".csv";
  write_road(road, 0.05);
  SweepOptions a = sweep_over_road_file(fresh_dir("merge_road_0"), road, road, false);
  a.shard = {0, 2};
  run_sweep(a, run_in_process);
  write_road(road, 0.08);
  SweepOptions b = sweep_over_road_file(fresh_dir("merge_road_1"), road, road, false);
  b.shard = {1, 2};
  run_sweep(b, run_in_process);
  const std::string message =
      testing::input_error([&] { merge_sweeps({a.out_dir, b.out_dir}, fresh_dir("merge_road_out")); });
  EXPECT_NE(message.find("road.file"), std::string::npos) << message;
}

}  // namespace
}  // namespace qcar
