#!/bin/sh
# Throughput and latency of POST /v1/tune (given bounds) and of a
# model route (POST /v1/tune on the kasac_2r preset: sound bounds and a verification
# on the blocking pool) while an abort storm runs: clients that send 30-second
# bounds requests and hang up after 200 ms. Afterwards the work queue must be back
# to 0. Usage: benches/http_abort_storm.sh [seconds] [connections] [storm clients]
# Needs wrk and curl (Debian packages).
set -e
cd "$(dirname "$0")/.."
secs=${1:-10}
conns=${2:-16}
storm=${3:-4}
cargo build --quiet --release --bin gaintune
port=18933
./target/release/gaintune serve --addr 127.0.0.1:$port --max-queue 4096 2>/dev/null &
pid=$!
trap 'kill $pid 2>/dev/null' EXIT
sleep 1
url=http://127.0.0.1:$port
long='{"robot": {"preset": "stanford_arm_3", "bounds_options": {"time_limit": 30, "tolerance": 0.0001}}}'
lua() {
  f=$(mktemp --suffix .lua)
  body=$(python3 -c 'import json,sys; print(json.dumps(json.dumps(json.load(open(sys.argv[1])))))' "$1")
  printf 'wrk.method = "POST"\nwrk.body = %s\nwrk.headers["Content-Type"] = "application/json"\n' "$body" >"$f"
  echo "$f"
}
run() { # route file label
  echo "== $3 ($conns connections, $secs s, 2 threads)"
  wrk -t2 -c"$conns" -d"${secs}s" --latency -s "$(lua "$2")" "$url$1" | grep -E "Requests/sec|50%|99%|Non-2xx|Socket errors|requests in"
}
storm_loop() {
  end=$(( $(date +%s) + secs + 1 ))
  while [ "$(date +%s)" -lt "$end" ]; do
    curl -s -o /dev/null --max-time 0.2 -H 'Content-Type: application/json' -d "$long" "$url/v1/bounds" || true
  done
}
for phase in quiet storm; do
  for case in "/v1/tune examples/kasac_case1.json tune-given-bounds" "/v1/tune examples/tune_kasac_2r_preset.json tune-model-preset"; do
    set -- $case
    if [ $phase = storm ]; then
      i=0; while [ $i -lt "$storm" ]; do storm_loop & i=$((i + 1)); done
    fi
    run "$1" "$2" "$3, $phase"
    wait_pids=$(jobs -p | grep -v "^$pid$" || true)
    [ -z "$wait_pids" ] || wait $wait_pids 2>/dev/null || true
  done
done
sleep 1
echo "== after the storm"
curl -s "$url/metrics" | grep -E "^gaintune_work_(queue_depth|running|cancelled_total)"
curl -s -o /dev/null -w "readyz %{http_code}\n" "$url/readyz"
