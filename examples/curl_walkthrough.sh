#!/bin/sh
# A walk through the HTTP API with curl. Start the service first:
#   cargo run --release -- serve            (listens on 127.0.0.1:8080)
# then run this script from the project root: sh examples/curl_walkthrough.sh
set -e
base=${GAINTUNE_URL:-http://127.0.0.1:8080}
json='Content-Type: application/json'

echo "== alive?"
curl -s "$base/healthz"; echo

echo "== readiness (503 while the work queue is full)"
curl -s "$base/readyz"; echo

echo "== the built-in robots (names, parameters, sources)"
curl -s "$base/v1/presets" | head -c 400; echo " ..."

echo "== tune Kasac et al.'s case 1 (bounds given): certified, K_D ≈ 37.8, K_I ≈ 916"
curl -s -H "$json" --data @examples/kasac_case1.json "$base/v1/tune" | head -c 400; echo " ..."

echo "== check gains that fail eq. (34): the nearest certified K_D, K_I come back"
curl -s -H "$json" --data @examples/check_failing.json "$base/v1/check" | head -c 400; echo " ..."

echo "== sound bounds of the Pelican (about 0.3 s)"
curl -s -H "$json" --data @examples/bounds_pelican.json "$base/v1/bounds" | head -c 400; echo " ..."

echo "== simulate the tuned gains on the Kasac-consistent arm"
curl -s -H "$json" --data @examples/simulate_kasac_2r.json "$base/v1/simulate" | head -c 400; echo " ..."

echo "== an invalid request: 422, application/problem+json, one pointer per field"
curl -s -i -H "$json" --data '{"robot":{"bounds":{"dof":2,"lambda_max":-1,"k_c":0.7,"k_g":75.46}},"controller":{"kp":500},"q_d":[0.7,1]}' "$base/v1/tune"; echo

echo "== metrics (Prometheus text)"
curl -s "$base/metrics" | head -n 8
echo "== the API document: $base/openapi.json; the docs page: $base/docs/"
