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
# The multi-host configuration on v0; the peer exists nowhere.
ip netns exec "$ns" env QCAR_DDS_INTERFACE=v0 QCAR_PEER_1=10.231.9.2 QCAR_PEER_2=10.231.9.2 \
  QCAR_PEER_3=10.231.9.2 QCAR_PEER_4=10.231.9.2 \
  "$bin/qcar-plant" --run "vanish-$$" --dds-config "$source_dir/deploy/cyclonedds-multihost.xml" \
  --config-timeout 60 > "$work/plant.log" 2>&1 &
plant=$!
# qcar watch, too: it gives up on the run after 2 s, then leaves DDS.
ip netns exec "$ns" env QCAR_DDS_INTERFACE=v0 QCAR_PEER_1=10.231.9.2 QCAR_PEER_2=10.231.9.2 \
  QCAR_PEER_3=10.231.9.2 QCAR_PEER_4=10.231.9.2 \
  "$bin/qcar" watch --run "vanish-$$" --dds-config "$source_dir/deploy/cyclonedds-multihost.xml" --timeout 2 \
  > "$work/watch.log" 2>&1 &
watcher=$!
# And an attached qcar run whose participants never come: it fails after 2 s, then leaves DDS.
ip netns exec "$ns" env QCAR_DDS_INTERFACE=v0 QCAR_PEER_1=10.231.9.2 QCAR_PEER_2=10.231.9.2 \
  QCAR_PEER_3=10.231.9.2 QCAR_PEER_4=10.231.9.2 \
  "$bin/qcar" run "$source_dir/scenarios/paper.toml" --attach --run "vanish-orchestrator-$$" \
  --dds-config "$source_dir/deploy/cyclonedds-multihost.xml" --discovery-timeout 2 --out "$work/run" \
  > "$work/run.log" 2>&1 &
orchestrator=$!
sleep 1  # joined the domain; there is no event to wait on from outside
ip -n "$ns" link del v0
start=$(date +%s%N)
kill -TERM "$plant"
status=0
for _ in $(seq 100); do kill -0 "$plant" 2>/dev/null || break; sleep 0.1; done
if kill -0 "$plant" 2>/dev/null; then
  echo "FAIL: qcar-plant still running 10 s after SIGTERM"; grep -v "ddsi_udp_conn_write" "$work/plant.log"; exit 1
fi
wait "$plant" || status=$?
ms=$(( ($(date +%s%N) - start) / 1000000 ))
grep -v "ddsi_udp_conn_write" "$work/plant.log"
[ "$status" -eq 143 ] || { echo "FAIL: exit $status, expected 143"; exit 1; }
grep -q "leaving DDS did not finish within 5 s" "$work/plant.log" ||
  { echo "FAIL: no teardown message (did the teardown not block? then this test shows nothing)"; exit 1; }
echo "ok: with its interface gone, qcar-plant left $ms ms after SIGTERM, exit 143"

status=0
for _ in $(seq 150); do kill -0 "$watcher" 2>/dev/null || break; sleep 0.1; done
kill -0 "$watcher" 2>/dev/null && { echo "FAIL: qcar watch still running 15 s after it started"; exit 1; }
wait "$watcher" || status=$?
grep -v "ddsi_udp_conn_write" "$work/watch.log"
[ "$status" -eq 1 ] && grep -q "leaving DDS did not finish within 5 s" "$work/watch.log" ||
  { echo "FAIL: qcar watch exited $status without the teardown message"; exit 1; }
echo "ok: qcar watch, too, gave up on the run and left with its interface gone, exit 1"

status=0
for _ in $(seq 150); do kill -0 "$orchestrator" 2>/dev/null || break; sleep 0.1; done
kill -0 "$orchestrator" 2>/dev/null && { echo "FAIL: qcar run still running 15 s after it started"; exit 1; }
wait "$orchestrator" || status=$?
grep -v "ddsi_udp_conn_write" "$work/run.log"
[ "$status" -eq 1 ] && grep -q "leaving DDS did not finish within 5 s" "$work/run.log" ||
  { echo "FAIL: qcar run exited $status without the teardown message"; exit 1; }
grep -q '"complete": false' "$work/run/summary.json" || { echo "FAIL: qcar run wrote no summary.json"; exit 1; }
echo "ok: qcar run, too, failed its start, kept summary.json and left with its interface gone, exit 1"
