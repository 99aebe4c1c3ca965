# Sourced by the bring-your-own-controller tests: a run attached to qcar's
# own plant and actuator, with a controller program of the test's choosing.
#   bin=... work=... paper=... must be set.
#   attached_run CONTROLLER NAME OVERRIDES...   runs it (CONTROLLER: a program's path); returns qcar run's status
#   start_participants CONTROLLER NAME RUN      the first half: the three participants, in the background
#   start_participant PROGRAM NAME RUN ROLE     one of them (its log: NAME-ROLE.log)
#   await_participants NAME STATUS              their exits: STATUS, or 1 if one failed after a good run
#   finish_attached_run NAME RUN OVERRIDES...   the second half: qcar run --attach, then the participants' exits
#   same_as_simulate NAME OVERRIDES...          qcar simulate, then cmp of timeseries.csv
# Every process is bounded by timeout, and the caller's EXIT trap should kill $(jobs -p).

attached_run() {
  local controller=$1 name=$2; shift 2
  start_participants "$controller" "$name" "byo-$$-$name"
  finish_attached_run "$name" "byo-$$-$name" "$@"
}

participant_pids=()
start_participant() {
  local program=$1 name=$2 run=$3 role=$4
  timeout 60 "$program" --run "$run" > "$work/$name-$role.log" 2>&1 & participant_pids+=($!)
}

start_participants() {
  local controller=$1 name=$2 run=$3
  participant_pids=()
  start_participant "$bin/qcar-plant" "$name" "$run" plant
  start_participant "$bin/qcar-actuator" "$name" "$run" actuator
  start_participant "$controller" "$name" "$run" controller
}

finish_attached_run() {
  local name=$1 run=$2 status=0; shift 2
  timeout 60 "$bin/qcar" run "$paper" --attach --run "$run" --discovery-timeout 20 --step-timeout 10 "$@" \
    --out "$work/$name" > "$work/$name.log" 2>&1 || status=$?
  await_participants "$name" "$status"
}

# After a good run every participant must also leave cleanly.
await_participants() {
  local name=$1 status=$2 p
  for p in "${participant_pids[@]}"; do
    if ! wait "$p" && [ "$status" -eq 0 ]; then
      echo "FAIL: $name: a participant exited non-zero after the run:"; tail -n 5 "$work/$name"-*.log; status=1
    fi
  done
  return "$status"
}

# Byte for byte against the in-process run of the same overrides.
same_as_simulate() {
  local name=$1; shift
  "$bin/qcar" simulate "$paper" "$@" --out "$work/$name-sim" > /dev/null
  cmp "$work/$name-sim/timeseries.csv" "$work/$name/timeseries.csv" ||
    { echo "FAIL: $name: timeseries.csv differs from qcar simulate"; return 1; }
  echo "ok: $name byte-identical to in-process ($(wc -l < "$work/$name/timeseries.csv") lines)"
}
