#!/usr/bin/env bash
# libqcar-participant's ABI: the SONAME carries the major version of
# qcar/participant.h, and the library exports exactly the functions that
# header declares, under the version node QCAR_PARTICIPANT_<major>: no C++
# symbol of the code linked into it leaks out.
#   participant_abi.sh LIBRARY HEADER
set -euo pipefail
lib=$1 header=$2
major=$(sed -n 's/^#define QCAR_PARTICIPANT_VERSION_MAJOR \([0-9]*\)$/\1/p' "$header")
[ -n "$major" ] || { echo "FAIL: no QCAR_PARTICIPANT_VERSION_MAJOR in $header"; exit 1; }
soname=$(readelf -d "$lib" | sed -n 's/.*(SONAME).*\[\(.*\)\]/\1/p')
[ "$soname" = "libqcar-participant.so.$major" ] || { echo "FAIL: SONAME '$soname', not libqcar-participant.so.$major"; exit 1; }
echo "ok: SONAME $soname"
declared=$(grep -o '^QCAR_PARTICIPANT_API [^(]*(' "$header" | grep -o '[a-z_0-9]*($' | tr -d '(' | sort)
exported=$(nm -D --defined-only "$lib" | awk '$2 ~ /^[TDBR]$/ {print $3}' | sed 's/@.*//' | sort)
if [ "$declared" != "$exported" ]; then
  echo "FAIL: exported symbols differ from the header's functions (< header, > library):"
  diff <(echo "$declared") <(echo "$exported") || true
  exit 1
fi
versions=$(nm -D --defined-only "$lib" | awk '$2 ~ /^[TDBR]$/ {print $3}' | sed 's/^[^@]*@*//' | sort -u)
[ "$versions" = "QCAR_PARTICIPANT_$major" ] || { echo "FAIL: symbol versions: $versions"; exit 1; }
echo "ok: exports exactly the $(echo "$declared" | wc -l) functions of $(basename "$header"), version QCAR_PARTICIPANT_$major"
