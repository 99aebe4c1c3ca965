#!/usr/bin/env bash
# What the live view costs a lockstep run: the paper's DBC over DDS,
# alternately without a viewer and with one (qcar watch --serve, followed
# by a plain server-sent-events client, curl -N /api/events), as the median of
# PAIRS pairs of transport.wall_time_per_step_us (summary.json): the
# median of the pairs' ratios. Target: with / without <= 1.03 (#22).
#   bench/live_view_overhead.sh [--pairs N] [--duration S] [--bin DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bin="$here/build/bin" pairs=9 duration=120
while [ $# -gt 0 ]; do
  case $1 in
    --pairs) pairs=$2; shift 2 ;;
    --duration) duration=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    -h | --help) sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "bench/live_view_overhead.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
command -v curl > /dev/null || { echo "bench/live_view_overhead.sh: curl is not installed" >&2; exit 2; }
work=$(mktemp -d)
viewer_pids=()
cleanup() {
  for p in "${viewer_pids[@]}"; do kill "$p" 2> /dev/null || true; done
  rm -rf "$work"
}
trap cleanup EXIT
export CYCLONEDDS_URI="file://$here/deploy/cyclonedds-loopback.xml"

per_step() { python3 -c "import json; print(json.load(open('$1/summary.json'))['transport']['wall_time_per_step_us'])"; }
run_once() {  # run_once NAME OUT
  "$bin/qcar" run "$here/scenarios/paper.toml" --run "$1" --set run.duration="$duration" --set run.record_every=0 \
    --out "$2" > "$2.log" 2>&1 || { tail -5 "$2.log" >&2; exit 1; }
}
: > "$work/without" ; : > "$work/with"
for i in $(seq "$pairs"); do
  run_once "bench-live-plain-$$-$i" "$work/plain$i"
  per_step "$work/plain$i" >> "$work/without"

  name=bench-live-$$-$i
  "$bin/qcar" watch --run "$name" --serve 127.0.0.1:0 --linger 0 --timeout 60 > "$work/watch$i.log" 2>&1 &
  viewer_pids+=($!)
  for _ in $(seq 100); do grep -q 'is at http' "$work/watch$i.log" && break; sleep 0.05; done
  url=$(grep -o 'http://[^ ]*' "$work/watch$i.log")
  curl -s -N "${url}api/events" > "$work/events$i.txt" &
  viewer_pids+=($!)
  run_once "$name" "$work/live$i"
  per_step "$work/live$i" >> "$work/with"
  python3 -c "import json, sys; t = json.load(open('$work/live$i/summary.json'))['transport']['live_samples']; \
sys.exit(0 if t['sent'] > 0 else 1)" || { echo "bench/live_view_overhead.sh: no live sample was sent" >&2; exit 1; }
  for p in "${viewer_pids[@]}"; do kill "$p" 2> /dev/null || true; done
  viewer_pids=()
done
python3 - "$work" "$pairs" "$duration" <<'EOF'
import statistics, sys
work, pairs, duration = sys.argv[1], int(sys.argv[2]), sys.argv[3]
without = [float(x) for x in open(f"{work}/without")]
with_ = [float(x) for x in open(f"{work}/with")]
a, b = statistics.median(without), statistics.median(with_)
# Each pair ran back to back, so its ratio is free of the machine's drift
# between pairs (on this shared machine the step cost moves by 10 % or more).
ratio = statistics.median(w / o for w, o in zip(with_, without))
print(f"live view overhead, paper DBC over DDS, {duration} s simulated, median of {pairs} alternating pairs")
print()
print("| run | wall per step (median) | each |")
print("|---|---|---|")
print(f"| no viewer | {a:.2f} us | {' '.join(f'{x:.1f}' for x in without)} |")
print(f"| a viewer (qcar watch --serve, curl on /api/events) | {b:.2f} us | {' '.join(f'{x:.1f}' for x in with_)} |")
print(f"| with / without, median of the pairs' ratios | {ratio:.3f} | target <= 1.03 |")
print(f"| with / without, ratio of the medians | {b / a:.3f} | |")
EOF
