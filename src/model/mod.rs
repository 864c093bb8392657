//! Robot models: immutable data (Pinocchio's model/data split); the algorithms over a
//! model are free functions in [`dynamics`].
//!
//! A [`Model`] is a kinematic tree of revolute and prismatic joints in topological
//! order (every joint's parent comes before it). Each joint carries the rigid body it
//! moves. Frames follow URDF: joint `i`'s frame sits at `origin` in its parent body's
//! frame, and the joint moves about (or along) `axis`, given in its own frame; body
//! `i`'s frame is joint `i`'s frame after the motion.

pub mod bounds;
pub mod dynamics;
mod kinetic;
pub mod presets;
pub mod scalar;
mod spatial;
mod trig;
pub mod urdf;

use nalgebra::{Matrix3, Vector3};

/// The kind of a joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, q in rad.
    Revolute,
    /// Translation along the axis, q in m.
    Prismatic,
}

/// A rigid transform: `rotation` maps child-frame coordinates to parent-frame ones and
/// `translation` is the child origin in the parent frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Placement {
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }
    /// A pure translation.
    pub fn translation(x: f64, y: f64, z: f64) -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::new(x, y, z),
        }
    }
    /// URDF's `<origin xyz rpy>`: R = Rz(yaw)·Ry(pitch)·Rx(roll).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let rotation = nalgebra::Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        Self {
            rotation: *rotation.matrix(),
            translation: Vector3::from(xyz),
        }
    }
}

/// Mass properties of a rigid body, in the body's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass, m.
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, kg m², symmetric positive semidefinite.
    pub inertia: Matrix3<f64>,
}

impl Inertial {
    /// A point mass at `com`.
    pub fn point(mass: f64, com: Vector3<f64>) -> Self {
        Self {
            mass,
            com,
            inertia: Matrix3::zeros(),
        }
    }
}

/// One joint and the body it moves.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// Index of the parent joint, `None` for a joint on the base.
    pub parent: Option<usize>,
    /// The joint frame in the parent body's frame at q = 0.
    pub origin: Placement,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Position limits `[lower, upper]`, or `None` for a continuous joint.
    pub limits: Option<[f64; 2]>,
    pub body: Inertial,
}

/// An immutable robot model.
#[derive(Clone, PartialEq)]
pub struct Model {
    pub name: String,
    pub joints: Vec<Joint>,
    /// Gravitational acceleration in the base frame, m/s², e.g. (0, 0, −9.81).
    pub gravity: Vector3<f64>,
    /// The body that carries the tip (where a payload goes), a joint index.
    pub tip_body: usize,
    /// The tip point in that body's frame, m.
    pub tip_point: Vector3<f64>,
    /// The tip's name (a URDF's tip link), when the model has one.
    pub tip_name: Option<String>,
    /// A constant inertia dⱼ added to M's diagonal per joint, kg m² (kg for a
    /// prismatic joint): a rotor's reflected inertia N²J_m seen through its gear
    /// (MuJoCo's `armature`). Empty: none. Every dynamics algorithm includes it
    /// (CRBA: Mⱼⱼ + dⱼ; RNEA: + dⱼq̈ⱼ; ABA: Dⱼ = SⱼᵀUⱼ + dⱼ); gravity and Coriolis
    /// do not depend on it.
    pub armature: Vec<f64>,
}

/// Written as the derived form would, with `armature` only when there is one, so
/// that a model without it prints (and hashes, `robot::ModelRobot::model_hash`) as
/// it did before the field existed.
impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut d = f.debug_struct("Model");
        d.field("name", &self.name)
            .field("joints", &self.joints)
            .field("gravity", &self.gravity)
            .field("tip_body", &self.tip_body)
            .field("tip_point", &self.tip_point)
            .field("tip_name", &self.tip_name);
        if !self.armature.is_empty() {
            d.field("armature", &self.armature);
        }
        d.finish()
    }
}

/// Why a model was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("joint {joint}: parent {parent} does not come before it")]
    Order { joint: String, parent: usize },
    #[error("joint {joint}: axis must be a non-zero finite vector, got {axis:?}")]
    Axis { joint: String, axis: [f64; 3] },
    #[error("joint {joint}: {what}")]
    Inertial { joint: String, what: String },
    #[error("the model has no joints")]
    Empty,
    #[error(
        "joint {joint} moves no mass: M(q) is singular (the links it moves have no mass or no inertia, e.g. a kinematics-only file without <inertial> elements); give the links it moves their <inertial> (mass, centre of mass, inertia), or use the vendor's URDF with dynamics"
    )]
    NoMass { joint: String },
    #[error("payload mass must be finite and ≥ 0, got {0}")]
    Payload(f64),
    #[error("the model has no joint {0}")]
    NoJoint(usize),
    #[error("armature must have one finite value ≥ 0 per joint, got {0:?}")]
    Armature(Vec<f64>),
}

