//! URDF documents to [`Model`]s, through the `urdf-rs` parser (the only module that
//! uses it).
//!
//! What is read: links' `<inertial>` (origin, mass, inertia) and joints' type, origin,
//! axis and limits. Visual and collision elements and meshes are ignored.
//!
//! The model is the chain from the root link to the tip link:
//! - each revolute, continuous or prismatic joint on the chain is a degree of freedom;
//! - fixed joints are merged: the child's inertial joins the moving body it hangs from;
//! - everything off the chain (any joint type) is held at q = 0 and rides along as
//!   rigid mass of the chain body it hangs from;
//! - what is fixed to the root link moves with the base and is dropped.
//!
//! Hostile input: the text is capped at [`MAX_URDF_BYTES`], element nesting at
//! [`MAX_XML_DEPTH`], and `<!DOCTYPE`/`<!ENTITY` declarations are refused before
//! parsing (URDF needs none, and they are how entity-expansion attacks start), so no
//! document can make the parser expand entities or recurse deeply.
//!
//! Every number is checked after parsing, before any is used (`check_numbers`):
//! urdf-rs reads numbers with Rust's `f64` parser, which accepts `NaN`, `inf` and
//! `infinity` (any case) and turns `1e400` into ∞, so those arrive here as values and
//! are refused with the joint or link they belong to and the attribute, e.g.
//! `joint shoulder: origin rpy[0] must be finite, got NaN`. Checked on every joint
//! and link of the document (not only the chain): joint origins (xyz, rpy), axes
//! (finite, norm in [[`MIN_AXIS_NORM`], [`MAX_LENGTH`]]), limits (lower, upper, effort,
//! velocity finite; lower ≤ upper for revolute and prismatic joints), and link
//! inertials (origin xyz and rpy, mass finite in [0, [`MAX_MASS`]], inertia entries
//! finite and at most [`MAX_INERTIA`], the tensor positive semidefinite with
//! principal moments obeying the triangle inequality, up to [`INERTIA_TOLERANCE`]).
//! Numbers urdf-rs parses but the loader never reads are not checked: `<mimic>`
//! (a mimic joint on the chain is refused; off the chain it is held at 0),
//! `<dynamics>`, `<calibration>`, `<safety_controller>`, the URDF 1.2 limits
//! `acceleration`/`deceleration`/`jerk` (∞ by default) and geometry sizes.

use std::collections::HashMap;

use nalgebra::{Matrix3, Vector3};

use super::{Inertial, Joint, JointKind, Model, ModelError, Placement};

/// Largest accepted URDF text, bytes (1 MiB: a detailed URDF without meshes is far
/// less, and [`MAX_LINKS`] links of rich inertials fit). The service's body limit
/// (`service::MAX_BODY_BYTES`) is derived from it, so that a URDF this long fits in
/// a request however it is escaped.
pub const MAX_URDF_BYTES: usize = 1 << 20;
/// Deepest accepted element nesting (a URDF needs about 4).
pub const MAX_XML_DEPTH: usize = 32;
/// Most links (and most joints) accepted.
pub const MAX_LINKS: usize = 1000;

/// Largest accepted |length|, m (origins, centres of mass, prismatic limits), and
/// |angle|, rad (rpy, revolute limits: 1000 rad is 159 turns, far beyond any joint).
///
/// Why caps at all: with every length ≤ 1e3 m, mass ≤ [`MAX_MASS`], inertia ≤
/// [`MAX_INERTIA`] and at most [`MAX_LINKS`] links, the composite inertias are below
/// about 1e3 · (1e6 + 1e6 · (6.4e4 m of reach)²) ≈ 4e21, and the products the
/// dynamics form from them (RNEA, CRBA, their interval and dual versions over unit
/// velocities, gravity ≤ [`crate::robot::MAX_GRAVITY`]) stay hundreds of orders of
/// magnitude below f64's 1.8e308: no overflow to ∞ and so no NaN (∞ − ∞) can reach
/// the eigenvalue and singular-value solvers. A model whose bounds exceed gaintune's
/// 1e12 number range is refused later with a message (`RobotBounds::new`), not a
/// wrong number. The caps are physical: the largest industrial robots reach a few
/// metres and carry a few tonnes.
pub const MAX_LENGTH: f64 = 1e3;
/// Largest accepted link mass, kg (see [`MAX_LENGTH`] for why there is a cap).
pub const MAX_MASS: f64 = 1e6;
/// Largest accepted |inertia entry|, kg m² (see [`MAX_LENGTH`]).
pub const MAX_INERTIA: f64 = 1e6;
/// Shortest accepted joint axis before it is normalised: a shorter one is almost
/// surely a typo, and dividing by it would amplify its rounding error.
pub const MIN_AXIS_NORM: f64 = 1e-9;
/// Relative tolerance of the inertia checks: the smallest principal moment may be
/// −tol and each moment may exceed the sum of the other two by tol, with tol =
/// `INERTIA_TOLERANCE` · (largest moment) + 1e-12 kg m², so tensors rounded to six
/// significant digits pass (a thin rod has ixx + iyy = izz exactly).
pub const INERTIA_TOLERANCE: f64 = 1e-6;

