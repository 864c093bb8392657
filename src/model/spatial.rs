//! Spatial (6-D) vector algebra after Featherstone, "Rigid Body Dynamics Algorithms"
//! (2008), Ch. 2: motion vectors (ω, v) and force vectors (n, f), both expressed at a
//! frame's origin in that frame's coordinates. Generic over the scalar ([`Real`]) so
//! the same algebra evaluates, encloses (intervals) and differentiates (duals).

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

use super::Inertial;
use super::scalar::Real;

/// A motion vector (angular ω, linear v).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion<T: Real = f64> {
    pub w: Vector3<T>,
    pub v: Vector3<T>,
}

/// A force vector (moment n, force f).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Force<T: Real = f64> {
    pub n: Vector3<T>,
    pub f: Vector3<T>,
}

impl<T: Real> Motion<T> {
    pub fn zero() -> Self {
        Self {
            w: Vector3::zeros(),
            v: Vector3::zeros(),
        }
    }
    pub fn scale(&self, s: T) -> Self {
        Self {
            w: self.w * s,
            v: self.v * s,
        }
    }
    pub fn add(&self, o: &Motion<T>) -> Self {
        Self {
            w: self.w + o.w,
            v: self.v + o.v,
        }
    }
    /// self ×m m (Featherstone (2.31)).
    pub fn cross_motion(&self, m: &Motion<T>) -> Motion<T> {
        Motion {
            w: self.w.cross(&m.w),
            v: self.w.cross(&m.v) + self.v.cross(&m.w),
        }
    }
    /// self ×f f (Featherstone (2.32)).
    pub fn cross_force(&self, f: &Force<T>) -> Force<T> {
        Force {
            n: self.w.cross(&f.n) + self.v.cross(&f.f),
            f: self.w.cross(&f.f),
        }
    }
    /// The force-motion pairing f·m (power).
    pub fn dot(&self, f: &Force<T>) -> T {
        self.w.dot(&f.n) + self.v.dot(&f.f)
    }
}

impl Motion<f64> {
    pub fn to_vector(self) -> Vector6<f64> {
        Vector6::new(self.w.x, self.w.y, self.w.z, self.v.x, self.v.y, self.v.z)
    }
}

impl<T: Real> Force<T> {
    pub fn zero() -> Self {
        Self {
            n: Vector3::zeros(),
            f: Vector3::zeros(),
        }
    }
    pub fn add(&self, o: &Force<T>) -> Self {
        Self {
            n: self.n + o.n,
            f: self.f + o.f,
        }
    }
}

impl Force<f64> {
    pub fn to_vector(self) -> Vector6<f64> {
        Vector6::new(self.n.x, self.n.y, self.n.z, self.f.x, self.f.y, self.f.z)
    }
}

/// A Plücker transform from frame A (parent) to frame B (child): `e` = B_R_A (A
/// coordinates to B coordinates), `r` = B's origin in A coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform<T: Real = f64> {
    pub e: Matrix3<T>,
    pub r: Vector3<T>,
}

impl<T: Real> Transform<T> {
    /// Motion in A → motion in B.
    pub fn motion(&self, m: &Motion<T>) -> Motion<T> {
        Motion {
            w: self.e * m.w,
            v: self.e * (m.v - self.r.cross(&m.w)),
        }
    }
    /// Force in B → force in A (the transpose of the force transform, Xᵀ).
    pub fn force_to_parent(&self, f: &Force<T>) -> Force<T> {
        let f_a = self.e.transpose() * f.f;
        Force {
            n: self.e.transpose() * f.n + self.r.cross(&f_a),
            f: f_a,
        }
    }
}

impl Transform<f64> {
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
pub fn inertia_times<T: Real>(b: &Inertial, m: &Motion<T>) -> Force<T> {
    // Featherstone (2.63) with the inertia about the centre of mass c:
    // linear momentum h = m(v − c × ω), angular momentum n = Ic ω + c × h.
    let com: Vector3<T> = b.com.map(T::from_f64);
    let inertia: Matrix3<T> = b.inertia.map(T::from_f64);
    let h = (m.v - com.cross(&m.w)) * T::from_f64(b.mass);
    Force {
        n: inertia * m.w + com.cross(&h),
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

/// A rigid-body inertia by its parameters about a frame's origin: mass m, first
/// moment h = m·c, and rotational inertia Ī about the origin (Featherstone (2.62)).
/// Transforming it costs a few 3×3 products instead of two 6×6 ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyInertia<T: Real = f64> {
    pub m: T,
    pub h: Vector3<T>,
    pub i: Matrix3<T>,
}

/// The matrix of a × (·), over any scalar.
#[inline]
fn skew_of<T: Real>(a: &Vector3<T>) -> Matrix3<T> {
    let z = T::zero();
    Matrix3::new(z, -a.z, a.y, a.z, z, -a.x, -a.y, a.x, z)
}

impl<T: Real> BodyInertia<T> {
    pub fn from_inertial(b: &Inertial) -> Self {
        let cx = skew(&b.com);
        Self {
            m: T::from_f64(b.mass),
            h: (b.com * b.mass).map(T::from_f64),
            i: (b.inertia - cx * cx * b.mass).map(T::from_f64),
        }
    }
    /// The momentum of motion `v`: (Ī ω + h × v, m v − h × ω).
    #[inline]
    pub fn times(&self, v: &Motion<T>) -> Force<T> {
        Force {
            n: self.i * v.w + self.h.cross(&v.v),
            f: v.v * self.m - self.h.cross(&v.w),
        }
    }
    /// This inertia (in frame B) expressed in frame A, for the transform A → B
    /// `x`: h_A = Eᵀh + m r, Ī_A = EᵀĪE − r×(Eᵀh)× − (Eᵀh + m r)×r× (Featherstone
    /// Table 2.5, X* I X⁻¹).
    #[inline]
    pub fn in_parent_frame(self, x: &Transform<T>) -> Self {
        let et = x.e.transpose();
        let h_rot = et * self.h;
        let h_a = h_rot + x.r * self.m;
        let rx = skew_of(&x.r);
        Self {
            m: self.m,
            h: h_a,
            i: et * self.i * x.e - rx * skew_of(&h_rot) - skew_of(&h_a) * rx,
        }
    }
    #[inline]
    pub fn add(&self, o: &Self) -> Self {
        Self {
            m: self.m + o.m,
            h: self.h + o.h,
            i: self.i + o.i,
        }
    }
}
