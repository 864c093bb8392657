#!/usr/bin/env bash
# Issue #28: five arms tuned cold (PID with gravity compensation), on the motion's
# box (the default with q0) against a full turn, and repeated once (the service's
# bounds cache is per process: a CLI repeat is cold again, so "repeat" here is the
# same command run a second time, which shows the run-to-run spread and that the
# answer is the same). Prints per run: wall time, certified, index, the last
# joint's settling, λ_max / k_c / k_g / k_m and each one's ratio to the best state
# the search found in its domain (value / estimate).
# Usage: cargo build --release && benches/motion_tune.sh [arm ...]
# Environment: GAINTUNE_BIN (default target/release/gaintune) to time another build,
# DOMAINS (default "motion full_turn"), RUNS (default "cold repeat").
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${GAINTUNE_BIN:-target/release/gaintune}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
corpus=tests/fixtures/urdf_corpus/example-robot-data
arms=("${@:-ur5 panda kinova z1 xarm7}")
for arm in ${arms[@]}; do
  case $arm in
    ur5) urdf=tests/fixtures/ur5.urdf; tip=tool0
      q0='[0, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966, -1.5707963267948966, 0]'
      u='[150, 150, 150, 28, 28, 28]'; extra='' ;;
    panda) urdf=tests/fixtures/panda.urdf; tip=panda_link8
      q0='[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]'; u='[87, 87, 87, 87, 12, 12, 12]'; extra='' ;;
    kinova) urdf=$corpus/kinova_description/kinova.urdf; tip=''
      q0='[0, 3.14, 3.14, 0, 3.14, 0]'; u='[40, 80, 40, 20, 20, 20]'; extra='' ;;
    z1) urdf=$corpus/z1_description/z1.urdf; tip=''
      q0='[0, 1.5, -1.5, 0, 0, 0]'; u='[30, 60, 30, 30, 30, 30]'
      extra=', "friction": {"viscous": 0, "coulomb": 0}' ;;
    xarm7) urdf=$corpus/xarm_description/xarm7.urdf; tip=''
      q0='[0, 0, 0, 1.5, 0, 1.5, 0]'; u='[50, 50, 30, 30, 30, 20, 20]'
      extra=', "friction": {"viscous": 0, "coulomb": 0}' ;;
    *) echo "unknown arm $arm" >&2; exit 2 ;;
  esac
  qd=$(python3 -c "import json; print(json.dumps([q + 0.3 for q in json.loads('$q0')]))")
  for domain in ${DOMAINS:-motion full_turn}; do
    f=$tmp/$arm-$domain.json
    echo "{\"robot\": {\"bounds_options\": {\"domain\": \"$domain\"}}, \"controller\": {\"law\": \"pid_gravity_compensation\"}, \"q0\": $q0, \"q_d\": $qd, \"u_max\": $u, \"tuning\": {\"settle_within\": 3, \"max_overshoot\": 0.05}$extra}" > "$f"
    for run in ${RUNS:-cold repeat}; do
      args=(tune --urdf "$urdf")
      [ -n "$tip" ] && args+=(--tip "$tip")
      start=$(date +%s.%N)
      "$bin" "${args[@]}" "$f" > "$tmp/out.json" 2>/dev/null || true
      end=$(date +%s.%N)
      python3 - "$arm" "$domain" "$run" "$start" "$end" "$tmp/out.json" <<'PY'
import json, sys
arm, domain, run, start, end, path = sys.argv[1:]
v = json.load(open(path))
b = v["bounds"]; d = b["detail"]
ratio = lambda q: b[q] / d[q]["estimate"] if d.get(q) and d[q]["estimate"] else float("nan")
m = (v.get("verification") or {}).get("metrics") or {}
settle = m.get("settling_time") or []
last = settle[-1] if settle and settle[-1] is not None else float("nan")
print(f"| {arm} | {domain} | {run} | {float(end) - float(start):.1f} s | {v['certified']} | "
      f"{m.get('index', float('nan')):.4f} | {last:.2f} s | "
      + " | ".join(f"{b[q]:.3g} ({ratio(q):.2f}×)" for q in ["lambda_max", "k_c", "k_g", "k_m"])
      + f" | {','.join(v['reasons']) or '-'} |")
PY
    done
  done
done
