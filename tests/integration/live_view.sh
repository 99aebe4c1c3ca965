#!/usr/bin/env bash
# The live view (qcar watch --serve) in a real browser and over curl:
#   - during a real-time run: the page (headless Chromium, --dump-dom) names
#     the run, shows the three participants and a growing number of plotted
#     points; the JSON endpoints carry their fields; a bad path is 404, a
#     bad parameter 400, a POST 405, a fifth event stream 503; a port in use
#     is exit 2, naming it;
#   - after the run: the page shows the final state and the metrics, and the
#     watcher exits 0 on SIGINT (qcar run --serve: after --linger);
#   - a killed participant shows as lost, with qcar run's message; exit 1.
# A screenshot of the page is kept as WORK_DIR/live_view.png.
#   live_view.sh BIN_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
bin=$1 src=$2 work=$3
command -v chromium > /dev/null || { echo "SKIP: chromium is not installed (bash deploy/install-deps.sh test)"; exit 77; }
command -v curl > /dev/null || { echo "SKIP: curl is not installed (bash deploy/install-deps.sh test)"; exit 77; }
rm -rf "$work"
mkdir -p "$work"
status=0
fail() { echo "FAIL: $*"; status=1; }
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2> /dev/null || true; done; }
trap cleanup EXIT
# Every flag of ../shared/notes/headless-chromium.md: nothing leaves loopback.
browser() {
  timeout 60 chromium --headless --no-sandbox --disable-gpu --disable-background-networking \
    --disable-component-update --disable-sync --no-first-run --no-default-browser-check --disable-default-apps \
    --disable-extensions --metrics-recording-only \
    --host-resolver-rules="MAP * ~NOTFOUND, EXCLUDE localhost, EXCLUDE 127.0.0.1" \
    --user-data-dir="$work/chromium-profile" "$@" 2>> "$work/chromium.log"
}
json() { python3 -c "import json, sys; s = json.load(sys.stdin); print($1)" 2> /dev/null || echo "(not JSON)"; }
get() { curl -s "$@" || true; }  # a server gone is a failed check below, not the end of the script
# url_of LOG: the URL the watcher printed (within 10 s)
url_of() {
  for _ in $(seq 100); do
    grep -q 'is at http' "$1" 2> /dev/null && { grep -o 'http://[^ ]*' "$1" | head -1; return; }
    sleep 0.1
  done
  cat "$1"
  echo "FAIL: the watcher printed no URL" >&2
  exit 1
}
points() { grep -o 'id="points">[0-9]*' "$1" | grep -o '[0-9]*$' || echo 0; }

# ---- During a real-time run, and after it -----------------------------------
run=live-$$
"$bin/qcar" watch --run "$run" --serve 127.0.0.1:0 --timeout 60 > "$work/watch.log" 2>&1 &
watcher=$!
pids+=("$watcher")
url=$(url_of "$work/watch.log")
echo "live view at $url"
"$bin/qcar" run "$src/scenarios/paper.toml" --run "$run" --set run.pacing=realtime --set run.duration=45 \
  --out "$work/run" > "$work/run.log" 2>&1 &
runner=$!
pids+=("$runner")
for _ in $(seq 200); do
  [ "$(get "${url}api/state" | json 's["state"]' 2> /dev/null)" = running ] && break
  sleep 0.1
done

state=$(get "${url}api/state")
[ "$(json 's["run"]' <<< "$state")" = "$run" ] || fail "/api/state names another run: $state"
[ "$(json 's["state"]' <<< "$state")" = running ] || fail "the run is not running: $state"
[ "$(json 'len(s["participants"])' <<< "$state")" = 3 ] || fail "not three participants: $state"
[ "$(json 'sorted(p["role"] for p in s["participants"])' <<< "$state")" = "['actuator', 'controller', 'plant']" ] ||
  fail "participants: $state"
[ "$(json 'all(p["pid"] > 0 and p["host"] for p in s["participants"])' <<< "$state")" = True ] ||
  fail "a participant without host or pid: $state"
[ "$(json 's["modelled_delay_s"]' <<< "$state")" = 0.035 ] || fail "modelled D: $state"
[ "$(json 's["progress"]["total_rows"]' <<< "$state")" = 45001 ] || fail "total rows: $state"
for key in headline version bucket_s buckets latency_edges_us links message; do
  [ "$(json "'$key' in s" <<< "$state")" = True ] || fail "/api/state has no $key"
done
buckets=$(get "${url}api/buckets?since=0")
[ "$(json 's["columns"][1]' <<< "$buckets")" = t_s ] || fail "/api/buckets columns: ${buckets:0:300}"
[ "$(json 'len(s["rows"]) > 0 and all(len(r) == 12 for r in s["rows"])' <<< "$buckets")" = True ] ||
  fail "/api/buckets rows: ${buckets:0:300}"
