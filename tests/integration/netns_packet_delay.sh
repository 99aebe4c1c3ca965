#!/usr/bin/env bash
# Packet-level wall-clock delay between test hosts: in real-time pacing,
# every packet the actuator's host receives from the controller's host is
# held 10 ms by qcar-netdelay (NFQUEUE; this kernel has no netem). The
# measured effective delay must land near actuator.delay + 10 ms.
# Needs root, iptables and qcar-netdelay; exits 77 (CTest skip) without them.
# The run's processes and the packet holder run at nice -10: real-time pacing
# measures the network only while it gets the CPU, and under the loaded
# pass (stress-ng at nice 0 on every core) it did not. Measured under
# stress-ng --cpu 2, 6 runs each: at nice 0 the error was -0.6..+3.0 ms with
# 2400-4000 late phases (one run of 7 failed the 3 ms bound); at -10,
# +0.5..+0.8 ms with 700-1900.
set -euo pipefail
bin=$1 source_dir=$2 work=$3
[ "$(id -u)" -eq 0 ] || { echo "skip: needs root"; exit 77; }
command -v iptables >/dev/null || { echo "skip: needs iptables"; exit 77; }
[ -x "$bin/qcar-netdelay" ] || { echo "skip: qcar-netdelay was not built (libnetfilter-queue-dev)"; exit 77; }
source "$source_dir/deploy/netns-lib.sh"
netns_up

rm -rf "$work" && mkdir -p "$work/logs"
ip netns exec "${netns_tag}act" iptables -A INPUT -p udp -s "${addr[ctrl]}" -j NFQUEUE --queue-num 0 --queue-bypass
ip netns exec "${netns_tag}act" nice -n -10 timeout 60 "$bin/qcar-netdelay" --queue 0 --delay-ms 10 --duration 50 \
  > "$work/logs/netdelay.log" 2>&1 & track_pid $!
run="delay-$$"
in_host plant nice -n -10 timeout 60 "$bin/qcar-plant" --run "$run" > "$work/logs/plant.log" 2>&1 & track_pid $!
in_host ctrl nice -n -10 timeout 60 "$bin/qcar-controller" --run "$run" > "$work/logs/controller.log" 2>&1 & track_pid $!
in_host act nice -n -10 timeout 60 "$bin/qcar-actuator" --run "$run" > "$work/logs/actuator.log" 2>&1 & track_pid $!
in_host orch nice -n -10 timeout 60 "$bin/qcar" run "$source_dir/scenarios/paper.toml" --attach --run "$run" \
  --discovery-timeout 20 --set run.pacing=realtime --set run.duration=1 --out "$work/dds"

/usr/bin/python3 - "$work/dds/summary.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
measured = s["delay"]["effective"]["mean"]
expected = s["delay"]["actuator"] + 0.010
error = measured - expected
print(f"effective delay {measured:.6f} s, expected {expected:.6f} s (actuator + 10 ms packet delay), "
      f"error {error:+.6f} s, {s['transport']['overruns']} late phases")
# A few steps of slack: NFQUEUE holds to about 1 ms here, and the step phases add up to one step.
sys.exit(0 if abs(error) <= 0.003 else 1)
PY
