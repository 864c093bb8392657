//! The complete MuJoCo model of a certified tune (issue #31, part 2): the chain the
//! tune was for, its gains as MuJoCo's own actuators and its gravity compensation as
//! MuJoCo's own, so that the file loads as it is and brings the arm to q_d with no
//! code of the user's (`mujoco.MjModel.from_xml_path`, then the `tune` keyframe).
//!
//! What is written, from the tune's nominal model (the one its verification ran):
//! - a `<body>` per joint, nested as the chain, at the joint's origin in its parent
//!   (`pos`, `quat` of the rotation), with its `<inertial>` (mass, centre of mass,
//!   `fullinertia` about it in the body frame) and its `<joint>` (`hinge` or `slide`,
//!   the axis, the URDF's limits as `range`, a rotor's `armature`, and the plant's
//!   friction as the verification simulated it (the request's, else the URDF's
//!   `<dynamics>`): viscous F_v as `damping`, Coulomb F_c as `frictionloss` (MuJoCo's
//!   dry friction, where gaintune's run smooths it as F_c·tanh(q̇/10⁻³));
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
//! - `<option timestep integrator="implicitfast">` (the actuators' damping
//!   implicit; the timestep below) and the model's gravity.
//!
//! What MuJoCo's compiler refuses as a URDF may give it is said in the header and
//! handled by the compiler's own options, only for a file that needs them: a moving
//! body without mass or with a singular inertia (`boundmass` 1e-6 kg,
//! `boundinertia` 1e-9 kg m²; written as principal moments, `diaginertia` with its
//! `quat`, since MuJoCo reads `fullinertia` only when it is positive definite), and an
//! inertia no rigid body has, principal moments with A + B < C (`balanceinertia`:
//! MuJoCo then runs a different arm there than the one certified). On the URDF
//! corpus (34 chains) one file needs each; every other chain's M(q) and g(q) in
//! MuJoCo are gaintune's to 1e-12 (`tests/external/check_mjcf_corpus.py`).
//!
//! - the URDF's shapes, drawn (`geom`s with contype and conaffinity 0, so nothing
//!   collides, and `inertiafromgeom="false"`, so nothing weighs: the dynamics are the
//!   certified model's whatever is drawn), each link's and its fixed links' in the
//!   body they are merged into, the root's in the world: per link its `<visual>`
//!   shapes, or its `<collision>` ones when MuJoCo reads no visual one (vendors ship
//!   Collada visuals and STL collisions: MuJoCo reads STL, OBJ and MSH). Meshes are
//!   written only with a `mesh_dir` (`<compiler meshdir>`: gaintune never sees the
//!   files, and MuJoCo refuses a model whose mesh file is missing, so without one
//!   the file still loads as it is, with the primitives only); `package://PKG/PATH`
//!   is read as PKG/PATH there. The header lists what is not drawn and why.
//!
//! Not written, and said in the header: contacts, a payload range (the nominal
//! payload only).
//!
//! The timestep is no longer than the certified period
//! (`stability.sampled_data.max_period`, issue #31 parts 1–2): 1 ms when the period
//! is at least that, else the period rounded down to five digits, down to
//! [`SHORTEST_TIMESTEP`] = 0.1 µs (10⁷ steps per simulated second; the tuned real
//! arms' periods are 0.5–1 µs, whose models MuJoCo 4.1 runs at about 8.5 s of wall
//! time per simulated second on the UR5: a review's measurement; the header says
//! so). MuJoCo then updates its actuators at a certified interval. Only below that
//! floor (a period no usual loop or simulator runs at) is the step 1 ms, which the
//! header says the certificate does not cover. Every header adds that MuJoCo's step
//! is an integrator's (its implicit-fast step treats the actuators' damping
//! implicitly), not the claim's held torque on the continuous plant, which the claim
//! neither covers nor refutes, and that a longer step the user edits in is not
//! certified. (Until the review of issue #31, M1, the floor was 0.1 ms, so no tune
//! gaintune certifies got a step within its period.)

use super::{Exported, actuator_elements, comment_text, header_lines, num, xml_attribute};

/// MuJoCo's timestep when the certified period allows it, s.
const TIMESTEP: f64 = 0.001;

/// The shortest timestep the export cuts to, to stay within the certified period, s
/// (10⁷ steps per simulated second; module doc).
const SHORTEST_TIMESTEP: f64 = 1e-7;

/// The timestep the file writes (module doc), and its text.
fn timestep(e: &Exported) -> (f64, String) {
    match e.max_period {
        Some(h) if (SHORTEST_TIMESTEP..TIMESTEP).contains(&h) => {
            let text = crate::format::period_down(h);
            match text.parse::<f64>() {
                Ok(t) if t > 0.0 && t <= h => (t, text),
                // Never reached (a review's 26 million inputs); the shortest step is
                // within any period of the range.
                _ => (SHORTEST_TIMESTEP, "1e-7".to_string()),
            }
        }
        _ => (TIMESTEP, "0.001".to_string()),
    }
}

