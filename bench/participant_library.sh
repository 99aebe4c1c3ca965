#!/usr/bin/env bash
# Per-step wall time of attached runs of the paper scenario with an outside
# participant on libqcar-participant in place of qcar's own, by the
# difference of a long and a 1 s run (start-up and the end cancel), the
# variants alternating so that all see the same machine:
#   the C actuator (examples/c-participant/actuator.c) against qcar-actuator, DBC;
#   the C controller (examples/c-participant/controller.c) against qcar-controller, passive;
#   the Python controller (examples/python-controller/controller.py) against qcar-controller, passive.
# --before DIR takes qcar's own nodes from another build (e.g. main before
# a change) and compares them with --bin's too.
#   bench/participant_library.sh [--long S] [--repeats N] [--bin DIR] [--before DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
long=21 repeats=3 bin="$here/build/bin" before=
while [ $# -gt 0 ]; do
  case $1 in
    --long) long=$2; shift 2 ;;
    --repeats) repeats=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --before) before=$2; shift 2 ;;
    -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "bench/participant_library.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
for program in qcar qcar-plant qcar-controller qcar-actuator c_controller c_actuator; do
  [ -x "$bin/$program" ] || { echo "bench/participant_library.sh: $bin/$program not found: build first" >&2; exit 2; }
done
work=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$work"' EXIT
export CYCLONEDDS_URI="file://$here/deploy/cyclonedds-loopback.xml"
export PYTHONPATH="$bin/../python"  # the build tree's qcar_participant module

# VARIANT: controller program, actuator program, controller.type.
variants="own_actuator|$bin/qcar-controller|$bin/qcar-actuator|dbc
c_actuator|$bin/qcar-controller|$bin/c_actuator|dbc
own_controller|$bin/qcar-controller|$bin/qcar-actuator|passive
c_controller|$bin/c_controller|$bin/qcar-actuator|passive"
# Python cannot load a library built under AddressSanitizer (the sanitizer
# suite's bench smoke): the Python row is left out there, said so.
if nm -D "$bin/../lib/libqcar-participant.so.1" | grep ' U __asan_' > /dev/null; then  # not -q: SIGPIPE
  echo "bench/participant_library.sh: no Python row (the library is built under AddressSanitizer)" >&2
else
  variants="$variants
python_controller|$here/examples/python-controller/controller.py|$bin/qcar-actuator|passive"
fi
if [ -n "$before" ]; then
  variants="$variants
before_dbc|$before/qcar-controller|$before/qcar-actuator|dbc
before_passive|$before/qcar-controller|$before/qcar-actuator|passive"
fi

attached() {  # NAME CONTROLLER ACTUATOR TYPE DURATION
  local name=$1 controller=$2 actuator=$3 type=$4 duration=$5 run="bench-$$-$1" pids=()
  plant=$bin/qcar-plant
  [ -n "$before" ] && [[ $name == before_* ]] && plant=$before/qcar-plant
  for p in "$plant" "$controller" "$actuator"; do
    /usr/bin/time -f "%U %S" -o "$work/$name.$duration.$(basename "$p").cpu" \
      timeout 120 "$p" --run "$run" > "$work/$name.$(basename "$p").log" 2>&1 & pids+=($!)
  done
  timeout 120 "$bin/qcar" run "$here/scenarios/paper.toml" --attach --run "$run" --discovery-timeout 20 \
    --set controller.type="$type" --set run.duration="$duration" --set run.record_every=0 --set run.abort_above=1e9 \
    --out "$work/$name" > "$work/$name.log" 2>&1 || { tail -5 "$work/$name.log" >&2; exit 1; }
  wait "${pids[@]}" || { echo "bench/participant_library.sh: a participant of $name failed" >&2; exit 1; }
}

for r in $(seq 1 "$repeats"); do
  while IFS='|' read -r name controller actuator type; do
    for duration in "$long" 1; do
      attached "$name" "$controller" "$actuator" "$type" "$duration"
      # Wall time of the run; CPU time (user + system) of its three participants.
      cpu=$(cat "$work/$name.$duration".*.cpu | awk '{s += $1 + $2} END {print s}')
      python3 -c 'import json, sys; print(sys.argv[2], sys.argv[3], json.load(open(sys.argv[1]))["transport"]["wall_time_s"], sys.argv[4])' \
        "$work/$name/summary.json" "$name" "$duration" "$cpu" >> "$work/walls"
    done
  done <<< "$variants"
done

python3 - "$work/walls" "$long" "$repeats" <<'PY'
import collections, statistics, sys
walls = collections.defaultdict(lambda: collections.defaultdict(list))
cpus = collections.defaultdict(lambda: collections.defaultdict(list))
for line in open(sys.argv[1]):
    name, duration, wall, cpu = line.split()
    walls[name][float(duration)].append(float(wall))
    cpus[name][float(duration)].append(float(cpu))
long, repeats = float(sys.argv[2]), int(sys.argv[3])
steps = (long - 1) * 1000  # run.step = 1 ms
def per_step(name, of=walls):  # us; the medians of each duration's walls (or CPU times)
    return (statistics.median(of[name][long]) - statistics.median(of[name][1.0])) / steps * 1e6
def cpu(name):
    return per_step(name, cpus)
def times(a, b):  # a / b, or why not: a smoke's runs may be too short to tell a difference
    return f"{a / b:.2f} x" if b > 0 else "n/a (runs too short to tell)"
print(f"attached runs, paper scenario, per step by the difference of {long:g} s and 1 s runs, median of {repeats}")
print()
print("| participant | per step | against qcar's own | target | CPU per step, 3 participants | CPU against qcar's own |")
print("|---|---|---|---|---|---|")
rows = [("C actuator, DBC", "c_actuator", "own_actuator", 1.15), ("C controller, passive", "c_controller", "own_controller", 1.1)]
if "python_controller" in walls:
    rows.append(("Python controller, passive", "python_controller", "own_controller", 3))
print(f"| qcar-actuator, DBC | {per_step('own_actuator'):.1f} us | | | {cpu('own_actuator'):.1f} us | |")
print(f"| qcar-controller, passive | {per_step('own_controller'):.1f} us | | | {cpu('own_controller'):.1f} us | |")
for label, name, ref, target in rows:
    print(f"| {label} | {per_step(name):.1f} us | {times(per_step(name), per_step(ref))} | <= {target} x "
          f"| {cpu(name):.1f} us | {times(cpu(name), cpu(ref))} |")
if "before_dbc" in walls:
    for label, name, ref in [("qcar's own nodes, DBC", "own_actuator", "before_dbc"),
                             ("qcar's own nodes, passive", "own_controller", "before_passive")]:
        print(f"| {label}, against --before | {per_step(name):.1f} us | {times(per_step(name), per_step(ref))} "
              f"| <= 1.05 x | {cpu(name):.1f} us | {times(cpu(name), cpu(ref))} |")
PY
