//! Spatial (6-D) vector algebra after Featherstone, "Rigid Body Dynamics Algorithms"
//! (2008), Ch. 2: motion vectors (ω, v) and force vectors (n, f), both expressed at a
//! frame's origin in that frame's coordinates. Generic over the scalar ([`Real`]) so
//! the same algebra evaluates, encloses (intervals) and differentiates (duals).

use nalgebra::{Matrix3, Vector3};
#[cfg(test)]
use nalgebra::{Matrix6, Vector6};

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

#[cfg(test)]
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

#[cfg(test)]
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
    /// The identity (A = B).
    pub fn identity() -> Self {
        Self {
            e: Matrix3::identity(),
            r: Vector3::zeros(),
        }
    }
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

#[cfg(test)]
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

#[cfg(test)]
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
    pub fn zero() -> Self {
        Self {
            m: T::zero(),
            h: Vector3::zeros(),
            i: Matrix3::zeros(),
        }
    }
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

// ---------------------------------------------------------------------------
// f64-only kernels for the evaluation paths (`dynamics::mass_matrix`,
// `dynamics::aba`). They compute the same quantities as the generic methods above,
// reassociated to exploit structure (symmetric blocks, skew matrices applied as cross
// products), so they agree with them to rounding. The generic methods stay the ones
// the interval and dual scalars use: their operation order is part of what the
// sound bounds were checked against.

/// Eᵀ S E for a symmetric S: 45 multiplications instead of 54, and an exactly
/// symmetric result.
#[inline]
fn congruence_sym(e: &Matrix3<f64>, s: &Matrix3<f64>) -> Matrix3<f64> {
    let p = s * e;
    let c = |i: usize, j: usize| e.column(i).dot(&p.column(j));
    let (xx, yy, zz, xy, xz, yz) = (c(0, 0), c(1, 1), c(2, 2), c(0, 1), c(0, 2), c(1, 2));
    Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
}

/// r× M, column by column (18 multiplications instead of a 27-multiplication product).
#[inline]
fn cross_columns(r: &Vector3<f64>, m: &Matrix3<f64>) -> Matrix3<f64> {
    Matrix3::from_columns(&[
        r.cross(&m.column(0).into_owned()),
        r.cross(&m.column(1).into_owned()),
        r.cross(&m.column(2).into_owned()),
    ])
}

/// M r× = −(r× Mᵀ)ᵀ, row by row.
#[inline]
fn cross_rows(m: &Matrix3<f64>, r: &Vector3<f64>) -> Matrix3<f64> {
    -cross_columns(r, &m.transpose()).transpose()
}

impl Transform<f64> {
    /// [`Transform::force_to_parent`] with Eᵀ applied as column dot products.
    #[inline]
    pub fn force_to_parent_f64(&self, f: &Force<f64>) -> Force<f64> {
        let f_a = self.e.tr_mul(&f.f);
        Force {
            n: self.e.tr_mul(&f.n) + self.r.cross(&f_a),
            f: f_a,
        }
    }
}

impl BodyInertia<f64> {
    /// [`BodyInertia::from_inertial`] with −\[c\]×² written as |c|²1 − ccᵀ.
    #[inline]
    pub fn of(b: &Inertial) -> Self {
        let c = b.com;
        let h = c * b.mass;
        let i = &b.inertia;
        // Ī = I + m(|c|²1 − ccᵀ), entry by entry (symmetric).
        let (xy, xz, yz) = (
            i[(0, 1)] - h.x * c.y,
            i[(0, 2)] - h.x * c.z,
            i[(1, 2)] - h.y * c.z,
        );
        Self {
            m: b.mass,
            h,
            i: Matrix3::new(
                i[(0, 0)] + h.y * c.y + h.z * c.z,
                xy,
                xz,
                xy,
                i[(1, 1)] + h.x * c.x + h.z * c.z,
                yz,
                xz,
                yz,
                i[(2, 2)] + h.x * c.x + h.y * c.y,
            ),
        }
    }
    /// [`BodyInertia::in_parent_frame`] reassociated: with h_rot = Eᵀh and
    /// w = h_rot + (m/2)r, the two skew products sum to 2(r·w)1 − (w rᵀ + r wᵀ), and
    /// EᵀĪE is [`rotate_symmetric`]'s (which relies on E being a rotation).
    #[inline]
    pub fn in_parent_frame_f64(&self, x: &Transform<f64>) -> Self {
        let h_rot = x.e.tr_mul(&self.h);
        let r = x.r;
        let w = h_rot + r * (0.5 * self.m);
        let d = 2.0 * r.dot(&w);
        let [xx, xy, yy, xz, yz, zz] = rotate_symmetric(&x.e, &self.i);
        let xy = xy - (w.x * r.y + r.x * w.y);
        let xz = xz - (w.x * r.z + r.x * w.z);
        let yz = yz - (w.y * r.z + r.y * w.z);
        Self {
            m: self.m,
            h: h_rot + r * self.m,
            i: Matrix3::new(
                xx + d - 2.0 * w.x * r.x,
                xy,
                xz,
                xy,
                yy + d - 2.0 * w.y * r.y,
                yz,
                xz,
                yz,
                zz + d - 2.0 * w.z * r.z,
            ),
        }
    }
}

