#!/usr/bin/env bash
# deploy/netns-multihost.sh BIN_DIR SOURCE_DIR WORK_DIR
# Multi-host run: the orchestrator, the plant, the controller and the
# actuator each in a network namespace of their own (deploy/netns-lib.sh).
# DDS uses deploy/cyclonedds-multihost.xml. The result must equal the
# in-process run byte for byte. Needs root; exits 77 (CTest skip) without
# it. Everything it creates is removed on exit.
set -euo pipefail
bin=$1 source_dir=$2 work=$3
[ "$(id -u)" -eq 0 ] || { echo "skip: needs root"; exit 77; }
command -v ip >/dev/null || { echo "skip: needs iproute2"; exit 77; }
source "$source_dir/deploy/netns-lib.sh"
netns_up

rm -rf "$work" && mkdir -p "$work/logs"
run="netns-$$"
in_host plant timeout 60 "$bin/qcar-plant" --run "$run" > "$work/logs/plant.log" 2>&1 & track_pid $!
in_host ctrl timeout 60 "$bin/qcar-controller" --run "$run" > "$work/logs/controller.log" 2>&1 & track_pid $!
in_host act timeout 60 "$bin/qcar-actuator" --run "$run" > "$work/logs/actuator.log" 2>&1 & track_pid $!
in_host orch timeout 60 "$bin/qcar" run "$source_dir/scenarios/paper.toml" --attach --run "$run" \
  --discovery-timeout 20 --out "$work/dds"
for p in "${netns_pids[@]}"; do wait "$p"; done
netns_pids=()

"$bin/qcar" simulate "$source_dir/scenarios/paper.toml" --out "$work/sim" > /dev/null
cmp "$work/dds/timeseries.csv" "$work/sim/timeseries.csv"
hosts_seen=$(grep -c '"host"' "$work/dds/summary.json")
[ "$hosts_seen" -eq 3 ] || { echo "expected 3 participants in summary.json, saw $hosts_seen"; exit 1; }
echo "netns multi-host run equals the in-process run byte for byte"
