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
  grep -q '<th>rms_body_acc (m/s²)</th>' "$work/page$duration.html" || fail "run of $duration s: no metrics with units"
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
# A folder of runs, as deploy/run-paper.sh leaves out/paper: the four cases
# on one page, their metrics with units and four significant digits.
for c in "passive:controller.type=passive" "sfc-no-delay:controller.type=sfc --set actuator.delay=0" \
         "sfc-35ms:controller.type=sfc" "dbc-35ms:controller.type=dbc"; do
  # shellcheck disable=SC2086
  "$bin/qcar" simulate "$src/scenarios/paper.toml" --set ${c#*:} --out "$work/paper/${c%%:*}" > /dev/null
done
"$bin/qcar" report --html "$work/paper" > "$work/report_paper.log" || fail "qcar report --html of the paper's cases failed"
browser --dump-dom "file://$work/paper/report.html" > "$work/paper_page.html" || fail "chromium failed (paper)"
[ "$(grep -o '<canvas' "$work/paper_page.html" | wc -l)" -ge 3 ] || fail "the paper's page drew no charts"
for label in "passive" "SFC, no delay" "SFC, D = 35 ms" "DBC, D = 35 ms"; do
  grep -q "<td>$label</td>" "$work/paper_page.html" || fail "the paper's page has no row for $label"
done
grep -q '<th>rms_body_acc (m/s²)</th>' "$work/paper_page.html" || fail "the paper's metrics carry no units"
grep -q '<td>0.8554</td>' "$work/paper_page.html" || fail "DBC's rms body acc is not 0.8554 (four significant digits)"
browser --window-size=1400,1000 --screenshot="$work/paper.png" "file://$work/paper/report.html" > /dev/null || true

# What a planted file cannot do: a script in an edited sweep.csv header
# runs in no page, and a link planted in DIR is replaced, not written through.
cp -r "$work/sweep" "$work/hostile"
sed -i '1s|^actuator.delay|</script><script>document.title="pwned"</script><img src=x onerror="document.title=1">|' \
  "$work/hostile/sweep.csv"
echo "victim" > "$work/victim"
ln -sf "$work/victim" "$work/hostile/dygraph.min.css"
ln -sf "$work/victim" "$work/hostile/report.html"
"$bin/qcar" report --html "$work/hostile" > "$work/report_hostile.log" 2>&1 || fail "the hostile sweep's report failed"
[ "$(cat "$work/victim")" = victim ] || fail "qcar report --html wrote through a planted link"
[ -L "$work/hostile/dygraph.min.css" ] && fail "the planted link dygraph.min.css is still a link"
browser --dump-dom "file://$work/hostile/report.html" > "$work/hostile_page.html" || fail "chromium failed (hostile)"
grep -q '<title>qcar sweep' "$work/hostile_page.html" || fail "a script from sweep.csv ran: $(grep -o '<title>[^<]*' "$work/hostile_page.html")"
[ "$(grep -o '<canvas' "$work/hostile_page.html" | wc -l)" -ge 3 ] || fail "the hostile sweep's page drew no charts"
# One run's torn timeseries.csv: that run is marked, the others are drawn.
cp -r "$work/sweep" "$work/torn"
head -c -7 "$work/sweep/runs/0001/timeseries.csv" > "$work/torn/runs/0001/timeseries.csv"
"$bin/qcar" report --html "$work/torn" > "$work/report_torn.log" 2>&1 || fail "one torn run failed the sweep's page"
grep -q 'not drawn: .*runs/0001/timeseries.csv: not a complete qcar timeseries' "$work/torn/report.html" ||
  fail "the torn run is not marked on the sweep's page"
[ "$(grep -o 'href="runs/[0-9]*/report.html"' "$work/torn/report.html" | wc -l)" = 3 ] ||
  fail "the sweep's other runs are not linked"

set +e
mkdir -p "$work/nothing/logs"
"$bin/qcar" report --html "$work/nothing" > "$work/bad.log" 2>&1
rc=$?
set -e
[ "$rc" = 2 ] || fail "a directory with nothing to report exited $rc, not 2"
grep -q 'no timeseries.csv, sweep.csv or runs in its folders to report on' "$work/bad.log" ||
  fail "no clear error: $(cat "$work/bad.log")"
[ "$status" = 0 ] && echo "PASS: qcar report --html opens from the file system and draws, bounded"
exit "$status"
