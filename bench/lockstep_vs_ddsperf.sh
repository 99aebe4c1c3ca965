#!/usr/bin/env bash
# Wall time per lockstep step of `qcar run` (paper scenario), with the
# defaults (pipelined, records in batches), with run.schedule = step_order
# alone, and with the protocol as it was before issue #15 (step order,
# every output recorded on its own, 32 steps of lookahead), next to Cyclone's own ddsperf
# ping/pong round trip and to a bare DDS ring of the step's critical path
# (qcar_dds_ring) with 1 and 36 tokens in flight, and with tokens that are
# blocks of 36 steps; then each lockstep scenario against `qcar simulate` of
# the same, per step by differences of a long and a short run (simulate:
# 11 D and D, the issue's 220 s and 20 s; run: D + 1 and 1 s), and the wall
# time of a whole `qcar run` of 1 ms (start-up and teardown); all measured
# now, on the same loopback configuration.
#   bench/lockstep_vs_ddsperf.sh [--duration S] [--repeats N] [--ddsperf-seconds S] [--bin DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
duration=20 repeats=3 ddsperf_seconds=5 bin="$here/build/bin"
while [ $# -gt 0 ]; do
  case $1 in
    --duration) duration=$2; shift 2 ;;
    --repeats) repeats=$2; shift 2 ;;
    --ddsperf-seconds) ddsperf_seconds=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
command -v ddsperf >/dev/null || { echo "ddsperf not found (package cyclonedds-tools)" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# ddsperf has no --config option; every process here gets the loopback file.
export CYCLONEDDS_URI="file://$here/deploy/cyclonedds-loopback.xml"

timeout $((ddsperf_seconds + 10)) ddsperf -D $((ddsperf_seconds + 2)) pong > "$work/pong.log" 2>&1 &
pong=$!
timeout $((ddsperf_seconds + 10)) ddsperf -D "$ddsperf_seconds" ping > "$work/ping.log" 2>&1 || true
kill "$pong" 2>/dev/null || true
wait "$pong" 2>/dev/null || true
# Median of the per-second medians ("50% X us").
rtt_us=$(grep -o ' 50% [0-9.]*us' "$work/ping.log" | grep -o '[0-9.]*' | sort -g | awk '{v[NR]=$1} END {if (NR) print v[int((NR+1)/2)]; else print "nan"}')

# The same critical path with nothing but DDS: a ring of three processes
# forwarding in listeners, same type, QoS and configuration, with and
# without an observer reading every topic as the orchestrator does; one
# token in flight (the old schedule's limit) and lead + 1 = 36 (what the
# pipelined schedule keeps in flight at D = 35 ms).
[ -x "$bin/qcar_dds_ring" ] || { echo "$bin/qcar_dds_ring not found: build first" >&2; exit 2; }
ring_laps=$(python3 -c "print(max(2000, int($duration * 1000)))")
: > "$work/rings"
for window in 1 36; do
  for observer in "" --observer; do
    timeout 300 "$bin/qcar_dds_ring" --hops 3 --window "$window" $observer --laps "$ring_laps" > "$work/ring.log"
    echo "$window ${observer:-none} 0 $(grep -o 'per token [0-9.]*' "$work/ring.log" | grep -o '[0-9.]*$')" >> "$work/rings"
  done
done
# Steps in blocks (#21): one token of 36 steps (36 sensor samples, 3.8 KB) in flight.
block_laps=$(python3 -c "print(max(300, int($duration * 1000 / 36)))")
for observer in "" --observer; do
  timeout 300 "$bin/qcar_dds_ring" --hops 3 --block 36 $observer --laps "$block_laps" > "$work/ring.log" 2> "$work/ring.err" ||
    { cat "$work/ring.err" >&2; exit 1; }
  echo "1 ${observer:-none} 36 $(grep -o 'per token [0-9.]*' "$work/ring.log" | grep -o '[0-9.]*$')" >> "$work/rings"
done

# The lockstep: SFC at D = 0 (no lead), the paper's DBC at D = 35 ms, and
# that DBC with a 10 ms command link; each in the four variants,
# alternating so that all see the same machine. "NAME:LOOKAHEAD:OPTIONS",
# LOOKAHEAD the default before #21 (max(64, 4 cycles)), which the
# run.block = 1 variant keeps, so that it is the defaults before #21.
cases="sfc0:64:--set controller.type=sfc --set actuator.delay=0
dbc35:148:--set controller.type=dbc
dbc35_cmd10:188:--set controller.type=dbc --set network.command.delay=0.01"
for r in $(seq 1 "$repeats"); do
  while IFS= read -r line; do
    name=${line%%:*} rest=${line#*:}
    old_lookahead=${rest%%:*} sets=${rest#*:}
    for variant in new per_step step_order old; do
      case $variant in
        new) protocol="" ;;
        per_step) protocol="--set run.block=1 --set run.lookahead=$old_lookahead" ;;
        step_order) protocol="--set run.schedule=step_order" ;;
        old) protocol="--set run.schedule=step_order --set run.record_batch=1 --set run.lookahead=32" ;;
      esac
      # shellcheck disable=SC2086 # $sets and $protocol are lists of options
      timeout 600 "$bin/qcar" run "$here/scenarios/paper.toml" --set run.duration="$duration" --set run.record_every=0 \
        --set run.abort_above=1e9 $sets $protocol --out "$work/$name.$variant.$r" \
        > "$work/$name.$variant.$r.log" 2>&1 || { tail -20 "$work/$name.$variant.$r.log" >&2; exit 1; }
    done
  done <<< "$cases"
