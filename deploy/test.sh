#!/usr/bin/env bash
# Installs the dependencies, builds, and runs the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install-deps.sh test
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2
# A build without GoogleTest has no tests: that is a failure here, not a pass.
ctest --test-dir build --output-on-failure -j2 --timeout 300 --no-tests=error
