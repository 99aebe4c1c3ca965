#!/usr/bin/env bash
# DDS Security (Cyclone's authentication, access-control and cryptography
# plugins), with a PKI made by deploy/security/make-pki.sh:
#   1. a secured run gives the same result as an unsecured one;
#   2. an intruder without credentials, writing NaN force commands into the
#      run, changes nothing;
#   3. a process with valid credentials of another role (the actuator's)
#      cannot write force commands;
#   4. the traffic is encrypted: a loopback capture of the secured run holds
#      no state value and no scenario text; the unsecured run's capture
#      holds most state values.
# Needs openssl; the capture needs root and tcpdump (skipped without).
set -euo pipefail
bin=$1 source_dir=$2 work=$3
command -v openssl >/dev/null || { echo "skip: needs openssl"; exit 77; }
rm -rf "$work" && mkdir -p "$work"
paper="$source_dir/scenarios/paper.toml"
bash "$source_dir/deploy/security/make-pki.sh" "$work/pki" > /dev/null
capture=0
[ "$(id -u)" -eq 0 ] && command -v tcpdump >/dev/null && capture=1
# A domain of its own, and a capture of that domain's ports alone (7400 +
# 250 d onwards): another program's run on this host's loopback, in domain 0,
# is neither in the capture nor in the run (CI on 987e8a9 captured a
# concurrent unsecured paper run's plaintext in the secured capture).
export QCAR_DOMAIN=7
domain_ports="$((7400 + 250 * QCAR_DOMAIN))-$((7400 + 250 * QCAR_DOMAIN + 249))"
tcpdump_pid=
stop_capture() { [ -n "$tcpdump_pid" ] && { kill "$tcpdump_pid" 2>/dev/null || true; wait "$tcpdump_pid" 2>/dev/null || true; }; tcpdump_pid=; }
trap 'stop_capture; kill $(jobs -p) 2>/dev/null || true' EXIT
start_capture() {
  [ "$capture" -eq 1 ] || return 0
  timeout 120 tcpdump -i lo -n -U -w "$1" udp portrange "$domain_ports" > /dev/null 2>&1 & tcpdump_pid=$!
  sleep 1  # tcpdump needs a moment to attach
}

"$bin/qcar" simulate "$paper" --set run.duration=0.5 --out "$work/sim" > /dev/null

start_capture "$work/plain.pcap"
timeout 60 "$bin/qcar" run "$paper" --set run.duration=0.5 --out "$work/plain" > /dev/null
stop_capture

# 1 and 2: the secured run, with an intruder lacking credentials.
run="secure-$$"
timeout 60 "$bin/qcar_rogue" --run "$run" --mode nan --seconds 8 > "$work/rogue.log" 2>&1 & rogue=$!
# Beside it, another program's unsecured paper run in domain 0: its plaintext
# must stay out of this test's capture.
QCAR_DOMAIN=0 timeout 60 "$bin/qcar" run "$paper" --set run.pacing=realtime --set run.duration=4 \
  --out "$work/beside" > "$work/beside.log" 2>&1 & beside=$!
start_capture "$work/secure.pcap"
timeout 60 "$bin/qcar" run "$paper" --secure "$work/pki" --run "$run" --set run.duration=0.5 --out "$work/secure" \
  > "$work/secure.log" 2>&1 || { cat "$work/secure.log"; exit 1; }
stop_capture
wait "$beside" || { echo "the unsecured run beside it failed:"; cat "$work/beside.log"; exit 1; }
wait "$rogue"  # it gives up after its 8 s and reports what it sent
cmp "$work/secure/timeseries.csv" "$work/sim/timeseries.csv"
echo "1. the secured run equals the unsecured one byte for byte"
grep -q "sent 0 samples" "$work/rogue.log" || { echo "the intruder without credentials matched the run:"; cat "$work/rogue.log"; exit 1; }
echo "2. an intruder without credentials never matched the secured run (it sent nothing) and changed nothing"

# 3: valid credentials, wrong role.
set +e
"$bin/qcar_rogue" --run "$run" --secure "$work/pki" --identity actuator --seconds 2 > "$work/wrong_role.log" 2>&1
status=$?
set -e
[ "$status" -eq 3 ] && grep -q "dds_create_writer failed: Not Allowed By Security" "$work/wrong_role.log" ||
  { echo "the actuator's credentials could write force commands (exit $status):"; cat "$work/wrong_role.log"; exit 1; }
