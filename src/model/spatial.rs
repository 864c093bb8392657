//! Spatial (6-D) vector algebra after Featherstone, "Rigid Body Dynamics Algorithms"
//! (2008), Ch. 2: motion vectors (ω, v) and force vectors (n, f), both expressed at a
//! frame's origin in that frame's coordinates.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

use super::Inertial;

/// A motion vector (angular ω, linear v).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    pub w: Vector3<f64>,
    pub v: Vector3<f64>,
}

/// A force vector (moment n, force f).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Force {
    pub n: Vector3<f64>,
    pub f: Vector3<f64>,
}

impl Motion {
    pub fn zero() -> Self {
        Self {
            w: Vector3::zeros(),
            v: Vector3::zeros(),
        }
    }
    pub fn scale(&self, s: f64) -> Self {
        Self {
            w: self.w * s,
            v: self.v * s,
        }
    }
    pub fn add(&self, o: &Motion) -> Self {
        Self {
            w: self.w + o.w,
            v: self.v + o.v,
        }
    }
    /// self ×m m (Featherstone (2.31)).
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            w: self.w.cross(&m.w),
            v: self.w.cross(&m.v) + self.v.cross(&m.w),
        }
    }
    /// self ×f f (Featherstone (2.32)).
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            n: self.w.cross(&f.n) + self.v.cross(&f.f),
            f: self.w.cross(&f.f),
        }
    }
    /// The force-motion pairing f·m (power).
    pub fn dot(&self, f: &Force) -> f64 {
        self.w.dot(&f.n) + self.v.dot(&f.f)
    }
    pub fn to_vector(self) -> Vector6<f64> {
        Vector6::new(self.w.x, self.w.y, self.w.z, self.v.x, self.v.y, self.v.z)
    }
}

impl Force {
    pub fn zero() -> Self {
        Self {
            n: Vector3::zeros(),
            f: Vector3::zeros(),
        }
    }
    pub fn add(&self, o: &Force) -> Self {
        Self {
            n: self.n + o.n,
            f: self.f + o.f,
        }
    }
    pub fn to_vector(self) -> Vector6<f64> {
        Vector6::new(self.n.x, self.n.y, self.n.z, self.f.x, self.f.y, self.f.z)
    }
}

/// A Plücker transform from frame A (parent) to frame B (child): `e` = B_R_A (A
/// coordinates to B coordinates), `r` = B's origin in A coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    pub e: Matrix3<f64>,
    pub r: Vector3<f64>,
}

impl Transform {
    /// Motion in A → motion in B.
    pub fn motion(&self, m: &Motion) -> Motion {
        Motion {
            w: self.e * m.w,
            v: self.e * (m.v - self.r.cross(&m.w)),
        }
    }
    /// Force in B → force in A (the transpose of the force transform, Xᵀ).
    pub fn force_to_parent(&self, f: &Force) -> Force {
        let f_a = self.e.transpose() * f.f;
        Force {
            n: self.e.transpose() * f.n + self.r.cross(&f_a),
            f: f_a,
        }
    }
    /// The 6×6 motion transform matrix (Featherstone (2.24)).
    pub fn motion_matrix(&self) -> Matrix6<f64> {
        let mut x = Matrix6::zeros();
        let rx = skew(&self.r);
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.e);
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.e);
        x.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-self.e * rx));
        x
    }
}

/// The matrix of a × (·).
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Applies a body's spatial inertia (about its frame origin) to a motion: the momentum.
pub fn inertia_times(b: &Inertial, m: &Motion) -> Force {
    // Featherstone (2.63) with the inertia about the centre of mass c:
    // linear momentum h = m(v − c × ω), angular momentum n = Ic ω + c × h.
    let h = (m.v - b.com.cross(&m.w)) * b.mass;
    Force {
        n: b.inertia * m.w + b.com.cross(&h),
        f: h,
    }
}

/// The 6×6 spatial inertia matrix of a body about its frame origin.
pub fn inertia_matrix(b: &Inertial) -> Matrix6<f64> {
    let cx = skew(&b.com);
    let mut i = Matrix6::zeros();
    i.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(b.inertia + cx * cx.transpose() * b.mass));
    i.fixed_view_mut::<3, 3>(0, 3).copy_from(&(cx * b.mass));
    i.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(cx.transpose() * b.mass));
    i.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(Matrix3::identity() * b.mass));
    i
}
