#!/usr/bin/env bash
# The answers to a corpus of requests, timing fields stripped, one file each, for
# checking that a change which should only remove work (a faster kernel, a
# refactor: issue #29) changes no answer: run it before and after, then
# `diff -r BEFORE AFTER`. The corpus: every examples/*.json (the command from its
# name), the README's UR5 tune on the motion's box at 0.3 rad, and the Panda's and
# Z1's full-turn bounds (about 35 s on 2 cores).
# Usage: cargo build --release && benches/answer_corpus.sh OUTDIR
# Environment: GAINTUNE_BIN (default target/release/gaintune) to answer with another build.
set -uo pipefail
out=$(realpath -m "${1:?usage: benches/answer_corpus.sh OUTDIR}")
mkdir -p "$out"
cd "$(dirname "$0")/.."
bin=${GAINTUNE_BIN:-target/release/gaintune}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
strip() {
  python3 -c '
import json, sys
text = sys.stdin.read()
try:
    v = json.loads(text)
except ValueError:
    print(text)
    sys.exit()
def s(x):
    if isinstance(x, dict):
        return {k: s(y) for k, y in x.items() if k not in ("elapsed_s", "wall_time_s", "from_cache")}
    if isinstance(x, list):
        return [s(y) for y in x]
    return x
print(json.dumps(s(v), sort_keys=True, indent=0))'
}
cat > "$tmp/ur5.json" <<'JSON'
{"robot": {"bounds_options": {"domain": "motion"}}, "controller": {"law": "pid_gravity_compensation"}, "q0": [0, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966, -1.5707963267948966, 0], "q_d": [0.3, -1.27, 1.87, -1.27, -1.27, 0.3], "u_max": [150, 150, 150, 28, 28, 28], "tuning": {"settle_within": 3, "max_overshoot": 0.05}}
JSON
"$bin" tune --urdf tests/fixtures/ur5.urdf --tip tool0 "$tmp/ur5.json" 2>&1 | grep -v '^gaintune: working' | strip > "$out/ur5_tune.json"
echo '{"robot": {"bounds_options": {"domain": "full_turn"}}}' > "$tmp/full_turn.json"
"$bin" bounds --urdf tests/fixtures/panda.urdf --tip panda_link8 "$tmp/full_turn.json" 2>&1 | grep -v '^gaintune: working' | strip > "$out/panda_bounds.json"
"$bin" bounds --urdf tests/fixtures/urdf_corpus/example-robot-data/z1_description/z1.urdf "$tmp/full_turn.json" 2>&1 | grep -v '^gaintune: working' | strip > "$out/z1_bounds.json"
for f in examples/*.json; do
  name=$(basename "$f" .json)
  case $name in
    tune_*|kasac_*) command=tune ;; check_*) command=check ;;
    simulate_*) command=simulate ;; bounds_*) command=bounds ;; *) continue ;;
  esac
  extra=()
  case $name in *ur5*) extra=(--urdf tests/fixtures/ur5.urdf --tip tool0) ;; esac
  "$bin" "$command" "${extra[@]}" "$f" 2>&1 | grep -v '^gaintune: working' | strip > "$out/example_$name.json"
done
ls "$out" | wc -l
