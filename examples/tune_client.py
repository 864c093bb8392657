"""Tunes Kasac et al.'s Sec. 5 case over the HTTP API, as a tuning script would,
and prints the gains. Start the service first (cargo run --release -- serve), then:
    pip install requests && python3 examples/tune_client.py
Set GAINTUNE_URL for another address, and GAINTUNE_TOKEN if the service needs one.
"""
import math
import os
import sys

import requests

BASE = os.environ.get("GAINTUNE_URL", "http://127.0.0.1:8080")
HEADERS = {}
if os.environ.get("GAINTUNE_TOKEN"):
    HEADERS["Authorization"] = "Bearer " + os.environ["GAINTUNE_TOKEN"]

request = {
    # Kasac et al., Sec. 5: the bounds of their 2-link arm.
    "robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}},
    "controller": {"law": "saturated_pid", "kp": 500, "kp_bar": 0, "sigma_p": 0.5, "s_max": 0.5},
    "q_d": [math.pi / 4, math.pi / 3],
    "tau": 0.01,
}

response = requests.post(f"{BASE}/v1/tune", json=request, headers=HEADERS, timeout=60)
if response.status_code != 200:
    problem = response.json()
    print(f"{response.status_code} {problem['title']}: {problem['detail']}", file=sys.stderr)
    for e in problem.get("errors", []):
        print(f"  {e['pointer']}: {e['detail']}", file=sys.stderr)
    sys.exit(2)
result = response.json()
gains = result["gains"]
print(f"certified: {result['certified']} (bounds: {result['bounds']['method']})")
print(f"K_P = {gains['kp']}")
print(f"K_D = {[round(k, 3) for k in gains['kd']]}   (paper: 37.4)")
print(f"K_I = {[round(k, 3) for k in gains['ki']]}   (paper: 921.4)")
print(f"performance bound Î = {result['performance_bound']:.6f}")
for c in result["stability"]["conditions"]:
    print(f"  {'✓' if c['holds'] else '✗'} {c['id']}: margin {c['margin']:.3f}  ({c['source']})")
sys.exit(0 if result["certified"] else 1)
