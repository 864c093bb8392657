//! The complete MuJoCo model of a certified tune (issue #31, part 2): the chain the
//! tune was for, its gains as MuJoCo's own actuators and its gravity compensation as
//! MuJoCo's own, so that the file loads as it is and brings the arm to q_d with no
//! code of the user's (`mujoco.MjModel.from_xml_path`, then the `tune` keyframe).
//!
//! What is written, from the tune's nominal model (the one its verification ran):
//! - a `<body>` per joint, nested as the chain, at the joint's origin in its parent
//!   (`pos`, `quat` of the rotation), with its `<inertial>` (mass, centre of mass,
//!   `fullinertia` about it in the body frame) and its `<joint>` (`hinge` or `slide`,
//!   the axis, the URDF's limits as `range`, a rotor's `armature`);
//! - gravity compensation by MuJoCo: every body `gravcomp="1"` and every joint
//!   `actuatorgravcomp="true"`, so that the compensation is applied through the
//!   actuators and the joint's total actuator force, compensation plus PID, is
//!   clamped by `actuatorfrcrange` = ±u_max: the plant gaintune's verification
//!   simulated (u = g(q) + PID, clamped to ±u_max). MuJoCo's compensation is the
//!   model's exact g(q), as the law's ĝ is on the nominal model;
//! - the actuators of [`super::mujoco`]'s fragment (`<pid>` for PID, `<position>` for
//!   PD), each force-limited to ±(u_max − G) as there;
//! - `<keyframe><key name="tune">`: qpos = q0, and the controls q_d (a `<pid>` has two
//!   per joint: the position target, then the velocity target 0);
//! - `<option timestep="0.001" integrator="implicitfast">` (the actuators' damping
//!   implicit) and the model's gravity.
//!
//! Not written, and said in the header: the URDF's meshes and other links (the
//! model holds the tune's chain, fixed links merged into their bodies; there is no
//! geometry to collide or draw), a payload range (the nominal payload only). The
//! timestep is not a certified period: the certificate is for continuous time (a
//! sampled-data period is issue #31's part 1, not done).

use super::{Exported, comment_text, header_lines, num, xml_attribute};
use crate::model::{JointKind, Model};

/// Written only from a validated export, a model whose numbers the URDF reader and
/// the model's constructor checked finite, and q0, q_d and u_max the contract
/// validated (one per joint).
pub(super) struct Robot<'a> {
    pub model: &'a Model,
    pub q0: &'a [f64],
    pub q_d: &'a [f64],
    pub u_max: &'a [f64],
    pub source: &'a str,
}

/// The MJCF document ([`super::Format::MujocoModel`]).
pub(super) fn write(e: &Exported, robot: &Robot<'_>) -> String {
    let model = robot.model;
    let mut out = String::from("<!--\n");
    for line in header_lines(e) {
        out.push_str(&format!("  {}\n", comment_text(&line, true)));
    }
    for line in [
        format!(
            "The complete MuJoCo model of the tune's chain ({}, {} joints, its nominal payload), checked with MuJoCo 4.1:",
            robot.source,
            model.dof()
        ),
        "  load it as it is (mujoco.MjModel.from_xml_path) and reset to the keyframe \"tune\" (q0, with the".into(),
        "  controls at q_d): the actuators bring the arm to q_d. Gravity compensation is MuJoCo's (body".into(),
        "  gravcomp, applied through the actuators: actuatorgravcomp), and each joint's total actuator".into(),
        "  force, compensation plus PID, is clamped to +-u_max (actuatorfrcrange), as gaintune simulated.".into(),
        "  A pid has two controls per joint: ctrl[2k] the position target, ctrl[2k+1] the velocity target (0).".into(),
        "Not in this file: the URDF's meshes and the links off the chain (no geometry: nothing collides or".into(),
        "  is drawn), a payload range's ends. The timestep (1 ms) is not a certified period: the certificate".into(),
        "  is for continuous time.".into(),
    ] {
        out.push_str(&format!("  {}\n", comment_text(&line, true)));
    }
    out.push_str("-->\n");
    out.push_str(&format!(
        "<mujoco model=\"{}\">\n",
        xml_attribute(&format!("gaintune-{}", model.name))
    ));
    out.push_str("  <compiler angle=\"radian\" autolimits=\"true\"/>\n");
    let g = model.gravity;
    out.push_str(&format!(
        "  <option timestep=\"0.001\" integrator=\"implicitfast\" gravity=\"{} {} {}\"/>\n",
        num(g[0]),
        num(g[1]),
        num(g[2])
    ));
    out.push_str("  <worldbody>\n");
    let roots: Vec<usize> = (0..model.dof())
        .filter(|&i| model.joints[i].parent.is_none())
        .collect();
    for r in roots {
        body(&mut out, robot, r, 2);
    }
    out.push_str("  </worldbody>\n  <actuator>\n");
    for j in &e.joints {
        let name = xml_attribute(&format!("gaintune_{}", j.joint));
        let joint = xml_attribute(&j.joint);
        let force = format!(
            "forcelimited=\"true\" forcerange=\"{} {}\"",
            num(-j.clamp),
            num(j.clamp)
        );
        if e.pid {
            out.push_str(&format!(
                "    <pid name=\"{name}\" joint=\"{joint}\" kp=\"{}\" ki=\"{}\" kv=\"{}\" imax=\"{}\" {force}/>\n",
                num(j.kp),
                num(j.ki),
                num(j.kd),
                num(j.clamp / j.ki)
            ));
        } else {
            out.push_str(&format!(
                "    <position name=\"{name}\" joint=\"{joint}\" kp=\"{}\" kv=\"{}\" {force}/>\n",
                num(j.kp),
                num(j.kd)
            ));
        }
    }
    out.push_str("  </actuator>\n  <keyframe>\n");
    let qpos: Vec<String> = robot.q0.iter().map(|&q| num(q)).collect();
    let ctrl: Vec<String> = robot
        .q_d
        .iter()
        .flat_map(|&q| {
            if e.pid {
                vec![num(q), num(0.0)]
            } else {
                vec![num(q)]
            }
        })
        .collect();
    out.push_str(&format!(
        "    <key name=\"tune\" qpos=\"{}\" ctrl=\"{}\"/>\n",
        qpos.join(" "),
        ctrl.join(" ")
    ));
    out.push_str("  </keyframe>\n</mujoco>\n");
    out
}

