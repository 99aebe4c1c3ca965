// In-process engine benchmarks (Google Benchmark), each beside its floor:
//   Floor/*          the exact discrete-time update alone: one 4x4
//                    matrix-vector product per step, plus the predictor
//   Plant/*          QuarterCarPlant::advance, exact and CVODE (RHS
//                    evaluations and internal steps per step as counters)
//   Predictor/D      the DBC predictor's O(1) update against the naive
//                    O(D) sum it replaces, for D up to 500 steps
//   Engine/*         the lockstep loop over the in-process transport, per
//                    controller and plant integrator (steps/s)
//   Engine_Road/*    the DBC's loop per controller.road: the estimate's cost
//   Simulate/*       `qcar simulate` end to end (recording, metrics,
//                    stability analysis; no timeseries rows)
// bench/run.sh runs it and prints the table; --benchmark_min_time=0.01 for a smoke run.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "common/linear.hpp"
#include "controller/controller.hpp"
#include "controller/delay_predictor.hpp"
#include "engine/in_process_transport.hpp"
#include "engine/lockstep.hpp"
#include "results/recorded_run.hpp"
#include "plant/plant.hpp"
#include "plant/quarter_car.hpp"

namespace qcar {
namespace {

Scenario paper_with(std::vector<std::string> overrides) {
  return load_scenario(std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml", overrides);
}

ZeroOrderHold paper_zoh() {
  const Scenario s = paper_with({});
  const QuarterCarModel model(s.vehicle);
  return zero_order_hold(model.a(), model.b(), to_seconds(s.run.step_ns));
}

// The floor: X <- Phi X + Gamma u per step, u = K X (no road, no recording).
void Floor_DiscreteUpdate(benchmark::State& state) {
  const ZeroOrderHold zoh = paper_zoh();
  const Matrix4 phi = zoh.phi;
  const Vector4 gamma = zoh.gamma;
  const Eigen::Matrix<double, 1, 4> gain(-5000, -5000, -300, -15500);
  Vector4 x(0.01, 0.02, 0, 0);
  for (auto _ : state) {
    const double u = gain * x;
    x = phi * x + gamma * u;
    benchmark::DoNotOptimize(x);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(Floor_DiscreteUpdate);

// The floor with the DBC's predictor: plus z <- Phi z + Gamma U - Phi^d Gamma U_{k-d}.
void Floor_DiscreteUpdateWithPredictor(benchmark::State& state) {
  const ZeroOrderHold zoh = paper_zoh();
  const Matrix4 phi = zoh.phi;
  const Vector4 gamma = zoh.gamma;
  const Eigen::Matrix<double, 1, 4> gain(-5000, -5000, -300, -15500);
  ExactPredictor predictor(phi, gamma, 35);
  CommandHistory history(35);
  const Matrix4 phi_d = predictor.phi_to_d();
  Vector4 x(0.01, 0.02, 0, 0);
  for (auto _ : state) {
    const double u = gain * (phi_d * x + predictor.value());
    predictor.push(u, history.at(35));
    history.push(u);
    x = phi * x + gamma * u;
    benchmark::DoNotOptimize(x);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(Floor_DiscreteUpdateWithPredictor);

void plant_steps(benchmark::State& state, const char* integrator) {
  const Scenario s = paper_with({std::string("plant.integrator=") + integrator, "run.duration=1000"});
  auto plant = std::make_unique<QuarterCarPlant>(s);
  std::int64_t k = 0;
  for (auto _ : state) {
    if (k == s.run.steps()) {  // keep inside the scenario's time span
      state.PauseTiming();
      plant = std::make_unique<QuarterCarPlant>(s);
      k = 0;
      state.ResumeTiming();
    }
    plant->advance({k, k * s.run.step_ns, 100.0});
    ++k;
  }
  state.SetItemsProcessed(state.iterations());
  const CvodeStatistics stats = plant->solver_statistics();
  if (stats.intervals > 0) {
    state.counters["rhs_per_step"] = static_cast<double>(stats.rhs_evals) / static_cast<double>(stats.intervals);
    state.counters["internal_steps_per_step"] = static_cast<double>(stats.steps) / static_cast<double>(stats.intervals);
  }
}
void Plant_Exact(benchmark::State& state) { plant_steps(state, "exact"); }
void Plant_Cvode(benchmark::State& state) { plant_steps(state, "cvode"); }
BENCHMARK(Plant_Exact);
BENCHMARK(Plant_Cvode);

void Predictor_Recursive(benchmark::State& state) {
  const ZeroOrderHold zoh = paper_zoh();
  const auto d = static_cast<std::size_t>(state.range(0));
  ExactPredictor predictor(zoh.phi, zoh.gamma, d);
  CommandHistory history(d);
  double u = 1.0;
  for (auto _ : state) {
    predictor.push(u, history.at(d));
    history.push(u);
    u = -0.999 * u + predictor.value()(0);
    benchmark::DoNotOptimize(u);
  }
  state.SetItemsProcessed(state.iterations());
}
void Predictor_NaiveSum(benchmark::State& state) {
  const ZeroOrderHold zoh = paper_zoh();
  const auto d = static_cast<std::size_t>(state.range(0));
  ExactPredictor predictor(zoh.phi, zoh.gamma, d);
  CommandHistory history(d);
  for (int k = 0; k < 1000; ++k) {
    predictor.push(std::sin(k), history.at(d));
    history.push(std::sin(k));
  }
  for (auto _ : state) benchmark::DoNotOptimize(predictor.naive_sum(history));
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(Predictor_Recursive)->Arg(1)->Arg(35)->Arg(100)->Arg(500);
BENCHMARK(Predictor_NaiveSum)->Arg(1)->Arg(35)->Arg(100)->Arg(500);

// The lockstep loop, 20 s of the paper scenario per iteration (SFC without
// delay: with the paper's 35 ms it diverges).
void run_engine(benchmark::State& state, const Scenario& s) {
  std::int64_t rows = 0;
  for (auto _ : state) {
    InProcessTransport transport(s);
    double sink = 0;
    const LockstepOutcome outcome =
        run_lockstep(s, transport, [&](const StepRecord& r) { sink += r.applied().force_N; });
    benchmark::DoNotOptimize(sink);
    rows += outcome.rows;
  }
  state.SetItemsProcessed(rows);
}
void Engine(benchmark::State& state, const std::string& controller, const std::string& integrator,
            std::int64_t delay_steps) {
  const std::string delay = std::to_string(static_cast<double>(delay_steps) * 1e-3);
  run_engine(state, paper_with({"controller.type=" + controller, "plant.integrator=" + integrator,
                                "run.duration=20", "actuator.delay=" + delay, "controller.model_delay=" + delay,
                                "run.abort_above=1e9"}));
}
// The DBC by road term, exact plant: what the road estimate adds per step.
// Its separation Q is folded into S Q once, so estimate and estimate_raw
// should cost the same 4x4 product per step.
void Engine_Road(benchmark::State& state, const std::string& road) {
  run_engine(state, paper_with({"controller.type=dbc", "plant.integrator=exact", "run.duration=20",
                                "run.abort_above=1e9", "controller.road=" + road}));
}
BENCHMARK_CAPTURE(Engine_Road, ignore, "ignore")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Engine_Road, estimate_raw, "estimate_raw")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Engine_Road, estimate, "estimate")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Engine, passive_exact, "passive", "exact", 35)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Engine, sfc_exact, "sfc", "exact", 0)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Engine, dbc_exact, "dbc", "exact", 35)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Engine, passive_cvode, "passive", "cvode", 35)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Engine, sfc_cvode, "sfc", "cvode", 0)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Engine, dbc_cvode, "dbc", "cvode", 35)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Engine, dbc_exact_D1, "dbc", "exact", 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Engine, dbc_exact_D100, "dbc", "exact", 100)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Engine, dbc_exact_D500, "dbc", "exact", 500)->Unit(benchmark::kMillisecond);

// `qcar simulate`, 20 s, metrics only (run.record_every = 0).
void Simulate(benchmark::State& state, const std::string& controller, const std::string& integrator) {
  const Scenario s = paper_with({"controller.type=" + controller, "plant.integrator=" + integrator,
                                 "run.duration=20", "run.record_every=0", "run.abort_above=1e9"});
  const std::filesystem::path out = std::filesystem::temp_directory_path() / ("qcar-bench-" + std::to_string(getpid()));
  std::int64_t rows = 0;
  for (auto _ : state) rows += simulate_in_process(s, out.string()).outcome.rows;
  std::filesystem::remove_all(out);
  state.SetItemsProcessed(rows);
}
BENCHMARK_CAPTURE(Simulate, dbc_exact, "dbc", "exact")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Simulate, dbc_cvode, "dbc", "cvode")->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace qcar

BENCHMARK_MAIN();