done

# In process against over DDS, the same scenarios, per step by differences
# (record_every = 0, CVODE: the defaults of both); and a whole run of 1 ms.
wall() {  # wall LOG COMMAND...: runs it, appends its wall seconds to LOG
  local log=$1; shift
  local start end
  start=$(date +%s%N)
  "$@" > "$work/wall.log" 2>&1 || { tail -20 "$work/wall.log" >&2; exit 1; }
  end=$(date +%s%N)
  echo $(( (end - start) / 1000 )) >> "$log"
}
sim_short=$duration sim_long=$(python3 -c "print(11 * $duration)") run_short=1 run_long=$(python3 -c "print($duration + 1)")
for r in $(seq 1 "$repeats"); do
  while IFS= read -r line; do
    name=${line%%:*} rest=${line#*:}
    old_lookahead=${rest%%:*} sets=${rest#*:}
    for d in "$sim_short" "$sim_long"; do
      # shellcheck disable=SC2086 # $sets is a list of options
      wall "$work/$name.simulate.$d" "$bin/qcar" simulate "$here/scenarios/paper.toml" --set run.duration="$d" \
        --set run.record_every=0 --set run.abort_above=1e9 $sets --out "$work/sim.$name.$d.$r"
    done
    for d in "$run_short" "$run_long"; do
      # shellcheck disable=SC2086
      wall "$work/$name.run.$d" "$bin/qcar" run "$here/scenarios/paper.toml" --set run.duration="$d" \
        --set run.record_every=0 --set run.abort_above=1e9 $sets --out "$work/run.$name.$d.$r"
      # shellcheck disable=SC2086
      wall "$work/$name.run_per_step.$d" "$bin/qcar" run "$here/scenarios/paper.toml" --set run.duration="$d" \
        --set run.record_every=0 --set run.abort_above=1e9 --set run.block=1 --set run.lookahead="$old_lookahead" $sets \
        --out "$work/run1.$name.$d.$r"
    done
  done <<< "$cases"
  wall "$work/startup" "$bin/qcar" run "$here/scenarios/paper.toml" --set run.duration=0.001 --out "$work/startup.$r"
done
printf '%s\n' "$sim_short" "$sim_long" "$run_short" "$run_long" > "$work/lengths"

/usr/bin/python3 - "$work" "$repeats" "$rtt_us" "$duration" <<'PY'
import json, statistics, sys
work, repeats, rtt, duration = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
rings, blocks = {}, {}
for line in open(f"{work}/rings"):
    window, observer, block, per_token = line.split()
    if int(block) == 0:
        rings[(int(window), observer != "none")] = float(per_token)
    else:
        blocks[(int(block), observer != "none")] = float(per_token)
def step(name, variant):  # median over the repeats
    runs = [json.load(open(f"{work}/{name}.{variant}.{r}/summary.json")) for r in range(1, repeats + 1)]
    return statistics.median(r["transport"]["wall_time_per_step_us"] for r in runs)
def fmt(x):
    return f"{x:.1f} us"
print(f"lockstep step cost over DDS, paper scenario, {duration} s at 1 ms, median of {repeats} run(s), all in this run")
print()
print("| floor | per step (or token) |")
print("|---|---|")
print(f"| ddsperf round trip (median) | {fmt(rtt)} |")
for (window, observer), t in sorted(rings.items()):
    print(f"| 3-hop ring, {window} token(s) in flight, {'with' if observer else 'no'} observer | {fmt(t)} |")
for (block, observer), t in sorted(blocks.items()):
    print(f"| 3-hop ring, tokens of {block} steps, 1 in flight, {'with' if observer else 'no'} observer "
          f"| {fmt(t / block)} per step ({fmt(t)} per token) |")
print()
print("| lockstep | new: the defaults (blocks) | run.block = 1 (the defaults before #21) | run.schedule = step_order "
      "| old: the protocol before #15 | per step / new | old / new |")
print("|---|---|---|---|---|---|---|")
labels = {"sfc0": "SFC, D = 0 (no lead)", "dbc35": "DBC, D = 35 ms", "dbc35_cmd10": "DBC, D = 35 ms, 10 ms command link"}
steps = {}
for name, label in labels.items():
    new, per_step, step_order, old = (step(name, v) for v in ("new", "per_step", "step_order", "old"))
    steps[name] = (new, old)
    print(f"| {label} | {fmt(new)} | {fmt(per_step)} | {fmt(step_order)} | {fmt(old)} | {per_step / new:.2f} x "
          f"| {old / new:.2f} x |")
print()
dbc_new, dbc_old = steps["dbc35"]
sfc_new, _ = steps["sfc0"]
print("| ratio | value | target |")
print("|---|---|---|")
print(f"| DBC 35 ms / ring with 36 in flight and an observer | {dbc_new / rings[(36, True)]:.2f} | <= 1.3 |")
print(f"| DBC 35 ms, old protocol / new | {dbc_old / dbc_new:.2f} | >= 2 |")
print(f"| SFC D = 0 / ring with 1 in flight and an observer | {sfc_new / rings[(1, True)]:.2f} | <= 1.3 |")
print(f"| DBC 35 ms / ring with 36 in flight, no observer | {dbc_new / rings[(36, False)]:.2f} | <= 1 (stretch) |")
print(f"| DBC 35 ms / (3 hops x round trip / 2) | {dbc_new / (3 * rtt / 2):.2f} | |")
print()
sim_short, sim_long, run_short, run_long = (float(x) for x in open(f"{work}/lengths"))
def per_step_us(name, kind, short, long):  # median wall difference over the step difference
    walls = lambda d: statistics.median(int(x) for x in open(f"{work}/{name}.{kind}.{d:g}"))
    return (walls(long) - walls(short)) / ((long - short) * 1000)  # paper.toml: run.step = 1 ms
print(f"in process against over DDS, per step by differences (simulate {sim_long:g} s - {sim_short:g} s, "
      f"run {run_long:g} s - {run_short:g} s), median of {repeats}")
print()
print("| scenario | `qcar simulate` | `qcar run` (blocks) | run / simulate | `qcar run`, run.block = 1 "
      "| per step / blocks |")
print("|---|---|---|---|---|---|")
for name, label in labels.items():
    sim = per_step_us(name, "simulate", sim_short, sim_long)
    run = per_step_us(name, "run", run_short, run_long)
    per_step = per_step_us(name, "run_per_step", run_short, run_long)
    print(f"| {label} | {fmt(sim)} | {fmt(run)} | {run / sim:.1f} x | {fmt(per_step)} | {per_step / run:.1f} x |")
print()
startup = statistics.median(int(x) for x in open(f"{work}/startup")) / 1e6
print(f"a whole `qcar run` of 1 ms simulated (spawn, discovery, handshake, teardown), median of {repeats}: "
      f"{startup:.3f} s (target <= 0.15 s)")
PY
