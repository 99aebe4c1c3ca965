#!/usr/bin/env bash
# Wall time per lockstep step of `qcar run` (paper scenario) next to
# Cyclone's own ddsperf ping/pong round trip and to a bare DDS ring of the
# step's critical path (qcar_dds_ring), all measured now, on the same
# loopback configuration.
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
# forwarding in listeners, same type, QoS and configuration, with an
# observer reading every topic as the orchestrator does.
[ -x "$bin/qcar_dds_ring" ] || { echo "$bin/qcar_dds_ring not found: build first" >&2; exit 2; }
ring_laps=$(python3 -c "print(max(200, int($duration * 1000)))")
timeout 300 "$bin/qcar_dds_ring" --hops 3 --observer --laps "$ring_laps" > "$work/ring.log"
ring_us=$(grep -o 'lap median [0-9.]*' "$work/ring.log" | grep -o '[0-9.]*$')

for r in $(seq 1 "$repeats"); do
  timeout 600 "$bin/qcar" run "$here/scenarios/paper.toml" --set run.duration="$duration" --set run.record_every=0 \
    --out "$work/run$r" > "$work/run$r.log"
done

/usr/bin/python3 - "$work" "$repeats" "$rtt_us" "$duration" "$ring_us" <<'PY'
import json, statistics, sys
work, repeats, rtt, duration, ring = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4], float(sys.argv[5])
runs = [json.load(open(f"{work}/run{r}/summary.json")) for r in range(1, repeats + 1)]
step = statistics.median(r["transport"]["wall_time_per_step_us"] for r in runs)
step_p99 = statistics.median(r["transport"]["step_time_us"]["p99"] for r in runs)
step_median = statistics.median(r["transport"]["step_time_us"]["median"] for r in runs)
# Critical path per step (docs/protocol.md, "The orchestrator, per step"):
# sensor -> controller, command -> actuator, applied force -> plant. The
# grants travel ahead of the steps and the orchestrator's copies are off it.
hops = 3
print(f"lockstep step cost, paper scenario, {duration} s at 1 ms, median of {repeats} run(s)")
print(f"| quantity | value |")
print(f"|---|---|")
print(f"| wall time per step | {step:.1f} us |")
print(f"| per-step time median / p99 (plant's clock) | {step_median:.1f} / {step_p99:.1f} us |")
print(f"| ddsperf round trip (median) | {rtt:.1f} us |")
print(f"| step / round trip | {step / rtt:.2f} |")
print(f"| one-way hops per step (critical path) | {hops} |")
print(f"| step / (hops x round trip / 2) | {step / (hops * rtt / 2):.2f} |")
print(f"| 3-hop listener ring + observer, same QoS (qcar_dds_ring), lap median | {ring:.1f} us |")
print(f"| ring lap / (hops x round trip / 2) | {ring / (hops * rtt / 2):.2f} |")
print(f"| step / ring lap | {step / ring:.2f} |")
for link in ("sensor", "command", "applied"):
    l = runs[0]["transport"]["latency_us"][link]
    print(f"| {link} link latency median / p99 | {l['median']:.1f} / {l['p99']:.1f} us |")
PY
