#!/usr/bin/env bash
# The Debian packages from CPack (deploy/packaging.cmake):
# 1. cpack builds qcar and qcar-dev, with library dependencies from
#    dpkg-shlibdeps;
# 2. apt resolves every dependency from the Debian archive (a simulated
#    install of both .deb files);
# 3. installed, the paper scenario runs from the installed files, and a
#    project outside qcar builds against find_package(qcar);
# 4. libqcar-participant's C examples build against it (find_package and
#    pkg-config) and run, and Python imports its module.
# Step 3 installs for real into /usr when QCAR_DEB_INSTALL=1 and root (CI,
# a fresh machine), and removes the packages again; otherwise it unpacks
# them into WORK_DIR/root with dpkg -x.
#   deb_package.sh BUILD_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
build=$1 source_dir=$2 work=$3
rm -rf "$work" && mkdir -p "$work/pkg"
(cd "$work/pkg" && cpack --config "$build/CPackConfig.cmake" -G DEB > "$work/cpack.log" 2>&1) ||
  { echo "FAIL: cpack"; tail -n 20 "$work/cpack.log"; exit 1; }
runtime=$(ls "$work"/pkg/qcar_*.deb) dev=$(ls "$work"/pkg/qcar-dev_*.deb)
depends=$(dpkg-deb -f "$runtime" Depends)
echo "qcar depends on: $depends"
case "$depends" in *libddsc*) ;; *) echo "FAIL: qcar does not depend on Cyclone DDS's libddsc"; exit 1;; esac
apt-get install --simulate "$runtime" "$dev" > "$work/simulate.log" 2>&1 ||
  { echo "FAIL: apt cannot resolve the packages' dependencies"; tail -n 20 "$work/simulate.log"; exit 1; }
grep -q "^Inst qcar " "$work/simulate.log" && grep -q "^Inst qcar-dev " "$work/simulate.log" ||
  { echo "FAIL: apt would not install both packages"; cat "$work/simulate.log"; exit 1; }
echo "ok: apt resolves qcar and qcar-dev ($(grep -c '^Inst' "$work/simulate.log") package(s) to install)"

if [ "${QCAR_DEB_INSTALL:-0}" = 1 ] && [ "$(id -u)" -eq 0 ]; then
  installed_before=$(dpkg-query -W -f='${Status}' qcar 2>/dev/null || true)
  case "$installed_before" in *"ok installed"*) echo "FAIL: qcar is already installed; not touching it"; exit 1;; esac
  trap 'apt-get purge -y -qq qcar qcar-dev > /dev/null 2>&1 || true' EXIT
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$runtime" "$dev" > "$work/install.log" 2>&1 ||
    { echo "FAIL: apt-get install"; tail -n 20 "$work/install.log"; exit 1; }
  root=""
  echo "ok: installed into /usr"
else
  root="$work/root"
  dpkg -x "$runtime" "$root" && dpkg -x "$dev" "$root"
  echo "ok: unpacked into $root (QCAR_DEB_INSTALL=1 as root installs for real)"
fi

timeout 60 "$root/usr/bin/qcar" run "$root/usr/share/qcar/scenarios/paper.toml" --out "$work/paper" > "$work/paper.log" ||
  { echo "FAIL: the paper scenario from the package"; tail -n 5 "$work/paper.log"; exit 1; }
grep -q '"complete": true' "$work/paper/summary.json"
echo "ok: the packaged qcar runs the paper scenario ($(grep 'wall time' "$work/paper.log" | head -n 1 | xargs))"

cmake -S "$source_dir/tests/integration/consumer" -B "$work/consumer" ${root:+-DCMAKE_PREFIX_PATH="$root/usr"} \
  > "$work/consumer.log" 2>&1 && cmake --build "$work/consumer" -j2 >> "$work/consumer.log" 2>&1 ||
  { echo "FAIL: a find_package(qcar) project against the package"; tail -n 20 "$work/consumer.log"; exit 1; }
"$work/consumer/closed_loop" "$root/usr/share/qcar/scenarios/paper.toml" > /dev/null
echo "ok: a find_package(qcar) project builds and runs against qcar-dev"

# libqcar-participant from the packages. Its C examples build outside the
# tree against find_package(qcar) (target qcar::participant) and against
# pkg-config, and run. Python imports qcar_participant with no environment
# variable once installed (unpacked, it is told where). Debian's python3:
# the module goes to its dist-packages (another python3 may come first in PATH).
libdir=$(dirname "$(find "$root/usr/lib" -name 'libqcar-participant.so.1' | head -n 1)")
[ -n "$libdir" ] && [ -e "$libdir/libqcar-participant.so.1" ] ||
  { echo "FAIL: the package has no libqcar-participant.so.1"; exit 1; }
unpacked_env=()
[ -z "$root" ] || unpacked_env=(LD_LIBRARY_PATH="$libdir" PKG_CONFIG_PATH="$libdir/pkgconfig"
                                PYTHONPATH="$root/usr/lib/python3/dist-packages"
                                QCAR_PARTICIPANT_LIBRARY="$libdir/libqcar-participant.so.1")
cmake -S "$root/usr/share/qcar/examples/c-participant" -B "$work/c-participant" ${root:+-DCMAKE_PREFIX_PATH="$root/usr"} \
  > "$work/c-participant.log" 2>&1 && cmake --build "$work/c-participant" -j2 >> "$work/c-participant.log" 2>&1 ||
  { echo "FAIL: the C participants against find_package(qcar)"; tail -n 20 "$work/c-participant.log"; exit 1; }
env "${unpacked_env[@]}" "$work/c-participant/c_controller" --help > /dev/null &&
  env "${unpacked_env[@]}" "$work/c-participant/c_actuator" --help > /dev/null ||
  { echo "FAIL: the C participants built against the package do not run"; exit 1; }
echo "ok: the C participants build outside the tree against find_package(qcar)'s qcar::participant, and run"
# shellcheck disable=SC2046 # pkg-config prints a list of options
env "${unpacked_env[@]}" cc -o "$work/c_controller_pc" "$root/usr/share/qcar/examples/c-participant/controller.c" \
  $(env "${unpacked_env[@]}" pkg-config --cflags --libs qcar-participant) &&
  env "${unpacked_env[@]}" "$work/c_controller_pc" --help > /dev/null ||
  { echo "FAIL: the C controller against pkg-config's qcar-participant"; exit 1; }
echo "ok: and against pkg-config qcar-participant"
version=$(cd / && env -u PYTHONPATH -u QCAR_PARTICIPANT_LIBRARY "${unpacked_env[@]}" \
  /usr/bin/python3 -c 'import qcar_participant; print(qcar_participant.library_version())') ||
  { echo "FAIL: import qcar_participant from the package"; exit 1; }
[ "$version" = 1.0.0 ] || { echo "FAIL: qcar_participant loaded library version '$version'"; exit 1; }
echo "ok: /usr/bin/python3 imports qcar_participant from the package${root:+ (unpacked: told where)}, library $version"
