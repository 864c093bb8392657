"""Checks `gaintune export` output with the tools that read it (issue #13), run by
.ci/run after the build (needs `pip install mujoco pyyaml`):

- the ros2_control YAML parses (PyYAML) and each joint's block has exactly the keys
  control_toolbox's PidROS reads, with the response's gains;
- the MuJoCo actuators load in MuJoCo, included in a chain whose joints carry the
  URDF's names, and the compiled model holds the exported gains: position/pid kp
  and kv as biasprm [0, -kp, -kv], pid ki as gainprm[0], imax as dynprm[0], the
  force range.

Usage: python3 check_exports.py GAINTUNE_BINARY RESPONSE.json
"""
import json
import math
import os
import subprocess
import sys
import tempfile

import mujoco
import yaml

KEYS = {"p", "i", "d", "i_clamp_max", "i_clamp_min", "u_clamp_max", "u_clamp_min",
        "saturation", "antiwindup_strategy", "tracking_time_constant", "error_deadband"}


def export(binary, response, fmt):
    return subprocess.run([binary, "export", "--format", fmt, response], check=True,
                          capture_output=True, text=True).stdout


def close(a, b):
    return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12)


def main():
    binary, response_path = sys.argv[1], sys.argv[2]
    response = json.load(open(response_path))
    joints = response["bounds"]["detail"]["joints"]
    g = response["gains"]
    pid = response["law"] == "pid_gravity_compensation"
    clamp = [max(u - gm, 0.0) for u, gm in zip(response["tuning"]["u_max"],
                                               response["tuning"]["gravity_torque_max"])]

    doc = yaml.safe_load(export(binary, response_path, "ros2-control"))
    params = doc["gaintune_pid_controller"]["ros__parameters"]
    assert params["dof_names"] == joints, params["dof_names"]
    assert params["command_interface"] == "effort"
    assert params["reference_and_state_interfaces"] == ["position", "velocity"]
    for k, name in enumerate(joints):
        block = params["gains"][name]
        assert set(block) == KEYS, sorted(block)
        assert close(block["p"], g["kp"][k]) and close(block["d"], g["kd"][k])
        assert close(block["i"], g["ki"][k] if pid else 0.0)
        assert close(block["u_clamp_max"], clamp[k]) and close(block["u_clamp_min"], -clamp[k])
        assert block["antiwindup_strategy"] == ("back_calculation" if pid else "none")
        if pid:
            assert close(block["tracking_time_constant"], math.sqrt(g["kd"][k] / g["ki"][k]))

    with tempfile.TemporaryDirectory() as tmp:
        with open(os.path.join(tmp, "actuators.xml"), "w") as f:
            f.write(export(binary, response_path, "mujoco"))
        bodies = ""
        for name in reversed(joints):
            bodies = (f'<body pos="0 0 0.1"><joint name="{name}" type="hinge" axis="0 1 0"/>'
                      f'<geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.02" mass="1"/>{bodies}</body>')
        with open(os.path.join(tmp, "robot.xml"), "w") as f:
            f.write(f'<mujoco><include file="actuators.xml"/><worldbody>{bodies}</worldbody></mujoco>')
        model = mujoco.MjModel.from_xml_path(os.path.join(tmp, "robot.xml"))
    # A pid actuator has two controls (position and velocity targets), a position one.
    assert model.nu == (2 if pid else 1) * len(joints), model.nu
    for k, name in enumerate(joints):
        a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"gaintune_{name}")
        assert a >= 0, name
        assert model.actuator_trnid[a][0] == mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        bias = model.actuator_biasprm[a]
        assert close(-bias[1], g["kp"][k]) and close(-bias[2], g["kd"][k]), bias[:3]
        assert close(model.actuator_forcerange[a][1], clamp[k]), model.actuator_forcerange[a]
        if pid:
            assert close(model.actuator_gainprm[a][0], g["ki"][k]), model.actuator_gainprm[a][:3]
            assert close(model.actuator_dynprm[a][0], clamp[k] / g["ki"][k]), model.actuator_dynprm[a][:3]
    print(f"exports: {len(joints)} joints, ros2_control YAML and MuJoCo {mujoco.__version__} actuators check")


if __name__ == "__main__":
    main()
