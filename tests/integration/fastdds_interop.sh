#!/usr/bin/env bash
# Interop with another DDS implementation, over loopback:
# 1. examples/fastdds/fastdds_controller (eProsima Fast DDS) takes
#    qcar-controller's place next to Cyclone's qcar-plant and qcar-actuator,
#    and the run is byte-identical to qcar simulate: passive, SFC with and
#    without the 35 ms delay, DBC with both predictor forms, and DBC with a
#    delayed sensor link (the grants then name older, held samples).
# 2. examples/fastdds/fastdds_observer subscribes to the sensor topic of a
#    qcar run from before the run starts, and receives every sample, each
#    equal to the run's timeseries.csv.
#   fastdds_interop.sh BIN_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
bin=$1 source_dir=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
paper="$source_dir/scenarios/paper.toml"
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT

# shellcheck source=attached-run-lib.sh
source "$(dirname "$0")/attached-run-lib.sh"

# Under AddressSanitizer (deploy/sanitize.sh), Fast DDS 2.9.1 itself deletes
# its statistics readers through the wrong type when a reader goes, so the
# Fast DDS programs run through wrappers in WORK_DIR with that one check
# off; nothing of qcar's is exempt.
exempt() {
  printf '#!/bin/sh\nASAN_OPTIONS="${ASAN_OPTIONS:+$ASAN_OPTIONS:}new_delete_type_mismatch=0" exec "%s" "$@"\n' \
    "$bin/$1" > "$work/$1"
  chmod +x "$work/$1"
}
exempt fastdds_controller
exempt fastdds_observer

for case in "passive:--set controller.type=passive" \
            "sfc0:--set controller.type=sfc --set actuator.delay=0" \
            "sfc35:--set controller.type=sfc --set run.abort_above=0.2" \
            "dbc:" \
            "dbc_ode:--set controller.predictor=ode" \
            "dbc_sensor_delay:--set network.sensor.delay=0.004 --set controller.compensate=network"; do
  name=${case%%:*} sets=${case#*:}
  # shellcheck disable=SC2086
  attached_run "$work/fastdds_controller" "$name" --set run.duration=1.5 $sets ||
    { echo "FAIL: $name run"; tail -n 5 "$work/$name.log" "$work/$name-controller.log"; exit 1; }
  # shellcheck disable=SC2086
  same_as_simulate "$name" --set run.duration=1.5 $sets
done

# The observer is matched to the plant's sensor writer before the run starts,
# and every sample must reach it. The plant creates that writer once it has
# the run configuration, so the run is held back by its controller, which
# starts only once the observer says it has matched the writer. (Seeing the
# participants' status writers was not enough: a CI run started then, and
# the observer missed steps 0..4421 while it discovered the new writer.
# Joining mid-run, it once lost 20 samples written while it joined. See
# docs/interop-fastdds.md.)
run="fastdds-observed-$$"
timeout 60 "$work/fastdds_observer" --run "$run" --out "$work/observed.csv" --timeout 50 > "$work/observer.log" 2>&1 &
observer=$!
participant_pids=()
start_participant "$bin/qcar-plant" observed "$run" plant
start_participant "$bin/qcar-actuator" observed "$run" actuator
timeout 60 "$bin/qcar" run "$paper" --attach --run "$run" --discovery-timeout 40 --step-timeout 10 \
  --set run.duration=30 --out "$work/observed" > "$work/observed.log" 2>&1 &
observed_run=$!
matched="matched the plant's sensor writer"
for _ in $(seq 300); do
  grep -q "$matched" "$work/observer.log" && break
  kill -0 "$observer" 2>/dev/null || break
  sleep 0.1
done
grep -q "$matched" "$work/observer.log" ||
  { echo "FAIL: the observer did not match the plant's sensor writer within 30 s"; cat "$work/observer.log"; exit 1; }
# Discovery is not symmetric: the observer's reader has matched the writer,
# but the plant's writer may learn of that reader later, and until then it
# sends it nothing. Under stress-ng a CI run (e9dd1d2) lost steps 0..7029 so.
# No participant reports which readers its writer has matched, so the run
# is held back 2 s more (docs/interop-fastdds.md).
sleep 2
start_participant "$bin/qcar-controller" observed "$run" controller
status=0
wait "$observed_run" || status=$?
await_participants observed "$status" || { echo "FAIL: the observed run"; tail -n 5 "$work/observed.log"; exit 1; }
wait "$observer" || { echo "FAIL: the observer"; cat "$work/observer.log"; exit 1; }
cat "$work/observer.log"
python3 - "$work/observed/timeseries.csv" "$work/observed.csv" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
seen = list(csv.DictReader(open(sys.argv[2])))
columns = ["wheel_disp", "body_disp", "wheel_vel", "body_vel", "road_disp"]
for s in seen:
    k = int(s["step"])
    for c in columns:
        if float(s[c]) != float(rows[k][c]):
            sys.exit(f"FAIL: step {k}: {c} is {s[c]} on the wire, {rows[k][c]} in timeseries.csv")
steps = [int(s["step"]) for s in seen]
if steps != list(range(len(rows))):
    missing = sorted(set(range(len(rows))) - set(steps))
    sys.exit(f"FAIL: the observer's steps are not 0..{len(rows) - 1} in order, each once: "
             f"{len(seen)} samples, {len(missing)} missing (the first: {missing[:5]})")
print(f"ok: the Fast DDS observer saw every sample, steps 0..{steps[-1]}, each equal to timeseries.csv")
PY

# Bad command lines: exit 2, naming the option.
for bad in "fastdds_controller --domain 999:--domain" "fastdds_observer --run x:--out is required" \
           "fastdds_observer --out $work/x.csv --timeout 0:--timeout"; do
  cmd=${bad%%:*} expected=${bad#*:} status=0
  # shellcheck disable=SC2086
  "$bin"/$cmd > "$work/bad.out" 2>&1 || status=$?
  [ "$status" -eq 2 ] && grep -q -- "$expected" "$work/bad.out" ||
    { echo "FAIL: '$cmd' exited $status:"; cat "$work/bad.out"; exit 1; }
done
echo "ok: bad command lines exit 2 and name the option"
