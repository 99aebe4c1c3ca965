#!/usr/bin/env bash
# A lockstep run across namespace hosts with 20 % random packet loss on
# every receiver (iptables' statistic match; this kernel has no netem).
# DDS reliability retransmits: the timeseries must equal the loss-free run
# byte for byte. Prints the slowdown. Needs root and iptables (exit 77, CTest
# skip, without them). Everything it creates is removed on exit.
set -euo pipefail
bin=$1 source_dir=$2 work=$3
duration=${QCAR_LOSS_DURATION:-0.3}
[ "$(id -u)" -eq 0 ] || { echo "skip: needs root"; exit 77; }
command -v iptables >/dev/null || { echo "skip: needs iptables"; exit 77; }
source "$source_dir/deploy/netns-lib.sh"
netns_up
rm -rf "$work" && mkdir -p "$work"

# One multi-host run; $1 names it.
run_across_hosts() {
  local name=$1 run="loss-$$-$1"
  mkdir -p "$work/$name/logs"
  in_host plant timeout 120 "$bin/qcar-plant" --run "$run" > "$work/$name/logs/plant.log" 2>&1 & track_pid $!
  in_host ctrl timeout 120 "$bin/qcar-controller" --run "$run" > "$work/$name/logs/controller.log" 2>&1 & track_pid $!
  in_host act timeout 120 "$bin/qcar-actuator" --run "$run" > "$work/$name/logs/actuator.log" 2>&1 & track_pid $!
  in_host orch timeout 120 "$bin/qcar" run "$source_dir/scenarios/paper.toml" --attach --run "$run" \
    --set run.duration="$duration" --discovery-timeout 30 --step-timeout 30 --out "$work/$name/out" \
    > "$work/$name/qcar.log" 2>&1 || { cat "$work/$name/qcar.log"; exit 1; }
  for p in "${netns_pids[@]}"; do wait "$p"; done
  netns_pids=()
}

wall_per_step() {
  python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["transport"]["wall_time_per_step_us"])' "$1"
}

run_across_hosts clean
for h in "${netns_hosts[@]}"; do
  ip netns exec "${netns_tag}${h}" iptables -A INPUT -p udp -m statistic --mode random --probability 0.2 -j DROP
done
run_across_hosts lossy
dropped=0
for h in "${netns_hosts[@]}"; do
  n=$(ip netns exec "${netns_tag}${h}" iptables -L INPUT -v -x -n | awk '/DROP/ {print $1}')
  dropped=$((dropped + n))
done

cmp "$work/clean/out/timeseries.csv" "$work/lossy/out/timeseries.csv"
"$bin/qcar" simulate "$source_dir/scenarios/paper.toml" --set run.duration="$duration" --out "$work/sim" > /dev/null
cmp "$work/lossy/out/timeseries.csv" "$work/sim/timeseries.csv"
clean=$(wall_per_step "$work/clean/out/summary.json")
lossy=$(wall_per_step "$work/lossy/out/summary.json")
echo "20 % loss on every receiver: $dropped packets dropped; timeseries byte-identical to the loss-free run"
python3 -c 'import sys; c, l = map(float, sys.argv[1:]); print(f"wall time per step: {c:.0f} us loss-free, {l:.0f} us with loss ({l / c:.1f}x slower)")' "$clean" "$lossy"
