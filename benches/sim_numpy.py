"""The Pelican closed loop of examples/sim_throughput.rs (Kasac's saturated PID,
case-1 gains, q_d = (pi/4, pi/3), 5 s) in NumPy: a fixed-step RK4 at the same step,
and SciPy's solve_ivp (RK45, rtol 1e-8, atol 1e-10), in simulated s per wall s.
Run by benches/sim_compare.sh with the step gaintune chose as argv[1]."""
import math
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

l1, lc1, lc2, m1, m2, I1, I2, g = 0.26, 0.0983, 0.0229, 6.5225, 2.0458, 0.1213, 0.0116, 9.81
KP, KD, KI, S = 500.0, 37.4, 921.4, 0.5
QD = np.array([math.pi / 4, math.pi / 3])


def f(t, x):
    q, qd, nu = x[0:2], x[2:4], x[4:6]
    e = q - QD
    s = S * np.tanh(e / S)
    u = -KP * e - KD * qd - KI * nu
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    m11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2
    m12 = m2 * (lc2**2 + l1 * lc2 * c2) + I2
    m22 = m2 * lc2**2 + I2
    h = -m2 * l1 * lc2 * s2
    cqd = np.array([h * (2 * qd[0] * qd[1] + qd[1] ** 2), -h * qd[0] ** 2])
    a, b = (m1 * lc1 + m2 * l1) * g, m2 * lc2 * g
    grav = np.array([a * math.sin(q[0]) + b * math.sin(q[0] + q[1]), b * math.sin(q[0] + q[1])])
    qdd = np.linalg.solve(np.array([[m11, m12], [m12, m22]]), u - cqd - grav)
    return np.concatenate([qd, qdd, s, [e @ s, qd @ qd]])


def rk4(dt, T):
    x = np.zeros(8)
    t = 0.0
    while t < T - 1e-15:
        h = min(dt, T - t)
        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
    return x


dt = float(sys.argv[1])
T = 5.0
t0 = time.perf_counter()
rk4(dt, T)
w = time.perf_counter() - t0
print(f"numpy rk4 dt={dt:.3e}: {T / w:.2f} simulated s per wall s")
t0 = time.perf_counter()
sol = solve_ivp(f, (0, T), np.zeros(8), method="RK45", rtol=1e-8, atol=1e-10)
w = time.perf_counter() - t0
print(f"scipy solve_ivp RK45 rtol 1e-8: {T / w:.2f} simulated s per wall s ({sol.t.size - 1} steps)")
