"""Pinocchio's RNEA, CRBA and ABA on tests/fixtures/arm6.urdf at the state of
benches/dynamics.rs, in ns per call through the Python bindings, beside the cost of
a near-empty binding call (the overhead that the C++ time lies under).

Run: pip install pin && python3 benches/pinocchio_dynamics.py
"""
import timeit

import numpy as np
import pinocchio as pin

model = pin.buildModelFromUrdf("tests/fixtures/arm6.urdf")
data = model.createData()
q = np.array([0.3, -0.7, 1.1, 0.4, -0.9, 0.2])
v = np.array([0.5, -0.2, 0.8, -1.0, 0.3, 0.6])
a = np.array([1.0, 0.5, -0.5, 0.2, -0.3, 0.9])
tau = np.array([10.0, -5.0, 3.0, 1.0, -0.5, 0.2])

cases = {
    "rnea": lambda: pin.rnea(model, data, q, v, a),
    "crba": lambda: pin.crba(model, data, q),
    "aba": lambda: pin.aba(model, data, q, v, tau),
    "binding overhead (pin.neutral)": lambda: pin.neutral(model),
}
print(f"pinocchio {pin.__version__}, numpy {np.__version__}")
for name, f in cases.items():
    n = 200_000
    best = min(timeit.repeat(f, number=n, repeat=5)) / n
    print(f"{name:32s} {best * 1e9:8.0f} ns/call")
