#!/usr/bin/env bash
# Where a late grant comes from under load (#17): the kernel's UDP receive
# drops on this machine (/proc/net/snmp: RcvbufErrors, InErrors) against the
# orchestrator's waits for an output that outlasted 5 ms (summary.json
# transport.waits_over_5ms, each one a flush of the grant writers), for RUNS
# paper runs on an idle machine and RUNS with every core busy (stress-ng).
# A wait with no drop is a starved process, not a lost packet.
#   bench/udp_drops.sh [BIN_DIR] [RUNS] [DURATION_S]
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-build/bin} runs=${2:-10} duration=${3:-10}
command -v stress-ng > /dev/null || { echo "stress-ng is not installed (deploy/install-deps.sh)"; exit 77; }
work=$(mktemp -d)
trap 'kill $(jobs -p) 2> /dev/null || true; rm -rf "$work"' EXIT

udp() {  # the Udp counters of /proc/net/snmp, by name
  awk '/^Udp:/ { if (!n++) { for (i = 2; i <= NF; i++) name[i] = $i } else { for (i = 2; i <= NF; i++) print name[i], $i } }' /proc/net/snmp
}
counter() { udp | awk -v k="$1" '$1 == k { print $2 }'; }

measure() {  # measure LABEL: RUNS runs; prints one table row
  local label=$1 before_rcv before_err before_in waits=0 steps=0 per_step=0 i
  before_rcv=$(counter RcvbufErrors) before_err=$(counter InErrors) before_in=$(counter InDatagrams)
  for ((i = 0; i < runs; i++)); do
    timeout 120 "$bin/qcar" run scenarios/paper.toml --set run.duration="$duration" --set run.record_every=0 \
      --out "$work/$label$i" > /dev/null
    read -r w us < <(python3 -c 'import json, sys
t = json.load(open(sys.argv[1]))["transport"]
print(t["waits_over_5ms"], t["wall_time_per_step_us"])' "$work/$label$i/summary.json")
    waits=$((waits + w)); per_step=$(python3 -c "print($per_step + $us)")
  done
  printf '| %s | %d | %s | %d | %d | %d | %d | %.1f |\n' "$label" "$runs" "$(python3 -c "print(round($runs * $duration * 1000))")" \
    "$(($(counter InDatagrams) - before_in))" "$(($(counter RcvbufErrors) - before_rcv))" \
    "$(($(counter InErrors) - before_err))" "$waits" "$(python3 -c "print($per_step / $runs)")"
}

echo "| machine | runs | steps | UDP datagrams in | RcvbufErrors | InErrors | waits over 5 ms | us per step |"
echo "|---|---|---|---|---|---|---|---|"
measure idle
stress-ng --cpu "$(nproc)" --timeout 600 --quiet &
sleep 1
measure loaded
