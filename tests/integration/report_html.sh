#!/usr/bin/env bash
# qcar report --html: a run's and a sweep's static pages open from the file
# system in headless Chromium (without --allow-file-access-from-files) and
# draw; the page's size does not grow with the run (at most 2000 plotted
# buckets); a sweep's page links a drawn page per run. Keeps a screenshot,
# WORK_DIR/report.png.
#   report_html.sh BIN_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
bin=$1 src=$2 work=$3
command -v chromium > /dev/null || { echo "SKIP: chromium is not installed (bash deploy/install-deps.sh test)"; exit 77; }
rm -rf "$work"
mkdir -p "$work"
status=0
fail() { echo "FAIL: $*"; status=1; }
browser() {  # every flag of ../shared/notes/headless-chromium.md
  timeout 60 chromium --headless --no-sandbox --disable-gpu --disable-background-networking \
    --disable-component-update --disable-sync --no-first-run --no-default-browser-check --disable-default-apps \
    --disable-extensions --metrics-recording-only \
    --host-resolver-rules="MAP * ~NOTFOUND, EXCLUDE localhost, EXCLUDE 127.0.0.1" \
    --user-data-dir="$work/chromium-profile" --virtual-time-budget=1000 "$@" 2>> "$work/chromium.log"
}
points() { grep -o 'id="points">[0-9]*' "$1" | grep -o '[0-9]*$' || echo 0; }

for duration in 3 100; do
  "$bin/qcar" simulate "$src/scenarios/paper.toml" --set run.duration=$duration --out "$work/run$duration" > /dev/null
  "$bin/qcar" report --html "$work/run$duration" > "$work/report$duration.log" || fail "qcar report --html failed"
  for f in report.html dygraph.min.js dygraph.min.css; do
    [ -s "$work/run$duration/$f" ] || fail "run of $duration s: no $f"
  done
  browser --dump-dom "file://$work/run$duration/report.html" > "$work/page$duration.html" || fail "chromium failed"
  [ "$(grep -o '<canvas' "$work/page$duration.html" | wc -l)" -ge 6 ] || fail "run of $duration s: fewer than 6 charts"
  p=$(points "$work/page$duration.html")
  [ "$p" -gt 0 ] && [ "$p" -le 2000 ] || fail "run of $duration s: $p plotted points, not 1..2000"
  grep -q '<th>rms_body_acc</th>' "$work/page$duration.html" || fail "run of $duration s: no metrics"
done
small=$(stat -c %s "$work/run3/report.html") large=$(stat -c %s "$work/run100/report.html")
echo "report.html: $small bytes for 3001 rows, $large bytes for 100001 rows"
[ "$large" -le 600000 ] || fail "a 100 s run's page is $large bytes: not bounded"
browser --window-size=1400,1100 --screenshot="$work/report.png" "file://$work/run3/report.html" > /dev/null ||
  fail "chromium failed (screenshot)"
[ -s "$work/report.png" ] || fail "no screenshot"

"$bin/qcar" sweep "$src/scenarios/paper.toml" --vary actuator.delay,controller.model_delay=0:0.03:0.01 \
  --set run.duration=1 --out "$work/sweep" > "$work/sweep.log" 2>&1 || fail "the sweep failed"
"$bin/qcar" report --html "$work/sweep" > "$work/report_sweep.log" || fail "qcar report --html of a sweep failed"
browser --dump-dom "file://$work/sweep/report.html" > "$work/sweep_page.html" || fail "chromium failed (sweep)"
links=$(grep -o 'href="runs/[0-9]*/report.html"' "$work/sweep_page.html" | sed 's/href="//; s/"$//')
[ "$(echo "$links" | grep -c .)" = 4 ] || fail "the sweep's page links $(echo "$links" | grep -c .) runs, not 4"
[ "$(grep -o '<canvas' "$work/sweep_page.html" | wc -l)" -ge 3 ] || fail "the sweep's page drew no charts"
grep -q '<th>actuator.delay</th>' "$work/sweep_page.html" || fail "the sweep's page does not show the varied key"
for link in $links; do
  browser --dump-dom "file://$work/sweep/$link" > "$work/linked.html" || fail "chromium failed ($link)"
  [ "$(grep -o '<canvas' "$work/linked.html" | wc -l)" -ge 6 ] || fail "$link does not draw"
done
set +e
"$bin/qcar" report --html "$work/sweep/runs" > "$work/bad.log" 2>&1
rc=$?
set -e
[ "$rc" = 2 ] || fail "a directory with nothing to report exited $rc, not 2"
grep -q 'no timeseries.csv or sweep.csv to report on' "$work/bad.log" || fail "no clear error: $(cat "$work/bad.log")"
[ "$status" = 0 ] && echo "PASS: qcar report --html opens from the file system and draws, bounded"
exit "$status"
