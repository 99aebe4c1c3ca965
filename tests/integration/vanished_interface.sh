#!/usr/bin/env bash
# A participant whose network interface vanishes still leaves in bounded
# time on SIGTERM. Cyclone stops its receive threads by sending a packet to
# its own socket, which cannot arrive once the interface (and its address)
# is gone, so deleting the DDS domain would block for ever. qcar-plant runs
# in a namespace of this test's own, on a veth with an address that exists
# only there; the test deletes the veth, sends SIGTERM, and requires exit
# 143 within 10 s with the teardown message; qcar watch and an attached
# qcar run likewise leave after their timeouts. Needs root (exit 77 without).
#   vanished_interface.sh BIN_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
bin=$1 source_dir=$2 work=$3
[ "$(id -u)" -eq 0 ] || { echo "skip: needs root"; exit 77; }
rm -rf "$work" && mkdir -p "$work"
ns="qvan$$"
cleanup() {
  ip netns pids "$ns" 2>/dev/null | xargs -r kill -9 2>/dev/null || true
  ip netns del "$ns" 2>/dev/null || true
}
trap cleanup EXIT
ip netns add "$ns"
ip -n "$ns" link set lo up
ip -n "$ns" link add v0 type veth peer name v1
ip -n "$ns" addr add 10.231.9.1/24 dev v0
ip -n "$ns" link set v0 up
ip -n "$ns" link set v1 up
# Runs a program in the namespace on the multi-host configuration, on v0;
# the peer exists nowhere. Only in the background: it execs, so that $! is
# the program itself.
in_ns() {
  exec ip netns exec "$ns" env QCAR_DDS_INTERFACE=v0 QCAR_PEER_1=10.231.9.2 QCAR_PEER_2=10.231.9.2 \
    QCAR_PEER_3=10.231.9.2 QCAR_PEER_4=10.231.9.2 "$@" --dds-config "$source_dir/deploy/cyclonedds-multihost.xml"
}
# expect_exit WHAT PID STATUS LOG SECONDS: PID ends within SECONDS with STATUS
# and the teardown message in LOG.
expect_exit() {
  local what=$1 pid=$2 expected=$3 log=$4 seconds=$5 status=0
  for _ in $(seq $((seconds * 10))); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  kill -0 "$pid" 2>/dev/null && { echo "FAIL: $what still running after $seconds s"; grep -v ddsi_udp_conn_write "$log"; exit 1; }
  wait "$pid" || status=$?
  grep -v "ddsi_udp_conn_write" "$log"
  [ "$status" -eq "$expected" ] && grep -q "leaving DDS did not finish within 5 s" "$log" ||
    { echo "FAIL: $what exited $status (expected $expected) or without the teardown message"; exit 1; }
}

in_ns "$bin/qcar-plant" --run "vanish-$$" --config-timeout 60 > "$work/plant.log" 2>&1 &
plant=$!
# qcar watch, too: it gives up on the run after 2 s, then leaves DDS.
in_ns "$bin/qcar" watch --run "vanish-$$" --timeout 2 > "$work/watch.log" 2>&1 &
watcher=$!
# And an attached qcar run whose participants never come: it fails after 2 s, then leaves DDS.
in_ns "$bin/qcar" run "$source_dir/scenarios/paper.toml" --attach --run "vanish-orchestrator-$$" \
  --discovery-timeout 2 --out "$work/run" > "$work/run.log" 2>&1 &
orchestrator=$!
sleep 1  # joined the domain; there is no event to wait on from outside
ip -n "$ns" link del v0
start=$(date +%s%N)
kill -TERM "$plant"
expect_exit qcar-plant "$plant" 143 "$work/plant.log" 10
echo "ok: with its interface gone, qcar-plant left $(( ($(date +%s%N) - start) / 1000000 )) ms after SIGTERM, exit 143"
expect_exit "qcar watch" "$watcher" 1 "$work/watch.log" 15
echo "ok: qcar watch, too, gave up on the run and left with its interface gone, exit 1"
expect_exit "qcar run" "$orchestrator" 1 "$work/run.log" 15
grep -q '"complete": false' "$work/run/summary.json" || { echo "FAIL: qcar run wrote no summary.json"; exit 1; }
echo "ok: qcar run, too, failed its start, kept summary.json and left with its interface gone, exit 1"
