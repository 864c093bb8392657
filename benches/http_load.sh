#!/bin/sh
# Throughput and latency of POST /v1/tune (Kasac case 1, bounds input) beside a
# trivial JSON echo route and GET /healthz of the same server, measured in the same run with wrk
# (Debian package wrk). Usage: benches/http_load.sh [seconds] [connections] [binary]
# (with a binary, e.g. an older build, nothing is built).
set -e
cd "$(dirname "$0")/.."
secs=${1:-10}
conns=${2:-16}
bin=${3:-target/release/gaintune}
[ "$#" -ge 3 ] || cargo build --quiet --release --bin gaintune
port=18932
"$bin" serve --addr 127.0.0.1:$port --echo-route --max-queue 4096 2>/dev/null &
pid=$!
trap 'kill $pid 2>/dev/null' EXIT
sleep 1
lua=$(mktemp --suffix .lua)
body=$(python3 -c 'import json,sys; print(json.dumps(json.dumps(json.load(open("examples/kasac_case1.json")))))')
cat >"$lua" <<LUA
wrk.method = "POST"
wrk.body = $body
wrk.headers["Content-Type"] = "application/json"
LUA
echo "== GET /healthz ($conns connections, $secs s, 2 threads)"
wrk -t2 -c"$conns" -d"${secs}s" --latency "http://127.0.0.1:$port/healthz" | grep -E "Requests/sec|50%|99%|Non-2xx|Socket errors|requests in"
for route in /v1/echo /v1/tune; do
  echo "== POST $route ($conns connections, $secs s, 2 threads)"
  wrk -t2 -c"$conns" -d"${secs}s" --latency -s "$lua" "http://127.0.0.1:$port$route" | grep -E "Requests/sec|50%|99%|Non-2xx|Socket errors|requests in"
done