echo "3. the actuator's credentials cannot write force commands ($(cat "$work/wrong_role.log"))"

# 4: encryption.
if [ "$capture" -eq 1 ]; then
  /usr/bin/python3 - "$work" <<'PY'
import csv, struct, sys
work = sys.argv[1]
rows = list(csv.DictReader(open(f"{work}/sim/timeseries.csv")))
# Many state values, so that packets tcpdump misses under load cannot decide
# the check: each sensor sample carries body_disp as a little-endian double.
values = sorted({float(r["body_disp"]) for r in rows if abs(float(r["body_disp"])) > 1e-4})
states = [struct.pack("<d", v) for v in values]
plain, secure = open(f"{work}/plain.pcap", "rb").read(), open(f"{work}/secure.pcap", "rb").read()
if len(secure) < 10000:
    sys.exit(f"the secured run's capture is only {len(secure)} bytes: nothing was captured")
in_plain = sum(n in plain for n in states)
in_secure = sum(n in secure for n in states)
# (Topic names are no test: the intruder's own announcements are plaintext.)
if in_plain < len(states) // 2:
    sys.exit(f"the unsecured capture holds only {in_plain} of {len(states)} state values: the check could not fail")
if in_secure > 0 or b"model_delay" in secure:
    sys.exit(f"the secured capture holds plaintext: {in_secure} state values, scenario text {b'model_delay' in secure}")
print(f"4. traffic is encrypted: the unsecured capture ({len(plain)} bytes) holds {in_plain} of {len(states)} "
      f"state values; the secured one ({len(secure)} bytes) holds none, nor the scenario text")
PY
else
  echo "4. skipped: the capture needs root and tcpdump"
fi

# 5: a PKI whose permissions predate qcar_progress (the watchers' topic),
# the orchestrator's qcar_run_config reader (the name-clash check) and the
# participants' qcar_status readers (matching by identity): the run goes
# on without them, equal to the unsecured one, and says so.
cp -r "$work/pki" "$work/pki-old"
for role in orchestrator plant controller actuator link; do
  permissions="$work/pki-old/permissions_$role.xml"
  python3 - "$permissions" "$role" <<'PY'
import re, sys
path, role = sys.argv[1], sys.argv[2]
text = open(path).read()
text = text.replace("<topic>qcar_progress</topic>", "")
# Drop the subscribe grants this version added, keep the publish ones.
head, sub, tail = text.partition("<subscribe>")
sub_body, end, rest = tail.partition("</subscribe>")
sub_body = sub_body.replace("<topic>qcar_status</topic>", "") if role != "orchestrator" else \
    sub_body.replace("<topic>qcar_run_config</topic>", "")
open(path, "w").write(head + sub + sub_body + end + rest)
PY
  (cd "$work/pki-old" && openssl smime -sign -in "permissions_$role.xml" -text -out "permissions_$role.p7s" \
    -signer permissions_ca.pem -inkey permissions_ca.key)
done
grep -q qcar_progress "$work/pki-old/permissions_orchestrator.xml" && { echo "could not strip qcar_progress"; exit 1; }
timeout 60 "$bin/qcar" run "$paper" --secure "$work/pki-old" --set run.duration=0.5 --out "$work/secure-old" \
  > "$work/secure-old.log" 2>&1 || { echo "a secured run with an older PKI failed:"; cat "$work/secure-old.log"; exit 1; }
cmp "$work/secure-old/timeseries.csv" "$work/sim/timeseries.csv"
for warning in "cannot publish qcar_progress" "cannot read qcar_run_config"; do
  grep -q "$warning" "$work/secure-old.log" || { echo "no warning '$warning':"; cat "$work/secure-old.log"; exit 1; }
done
grep -q "cannot read qcar_status" "$work/secure-old/logs/qcar-plant.log" ||
  { echo "no warning about qcar_status:"; cat "$work/secure-old/logs/qcar-plant.log"; exit 1; }
echo "5. with permissions that predate qcar_progress, the clash check and identity matching, the run still equals"
echo "   the unsecured one, and warns"