[ "$(json 'all(r[2] <= r[3] and r[6] <= r[7] for r in s["rows"])' <<< "$buckets")" = True ] ||
  fail "a bucket's least value above its greatest"

# First the page in Chromium, twice during the run (on a loaded machine it
# starts slowly): the points grow.
browser --virtual-time-budget=1500 --dump-dom "${url}?poll" > "$work/page1.html" || fail "chromium failed (page 1)"
browser --virtual-time-budget=1500 --dump-dom "${url}?poll" > "$work/page2.html" || fail "chromium failed (page 2)"
grep -q "id=\"run\">$run<" "$work/page1.html" || fail "the page does not name the run"
[ "$(grep -o 'class="participant"' "$work/page1.html" | wc -l)" = 3 ] || fail "the page does not show 3 participants"
grep -q 'class="state-running">running<' "$work/page1.html" || fail "the page does not show the run running"
[ "$(grep -o '<canvas' "$work/page2.html" | wc -l)" -ge 4 ] || fail "the page drew fewer than 4 charts"
p1=$(points "$work/page1.html") p2=$(points "$work/page2.html")
[ "$p1" -gt 0 ] && [ "$p2" -gt "$p1" ] || fail "the plotted points did not grow: $p1 then $p2"
echo "plotted points: $p1, then $p2"
[ "$(get -o "$work/404.json" -w '%{http_code}' "${url}no/such/page")" = 404 ] || fail "a bad path is not 404"
grep -q 'no such page: /no/such/page' "$work/404.json" || fail "the 404 does not name the path: $(cat "$work/404.json")"
[ "$(get -o /dev/null -w '%{http_code}' "${url}api/buckets?since=soon")" = 400 ] || fail "a bad since is not 400"
[ "$(get -o /dev/null -w '%{http_code}' -X POST -d x "${url}api/state")" = 405 ] || fail "a POST is not 405"
for i in 1 2 3 4; do
  curl -s -N -m 4 "${url}api/events" > "$work/events$i.txt" &
done
sleep 1
[ "$(get -o "$work/503.json" -w '%{http_code}' -m 3 "${url}api/events")" = 503 ] || fail "a fifth event stream is not 503"
grep -q 'too many live clients' "$work/503.json" || fail "the 503 does not say why: $(cat "$work/503.json")"
wait_streams() { for j in $(jobs -p); do [ "$j" = "$watcher" ] || [ "$j" = "$runner" ] || wait "$j" || true; done; }
wait_streams
grep -q '^data: {"version":' "$work/events1.txt" || fail "an event stream sent no version: $(head -c 200 "$work/events1.txt")"

