#!/usr/bin/env bash
# The plain-C bring-your-own controller (examples/c-controller) takes
# qcar-controller's place in an attached run, next to qcar-plant and
# qcar-actuator, and gives the in-process result byte for byte: passive,
# SFC without delay, and SFC with the paper's 35 ms delay (which diverges).
# It refuses a DBC run with an error the orchestrator names.
#   byo_c_controller.sh BIN_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
bin=$1 source_dir=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
paper="$source_dir/scenarios/paper.toml"
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT

attached_run() {  # NAME OVERRIDES...: the C controller with qcar's plant and actuator
  local name=$1; shift
  local run="byo-$$-$name"
  timeout 60 "$bin/qcar-plant" --run "$run" > "$work/$name-plant.log" 2>&1 &
  timeout 60 "$bin/qcar-actuator" --run "$run" > "$work/$name-actuator.log" 2>&1 &
  timeout 60 "$bin/byo_controller" --run "$run" > "$work/$name-controller.log" 2>&1 &
  local status=0
  timeout 60 "$bin/qcar" run "$paper" --attach --run "$run" --discovery-timeout 20 --step-timeout 10 "$@" \
    --out "$work/$name" > "$work/$name.log" 2>&1 || status=$?
  wait
  return $status
}

for case in "passive:--set controller.type=passive" "sfc0:--set controller.type=sfc --set actuator.delay=0" \
            "sfc35:--set controller.type=sfc --set run.abort_above=0.2"; do
  name=${case%%:*} sets=${case#*:}
  # shellcheck disable=SC2086
  "$bin/qcar" simulate "$paper" --set run.duration=1.5 $sets --out "$work/$name-sim" > /dev/null
  # shellcheck disable=SC2086
  attached_run "$name" --set run.duration=1.5 $sets || { echo "FAIL: $name run"; tail -5 "$work/$name.log" "$work/$name-controller.log"; exit 1; }
  cmp "$work/$name-sim/timeseries.csv" "$work/$name/timeseries.csv" ||
    { echo "FAIL: $name: timeseries.csv differs from qcar simulate"; exit 1; }
  echo "ok: $name byte-identical to in-process ($(wc -l < "$work/$name/timeseries.csv") lines)"
done

status=0
attached_run dbc --set run.duration=0.5 || status=$?
[ "$status" -ne 0 ] || { echo "FAIL: a DBC run with the C controller succeeded"; exit 1; }
grep -q "implements controller.type passive and sfc" "$work/dbc.log" ||
  { echo "FAIL: the orchestrator did not name the controller's error"; cat "$work/dbc.log"; exit 1; }
echo "ok: dbc refused, named by the orchestrator"
