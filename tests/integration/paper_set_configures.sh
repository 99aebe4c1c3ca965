#!/usr/bin/env bash
# The product configures with only deploy/install-deps.sh's paper set: the
# test set's packages are hidden from CMake (CMAKE_DISABLE_FIND_PACKAGE_*),
# the configure succeeds, says what it skips, and generates the product's
# programs. A product target that needs a test package fails this.
#   paper_set_configures.sh SOURCE_DIR WORK_DIR
set -euo pipefail
source_dir=$1 work=$2
rm -rf "$work"
mkdir -p "$work"
hidden=(GTest benchmark fastrtps fastcdr)
args=()
for p in "${hidden[@]}"; do args+=("-DCMAKE_DISABLE_FIND_PACKAGE_$p=ON"); done
# pkg-config sees every module but libnetfilter_queue's (qcar-netdelay).
mkdir -p "$work/pkgconfig"
for dir in $(pkg-config --variable pc_path pkg-config | tr : ' '); do
  for pc in "$dir"/*.pc; do
    [ -e "$pc" ] || continue
    case $(basename "$pc") in libnetfilter_queue*) ;; *) ln -sf "$pc" "$work/pkgconfig/" ;; esac
  done
done
export PKG_CONFIG_LIBDIR="$work/pkgconfig" PKG_CONFIG_PATH=
if ! cmake -S "$source_dir" -B "$work/build" -DCMAKE_BUILD_TYPE=Release "${args[@]}" > "$work/configure.log" 2>&1; then
  cat "$work/configure.log"
  echo "FAIL: the product does not configure without the test set's packages"
  exit 1
fi
status=0
for skipped in "the test suites are not built" "qcar_engine_bench is not built" "the interop examples are not built" \
  "qcar-netdelay (packet-level delay tests) is not built"; do
  grep -q -- "$skipped" "$work/configure.log" || { echo "FAIL: configure did not say: $skipped"; status=1; }
done
make -C "$work/build" help > "$work/targets.txt" 2>&1
# Every program of the paper run is still generated.
for target in qcar qcar-plant qcar-controller qcar-actuator; do
  grep -q "^\.\.\. $target\$" "$work/targets.txt" || { echo "FAIL: no target $target"; status=1; }
done
# And nothing of the test set is.
for target in qcar_unit_tests qcar_engine_bench fastdds_controller qcar-netdelay; do
  ! grep -q "^\.\.\. $target\$" "$work/targets.txt" || { echo "FAIL: target $target is still there"; status=1; }
done
[ "$status" = 0 ] && echo "PASS: the paper set configures the product and skips the test set's parts"
exit "$status"
