#!/usr/bin/env bash
# The distributed and integration tests on a busy machine: stress-ng keeps
# every core busy (--cpu N, default all of them) while CTest runs the tests
# labelled integration. A run that passes only on an idle machine does not
# pass here. Needs the build of deploy/test.sh.
#   deploy/test-under-load.sh [REPEATS]   (default 1; each repeat is a full pass)
set -euo pipefail
cd "$(dirname "$0")/.."
repeats=${1:-1}
command -v stress-ng > /dev/null || bash deploy/install-deps.sh test
cpus=$(nproc)
passed=0
for ((i = 1; i <= repeats; i++)); do
  # Bounded: stress-ng stops by itself after an hour whatever happens here.
  stress-ng --cpu "$cpus" --timeout 3600 --quiet &
  hog=$!
  trap 'kill "$hog" 2> /dev/null || true' EXIT
  status=0
  ctest --test-dir build -L integration --output-on-failure -j2 --timeout 300 || status=$?
  kill "$hog" 2> /dev/null || true
  wait "$hog" 2> /dev/null || true
  trap - EXIT
  if [ "$status" -ne 0 ]; then
    echo "under load: pass $i of $repeats FAILED (after $passed passing in a row)"
    exit 1
  fi
  passed=$((passed + 1))
  echo "under load (stress-ng --cpu $cpus): pass $i of $repeats passed"
done
echo "under load: $passed of $repeats passes in a row"
