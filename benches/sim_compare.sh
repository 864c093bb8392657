#!/bin/sh
# Simulation throughput of gaintune beside NumPy and SciPy on the same Pelican loop,
# in one run (issue #4). Needs `pip install numpy scipy`.
set -e
cd "$(dirname "$0")/.."
out=$(cargo run --quiet --release --example sim_throughput)
echo "$out"
dt=$(echo "$out" | sed -n 's/^pelican closed-form rk4 dt=\([^:]*\):.*/\1/p')
python3 benches/sim_numpy.py "$dt"
