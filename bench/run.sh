#!/usr/bin/env bash
# Every qcar benchmark, each beside the floor it is compared with, measured
# in this invocation; prints one Markdown table per part.
#   bench/run.sh [--smoke] [--jobs N] [--bin DIR] [--keep DIR]
#   1 lockstep step cost vs ddsperf round trip     (bench/lockstep_vs_ddsperf.sh)
#   2 in-process engine vs the exact-update floor   (qcar_engine_bench, Google Benchmark)
#   3 Figure 9 sweep wall time, in-process and distributed, 1 and N jobs
#   4 scaling: distributed step cost against D and against concurrent runs
#   5 outside participants on libqcar-participant vs qcar's own  (bench/participant_library.sh)
#   6 the live view's cost to a lockstep run                     (bench/live_view_overhead.sh)
# --smoke runs every part briefly (CI checks that they run, not their numbers).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bin="$here/build/bin" smoke=0 jobs=2 keep=
while [ $# -gt 0 ]; do
  case $1 in
    --smoke) smoke=1; shift ;;
    --jobs) jobs=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --keep) keep=$2; shift 2 ;;
    -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "bench/run.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
for program in qcar qcar_engine_bench; do
  [ -x "$bin/$program" ] || { echo "bench/run.sh: $bin/$program not found: build first (cmake --build build)" >&2; exit 2; }
done
work=${keep:-$(mktemp -d)}
mkdir -p "$work"
[ -n "$keep" ] || trap 'rm -rf "$work"' EXIT
# Every process started here gets the loopback configuration (qcar has it compiled in; ddsperf does not).
export CYCLONEDDS_URI="file://$here/deploy/cyclonedds-loopback.xml"

if [ "$smoke" = 1 ]; then
  lockstep_args=(--duration 0.5 --repeats 1 --ddsperf-seconds 2) min_time=0.01 fig9_delays=0:0.002:0.001
  scale_duration=0.3 concurrency="1 2" participant_args=(--long 2 --repeats 1) live_args=(--pairs 1 --duration 1)
else
  lockstep_args=(--duration 20 --repeats 3 --ddsperf-seconds 5) min_time=0.5 fig9_delays=0:0.049:0.001
  scale_duration=5 concurrency="1 2 4" participant_args=(--long 21 --repeats 5) live_args=()
fi

echo "## 1. Lockstep step cost (distributed, paper scenario)"
bash "$here/bench/lockstep_vs_ddsperf.sh" --bin "$bin" "${lockstep_args[@]}"
echo

"$bin/qcar_engine_bench" --benchmark_min_time="$min_time" --benchmark_format=json > "$work/engine.json" 2> "$work/engine.log" ||
  { cat "$work/engine.log" >&2; exit 1; }

fig9() {  # fig9 NAME JOBS [--distributed]
  local name=$1 n=$2; shift 2
  local start end
  start=$(date +%s.%N)
  "$bin/qcar" sweep "$here/scenarios/paper.toml" --vary "actuator.delay,controller.model_delay=$fig9_delays" \
    --vary controller.type=sfc,dbc --set run.record_every=0 --jobs "$n" "$@" --out "$work/$name" > "$work/$name.log" 2>&1 ||
    { echo "bench/run.sh: sweep $name failed:" >&2; tail -20 "$work/$name.log" >&2; exit 1; }
  end=$(date +%s.%N)
  echo "$name $n $(python3 -c "print($end - $start)")" >> "$work/sweeps.txt"
}
: > "$work/sweeps.txt"
fig9 inproc1 1
fig9 inproc$jobs "$jobs"
fig9 dist1 1 --distributed
fig9 dist$jobs "$jobs" --distributed

# Distributed step cost against the modelled and actual delay D (DBC).
for d in 1 35 100 500; do
  delay=$(python3 -c "print($d / 1000)")
  "$bin/qcar" run "$here/scenarios/paper.toml" --set run.duration="$scale_duration" --set run.record_every=0 \
    --set actuator.delay="$delay" --set controller.model_delay="$delay" --set run.abort_above=1e9 \
    --out "$work/d$d" > "$work/d$d.log" 2>&1 || { tail -20 "$work/d$d.log" >&2; exit 1; }
done
# ... and against the number of runs at once on this machine.
for n in $concurrency; do
  pids=()
  for i in $(seq 1 "$n"); do
    "$bin/qcar" run "$here/scenarios/paper.toml" --set run.duration="$scale_duration" --set run.record_every=0 \
      --out "$work/c$n-$i" > "$work/c$n-$i.log" 2>&1 &
    pids+=($!)
  done
  for p in "${pids[@]}"; do wait "$p" || { echo "bench/run.sh: a concurrent run failed" >&2; exit 1; }; done
