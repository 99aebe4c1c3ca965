#!/usr/bin/env bash
# A qcar sweep in N shards run by GNU parallel, on this machine or on other
# hosts over ssh, then merged.
#
#   deploy/parallel-sweep.sh --shards N --out OUT [--qcar PATH]
#                            [--scheduler-arg PARALLEL_ARG]... -- SCENARIO --vary ... [--set ...] [--jobs J]
#
#   --shards N           how many slices of the sweep (parallel runs as many at once as it is told)
#   --out OUT            the merged sweep: OUT/sweep.csv, OUT/runs/NNNN/
#   --qcar PATH          the qcar to run (default: qcar on PATH, or $QCAR)
#   --scheduler-arg ARG  passed to parallel, e.g. --scheduler-arg=-j2, or
#                        --scheduler-arg=--sshlogin=2/host1,2/host2 for other hosts
#                        (then qcar must be at the same path there, and OUT on a
#                        file system every host shares)
#
# The shards go to OUT.shards/K with their logs in OUT.shards/K.log; the merge
# runs even when a shard failed, and names it. Exit codes: 0 every run done,
# 1 a run or a shard failed (the merge says which), 2 bad input.
# Example:
#   deploy/parallel-sweep.sh --shards 4 --out out/fig9 --scheduler-arg=-j2 -- scenarios/paper.toml \
#       --vary actuator.delay,controller.model_delay=0:0.049:0.001 --vary controller.type=sfc,dbc --jobs 1
set -euo pipefail
# shellcheck source=sweep-shards-lib.sh
source "$(dirname "$0")/sweep-shards-lib.sh"
parse_shard_args "$@"
command -v parallel > /dev/null || die "GNU parallel not found (package parallel)"
write_shard_scripts

shard_status=0
parallel --will-cite --halt never "${scheduler_args[@]}" \
  "$work/shard.sh {} > $work/{}.log 2>&1" ::: $(seq 0 $((shards - 1))) || shard_status=$?
[ "$shard_status" -eq 0 ] || echo "parallel-sweep: $shard_status shard(s) exited non-zero (logs: $work/K.log)" >&2
status=0
"$work/merge.sh" || status=$?
[ "$shard_status" -eq 0 ] || exit 1  # the merge has named what is missing
exit "$status"