/// What the header says of the timestep against the certified controller period.
fn timestep_line(e: &Exported) -> String {
    let (step, text) = timestep(e);
    match e.max_period {
        Some(_) if step < TIMESTEP => format!(
            "The timestep ({text} s, {} steps per simulated second) is the certified controller period (stability.sampled_data.max_period) rounded down to five digits: MuJoCo updates its actuators at a certified interval (a longer timestep is not certified), but its step is an integrator's, not the claim's held torque on the continuous plant.",
            (1.0 / step).round()
        ),
        Some(h) if h >= TIMESTEP => format!(
            "The timestep (1 ms) is within the certified controller period {} s (stability.sampled_data); MuJoCo's step is an integrator's, not the claim's held torque on the continuous plant.",
            crate::format::period_down(h)
        ),
        Some(h) => format!(
            "The certified controller period is {} s (stability.sampled_data), shorter than this timestep (1 ms; below 1e-7 s the export does not cut the step, which would cost over 10^7 steps per simulated second): the sampled-data certificate does not cover a 1 ms update; MuJoCo's step is an integrator's in any case.",
            crate::format::period_down(h)
        ),
        None => "The timestep (1 ms) is not a certified period: no sampled-data period is certified for these gains (stability.sampled_data).".to_string(),
    }
}
use crate::model::urdf::{Geom, Geometry, Role, Shape};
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
    /// The URDF's drawing shapes per body (`None`: a preset, nothing to draw).
    pub geometry: Option<&'a Geometry>,
    /// Where MuJoCo finds the URDF's mesh files (`<compiler meshdir>`); `None`: no
    /// mesh is written (the file must load as it is, and gaintune never sees them).
    pub mesh_dir: Option<&'a str>,
    /// The plant's viscous friction F_v per joint, N m s/rad (the tune's: the
    /// request's, else the URDF's `<dynamics damping>`), as joint `damping`.
    pub viscous: &'a [f64],
    /// The plant's Coulomb friction F_c per joint, N m, as joint `frictionloss`.
    pub coulomb: &'a [f64],
}

/// The header's line on the plant's friction, when it has any.
fn friction_line(robot: &Robot<'_>) -> Option<String> {
    let any = |v: &[f64]| v.iter().any(|x| *x > 0.0);
    (any(robot.viscous) || any(robot.coulomb)).then(|| {
        "Friction: the plant's, as the tune's verification simulated it (the request's friction, else the URDF's <dynamics>): viscous F_v as joint damping, Coulomb F_c as frictionloss (MuJoCo's dry friction; gaintune's run smooths it as F_c*tanh(qdot/1e-3)). The certificate, continuous and sampled, is for this friction: the sampled-data period counts exactly this viscous friction as damping, and a plant with less or more is not covered by it.".to_string()
    })
}

/// The mesh formats MuJoCo reads.
const MESH_FORMATS: [&str; 3] = ["stl", "obj", "msh"];

/// The file MuJoCo is to read for a URDF mesh name, relative to `meshdir` (or
/// absolute): `package://PKG/PATH` is PKG/PATH, `file://PATH` is PATH, a plain name
/// is itself; another scheme, or a format MuJoCo does not read, is why not.
fn mesh_file(filename: &str) -> Result<String, String> {
    let file = if let Some(rest) = filename.strip_prefix("package://") {
        rest.to_string()
    } else if let Some(rest) = filename.strip_prefix("file://") {
        rest.to_string()
    } else if let Some((scheme, _)) = filename.split_once("://") {
        return Err(format!("a {scheme}:// name, which MuJoCo cannot resolve"));
    } else {
        filename.to_string()
    };
    let extension = file
        .rsplit_once('.')
        .map(|(_, e)| e.to_ascii_lowercase())
        .unwrap_or_default();
    if MESH_FORMATS.contains(&extension.as_str()) {
        Ok(file)
    } else {
        Err(format!(
            "a .{extension} mesh (MuJoCo reads STL, OBJ and MSH)"
        ))
    }
}

/// What is drawn: per body, the geoms with their mesh asset (index into `meshes`);
/// and what is not, with why.
struct Drawing<'a> {
    bodies: Vec<Vec<(&'a Geom, Option<usize>)>>,
    /// (file, scale) of each mesh asset.
    meshes: Vec<(String, [f64; 3])>,
    /// Why shapes were not drawn: (reason, how many).
    left_out: Vec<(String, usize)>,
    /// Links drawn from their collision shapes (their visual ones MuJoCo cannot read).
    from_collision: Vec<String>,
}

