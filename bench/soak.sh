#!/usr/bin/env bash
# Soak test: one long distributed lockstep run (default 1 000 000 steps,
# paper scenario at 1 ms), sampling every process's resident memory and the
# run's progress every few seconds. It prints the RSS of each process at 10 %
# of the run and at the end, and the step time per window. It fails when a
# process grows by more than --max-growth-mb after the first 10 %, or when
# the last third of the windows' median step time exceeds --max-slowdown
# times the first third's (one slow window is a busy moment, not a slowdown).
#   bench/soak.sh [--steps N] [--interval S] [--max-growth-mb M] [--max-slowdown X] [--bin DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
steps=1000000 interval=0.5 max_growth_mb=8 max_slowdown=2.0 bin="$here/build/bin"
while [ $# -gt 0 ]; do
  case $1 in
    --steps) steps=$2; shift 2 ;;
    --interval) interval=$2; shift 2 ;;
    --max-growth-mb) max_growth_mb=$2; shift 2 ;;
    --max-slowdown) max_slowdown=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
work=$(mktemp -d)
qcar_pid=
trap '[ -n "$qcar_pid" ] && kill "$qcar_pid" 2>/dev/null; rm -rf "$work"' EXIT
run="soak-$$"
duration=$(python3 -c "print($steps / 1000)")
# qcar's progress lines (steps done, elapsed) give the step time per window.
timeout $((steps / 1000 + 600)) "$bin/qcar" run "$here/scenarios/paper.toml" --run "$run" \
  --set run.duration="$duration" --set run.record_every=0 --progress "$interval" --out "$work/out" \
  > "$work/qcar.log" 2>&1 &
qcar_pid=$!
: > "$work/rss"
while kill -0 "$qcar_pid" 2>/dev/null; do
  sleep "$interval"
  line=$(grep -c '^progress:' "$work/qcar.log" || true)
  for name in qcar qcar-plant qcar-controller qcar-actuator; do
    if [ "$name" = qcar ]; then pattern="^$bin/qcar run .*--run $run "; else pattern="^$bin/$name --run $run "; fi
    pid=$(pgrep -f -- "$pattern" | head -1 || true)
    rss=$(awk '/^VmRSS/ {print $2}' "/proc/${pid:-0}/status" 2>/dev/null || echo 0)
    line="$line $name=${rss:-0}"
  done
  echo "$line" >> "$work/rss"
done
wait "$qcar_pid" || { tail -20 "$work/qcar.log"; exit 1; }
qcar_pid=
/usr/bin/python3 - "$work" "$steps" "$max_growth_mb" "$max_slowdown" <<'PY'
import json, statistics, sys
work, steps, max_growth_mb, max_slowdown = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
summary = json.load(open(f"{work}/out/summary.json"))
# progress: N of M steps (..), R steps/s, elapsed E s, ETA ..
progress = []
for line in open(f"{work}/qcar.log"):
    if line.startswith("progress:"):
        words = line.split()
        progress.append((float(words[words.index("elapsed") + 1]), int(words[1])))
samples = []  # (time, steps done, rss per process)
for line in open(f"{work}/rss"):
    parts = line.split()
    rss = {k: int(v) for k, v in (p.split("=") for p in parts[1:])}
    lines_seen = int(parts[0])
    if lines_seen > 0 and all(v > 0 for v in rss.values()):
        samples.append((progress[lines_seen - 1][0], progress[lines_seen - 1][1], rss))
if len(samples) < 3 or len(progress) < 3:
    sys.exit(f"too few samples ({len(samples)}): make the run longer or the interval shorter")
print(f"soak: {summary['steps']} steps, complete={summary['complete']}, "
      f"{summary['transport']['wall_time_per_step_us']:.1f} us per step overall")
base = next(s for s in samples if s[1] >= steps // 10) if any(s[1] >= steps // 10 for s in samples) else samples[0]
last = samples[-1]
failed = False
print(f"{'process':<16}{'RSS at ' + str(base[1]) + ' steps':>24}{'RSS at ' + str(last[1]) + ' steps':>26}{'growth':>10}")
for name in base[2]:
    growth = (last[2][name] - base[2][name]) / 1024
    print(f"{name:<16}{base[2][name] / 1024:>21.1f} MB{last[2][name] / 1024:>23.1f} MB{growth:>7.1f} MB")
    failed |= growth > max_growth_mb
windows = [((b[0] - a[0]) * 1e6 / (b[1] - a[1])) for a, b in zip(progress, progress[1:]) if b[1] > a[1] and b[0] > a[0]]
median = statistics.median(windows)
# A slowdown as the run goes on: the last third's median against the first
# third's. One slow window (another process taking the cores for a moment,
# which a 2-core machine shows now and then) is not one.
third = max(1, len(windows) // 3)
early, late = statistics.median(windows[:third]), statistics.median(windows[-third:])
print(f"step time per {len(windows)} windows: median {median:.1f} us, min {min(windows):.1f}, max {max(windows):.1f}"
      f" ({max(windows) / median:.2f}x the median); last third {late:.1f} us against the first {early:.1f} us"
      f" ({late / early:.2f}x)")
failed |= late > max_slowdown * early or not summary["complete"]
sys.exit(1 if failed else 0)
PY