/// Why a URDF was refused. Each names what it is about.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UrdfError {
    #[error("the URDF is {bytes} bytes; at most {max} are accepted")]
    TooLarge { bytes: usize, max: usize },
    #[error("the URDF nests elements {depth} deep; at most {max} are accepted")]
    TooDeep { depth: usize, max: usize },
    #[error("the URDF has {what} declarations; they are not accepted (no entity expansion)")]
    Declaration { what: &'static str },
    #[error("not a valid URDF: {0}")]
    Parse(String),
    #[error("the URDF has {count} {what}; at most {max} are accepted")]
    TooMany {
        what: &'static str,
        count: usize,
        max: usize,
    },
    #[error("joint {joint}: {detail}")]
    Joint { joint: String, detail: String },
    #[error("link {link}: {detail}")]
    Link { link: String, detail: String },
    #[error("tip link {tip:?} is not in the URDF (links: {known})")]
    UnknownTip { tip: String, known: String },
    #[error("{0}")]
    Structure(String),
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// Refuses oversized, deeply nested or declaration-carrying text before any parsing.
fn screen(text: &str) -> Result<(), UrdfError> {
    if text.len() > MAX_URDF_BYTES {
        return Err(UrdfError::TooLarge {
            bytes: text.len(),
            max: MAX_URDF_BYTES,
        });
    }
    let upper = text.to_ascii_uppercase();
    if upper.contains("<!DOCTYPE") {
        return Err(UrdfError::Declaration { what: "<!DOCTYPE" });
    }
    if upper.contains("<!ENTITY") {
        return Err(UrdfError::Declaration { what: "<!ENTITY" });
    }
    // Element depth: scan tags, skipping quoted attribute values, comments, <? ?>.
    let bytes = text.as_bytes();
    let (mut i, mut depth, mut max_depth) = (0usize, 0usize, 0usize);
    let mut owner = String::new();
    while i < bytes.len() {
        if bytes[i] != b'<' {
            i += 1;
            continue;
        }
        if text[i..].starts_with("<!--") {
            i = text[i..].find("-->").map_or(bytes.len(), |e| i + e + 3);
            continue;
        }
        let closing = bytes.get(i + 1) == Some(&b'/');
        let special = matches!(bytes.get(i + 1), Some(b'?') | Some(b'!'));
        let mut j = i + 1;
        let mut quote: Option<u8> = None;
        while j < bytes.len() {
            let b = bytes[j];
            match quote {
                Some(qc) if b == qc => quote = None,
                Some(_) => {}
                None if b == b'"' || b == b'\'' => quote = Some(b),
                None if b == b'>' => break,
                None => {}
            }
            j += 1;
        }
        let self_closing = j > 0 && j < bytes.len() && bytes[j - 1] == b'/';
        if !special {
            if closing {
                depth = depth.saturating_sub(1);
            } else if !self_closing {
                depth += 1;
                max_depth = max_depth.max(depth);
                if max_depth > MAX_XML_DEPTH {
                    return Err(UrdfError::TooDeep {
                        depth: max_depth,
                        max: MAX_XML_DEPTH,
                    });
                }
            }
        }
        if !special && !closing {
            check_tag_numbers(&text[i + 1..j.min(bytes.len())], &mut owner)?;
        }
        i = j + 1;
    }
    Ok(())
}

/// The numeric attributes the loader reads, by element, and how many numbers each
/// holds.
const NUMERIC_ATTRIBUTES: [(&str, &str, usize); 15] = [
    ("origin", "xyz", 3),
    ("origin", "rpy", 3),
    ("axis", "xyz", 3),
    ("mass", "value", 1),
    ("inertia", "ixx", 1),
    ("inertia", "ixy", 1),
    ("inertia", "ixz", 1),
    ("inertia", "iyy", 1),
    ("inertia", "iyz", 1),
    ("inertia", "izz", 1),
    ("limit", "lower", 1),
    ("limit", "upper", 1),
    ("limit", "effort", 1),
    ("limit", "velocity", 1),
    ("dynamics", "damping", 1),
];

/// Every token of a numeric attribute of one tag must be a number, and as many as
/// the attribute holds: urdf-rs would skip a token it cannot read (`xyz="1 abc 2 3"`
/// read as [1, 2, 3]). `owner` tracks the joint or link being read, to name it.
fn check_tag_numbers(tag: &str, owner: &mut String) -> Result<(), UrdfError> {
    let tag = tag.trim_end_matches('/');
    let (name, mut rest) = tag.split_once(char::is_whitespace).unwrap_or((tag, ""));
    let mut attributes = Vec::new();
    while let Some(eq) = rest.find('=') {
        let key = rest[..eq].trim();
        let after = rest[eq + 1..].trim_start();
        let Some(quote) = after.chars().next().filter(|c| *c == '"' || *c == '\'') else {
            break;
        };
        let Some(end) = after[1..].find(quote) else {
            break;
        };
        attributes.push((key, &after[1..1 + end]));
        rest = &after[end + 2..];
    }
    if matches!(name, "joint" | "link")
        && let Some((_, n)) = attributes.iter().find(|(k, _)| *k == "name")
    {
        *owner = format!("{name} {n}");
    }
    for (key, value) in attributes {
        let Some((_, _, count)) = NUMERIC_ATTRIBUTES
            .iter()
            .find(|(element, k, _)| *element == name && *k == key)
        else {
            continue;
        };
        let tokens: Vec<&str> = value.split_whitespace().collect();
        let at = if owner.is_empty() {
            "the URDF"
        } else {
            owner.as_str()
        };
        let bad = |detail: String| {
            UrdfError::Structure(format!("{at}: <{name} {key}=\"{value}\">: {detail}"))
        };
        if let Some(t) = tokens.iter().find(|t| t.parse::<f64>().is_err()) {
            return Err(bad(format!("{t:?} is not a number")));
        }
        if tokens.len() != *count {
            return Err(bad(format!("needs {count} numbers, got {}", tokens.len())));
        }
    }
    Ok(())
}

fn placement(p: &urdf_rs::Pose) -> Placement {
    Placement::from_xyz_rpy(p.xyz.0, p.rpy.0)
}

fn compose(a: &Placement, b: &Placement) -> Placement {
    Placement {
        rotation: a.rotation * b.rotation,
        translation: a.translation + a.rotation * b.translation,
    }
}

/// `what` must be finite and |value| ≤ `max`.
fn check_value(what: &str, v: f64, max: f64) -> Result<(), String> {
    if !v.is_finite() {
        Err(format!("{what} must be finite, got {v}"))
    } else if v.abs() > max {
        Err(format!(
            "{what} must be at most {max:e} in magnitude, got {v}"
        ))
    } else {
        Ok(())
    }
}

/// `<origin xyz rpy>` of `what` ("origin" or "inertial origin").
fn check_pose(what: &str, p: &urdf_rs::Pose) -> Result<(), String> {
    for (attr, v) in [("xyz", &p.xyz.0), ("rpy", &p.rpy.0)] {
        for (i, x) in v.iter().enumerate() {
            check_value(&format!("{what} {attr}[{i}]"), *x, MAX_LENGTH)?;
        }
    }
    Ok(())
}

/// The numbers of one joint that the loader reads (see the module doc).
fn check_joint_numbers(j: &urdf_rs::Joint) -> Result<(), String> {
    check_pose("origin", &j.origin)?;
    let axis = &j.axis.xyz.0;
    for (i, x) in axis.iter().enumerate() {
        check_value(&format!("axis xyz[{i}]"), *x, MAX_LENGTH)?;
    }
    let norm = Vector3::from(*axis).norm();
    if norm < MIN_AXIS_NORM {
        return Err(format!(
            "axis xyz must be a direction (norm ≥ {MIN_AXIS_NORM:e}), got {axis:?}"
        ));
    }
    let l = &j.limit;
    for (attr, v) in [
        ("lower", l.lower),
        ("upper", l.upper),
        ("effort", l.effort),
        ("velocity", l.velocity),
    ] {
        let max = if matches!(attr, "lower" | "upper") {
            MAX_LENGTH
        } else {
            crate::bounds::MAX_MAGNITUDE
        };
        check_value(&format!("limit {attr}"), v, max)?;
    }
    if matches!(
        j.joint_type,
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic
    ) && l.lower > l.upper
    {
        return Err(format!(
            "limit lower must be ≤ upper, got lower {}, upper {}",
            l.lower, l.upper
        ));
    }
    Ok(())
}

/// The numbers of one link's inertial, and that it is a physical rigid body.
fn check_link_numbers(link: &urdf_rs::Link) -> Result<(), String> {
    let i = &link.inertial;
    check_pose("inertial origin", &i.origin)?;
    let m = i.mass.value;
    if !(m.is_finite() && (0.0..=MAX_MASS).contains(&m)) {
        return Err(format!(
            "inertial mass must be finite and from 0 to {MAX_MASS:e} kg, got {m}"
        ));
    }
    let t = &i.inertia;
    for (attr, v) in [
        ("ixx", t.ixx),
        ("ixy", t.ixy),
        ("ixz", t.ixz),
        ("iyy", t.iyy),
        ("iyz", t.iyz),
        ("izz", t.izz),
    ] {
        check_value(&format!("inertia {attr}"), v, MAX_INERTIA)?;
    }
    // Finite and capped: the symmetric eigen-solver is safe on it.
    let tensor = Matrix3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    let e = tensor.symmetric_eigenvalues();
    let (lo, hi) = (e.min(), e.max());
    let tol = INERTIA_TOLERANCE * hi.abs() + 1e-12;
    if lo < -tol {
        return Err(format!(
            "inertia must be positive semidefinite, principal moments {:?}",
            [e[0], e[1], e[2]]
        ));
    }
    let sum: f64 = e.iter().sum();
    if e.iter().any(|&k| k > sum - k + tol) {
        return Err(format!(
            "inertia is not a rigid body's: each principal moment must be at most the sum of the other two, got {:?}",
            [e[0], e[1], e[2]]
        ));
    }
    Ok(())
}

/// Checks every number of the document the loader reads, naming the joint or link.
fn check_numbers(robot: &urdf_rs::Robot) -> Result<(), UrdfError> {
    for link in &robot.links {
        check_link_numbers(link).map_err(|detail| UrdfError::Link {
            link: link.name.clone(),
            detail,
        })?;
    }
    for j in &robot.joints {
        check_joint_numbers(j).map_err(|detail| UrdfError::Joint {
            joint: j.name.clone(),
            detail,
        })?;
    }
    Ok(())
}

/// A link's inertial in its own frame (URDF gives the tensor in the inertial frame).
/// Its numbers have passed [`check_numbers`].
fn link_inertial(link: &urdf_rs::Link) -> Result<Inertial, UrdfError> {
    let i = &link.inertial;
    let t = &i.inertia;
    let frame = placement(&i.origin);
    let tensor = Matrix3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    Ok(Inertial {
        mass: i.mass.value,
        com: frame.translation,
        inertia: frame.rotation * tensor * frame.rotation.transpose(),
    })
}

/// Inertial `b` (in a frame placed at `at` in the body frame) added to `a`.
pub(crate) fn merge_inertial(a: &Inertial, b: &Inertial, at: &Placement) -> Inertial {
    let b_com = at.translation + at.rotation * b.com;
    let b_inertia = at.rotation * b.inertia * at.rotation.transpose();
    let mass = a.mass + b.mass;
    if mass <= 0.0 {
        return Inertial {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: a.inertia + b_inertia,
        };
    }
    let com = (a.com * a.mass + b_com * b.mass) / mass;
    let shift = |m: f64, d: Vector3<f64>| (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * m;
    Inertial {
        mass,
        com,
        inertia: a.inertia + shift(a.mass, a.com - com) + b_inertia + shift(b.mass, b_com - com),
    }
}

/// A movable joint's kind and limits (None: the whole circle).
type Movable = (JointKind, Option<[f64; 2]>);

/// How a URDF joint is used: None for a fixed joint.
fn joint_kind(j: &urdf_rs::Joint) -> Result<Option<Movable>, UrdfError> {
    let err = |detail: String| UrdfError::Joint {
        joint: j.name.clone(),
        detail,
    };
    let limits = |kind: &str| -> Result<Option<[f64; 2]>, UrdfError> {
        let (lo, hi) = (j.limit.lower, j.limit.upper);
        if lo.is_nan() || hi.is_nan() {
            return Err(err(format!("{kind} limits must be numbers")));
        }
        if lo.is_infinite() || hi.is_infinite() {
            return Ok(None);
        }
        if lo >= hi {
            return Err(err(format!(
                "a {kind} joint needs <limit lower=.. upper=..> with lower < upper, got lower {lo}, upper {hi}{}",
                if kind == "revolute" {
                    " (use type=\"continuous\" for an unlimited joint)"
                } else {
                    ""
                }
            )));
        }
        Ok(Some([lo, hi]))
    };
    match j.joint_type {
        urdf_rs::JointType::Fixed => Ok(None),
        urdf_rs::JointType::Continuous => Ok(Some((JointKind::Revolute, None))),
        urdf_rs::JointType::Revolute => {
            let l = limits("revolute")?;
            // A revolute joint with a range of 2π or more covers the whole circle.
            let l = l.filter(|[lo, hi]| hi - lo < std::f64::consts::TAU);
            Ok(Some((JointKind::Revolute, l)))
        }
        urdf_rs::JointType::Prismatic => match limits("prismatic")? {
            Some(l) => Ok(Some((JointKind::Prismatic, Some(l)))),
            None => Err(err(
                "a prismatic joint needs finite limits (bounds are computed over them)".into(),
            )),
        },
        ref other => Err(err(format!(
            "type {other:?} is not supported (revolute, continuous, prismatic and fixed are)"
        ))),
    }
}

/// Screens, parses and checks a URDF document: the steps every reader here takes
/// before it looks at the tree.
fn read_checked(text: &str) -> Result<urdf_rs::Robot, UrdfError> {
    screen(text)?;
    let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Parse(e.to_string()))?;
    for (what, count) in [("links", robot.links.len()), ("joints", robot.joints.len())] {
        if count > MAX_LINKS {
            return Err(UrdfError::TooMany {
                what,
                count,
                max: MAX_LINKS,
            });
        }
    }
    check_numbers(&robot)?;
    Ok(robot)
}

/// A leaf link of a URDF tree: where a chain for `tip` can end.
#[derive(Debug, Clone, PartialEq)]
pub struct TipCandidate {
    pub link: String,
    /// Movable joints between the root and this link.
    pub movable_joints: usize,
}

/// A movable joint as the URDF states it, for a form to prefill from.
#[derive(Debug, Clone, PartialEq)]
pub struct JointOutline {
    pub name: String,
    /// `<limit effort>`, N m (N for a prismatic joint); `None` when 0 or absent.
    pub effort: Option<f64>,
}

/// What a URDF offers before a chain is chosen: its leaves, most movable joints first
/// (ties by name), and its movable joints' effort limits.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfOutline {
    pub tips: Vec<TipCandidate>,
    pub joints: Vec<JointOutline>,
}

