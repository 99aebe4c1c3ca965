#!/usr/bin/env bash
# The plain-C bring-your-own controller (examples/c-controller) takes
# qcar-controller's place in an attached run, next to qcar-plant and
# qcar-actuator, and gives the in-process result byte for byte: passive,
# SFC without delay, SFC with the paper's 35 ms delay (which diverges), and
# SFC behind a lossy 3 ms sensor link (its first commands have no sample:
# the C controller must write qcar's -0, not 0).
# It refuses a DBC run with an error the orchestrator names. A copy that
# misreports input_step is refused by the orchestrator. The orchestrator
# records qcar's participants from their records samples and the C
# controller, which sends none, from its output topic.
#   byo_c_controller.sh BIN_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
bin=$1 source_dir=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
paper="$source_dir/scenarios/paper.toml"
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT

# shellcheck source=attached-run-lib.sh
source "$(dirname "$0")/attached-run-lib.sh"

for case in "passive:--set controller.type=passive" "sfc0:--set controller.type=sfc --set actuator.delay=0" \
            "sfc35:--set controller.type=sfc --set run.abort_above=0.2" \
            "sfclossy:--set controller.type=sfc --set actuator.delay=0 --set network.sensor.delay=0.003 --set network.sensor.loss=bernoulli --set network.sensor.loss_probability=0.2"; do
  name=${case%%:*} sets=${case#*:}
  # shellcheck disable=SC2086
  attached_run "$bin/byo_controller" "$name" --set run.duration=1.5 $sets ||
    { echo "FAIL: $name run"; tail -5 "$work/$name.log" "$work/$name-controller.log"; exit 1; }
  # shellcheck disable=SC2086
  same_as_simulate "$name" --set run.duration=1.5 $sets
  # A mixed run: qcar's own participants send their records in batches, the
  # C controller knows nothing of them and is recorded from its output topic.
  recorded=$(python3 -c 'import json, sys
print(" ".join(p["name"] + "=" + p.get("recorded_from", "-") for p in json.load(open(sys.argv[1]))["participants"]))' \
    "$work/$name/summary.json")
  [ "$recorded" = "plant=qcar_records_plant controller=qcar_force_command actuator=qcar_records_actuator" ] ||
    { echo "FAIL: $name: recorded from: $recorded"; exit 1; }
done
echo "ok: recorded from the records of qcar's participants and the C controller's own topic"

# input_step is checked from outside: the same controller stamping each
# command with the sensor step before the one its grant named is refused,
# naming the rule (issue #16: reporting k - d left the timeseries identical
# and silently doubled the effective delay in summary.json).
status=0
attached_run "$bin/byo_controller_misreporting" misreported --set controller.type=sfc --set actuator.delay=0 \
  --set run.duration=0.5 || status=$?
[ "$status" -eq 1 ] || { echo "FAIL: a misreported input_step gave exit code $status, not 1"; cat "$work/misreported.log"; exit 1; }
grep -q "the controller's output for step 1 carries input_step 0, but its grant named sensor sample 1" \
  "$work/misreported.log" || { echo "FAIL: the orchestrator did not name the wrong input_step"; cat "$work/misreported.log"; exit 1; }
echo "ok: a controller that misreports input_step is refused at its first such output"

status=0
attached_run "$bin/byo_controller" dbc --set run.duration=0.5 || status=$?
[ "$status" -ne 0 ] || { echo "FAIL: a DBC run with the C controller succeeded"; exit 1; }
grep -q "implements controller.type passive and sfc" "$work/dbc.log" ||
  { echo "FAIL: the orchestrator did not name the controller's error"; cat "$work/dbc.log"; exit 1; }
echo "ok: dbc refused, named by the orchestrator"
