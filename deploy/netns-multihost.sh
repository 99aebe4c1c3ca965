#!/usr/bin/env bash
# deploy/netns-multihost.sh BIN_DIR SOURCE_DIR WORK_DIR
# Multi-host run: the orchestrator, the plant, the controller and the
# actuator each in a network namespace of their own, joined by veth pairs
# to a bridge in a fifth namespace, with addresses that exist only inside
# those namespaces. DDS uses deploy/cyclonedds-multihost.xml. The result
# must equal the in-process run byte for byte. Needs root; exits 77 (CTest
# skip) without it. Everything it creates is removed on exit.
set -euo pipefail
bin=$1 source_dir=$2 work=$3
[ "$(id -u)" -eq 0 ] || { echo "skip: needs root"; exit 77; }
command -v ip >/dev/null || { echo "skip: needs iproute2"; exit 77; }

tag="q$$"
hosts=(orch plant ctrl act)
declare -A addr=([orch]=10.231.7.1 [plant]=10.231.7.2 [ctrl]=10.231.7.3 [act]=10.231.7.4)
pids=()

cleanup() {
  for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null || true; done
  for h in "${hosts[@]}" sw; do ip netns del "${tag}${h}" 2>/dev/null || true; done
}
trap cleanup EXIT

ip netns add "${tag}sw"
ip -n "${tag}sw" link add br0 type bridge
ip -n "${tag}sw" link set br0 up
for h in "${hosts[@]}"; do
  ns="${tag}${h}"
  ip netns add "$ns"
  ip link add "${tag}${h}0" type veth peer name "${tag}${h}1"
  ip link set "${tag}${h}0" netns "$ns"
  ip link set "${tag}${h}1" netns "${tag}sw"
  ip -n "${tag}sw" link set "${tag}${h}1" master br0 up
  ip -n "$ns" addr add "${addr[$h]}/24" dev "${tag}${h}0"
  ip -n "$ns" link set "${tag}${h}0" up
  ip -n "$ns" link set lo up
done

rm -rf "$work" && mkdir -p "$work/logs"
run="netns-$$"
in_host() {  # HOST CMD...: run CMD in HOST's namespace on the multi-host configuration
  local h=$1; shift
  ip netns exec "${tag}${h}" env QCAR_DDS_CONFIG="$source_dir/deploy/cyclonedds-multihost.xml" \
    QCAR_DDS_INTERFACE="${tag}${h}0" QCAR_PEER_1="${addr[orch]}" QCAR_PEER_2="${addr[plant]}" \
    QCAR_PEER_3="${addr[ctrl]}" QCAR_PEER_4="${addr[act]}" "$@"
}
in_host plant timeout 60 "$bin/qcar-plant" --run "$run" > "$work/logs/plant.log" 2>&1 & pids+=($!)
in_host ctrl timeout 60 "$bin/qcar-controller" --run "$run" > "$work/logs/controller.log" 2>&1 & pids+=($!)
in_host act timeout 60 "$bin/qcar-actuator" --run "$run" > "$work/logs/actuator.log" 2>&1 & pids+=($!)
in_host orch timeout 60 "$bin/qcar" run "$source_dir/scenarios/paper.toml" --attach --run "$run" \
  --discovery-timeout 20 --out "$work/dds"
for p in "${pids[@]}"; do wait "$p"; done
pids=()

"$bin/qcar" simulate "$source_dir/scenarios/paper.toml" --out "$work/sim" > /dev/null
cmp "$work/dds/timeseries.csv" "$work/sim/timeseries.csv"
hosts_seen=$(grep -c '"host"' "$work/dds/summary.json")
[ "$hosts_seen" -eq 3 ] || { echo "expected 3 participants in summary.json, saw $hosts_seen"; exit 1; }
echo "netns multi-host run equals the in-process run byte for byte"
