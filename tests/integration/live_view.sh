#!/usr/bin/env bash
# The live view (qcar watch --serve) in a real browser and over curl:
#   - during a real-time run: the page (headless Chromium, --dump-dom) names
#     the run, shows the three participants and a growing number of plotted
#     points; the JSON endpoints carry their fields; a bad path is 404, a
#     bad parameter 400, a POST 405, a fifth event stream 503; a port in use
#     is exit 2, naming it;
#   - a run stopped by SIGINT shows as failed, and so exits its watcher;
#   - after a complete run: the page shows the final state and the metrics,
#     and the watcher exits 0 on SIGINT (qcar run --serve: after --linger);
#   - a killed participant shows as lost, with qcar run's message; exit 1;
#   - without --run: /api/runs and the page list the domain's runs, present
#     and gone, each a link; a picked run shows as with --run; no run, a
#     bad name 400; a ninth run followed at once 503; SIGINT exits 0.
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
  local started=$EPOCHREALTIME
  timeout 60 chromium --headless --no-sandbox --disable-gpu --disable-background-networking \
    --disable-component-update --disable-sync --no-first-run --no-default-browser-check --disable-default-apps \
    --disable-extensions --metrics-recording-only \
    --host-resolver-rules="MAP * ~NOTFOUND, EXCLUDE localhost, EXCLUDE 127.0.0.1" \
    --user-data-dir="$work/chromium-profile" "$@" 2>> "$work/chromium.log"
  local rc=$?
  echo "chromium ${*: -1}: $(python3 -c "print(f'{$EPOCHREALTIME - $started:.1f}')") s, exit $rc" >> "$work/timings.log"
  return $rc
}
json() { python3 -c "import json, sys; s = json.load(sys.stdin); print($1)" 2> /dev/null || echo "(not JSON)"; }
# expect JSON EXPR WHAT [EXPR WHAT ...]: each EXPR of the document s holds,
# or a failure names WHAT and shows the document.
expect() {
  local out
  out=$(python3 - "$@" << 'PY'
import json, sys
text, checks = sys.argv[1], sys.argv[2:]
try:
    s = json.loads(text)
except ValueError:
    sys.exit(print("not JSON: " + text[:300]))
for expr, what in zip(checks[::2], checks[1::2]):
    try:
        ok = eval(expr)
    except Exception as e:
        ok = False
    if not ok:
        print("expected " + what + "; got: " + text[:300])
PY
  )
  [ -z "$out" ] || fail "$out"
}
get() { curl -s "$@" || true; }  # a server gone is a failed check below, not the end of the script
# state_within SECONDS URL EXPR VALUE: polls URL (a JSON endpoint) until
# EXPR is VALUE, for at most SECONDS; prints EXPR's last value.
state_within() {
  local deadline=$((SECONDS + $1)) value
  while :; do
    value=$(get "$2" | json "$3")
    [ "$value" = "$4" ] || [ "$SECONDS" -ge "$deadline" ] && break
    sleep 0.1
  done
  echo "$value"
}
# url_of LOG: the URL the watcher printed, "... is at URL" or "... are listed at URL" (within 10 s)
url_of() {
  for _ in $(seq 100); do
    grep -q ' at http' "$1" 2> /dev/null && { grep -o 'http://[^ ]*' "$1" | head -1; return; }
    sleep 0.1
  done
  cat "$1"
  echo "FAIL: the watcher printed no URL" >&2
  exit 1
}
mark() { echo "at ${SECONDS} s: $*" >> "$work/timings.log"; }
points() { grep -o 'id="points">[0-9]*' "$1" | grep -o '[0-9]*$' || echo 0; }

mark "During a real-time run"
# ---- During a real-time run --------------------------------------------------
# The run lasts until the checks are done (at most 150 s), then it is stopped:
# on a loaded machine one Chromium takes 10-40 s, so a run of fixed length
# could end before the page is loaded. A new profile costs most: it is made now.
browser --dump-dom about:blank > /dev/null || fail "chromium failed (warm-up)"
run=live-$$
"$bin/qcar" watch --run "$run" --serve 127.0.0.1:0 --timeout 60 > "$work/watch.log" 2>&1 &
watcher=$!
pids+=("$watcher")
url=$(url_of "$work/watch.log")
echo "live view at $url"
expect "$(get "${url}api/state")" "s['state'] == 'waiting' and 'a secured run shows only to a watcher given the same --secure DIR' in s['message']" \
  "the page before the run waiting, and saying that a secured run needs --secure"
