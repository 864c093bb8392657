"""Runs the complete MuJoCo model that `gaintune export --format mujoco-model` writes
(issue #31, part 2), as a user would: load it as it is, reset to its keyframe
"tune", step. Checks that the arm comes to q_d with no code but that, and that its
settling times and overshoot match gaintune's own verification of the same tune
(DOPRI5 on the same model, continuous time) within what MuJoCo's 1 ms
implicit-fast steps and its discrete integral explain: settling within
max(0.03 s, 5 %) per joint (the 2 % band of the verification), overshoot within
1 % of the step plus 10 % of itself, the final error inside the band, and the
total actuator force within +-u_max at every step.

Usage: python3 check_mjcf.py GAINTUNE_BINARY REQUEST.json [--urdf FILE [--tip LINK]]
"""
import json
import os
import subprocess
import sys
import tempfile

import mujoco
import numpy as np


def main():
    binary, request = sys.argv[1], sys.argv[2]
    extra = sys.argv[3:]
    with tempfile.TemporaryDirectory() as tmp:
        xml = os.path.join(tmp, "arm.xml")
        r = subprocess.run([binary, "export", "--format", "mujoco-model", request, *extra],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert "certified: this export ran the tune" in r.stdout, r.stdout[:400]
        with open(xml, "w") as f:
            f.write(r.stdout)
        r = subprocess.run([binary, "tune", request, *extra], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        response = json.loads(r.stdout)
        model = mujoco.MjModel.from_xml_path(xml)
    v = response["verification"]
    band = np.array(v["settle_band"])
    settle_ref = np.array(v["metrics"]["settling_time"], dtype=float)
    overshoot_ref = np.array(v["metrics"]["overshoot"], dtype=float)
    u_max = np.array(response["tuning"]["u_max"])
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "tune")
    assert key == 0, key
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, key)
    q0 = data.qpos.copy()
    pid = model.nu == 2 * model.njnt
    q_d = data.ctrl[0::2].copy() if pid else data.ctrl.copy()
    step = q_d - q0
    steps = int(round(v["t_final"] / model.opt.timestep))
    last_out = np.zeros(model.njnt)
    peak = np.zeros(model.njnt)
    worst_force = 0.0
    for k in range(steps):
        mujoco.mj_step(model, data)
        e = data.qpos - q_d
        t = (k + 1) * model.opt.timestep
        out = np.abs(e) > band
        last_out[out] = t
        beyond = np.where(np.sign(step) * (data.qpos - q_d) > 0, np.abs(e), 0.0)
        peak = np.maximum(peak, beyond)
        worst_force = max(worst_force, float(np.max(np.abs(data.qfrc_actuator) / u_max)))
    final = np.abs(data.qpos - q_d)
    assert np.all(final <= band), (final, band)
    assert worst_force <= 1.0 + 1e-9, worst_force
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    for j, name in enumerate(names):
        tol = max(0.03, 0.05 * settle_ref[j])
        assert abs(last_out[j] - settle_ref[j]) <= tol, (name, last_out[j], settle_ref[j])
        tol_o = 0.01 * abs(step[j]) + 0.1 * overshoot_ref[j]
        assert abs(peak[j] - overshoot_ref[j]) <= tol_o, (name, peak[j], overshoot_ref[j])
    print(f"MuJoCo {mujoco.__version__} ran the exported {model.njnt}-joint model from its keyframe: "
          f"settling {np.round(last_out, 3).tolist()} s vs gaintune's {np.round(settle_ref, 3).tolist()} s, "
          f"overshoot {np.round(peak, 4).tolist()} vs {np.round(overshoot_ref, 4).tolist()} rad, "
          f"peak |actuator force|/u_max {worst_force:.3f}")


if __name__ == "__main__":
    main()
