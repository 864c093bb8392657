//! Built-in models with published parameters.

use nalgebra::{Matrix3, Vector3};

use super::{Inertial, Joint, JointKind, Model, Placement};

/// Where angle zero is for a planar 2R arm in a vertical plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AngleZero {
    /// q₁ from the horizontal: gravity terms in cos (Spong & Vidyasagar; Kasac Sec. 5).
    Horizontal,
    /// q₁ from the downward vertical: gravity terms in sin (Kelly et al.'s Pelican).
    Down,
}

/// Parameters of a planar 2R arm: lengths l, centre-of-mass distances lc (along each
/// link), masses m, and inertias I about the centre of mass (axis normal to the plane).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Planar2r {
    pub l1: f64,
    pub l2: f64,
    pub lc1: f64,
    pub lc2: f64,
    pub m1: f64,
    pub m2: f64,
    pub i1: f64,
    pub i2: f64,
    pub g: f64,
    pub angle_zero: AngleZero,
}

impl Planar2r {
    /// Kelly, Santibáñez, Loría, "Control of Robot Manipulators in Joint Space",
    /// Springer 2005, Table 5.1: the Pelican (angles from the downward vertical).
    pub const PELICAN: Planar2r = Planar2r {
        l1: 0.26,
        l2: 0.26,
        lc1: 0.0983,
        lc2: 0.0229,
        m1: 6.5225,
        m2: 2.0458,
        i1: 0.1213,
        i2: 0.0116,
        g: 9.81,
        angle_zero: AngleZero::Down,
    };

    /// A synthetic 2R arm of uniform rods consistent with Kasac's constants
    /// (λ_max{M} = 1.33; the entry-wise rules give k_c = 0.7, k_g = 75.46);
    /// shared/reference/README.md. Angles from the horizontal.
    pub const KASAC_2R: Planar2r = Planar2r {
        l1: 0.30936,
        l2: 0.30936,
        lc1: 0.15468,
        lc2: 0.15468,
        m1: 13.8933,
        m2: 3.6571,
        i1: 0.11081,
        i2: 0.029167,
        g: 9.81,
        angle_zero: AngleZero::Horizontal,
    };

    /// The same arm carrying a point mass `mass` (kg) at the tip (the end of link 2):
    /// link 2's mass, centre of mass and inertia absorb it.
    pub fn with_tip_payload(&self, mass: f64) -> Planar2r {
        let m2 = self.m2 + mass;
        if m2 <= 0.0 {
            return *self;
        }
        let lc2 = (self.m2 * self.lc2 + mass * self.l2) / m2;
        let i2 = self.i2 + self.m2 * (self.lc2 - lc2).powi(2) + mass * (self.l2 - lc2).powi(2);
        Planar2r {
            m2,
            lc2,
            i2,
            ..*self
        }
    }

    /// Closed-form forward dynamics q̈ = M⁻¹(τ − C(q, q̇)q̇ − g(q)) with the formulas of
    /// the reference notes (Spong & Vidyasagar form; g in cos or sin by `angle_zero`).
    /// `None` when M is singular.
    pub fn forward_dynamics(&self, q: [f64; 2], qd: [f64; 2], tau: [f64; 2]) -> Option<[f64; 2]> {
        let (s2, c2) = q[1].sin_cos();
        let m2lc2 = self.m2 * self.lc2;
        let m11 = self.m1 * self.lc1 * self.lc1
            + self.m2 * (self.l1 * self.l1 + self.lc2 * self.lc2 + 2.0 * self.l1 * self.lc2 * c2)
            + self.i1
            + self.i2;
        let m12 = m2lc2 * self.lc2 + self.m2 * self.l1 * self.lc2 * c2 + self.i2;
        let m22 = m2lc2 * self.lc2 + self.i2;
        let h = -self.m2 * self.l1 * self.lc2 * s2;
        let c = [
            h * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]),
            -h * qd[0] * qd[0],
        ];
        let a = (self.m1 * self.lc1 + self.m2 * self.l1) * self.g;
        let b = m2lc2 * self.g;
        let (t1, t12) = match self.angle_zero {
            AngleZero::Horizontal => (q[0].cos(), (q[0] + q[1]).cos()),
            AngleZero::Down => (q[0].sin(), (q[0] + q[1]).sin()),
        };
        let g = [a * t1 + b * t12, b * t12];
        let r = [tau[0] - c[0] - g[0], tau[1] - c[1] - g[1]];
        let det = m11 * m22 - m12 * m12;
        if !(det.is_finite() && det > 0.0) {
            return None;
        }
        Some([
            (m22 * r[0] - m12 * r[1]) / det,
            (m11 * r[1] - m12 * r[0]) / det,
        ])
    }

    /// The model: both joints about z, links along x; gravity along −y (horizontal
    /// zero) or +x (downward zero), so that the closed forms of the reference notes hold.
    pub fn model(&self, name: &str) -> Result<Model, super::ModelError> {
        let body = |m: f64, lc: f64, i: f64| Inertial {
            mass: m,
            com: Vector3::new(lc, 0.0, 0.0),
            inertia: Matrix3::from_diagonal(&Vector3::new(i, i, i)),
        };
        let joints = vec![
            Joint {
                name: "joint1".into(),
                kind: JointKind::Revolute,
                parent: None,
                origin: Placement::identity(),
                axis: Vector3::z(),
                limits: None,
                body: body(self.m1, self.lc1, self.i1),
            },
            Joint {
                name: "joint2".into(),
                kind: JointKind::Revolute,
                parent: Some(0),
                origin: Placement::translation(self.l1, 0.0, 0.0),
                axis: Vector3::z(),
                limits: None,
                body: body(self.m2, self.lc2, self.i2),
            },
        ];
        let gravity = match self.angle_zero {
            AngleZero::Horizontal => Vector3::new(0.0, -self.g, 0.0),
            AngleZero::Down => Vector3::new(self.g, 0.0, 0.0),
        };
        Ok(Model::new(name, joints, gravity)?.with_tip(1, Vector3::new(self.l2, 0.0, 0.0)))
    }
}

