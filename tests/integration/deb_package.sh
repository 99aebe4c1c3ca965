#!/usr/bin/env bash
# The Debian packages from CPack (deploy/packaging.cmake):
# 1. cpack builds qcar and qcar-dev, with library dependencies from
#    dpkg-shlibdeps;
# 2. apt resolves every dependency from the Debian archive (a simulated
#    install of both .deb files);
# 3. installed, the paper scenario runs from the installed files, and a
#    project outside qcar builds against find_package(qcar).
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
