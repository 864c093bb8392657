#!/bin/sh
# Batch throughput (issue #13): 10,000 `tune` requests on given bounds and 1,000
# model tunes with verification (the Pelican preset, K_P from u_max by (57)), each at
# --jobs 1 and --jobs 2. Writes the request files under $TMPDIR, prints jobs/s.
set -e
cd "$(dirname "$0")/.."
cargo build --quiet --release
bin=target/release/gaintune
dir=${TMPDIR:-/tmp}/gaintune-batch-bench
rm -rf "$dir"; mkdir -p "$dir/bounds" "$dir/model"
python3 - "$dir" <<'PY'
import json, sys
d = sys.argv[1]
for i in range(10000):
    req = {"kind": "tune", "robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}},
           "controller": {"kp": 300 + i * 0.05}, "q_d": [0.7853981633974483, 1.0471975511965976]}
    json.dump(req, open(f"{d}/bounds/{i:05}.json", "w"))
for i in range(1000):
    req = {"kind": "tune", "robot": {"preset": "pelican"}, "controller": {"s_max": 0.5},
           "q_d": [0.3 + i * 1e-4, 0.1], "u_max": [150, 15]}
    json.dump(req, open(f"{d}/model/{i:04}.json", "w"))
PY
for set in bounds model; do
  n=$(ls "$dir/$set" | wc -l)
  for jobs in 1 2; do
    start=$(date +%s.%N)
    "$bin" batch "$dir/$set" --jobs "$jobs" --out /dev/null --fail-on never >/dev/null
    end=$(date +%s.%N)
    python3 -c "print(f'$set: $n jobs, --jobs $jobs: {($end-$start):.2f} s, {$n/($end-$start):.0f} jobs/s')"
  done
done