/// Reads the outline of a URDF document (text) with the loader's screening and
/// number checks. Structural faults a chain would hit (cycles, several roots) are left
/// to [`model_from_urdf`]; a tree whose links are not all reachable lists what is.
pub fn urdf_outline(text: &str) -> Result<UrdfOutline, UrdfError> {
    let robot = read_checked(text)?;
    let parent_of: HashMap<&str, &urdf_rs::Joint> = robot
        .joints
        .iter()
        .map(|j| (j.child.link.as_str(), j))
        .collect();
    let has_child: std::collections::HashSet<&str> = robot
        .joints
        .iter()
        .map(|j| j.parent.link.as_str())
        .collect();
    let mut tips: Vec<TipCandidate> = robot
        .links
        .iter()
        .filter(|l| !has_child.contains(l.name.as_str()))
        .map(|l| {
            let mut movable = 0usize;
            let mut at = l.name.as_str();
            // At most one step per joint: a cycle cannot loop here.
            for _ in 0..=robot.joints.len() {
                let Some(j) = parent_of.get(at) else { break };
                if !matches!(j.joint_type, urdf_rs::JointType::Fixed) {
                    movable += 1;
                }
                at = j.parent.link.as_str();
            }
            TipCandidate {
                link: l.name.clone(),
                movable_joints: movable,
            }
        })
        .collect();
    tips.sort_by(|a, b| {
        b.movable_joints
            .cmp(&a.movable_joints)
            .then_with(|| a.link.cmp(&b.link))
    });
    let joints = robot
        .joints
        .iter()
        .filter(|j| !matches!(j.joint_type, urdf_rs::JointType::Fixed))
        .map(|j| JointOutline {
            name: j.name.clone(),
            effort: (j.limit.effort > 0.0).then_some(j.limit.effort),
        })
        .collect();
    Ok(UrdfOutline { tips, joints })
}

