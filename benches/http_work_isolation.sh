#!/bin/sh
# Issue #26 items 4-5: does work stay behind the slots? GET /healthz latency while
# 32 clients post a 64-joint `check` on given bounds (Kasac's law, gains that fail,
# so the nearest-gains QP runs: tens of ms each), and a `tune` of the UR5 on
# recorded bounds under --work-time-limit 0.5 (wall time of the answer, and how many
# candidates the tuner evaluated). Release build; server and load on the same cores.
# Usage: benches/http_work_isolation.sh [seconds] [clients] [binary]
set -e
cd "$(dirname "$0")/.."
secs=${1:-10}
clients=${2:-32}
bin=${3:-target/release/gaintune}
[ "$#" -ge 3 ] || cargo build --quiet --release --bin gaintune
port=18934
tmp=$(mktemp -d)
"$bin" serve --addr 127.0.0.1:$port --work-time-limit 0.5 2>/dev/null &
pid=$!
trap 'kill $pid 2>/dev/null; rm -rf "$tmp"' EXIT
sleep 1
url=http://127.0.0.1:$port
python3 - "$tmp" <<'PY'
import json, sys
tmp = sys.argv[1]
kd = [5 + 0.1 * i for i in range(64)]
ki = [2000 - i for i in range(64)]
check = {"robot": {"bounds": {"dof": 64, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}},
         "controller": {"law": "saturated_pid", "kp": 2000, "kd": kd, "ki": ki},
         "q_d": 0.5, "required_margin": 0.1}
json.dump(check, open(f"{tmp}/check64.json", "w"))
urdf = open("tests/fixtures/ur5.urdf").read()
json.dump({"robot": {"urdf": urdf, "tip": "tool0",
                     "bounds_options": {"max_boxes": 100, "time_limit": 5}}},
          open(f"{tmp}/bounds.json", "w"))
PY
echo "== quiet: GET /healthz"
python3 benches/healthz_under_load.py "$url" /v1/check "$tmp/check64.json" 0 3
echo "== GET /healthz while $clients clients post the 64-joint check ($secs s)"
python3 benches/healthz_under_load.py "$url" /v1/check "$tmp/check64.json" "$clients" "$secs"
echo "== POST /v1/tune, UR5 on recorded bounds, --work-time-limit 0.5"
# The bounds through the CLI (no limit), recorded into the tune request.
"$bin" bounds "$tmp/bounds.json" >"$tmp/bounds_out.json"
python3 - "$tmp" <<'PY'
import json, sys
tmp = sys.argv[1]
b = json.load(open(f"{tmp}/bounds_out.json"))
tune = json.load(open("examples/tune_ur5_pid.json"))
recorded = {k: b[k] for k in ["lambda_max", "lambda_min", "k_c", "k_g", "k_m"]}
recorded.update(dof=6, model_hash=b["detail"]["model_hash"])
tune["robot"] = {"urdf": open("tests/fixtures/ur5.urdf").read(), "tip": "tool0", "bounds": recorded}
json.dump(tune, open(f"{tmp}/tune.json", "w"))
PY
for _ in 1 2 3; do
  curl -s -o "$tmp/tune_out.json" -w "%{http_code} %{time_total} s, " -H 'Content-Type: application/json' \
    --data-binary @"$tmp/tune.json" "$url/v1/tune"
  python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); print(len(d.get("tuning", {}).get("candidates", [])), "candidates")' "$tmp/tune_out.json"
done
echo "== /metrics"
curl -s "$url/metrics" | grep -E '^gaintune_(work_(queue_depth|running|cancelled_total)|requests_total\{route="/v1/tune")'