"$bin/qcar" run "$src/scenarios/paper.toml" --run "$run" --set run.pacing=realtime --set run.duration=150 \
  --out "$work/run" > "$work/run.log" 2>&1 &
runner=$!
pids+=("$runner")
state_within 30 "${url}api/state" 's["state"]' running > /dev/null

mark "running"
state=$(get "${url}api/state")
# One Python for all the checks of a document: on a loaded machine each
# start of python3 takes a second or more.
expect "$state" \
  "s['run'] == '$run'" "/api/state names the run" \
  "s['state'] == 'running'" "the run is running" \
  "sorted(p['role'] for p in s['participants']) == ['actuator', 'controller', 'plant']" "three participants" \
  "all(p['pid'] > 0 and p['host'] for p in s['participants'])" "every participant has a host and a pid" \
  "s['modelled_delay_s'] == 0.035" "the modelled D" \
  "s['progress']['total_rows'] == 150001" "the total rows" \
  "all(k in s for k in ['headline', 'version', 'bucket_s', 'buckets', 'latency_edges_us', 'links', 'message'])" \
  "/api/state has every field"
expect "$(get "${url}api/buckets?since=0")" \
  "s['columns'][1] == 't_s'" "/api/buckets's columns" \
  "len(s['rows']) > 0 and all(len(r) == 12 for r in s['rows'])" "/api/buckets's rows" \
  "all(r[2] <= r[3] and r[6] <= r[7] for r in s['rows'])" "no bucket's least value above its greatest"

mark "api checked"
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
mark "pages done"
for i in 1 2 3 4; do
  curl -s -N -m 4 "${url}api/events" > "$work/events$i.txt" &
done
sleep 1
[ "$(get -o "$work/503.json" -w '%{http_code}' -m 3 "${url}api/events")" = 503 ] || fail "a fifth event stream is not 503"
grep -q 'too many live clients' "$work/503.json" || fail "the 503 does not say why: $(cat "$work/503.json")"
wait_streams() { for j in $(jobs -p); do [ "$j" = "$watcher" ] || [ "$j" = "$runner" ] || wait "$j" || true; done; }
wait_streams
grep -q '^data: {"version":' "$work/events1.txt" || fail "an event stream sent no version: $(head -c 200 "$work/events1.txt")"

