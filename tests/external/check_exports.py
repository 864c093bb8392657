"""Checks `gaintune export` output with the tools that read it (issues #13, #26), run
by .ci/exports after the build (needs `pip install mujoco pyyaml`):

- the ros2_control YAML parses (PyYAML) and each joint's block has exactly the keys
  control_toolbox's PidROS reads, with the response's gains;
- the MuJoCo actuators load in MuJoCo, included in a chain whose joints carry the
  URDF's names, and the compiled model holds the exported gains: position/pid kp
  and kv as biasprm [0, -kp, -kv], pid ki as gainprm[0], imax as dynprm[0], the
  force range;
- the labels: the saved response is exported "as given", never "certified"; the
  request (when given) is run by the export and labelled "certified", with the same
  gains as the response;
- joint names with every character of the safe set (A-Z a-z 0-9 _ - . /) read back
  as the same YAML key and MuJoCo joint;
- edited copies of the response (the attacks of issue #26) are refused with exit
  status 2 and the pointer on stderr, and write nothing.

Usage: python3 check_exports.py GAINTUNE_BINARY RESPONSE.json [REQUEST.json]
(RESPONSE the output of `gaintune tune REQUEST.json`).
"""
import copy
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
AS_GIVEN = "as given: certificate not recomputed by this export; re-checked:"
CERTIFIED = "certified: this export ran the tune and its certificate holds"


def run(binary, path, fmt):
    return subprocess.run([binary, "export", "--format", fmt, path],
                          capture_output=True, text=True)


def export(binary, path, fmt):
    r = run(binary, path, fmt)
    assert r.returncode == 0, (path, fmt, r.stderr)
    return r.stdout


def close(a, b):
    return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12)


def integral_clamp(response, certified, clamp):
    """The integral clamp a certified export writes (issue #31, part 4): the larger of
    the integral's bounds on the continuous set and on the sampled loop's, or
    whichever the certificate has (a full-turn one has only the sampled one); else
    the headroom u_max - G."""
    stability = response["stability"]
    integral = (stability.get("torque_on_set") or {}).get("integral")
    sampled = (stability.get("sampled_data") or {}).get("integral_bound")
    if not certified or not (integral or sampled):
        return clamp
    if integral and sampled:
        return [max(a, b) for a, b in zip(integral, sampled)]
    return integral or sampled


def output_clamp(response, certified, headroom):
    """The PID output's clamp: u_max - G, raised for a certified export to 1.001 times
    the verified runs' peak of the PID part where that is larger (src/export.rs)."""
    if not certified:
        return headroom
    runs = [response["verification"]] + list(response.get("payload_verifications") or [])
    peaks = [r["metrics"].get("peak_feedback_torque") for r in runs]
    peaks = [p for p in peaks if p]
    if not peaks:
        return headroom
    peak = [max(p[k] for p in peaks) for k in range(len(headroom))]
    return [p * (1 + 1e-3) if p > h else h for p, h in zip(peak, headroom)]


def check_yaml(text, response, joints):
    g = response["gains"]
    pid = response["law"] == "pid_gravity_compensation"
    headroom = [u - gm for u, gm in zip(response["tuning"]["u_max"],
                                        response["tuning"]["gravity_torque_max"])]
    doc = yaml.safe_load(text)
    certified = CERTIFIED in text
    clamp = output_clamp(response, certified, headroom)
    sampled = response["stability"].get("sampled_data") or {}
    period = sampled.get("max_period")
    # Issue #31: a certified export states the update rate its certificate needs.
    if certified and period:
        assert list(doc) == ["controller_manager", "gaintune_pid_controller"], list(doc)
        rate = doc["controller_manager"]["ros__parameters"]["update_rate"]
        assert rate == math.ceil(1.0 / period) or rate == math.ceil(1.0 / period) + 1, rate
        assert 1.0 / rate < period, (rate, period)
    else:
        assert list(doc) == ["gaintune_pid_controller"], list(doc)
    i_clamp = integral_clamp(response, certified, headroom)
    params = doc["gaintune_pid_controller"]["ros__parameters"]
    assert set(params) == {"dof_names", "command_interface", "reference_and_state_interfaces",
                           "gains"}, sorted(params)
    assert params["dof_names"] == joints, params["dof_names"]
    assert params["command_interface"] == "effort"
    assert params["reference_and_state_interfaces"] == ["position", "velocity"]
    assert list(params["gains"]) == joints, list(params["gains"])
    for k, name in enumerate(joints):
        block = params["gains"][name]
        assert set(block) == KEYS, sorted(block)
        assert close(block["p"], g["kp"][k]) and close(block["d"], g["kd"][k])
        assert close(block["i"], g["ki"][k] if pid else 0.0)
        assert close(block["u_clamp_max"], clamp[k]) and close(block["u_clamp_min"], -clamp[k])
        if pid:
            assert close(block["i_clamp_max"], i_clamp[k]), (block["i_clamp_max"], i_clamp[k])
            assert close(block["i_clamp_min"], -i_clamp[k])
        assert block["antiwindup_strategy"] == ("back_calculation" if pid else "none")
        if pid:
            assert close(block["tracking_time_constant"], math.sqrt(g["kd"][k] / g["ki"][k]))


