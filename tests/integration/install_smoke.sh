#!/usr/bin/env bash
# `cmake --install` into a scratch prefix, then only the installed files:
# 1. the paper scenario runs distributed;
# 2. a CMake project outside qcar finds the package (find_package(qcar)),
#    links the component libraries, and its closed loop equals qcar simulate;
# 3. the installed C controller template builds on its own against qcar::idl
#    and takes qcar-controller's place byte for byte.
#   install_smoke.sh BUILD_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
build=$1 source_dir=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
prefix="$work/prefix"
cmake --install "$build" --prefix "$prefix" > "$work/install.log"
for f in bin/qcar bin/qcar-plant bin/qcar-controller bin/qcar-actuator bin/qcar-link share/qcar/idl/qcar.idl \
         share/qcar/dds/cyclonedds-loopback.xml share/qcar/dds/cyclonedds-multihost.xml \
         share/qcar/scenarios/paper.toml share/qcar/systemd/qcar-participant@.service share/qcar/qcar_report.py \
         share/qcar/qcar_report_data.py lib/cmake/qcar/qcarConfig.cmake lib/cmake/qcar/qcarTargets.cmake include/qcar/qcar.h \
         include/qcar/controller/controller.hpp share/qcar/examples/c-controller/CMakeLists.txt; do
  [ -e "$prefix/$f" ] || { echo "FAIL: not installed: $f"; exit 1; }
done
paper="$prefix/share/qcar/scenarios/paper.toml"
timeout 60 "$prefix/bin/qcar" run "$paper" --set run.duration=0.2 --out "$work/run" > "$work/run.log"
grep -q '"complete": true' "$work/run/summary.json"
echo "ok: the installed qcar runs the paper scenario"

# 2. find_package(qcar) from another project: the paper's DBC loop, 1 s.
cmake -S "$source_dir/tests/integration/consumer" -B "$work/consumer" -DCMAKE_PREFIX_PATH="$prefix" \
  -DCMAKE_BUILD_TYPE=Release > "$work/consumer-configure.log"
cmake --build "$work/consumer" -j2 > "$work/consumer-build.log"
printf '[run]\nduration = 1.0\n' > "$work/one-second.toml"
"$work/consumer/closed_loop" "$work/one-second.toml" > "$work/closed_loop.txt"
"$prefix/bin/qcar" simulate "$work/one-second.toml" --out "$work/sim" > /dev/null
python3 - "$work/sim/timeseries.csv" "$work/closed_loop.txt" <<'PY'
import csv, sys
last = list(csv.DictReader(open(sys.argv[1])))[-1]
mine = [float(v) for v in open(sys.argv[2]).read().split(",")]
theirs = [float(last[c]) for c in ("wheel_disp", "body_disp", "wheel_vel", "body_vel")]
if mine != theirs:
    sys.exit(f"FAIL: the consumer's X(t_N) {mine} is not qcar simulate's {theirs}")
print(f"ok: a find_package(qcar) project's closed loop equals qcar simulate at t = {last['t']} s")
PY

# 3. The C template, built from the installed sources against the package.
cmake -S "$prefix/share/qcar/examples/c-controller" -B "$work/byo" -DCMAKE_PREFIX_PATH="$prefix" \
  > "$work/byo-configure.log"
cmake --build "$work/byo" > "$work/byo-build.log"
bin="$prefix/bin"
run="install-$$"
sets=(--set run.duration=0.5 --set controller.type=sfc --set actuator.delay=0)
timeout 60 "$bin/qcar-plant" --run "$run" > "$work/byo-plant.log" 2>&1 &
timeout 60 "$bin/qcar-actuator" --run "$run" > "$work/byo-actuator.log" 2>&1 &
timeout 60 "$work/byo/byo_controller" --run "$run" > "$work/byo-controller.log" 2>&1 &
timeout 60 "$bin/qcar" run "$paper" --attach --run "$run" --discovery-timeout 20 "${sets[@]}" --out "$work/byo-run" \
  > "$work/byo-run.log" 2>&1 || { echo "FAIL: the attached run"; tail -n 5 "$work/byo-run.log"; exit 1; }
wait
"$bin/qcar" simulate "$paper" "${sets[@]}" --out "$work/byo-sim" > /dev/null
cmp "$work/byo-sim/timeseries.csv" "$work/byo-run/timeseries.csv"
echo "ok: the installed C template builds against qcar::idl and equals qcar simulate"

# 4. Outside the tree, without the .deb: a C participant built with
# pkg-config, against the build tree and against the prefix, and the
# Python module from the prefix, with no LD_LIBRARY_PATH.
example="$source_dir/examples/c-participant/controller.c"
pc_build="$build/lib/pkgconfig"
# shellcheck disable=SC2046
cc -o "$work/pc-build-controller" "$example" $(PKG_CONFIG_PATH="$pc_build" pkg-config --cflags --libs qcar-participant) \
  -Wl,-rpath,"$(PKG_CONFIG_PATH="$pc_build" pkg-config --variable=libdir qcar-participant)" ||
  { echo "FAIL: a C participant does not build with the build tree's qcar-participant.pc"; exit 1; }
pc_prefix=$(dirname "$(find "$prefix" -name qcar-participant.pc | head -n 1)")
# shellcheck disable=SC2046
cc -o "$work/pc-prefix-controller" "$example" $(PKG_CONFIG_PATH="$pc_prefix" pkg-config --cflags --libs qcar-participant) \
  -Wl,-rpath,"$(PKG_CONFIG_PATH="$pc_prefix" pkg-config --variable=libdir qcar-participant)" ||
  { echo "FAIL: a C participant does not build with the installed qcar-participant.pc"; exit 1; }
for program in pc-build-controller pc-prefix-controller; do
  "$work/$program" --help | grep -q -- "--run" || { echo "FAIL: $program does not start"; exit 1; }
done
ldd "$work/pc-prefix-controller" | grep -q "$prefix" || { echo "FAIL: not linked to the prefix's library"; exit 1; }
module_dir=$(dirname "$(find "$prefix" -name qcar_participant.py | head -n 1)")
version=$(env -u LD_LIBRARY_PATH -u QCAR_PARTICIPANT_LIBRARY PYTHONPATH="$module_dir" python3 -c \
  'import qcar_participant as qp; print(qp.library_version(), qp._lib._name)') ||
  { echo "FAIL: the installed Python module does not find the prefix's library"; exit 1; }
case $version in *"$prefix"*) ;; *) echo "FAIL: the Python module loaded $version, not the prefix's"; exit 1 ;; esac
echo "ok: outside the tree, pkg-config (build tree and prefix) and the Python module find the library ($version)"
