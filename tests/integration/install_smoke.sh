#!/usr/bin/env bash
# `cmake --install` into a scratch prefix, then a distributed run from the
# installed files alone.
set -euo pipefail
build=$1 work=$2
rm -rf "$work" && mkdir -p "$work"
cmake --install "$build" --prefix "$work/prefix" > "$work/install.log"
for f in bin/qcar bin/qcar-plant bin/qcar-controller bin/qcar-actuator bin/qcar-link share/qcar/idl/qcar.idl \
         share/qcar/dds/cyclonedds-loopback.xml share/qcar/dds/cyclonedds-multihost.xml \
         share/qcar/scenarios/paper.toml share/qcar/systemd/qcar-participant@.service share/qcar/qcar_report.py; do
  [ -e "$work/prefix/$f" ] || { echo "not installed: $f"; exit 1; }
done
timeout 60 "$work/prefix/bin/qcar" run "$work/prefix/share/qcar/scenarios/paper.toml" --set run.duration=0.2 \
  --out "$work/run"
grep -q '"complete": true' "$work/run/summary.json"
echo "installed qcar runs the paper scenario"
