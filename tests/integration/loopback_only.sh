#!/usr/bin/env bash
# The hard network rule: a distributed run sends nothing on any interface
# but loopback. Captures UDP on every other interface that is up during a
# `qcar run` and requires zero packets. Needs root and tcpdump (exit 77,
# CTest skip, without them). Domain 0 of RTPS uses UDP ports 7400-7700 here..
set -euo pipefail
bin=$1 source_dir=$2 work=$3
[ "$(id -u)" -eq 0 ] || { echo "skip: needs root"; exit 77; }
command -v tcpdump >/dev/null || { echo "skip: needs tcpdump"; exit 77; }
rm -rf "$work" && mkdir -p "$work"

mapfile -t interfaces < <(ip -o link show up | awk -F': ' '{print $2}' | cut -d@ -f1 | grep -vx lo || true)
[ ${#interfaces[@]} -gt 0 ] || { echo "no interface besides lo is up: nothing to check"; exit 0; }
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap cleanup EXIT
for i in "${interfaces[@]}"; do
  timeout 60 tcpdump -i "$i" -n -w "$work/$i.pcap" udp portrange 7400-7700 > "$work/$i.log" 2>&1 & pids+=($!)
done
sleep 1  # tcpdump needs a moment to attach; there is no event to wait on
timeout 60 "$bin/qcar" run "$source_dir/scenarios/paper.toml" --set run.duration=1 --out "$work/run" > /dev/null
# Every program: the relays too.
timeout 60 "$bin/qcar" run "$source_dir/scenarios/paper.toml" --set run.duration=0.5 --set run.pacing=realtime \
  --set run.wall_clock_links=qcar-link --out "$work/relay_run" > /dev/null
# The example participants have their own loopback defaults: the plain-C
# controller (Cyclone, compiled in) and the Fast DDS controller and observer
# (Fast DDS's transport settings). Started together they discover each
# other for a few seconds (then give up waiting for a run).
probe="loopback-probe-$$"
timeout 3 "$bin/byo_controller" --run "$probe" > /dev/null 2>&1 &
if [ -x "$bin/fastdds_controller" ]; then
  timeout 3 "$bin/fastdds_controller" --run "$probe" > /dev/null 2>&1 &
  timeout 3 "$bin/fastdds_observer" --run "$probe" --out "$work/observer.csv" --timeout 2 > /dev/null 2>&1 &
fi
wait_probes() { local j; for j in $(jobs -p); do case " ${pids[*]} " in *" $j "*) ;; *) wait "$j" || true;; esac; done; }
wait_probes
sleep 1
cleanup
for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
pids=()
for i in "${interfaces[@]}"; do
  n=$(tcpdump -r "$work/$i.pcap" -n 2>/dev/null | wc -l)
  echo "$i: $n DDS (UDP 7400-7700) packets during the run"
  [ "$n" -eq 0 ] || { tcpdump -r "$work/$i.pcap" -n | head; exit 1; }
done
echo "no DDS traffic left loopback"