/// One link of a standard Denavit–Hartenberg table: frame i = frame i−1 ·
/// Rz(θ) · Tz(d) · Tx(a) · Rx(α), with θ = offset + q (revolute) or d = q (prismatic).
/// The centre of mass `r` and the inertia about it are in frame i (Corke's convention).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhLink {
    pub kind: JointKind,
    /// θ for a prismatic joint, the offset added to q for a revolute one, rad.
    pub theta: f64,
    /// d for a revolute joint, m (ignored for a prismatic joint: d = q).
    pub d: f64,
    pub a: f64,
    pub alpha: f64,
    pub mass: f64,
    pub r: [f64; 3],
    /// Principal moments (I_xx, I_yy, I_zz) about the centre of mass, kg m².
    pub inertia: [f64; 3],
    pub limits: Option<[f64; 2]>,
}

/// A serial chain from a standard DH table, with gravity (0, 0, −g) in frame 0 and
/// the tip at frame n's origin.
pub fn dh_model(name: &str, links: &[DhLink], g: f64) -> Result<Model, super::ModelError> {
    let rz = |t: f64| Placement::from_xyz_rpy([0.0; 3], [0.0, 0.0, t]);
    let compose = |a: &Placement, b: &Placement| Placement {
        rotation: a.rotation * b.rotation,
        translation: a.translation + a.rotation * b.translation,
    };
    let mut joints = Vec::with_capacity(links.len());
    // The fixed part of the previous link, from the previous joint's frame.
    let mut previous = Placement::identity();
    let mut tip = Vector3::zeros();
    for (i, l) in links.iter().enumerate() {
        // Joint frame: previous fixed part, then the constant rotation θ (prismatic)
        // or the offset (revolute); the motion is about/along its z.
        let origin = compose(&previous, &rz(l.theta));
        let d = match l.kind {
            JointKind::Revolute => l.d,
            JointKind::Prismatic => 0.0,
        };
        // Frame i in the joint's moving frame: Tz(d) · Tx(a) · Rx(α).
        let fixed = Placement::from_xyz_rpy([l.a, 0.0, d], [l.alpha, 0.0, 0.0]);
        let com = fixed.translation + fixed.rotation * Vector3::from(l.r);
        let inertia = fixed.rotation
            * Matrix3::from_diagonal(&Vector3::from(l.inertia))
            * fixed.rotation.transpose();
        joints.push(Joint {
            name: format!("joint{}", i + 1),
            kind: l.kind,
            parent: i.checked_sub(1),
            origin,
            axis: Vector3::z(),
            limits: l.limits,
            body: Inertial {
                mass: l.mass,
                com,
                inertia,
            },
        });
        tip = fixed.translation;
        previous = fixed;
    }
    let n = joints.len();
    Ok(Model::new(name, joints, Vector3::new(0.0, 0.0, -g))?.with_tip(n.saturating_sub(1), tip))
}