done

/usr/bin/python3 - "$work" "$jobs" "$concurrency" <<'PY'
import json, statistics, sys
work, jobs, concurrency = sys.argv[1], int(sys.argv[2]), [int(c) for c in sys.argv[3].split()]
bench = {b["name"]: b for b in json.load(open(f"{work}/engine.json"))["benchmarks"]}
def rate(name):  # steps (items) per second
    return bench[name]["items_per_second"]
def ns(name):
    return 1e9 / rate(name)

print("## 2. In-process engine (Google Benchmark)")
print("| what | per step | steps/s | vs floor |")
print("|---|---|---|---|")
floor = "Floor_DiscreteUpdateWithPredictor"
rows = [("floor: 4x4 update, u = K X", "Floor_DiscreteUpdate"),
        ("floor: 4x4 update + DBC predictor (D = 35)", floor),
        ("plant step, plant.integrator = exact", "Plant_Exact"),
        ("plant step, plant.integrator = cvode", "Plant_Cvode")]
for c in ("passive", "sfc", "dbc"):
    for i in ("exact", "cvode"):
        rows.append((f"lockstep loop, {c} ({'D = 0' if c == 'sfc' else 'D = 35 ms'}), {i}", f"Engine/{c}_{i}"))
rows += [("qcar simulate, dbc, exact (metrics, no rows)", "Simulate/dbc_exact"),
         ("qcar simulate, dbc, cvode (metrics, no rows)", "Simulate/dbc_cvode")]
for label, name in rows:
    print(f"| {label} | {ns(name):.1f} ns | {rate(name) / 1e6:.3g} M | {ns(name) / ns(floor):.1f} x |")
cv = bench["Plant_Cvode"]
print(f"\nCVODE per step: {cv['rhs_per_step']:.2f} RHS evaluations, {cv['internal_steps_per_step']:.2f} internal steps.\n")

print("## 3. Figure 9 sweep (50 delays x sfc/dbc x 3 s unless --smoke)")
sweeps = {}
for line in open(f"{work}/sweeps.txt"):
    name, n, seconds = line.split()
    sweeps[name] = float(seconds)
runs = sum(1 for _ in open(f"{work}/inproc1/sweep.csv")) - 1
print(f"| transport | runs | 1 job | {jobs} jobs | speed-up |")
print("|---|---|---|---|---|")
for label, key in (("in-process", "inproc"), ("distributed", "dist")):
    one, many = sweeps[f"{key}1"], sweeps[f"{key}{jobs}"]
    print(f"| {label} | {runs} | {one:.2f} s | {many:.2f} s | {one / many:.2f} x |")
print()

def summary(path):
    return json.load(open(f"{work}/{path}/summary.json"))["transport"]
print("## 4. Scaling (distributed lockstep)")
print("| D (steps) | wall per step | step median / p99 | engine per step (in-process, exact) |")
print("|---|---|---|---|")
engine = {1: "Engine/dbc_exact_D1", 35: "Engine/dbc_exact", 100: "Engine/dbc_exact_D100", 500: "Engine/dbc_exact_D500"}
for d in (1, 35, 100, 500):
    t = summary(f"d{d}")
    st = t.get("step_time_us", {})
    print(f"| {d} | {t['wall_time_per_step_us']:.1f} us | {st.get('median', float('nan')):.1f} / {st.get('p99', float('nan')):.1f} us | {ns(engine[d]):.1f} ns |")
print()
print("| D | predictor update (recursive) | naive sum it replaces |")
print("|---|---|---|")
for d in (1, 35, 100, 500):
    print(f"| {d} | {ns(f'Predictor_Recursive/{d}'):.1f} ns | {ns(f'Predictor_NaiveSum/{d}'):.1f} ns |")
print()
print("| concurrent runs | wall per step (median over runs) | aggregate steps/s |")
print("|---|---|---|")
for n in concurrency:
    per = [summary(f"c{n}-{i}")["wall_time_per_step_us"] for i in range(1, n + 1)]
    print(f"| {n} | {statistics.median(per):.1f} us | {sum(1e6 / p for p in per):.0f} |")
PY

echo
echo "## 5. Outside participants on libqcar-participant"
bash "$here/bench/participant_library.sh" --bin "$bin" "${participant_args[@]}"
echo
echo "## 6. The live view (qcar watch --serve) against a lockstep run"
bash "$here/bench/live_view_overhead.sh" --bin "$bin" "${live_args[@]}"