# 6: with that PKI the participants match by count, and the orchestrator's
# reader of the plant's sensor topic (it watches every producer's writer)
# must not pass for the controller's: with no controller, the plant must
# not become READY. (It did, when records in batches went to the
# orchestrator: one matched reader was enough, the orchestrator's could be
# it, and the plant's first sample could then miss the controller.)
run="old-pki-$$"
timeout 30 "$bin/qcar-plant" --run "$run" --secure "$work/pki-old" --config-timeout 20 > "$work/alone-plant.log" 2>&1 &
plant=$!
timeout 30 "$bin/qcar-actuator" --run "$run" --secure "$work/pki-old" --config-timeout 20 > "$work/alone-actuator.log" 2>&1 &
actuator=$!
status=0
timeout 60 "$bin/qcar" run "$paper" --attach --run "$run" --secure "$work/pki-old" --discovery-timeout 4 \
  --out "$work/secure-old-alone" > "$work/secure-old-alone.log" 2>&1 || status=$?
wait "$plant" "$actuator" || true
[ "$status" -eq 1 ] || { echo "the run without a controller exited $status, not 1:"; cat "$work/secure-old-alone.log"; exit 1; }
grep -q "qcar-plant (joined, waiting for qcar-controller to read our qcar_sensor)" "$work/secure-old-alone.log" ||
  { echo "without a controller, the plant matched by count became READY:"; cat "$work/secure-old-alone.log"; exit 1; }
echo "6. matching by count (that PKI), the plant waits for the controller's reader, not the orchestrator's"

# 7: qcar watch --secure follows a secured run, in the terminal and in the
# live view (identity watcher); without --secure it sees no run, and says
# that a secured run needs it.
run="watched-$$"
timeout 60 "$bin/qcar" watch --secure "$work/pki" --run "$run" --timeout 30 > "$work/watch_secure.log" 2>&1 &
watcher=$!
timeout 60 "$bin/qcar" watch --run "$run" --timeout 8 > "$work/watch_plain.log" 2>&1 &
blind=$!
timeout 60 "$bin/qcar" run "$paper" --secure "$work/pki" --run "$run" --set run.pacing=realtime --set run.duration=4 \
  --serve 127.0.0.1:0 --linger 30 --out "$work/watched" > "$work/watched.log" 2> "$work/watched.err" &
runner=$!
url=
deadline=$((SECONDS + 30))
while [ "$SECONDS" -lt "$deadline" ]; do
  url=$(grep -o 'http://[^ ]*' "$work/watched.err" 2> /dev/null | head -1) && [ -n "$url" ] && break
  sleep 0.1
done
[ -n "$url" ] || { echo "qcar run --secure --serve printed no URL:"; cat "$work/watched.err"; exit 1; }
state=
deadline=$((SECONDS + 60))
while [ "$SECONDS" -lt "$deadline" ]; do
  state=$(curl -s "${url}api/state" || true)
  python3 -c "import json, sys; s = json.loads(sys.argv[1]); sys.exit(s['state'] != 'complete')" "$state" \
    2> /dev/null && break
  sleep 0.1
done
python3 - "$state" <<'PY' || { echo "the secured run's live view:"; cat "$work/watched/logs/qcar-watch.log"; exit 1; }
import json, sys
s = json.loads(sys.argv[1])
ok = s["state"] == "complete" and s["progress"]["rows"] == 4001 and len(s["participants"]) == 3 and s["buckets"] > 0
sys.exit(0 if ok else f"the live view of the secured run is not its complete state: {sys.argv[1][:400]}")
PY
kill -INT "$runner"
wait "$runner" || { echo "qcar run --secure --serve failed:"; cat "$work/watched.err"; exit 1; }
wait "$watcher" || { echo "qcar watch --secure did not follow the secured run to its end:"; cat "$work/watch_secure.log"; exit 1; }
grep -q "run complete: 4001 of 4001 rows" "$work/watch_secure.log" ||
  { echo "qcar watch --secure:"; cat "$work/watch_secure.log"; exit 1; }
status=0
wait "$blind" || status=$?
[ "$status" -eq 1 ] && grep -q "no run '$run' appeared in domain $QCAR_DOMAIN within 8 s (a secured run shows only to a watcher given the same --secure DIR" "$work/watch_plain.log" ||
  { echo "qcar watch without --secure (exit $status):"; cat "$work/watch_plain.log"; exit 1; }
echo "7. qcar watch --secure and qcar run --secure --serve follow the secured run to its end; without --secure it"
echo "   is not seen, and the watcher says a secured run needs --secure"