fn drawing<'a>(geometry: &'a Geometry, mesh_dir: Option<&str>) -> Drawing<'a> {
    let mut d = Drawing {
        bodies: Vec::new(),
        meshes: Vec::new(),
        left_out: Vec::new(),
        from_collision: Vec::new(),
    };
    let leave =
        |why: String, d: &mut Vec<(String, usize)>| match d.iter_mut().find(|(w, _)| *w == why) {
            Some((_, k)) => *k += 1,
            None => d.push((why, 1)),
        };
    for body in &geometry.bodies {
        let mut drawn = Vec::new();
        let mut links: Vec<&str> = body.iter().map(|g| g.link.as_str()).collect();
        links.dedup();
        for link in links {
            let of = |role: Role| {
                body.iter()
                    .filter(move |g| g.link == link && g.role == role)
            };
            // A shape MuJoCo can draw: a primitive, or a mesh it reads once given
            // where the files are.
            let usable = |g: &Geom| -> Result<Option<String>, String> {
                match &g.shape {
                    Shape::Mesh { filename, .. } => {
                        let file = mesh_file(filename)?;
                        match mesh_dir {
                            Some(_) => Ok(Some(file)),
                            None => Err("a mesh, written only with mesh_dir (where MuJoCo is to find the files)".to_string()),
                        }
                    }
                    _ => Ok(None),
                }
            };
            let visual_ok = of(Role::Visual).any(|g| usable(g).is_ok());
            let role = if visual_ok || of(Role::Collision).all(|g| usable(g).is_err()) {
                Role::Visual
            } else {
                d.from_collision.push(link.to_string());
                Role::Collision
            };
            for g in of(role) {
                match usable(g) {
                    Ok(None) => drawn.push((g, None)),
                    Ok(Some(file)) => {
                        let Shape::Mesh { scale, .. } = &g.shape else {
                            continue;
                        };
                        let k = match d.meshes.iter().position(|(f, s)| *f == file && s == scale) {
                            Some(k) => k,
                            None => {
                                d.meshes.push((file, *scale));
                                d.meshes.len() - 1
                            }
                        };
                        drawn.push((g, Some(k)));
                    }
                    Err(why) => leave(format!("{} shapes: {why}", role.name()), &mut d.left_out),
                }
            }
        }
        d.bodies.push(drawn);
    }
    d
}

/// The `<geom>` of one shape (it neither collides nor weighs: contype and
/// conaffinity 0, and every body's inertial is explicit).
fn geom_element(g: &Geom, mesh: Option<usize>, pad: &str) -> String {
    let p = &g.placement.translation;
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(
        &nalgebra::Rotation3::from_matrix_unchecked(g.placement.rotation),
    );
    let shape = match (&g.shape, mesh) {
        (Shape::Box { size }, _) => format!(
            "type=\"box\" size=\"{} {} {}\"",
            num(size[0] / 2.0),
            num(size[1] / 2.0),
            num(size[2] / 2.0)
        ),
        (Shape::Cylinder { radius, length }, _) => format!(
            "type=\"cylinder\" size=\"{} {}\"",
            num(*radius),
            num(length / 2.0)
        ),
        (Shape::Capsule { radius, length }, _) => format!(
            "type=\"capsule\" size=\"{} {}\"",
            num(*radius),
            num(length / 2.0)
        ),
        (Shape::Sphere { radius }, _) => format!("type=\"sphere\" size=\"{}\"", num(*radius)),
        (Shape::Mesh { .. }, Some(k)) => format!("type=\"mesh\" mesh=\"mesh{k}\""),
        (Shape::Mesh { .. }, None) => return String::new(),
    };
    let rgba = g.rgba.map_or(String::new(), |c| {
        format!(
            " rgba=\"{} {} {} {}\"",
            num(c[0]),
            num(c[1]),
            num(c[2]),
            num(c[3])
        )
    });
    format!(
        "{pad}<geom {shape} pos=\"{} {} {}\" quat=\"{} {} {} {}\" contype=\"0\" conaffinity=\"0\" group=\"1\"{rgba}/>\n",
        num(p[0]),
        num(p[1]),
        num(p[2]),
        num(q.w),
        num(q.i),
        num(q.j),
        num(q.k)
    )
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
        "Not in this file: a payload range's ends; contacts (no shape collides).".into(),
        timestep_line(e),
    ]
    .into_iter()
    .chain(friction_line(robot))
    {
        out.push_str(&format!("  {}\n", comment_text(&line, true)));
    }
    let empty = Geometry::default();
    let draw = drawing(robot.geometry.unwrap_or(&empty), robot.mesh_dir);
    for line in drawing_lines(&draw, robot) {
        out.push_str(&format!("  {}\n", comment_text(&line, true)));
    }
    // What MuJoCo's compiler must be told of inertias it would refuse as the URDF
    // gives them (a moving body without mass, an inertia that is not positive
    // definite, or one no rigid body has).
    let inertias: Vec<Inertia> = model.joints.iter().map(|j| inertia_of(&j.body)).collect();
    let bounded: Vec<&str> = model
        .joints
        .iter()
        .zip(&inertias)
        .filter(|(_, i)| i.bounded)
        .map(|(j, _)| j.name.as_str())
        .collect();
    let balanced: Vec<&str> = model
        .joints
        .iter()
        .zip(&inertias)
        .filter(|(_, i)| i.unbalanced)
        .map(|(j, _)| j.name.as_str())
        .collect();
    if !bounded.is_empty() {
        out.push_str(&format!(
            "  {}\n",
            comment_text(
                &format!(
                    "The URDF gives the bodies of joints {} no mass or a singular inertia, which MuJoCo refuses for a moving body: its compiler raises them to {BOUND_MASS} kg and {BOUND_INERTIA} kg m^2 (boundmass, boundinertia), a difference from the certified model below what the run resolves.",
                    bounded.join(", ")
                ),
                true
            )
        ));
    }
    if !balanced.is_empty() {
        out.push_str(&format!(
            "  {}\n",
            comment_text(
                &format!(
                    "The URDF gives the bodies of joints {} an inertia no rigid body has (its principal moments break A + B >= C), which MuJoCo refuses: its compiler rebalances it (balanceinertia), so MuJoCo runs a different arm there than the one gaintune certified.",
                    balanced.join(", ")
                ),
                true
            )
        ));
    }
    out.push_str("-->\n");
    out.push_str(&format!(
        "<mujoco model=\"{}\">\n",
        xml_attribute(&format!("gaintune-{}", model.name))
    ));
    let meshdir = match (robot.mesh_dir, draw.meshes.is_empty()) {
        (Some(dir), false) => format!(" meshdir=\"{}\"", xml_attribute(dir)),
        _ => String::new(),
    };
    out.push_str(&format!(
        "  <compiler angle=\"radian\" autolimits=\"true\" inertiafromgeom=\"false\"{meshdir}{}{}/>\n",
        if bounded.is_empty() {
            String::new()
        } else {
            format!(" boundmass=\"{BOUND_MASS}\" boundinertia=\"{BOUND_INERTIA}\"")
        },
        if balanced.is_empty() {
            ""
        } else {
            " balanceinertia=\"true\""
        }
    ));
    let g = model.gravity;
    out.push_str(&format!(
        "  <option timestep=\"{}\" integrator=\"implicitfast\" gravity=\"{} {} {}\"/>\n",
        timestep(e).1,
        num(g[0]),
        num(g[1]),
        num(g[2])
    ));
    if !draw.meshes.is_empty() {
        out.push_str("  <asset>\n");
        for (k, (file, scale)) in draw.meshes.iter().enumerate() {
            out.push_str(&format!(
                "    <mesh name=\"mesh{k}\" file=\"{}\" scale=\"{} {} {}\"/>\n",
                xml_attribute(file),
                num(scale[0]),
                num(scale[1]),
                num(scale[2])
            ));
        }
        out.push_str("  </asset>\n");
    }
    out.push_str("  <worldbody>\n");
    for (g, mesh) in draw.bodies.first().into_iter().flatten() {
        out.push_str(&geom_element(g, *mesh, "    "));
    }
    let roots: Vec<usize> = (0..model.dof())
        .filter(|&i| model.joints[i].parent.is_none())
        .collect();
    for r in roots {
        body(&mut out, robot, &draw, r, 2);
    }
    out.push_str("  </worldbody>\n  <actuator>\n");
    out.push_str(&actuator_elements(e));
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

