#!/usr/bin/env bash
# The golden byte-identity test (issue #19): the SHA-256 of timeseries.csv
# for a set of cases, from `qcar simulate` and from `qcar run` over DDS,
# against tests/integration/golden/timeseries.sha256, and of the sweep.csv of
# a sweep sharded in two and merged. A change that leaves behaviour alone
# (a restructuring) keeps every hash; one that changes a number must say so
# by recording the new hashes (--update) in the same commit.
#   golden_timeseries.sh BIN_DIR SOURCE_DIR WORK_DIR [--update]
# The hashes are of the Release build (gcc, deploy/): another compiler or
# instrumented build may round differently, so deploy/sanitize.sh leaves
# this test out.
set -euo pipefail
bin=$1 source_dir=$2 work=$3 mode=${4:-check}
golden="$source_dir/tests/integration/golden/timeseries.sha256"
paper="$source_dir/scenarios/paper.toml"
rm -rf "$work" && mkdir -p "$work"

# name | --set overrides (the paper's cases, then one of each kind of model)
cases=(
  "passive|controller.type=passive"
  "sfc-no-delay|controller.type=sfc actuator.delay=0"
  "sfc-35ms|controller.type=sfc"
  "dbc-35ms|controller.type=dbc"
  "dbc-ode-predictor|controller.type=dbc controller.predictor=ode"
  "iso8608-exact-plant|controller.type=dbc road.type=iso8608 plant.integrator=exact"
  "link-jitter-loss|controller.type=dbc network.sensor.delay=0.002 network.sensor.jitter=exponential network.sensor.jitter_mean=0.002 network.command.loss=bernoulli network.command.loss_probability=0.05"
  "road-preview|controller.type=dbc controller.road=preview controller.preview=0.02"
  "road-estimate|controller.type=dbc controller.road=estimate"
)

actual="$work/actual.sha256"
: > "$actual"
failures=0
for entry in "${cases[@]}"; do
  name=${entry%%|*}
  sets=()
  for s in ${entry#*|}; do sets+=(--set "$s"); done
  for how in simulate run; do
    if ! timeout 120 "$bin/qcar" "$how" "$paper" "${sets[@]}" --out "$work/$name-$how" > "$work/$name-$how.log" 2>&1; then
      echo "FAIL: qcar $how $name exited non-zero:"; tail -5 "$work/$name-$how.log"; exit 1
    fi
  done
  sim=$(sha256sum < "$work/$name-simulate/timeseries.csv" | cut -d' ' -f1)
  dds=$(sha256sum < "$work/$name-run/timeseries.csv" | cut -d' ' -f1)
  if [ "$sim" != "$dds" ]; then
    echo "FAIL: $name: qcar run's timeseries.csv differs from qcar simulate's"; failures=$((failures + 1))
  fi
  echo "$sim  $name" >> "$actual"
done

# A sweep in two shards, merged: its sweep.csv is the unsharded one's.
sweep=(--vary actuator.delay=0.02,0.035,0.05 --vary controller.type=sfc,dbc --set run.duration=1 --jobs 1)
for k in 0 1; do
  timeout 120 "$bin/qcar" sweep "$paper" "${sweep[@]}" --shard "$k/2" --out "$work/shard$k" > "$work/shard$k.log" 2>&1 ||
    { echo "FAIL: shard $k/2 exited non-zero:"; tail -5 "$work/shard$k.log"; exit 1; }
done
timeout 120 "$bin/qcar" sweep --merge "$work/shard0" "$work/shard1" --out "$work/merged" > "$work/merge.log" 2>&1 ||
  { echo "FAIL: the merge exited non-zero:"; tail -5 "$work/merge.log"; exit 1; }
echo "$(sha256sum < "$work/merged/sweep.csv" | cut -d' ' -f1)  sharded-sweep" >> "$actual"

if [ "$mode" = "--update" ]; then
  [ "$failures" -eq 0 ] || { echo "FAIL: not recorded: qcar run and qcar simulate disagree"; exit 1; }
  cp "$actual" "$golden"
  echo "recorded $(wc -l < "$golden") hashes in $golden"
  exit 0
fi
[ -f "$golden" ] || { echo "FAIL: no $golden (record it with --update)"; exit 1; }
if ! diff -u "$golden" "$actual" > "$work/diff.txt"; then
  echo "FAIL: outputs differ from the golden hashes (tests/integration/golden/timeseries.sha256):"
  cat "$work/diff.txt"
  failures=$((failures + 1))
fi
[ "$failures" -eq 0 ] || exit 1
echo "ok: $(wc -l < "$actual") outputs equal their golden hashes, over DDS as in process"