/// EᵀSE for a rotation E and a symmetric S, as its lower triangle
/// [xx, xy, yy, xz, yz, zz]: Pinocchio's `Symmetric3::rotate` (28 multiplications
/// instead of the 54 of two 3×3 products). With R = Eᵀ it writes S − s_zz·1 through
/// its lower triangle L, forms the 2×2 block (rows 1 and 2 of R)·L, and recovers
/// the rest from RRᵀ = 1 (the trace, and the skew part as a cross product).
#[inline]
fn rotate_symmetric(e: &Matrix3<f64>, s: &Matrix3<f64>) -> [f64; 6] {
    // R(i, j) = E(j, i).
    let r = |i: usize, j: usize| e[(j, i)];
    let (xx, xy, yy, xz, yz, zz) = (
        s[(0, 0)],
        s[(1, 0)],
        s[(1, 1)],
        s[(2, 0)],
        s[(2, 1)],
        s[(2, 2)],
    );
    // L = [[xx − zz, xy], [xy, yy − zz], [2 xz, 2 yz]].
    let (l00, l01, l10, l11, l20, l21) = (xx - zz, xy, xy, yy - zz, 2.0 * xz, 2.0 * yz);
    // Y = R[1..3, :]·L (2×2).
    let y00 = r(1, 0) * l00 + r(1, 1) * l10 + r(1, 2) * l20;
    let y01 = r(1, 0) * l01 + r(1, 1) * l11 + r(1, 2) * l21;
    let y10 = r(2, 0) * l00 + r(2, 1) * l10 + r(2, 2) * l20;
    let y11 = r(2, 0) * l01 + r(2, 1) * l11 + r(2, 2) * l21;
    let o10 = y00 * r(0, 0) + y01 * r(0, 1);
    let o11 = y00 * r(1, 0) + y01 * r(1, 1);
    let o20 = y10 * r(0, 0) + y11 * r(0, 1);
    let o21 = y10 * r(1, 0) + y11 * r(1, 1);
    let o22 = y10 * r(2, 0) + y11 * r(2, 1);
    let v0 = -r(0, 0) * yz + r(0, 1) * xz;
    let v1 = -r(1, 0) * yz + r(1, 1) * xz;
    let v2 = -r(2, 0) * yz + r(2, 1) * xz;
    let o00 = l00 + l11 - o11 - o22;
    [o00 + zz, o10 + v2, o11 + zz, o20 - v1, o21 + v0, o22 + zz]
}

/// A symmetric 6×6 spatial inertia about a frame's origin by its 3×3 blocks
/// [[A, B], [Bᵀ, C]] (A and C symmetric): the articulated-body inertia of the ABA,
/// which after the rank-one update Iᴬ − UUᵀ/D is no longer a rigid body's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialInertia {
    pub a: Matrix3<f64>,
    pub b: Matrix3<f64>,
    pub c: Matrix3<f64>,
}

