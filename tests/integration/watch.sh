#!/usr/bin/env bash
# qcar watch follows runs over DDS (loopback):
# 1. started before a 100 s paper run, it prints progress lines with rising
#    row counts and the run's end, and its last metrics are summary.json's;
# 2. a run that fails (its participants never come) is reported as failed,
#    with the orchestrator's message, exit 1;
# 3. no run at all: exit 1 after --timeout, naming the run; bad input: exit 2.
#   watch.sh BIN_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
bin=$1 source_dir=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
paper="$source_dir/scenarios/paper.toml"
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT

run="watch-$$"
timeout 60 "$bin/qcar" watch --run "$run" --interval 0.2 --timeout 30 > "$work/watch.out" 2>&1 &
watcher=$!
# 100 s, not 10: with blocks (#21) 10 s took 0.15 s here, under two of
# watch's 0.2 s intervals, and the check below saw only 2 progress lines.
timeout 60 "$bin/qcar" run "$paper" --run "$run" --set run.duration=100 --out "$work/run" > "$work/run.log" 2>&1
wait "$watcher" || { echo "FAIL: qcar watch exited $?"; cat "$work/watch.out"; exit 1; }
cat "$work/watch.out"
python3 - "$work/watch.out" "$work/run/summary.json" <<'PY'
import json, re, sys
text = open(sys.argv[1]).read()
rows = [int(m) for m in re.findall(r"(\d+)/100001 rows", text)]
if len(rows) < 3 or rows != sorted(rows) or len(set(rows)) != len(rows) or rows[-1] != 100001:
    sys.exit(f"FAIL: progress rows {rows}: expected at least 3, rising, ending at 100001")
if "run complete: 100001 of 100001 rows" not in text:
    sys.exit("FAIL: no 'run complete' line")
metrics = json.load(open(sys.argv[2]))["metrics"]
last = text.strip().splitlines()[-2]
for label, key, unit in [("rms body acc", "rms_body_acc", "m/s"), ("peak body", "peak_body_disp", "m"),
                         ("rms tire load", "rms_tire_load", "N")]:
    shown = re.search(label + r" ([0-9.e+-]+) " + unit, last).group(1)
    if shown != f"{metrics[key]:.4g}":
        sys.exit(f"FAIL: watch shows {label} {shown}, summary.json has {metrics[key]}")
print(f"ok: {len(rows)} progress lines, rows rising to 100001, final metrics equal summary.json")
PY

run="watch-fail-$$"
timeout 60 "$bin/qcar" watch --run "$run" --timeout 30 > "$work/watch-fail.out" 2>&1 &
watcher=$!
status=0
timeout 60 "$bin/qcar" run "$paper" --attach --run "$run" --discovery-timeout 1 --out "$work/fail" \
  > "$work/fail.log" 2>&1 || status=$?
[ "$status" -eq 1 ] || { echo "FAIL: the run without participants exited $status"; exit 1; }
status=0
wait "$watcher" || status=$?
[ "$status" -eq 1 ] && grep -q "run failed after 0 of 3001 rows" "$work/watch-fail.out" &&
  grep -q "plant" "$work/watch-fail.out" ||
  { echo "FAIL: watch of a failed run (exit $status)"; cat "$work/watch-fail.out"; exit 1; }
echo "ok: a failed run: $(tail -n 1 "$work/watch-fail.out" | cut -c1-100)..."

status=0
timeout 30 "$bin/qcar" watch --run "nobody-$$" --timeout 1 > "$work/none.out" 2>&1 || status=$?
[ "$status" -eq 1 ] && grep -q "no run 'nobody-$$' appeared in domain [0-9]* within 1 s (a secured run shows only to a watcher given the same --secure DIR as qcar run)" "$work/none.out" ||
  { echo "FAIL: watch without a run (exit $status)"; cat "$work/none.out"; exit 1; }
status=0
"$bin/qcar" watch --timeout -1 > "$work/bad.out" 2>&1 || status=$?
[ "$status" -eq 2 ] && grep -q -- "--timeout" "$work/bad.out" ||
  { echo "FAIL: watch --timeout -1 (exit $status)"; cat "$work/bad.out"; exit 1; }
echo "ok: no run within the timeout: exit 1; bad input: exit 2"