def check_mujoco(text, response, joints):
    g = response["gains"]
    pid = response["law"] == "pid_gravity_compensation"
    headroom = [u - gm for u, gm in zip(response["tuning"]["u_max"],
                                        response["tuning"]["gravity_torque_max"])]
    clamp = output_clamp(response, CERTIFIED in text, headroom)
    i_clamp = integral_clamp(response, CERTIFIED in text, headroom)
    with tempfile.TemporaryDirectory() as tmp:
        with open(os.path.join(tmp, "actuators.xml"), "w") as f:
            f.write(text)
        bodies = ""
        for name in reversed(joints):
            bodies = (f'<body pos="0 0 0.1"><joint name="{name}" type="hinge" axis="0 1 0"/>'
                      f'<geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.02" mass="1"/>{bodies}</body>')
        with open(os.path.join(tmp, "robot.xml"), "w") as f:
            f.write(f'<mujoco><include file="actuators.xml"/><worldbody>{bodies}</worldbody></mujoco>')
        model = mujoco.MjModel.from_xml_path(os.path.join(tmp, "robot.xml"))
    # A pid actuator has two controls (position and velocity targets), a position one.
    assert model.nu == (2 if pid else 1) * len(joints), model.nu
    assert model.na == (len(joints) if pid else 0), model.na
    for k, name in enumerate(joints):
        a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"gaintune_{name}")
        assert a >= 0, name
        assert model.actuator_trnid[a][0] == mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        bias = model.actuator_biasprm[a]
        assert close(-bias[1], g["kp"][k]) and close(-bias[2], g["kd"][k]), bias[:3]
        assert close(model.actuator_forcerange[a][1], clamp[k]), model.actuator_forcerange[a]
        if pid:
            assert close(model.actuator_gainprm[a][0], g["ki"][k]), model.actuator_gainprm[a][:3]
            assert close(model.actuator_dynprm[a][0], i_clamp[k] / g["ki"][k]), model.actuator_dynprm[a][:3]


def check_both(binary, path, response, joints, label):
    for fmt, check in (("ros2-control", check_yaml), ("mujoco", check_mujoco)):
        text = export(binary, path, fmt)
        head = "\n".join(text.splitlines()[:12])
        assert label in head, (fmt, head)
        assert (CERTIFIED in head) == (label == CERTIFIED), (fmt, head)
        check(text, response, joints)


def main():
    binary, response_path = sys.argv[1], sys.argv[2]
    request_path = sys.argv[3] if len(sys.argv) > 3 else None
    response = json.load(open(response_path))
    joints = response["bounds"]["detail"]["joints"]
    check_both(binary, response_path, response, joints, AS_GIVEN)
    if request_path:
        # The request's own tune: the same gains, labelled certified.
        check_both(binary, request_path, response, joints, CERTIFIED)

    with tempfile.TemporaryDirectory() as tmp:
        # Joint names with every character of the safe set.
        renamed = copy.deepcopy(response)
        names = [f"arm/j-{k}.link_{chr(65 + k)}" for k in range(len(joints))]
        renamed["bounds"]["detail"]["joints"] = names
        renamed["verification"]["joints"] = names
        path = os.path.join(tmp, "renamed.json")
        json.dump(renamed, open(path, "w"))
        check_both(binary, path, renamed, names, AS_GIVEN)

        # The attacks of issue #26: refused at their pointer, nothing written.
        def edited(change):
            doc = copy.deepcopy(response)
            change(doc)
            return doc

        def scale(doc):
            for key in ("kp", "kd", "ki"):
                for gains in (doc["gains"], doc["tuning"]["candidates"][doc["tuning"]["chosen"]]["gains"]):
                    gains[key] = [x * 100 for x in gains[key]]

        attacks = [
            ("/gains/kp/0", lambda d: d["gains"]["kp"].__setitem__(0, -5.0)),
            ("/tuning/u_max/0", lambda d: d["tuning"]["u_max"].__setitem__(0, 1e300)),
            ("/input_sha256", lambda d: d.__setitem__("input_sha256", "0\nros__parameters: {}")),
            ("/input_sha256", lambda d: d.__setitem__("input_sha256", "x --> <include file=\"a.xml\"/> <!--")),
            ("/stability", lambda d: d.pop("stability")),
            ("/stability/conditions/", scale),
            ("/bounds/detail/joints/0", lambda d: d["bounds"]["detail"]["joints"].__setitem__(0, "a\"\nb")),
        ]
        if response["law"] == "pid_gravity_compensation":
            attacks.append(("/gains/ki/0", lambda d: d["gains"]["ki"].__setitem__(0, 1e-300)))
        for pointer, change in attacks:
            path = os.path.join(tmp, "attack.json")
            json.dump(edited(change), open(path, "w"))
            for fmt in ("ros2-control", "mujoco"):
                r = run(binary, path, fmt)
                assert r.returncode == 2 and r.stdout == "", (pointer, fmt, r.returncode, r.stdout)
                assert pointer in r.stderr, (pointer, r.stderr)
    print(f"exports: {len(joints)} joints of {response['law']}, ros2_control YAML and MuJoCo "
          f"{mujoco.__version__} actuators check (as given{', certified from the request' if request_path else ''}), "
          f"{len(attacks)} attacks refused")


if __name__ == "__main__":
    main()