/// Reads a URDF document (text, never a path) into the model of the chain from the
/// root link to `tip`. Without `tip`, the leaf with the most movable joints above it
/// is used when it is unique. `gravity` is in the root link's frame, m/s².
pub fn model_from_urdf(
    text: &str,
    tip: Option<&str>,
    gravity: Vector3<f64>,
) -> Result<Model, UrdfError> {
    let robot = read_checked(text)?;
    let mut link_index: HashMap<&str, usize> = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if link_index.insert(l.name.as_str(), i).is_some() {
            return Err(UrdfError::Link {
                link: l.name.clone(),
                detail: "defined twice".into(),
            });
        }
    }
    // The joint that has each link as its child.
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    for (ji, j) in robot.joints.iter().enumerate() {
        let lookup = |name: &str, role: &str| {
            link_index
                .get(name)
                .copied()
                .ok_or_else(|| UrdfError::Joint {
                    joint: j.name.clone(),
                    detail: format!("{role} link {name:?} is not defined"),
                })
        };
        let p = lookup(&j.parent.link, "parent")?;
        let c = lookup(&j.child.link, "child")?;
        if parent_joint[c].is_some() {
            return Err(UrdfError::Joint {
                joint: j.name.clone(),
                detail: format!("link {:?} already has a parent joint", j.child.link),
            });
        }
        parent_joint[c] = Some(ji);
        children[p].push(ji);
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&l| parent_joint[l].is_none())
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(UrdfError::Structure(
                "the URDF has no root link (the joints form a cycle)".into(),
            ));
        }
        many => {
            let names: Vec<&str> = many.iter().map(|&l| robot.links[l].name.as_str()).collect();
            return Err(UrdfError::Structure(format!(
                "the URDF has several root links ({}); it must be one tree",
                names.join(", ")
            )));
        }
    };
    // Reject cycles (a link reachable twice) and find depths of movable joints.
    let mut movable_above = vec![usize::MAX; robot.links.len()];
    movable_above[root] = 0;
    let mut stack = vec![root];
    let mut visited = 1usize;
    while let Some(l) = stack.pop() {
        for &ji in &children[l] {
            let j = &robot.joints[ji];
            let c = link_index[j.child.link.as_str()];
            let is_movable = !matches!(j.joint_type, urdf_rs::JointType::Fixed);
            movable_above[c] = movable_above[l] + usize::from(is_movable);
            visited += 1;
            stack.push(c);
        }
    }
    if visited != robot.links.len() {
        return Err(UrdfError::Structure(
            "some links are not reachable from the root (the joints form a cycle)".into(),
        ));
    }
    let tip_link = match tip {
        Some(name) => *link_index.get(name).ok_or_else(|| UrdfError::UnknownTip {
            tip: name.into(),
            known: robot
                .links
                .iter()
                .map(|l| l.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        })?,
        None => {
            let leaves: Vec<usize> = (0..robot.links.len())
                .filter(|&l| children[l].is_empty())
                .collect();
            let best = leaves.iter().map(|&l| movable_above[l]).max().unwrap_or(0);
            let candidates: Vec<usize> = leaves
                .into_iter()
                .filter(|&l| movable_above[l] == best)
                .collect();
            // Several leaves under the same last movable joint are one chain.
            let last_movable = |mut l: usize| -> Option<usize> {
                while let Some(ji) = parent_joint[l] {
                    let j = &robot.joints[ji];
                    if !matches!(j.joint_type, urdf_rs::JointType::Fixed) {
                        return Some(ji);
                    }
                    l = link_index[j.parent.link.as_str()];
                }
                None
            };
            let first = candidates.first().copied().unwrap_or(root);
            if candidates
                .iter()
                .any(|&l| last_movable(l) != last_movable(first))
            {
                let names: Vec<&str> = candidates
                    .iter()
                    .map(|&l| robot.links[l].name.as_str())
                    .collect();
                return Err(UrdfError::Structure(format!(
                    "the tree has several chains of {best} movable joints (tips {}); give \"tip\"",
                    names.join(", ")
                )));
            }
            first
        }
    };
    // The chain of joints from the root to the tip.
    let mut chain: Vec<usize> = Vec::new();
    let mut l = tip_link;
    while let Some(ji) = parent_joint[l] {
        chain.push(ji);
        l = link_index[robot.joints[ji].parent.link.as_str()];
    }
    chain.reverse();
    let on_chain: Vec<bool> = {
        let mut v = vec![false; robot.joints.len()];
        for &ji in &chain {
            v[ji] = true;
        }
        v
    };

    // Walk the chain. `pending` is the placement of the current link's frame in the
    // current moving body's frame (the child frame of the last movable joint).
    let mut joints: Vec<Joint> = Vec::new();
    let mut pending = Placement::identity();
    let mut current_link = root;
    let mut tip_point = Vector3::zeros();
    let mut chain_iter = chain.iter().peekable();
    loop {
        // Rigid mass of the current link and of the off-chain subtrees hanging from it.
        if !joints.is_empty() {
            let mut extra = vec![(current_link, pending)];
            while let Some((link, at)) = extra.pop() {
                let inertial = link_inertial(&robot.links[link])?;
                if let Some(body) = joints.last_mut().map(|j| &mut j.body) {
                    *body = merge_inertial(body, &inertial, &at);
                }
                for &ji in &children[link] {
                    if on_chain[ji] {
                        continue;
                    }
                    let j = &robot.joints[ji];
                    let c = link_index[j.child.link.as_str()];
                    extra.push((c, compose(&at, &placement(&j.origin))));
                }
            }
        }
        if current_link == tip_link {
            tip_point = pending.translation;
        }
        let Some(&ji) = chain_iter.next() else {
            break;
        };
        let j = &robot.joints[ji];
        if j.mimic.is_some() {
            return Err(UrdfError::Joint {
                joint: j.name.clone(),
                detail: "mimic joints are not supported on the chain".into(),
            });
        }
        let origin = compose(&pending, &placement(&j.origin));
        match joint_kind(j)? {
            None => pending = origin,
            Some((kind, limits)) => {
                if joints.len() >= crate::bounds::MAX_DOF {
                    return Err(UrdfError::Joint {
                        joint: j.name.clone(),
                        detail: format!(
                            "the chain has more than {} movable joints",
                            crate::bounds::MAX_DOF
                        ),
                    });
                }
                let parent = joints.len().checked_sub(1);
                joints.push(Joint {
                    name: j.name.clone(),
                    kind,
                    parent,
                    origin,
                    axis: Vector3::from(j.axis.xyz.0),
                    limits,
                    body: Inertial::point(0.0, Vector3::zeros()),
                });
                pending = Placement::identity();
            }
        }
        current_link = link_index[j.child.link.as_str()];
    }
    if joints.is_empty() {
        return Err(UrdfError::Structure(format!(
            "the chain from {} to {} has no movable joint",
            robot.links[root].name, robot.links[tip_link].name
        )));
    }
    let last = joints.len() - 1;
    let model = Model::new(robot.name.clone(), joints, gravity)?
        .with_tip(last, tip_point)
        .with_tip_name(robot.links[tip_link].name.clone());
    model.check_moves_mass()?;
    Ok(model)
}
