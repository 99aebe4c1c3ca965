#!/usr/bin/env bash
# A qcar sweep as a Slurm job array: one array task per shard
# (qcar sweep --shard $SLURM_ARRAY_TASK_ID/N), and a merge job that runs
# after all of them (--dependency=afterany, so it also runs when a shard
# failed, and names it).
#
#   deploy/slurm-sweep.sh --shards N --out OUT [--wait] [--qcar PATH]
#                         [--scheduler-arg SBATCH_ARG]... -- SCENARIO --vary ... [--set ...] [--jobs J]
#
#   --shards N           how many array tasks (slices of the sweep)
#   --out OUT            the merged sweep: OUT/sweep.csv, OUT/runs/NNNN/
#   --wait               wait for the merge and exit with its code
#   --qcar PATH          the qcar to run (default: qcar on PATH, or $QCAR)
#   --scheduler-arg ARG  passed to both sbatch calls, e.g. --scheduler-arg=--partition=short
#
# The shards go to OUT.shards/K, the job scripts and Slurm's logs to
# OUT.shards/. Every path must be on a file system the nodes share.
# Prints the two job ids. Exit codes: 0 submitted (with --wait: merged, every
# run done), 1 a shard failed or the merge did (with --wait), 2 bad input.
# Example (4 tasks of 25 runs each, 2 runs at a time per task):
#   deploy/slurm-sweep.sh --shards 4 --out out/fig9 --scheduler-arg=--cpus-per-task=2 -- \
#       scenarios/paper.toml --vary actuator.delay,controller.model_delay=0:0.049:0.001 \
#       --vary controller.type=sfc,dbc --set run.record_every=0 --jobs 2
set -euo pipefail
# shellcheck source=sweep-shards-lib.sh
source "$(dirname "$0")/sweep-shards-lib.sh"
parse_shard_args "$@"
command -v sbatch > /dev/null || die "sbatch not found (package slurm-client)"
write_shard_scripts

array=$(sbatch --parsable --job-name=qcar-sweep --array="0-$((shards - 1))" \
  --output="$work/slurm-%A_%a.out" "${scheduler_args[@]}" "$work/shard.sh" 2> "$work/sbatch.err") ||
  { cat "$work/sbatch.err" >&2; echo "slurm-sweep: sbatch of the shards failed" >&2; exit 1; }
array=${array%%;*}  # "id;cluster" on a federation
echo "slurm-sweep: shards: job array $array (tasks 0-$((shards - 1))), output in $work/"
merge_args=(--job-name=qcar-sweep-merge --dependency="afterany:$array" --output="$work/slurm-merge-%j.out"
            "${scheduler_args[@]}")
if [ "$wait_for_merge" = 1 ]; then
  echo "slurm-sweep: merge: waiting for it (sbatch --wait)"
  status=0
  sbatch --wait "${merge_args[@]}" "$work/merge.sh" > "$work/merge-submit.out" 2>&1 || status=$?
  cat "$work"/slurm-merge-*.out 2>/dev/null || true
  [ "$status" -eq 0 ] || echo "slurm-sweep: the merge exited with $status (the shards' logs: $work/slurm-${array}_K.out)" >&2
  exit $((status == 0 ? 0 : 1))
fi
merge=$(sbatch --parsable "${merge_args[@]}" "$work/merge.sh")
echo "slurm-sweep: merge: job ${merge%%;*}, after the array; the merged sweep will be $out/sweep.csv"
