// The recorder (results/recorder.hpp): which rows reach timeseries.csv, in
// what form, the metrics over every row, and summary.json's "complete".
#include "results/recorder.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "test_support.hpp"

namespace qcar {
namespace {

namespace fs = std::filesystem;

std::string fresh_dir(const std::string& name) { return testing::fresh_temp_dir("recorder_unit_" + name); }

std::vector<std::string> lines_of(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::vector<double> values_of(const std::string& csv_line) {
  std::vector<double> values;
  std::istringstream in(csv_line);
  for (std::string field; std::getline(in, field, ',');) values.push_back(std::strtod(field.c_str(), nullptr));
  return values;
}

nlohmann::json summary_in(const std::string& dir) {
  std::ifstream in(dir + "/summary.json");
  return nlohmann::json::parse(in);
}

// The DBC on a bump that starts at once, 25 rows (k = 0..24).
Scenario short_run(const std::string& record_every) {
  return testing::scenario_with({"road.start=0", "run.duration=0.024", "run.record_every=" + record_every});
}

TEST(Recorder, WritesEveryNthRowExactlyAndTheMetricsCoverEveryRow) {
  const Scenario s = short_run("3");
  const std::string dir = fresh_dir("every_third");
  std::vector<StepRecord> rows;
  RunSummary summary;
  {
    RunRecorder recorder(s, dir);
    InProcessTransport transport(s);
    summary.outcome = run_lockstep(s, transport, [&](const StepRecord& r) {
      rows.push_back(r);
      recorder.record(r);
    });
    summary.metrics = recorder.metrics();
    summary.complete = true;
    recorder.finish(summary);
  }
  ASSERT_EQ(rows.size(), 25u);
  const std::vector<std::string> lines = lines_of(dir + "/timeseries.csv");
  ASSERT_EQ(lines.size(), 1u + 9u);  // the header, then k = 0, 3, ..., 24
  EXPECT_EQ(lines[0], kTimeseriesHeader);
  const QuarterCarModel model(s.vehicle);
  double sum_sq_body_acc = 0;
  for (const StepRecord& r : rows) {
    const double a = model.body_acceleration(Eigen::Map<const Vector4>(r.sensor().state.data()), r.applied().force_N);
    sum_sq_body_acc += a * a;
  }
  for (std::size_t i = 1; i < lines.size(); ++i) {
    const StepRecord& r = rows[(i - 1) * 3];
    const std::vector<double> v = values_of(lines[i]);
    ASSERT_EQ(v.size(), 11u) << lines[i];
    // %.17g round-trips: each value is the row's to the bit.
    EXPECT_EQ(v[0], to_seconds(r.sensor().time_ns));
    EXPECT_EQ(v[1], r.sensor().road_height_m);
    for (int j = 0; j < 4; ++j) EXPECT_EQ(v[2 + j], r.sensor().state[j]) << "state " << j << " at row " << i;
    EXPECT_EQ(v[6], r.command().force_N);
    EXPECT_EQ(v[7], r.applied().force_N);
    const Vector4 x = Eigen::Map<const Vector4>(r.sensor().state.data());
    EXPECT_EQ(v[8], model.body_acceleration(x, r.applied().force_N));
    EXPECT_EQ(v[9], QuarterCarModel::suspension_travel(x));
  }
  // The metrics are over all 25 rows, not the 9 written.
  ASSERT_GT(sum_sq_body_acc, 0.0);
  EXPECT_EQ(summary.metrics.rows, 25);
  EXPECT_DOUBLE_EQ(summary.metrics.rms_body_acc, std::sqrt(sum_sq_body_acc / 25.0));
  const nlohmann::json j = summary_in(dir);
  EXPECT_EQ(j["complete"], true);
  EXPECT_EQ(j["rows"], 25);
  EXPECT_DOUBLE_EQ(j["metrics"]["rms_body_acc"].get<double>(), summary.metrics.rms_body_acc);
}

TEST(Recorder, UntilItFinishesTheDirectorySaysTheRunIsNotFinished) {
  const Scenario s = short_run("1");
  const std::string dir = fresh_dir("unfinished");
  RunRecorder recorder(s, dir);
  const nlohmann::json before = summary_in(dir);
  EXPECT_EQ(before["complete"], false);
  EXPECT_NE(before["error"].get<std::string>().find("not finished"), std::string::npos) << before["error"];
  RunSummary summary;
  summary.complete = true;
  recorder.finish(summary);
  EXPECT_EQ(summary_in(dir)["complete"], true);
}

TEST(Recorder, WithNoRowsToWriteAnEarlierRunsTimeseriesIsRemoved) {
  const std::string dir = fresh_dir("no_rows");
  fs::create_directories(dir);
  std::ofstream(dir + "/timeseries.csv") << "t\n1\n";
  const Scenario s = short_run("0");
  RunRecorder recorder(s, dir);
  EXPECT_FALSE(fs::exists(dir + "/timeseries.csv"));
}

TEST(Recorder, ASecondRecorderOnTheSameDirectoryIsRefusedNamingTheHolder) {
  const Scenario s = short_run("1");
  const std::string dir = fresh_dir("held");
  RunRecorder first(s, dir);
  const std::string message = testing::input_error([&] { RunRecorder second(s, dir); });
  EXPECT_NE(message.find(dir), std::string::npos) << message;
}

// Words from outside the process (a participant's error, its count names,
// a stranger's host) need not be UTF-8: the summary keeps them, each bad
// byte as "\xNN", and keeps the run's own outcome.
TEST(Recorder, WordsThatAreNotUtf8AreWrittenEscapedAndTheOutcomeStands) {
  const Scenario s = short_run("1");
  const std::string dir = fresh_dir("latin1");
  RunRecorder recorder(s, dir);
  RunSummary summary;
  summary.complete = true;
  DistributedReport report;
  ParticipantInfo controller;
  controller.role = "controller";
  controller.host = "h\xf4" "te";
  controller.exit_message = "\xe9" "chec du contr\xf4" "le";
  controller.counts = {{"\xe9" "checs", 3}, {"steps", 25}};
  report.participants.push_back(controller);
  summary.distributed = report;
  recorder.finish(summary);
  const nlohmann::json written = summary_in(dir);
  EXPECT_EQ(written["complete"], true);
  EXPECT_TRUE(written["error"].is_null()) << written["error"];
  const nlohmann::json& p = written["participants"][0];
  EXPECT_EQ(p["host"], "h\\xf4te");
  EXPECT_EQ(p["exit_message"], "\\xe9chec du contr\\xf4le");
  EXPECT_EQ(p["counts"]["\\xe9checs"], 3);
  EXPECT_EQ(p["counts"]["steps"], 25);

  RunSummary failed;
  failed.error = "the controller aborted the run at step 7: \xe9" "chec";
  const nlohmann::json failed_json = nlohmann::json::parse(summary_json(s, failed));
  EXPECT_EQ(failed_json["complete"], false);
  EXPECT_EQ(failed_json["error"], "the controller aborted the run at step 7: \\xe9chec");
}

}  // namespace
}  // namespace qcar
