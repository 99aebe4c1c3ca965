#!/usr/bin/env bash
# The test suite again, built with Clang under AddressSanitizer and
# UndefinedBehaviorSanitizer (build-sanitize/), then a bounded libFuzzer run
# of the scenario parser, the --set parser and the CSV reader from the seed
# corpus in tests/fuzz/corpus. .ci/run calls it after deploy/test.sh.
#   QCAR_FUZZ_SECONDS  seconds per fuzz target (default 20)
# A finding fails the run; its input is kept as build-sanitize/tests/fuzz/crash-*.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install-deps.sh test
CC=clang CXX=clang++ cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=RelWithDebInfo -DQCAR_FUZZ=ON \
  -DQCAR_FUZZ_SECONDS="${QCAR_FUZZ_SECONDS:-20}" -DQCAR_TEST_TIMEOUT_SCALE=4
cmake --build build-sanitize -j2
# Left out: the paper tests (QcarPaper., PaperInterrupted., and Paper. whose runs all fail), a
# workload (every figure, sweep and margin) that under
# the sanitizers outlasts its timeout and adds no coverage the others lack;
# the soak smoke, whose memory bound ASan's quarantine makes meaningless;
# and install_smoke, whose consumer project would link the instrumented
# static libraries without the sanitizer runtime (the .deb test has label
# package and is not run here either).
# The instrumented programs are several times slower: the few tests that
# bound a reaction time scale their bound (tests/command_helpers.hpp), and
# every test's timeout is 4 times longer (QCAR_TEST_TIMEOUT_SCALE): qcar
# margin with a road term took 83 s here and timed out at 120 s in CI.
# Also left out: the two full delay-margin scans of the road estimates
# (issue #18), some 1000 dense eigenvalue problems each, which run 65 times
# slower instrumented (196 s for the unit test, and one qcar margin of the
# CLI test outlasted its 240 s); the other Stability and QcarMargin tests
# sanitize the same code. And golden_timeseries: its hashes are the Release
# build's (gcc), which clang's instrumented build need not round alike.
export QCAR_TEST_TIME_SCALE=4
ctest --test-dir build-sanitize --output-on-failure -j2 --timeout 300 -L 'unit|cli|integration|bench' \
  -E '^(QcarPaper\.|Paper\.|PaperInterrupted\.|bench_soak_smoke$|deb_package$|install_smoke$|Stability\.TheRoadEstimateToleratesTheDelaysThePapersDbcDoes$|QcarMargin\.ShowsTheRoadTermsDelayToleranceBesideThePapersDbc$|golden_timeseries$)'
fuzz_log=build-sanitize/fuzz.log
status=0
ctest --test-dir build-sanitize -j2 -L fuzz -V > "$fuzz_log" 2>&1 || status=$?
grep -E 'Done [0-9]+ runs|tests passed|Failed|ERROR: |SUMMARY: ' "$fuzz_log" || true
[ "$status" -eq 0 ] || { echo "fuzzing found a problem: see $fuzz_log"; tail -50 "$fuzz_log"; exit 1; }
