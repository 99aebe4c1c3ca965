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

# Data files relative to the scenario (#17): the orchestrator's host has them,
# the participants' hosts start in / and have none; they use the copies the
# run configuration carries.
mkdir -p "$work/scn"
printf 'distance,height\n0,0\n10,0.05\n20,0\n' > "$work/scn/road.csv"
printf '0.001\n0.003\n0.002\n' > "$work/scn/sensor.csv"
printf '[run]\nduration = 1.0\n[road]\ntype = "csv"\nfile = "road.csv"\n[network.sensor]\ntrace = "sensor.csv"\n' \
  > "$work/scn/s.toml"
run="netns-files-$$"
for role in plant controller actuator; do
  host=$role; [ "$role" = controller ] && host=ctrl; [ "$role" = actuator ] && host=act
  in_host "$host" bash -c "cd / && exec timeout 60 $bin/qcar-$role --run $run" > "$work/logs/files-$role.log" 2>&1 &
  track_pid $!
done
(cd "$work" && in_host orch timeout 60 "$bin/qcar" run scn/s.toml --attach --run "$run" --discovery-timeout 20 \
  --out "$work/files-dds")
for p in "${netns_pids[@]}"; do wait "$p"; done
netns_pids=()
(cd "$work" && "$bin/qcar" simulate scn/s.toml --out "$work/files-sim" > /dev/null)
cmp "$work/files-dds/timeseries.csv" "$work/files-sim/timeseries.csv"
echo "netns multi-host run with relative data files equals the in-process run byte for byte"
