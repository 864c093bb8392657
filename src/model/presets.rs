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
        Model::new(name, joints, gravity)
    }
}
