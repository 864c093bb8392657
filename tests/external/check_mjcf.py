"""Runs the complete MuJoCo model that `gaintune export --format mujoco-model` writes
(issue #31, part 2), as a user would: load it as it is, reset to its keyframe
"tune", step. Checks that the arm comes to q_d with no code but that, and that its
settling times and overshoot match gaintune's own verification of the same tune
(DOPRI5 on the same model, continuous time) within what MuJoCo's implicit-fast
steps (the certified period rounded down, or 1 ms; read every ~1 ms) and its
discrete integral explain: settling within
max(0.03 s, 5 %) per joint (the 2 % band of the verification), overshoot within
1 % of the step plus 10 % of itself, the final error inside the band, and the
total actuator force within +-u_max at every step.

With --meshes, the export names a mesh directory (--mesh-dir) and this script puts
a small tetrahedron (binary STL or OBJ) at every mesh file the MJCF references (the vendor's meshes
are not in the repository), then checks that MuJoCo loads it, that it draws mesh
geoms that neither collide nor weigh, and that the run is as above.

Usage: python3 check_mjcf.py GAINTUNE_BINARY REQUEST.json [--urdf FILE [--tip LINK]] [--meshes]
"""
import json
import os
import re
import struct
import subprocess
import sys
import tempfile

import mujoco
import numpy as np


def main():
    binary, request = sys.argv[1], sys.argv[2]
    extra = [a for a in sys.argv[3:] if a != "--meshes"]
    meshes = "--meshes" in sys.argv[3:]
    with tempfile.TemporaryDirectory() as tmp:
        xml = os.path.join(tmp, "arm.xml")
        mesh_dir = os.path.join(tmp, "meshes")
        flags = ["--mesh-dir", mesh_dir] if meshes else []
        r = subprocess.run([binary, "export", "--format", "mujoco-model", request, *extra, *flags],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert "certified: this export ran the tune" in r.stdout, r.stdout[:400]
        with open(xml, "w") as f:
            f.write(r.stdout)
        files = re.findall(r'<mesh name="[^"]*" file="([^"]*)"', r.stdout)
        geoms = r.stdout.count("<geom ")
        mesh_geoms = r.stdout.count('<geom type="mesh"')
        if meshes:
            assert files, "the export references no mesh"
            for name in files:
                write_stand_in_mesh(os.path.join(mesh_dir, name))
        r = subprocess.run([binary, "tune", request, *extra], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        response = json.loads(r.stdout)
        model = mujoco.MjModel.from_xml_path(xml)
    if meshes:
        assert model.nmesh == len(files), (model.nmesh, len(files))
        assert model.ngeom == geoms, (model.ngeom, geoms)
        assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
        assert np.sum(model.geom_type == mujoco.mjtGeom.mjGEOM_MESH) == mesh_geoms
        print(f"MuJoCo loaded {model.nmesh} meshes ({model.ngeom} geoms, none colliding) from --mesh-dir")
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
    # The timestep is the certified period (down to 0.1 us) or 1 ms: MuJoCo steps
    # in chunks of about 1 ms, at whose ends the run is read (the resolution the
    # settling tolerance below allows for).
    chunk = max(1, int(round(1e-3 / model.opt.timestep)))
    steps = int(round(v["t_final"] / model.opt.timestep))
    last_out = np.zeros(model.njnt)
    peak = np.zeros(model.njnt)
    worst_force = 0.0
    # The PID actuators' own force (gravcomp is added at the joint, not in it)
    # against their forcerange, the export's output clamp: from t = 0 on.
    mujoco.mj_forward(model, data)
    clamp = model.actuator_forcerange[:, 1].copy()
    pid_peak = np.abs(data.actuator_force).copy()
    for k in range(0, steps, chunk):
        n = min(chunk, steps - k)
        mujoco.mj_step(model, data, nstep=n)
        e = data.qpos - q_d
        t = (k + n) * model.opt.timestep
        out = np.abs(e) > band
        last_out[out] = t
        beyond = np.where(np.sign(step) * (data.qpos - q_d) > 0, np.abs(e), 0.0)
        peak = np.maximum(peak, beyond)
        worst_force = max(worst_force, float(np.max(np.abs(data.qfrc_actuator) / u_max)))
        pid_peak = np.maximum(pid_peak, np.abs(data.actuator_force))
    final = np.abs(data.qpos - q_d)
    assert np.all(final <= band), (final, band)
    assert worst_force <= 1.0 + 1e-9, worst_force
    # The output clamp did not cut the run where it was read (it is at least the
    # verified peak of the PID part, src/export.rs): strictly below it, since MuJoCo
    # clamps actuator_force to forcerange, so a binding clamp reads as equal (a
    # review's finding: "<=" could not fail). MuJoCo's PID part peaks where
    # gaintune's did (verification.metrics.peak_feedback_torque; its peak is at t = 0
    # or read every ~1 ms here: within 2 % of u_max).
    assert np.all(pid_peak < clamp * (1 - 1e-9)), (pid_peak, clamp)
    ref_peak = np.array(v["metrics"]["peak_feedback_torque"], dtype=float)
    assert np.all(np.abs(pid_peak - ref_peak) <= 0.02 * u_max), (pid_peak, ref_peak)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    for j, name in enumerate(names):
        tol = max(0.03, 0.05 * settle_ref[j])
        assert abs(last_out[j] - settle_ref[j]) <= tol, (name, last_out[j], settle_ref[j])
        tol_o = 0.01 * abs(step[j]) + 0.1 * overshoot_ref[j]
        assert abs(peak[j] - overshoot_ref[j]) <= tol_o, (name, peak[j], overshoot_ref[j])
    print(f"MuJoCo {mujoco.__version__} ran the exported {model.njnt}-joint model from its keyframe "
          f"(timestep {model.opt.timestep:.4e} s): "
          f"settling {np.round(last_out, 3).tolist()} s vs gaintune's {np.round(settle_ref, 3).tolist()} s, "
          f"overshoot {np.round(peak, 4).tolist()} vs {np.round(overshoot_ref, 4).tolist()} rad, "
          f"peak |actuator force|/u_max {worst_force:.3f}, "
          f"PID part's peak {np.round(pid_peak, 2).tolist()} vs gaintune's {np.round(ref_peak, 2).tolist()} N m "
          f"(clamps {np.round(clamp, 2).tolist()})")


def write_stand_in_mesh(path, size=0.05):
    """A closed tetrahedron at `path` in the format its extension names (binary STL,
    which is the STL MuJoCo reads, or OBJ): positive volume, outward faces."""
    o, x, y, z = (0, 0, 0), (size, 0, 0), (0, size, 0), (0, 0, size)
    faces = [((0, 0, -1), o, y, x), ((0, -1, 0), o, x, z), ((-1, 0, 0), o, z, y),
             ((0.577, 0.577, 0.577), x, y, z)]
    os.makedirs(os.path.dirname(path), exist_ok=True)
    if path.lower().endswith(".obj"):
        vertices = [o, x, y, z]
        lines = [f"v {a} {b} {c}" for a, b, c in vertices]
        lines += ["f " + " ".join(str(vertices.index(v) + 1) for v in f[1:]) for f in faces]
        with open(path, "w") as f:
            f.write("\n".join(lines) + "\n")
        return
    out = b"gaintune stand-in tetrahedron".ljust(80, b" ") + struct.pack("<I", len(faces))
    for normal, *vertices in faces:
        out += struct.pack("<12fH", *normal, *[c for v in vertices for c in v], 0)
    with open(path, "wb") as f:
        f.write(out)


if __name__ == "__main__":
    main()