/// What the header says of the drawing: what is drawn from which elements, where
/// the meshes are read, what is left out and why.
fn drawing_lines(d: &Drawing<'_>, robot: &Robot<'_>) -> Vec<String> {
    let drawn: usize = d.bodies.iter().map(Vec::len).sum();
    let mut lines = Vec::new();
    if robot.geometry.is_none() {
        lines.push("Drawing: none (a preset has no shapes).".to_string());
        return lines;
    }
    lines.push(format!(
        "Drawing: {drawn} shapes of the URDF's links as geoms that neither collide nor weigh (contype and conaffinity 0, every body's inertial explicit, inertiafromgeom false): the dynamics are the certified model's whatever is drawn."
    ));
    if !d.from_collision.is_empty() {
        lines.push(format!(
            "  Drawn from their collision shapes (no visual shape MuJoCo reads): {}.",
            d.from_collision.join(", ")
        ));
    }
    if let (Some(dir), false) = (robot.mesh_dir, d.meshes.is_empty()) {
        lines.push(format!(
            "  Meshes ({}) are read from meshdir {dir}: package://PKG/PATH is there as PKG/PATH, a plain name as itself, file:// and absolute paths as they are; MuJoCo refuses to load the file if one is missing.",
            d.meshes.len()
        ));
    }
    for (why, k) in &d.left_out {
        lines.push(format!("  Not drawn: {k} {why}."));
    }
    for note in robot
        .geometry
        .map(|g| g.notes.as_slice())
        .unwrap_or_default()
    {
        lines.push(format!("  Not drawn: {note}."));
    }
    lines
}

