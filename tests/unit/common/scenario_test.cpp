#include <gtest/gtest.h>

#include <fstream>

#include "common/errors.hpp"
#include "common/scenario.hpp"
#include "test_support.hpp"

namespace qcar {
namespace {

using testing::input_error;
using testing::scenario_with;

std::string write_file(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}


TEST(Scenario, DefaultsAreThePaperTableI) {
  const Scenario s = scenario_with({});
  EXPECT_EQ(s.vehicle.m1_kg, 45);
  EXPECT_EQ(s.vehicle.m2_kg, 320);
  EXPECT_EQ(s.vehicle.k1_N_per_m, 211180);
  EXPECT_EQ(s.vehicle.k2_N_per_m, 27000);
  EXPECT_EQ(s.vehicle.b1_Ns_per_m, 20);
  EXPECT_EQ(s.vehicle.b2_Ns_per_m, 935);
  EXPECT_EQ(s.vehicle.speed_m_per_s, 20);
  EXPECT_EQ(s.run.step_ns, 1'000'000);
  EXPECT_EQ(s.run.steps(), 3000);
  EXPECT_EQ(s.actuator.delay_ns, 35'000'000);
  EXPECT_EQ(s.controller.model_delay_ns, 35'000'000);
  EXPECT_EQ(s.controller.gain, (std::array<double, 4>{-5000, -5000, -300, -15500}));
}

TEST(Scenario, PaperFileResolves) {
  const Scenario s = load_scenario(testing::paper_scenario_path(), {});
  EXPECT_EQ(s.controller.type, ControllerType::kDbc);
  EXPECT_EQ(s.road.type, RoadType::kBump);
  EXPECT_NE(s.values.entry("vehicle.m1").origin.find("paper.toml:"), std::string::npos);
}

TEST(Scenario, OverridesParseByTheKeysType) {
  const Scenario s = scenario_with({"controller.type=sfc", "controller.gain=[1, 2, 3.5, 4]", "run.seed=42",
                                    "vehicle.m1=50", "road.class=\"D\"", "road.type=iso8608"});
  EXPECT_EQ(s.controller.type, ControllerType::kSfc);
  EXPECT_EQ(s.controller.gain, (std::array<double, 4>{1, 2, 3.5, 4}));
  EXPECT_EQ(s.run.seed, 42);
  EXPECT_EQ(s.vehicle.m1_kg, 50);
  EXPECT_EQ(s.road.iso_class, 'D');
  EXPECT_EQ(s.values.entry("vehicle.m1").origin, "--set");
}

TEST(Scenario, TomlRenderingRoundTripsExactly) {
  const Scenario original = scenario_with({"vehicle.m1=45.123456789012345", "run.step=0.0005", "road.type=sine"});
  ScenarioValues reloaded;
  load_toml_text(reloaded, to_toml(original.values), "rendered");
  for (const auto& key : original.values.keys())
    EXPECT_EQ(original.values.entry(key).value, reloaded.entry(key).value) << key;
}

struct BadInput {
  const char* name;
  std::vector<std::string> overrides;
  std::vector<std::string> message_parts;  // each must appear in the error
};

void PrintTo(const BadInput& b, std::ostream* os) { *os << b.name; }

class ScenarioRejects : public ::testing::TestWithParam<BadInput> {};

TEST_P(ScenarioRejects, WithAMessageNamingTheKey) {
  const auto& c = GetParam();
  const std::string message = input_error([&] { scenario_with(c.overrides); });
  for (const auto& part : c.message_parts) EXPECT_NE(message.find(part), std::string::npos) << message;
}

INSTANTIATE_TEST_SUITE_P(
    Table, ScenarioRejects,
    ::testing::Values(
        BadInput{"UnknownKey", {"vehicle.mass=3"}, {"unknown key 'vehicle.mass'", "m1"}},
        BadInput{"UnknownSection", {"engine.power=3"}, {"unknown key 'engine.power'"}},
        BadInput{"WrongType", {"vehicle.m1=heavy"}, {"vehicle.m1", "must be a number"}},
        BadInput{"StringForNumberKey", {"vehicle.m1=\"45\""}, {"vehicle.m1", "must be a number"}},
        BadInput{"FloatForInteger", {"run.seed=1.5"}, {"run.seed", "must be an integer"}},
        BadInput{"NoEquals", {"vehicle.m1"}, {"expected key=value"}},
        BadInput{"BlockInStepOrder", {"run.schedule=step_order", "run.block=64"},
                 {"run.block = 64", "blocks are off with run.schedule = \"step_order\""}},
        BadInput{"Latin1Path", {"road.file=\xe9t\xe9.csv"}, {"road.file", "\\xe9t\\xe9.csv", "not UTF-8", "0xe9"}},
        BadInput{"Latin1InQuotes", {"road.file=\"a\xff\""}, {"road.file", "not UTF-8"}},
        BadInput{"NegativeMass", {"vehicle.m2=-320"}, {"vehicle.m2 = -320.0", "must be > 0"}},
        BadInput{"ZeroStiffness", {"vehicle.k1=0"}, {"vehicle.k1", "must be > 0"}},
        BadInput{"NonFinite", {"vehicle.b2=nan"}, {"vehicle.b2", "finite"}},
        BadInput{"InfiniteMass", {"vehicle.m1=inf"}, {"vehicle.m1", "finite"}},
        BadInput{"DelayNotWholeSteps", {"actuator.delay=0.0355"}, {"actuator.delay = 0.0355", "run.step = 0.001"}},
        BadInput{"ModelDelayNotWholeSteps",
                 {"run.step=0.002", "actuator.delay=0.034", "controller.model_delay=0.035"},
                 {"controller.model_delay = 0.035", "run.step = 0.002"}},
        BadInput{"DurationNotWholeSteps", {"run.duration=0.0105"}, {"run.duration", "run.step"}},
        BadInput{"UnknownRoad", {"road.type=gravel"}, {"road.type", "gravel", "bump"}},
        BadInput{"GainWrongLength", {"controller.gain=[1, 2, 3]"}, {"controller.gain", "4 elements"}},
        BadInput{"DelayBeyondBound", {"actuator.delay=100"}, {"actuator.delay", "<= 10"}},
        BadInput{"CellsWithoutDelay", {"actuator.delay=0", "actuator.cells=10"}, {"actuator.cells"}},
        BadInput{"CsvWithoutFile", {"road.type=csv"}, {"road.file", "needs a file"}},
        BadInput{"CsvMissing", {"road.type=csv", "road.file=/nonexistent/road.csv"}, {"road.file", "cannot open"}},
        BadInput{"RoadClass", {"road.class=Z"}, {"road.class", "one of"}},
        BadInput{"LinkDelayNotWholeSteps", {"network.command.delay=0.0105"}, {"network.command.delay", "run.step"}},
        BadInput{"LinkDelayBeyondBound", {"network.sensor.delay=11"}, {"network.sensor.delay", "<= 10"}},
        BadInput{"LinkDelayBeyondMaxDelay",
                 {"network.sensor.delay=0.5", "network.sensor.max_delay=0.2"},
                 {"network.sensor.delay", "exceeds network.sensor.max_delay"}},
        BadInput{"NegativeLinkDelay", {"network.command.delay=-0.001"}, {"network.command.delay", ">= 0"}},
        BadInput{
            "UniformJitterBelowZero",
            {"network.sensor.jitter=uniform", "network.sensor.jitter_mean=0.001", "network.sensor.jitter_std=0.002"},
            {"network.sensor.jitter_mean", "sqrt(3)"}},
        BadInput{"LossProbabilityAboveOne",
                 {"network.sensor.loss_probability=1.5"},
                 {"network.sensor.loss_probability", "<= 1"}},
        BadInput{"UnknownLossModel", {"network.command.loss=burst"}, {"network.command.loss", "gilbert_elliott"}},
        BadInput{
            "TraceMissing", {"network.sensor.trace=/nonexistent/trace.csv"}, {"network.sensor.trace", "cannot open"}},
        BadInput{"StepBeyondBound", {"run.step=2"}, {"run.step", "<= 1"}},
        BadInput{"NegativeDamping", {"vehicle.b1=-20"}, {"vehicle.b1", ">= 0"}},
        BadInput{"UnknownRoadTerm", {"controller.road=guess"}, {"controller.road", "guess", "preview"}},
        BadInput{"PreviewNotWholeSteps", {"controller.preview=0.0105"}, {"controller.preview = 0.0105", "run.step"}},
        BadInput{"PreviewNegative",
                 {"controller.preview=-0.5"},
                 {"controller.preview = -0.5", "-1 (the modelled delay D), or 0 to 10 s"}},
        BadInput{"PreviewBelowMinusOne",
                 {"controller.preview=-2"},
                 {"controller.preview", "-1 (the modelled delay D), or 0 to 10 s"}},
        BadInput{"UnknownSchedule", {"run.schedule=fast"}, {"run.schedule", "fast", "step_order"}},
        BadInput{"LookaheadBelowMinusOne", {"run.lookahead=-2"}, {"run.lookahead", ">= -1"}},
        BadInput{"RecordBatchZero", {"run.record_batch=0"}, {"run.record_batch = 0", "-1 (derived) or 1..64"}},
        BadInput{
            "RecordBatchBeyondTheIdlBound", {"run.record_batch=65"}, {"run.record_batch", "-1 (derived) or 1..64"}},
        BadInput{"RecordBatchInRealTime",
                 {"run.pacing=realtime", "run.record_batch=8"},
                 {"run.record_batch = 8", "run.pacing = \"lockstep\""}},
        BadInput{"BlockZero", {"run.block=0"}, {"run.block = 0", "-1 (derived) or 1..64"}},
        BadInput{"BlockBeyondTheIdlBound", {"run.block=65"}, {"run.block", "-1 (derived) or 1..64"}},
        BadInput{
            "BlockInRealTime", {"run.pacing=realtime", "run.block=8"}, {"run.block = 8", "run.pacing = \"lockstep\""}},
        BadInput{"BlockWithoutRecordsSamples",
                 {"run.record_batch=1", "run.block=8"},
                 {"run.block = 8", "run.record_batch other than 1"}}),
    [](const auto& test) { return std::string(test.param.name); });

// run.lookahead = -1 (the default) grants sixteen times the longest cycle
// ahead: the plant's step, the actuator's d and the links' nominal delays;
// at least 64 steps, at most what run.lookahead allows.
TEST(Scenario, TheDerivedLookaheadCoversTheLongestCycleSixteenTimes) {
  EXPECT_EQ(scenario_with({}).run.lookahead_steps, 16 * (2 + 35));
  EXPECT_EQ(scenario_with({"network.command.delay=0.01"}).run.lookahead_steps, 16 * (2 + 35 + 10));
  EXPECT_EQ(scenario_with({"network.sensor.jitter=exponential", "network.sensor.jitter_mean=0.004"})
                .run.lookahead_steps,
            16 * (2 + 35 + 4));
  EXPECT_EQ(scenario_with({"actuator.delay=0", "controller.model_delay=0"}).run.lookahead_steps, 64);
  EXPECT_EQ(scenario_with({"network.command.delay=10", "network.command.max_delay=10"}).run.lookahead_steps, 100000);
  EXPECT_EQ(scenario_with({"run.lookahead=5"}).run.lookahead_steps, 5);
  EXPECT_EQ(scenario_with({"run.lookahead=0"}).run.lookahead_steps, 0);
}

// run.record_batch = -1 (the default) sends a quarter of the lookahead per
// records sample, within the IDL's bound of 64; real time records each
// output on its own.
TEST(Scenario, TheDerivedRecordBatchIsAQuarterOfTheLookahead) {
  EXPECT_EQ(scenario_with({}).run.record_batch, 64);
  EXPECT_EQ(scenario_with({"run.lookahead=148"}).run.record_batch, 37);
  EXPECT_EQ(scenario_with({"run.lookahead=100"}).run.record_batch, 25);
  EXPECT_EQ(scenario_with({"run.lookahead=1000"}).run.record_batch, 64);
  EXPECT_EQ(scenario_with({"run.lookahead=3"}).run.record_batch, 1);
  EXPECT_EQ(scenario_with({"run.lookahead=0"}).run.record_batch, 1);
  EXPECT_EQ(scenario_with({"run.pacing=realtime"}).run.record_batch, 1);
  EXPECT_EQ(scenario_with({"run.record_batch=1"}).run.record_batch, 1);
  EXPECT_EQ(scenario_with({"run.record_batch=64"}).run.record_batch, 64);
}

// run.block = -1 (the default): the loop's span, the plant's step plus the
// actuator's lead plus the sensor and command links' base delays in steps,
// at most run.record_batch and a quarter of the lookahead; 1 (per step)
// where nothing runs ahead, in real time, and without records samples.
TEST(Scenario, TheDerivedBlockIsTheLoopsSpanWithinTheRecordBatch) {
  EXPECT_EQ(scenario_with({}).run.block, 36);
  EXPECT_EQ(scenario_with({"network.command.delay=0.004"}).run.block, 40);
  EXPECT_EQ(scenario_with({"network.sensor.delay=0.004"}).run.block, 40);
  // The upwind actuator: 70 cells, 3 sub-steps a step (Courant 0.9), a lead of 23 steps.
  EXPECT_EQ(scenario_with({"actuator.cells=70", "actuator.courant=0.9"}).run.block, 24);
  EXPECT_EQ(scenario_with({"actuator.delay=0", "controller.model_delay=0"}).run.block, 1) << "nothing runs ahead";
  EXPECT_EQ(scenario_with({"actuator.delay=0", "controller.model_delay=0", "network.sensor.delay=0.01"}).run.block, 11)
      << "a link's delay alone lets the loop run ahead";
  EXPECT_EQ(scenario_with({"run.lookahead=100"}).run.block, 25) << "at most run.record_batch";
  EXPECT_EQ(scenario_with({"run.lookahead=40", "run.record_batch=64"}).run.block, 10) << "at most run.lookahead / 4";
  EXPECT_EQ(scenario_with({"run.lookahead=0"}).run.block, 1);
  EXPECT_EQ(scenario_with({"run.pacing=realtime"}).run.block, 1);
  EXPECT_EQ(scenario_with({"run.schedule=step_order"}).run.block, 1) << "no role runs ahead";
  EXPECT_EQ(scenario_with({"run.record_batch=1"}).run.block, 1);
  EXPECT_EQ(scenario_with({"run.block=1"}).run.block, 1);
  EXPECT_EQ(scenario_with({"run.block=64"}).run.block, 64);
}

// The lead the derived block is taken from is the actuator's own.
TEST(Scenario, TheActuatorsLeadIsItsGridsCellsPerSubStep) {
  ActuatorConfig a{35'000'000, 0, 1.0, 0.0, 0.0};
  EXPECT_EQ(actuator_lead_steps(a, 1'000'000), 35);
  a.cells = 70;
  a.courant = 0.9;
  EXPECT_EQ(actuator_substeps(a, 1'000'000), 3);
  EXPECT_EQ(actuator_lead_steps(a, 1'000'000), 23);
  a.delay_ns = 0;
  EXPECT_EQ(actuator_lead_steps(a, 1'000'000), 0);
}

TEST(Scenario, PipeliningIsTheLockstepDefaultAndNeverRealTime) {
  EXPECT_EQ(scenario_with({}).run.schedule, Schedule::kDependencies);
  EXPECT_EQ(scenario_with({"run.schedule=step_order"}).run.schedule, Schedule::kStepOrder);
  EXPECT_EQ(scenario_with({"run.pacing=realtime"}).run.schedule, Schedule::kStepOrder);
}

TEST(Scenario, FileErrorsGiveFileAndLine) {
  const std::string unknown = write_file("unknown.toml", "[run]\nstep = 0.001\n\n[vehicle]\nmass = 3\n");
  std::string message = input_error([&] { load_scenario(unknown, {}); });
  EXPECT_NE(message.find("unknown.toml:5"), std::string::npos) << message;
  EXPECT_NE(message.find("vehicle.mass"), std::string::npos) << message;

  const std::string bad_value = write_file("negative.toml", "[vehicle]\nm1 = 45\nm2 = -1\n");
  message = input_error([&] { load_scenario(bad_value, {}); });
  EXPECT_NE(message.find("negative.toml:3: vehicle.m2 = -1.0"), std::string::npos) << message;

  const std::string syntax = write_file("syntax.toml", "[run]\nstep = = 1\n");
  message = input_error([&] { load_scenario(syntax, {}); });
  EXPECT_NE(message.find("syntax.toml:2"), std::string::npos) << message;

  const std::string wrong_type = write_file("type.toml", "[controller]\ntype = 3\n");
  message = input_error([&] { load_scenario(wrong_type, {}); });
  EXPECT_NE(message.find("type.toml:2: controller.type must be a string"), std::string::npos) << message;

  message = input_error([&] { load_scenario("/nonexistent.toml", {}); });
  EXPECT_NE(message.find("/nonexistent.toml"), std::string::npos);
}

TEST(Scenario, CsvRoadErrorsNameFileAndLine) {
  const auto csv_error = [](const std::string& name, const std::string& text) {
    const std::string path = write_file(name, text);
    return input_error([&] { scenario_with({"road.type=csv", "road.file=" + path}); });
  };
  EXPECT_NE(csv_error("decreasing.csv", "0,0\n5,1\n4,2\n").find("decreasing.csv:3"), std::string::npos);
  EXPECT_NE(csv_error("nan.csv", "0,0\n5,nan\n").find("nan.csv:2"), std::string::npos);
  EXPECT_NE(csv_error("empty.csv", "").find("no data rows"), std::string::npos);
  EXPECT_NE(csv_error("one.csv", "distance,height\n0,0\n").find("at least 2 rows"), std::string::npos);
  EXPECT_NE(csv_error("text.csv", "0,0\n1,abc\n").find("text.csv:2"), std::string::npos);
  EXPECT_NE(csv_error("columns.csv", "0,0,0\n").find("expected 2"), std::string::npos);
}

// A delay trace CSV (network.<link>.trace) that cannot be used names the
// file and the line.
TEST(Scenario, DelayTraceErrorsNameFileAndLine) {
  const auto trace_error = [](const std::string& name, const std::string& text, const std::string& mode) {
    const std::string path = write_file(name, text);
    return input_error(
        [&] { scenario_with({"network.command.trace=" + path, "network.command.trace_mode=" + mode}); });
  };
  EXPECT_NE(trace_error("trace_empty.csv", "", "sequence").find("no data rows"), std::string::npos);
  EXPECT_NE(trace_error("trace_nan.csv", "0.001\nnan\n", "sequence").find("trace_nan.csv:2"), std::string::npos);
  EXPECT_NE(trace_error("trace_inf.csv", "0.001\ninf\n", "sequence").find("trace_inf.csv:2"), std::string::npos);
  EXPECT_NE(trace_error("trace_negative.csv", "0.001\n-0.002\n", "sequence").find("trace_negative.csv:2: delay"),
            std::string::npos);
  EXPECT_NE(trace_error("trace_text.csv", "delay\nsoon\n", "sequence").find("trace_text.csv:2"), std::string::npos);
  EXPECT_NE(trace_error("histogram_columns.csv", "0.001\n", "histogram").find("expected 2"), std::string::npos);
  EXPECT_NE(trace_error("histogram_weight.csv", "0.001,1\n0.002,-1\n", "histogram").find("histogram_weight.csv:2"),
            std::string::npos);
  EXPECT_NE(trace_error("histogram_zero.csv", "0.001,0\n0.002,0\n", "histogram").find("the weights sum to zero"),
            std::string::npos);
  const std::string message = trace_error("trace_nan2.csv", "0.001\nnan\n", "sequence");
  EXPECT_NE(message.find("network.command.trace"), std::string::npos) << message;
}

TEST(Scenario, CsvPathIsRelativeToTheScenarioFile) {
  const std::string dir = ::testing::TempDir();
  write_file("relative_road.csv", "0,0\n10,0.1\n");
  const std::string scenario = write_file("relative.toml", "[road]\ntype = \"csv\"\nfile = \"relative_road.csv\"\n");
  const Scenario s = load_scenario(scenario, {});
  EXPECT_EQ(s.road.csv_height_m, (std::vector<double>{0, 0.1}));
}

}  // namespace
}  // namespace qcar
