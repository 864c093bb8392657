"""Writes C++ statements that rebuild Pinocchio's model of arm6.urdf (joint
placements, axes, body inertias) for bench.cpp: the pip package ships no usable URDF
parser headers. Run by run.sh."""
import sys

import pinocchio as pin

model = pin.buildModelFromUrdf(sys.argv[1])
out = []
for i in range(1, model.njoints):
    j = model.joints[i]
    p = model.jointPlacements[i]
    r = ", ".join(repr(float(x)) for x in p.rotation.flatten())
    t = ", ".join(repr(float(x)) for x in p.translation)
    sc = j.shortname()
    if sc == "JointModelRZ":
        jm = "pinocchio::JointModelRZ()"
    elif sc == "JointModelRY":
        jm = "pinocchio::JointModelRY()"
    elif sc == "JointModelRX":
        jm = "pinocchio::JointModelRX()"
    else:
        raise SystemExit(f"joint type {sc} not handled")
    I = model.inertias[i]
    c = ", ".join(repr(float(x)) for x in I.lever)
    inertia = ", ".join(repr(float(x)) for x in I.inertia.flatten())
    out.append(
        f"{{ Eigen::Matrix3d R; R << {r}; Eigen::Vector3d t({t});\n"
        f"  auto id = model.addJoint({model.parents[i]}, {jm}, pinocchio::SE3(R, t), \"j{i}\");\n"
        f"  Eigen::Matrix3d I; I << {inertia};\n"
        f"  model.appendBodyToJoint(id, pinocchio::Inertia({float(I.mass)!r}, Eigen::Vector3d({c}), I)); }}"
    )
print("\n".join(out))