/// Joint `i`'s body and, nested, its children's.
fn body(out: &mut String, robot: &Robot<'_>, draw: &Drawing<'_>, i: usize, depth: usize) {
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
    let inertia = match inertia_of(b).principal {
        // MuJoCo reads a full inertia only when it is positive definite.
        None => format!(
            "fullinertia=\"{} {} {} {} {} {}\"",
            num(m[(0, 0)]),
            num(m[(1, 1)]),
            num(m[(2, 2)]),
            num(m[(0, 1)]),
            num(m[(0, 2)]),
            num(m[(1, 2)])
        ),
        Some((moments, frame)) => format!(
            "quat=\"{} {} {} {}\" diaginertia=\"{} {} {}\"",
            num(frame.w),
            num(frame.i),
            num(frame.j),
            num(frame.k),
            num(moments[0]),
            num(moments[1]),
            num(moments[2])
        ),
    };
    out.push_str(&format!(
        "{pad}  <inertial pos=\"{} {} {}\" mass=\"{}\" {inertia}/>\n",
        num(c[0]),
        num(c[1]),
        num(c[2]),
        num(b.mass)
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
    let positive = |v: &[f64]| v.get(i).copied().filter(|x| *x > 0.0 && x.is_finite());
    let damping =
        positive(robot.viscous).map_or(String::new(), |d| format!(" damping=\"{}\"", num(d)));
    let frictionloss =
        positive(robot.coulomb).map_or(String::new(), |f| format!(" frictionloss=\"{}\"", num(f)));
    let u = robot.u_max.get(i).copied().unwrap_or(0.0);
    out.push_str(&format!(
        "{pad}  <joint name=\"{}\" type=\"{kind}\" axis=\"{} {} {}\"{range}{armature}{damping}{frictionloss} actuatorgravcomp=\"true\" actuatorfrcrange=\"{} {}\"/>\n",
        xml_attribute(&joint.name),
        num(a[0]),
        num(a[1]),
        num(a[2]),
        num(-u),
        num(u)
    ));
    for (g, mesh) in draw.bodies.get(1 + i).into_iter().flatten() {
        out.push_str(&geom_element(g, *mesh, &format!("{pad}  ")));
    }
    for child in (0..model.dof()).filter(|&c| model.joints[c].parent == Some(i)) {
        body(out, robot, draw, child, depth + 1);
    }
    out.push_str(&format!("{pad}</body>\n"));
}

/// MuJoCo's `boundmass`, kg, written when a body needs it.
const BOUND_MASS: f64 = 1e-6;
/// MuJoCo's `boundinertia`, kg m², written when a body needs it.
const BOUND_INERTIA: f64 = 1e-9;

/// How a body's inertia is written.
struct Inertia {
    /// Not positive definite: its principal moments (negative rounding clamped to 0)
    /// and axes, as `diaginertia` and `quat`; None: `fullinertia` as given.
    principal: Option<([f64; 3], nalgebra::UnitQuaternion<f64>)>,
    /// MuJoCo must raise its mass or inertia (`boundmass`, `boundinertia`).
    bounded: bool,
    /// Its principal moments break A + B ≥ C (`balanceinertia`).
    unbalanced: bool,
}

fn inertia_of(b: &crate::model::Inertial) -> Inertia {
    let eigen = nalgebra::SymmetricEigen::new(b.inertia);
    let moments = eigen.eigenvalues;
    let scale = moments.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let least = moments.iter().copied().fold(f64::INFINITY, f64::min);
    let definite = least > 1e-12 * scale.max(f64::MIN_POSITIVE) && least > 0.0;
    let mut sorted = [moments[0], moments[1], moments[2]];
    sorted.sort_by(f64::total_cmp);
    let unbalanced = sorted[0] + sorted[1] < sorted[2] * (1.0 - 1e-9);
    let principal = (!definite).then(|| {
        let mut axes = eigen.eigenvectors;
        if axes.determinant() < 0.0 {
            axes.column_mut(2).neg_mut();
        }
        let frame = nalgebra::UnitQuaternion::from_rotation_matrix(
            &nalgebra::Rotation3::from_matrix_unchecked(axes),
        );
        (
            [
                moments[0].max(0.0),
                moments[1].max(0.0),
                moments[2].max(0.0),
            ],
            frame,
        )
    });
    Inertia {
        principal,
        bounded: b.mass < BOUND_MASS || least < BOUND_INERTIA,
        unbalanced,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DRAWN: &str = r#"<robot name="drawn">
  <link name="base">
    <visual><geometry><mesh filename="package://arm/meshes/base.obj"/></geometry></visual>
  </link>
  <link name="upper">
    <inertial><mass value="1"/><origin xyz="0 0 0.25"/><inertia ixx="0.02" iyy="0.02" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="package://arm/meshes/upper.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://arm/meshes/upper.stl" scale="0.001 0.001 0.001"/></geometry></collision>
    <collision><origin xyz="0 0 0.5"/><geometry><mesh filename="package://arm/meshes/upper.stl" scale="0.001 0.001 0.001"/></geometry></collision>
  </link>
  <link name="tool">
    <inertial><mass value="0.5"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="http://example.com/tool.stl"/></geometry></visual>
    <visual><geometry><mesh filename="meshes/a&quot;b&amp;c&lt;.STL"/></geometry></visual>
    <visual><geometry><cylinder radius="0.02" length="0.1"/></geometry></visual>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="tool"/><origin xyz="0 0 0.5"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
</robot>"#;

    /// Certified gains of `law` (the PID when `pid`) for every joint of `model`:
    /// kp 10, ki 1 (0 for the PD), kd 1, the clamps 5.
    fn exported(model: &Model, pid: bool) -> Exported {
        Exported {
            law: if pid {
                "pid_gravity_compensation"
            } else {
                "pd_gravity_compensation"
            }
            .into(),
            pid,
            input_sha256: "0".repeat(64),
            label: super::super::Label::Certified,
            joints: model
                .joints
                .iter()
                .map(|j| super::super::JointGains {
                    joint: j.name.clone(),
                    kp: 10.0,
                    ki: if pid { 1.0 } else { 0.0 },
                    kd: 1.0,
                    clamp: 5.0,
                    clamp_raised: false,
                    integral_clamp: 5.0,
                    integral_bounded: false,
                    tracking_time_constant: 1.0,
                })
                .collect(),
            max_period: None,
            controller_period: None,
        }
    }

    #[test]
    fn the_timestep_is_within_the_certified_period_down_to_a_tenth_of_a_microsecond() {
        // Issue #31, part 2: "a timestep no longer than the certified period"; the
        // review's M1: the tuned arms' microsecond periods too.
        let u = crate::model::urdf::read_urdf(DRAWN, None, nalgebra::Vector3::new(0.0, 0.0, -9.81))
            .expect("reads");
        for (period, expected) in [
            (Some(2e-3), Some(1e-3)),
            (Some(1e-3), Some(1e-3)),
            (Some(3.282_671e-4), None),
            (Some(1e-4), None),
            (Some(5e-5), None),
            (Some(1.0236e-5), None),
            (Some(5.368_702_917_378_128e-7), None),
            (Some(1e-7), None),
            (Some(9.9e-8), Some(1e-3)),
            (None, Some(1e-3)),
        ] {
            let e = Exported {
                max_period: period,
                ..exported(&u.model, true)
            };
            let xml = write(&e, &drawn_robot(&u, None));
            let option = elements(&xml)
                .into_iter()
                .find(|el| el.0 == "option")
                .expect("an option element");
            let step: f64 = attr(&option, "timestep")
                .and_then(|t| t.parse().ok())
                .expect("a timestep");
            match (expected, period) {
                (Some(t), _) => {
                    assert_eq!(step, t, "{period:?}");
                    if period.is_some_and(|h| h < t) {
                        // The whole line, read back (review of issue #31, L1: a
                        // "10⁴" came out as "10?").
                        assert!(
                            xml.contains("below 1e-7 s the export does not cut the step, which would cost over 10^7 steps per simulated second"),
                            "{xml}"
                        );
                        assert!(!xml.contains("10?"), "{xml}");
                    }
                }
                (None, Some(h)) => {
                    assert!(step <= h && step > 0.9999 * h, "{step} for {h}");
                    assert!(xml.contains("rounded down to five digits"), "{xml}");
                }
                (None, None) => panic!("a case without a period expects 1 ms"),
            }
        }
    }

    fn drawn_xml(mesh_dir: Option<&str>) -> String {
        let u = crate::model::urdf::read_urdf(DRAWN, None, nalgebra::Vector3::new(0.0, 0.0, -9.81))
            .expect("reads");
        write(&exported(&u.model, false), &drawn_robot(&u, mesh_dir))
    }

    /// The DRAWN arm as the export's robot: at rest at 0, aiming at 0.1 rad, no
    /// friction.
    fn drawn_robot<'a>(
        u: &'a crate::model::urdf::UrdfModel,
        mesh_dir: Option<&'a str>,
    ) -> Robot<'a> {
        Robot {
            model: &u.model,
            q0: &[0.0, 0.0],
            q_d: &[0.1, 0.1],
            u_max: &[10.0, 10.0],
            source: "drawn",
            geometry: Some(&u.geometry),
            mesh_dir,
            viscous: &[],
            coulomb: &[],
        }
    }

    /// (element name, its attributes) of every element, in order.
    fn elements(xml: &str) -> Vec<(String, Vec<(String, String)>)> {
        let mut reader = quick_xml::Reader::from_str(xml);
        let mut out = Vec::new();
        loop {
            match reader.read_event() {
                Ok(quick_xml::events::Event::Start(t) | quick_xml::events::Event::Empty(t)) => {
                    let attrs = t
                        .attributes()
                        .map(|a| {
                            let a = a.expect("attribute");
                            (
                                String::from_utf8_lossy(a.key.as_ref()).into_owned(),
                                a.unescape_value().expect("value").into_owned(),
                            )
                        })
                        .collect();
                    out.push((
                        String::from_utf8_lossy(t.name().as_ref()).into_owned(),
                        attrs,
                    ));
                }
                Ok(quick_xml::events::Event::Eof) => break,
                Ok(_) => {}
                Err(err) => panic!("not well-formed XML: {err}"),
            }
        }
        out
    }

    fn attr<'a>(e: &'a (String, Vec<(String, String)>), name: &str) -> Option<&'a str> {
        e.1.iter().find(|(k, _)| k == name).map(|(_, v)| v.as_str())
    }

    /// With a mesh directory: the meshes MuJoCo reads are assets (deduplicated,
    /// `package://` stripped, names escaped), a link whose visual is Collada is drawn
    /// from its STL collisions, an unresolvable scheme is left out and said so, and
    /// no geom collides.
    #[test]
    fn a_mesh_directory_writes_the_meshes_mujoco_reads() {
        let xml = drawn_xml(Some("/opt/ros/share"));
        let el = elements(&xml);
        let compiler = el.iter().find(|e| e.0 == "compiler").expect("compiler");
        assert_eq!(attr(compiler, "meshdir"), Some("/opt/ros/share"));
        assert_eq!(attr(compiler, "inertiafromgeom"), Some("false"));
        let files: Vec<&str> = el
            .iter()
            .filter(|e| e.0 == "mesh")
            .filter_map(|e| attr(e, "file"))
            .collect();
        assert_eq!(
            files,
            [
                "arm/meshes/base.obj",
                "arm/meshes/upper.stl",
                "meshes/a\"b&c<.STL"
            ],
            "one asset per (file, scale)"
        );
        let geoms: Vec<_> = el.iter().filter(|e| e.0 == "geom").collect();
        assert_eq!(
            geoms.len(),
            1 + 2 + 2,
            "world obj; two STL collisions; tool's STL and cylinder"
        );
        assert!(
            geoms
                .iter()
                .all(|g| attr(g, "contype") == Some("0") && attr(g, "conaffinity") == Some("0"))
        );
        assert!(
            xml.contains(
                "Drawn from their collision shapes (no visual shape MuJoCo reads): upper."
            ),
            "{xml}"
        );
        assert!(
            xml.contains(
                "Not drawn: 1 visual shapes: a http:// name, which MuJoCo cannot resolve."
            ),
            "{xml}"
        );
    }

    /// Without one, no mesh is written (MuJoCo refuses a model whose mesh file is
    /// missing, so the file still loads as it is), the primitives are, and the header
    /// says how to get the meshes.
    #[test]
    fn without_a_mesh_directory_only_the_primitives_are_drawn() {
        let xml = drawn_xml(None);
        let el = elements(&xml);
        assert!(!el.iter().any(|e| e.0 == "mesh" || e.0 == "asset"), "{xml}");
        let compiler = el.iter().find(|e| e.0 == "compiler").expect("compiler");
        assert_eq!(attr(compiler, "meshdir"), None);
        let geoms: Vec<_> = el.iter().filter(|e| e.0 == "geom").collect();
        assert_eq!(geoms.len(), 1, "the tool's cylinder");
        assert_eq!(attr(geoms[0], "type"), Some("cylinder"));
        assert_eq!(
            attr(geoms[0], "size"),
            Some("0.02 0.05"),
            "radius, half-length"
        );
        assert!(xml.contains("written only with mesh_dir"), "{xml}");
    }

    /// `text` with every `<visual>` element dropped and every `<mesh .../>` a box
    /// whose size is its own (0.01 m + k·0.1 mm for the k-th), so that each shape is
    /// told apart by its size.
    fn collisions_as_boxes(text: &str) -> String {
        let mut out = String::with_capacity(text.len());
        let mut rest = text;
        while let Some(start) = rest.find("<visual") {
            out.push_str(&rest[..start]);
            let after = &rest[start..];
            let end = match (after.find("/>"), after.find('>'), after.find("</visual>")) {
                // `<visual .../>`: no body.
                (Some(s), Some(g), _) if s + 1 == g => s + 2,
                (_, _, Some(c)) => c + "</visual>".len(),
                _ => after.len(),
            };
            rest = &after[end..];
        }
        out.push_str(rest);
        let mut boxed = String::with_capacity(out.len());
        let mut rest = out.as_str();
        let mut k = 0;
        while let Some(start) = rest.find("<mesh") {
            boxed.push_str(&rest[..start]);
            let after = &rest[start..];
            let end = match (after.find("/>"), after.find("</mesh>")) {
                (Some(s), Some(c)) if c < s => c + "</mesh>".len(),
                (Some(s), _) => s + 2,
                (None, Some(c)) => c + "</mesh>".len(),
                (None, None) => after.len(),
            };
            let size = 0.01 + 1e-4 * k as f64;
            boxed.push_str(&format!("<box size=\"{size} {size} {size}\"/>"));
            k += 1;
            rest = &after[end..];
        }
        boxed.push_str(rest);
        boxed
    }

    /// Every chain of the URDF corpus (`tests/fixtures/urdf_corpus`, 40 vendor files
    /// as shipped) that gaintune loads is written as a well-formed MJCF with a body,
    /// an inertial and a joint per joint, its shapes drawn with mesh_dir "meshes".
    /// With `GAINTUNE_MJCF_OUT=DIR` each file goes to DIR with gaintune's M(q) and
    /// g(q) at three configurations, which `.ci/exports` loads in MuJoCo (with a
    /// stand-in file at every mesh named) and compares
    /// (tests/external/check_mjcf_corpus.py): the bodies' frames, quaternions and
    /// inertias are the model's, and the drawn shapes change neither.
    #[test]
    fn every_corpus_chain_writes_an_mjcf() {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/urdf_corpus");
        let oracle: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(format!("{root}/pinocchio.json")).expect("oracle"),
        )
        .expect("json");
        let out = std::env::var_os("GAINTUNE_MJCF_OUT").map(std::path::PathBuf::from);
        if let Some(dir) = &out {
            std::fs::create_dir_all(dir).expect("output directory");
        }
        let mut written = 0;
        for f in oracle["files"].as_array().expect("files") {
            if f["expect"] != "load" {
                continue;
            }
            let path = f["path"].as_str().expect("path");
            let text = std::fs::read_to_string(format!("{root}/{path}")).expect("urdf");
            let earth = nalgebra::Vector3::new(0.0, 0.0, -9.81);
            // The chains gaintune refuses (no mass moved) have nothing to write.
            let Ok(u) = crate::model::urdf::read_urdf(&text, None, earth) else {
                continue;
            };
            let model = u.model.clone();
            let n = model.dof();
            let e = exported(&model, true);
            let xml = write(
                &e,
                &Robot {
                    model: &model,
                    q0: &vec![0.0; n],
                    q_d: &vec![0.1; n],
                    u_max: &vec![100.0; n],
                    source: path,
                    geometry: Some(&u.geometry),
                    mesh_dir: Some("meshes"),
                    viscous: &[],
                    coulomb: &[],
                },
            );
            let mut reader = quick_xml::Reader::from_str(&xml);
            let mut counts = [0usize; 3];
            loop {
                match reader.read_event() {
                    Ok(quick_xml::events::Event::Start(t) | quick_xml::events::Event::Empty(t)) => {
                        match t.name().as_ref() {
                            b"body" => counts[0] += 1,
                            b"inertial" => counts[1] += 1,
                            b"joint" => counts[2] += 1,
                            _ => {}
                        }
                    }
                    Ok(quick_xml::events::Event::Eof) => break,
                    Ok(_) => {}
                    Err(err) => panic!("{path}: not well-formed XML: {err}"),
                }
            }
            assert_eq!(counts, [n; 3], "{path}");
            if let Some(dir) = &out {
                let name = path.replace('/', "__");
                std::fs::write(dir.join(format!("{name}.xml")), &xml).expect("write");
                // The placement pair: the URDF with its visuals dropped and each mesh
                // a box of its own size, and the MJCF written from it; MuJoCo's own
                // URDF import of the first places every collision shape, which the
                // second must match (check_mjcf_corpus.py).
                let boxed = collisions_as_boxes(&text);
                if let Ok(b) = crate::model::urdf::read_urdf(&boxed, None, earth) {
                    let placed = write(
                        &e,
                        &Robot {
                            model: &b.model,
                            q0: &vec![0.0; n],
                            q_d: &vec![0.1; n],
                            u_max: &vec![100.0; n],
                            source: path,
                            geometry: Some(&b.geometry),
                            mesh_dir: None,
                            viscous: &[],
                            coulomb: &[],
                        },
                    );
                    std::fs::write(dir.join(format!("{name}.placement.mjcf")), placed)
                        .expect("write");
                    std::fs::write(dir.join(format!("{name}.placement.urdf")), boxed)
                        .expect("write");
                }
                // Three configurations inside the joints' limits.
                let states: Vec<Vec<f64>> = (1..=3)
                    .map(|k| {
                        model
                            .joints
                            .iter()
                            .enumerate()
                            .map(|(i, j)| {
                                let s = ((k * 7 + i * 3) % 11) as f64 / 11.0;
                                let [lo, hi] = j.limits.unwrap_or([-3.0, 3.0]);
                                let (lo, hi) = (lo.max(-3.0), hi.min(3.0));
                                lo + s * (hi - lo)
                            })
                            .collect()
                    })
                    .collect();
                let dynamics: Vec<serde_json::Value> = states
                    .iter()
                    .map(|q| {
                        let m = crate::model::dynamics::mass_matrix(&model, q);
                        let g = crate::model::dynamics::gravity_torque(&model, q);
                        serde_json::json!({
                            "q": q,
                            "M": (0..n).map(|r| (0..n).map(|c| m[(r, c)]).collect::<Vec<_>>()).collect::<Vec<_>>(),
                            "g": g.as_slice(),
                        })
                    })
                    .collect();
                std::fs::write(
                    dir.join(format!("{name}.json")),
                    serde_json::json!({"path": path, "states": dynamics}).to_string(),
                )
                .expect("write");
            }
            written += 1;
        }
        assert!(written >= 30, "{written} chains written");
    }
}