/// The Stanford (Scheinman) arm's first three joints (R R P), from Corke's Robotics
/// Toolbox for Python, `models/DH/Stanford.py` (kinematics: Stanford AIM-177 Fig. 2.3;
/// dynamics: Paul 1981, Tables 6.5–6.6), joint limits included (±170°, and the
/// prism from 12 to 50 inches).
///
/// Centre-of-mass reading: the toolbox's offsets for links 2 and 3 (−1.054 m and
/// −6.447 m) are ten times too large for a 1.3 m arm (centimetres read as
/// decimetres); this preset uses −0.1054 m and −0.6447 m. The wrist (links 4–6) is
/// left out, as in Bestaoui's study of the first three joints. Angles: standard DH,
/// q = 0 is the toolbox's zero pose; gravity along −z₀.
pub fn stanford_arm_3() -> Result<Model, super::ModelError> {
    let deg = std::f64::consts::PI / 180.0;
    let inch = 0.0254;
    let half_pi = std::f64::consts::FRAC_PI_2;
    let links = [
        DhLink {
            kind: JointKind::Revolute,
            theta: 0.0,
            d: 0.412,
            a: 0.0,
            alpha: -half_pi,
            mass: 9.29,
            r: [0.0, 0.0175, -0.1105],
            inertia: [0.276, 0.255, 0.071],
            limits: Some([-170.0 * deg, 170.0 * deg]),
        },
        DhLink {
            kind: JointKind::Revolute,
            theta: 0.0,
            d: 0.154,
            a: 0.0,
            alpha: half_pi,
            mass: 5.01,
            r: [0.0, -0.1054, 0.0],
            inertia: [0.108, 0.018, 0.100],
            limits: Some([-170.0 * deg, 170.0 * deg]),
        },
        DhLink {
            kind: JointKind::Prismatic,
            theta: -half_pi,
            d: 0.0,
            a: 0.0203,
            alpha: 0.0,
            mass: 4.25,
            r: [0.0, 0.0, -0.6447],
            inertia: [2.51, 2.51, 0.006],
            limits: Some([12.0 * inch, 50.0 * inch]),
        },
    ];
    dh_model("stanford_arm_3", &links, 9.81)
}

/// Arimoto & Miyazaki's 3-DOF "standard manipulator" (Sec. 1, Fig. 1): a base turning
/// about the vertical (θ₁), and two links bending in a vertical plane (θ₂ from the
/// upward vertical, θ₃ relative). No numbers are published: every parameter is the
/// user's. The model reproduces the printed R(θ) exactly, and P(θ) of eq. (2) with
/// the first coefficient read as (m₂s₂ + m₃l₂) (the transcription's "m₃s₂" is a slip:
/// link 3's centre of mass rides at the end of link 2, l₂ from joint 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arimoto3dof {
    pub m2: f64,
    pub m3: f64,
    /// Length of link 2 (joint 1 to joint 2), m.
    pub l2: f64,
    /// Centre-of-mass distances of links 2 and 3 from their joints, m.
    pub s2: f64,
    pub s3: f64,
    /// Length of link 3, m: where a payload sits (it does not enter R(θ) or P(θ)).
    pub l3: f64,
    /// I₁z: link 1 about the vertical axis, kg m².
    pub i1z: f64,
    /// Link 2's moments about its joint axis (x), the other normal (y), its length (z).
    pub i2: [f64; 3],
    pub i3: [f64; 3],
    pub g: f64,
}

impl Arimoto3dof {
    /// Illustrative values (not from the paper, which prints none): a 1 m, 20 kg arm.
    pub const EXAMPLE: Arimoto3dof = Arimoto3dof {
        m2: 10.0,
        m3: 5.0,
        l2: 0.5,
        s2: 0.25,
        s3: 0.25,
        l3: 0.5,
        i1z: 0.5,
        i2: [0.21, 0.21, 0.02],
        i3: [0.1, 0.1, 0.01],
        g: 9.81,
    };

    pub fn model(&self, name: &str) -> Result<Model, super::ModelError> {
        let body = |m: f64, s: f64, i: [f64; 3]| Inertial {
            mass: m,
            com: Vector3::new(0.0, 0.0, s),
            inertia: Matrix3::from_diagonal(&Vector3::from(i)),
        };
        let joints = vec![
            Joint {
                name: "theta1".into(),
                kind: JointKind::Revolute,
                parent: None,
                origin: Placement::identity(),
                axis: Vector3::z(),
                limits: None,
                body: Inertial {
                    mass: 0.0,
                    com: Vector3::zeros(),
                    inertia: Matrix3::from_diagonal(&Vector3::new(0.0, 0.0, self.i1z)),
                },
            },
            Joint {
                name: "theta2".into(),
                kind: JointKind::Revolute,
                parent: Some(0),
                origin: Placement::identity(),
                axis: Vector3::x(),
                limits: None,
                body: body(self.m2, self.s2, self.i2),
            },
            Joint {
                name: "theta3".into(),
                kind: JointKind::Revolute,
                parent: Some(1),
                origin: Placement::translation(0.0, 0.0, self.l2),
                axis: Vector3::x(),
                limits: None,
                body: body(self.m3, self.s3, self.i3),
            },
        ];
        Ok(Model::new(name, joints, Vector3::new(0.0, 0.0, -self.g))?
            .with_tip(2, Vector3::new(0.0, 0.0, self.l3)))
    }
}
