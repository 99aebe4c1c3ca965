#!/usr/bin/env bash
# What each set of deploy/install-deps.sh would install on this machine:
# the number of packages apt would add (apt-get install -s) and what it
# would download (--print-uris, with an empty archive cache so that nothing
# counts as downloaded already). Changes nothing.
#   deploy/package-sets.sh [--status FILE]
# --status: a dpkg status file to count against instead of this machine's,
# e.g. this machine's before the sets were installed (see the README).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
status=/var/lib/dpkg/status
while [ $# -gt 0 ]; do
  case $1 in
    --status) status=$2; shift 2 ;;
    -h | --help) sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "deploy/package-sets.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ -r "$status" ] || { echo "deploy/package-sets.sh: cannot read the status file $status" >&2; exit 2; }
cache=$(mktemp -d)
trap 'rm -rf "$cache"' EXIT
mkdir -p "$cache/partial"
apt_options=(-o "Dir::State::status=$status" -o "Dir::Cache::archives=$cache" --no-install-recommends)
echo "| set | packages to install | of which upgrades | download |"
echo "|---|---|---|---|"
for set_name in paper test; do
  mapfile -t packages < <(bash "$here/deploy/install-deps.sh" "$set_name" --list)
  plan=$(apt-get -s "${apt_options[@]}" install "${packages[@]}" 2>/dev/null | grep '^Inst ' || true)
  count=$(grep -c . <<< "$plan" || true)
  upgrades=$(grep -c '^Inst [^ ]* \[' <<< "$plan" || true)
  bytes=$(apt-get -qq --print-uris "${apt_options[@]}" install "${packages[@]}" 2>/dev/null |
    awk '{ sum += $3 } END { print sum + 0 }')
  echo "| $set_name | $count | $upgrades | $(awk -v b="$bytes" 'BEGIN { printf "%.0f MB", b / 1e6 }') |"
done