port=${url##*:}
port=${port%/}
set +e
timeout 20 "$bin/qcar" watch --run "$run" --serve "127.0.0.1:$port" --linger 0 > "$work/in_use.log" 2>&1
rc=$?
set -e
[ "$rc" = 2 ] || fail "a port in use exited $rc, not 2"
grep -q "127.0.0.1:$port: cannot listen: Address already in use" "$work/in_use.log" ||
  fail "a port in use is not named: $(cat "$work/in_use.log")"

browser --virtual-time-budget=1500 --window-size=1400,1000 --screenshot="$work/live_view.png" "${url}?poll" \
  > /dev/null || fail "chromium failed (screenshot)"
[ -s "$work/live_view.png" ] || fail "no screenshot"

wait "$runner" || fail "the run failed: $(tail -5 "$work/run.log")"
final=$(get "${url}api/state")
[ "$(json 's["state"]' <<< "$final")" = complete ] || fail "the final state is not complete: $final"
[ "$(json 's["progress"]["rows"]' <<< "$final")" = 45001 ] || fail "the final state misses rows: $final"
[ "$(json 's["buckets"]' <<< "$final")" -ge 1000 ] || fail "the final state misses buckets: $final"
browser --virtual-time-budget=1500 --dump-dom "${url}?poll" > "$work/page_end.html" || fail "chromium failed (end)"
grep -q 'class="state-complete">complete<' "$work/page_end.html" || fail "the page after the run is not complete"
grep -q 'rms body acc' "$work/page_end.html" || fail "the page after the run shows no metrics"
kill -INT "$watcher"
rc=0
wait "$watcher" || rc=$?
[ "$rc" = 0 ] || fail "the watcher of a complete run exited $rc on SIGINT, not 0"
python3 -c "import json, sys; t = json.load(open('$work/run/summary.json'))['transport']['live_samples']; \
sys.exit(0 if t['sent'] > 0 else 1)" || fail "summary.json counts no live samples"

# ---- A participant killed: lost, with qcar run's message ---------------------
run=live-lost-$$
"$bin/qcar" watch --run "$run" --serve 127.0.0.1:0 --linger 20 --timeout 60 > "$work/watch_lost.log" 2>&1 &
watcher=$!
pids+=("$watcher")
url=$(url_of "$work/watch_lost.log")
"$bin/qcar" run "$src/scenarios/paper.toml" --run "$run" --set run.pacing=realtime --set run.duration=25 \
  --out "$work/run_lost" > "$work/run_lost.log" 2>&1 &
runner=$!
pids+=("$runner")
controller=
for _ in $(seq 200); do
  controller=$(get "${url}api/state" | json '[p["pid"] for p in s["participants"] if p["role"] == "controller" and s["state"] == "running"][0]')
  [[ "$controller" =~ ^[0-9]+$ ]] && break
  sleep 0.1
done
if [[ "$controller" =~ ^[0-9]+$ ]]; then
  kill -9 "$controller"
else
  fail "no running controller to kill"
  kill "$runner"
fi
rc=0
wait "$runner" || rc=$?
[ "$rc" = 1 ] || fail "qcar run exited $rc after its controller was killed"
for _ in $(seq 50); do
  [ "$(get "${url}api/state" | json '[p["state"] for p in s["participants"] if p["role"] == "controller"][0]')" = lost ] && break
  sleep 0.1
done
lost=$(get "${url}api/state")
error=$(python3 -c "import json; print(json.load(open('$work/run_lost/summary.json'))['error'])")
[ "$(json '[p["state"] for p in s["participants"] if p["role"] == "controller"][0]' <<< "$lost")" = lost ] ||
  fail "the killed controller is not lost: $lost"
[ "$(json 's["state"]' <<< "$lost")" = failed ] || fail "the run is not failed: $lost"
[ "$(json 's["message"]' <<< "$lost")" = "$error" ] || fail "the page's message is not qcar run's ($error): $lost"
[ "$(json '[p["message"] for p in s["participants"] if p["role"] == "controller"][0]' <<< "$lost")" = "$error" ] ||
  fail "the lost controller's message is not qcar run's: $lost"
browser --virtual-time-budget=1500 --dump-dom "${url}?poll" > "$work/page_lost.html" || fail "chromium failed (lost)"
grep -q 'class="state-lost">lost<' "$work/page_lost.html" || fail "the page does not show the participant lost"
kill -INT "$watcher"
rc=0
wait "$watcher" || rc=$?
[ "$rc" = 1 ] || fail "the watcher of a failed run exited $rc on SIGINT, not 1"

# ---- qcar run --serve: the same beside the run -------------------------------
"$bin/qcar" run "$src/scenarios/paper.toml" --set run.pacing=realtime --set run.duration=3 --serve 127.0.0.1:0 \
  --linger 4 --out "$work/run_served" > "$work/run_served.log" 2> "$work/run_served.err" &
runner=$!
pids+=("$runner")
url=$(url_of "$work/run_served.err")
for _ in $(seq 100); do
  [ "$(get "${url}api/state" | json 's["state"]')" = complete ] && break
  sleep 0.1
done
[ "$(get "${url}api/state" | json 's["state"]')" = complete ] || fail "qcar run --serve: the page does not show the end"
grep -q "serving the run's last state at $url for 4 s" "$work/run_served.err" ||
  fail "qcar run --serve does not say how long it serves: $(cat "$work/run_served.err")"
rc=0
wait "$runner" || rc=$?
[ "$rc" = 0 ] || fail "qcar run --serve of a complete run exited $rc"
port=${url##*:}
port=${port%/}
"$bin/qcar" watch --run nobody-$$ --serve "127.0.0.1:$port" --timeout 30 > /dev/null 2>&1 &
holder=$!
pids+=("$holder")
sleep 1
rc=0
timeout 30 "$bin/qcar" run "$src/scenarios/paper.toml" --set run.duration=0.1 --serve "127.0.0.1:$port" \
  --out "$work/run_in_use" > "$work/run_in_use.log" 2>&1 || rc=$?
[ "$rc" = 2 ] || fail "qcar run --serve on a port in use exited $rc, not 2"
grep -q "127.0.0.1:$port: cannot listen: Address already in use" "$work/run_in_use.log" ||
  fail "qcar run --serve on a port in use does not name it: $(cat "$work/run_in_use.log")"
kill "$holder" 2> /dev/null || true

[ "$status" = 0 ] && echo "PASS: the live view, in Chromium and over curl"
exit "$status"