mark "streams done"
port=${url##*:}
port=${port%/}
set +e
timeout 20 "$bin/qcar" watch --run "$run" --serve "127.0.0.1:$port" --linger 0 > "$work/in_use.log" 2>&1
rc=$?
set -e
[ "$rc" = 2 ] || fail "a port in use exited $rc, not 2"
grep -q "127.0.0.1:$port: cannot listen: Address already in use" "$work/in_use.log" ||
  fail "a port in use is not named: $(cat "$work/in_use.log")"

mark "port in use done"
browser --virtual-time-budget=1500 --window-size=1400,1000 --screenshot="$work/live_view.png" "${url}?poll" \
  > /dev/null || fail "chromium failed (screenshot)"
[ -s "$work/live_view.png" ] || fail "no screenshot"

[ "$(get "${url}api/state" | json 's["state"]')" = running ] ||
  fail "the run ended before the checks during it were done: the machine is too slow for them"
mark "screenshot done"
kill -INT "$runner"
rc=0
wait "$runner" || rc=$?
[ "$rc" = 130 ] || fail "the run stopped by SIGINT exited $rc, not 130: $(tail -5 "$work/run.log")"
state_within 10 "${url}api/state" 's["state"]' failed > /dev/null
mark "run stopped"
expect "$(get "${url}api/state")" \
  "s['state'] == 'failed'" "the stopped run failed" \
  "s['progress']['rows'] < 150001" "the stopped run without every row"
kill -INT "$watcher"
rc=0
wait "$watcher" || rc=$?
[ "$rc" = 1 ] || fail "the watcher of a stopped run exited $rc on SIGINT, not 1"
python3 -c "import json, sys; t = json.load(open('$work/run/summary.json'))['transport']['live_samples']; \
sys.exit(0 if t['sent'] > 0 else 1)" || fail "summary.json counts no live samples"

mark "After a complete run (lockstep, 60 s simulated)"
# ---- After a complete run (lockstep, 60 s simulated) ------------------------
run=live-end-$$
"$bin/qcar" watch --run "$run" --serve 127.0.0.1:0 --timeout 60 > "$work/watch_end.log" 2>&1 &
watcher=$!
pids+=("$watcher")
url=$(url_of "$work/watch_end.log")
"$bin/qcar" run "$src/scenarios/paper.toml" --run "$run" --set run.duration=60 --out "$work/run_end" \
  > "$work/run_end.log" 2>&1 || fail "the run failed: $(tail -5 "$work/run_end.log")"
state_within 10 "${url}api/state" 's["state"]' complete > /dev/null
expect "$(get "${url}api/state")" \
  "s['state'] == 'complete'" "the final state complete" \
  "s['progress']['rows'] == 60001" "every row in the final state" \
  "s['buckets'] >= 1000" "at least 1000 buckets in the final state"
browser --virtual-time-budget=1500 --dump-dom "${url}?poll" > "$work/page_end.html" || fail "chromium failed (end)"
grep -q 'class="state-complete">complete<' "$work/page_end.html" || fail "the page after the run is not complete"
grep -q 'rms body acc' "$work/page_end.html" || fail "the page after the run shows no metrics"
kill -INT "$watcher"
rc=0
wait "$watcher" || rc=$?
[ "$rc" = 0 ] || fail "the watcher of a complete run exited $rc on SIGINT, not 0"

mark "A participant killed: lost, with qcar run's message"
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
state_within 30 "${url}api/state" 's["state"]' running > /dev/null
controller=$(get "${url}api/state" | json '[p["pid"] for p in s["participants"] if p["role"] == "controller" and s["state"] == "running"][0]')
if [[ "$controller" =~ ^[0-9]+$ ]]; then
  kill -9 "$controller"
else
  fail "no running controller to kill"
  kill "$runner"
fi
rc=0
wait "$runner" || rc=$?
[ "$rc" = 1 ] || fail "qcar run exited $rc after its controller was killed"
controller_of='[p for p in s["participants"] if p["role"] == "controller"][0]'
state_within 10 "${url}api/state" "${controller_of}['state']" lost > /dev/null
error="json.load(open('$work/run_lost/summary.json'))['error']"
expect "$(get "${url}api/state")" \
  "${controller_of}['state'] == 'lost'" "the killed controller lost" \
  "s['state'] == 'failed'" "the run failed" \
  "s['message'] == $error" "the page's message to be qcar run's" \
  "${controller_of}['message'] == $error" "the lost controller's message to be qcar run's"
browser --virtual-time-budget=1500 --dump-dom "${url}?poll" > "$work/page_lost.html" || fail "chromium failed (lost)"
grep -q 'class="state-lost">lost<' "$work/page_lost.html" || fail "the page does not show the participant lost"
kill -INT "$watcher"
rc=0
wait "$watcher" || rc=$?
[ "$rc" = 1 ] || fail "the watcher of a failed run exited $rc on SIGINT, not 1"

mark "qcar run --serve: the same beside the run"
# ---- qcar run --serve: the same beside the run -------------------------------
"$bin/qcar" run "$src/scenarios/paper.toml" --set run.pacing=realtime --set run.duration=3 --serve 127.0.0.1:0 \
  --linger 4 --out "$work/run_served" > "$work/run_served.log" 2> "$work/run_served.err" &
runner=$!
pids+=("$runner")
url=$(url_of "$work/run_served.err")
[ "$(state_within 20 "${url}api/state" 's["state"]' complete)" = complete ] || fail "qcar run --serve: the page does not show the end"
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

mark "Without --run: the domain's runs, to pick one"
# ---- Without --run: the domain's runs, to pick one ---------------------------
# A domain of its own: the list is of this test's runs alone.
export QCAR_DOMAIN=11
"$bin/qcar" watch --serve 127.0.0.1:0 > "$work/watch_list.log" 2>&1 &
watcher=$!
pids+=("$watcher")
url=$(url_of "$work/watch_list.log")
grep -q "the runs of domain 11 are listed at $url" "$work/watch_list.log" ||
  fail "the watcher without --run does not say where it lists the runs: $(cat "$work/watch_list.log")"
long=list-long-$$ short=list-short-$$
"$bin/qcar" run "$src/scenarios/paper.toml" --run "$long" --set run.pacing=realtime --set run.duration=120 \
  --out "$work/run_long" > "$work/run_long.log" 2>&1 &
runner=$!
pids+=("$runner")
"$bin/qcar" run "$src/scenarios/paper.toml" --run "$short" --set run.pacing=realtime --set run.duration=3 \
  --out "$work/run_short" > "$work/run_short.log" 2>&1 || fail "the short run failed: $(tail -5 "$work/run_short.log")"
listed="sorted((r['name'], r['present']) for r in s['runs'])"
both="[('$long', True), ('$short', False)]"
[ "$(state_within 30 "${url}api/runs" "$listed" "$both")" = "$both" ] ||
  fail "/api/runs does not list the long run present and the short one gone: $(get "${url}api/runs")"
expect "$(get "${url}api/runs")" "s['lists_runs'] is True" "/api/runs to say that it lists runs"
browser --virtual-time-budget=2500 --dump-dom "${url}?poll" > "$work/page_list.html" || fail "chromium failed (list)"
for r in "$long" "$short"; do
  grep -q "<a href=\"?run=$r&amp;poll=\">$r</a>" "$work/page_list.html" || fail "the page does not list run $r as a link"
done
[ "$(state_within 20 "${url}api/state?run=$long" 's["state"]' running)" = running ] ||
  fail "the picked run is not shown running: $(get "${url}api/state?run=$long")"
browser --virtual-time-budget=2500 --dump-dom "${url}?run=$long&poll" > "$work/page_picked.html" ||
  fail "chromium failed (picked)"
grep -q "id=\"run\">$long<" "$work/page_picked.html" || fail "the picked run's page does not name it"
grep -q 'class="state-running">running<' "$work/page_picked.html" || fail "the picked run's page does not show it running"
[ "$(grep -o 'class="participant"' "$work/page_picked.html" | wc -l)" = 3 ] ||
  fail "the picked run's page does not show 3 participants"
[ "$(get -o "$work/which.json" -w '%{http_code}' "${url}api/state")" = 400 ] || fail "/api/state without a run is not 400"
grep -q '?run=NAME' "$work/which.json" || fail "the 400 does not say how to name the run: $(cat "$work/which.json")"
[ "$(get -o "$work/bad_run.json" -w '%{http_code}' "${url}api/state?run=a*b")" = 400 ] || fail "a bad run name is not 400"
grep -q "run 'a\*b': contains '\*'" "$work/bad_run.json" || fail "the 400 does not name the bad run: $(cat "$work/bad_run.json")"
# At most 8 runs followed at once: the long, the short, 6 more; the next is 503.
# Followed since it appeared, the short run keeps its last state.
expect "$(get "${url}api/runs")" "[r['state'] for r in s['runs'] if r['name'] == '$short'] == ['complete']" \
  "the short run, gone, listed complete"
expect "$(get "${url}api/state?run=$short")" "s['state'] == 'complete' and s['progress']['rows'] == 3001" \
  "the short run, picked after its end, complete"
# Only announced runs take a slot (made-up names get 404): seven strangers'
# run configurations announce seven more runs.
rogues=()
for i in 1 2 3 4 5 6 7; do
  "$bin/qcar_rogue" --run "nobody-$i-$$" --mode badconfig --seconds 60 > "$work/rogue-$i.log" 2>&1 &
  rogues+=($!) pids+=($!)
done
for _ in $(seq 300); do
  get "${url}api/runs" | grep -q "nobody-7-$$" && break
  sleep 0.1
done
# Present runs are followed while there is room: the long, the short and six
# of the seven; asking for each, exactly one, the ninth, gets 503.
refused=0
for i in 1 2 3 4 5 6 7; do
  c=$(get -o "$work/run-$i.json" -w '%{http_code}' "${url}api/state?run=nobody-$i-$$")
  [ "$c" = 503 ] && { refused=$((refused + 1)); cp "$work/run-$i.json" "$work/too_many_runs.json"; }
done
[ "$refused" = 1 ] || fail "$refused of 9 announced runs refused with 503, not 1"
touch "$work/too_many_runs.json"
kill "${rogues[@]}" 2> /dev/null || true
grep -q 'following 8 runs already' "$work/too_many_runs.json" ||
  fail "the 503 does not say why: $(cat "$work/too_many_runs.json")"
kill -INT "$runner"
wait "$runner" || true
kill -INT "$watcher"
rc=0
wait "$watcher" || rc=$?
[ "$rc" = 0 ] || fail "the watcher without --run exited $rc on SIGINT, not 0"
unset QCAR_DOMAIN

mark end
[ "$status" = 0 ] && echo "PASS: the live view, in Chromium and over curl"
exit "$status"