/// Joint `i`'s body and, nested, its children's.
fn body(out: &mut String, robot: &Robot<'_>, i: usize, depth: usize) {
    let model = robot.model;
    let joint = &model.joints[i];
    let pad = "  ".repeat(depth);
    let p = &joint.origin.translation;
    // Shepperd's closed form of the rotation's quaternion (the model's rotations are
    // orthonormal: the URDF reader builds them from rpy).
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(
        &nalgebra::Rotation3::from_matrix_unchecked(joint.origin.rotation),
    );
    out.push_str(&format!(
        "{pad}<body name=\"{}\" pos=\"{} {} {}\" quat=\"{} {} {} {}\" gravcomp=\"1\">\n",
        xml_attribute(&format!("{}_body", joint.name)),
        num(p[0]),
        num(p[1]),
        num(p[2]),
        num(q.w),
        num(q.i),
        num(q.j),
        num(q.k)
    ));
    let b = &joint.body;
    let c = &b.com;
    let m = &b.inertia;
    out.push_str(&format!(
        "{pad}  <inertial pos=\"{} {} {}\" mass=\"{}\" fullinertia=\"{} {} {} {} {} {}\"/>\n",
        num(c[0]),
        num(c[1]),
        num(c[2]),
        num(b.mass),
        num(m[(0, 0)]),
        num(m[(1, 1)]),
        num(m[(2, 2)]),
        num(m[(0, 1)]),
        num(m[(0, 2)]),
        num(m[(1, 2)])
    ));
    let kind = match joint.kind {
        JointKind::Revolute => "hinge",
        JointKind::Prismatic => "slide",
    };
    let a = &joint.axis;
    let range = joint.limits.map_or(String::new(), |[lo, hi]| {
        format!(" range=\"{} {}\"", num(lo), num(hi))
    });
    let armature = model
        .armature
        .get(i)
        .filter(|&&d| d > 0.0)
        .map_or(String::new(), |d| format!(" armature=\"{}\"", num(*d)));
    let u = robot.u_max.get(i).copied().unwrap_or(0.0);
    out.push_str(&format!(
        "{pad}  <joint name=\"{}\" type=\"{kind}\" axis=\"{} {} {}\"{range}{armature} actuatorgravcomp=\"true\" actuatorfrcrange=\"{} {}\"/>\n",
        xml_attribute(&joint.name),
        num(a[0]),
        num(a[1]),
        num(a[2]),
        num(-u),
        num(u)
    ));
    for child in (0..model.dof()).filter(|&c| model.joints[c].parent == Some(i)) {
        body(out, robot, child, depth + 1);
    }
    out.push_str(&format!("{pad}</body>\n"));
}
