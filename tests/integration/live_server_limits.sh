#!/usr/bin/env bash
# The live view's HTTP server under hostile requests (qcar watch --serve), on
# 127.0.0.1, each request bounded by curl's --max-time:
#   - a Host that is not this server's is refused (403: DNS rebinding),
#     --allow-host adds one;
#   - a body is refused before it is read (413), and the process stays small;
#   - OPTIONS and TRACE are 405, a multi-part Range 416, ?since=%00 400;
#   - made-up run names take none of the followed-run slots (404);
#   - with eight slow clients (a header line every 0.5 s, never done),
#     SIGINT ends the watcher within 1 s.
#   live_server_limits.sh BIN_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
bin=$1 work=$3
command -v curl > /dev/null || { echo "SKIP: curl is not installed (bash deploy/install-deps.sh test)"; exit 77; }
rm -rf "$work" && mkdir -p "$work"
status=0
fail() { echo "FAIL: $*"; status=1; }
pids=()
trap 'for p in "${pids[@]}"; do kill -KILL "$p" 2> /dev/null || true; done' EXIT
url_of() {
  for _ in $(seq 100); do
    grep -q ' at http' "$1" 2> /dev/null && { grep -o 'http://[^ ]*' "$1" | head -1; return; }
    sleep 0.1
  done
  echo "FAIL: no URL in $1: $(cat "$1")" >&2; return 1
}
code() { curl -s -o /dev/null -w '%{http_code}' --max-time 5 "$@" || true; }

"$bin/qcar" watch --run "limits-$$" --serve 127.0.0.1:0 --allow-host qcar-lab.example --timeout 60 \
  > "$work/one.log" 2>&1 & one=$!; pids+=("$one")
"$bin/qcar" watch --serve 127.0.0.1:0 > "$work/list.log" 2>&1 & list=$!; pids+=("$list")
url=$(url_of "$work/one.log") list_url=$(url_of "$work/list.log")
port=${url##*:}; port=${port%/}

[ "$(code "${url}api/state")" = 200 ] || fail "GET /api/state by 127.0.0.1 is not 200"
[ "$(code -H "Host: localhost:$port" "${url}api/state")" = 200 ] || fail "Host localhost is not served"
[ "$(code -H "Host: attacker.example:$port" "${url}api/state")" = 403 ] || fail "a rebinding Host was served"
[ "$(code -H "Host: 127.0.0.1:1" "${url}api/state")" = 403 ] || fail "a Host with another port was served"
[ "$(code -H "Host: qcar-lab.example:$port" "${url}api/state")" = 200 ] || fail "--allow-host's name is not served"
curl -s --max-time 5 -H "Host: attacker.example:$port" "${url}" | grep -q "is not this server's" ||
  fail "the 403 does not say why"

# A 400 MiB body announced: refused from its headers, without reading it.
started=$EPOCHREALTIME
head -c 419430400 /dev/zero | curl -s -o /dev/null -w '%{http_code}' --max-time 10 -X POST \
  -H 'Content-Type: application/octet-stream' --data-binary @- "${url}api/state" > "$work/post.code" || true
[ "$(cat "$work/post.code")" = 413 ] || [ "$(cat "$work/post.code")" = 405 ] ||
  fail "a 400 MiB POST got $(cat "$work/post.code"), not 413 or 405"
rss_kb=$(awk '/VmRSS/ { print $2 }' "/proc/$one/status")
[ "$rss_kb" -lt 102400 ] || fail "after a 400 MiB POST the watcher holds $rss_kb kB"
echo "ok: a 400 MiB POST: $(cat "$work/post.code") in $(python3 -c "print(f'{$EPOCHREALTIME - $started:.2f}')") s, RSS $rss_kb kB"

for method in OPTIONS TRACE PUT DELETE; do
  [ "$(code -X "$method" "${url}api/state")" = 405 ] || fail "$method is not 405"
done
[ "$(code -H 'Range: bytes=0-1,2-3,4-5' "${url}dygraph.min.js")" = 416 ] || fail "a multi-part Range is not 416"
[ "$(code -H 'Range: bytes=0-9' "${url}dygraph.min.js")" = 206 ] || fail "a single Range is not 206"
[ "$(code "${url}api/buckets?since=%00")" = 400 ] || fail "?since=%00 is not 400"
[ "$(code "${url}api/buckets?since=0")" = 200 ] || fail "?since=0 is not 200"

# Made-up names: 404 each, and the slots stay free for a real run.
for i in $(seq 12); do
  c=$(code "${list_url}api/state?run=made-up-$i")
  [ "$c" = 404 ] || fail "made-up run $i: $c, not 404"
done
curl -s --max-time 5 "${list_url}api/runs" | grep -q "made-up" && fail "a made-up run is listed"

# Eight slow clients, each sending a header line every 0.5 s and never
# ending its request: SIGINT still ends the watcher within 1 s.
slow_client() {
  python3 - "$port" << 'PY' &
import socket, sys, time
s = socket.create_connection(("127.0.0.1", int(sys.argv[1])))
s.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n")
for i in range(120):
    time.sleep(0.5)
    try:
        s.sendall(b"X-Slow-%d: 1\r\n" % i)
    except OSError:
        break
PY
  pids+=($!)
}
for _ in $(seq 8); do slow_client; done
sleep 1
started=$EPOCHREALTIME
kill -INT "$one"
wait "$one" 2> /dev/null || true
took=$(python3 -c "print(f'{$EPOCHREALTIME - $started:.2f}')")
python3 -c "import sys; sys.exit(0 if $took < 1.0 else 1)" || fail "with 8 slow clients SIGINT ended the watcher after $took s"
echo "ok: with 8 slow clients SIGINT ends the watcher in $took s"
kill -INT "$list"
wait "$list" 2> /dev/null || true
[ "$status" = 0 ] && echo "PASS: the live view's server refuses hostile requests, bounded"
exit "$status"
