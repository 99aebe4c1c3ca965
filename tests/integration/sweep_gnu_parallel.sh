#!/usr/bin/env bash
# deploy/parallel-sweep.sh with the real GNU parallel: a sweep in 4 shards,
# merged, is byte for byte the unsharded sweep.csv, locally and through
# --sshlogin (":" is parallel's name for this machine, so no ssh is needed);
# a shard that fails makes the script exit non-zero with the merge naming it.
#   sweep_gnu_parallel.sh BIN_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
bin=$1 source_dir=$2 work=$3
command -v parallel > /dev/null || { echo "SKIP: GNU parallel is not installed (deploy/install-deps.sh)"; exit 77; }
rm -rf "$work" && mkdir -p "$work"
paper="$source_dir/scenarios/paper.toml"
sweep=(--vary actuator.delay,controller.model_delay=0:0.009:0.001 --vary controller.type=sfc,dbc
       --set run.duration=0.3 --jobs 1)

timeout 120 "$bin/qcar" sweep "$paper" "${sweep[@]}" --out "$work/whole" > "$work/whole.log"
timeout 300 bash "$source_dir/deploy/parallel-sweep.sh" --shards 4 --out "$work/local" --qcar "$bin/qcar" \
  --scheduler-arg=-j2 -- "$paper" "${sweep[@]}" > "$work/local.log" 2>&1 ||
  { echo "FAIL: parallel-sweep.sh exited non-zero"; cat "$work/local.log"; exit 1; }
cmp "$work/whole/sweep.csv" "$work/local/sweep.csv" ||
  { echo "FAIL: the merged sweep.csv differs from the unsharded one"; exit 1; }
[ "$(ls "$work/local/runs" | wc -l)" -eq 20 ] || { echo "FAIL: not every run is in local/runs/"; exit 1; }
cmp "$work/whole/runs/0013/timeseries.csv" "$work/local/runs/0013/timeseries.csv" ||
  { echo "FAIL: runs/0013 differs"; exit 1; }
echo "ok: 4 shards with GNU parallel merge into the unsharded sweep.csv byte for byte"

timeout 300 bash "$source_dir/deploy/parallel-sweep.sh" --shards 3 --out "$work/ssh" --qcar "$bin/qcar" \
  --scheduler-arg=--sshlogin=2/: -- "$paper" "${sweep[@]}" > "$work/ssh.log" 2>&1 ||
  { echo "FAIL: parallel-sweep.sh --sshlogin exited non-zero"; cat "$work/ssh.log"; exit 1; }
cmp "$work/whole/sweep.csv" "$work/ssh/sweep.csv" || { echo "FAIL: the --sshlogin merge differs"; exit 1; }
echo "ok: 3 shards through --sshlogin merge into the same bytes"

# A relative scenario path: the recipe is run from the scenario's parent, and
# each shard's job, as on a remote host, starts in another folder (/).
(cd "$source_dir" && timeout 300 bash deploy/parallel-sweep.sh --shards 2 --out "$work/relative" --qcar "$bin/qcar" \
  --scheduler-arg=--workdir=/ -- scenarios/paper.toml "${sweep[@]}") > "$work/relative.log" 2>&1 ||
  { echo "FAIL: a relative scenario path failed in a shard started elsewhere"; cat "$work/relative.log"; exit 1; }
cmp "$work/whole/sweep.csv" "$work/relative/sweep.csv" || { echo "FAIL: the relative-path merge differs"; exit 1; }
echo "ok: a relative scenario path works from a shard that starts in another folder"

# A qcar that fails as shard 2 of 4 (as a crashed node would): named at the merge.
cat > "$work/failing-qcar" <<SH
#!/usr/bin/env bash
for a in "\$@"; do [ "\$a" = 2/4 ] && { echo "simulated crash" >&2; exit 1; }; done
exec "$bin/qcar" "\$@"
SH
chmod +x "$work/failing-qcar"
status=0
timeout 300 bash "$source_dir/deploy/parallel-sweep.sh" --shards 4 --out "$work/failed" --qcar "$work/failing-qcar" \
  -- "$paper" "${sweep[@]}" > "$work/failed.log" 2>&1 || status=$?
[ "$status" -eq 1 ] || { echo "FAIL: a failed shard gave exit code $status, not 1"; cat "$work/failed.log"; exit 1; }
grep -q "failed.shards/2: no such directory" "$work/failed.log" ||
  { echo "FAIL: the merge did not name the missing shard"; cat "$work/failed.log"; exit 1; }
[ ! -e "$work/failed/sweep.csv" ] || { echo "FAIL: an incomplete merge wrote sweep.csv"; exit 1; }
echo "ok: a failed shard exits 1 and the merge names it"
