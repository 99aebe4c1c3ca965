#!/usr/bin/env bash
# libqcar-participant (participant/, docs/participant-library.md): its C
# examples take qcar's own participants' places in attached runs and give
# the in-process result byte for byte, also over a 10 ms jittered command
# link. The C controller (passive, SFC) replaces qcar-controller, the C
# actuator (the exact shift, pipelined by its declared lead) qcar-actuator.
# Served by qcar's own node, each sends its records in batches. Bad use is
# refused with words: a key of the wrong type, an error from a callback, a
# run that never comes.
#   participant_library.sh BIN_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
bin=$1 source_dir=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
paper="$source_dir/scenarios/paper.toml"
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
# shellcheck source=attached-run-lib.sh
source "$(dirname "$0")/attached-run-lib.sh"

jitter="--set network.command.delay=0.01 --set network.command.jitter=exponential --set network.command.jitter_mean=0.005"

recorded_from() {
  python3 -c 'import json, sys
print(" ".join(p["name"] + "=" + p.get("recorded_from", "-") for p in json.load(open(sys.argv[1]))["participants"]))' \
    "$work/$1/summary.json"
}

for case in "passive:--set controller.type=passive" "sfc0:--set controller.type=sfc --set actuator.delay=0" \
            "sfc35:--set controller.type=sfc --set run.abort_above=0.2" \
            "sfc0jitter:--set controller.type=sfc --set actuator.delay=0 $jitter"; do
  name=c-controller-${case%%:*} sets=${case#*:}
  # shellcheck disable=SC2086
  attached_run "$bin/c_controller" "$name" --set run.duration=1.5 $sets ||
    { echo "FAIL: $name run"; tail -n 5 "$work/$name.log" "$work/$name-controller.log"; exit 1; }
  # shellcheck disable=SC2086
  same_as_simulate "$name" --set run.duration=1.5 $sets
  [ "$(recorded_from "$name")" = "plant=qcar_records_plant controller=qcar_records_controller actuator=qcar_records_actuator" ] ||
    { echo "FAIL: $name: recorded from $(recorded_from "$name")"; exit 1; }
done
echo "ok: the C controller is recorded from its records samples, as qcar-controller is"

for case in "dbc:--set controller.type=dbc" "dbcjitter:--set controller.type=dbc $jitter" \
            "sfc0:--set controller.type=sfc --set actuator.delay=0"; do
  name=c-actuator-${case%%:*} sets=${case#*:} run="lib-$$-${case%%:*}"
  participant_pids=()
  start_participant "$bin/qcar-plant" "$name" "$run" plant
  start_participant "$bin/qcar-controller" "$name" "$run" controller
  start_participant "$bin/c_actuator" "$name" "$run" actuator
  # shellcheck disable=SC2086
  finish_attached_run "$name" "$run" --set run.duration=1.5 $sets ||
    { echo "FAIL: $name run"; tail -n 5 "$work/$name.log" "$work/$name-actuator.log"; exit 1; }
  # shellcheck disable=SC2086
  same_as_simulate "$name" --set run.duration=1.5 $sets
done
# The paper's d = 35 steps: the library pipelined the C actuator by its lead.
lead=$(python3 -c 'import json, sys
s = json.load(open(sys.argv[1]))
print(next(p for p in s["participants"] if p["name"] == "actuator").get("counts", {}).get("pipeline_lead", "none"))' \
  "$work/c-actuator-dbc/summary.json")
[ "$lead" = 35 ] || { echo "FAIL: the C actuator's pipeline lead in summary.json is $lead, not 35"; exit 1; }
echo "ok: the C actuator was pipelined by its declared lead of 35 steps"

# A DBC run: the C controller's prepare callback refuses it, and the
# orchestrator names the callback's words.
status=0
attached_run "$bin/c_controller" c-controller-dbc --set run.duration=0.5 || status=$?
[ "$status" -ne 0 ] || { echo "FAIL: a DBC run with the C controller succeeded"; exit 1; }
grep -q "this example implements controller.type passive and sfc" "$work/c-controller-dbc.log" ||
  { echo "FAIL: the orchestrator did not name the callback's error"; cat "$work/c-controller-dbc.log"; exit 1; }
echo "ok: a callback's error reaches the orchestrator with its words"

# A run that never comes: the participant gives up at --config-timeout, exit 1.
status=0
timeout 30 "$bin/c_controller" --run "lib-$$-nobody" --config-timeout 1 > "$work/nobody.log" 2>&1 || status=$?
[ "$status" -eq 1 ] && grep -q "waiting for the run configuration of run 'lib-$$-nobody'" "$work/nobody.log" ||
  { echo "FAIL: a run that never came: exit $status"; cat "$work/nobody.log"; exit 1; }
echo "ok: a participant started for a run that never comes ends after --config-timeout, exit 1"

# A bad option: exit 2, named.
status=0
"$bin/c_controller" --grant-timeout nope > "$work/badopt.log" 2>&1 || status=$?
[ "$status" -eq 2 ] && grep -q "grant-timeout" "$work/badopt.log" ||
  { echo "FAIL: a bad option: exit $status"; cat "$work/badopt.log"; exit 1; }
"$bin/c_controller" --help | grep -q -- "--run" || { echo "FAIL: --help"; exit 1; }
echo "ok: a bad option exits 2 naming it; --help lists the options"

# Bad use, each with words and the exit code of qcar's own nodes.
misuse=$bin/participant_misuse
expect_misuse() {  # MODE EXIT WANTED WORDS LOG
  local mode=$1 code=$2 want=$3 words=$4 log=$5
  [ "$code" -eq "$want" ] || { echo "FAIL: $mode: exit $code, not $want"; cat "$log"; exit 1; }
  grep -qE -- "$words" "$log" || { echo "FAIL: $mode: no '$words' in $log:"; cat "$log"; exit 1; }
  echo "ok: $mode: exit $want, '$words'"
}
# MODE, the participant's exit code, and the words qcar run's log must show.
for case in "wrong-type|2|controller.gain is a float array, not a float" \
            "unknown-key|2|the configuration has no key 'controller.no_such_key'" \
            "step-error|1|the test's controller failed at step 10" \
            "stale-words|1|the step callback returned [0-9]+" \
            "null-key|2|null-key: result 4: qcar_config_int: key is NULL"; do
  IFS='|' read -r mode want words <<< "$case"
  name=misuse-$mode status=0 code=0
  participant_pids=()
  start_participant "$bin/qcar-plant" "$name" "lib-$$-$mode" plant
  start_participant "$bin/qcar-actuator" "$name" "lib-$$-$mode" actuator
  timeout 60 "$misuse" "$mode" --run "lib-$$-$mode" > "$work/$name-controller.log" 2>&1 & misuse_pid=$!
  timeout 60 "$bin/qcar" run "$paper" --attach --run "lib-$$-$mode" --discovery-timeout 20 --step-timeout 10 \
    --set controller.type=sfc --set run.duration=0.5 --out "$work/$name" > "$work/$name.log" 2>&1 || status=$?
  wait "$misuse_pid" || code=$?
  wait "${participant_pids[@]}" 2>/dev/null || true
  [ "$status" -ne 0 ] || { echo "FAIL: $mode: the run succeeded"; exit 1; }
  expect_misuse "$mode" "$code" "$want" "$words" "$work/$name.log"
done
grep -q "the configuration's controller.gain is a float array, not a float" "$work/misuse-wrong-type-controller.log" ||
  { echo "FAIL: qcar_participant_error() did not give the getter's words"; exit 1; }
# The others of a run that failed at start-up name its cause, not "the orchestrator disappeared".
for role in plant actuator; do
  grep -q "the orchestrator ended the run before it started: .*controller.no_such_key" \
    "$work/misuse-unknown-key-$role.log" ||
    { echo "FAIL: the $role did not name why the run ended before it started:"; cat "$work/misuse-unknown-key-$role.log"; exit 1; }
done
echo "ok: after a start-up failure the others name its cause"

# A step slower than the orchestrator's --step-timeout and than the lease
# (1 s): the run fails in bounded time, naming the role it waited for, or,
# when the blocked participant's lease ran out first (seen under ASan), the
# role it lost.
status=0
participant_pids=()
start_participant "$bin/qcar-plant" misuse-slow "lib-$$-slow" plant
start_participant "$bin/qcar-actuator" misuse-slow "lib-$$-slow" actuator
timeout 60 "$misuse" slow --run "lib-$$-slow" > "$work/misuse-slow-controller.log" 2>&1 & participant_pids+=($!)
timeout 60 "$bin/qcar" run "$paper" --attach --run "lib-$$-slow" --discovery-timeout 20 --step-timeout 1 \
  --set controller.type=sfc --set run.duration=0.5 --out "$work/misuse-slow" > "$work/misuse-slow.log" 2>&1 || status=$?
wait "${participant_pids[@]}" 2>/dev/null || true
expect_misuse slow "$status" 1 "waiting for the controller's command|lost the controller" "$work/misuse-slow.log"

# A participant in a long prepare callback is "joined, in its prepare", not "never seen".
status=0
participant_pids=()
start_participant "$bin/qcar-plant" misuse-slow-prepare "lib-$$-slowprep" plant
start_participant "$bin/qcar-actuator" misuse-slow-prepare "lib-$$-slowprep" actuator
timeout 60 "$misuse" slow-prepare --run "lib-$$-slowprep" > "$work/misuse-slow-prepare-controller.log" 2>&1 &
participant_pids+=($!)
timeout 60 "$bin/qcar" run "$paper" --attach --run "lib-$$-slowprep" --discovery-timeout 3 --set controller.type=sfc \
  --set run.duration=0.2 --out "$work/misuse-slow-prepare" > "$work/misuse-slow-prepare.log" 2>&1 || status=$?
wait "${participant_pids[@]}" 2> /dev/null || true
expect_misuse slow-prepare "$status" 1 "qcar-controller \(joined, in its prepare\)" "$work/misuse-slow-prepare.log"

# destroy() in a callback is refused with words, and the run goes on to its end.
participant_pids=()
start_participant "$bin/qcar-plant" misuse-destroy "lib-$$-destroy" plant
start_participant "$bin/qcar-actuator" misuse-destroy "lib-$$-destroy" actuator
timeout 60 "$misuse" destroy-in-step --run "lib-$$-destroy" > "$work/misuse-destroy-controller.log" 2>&1 & participant_pids+=($!)
finish_attached_run misuse-destroy "lib-$$-destroy" --set controller.type=sfc --set run.duration=0.2 ||
  { echo "FAIL: destroy() in a callback broke the run"; tail -n 5 "$work"/misuse-destroy*.log; exit 1; }
grep -q "qcar_participant_destroy: called while the participant runs" "$work/misuse-destroy-controller.log" ||
  { echo "FAIL: destroy() in a callback was not refused with words"; cat "$work/misuse-destroy-controller.log"; exit 1; }
echo "ok: destroy() in a callback is refused, and the run completes"

status=0
timeout 30 "$misuse" second-thread --run "lib-$$-unused" > "$work/misuse-thread.log" 2>&1 || status=$?
expect_misuse second-thread "$status" 0 "qcar_participant_set_run: called from another thread than the one that created the participant" \
  "$work/misuse-thread.log"

status=0
timeout 30 "$misuse" interrupt --run "lib-$$-never" > "$work/misuse-interrupt.log" 2>&1 || status=$?
expect_misuse interrupt "$status" 143 "result 3: interrupted by SIGTERM" "$work/misuse-interrupt.log"

# The Python controller (examples/python-controller), through the build
# tree's qcar_participant module: byte-identical as well. Not with a
# library built under AddressSanitizer, whose runtime Python lacks.
export PYTHONPATH="$bin/../python"
if nm -D "$bin/../lib/libqcar-participant.so.1" | grep ' U __asan_' > /dev/null; then  # not -q: nm would die of SIGPIPE
  echo "skip: the Python parts (the library is built under AddressSanitizer; python3 is not)"
  python_parts=0
else
  python_parts=1
fi
if [ "$python_parts" = 1 ]; then
python_controller=$source_dir/examples/python-controller/controller.py
for case in "sfc0:--set controller.type=sfc --set actuator.delay=0" "sfc35:--set controller.type=sfc --set run.abort_above=0.2" \
            "sfc0jitter:--set controller.type=sfc --set actuator.delay=0 $jitter" "passive:--set controller.type=passive"; do
  name=python-${case%%:*} sets=${case#*:}
  # shellcheck disable=SC2086
  attached_run "$python_controller" "$name" --set run.duration=1.5 $sets ||
    { echo "FAIL: $name run"; tail -n 5 "$work/$name.log" "$work/$name-controller.log"; exit 1; }
  # shellcheck disable=SC2086
  same_as_simulate "$name" --set run.duration=1.5 $sets
done

# A Python step that raises: the run fails, and the orchestrator names the exception.
status=0
attached_run "$source_dir/tests/integration/participant_raises.py" python-raises --set controller.type=sfc \
  --set run.duration=0.5 || status=$?
[ "$status" -ne 0 ] || { echo "FAIL: a raising Python step: the run succeeded"; exit 1; }
grep -q "the step callback raised ZeroDivisionError: division by zero" "$work/python-raises.log" ||
  { echo "FAIL: the orchestrator did not name the exception"; cat "$work/python-raises.log"; exit 1; }
echo "ok: a Python step that raises ends the run, the exception named"

# The Python module used wrongly (tests/integration/participant_python_misuse.py).
python_misuse=$source_dir/tests/integration/participant_python_misuse.py
status=0
PYTHON_MISUSE_MODE=no-step timeout 30 python3 "$python_misuse" --run "lib-$$-nostep" > "$work/python-nostep.log" 2>&1 || status=$?
expect_misuse python-no-step "$status" 2 "a controller needs a step: decorate one with on_state" "$work/python-nostep.log"
for case in "run-in-prepare|RuntimeError: qcar_participant: run\(\) called while the participant runs" \
            "unencodable|the step callback raised ValueError: bad \\\\udcff surrogate"; do
  IFS='|' read -r mode words <<< "$case"
  status=0
  export PYTHON_MISUSE_MODE=$mode
  attached_run "$python_misuse" "python-$mode" --set controller.type=sfc --set run.duration=0.2 || status=$?
  [ "$status" -ne 0 ] || { echo "FAIL: python $mode: the run succeeded"; exit 1; }
  expect_misuse "python-$mode" 1 1 "$words" "$work/python-$mode.log"
done
# A pipelined Python actuator: byte-identical, in blocks.
name=python-pipelined run="lib-$$-pypipe"
participant_pids=()
start_participant "$bin/qcar-plant" "$name" "$run" plant
start_participant "$bin/qcar-controller" "$name" "$run" controller
PYTHON_MISUSE_MODE=pipelined timeout 60 python3 "$python_misuse" --run "$run" > "$work/$name-actuator.log" 2>&1 & participant_pids+=($!)
finish_attached_run "$name" "$run" --set run.duration=1.0 ||
  { echo "FAIL: $name run"; tail -n 5 "$work/$name.log" "$work/$name-actuator.log"; exit 1; }
same_as_simulate "$name" --set run.duration=1.0
# A callback that blocks holds neither SIGINT nor SIGTERM beyond 2 s (the module waits 1 s for it).
for sig in INT TERM; do
  name=python-blocking-$sig run="lib-$$-block-$sig"
  participant_pids=()
  start_participant "$bin/qcar-plant" "$name" "$run" plant
  start_participant "$bin/qcar-actuator" "$name" "$run" actuator
  PYTHON_MISUSE_MODE=blocking env --default-signal=INT python3 "$python_misuse" --run "$run" > "$work/$name-controller.log" 2>&1 &
  python_pid=$!
  timeout 60 "$bin/qcar" run "$paper" --attach --run "$run" --discovery-timeout 30 --step-timeout 30 \
    --set controller.type=sfc --set run.duration=0.2 --out "$work/$name" > "$work/$name.log" 2>&1 & run_pid=$!
  for _ in $(seq 300); do grep -q "preparing" "$work/$name-controller.log" && break; sleep 0.1; done
  grep -q "preparing" "$work/$name-controller.log" || { echo "FAIL: $name: the prepare callback never ran"; exit 1; }
  started=$(date +%s%N) status=0
  kill -"$sig" "$python_pid"
  wait "$python_pid" || status=$?
  elapsed_ms=$(( ($(date +%s%N) - started) / 1000000 ))
  want=$(( 128 + $(kill -l "$sig") ))
  [ "$status" -eq "$want" ] || { echo "FAIL: $name: exit $status, not $want"; cat "$work/$name-controller.log"; exit 1; }
  [ "$elapsed_ms" -lt 2000 ] || { echo "FAIL: $name: ended $elapsed_ms ms after SIG$sig"; exit 1; }
  wait "$run_pid" 2> /dev/null || true
  wait "${participant_pids[@]}" 2> /dev/null || true
  echo "ok: SIG$sig ends a Python participant whose callback blocks ($elapsed_ms ms, exit $want)"
done

# Ctrl-C: the Python participant waiting for a run ends at once, exit 130.
# (env --default-signal: a shell's background jobs inherit SIGINT ignored.)
# SIGINT once it waits, that is once its DDS threads run (a fixed 1.5 s
# came before python3 had started under stress-ng), within 30 s.
env --default-signal=INT python3 "$python_controller" --run "lib-$$-ctrl-c" > "$work/python-sigint.log" 2>&1 &
python_pid=$!
for _ in $(seq 300); do
  [ "$(ls "/proc/$python_pid/task" 2> /dev/null | wc -l)" -ge 5 ] && break
  sleep 0.1
done
[ "$(ls "/proc/$python_pid/task" 2> /dev/null | wc -l)" -ge 5 ] ||
  { kill -KILL "$python_pid" 2> /dev/null; echo "FAIL: the Python participant did not start waiting within 30 s"; exit 1; }
started=$(date +%s%N) status=0
kill -INT "$python_pid"
wait "$python_pid" || status=$?
elapsed_ms=$(( ($(date +%s%N) - started) / 1000000 ))
[ "$status" -eq 130 ] && grep -q "interrupted by SIGINT" "$work/python-sigint.log" ||
  { echo "FAIL: Ctrl-C: exit $status, not 130"; cat "$work/python-sigint.log"; exit 1; }
[ "$elapsed_ms" -lt 5000 ] || { echo "FAIL: Ctrl-C took $elapsed_ms ms to end it"; exit 1; }
echo "ok: Ctrl-C ends a waiting Python participant (exit 130, $elapsed_ms ms after SIGINT)"
fi

# An orchestrator of another wire protocol (qcar_rogue --mode protocol2):
# the participant refuses its run with words, exit 1, before its --config-timeout.
"$bin/qcar_rogue" --run "lib-$$-v2" --mode protocol2 --seconds 20 > "$work/rogue-v2.log" 2>&1 & rogue_pid=$!
status=0
timeout 30 "$bin/c_controller" --run "lib-$$-v2" --config-timeout 15 > "$work/protocol2.log" 2>&1 || status=$?
kill "$rogue_pid" 2>/dev/null || true
expect_misuse protocol2 "$status" 1 "speaks wire protocol 2, this participant wire protocol 1" "$work/protocol2.log"

# A data file travels with the run configuration (#17): the getter gives its
# bytes, and the run with a CSV road is byte-identical too.
printf 'distance,height\n0,0\n5,0\n5.5,0.02\n6,0\n100,0\n' > "$work/road.csv"
road="--set road.type=csv --set road.file=$work/road.csv --set controller.type=passive --set run.duration=1.0"
participant_pids=()
start_participant "$bin/qcar-plant" data-file "lib-$$-data" plant
start_participant "$bin/qcar-actuator" data-file "lib-$$-data" actuator
timeout 60 "$misuse" data-file --run "lib-$$-data" > "$work/data-file-controller.log" 2>&1 & participant_pids+=($!)
# shellcheck disable=SC2086
finish_attached_run data-file "lib-$$-data" $road || { echo "FAIL: data-file run"; tail -n 5 "$work/data-file.log"; exit 1; }
# shellcheck disable=SC2086
same_as_simulate data-file $road
grep -q "road.file: $(wc -c < "$work/road.csv") bytes, first line 'distance,height'" "$work/data-file-controller.log" ||
  { echo "FAIL: qcar_config_data_file did not give road.csv"; cat "$work/data-file-controller.log"; exit 1; }
echo "ok: qcar_config_data_file gives the road.csv the run configuration carries"
