# Shared by deploy/slurm-sweep.sh and deploy/parallel-sweep.sh: the command
# line, and the two scripts they hand to the scheduler. Sourced, not run.
#
# parse_shard_args "$@" sets: shards, out, qcar, scheduler_args (array),
# sweep_args (array: the qcar sweep arguments after --), wait_for_merge.
# write_shard_scripts writes $work/shard.sh K (one shard) and $work/merge.sh
# (the merge), with every argument quoted, into $work = $out.shards.

usage_and_exit() {  # usage_and_exit CODE: the script's header comment, on stdout for --help
  if [ "$1" -eq 0 ]; then
    sed -n '2,/^set -/p' "$0" | sed -e '/^set -/d' -e 's/^# \{0,1\}//'
  else
    sed -n '2,/^set -/p' "$0" | sed -e '/^set -/d' -e 's/^# \{0,1\}//' >&2
  fi
  exit "$1"
}

die() {
  echo "$(basename "$0"): error: $*" >&2
  exit 2
}

parse_shard_args() {
  shards="" out="" qcar=${QCAR:-qcar} wait_for_merge=0
  scheduler_args=() sweep_args=()
  while [ $# -gt 0 ]; do
    case $1 in
      --shards) [ $# -ge 2 ] || die "--shards needs N"; shards=$2; shift 2 ;;
      --out) [ $# -ge 2 ] || die "--out needs a directory"; out=$2; shift 2 ;;
      --qcar) [ $# -ge 2 ] || die "--qcar needs the path of qcar"; qcar=$2; shift 2 ;;
      --wait) wait_for_merge=1; shift ;;
      --scheduler-arg) [ $# -ge 2 ] || die "--scheduler-arg needs an argument"; scheduler_args+=("$2"); shift 2 ;;
      --scheduler-arg=*) scheduler_args+=("${1#--scheduler-arg=}"); shift ;;
      --) shift; sweep_args=("$@"); break ;;
      -h|--help) usage_and_exit 0 ;;
      *) die "unknown option '$1' (the qcar sweep arguments go after --)" ;;
    esac
  done
  [[ $shards =~ ^[0-9]+$ ]] && [ "$shards" -ge 1 ] || die "--shards N: N must be a whole number >= 1 (got '$shards')"
  [ -n "$out" ] || die "--out OUT is required"
  [ ${#sweep_args[@]} -gt 0 ] || die "the qcar sweep arguments (SCENARIO --vary ...) go after --"
  for a in "${sweep_args[@]}"; do
    case $a in
      --out|--out=*|--shard|--shard=*|--resume|--resume=*|--merge|--merge=*)
        die "give $a to this script's own options, not after -- (it sets --shard and --out per shard)" ;;
    esac
  done
  command -v "$qcar" > /dev/null || die "qcar not found: '$qcar' (set --qcar PATH or QCAR)"
  qcar=$(command -v "$qcar")
  # Absolute paths: the scheduler may start the jobs elsewhere.
  out=$(realpath -m "$out")
  work="$out.shards"
  [ ! -e "$work" ] || die "$work exists already (an earlier sweep?): remove it or choose another --out"
  [ ! -e "$out/sweep.csv" ] || die "$out holds a sweep already: choose another --out"
}

write_shard_scripts() {
  mkdir -p "$work"
  local quoted
  quoted=$(printf '%q ' "${sweep_args[@]}")
  cat > "$work/shard.sh" <<EOF
#!/usr/bin/env bash
# Shard K of $shards of the sweep into $work/K; K is the argument or, in a
# Slurm job array, SLURM_ARRAY_TASK_ID.
set -euo pipefail
k=\${1:-\${SLURM_ARRAY_TASK_ID:?shard.sh K, or run as a Slurm array task}}
# Relative paths (the scenario, its data files) are the submitting folder's;
# GNU parallel starts a job on another host in \$HOME.
cd $(printf '%q' "$PWD")
exec $(printf '%q' "$qcar") sweep $quoted --shard "\$k/$shards" --out $(printf '%q' "$work")/"\$k"
EOF
  local dirs="" k
  for ((k = 0; k < shards; k++)); do dirs+=" $(printf '%q' "$work/$k")"; done
  cat > "$work/merge.sh" <<EOF
#!/usr/bin/env bash
# The merge of the $shards shards into $out; it names a shard that failed or is missing.
set -euo pipefail
exec $(printf '%q' "$qcar") sweep --merge$dirs --out $(printf '%q' "$out")
EOF
  chmod +x "$work/shard.sh" "$work/merge.sh"
}
