#!/usr/bin/env bash
# Installs the dependencies, builds, and runs the paper's four cases of
# scenarios/paper.toml, each as four processes over Cyclone DDS on loopback
# (qcar run), into out/paper/<case>/: timeseries.csv, summary.json, logs/;
# then out/paper/report.html, the four cases on one page.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install-deps.sh paper  # not the test tools: deploy/test.sh adds them
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
# Only what the paper runs: qcar and the three participants, not the suites.
cmake --build build -j2 --target qcar qcar-plant qcar-controller qcar-actuator

run_case() {
  local name=$1; shift
  echo "== ${name}"
  ./build/bin/qcar run scenarios/paper.toml "$@" --out "out/paper/${name}"
}
run_case passive --set controller.type=passive
run_case sfc-no-delay --set controller.type=sfc --set actuator.delay=0
run_case sfc-35ms --set controller.type=sfc
run_case dbc-35ms --set controller.type=dbc
# The four cases over each other, with their metrics: a page that opens from the file system.
./build/bin/qcar report --html out/paper > /dev/null
echo "== the four cases on one page: $(pwd)/out/paper/report.html"