impl Model {
    /// Validates the tree order, the axes (normalised here) and the inertials.
    pub fn new(
        name: impl Into<String>,
        mut joints: Vec<Joint>,
        gravity: Vector3<f64>,
    ) -> Result<Self, ModelError> {
        if joints.is_empty() {
            return Err(ModelError::Empty);
        }
        for (i, j) in joints.iter_mut().enumerate() {
            if let Some(p) = j.parent
                && p >= i
            {
                return Err(ModelError::Order {
                    joint: j.name.clone(),
                    parent: p,
                });
            }
            let norm = j.axis.norm();
            if !(norm.is_finite() && norm > 0.0) {
                return Err(ModelError::Axis {
                    joint: j.name.clone(),
                    axis: [j.axis.x, j.axis.y, j.axis.z],
                });
            }
            j.axis /= norm;
            let b = &j.body;
            if !(b.mass.is_finite() && b.mass >= 0.0) {
                return Err(ModelError::Inertial {
                    joint: j.name.clone(),
                    what: format!("mass must be finite and ≥ 0, got {}", b.mass),
                });
            }
            if !(b.inertia.iter().all(|x| x.is_finite()) && b.com.iter().all(|x| x.is_finite())) {
                return Err(ModelError::Inertial {
                    joint: j.name.clone(),
                    what: "inertia and centre of mass must be finite".into(),
                });
            }
            if !(j.origin.translation.iter().all(|v| v.is_finite())
                && j.origin.rotation.iter().all(|v| v.is_finite())
                && (j.origin.rotation.transpose() * j.origin.rotation - Matrix3::identity())
                    .abs()
                    .max()
                    <= 1e-9)
            {
                return Err(ModelError::Inertial {
                    joint: j.name.clone(),
                    what: "origin must be finite with an orthonormal rotation".into(),
                });
            }
            if (b.inertia - b.inertia.transpose()).abs().max() > 1e-9 * b.inertia.abs().max() {
                return Err(ModelError::Inertial {
                    joint: j.name.clone(),
                    what: "inertia must be symmetric".into(),
                });
            }
            // Exactly symmetric from here on: (a + b)/2 = (b + a)/2 in f64, and the
            // CRBA reads both triangles while the bounds may read one.
            j.body.inertia = (j.body.inertia + j.body.inertia.transpose()) * 0.5;
            let b = &j.body;
            let eig = b.inertia.symmetric_eigenvalues();
            if eig.iter().any(|&e| e < -1e-12 * b.inertia.abs().max()) {
                return Err(ModelError::Inertial {
                    joint: j.name.clone(),
                    what: format!("inertia must be positive semidefinite, eigenvalues {eig:?}"),
                });
            }
        }
        let tip_body = joints.len() - 1;
        Ok(Self {
            name: name.into(),
            joints,
            gravity,
            tip_body,
            tip_point: Vector3::zeros(),
            tip_name: None,
            armature: Vec::new(),
        })
    }

    /// The same model with `armature` added to M's diagonal (one entry per joint,
    /// each finite and ≥ 0; all zero leaves none).
    pub fn with_armature(&self, armature: &[f64]) -> Result<Self, ModelError> {
        if armature.len() != self.dof() || armature.iter().any(|a| !(a.is_finite() && *a >= 0.0)) {
            return Err(ModelError::Armature(armature.to_vec()));
        }
        let mut m = self.clone();
        m.armature = if armature.iter().all(|a| *a == 0.0) {
            Vec::new()
        } else {
            armature.to_vec()
        };
        Ok(m)
    }

    /// dⱼ of [`Self::armature`] (0 without one).
    #[inline]
    pub fn armature_of(&self, joint: usize) -> f64 {
        self.armature.get(joint).copied().unwrap_or(0.0)
    }

    /// The same model with its tip at `point` in body `body`'s frame (clamped to a
    /// valid body index).
    pub fn with_tip(mut self, body: usize, point: Vector3<f64>) -> Self {
        self.tip_body = body.min(self.joints.len() - 1);
        self.tip_point = point;
        self
    }

    /// The same model with its tip named (a URDF's tip link).
    pub fn with_tip_name(mut self, name: impl Into<String>) -> Self {
        self.tip_name = Some(name.into());
        self
    }

    /// The joints' names, in the order of q and of every per-joint array.
    pub fn joint_names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// The same model carrying a point mass `mass` (kg) at the tip.
    pub fn with_payload(&self, mass: f64) -> Result<Self, ModelError> {
        if !(mass.is_finite() && mass >= 0.0) {
            return Err(ModelError::Payload(mass));
        }
        let mut m = self.clone();
        let body = &mut m.joints[self.tip_body].body;
        *body = urdf::merge_inertial(
            body,
            &Inertial::point(mass, Vector3::zeros()),
            &Placement::translation(self.tip_point.x, self.tip_point.y, self.tip_point.z),
        );
        body.inertia = (body.inertia + body.inertia.transpose()) * 0.5;
        Ok(m)
    }

    /// The model with joint `joint`'s body at `mass` kg: its centre of mass kept and
    /// its rotational inertia scaled by the same ratio (a body of the same shape and
    /// density profile). Bestaoui's study varies "the mass of the third axis and the
    /// load" this way. Errors on a mass that is not finite and positive, or a joint
    /// out of range.
    pub fn with_body_mass(&self, joint: usize, mass: f64) -> Result<Self, ModelError> {
        if !(mass.is_finite() && mass > 0.0) {
            return Err(ModelError::Payload(mass));
        }
        let mut m = self.clone();
        let Some(j) = m.joints.get_mut(joint) else {
            return Err(ModelError::NoJoint(joint));
        };
        let ratio = if j.body.mass > 0.0 {
            mass / j.body.mass
        } else {
            0.0
        };
        j.body.mass = mass;
        j.body.inertia *= ratio;
        Ok(m)
    }

    /// Errors when some joint moves no mass (its articulated inertia vanishes at
    /// q = 0, so M(q) is singular there).
    pub fn check_moves_mass(&self) -> Result<(), ModelError> {
        let z = vec![0.0; self.dof()];
        if dynamics::aba(self, &z, &z, &z).is_some() {
            return Ok(());
        }
        let m = dynamics::mass_matrix(self, &z);
        let i = (0..self.dof())
            .min_by(|&a, &b| m[(a, a)].total_cmp(&m[(b, b)]))
            .unwrap_or(0);
        Err(ModelError::NoMass {
            joint: self.joints[i].name.clone(),
        })
    }

    /// Number of joints n (= the length of q).
    pub fn dof(&self) -> usize {
        self.joints.len()
    }
}