impl SpatialInertia {
    pub fn zero() -> Self {
        Self {
            a: Matrix3::zeros(),
            b: Matrix3::zeros(),
            c: Matrix3::zeros(),
        }
    }
    /// The rigid body's matrix: A = Ī, B = h×, C = m·1 (the same matrix as
    /// `inertia_matrix`).
    #[inline]
    pub fn from_body(b: &BodyInertia<f64>) -> Self {
        let h = b.h;
        Self {
            a: b.i,
            b: Matrix3::new(0.0, -h.z, h.y, h.z, 0.0, -h.x, -h.y, h.x, 0.0),
            c: Matrix3::from_diagonal_element(b.m),
        }
    }
    /// I·m as a force.
    #[inline]
    pub fn times(&self, m: &Motion<f64>) -> Force<f64> {
        Force {
            n: self.a * m.w + self.b * m.v,
            f: self.b.tr_mul(&m.w) + self.c * m.v,
        }
    }
    /// I − k·u uᵀ.
    #[inline]
    pub fn minus_outer(&self, u: &Force<f64>, k: f64) -> Self {
        let (un, uf) = (u.n * k, u.f);
        Self {
            a: self.a - un * u.n.transpose(),
            b: self.b - un * uf.transpose(),
            c: self.c - uf * (uf * k).transpose(),
        }
    }
    #[inline]
    pub fn add_assign(&mut self, o: &Self) {
        self.a += o.a;
        self.b += o.b;
        self.c += o.c;
    }
    /// Xᵀ I X for the motion transform X of `x` (A → B), block by block: with
    /// A₁ = EᵀAE, B₁ = EᵀBE, C₁ = EᵀCE, the result is C' = C₁, B' = B₁ + r×C₁ and
    /// A' = A₁ + r×B₁ᵀ − B' r× (instead of two dense 6×6 products).
    #[inline]
    pub fn in_parent_frame(&self, x: &Transform<f64>) -> Self {
        let e = &x.e;
        let r = &x.r;
        let a1 = congruence_sym(e, &self.a);
        let b1 = e.tr_mul(&(self.b * e));
        let c1 = congruence_sym(e, &self.c);
        let b2 = b1 + cross_columns(r, &c1);
        Self {
            a: a1 + cross_columns(r, &b1.transpose()) - cross_rows(&b2, r),
            b: b2,
            c: c1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body() -> Inertial {
        let r = nalgebra::Rotation3::from_euler_angles(0.3, -1.1, 2.0);
        let d = Matrix3::from_diagonal(&Vector3::new(0.02, 0.05, 0.04));
        Inertial {
            mass: 2.5,
            com: Vector3::new(0.1, -0.2, 0.05),
            inertia: r.matrix() * d * r.matrix().transpose(),
        }
    }

    fn transform() -> Transform<f64> {
        Transform {
            e: *nalgebra::Rotation3::from_euler_angles(-0.7, 0.4, 1.3).matrix(),
            r: Vector3::new(0.3, 0.1, -0.25),
        }
    }

    fn dense(s: &SpatialInertia) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&s.a);
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&s.b);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&s.b.transpose());
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&s.c);
        m
    }

    fn close(a: &Matrix6<f64>, b: &Matrix6<f64>) -> bool {
        (a - b).abs().max() <= 1e-13 * (1.0 + b.abs().max())
    }

    #[test]
    fn f64_body_inertia_kernels_agree_with_the_generic_ones() {
        let b = body();
        let x = transform();
        let (fast, generic) = (BodyInertia::of(&b), BodyInertia::<f64>::from_inertial(&b));
        assert!((fast.i - generic.i).abs().max() < 1e-15 && fast.h == generic.h);
        let (fp, gp) = (fast.in_parent_frame_f64(&x), generic.in_parent_frame(&x));
        assert!((fp.i - gp.i).abs().max() < 1e-15 && (fp.h - gp.h).abs().max() < 1e-15);
        assert_eq!(fp.i, fp.i.transpose());
    }

    #[test]
    fn symmetric_rotation_matches_the_congruence() {
        let x = transform();
        let s = body().inertia + Matrix3::new(0.0, 0.01, -0.02, 0.01, 0.0, 0.03, -0.02, 0.03, 0.0);
        let [xx, xy, yy, xz, yz, zz] = rotate_symmetric(&x.e, &s);
        let full = x.e.transpose() * s * x.e;
        let ours = Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
        assert!((ours - full).abs().max() < 1e-15, "{ours} vs {full}");
    }

    #[test]
    fn block_articulated_inertia_matches_the_dense_6x6_algebra() {
        let b = body();
        let s = SpatialInertia::from_body(&BodyInertia::of(&b));
        assert!(close(&dense(&s), &inertia_matrix(&b)));
        // After a rank-one update it is no rigid body's inertia.
        let u = Force {
            n: Vector3::new(0.02, -0.01, 0.03),
            f: Vector3::new(0.2, 0.1, -0.3),
        };
        let s = s.minus_outer(&u, 0.7);
        let uv = u.to_vector();
        assert!(close(
            &dense(&s),
            &(inertia_matrix(&b) - uv * uv.transpose() * 0.7)
        ));
        let x = transform();
        let xm = x.motion_matrix();
        assert!(close(
            &dense(&s.in_parent_frame(&x)),
            &(xm.transpose() * dense(&s) * xm)
        ));
        let m = Motion {
            w: Vector3::new(0.4, -0.3, 1.2),
            v: Vector3::new(-0.5, 0.9, 0.1),
        };
        let ours = s.times(&m).to_vector();
        let theirs = dense(&s) * m.to_vector();
        assert!((ours - theirs).abs().max() < 1e-14);
    }
}
