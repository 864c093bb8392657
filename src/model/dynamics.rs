//! Rigid-body algorithms over a [`Model`]: RNEA (inverse dynamics), CRBA (M(q)),
//! g(q), the Coriolis matrix C(q, q̇) in Christoffel form (so Ṁ − 2C is
//! skew-symmetric), and ABA (forward dynamics). Featherstone, "Rigid Body Dynamics
//! Algorithms" (2008), Tables 5.1, 6.2 and 7.1.
//!
//! Each function takes the model and the state and allocates its own workspace.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3, Vector6};

use super::scalar::{Interval, Real};
use super::spatial::{BodyInertia, Force, Motion, Transform, inertia_matrix, inertia_times, skew};
use super::{Joint, JointKind, Model};

/// Parent-to-child transform of joint `j` at position `q`. The rotation about the
/// unit axis a is Rodrigues' R = I + sin q·[a]× + (1 − cos q)·[a]×².
pub(super) fn joint_transform<T: Real>(j: &Joint, q: T) -> Transform<T> {
    let o = &j.origin;
    let origin_t: Matrix3<T> = o.rotation.transpose().map(T::from_f64);
    let translation: Vector3<T> = o.translation.map(T::from_f64);
    match j.kind {
        JointKind::Revolute => {
            // For a unit axis, [a]×² = a aᵀ − I.
            let k = skew(&j.axis);
            let k2 = j.axis * j.axis.transpose() - Matrix3::identity();
            let (s, c) = q.sin_cos();
            let r: Matrix3<T> =
                Matrix3::identity() + k.map(T::from_f64) * s + k2.map(T::from_f64) * (T::one() - c);
            Transform {
                e: r.transpose() * origin_t,
                r: translation,
            }
        }
        JointKind::Prismatic => Transform {
            e: origin_t,
            r: translation + (o.rotation * j.axis).map(T::from_f64) * q,
        },
    }
}

/// The joint's motion subspace S (a unit twist in the child frame).
fn motion_subspace<T: Real>(j: &Joint) -> Motion<T> {
    let axis = j.axis.map(T::from_f64);
    match j.kind {
        JointKind::Revolute => Motion {
            w: axis,
            v: Vector3::zeros(),
        },
        JointKind::Prismatic => Motion {
            w: Vector3::zeros(),
            v: axis,
        },
    }
}

fn base_acceleration<T: Real>(model: &Model, with_gravity: bool) -> Motion<T> {
    // Gravity enters as a fictitious upward acceleration of the base (Featherstone 5.3).
    let g = if with_gravity {
        (-model.gravity).map(T::from_f64)
    } else {
        Vector3::zeros()
    };
    Motion {
        w: Vector3::zeros(),
        v: g,
    }
}

/// RNEA over any scalar: τ = M(q)q̈ + C(q, q̇)q̇ + [g(q) if `with_gravity`]. With
/// [`Interval`] arguments it encloses τ over a box of
/// states; with [`Dual`](super::scalar::Dual) ones it also gives a directional
/// derivative. The slices have length `model.dof()` (callers check).
pub fn rnea_generic<T: Real>(
    model: &Model,
    q: &[T],
    qd: &[T],
    qdd: &[T],
    with_gravity: bool,
) -> Vec<T> {
    let n = model.dof();
    let mut v = vec![Motion::<T>::zero(); n];
    let mut f = vec![Force::<T>::zero(); n];
    let mut x = Vec::with_capacity(n);
    let a0 = base_acceleration::<T>(model, with_gravity);
    let mut a = vec![Motion::<T>::zero(); n];
    for (i, j) in model.joints.iter().enumerate() {
        let xi = joint_transform(j, q[i]);
        let s = motion_subspace::<T>(j);
        let vj = s.scale(qd[i]);
        let (vp, ap) = match j.parent {
            Some(p) => (v[p], a[p]),
            None => (Motion::zero(), a0),
        };
        v[i] = xi.motion(&vp).add(&vj);
        a[i] = xi
            .motion(&ap)
            .add(&s.scale(qdd[i]))
            .add(&v[i].cross_motion(&vj));
        let h = inertia_times(&j.body, &v[i]);
        f[i] = inertia_times(&j.body, &a[i]).add(&v[i].cross_force(&h));
        x.push(xi);
    }
    let mut tau = vec![T::zero(); n];
    for i in (0..n).rev() {
        let j = &model.joints[i];
        tau[i] = motion_subspace::<T>(j).dot(&f[i]);
        if let Some(p) = j.parent {
            let fp = x[i].force_to_parent(&f[i]);
            f[p] = f[p].add(&fp);
        }
    }
    tau
}

fn rnea_impl(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    with_gravity: bool,
) -> DVector<f64> {
    DVector::from_vec(rnea_generic(model, q, qd, qdd, with_gravity))
}

/// Inverse dynamics τ = M(q)q̈ + C(q, q̇)q̇ + g(q) (RNEA).
pub fn rnea(model: &Model, q: &[f64], qd: &[f64], qdd: &[f64]) -> DVector<f64> {
    rnea_impl(model, q, qd, qdd, true)
}

/// The gravity torque g(q) = ∂U/∂q.
pub fn gravity_torque(model: &Model, q: &[f64]) -> DVector<f64> {
    let z = vec![0.0; model.dof()];
    rnea_impl(model, q, &z, &z, true)
}

/// C(q, q̇)q̇: Coriolis and centrifugal torques.
pub fn coriolis_times_velocity(model: &Model, q: &[f64], qd: &[f64]) -> DVector<f64> {
    let z = vec![0.0; model.dof()];
    rnea_impl(model, q, qd, &z, false)
}

/// The Coriolis matrix in Christoffel form, C_kj = Σᵢ Γ_kij q̇ᵢ with
/// Γ_kij = ½(∂M_kj/∂qᵢ + ∂M_ki/∂q_j − ∂M_ij/∂q_k). Γ is symmetric in (i, j), so its
/// bilinear form follows from the quadratic one, h(v) = C(q, v)v, by polarisation:
/// C(q, u)w = ½[h(u + w) − h(u) − h(w)]. This choice makes Ṁ − 2C skew-symmetric
/// (Kasac Property 2) and gives Ṁ(q, x) = C(q, x) + C(q, x)ᵀ.
pub fn coriolis_matrix(model: &Model, q: &[f64], qd: &[f64]) -> DMatrix<f64> {
    let n = model.dof();
    let h_u = coriolis_times_velocity(model, q, qd);
    let mut c = DMatrix::zeros(n, n);
    let mut e = vec![0.0; n];
    let mut u_plus = qd.to_vec();
    for col in 0..n {
        e[col] = 1.0;
        u_plus[col] += 1.0;
        let h_w = coriolis_times_velocity(model, q, &e);
        let h_sum = coriolis_times_velocity(model, q, &u_plus);
        c.set_column(col, &((h_sum - &h_u - h_w) * 0.5));
        e[col] = 0.0;
        u_plus[col] -= 1.0;
    }
    c
}

/// The joint-space inertia matrix M(q) (CRBA, Featherstone Table 6.2), with
/// composite inertias kept as (m, h, Ī) parameters.
pub fn mass_matrix(model: &Model, q: &[f64]) -> DMatrix<f64> {
    let n = model.dof();
    let mut m = DMatrix::zeros(n, n);
    // M is symmetric, so its row-major and column-major layouts coincide.
    crba_into(model, q, m.as_mut_slice());
    m
}

/// CRBA over any scalar ([`Real`]): M(q) row-major. With intervals it encloses M over
/// a box in one pass; with duals it also gives a directional derivative of M.
pub fn mass_matrix_generic<T: Real>(model: &Model, q: &[T]) -> Vec<T> {
    let n = model.dof();
    let mut m = vec![T::zero(); n * n];
    crba_into(model, q, &mut m);
    m
}

/// CRBA into `m` (n × n, row-major, zero-initialised by the caller).
fn crba_into<T: Real>(model: &Model, q: &[T], m: &mut [T]) {
    let n = model.dof();
    // One allocation for the per-joint work: transform, composite inertia, subspace.
    let mut work: Vec<(Transform<T>, BodyInertia<T>, Motion<T>)> = model
        .joints
        .iter()
        .zip(q)
        .map(|(j, &qi)| {
            (
                joint_transform(j, qi),
                BodyInertia::from_inertial(&j.body),
                motion_subspace::<T>(j),
            )
        })
        .collect();
    for i in (0..n).rev() {
        if let Some(p) = model.joints[i].parent {
            let add = work[i].1.in_parent_frame(&work[i].0);
            work[p].1 = work[p].1.add(&add);
        }
    }
    for i in 0..n {
        let mut f = work[i].1.times(&work[i].2);
        m[i * n + i] = work[i].2.dot(&f);
        let mut j = i;
        while let Some(p) = model.joints[j].parent {
            f = work[j].0.force_to_parent(&f);
            j = p;
            let mij = work[j].2.dot(&f);
            m[i * n + j] = mij;
            m[j * n + i] = mij;
        }
    }
}

/// g(q) by composite bodies, over any scalar: with q̇ = q̈ = 0 only gravity acts, so
/// τᵢ = Sᵢ·(hᵢ × aᵢ, mᵢaᵢ) with (mᵢ, hᵢ) the mass and first moment of the subtree of
/// joint i (accumulated upward as in the CRBA) and aᵢ the fictitious base acceleration
/// −g rotated into body i. Equal to RNEA's g(q); over intervals it wraps less (one
/// upward pass of composite inertias instead of RNEA's force accumulation).
pub fn gravity_generic<T: Real>(model: &Model, q: &[T]) -> Vec<T> {
    let n = model.dof();
    let mut work: Vec<(Transform<T>, BodyInertia<T>)> = model
        .joints
        .iter()
        .zip(q)
        .map(|(j, &qi)| (joint_transform(j, qi), BodyInertia::from_inertial(&j.body)))
        .collect();
    for i in (0..n).rev() {
        if let Some(p) = model.joints[i].parent {
            let add = work[i].1.in_parent_frame(&work[i].0);
            work[p].1 = work[p].1.add(&add);
        }
    }
    let base: Vector3<T> = (-model.gravity).map(T::from_f64);
    let mut a: Vec<Vector3<T>> = Vec::with_capacity(n);
    let mut tau = vec![T::zero(); n];
    for i in 0..n {
        let parent = model.joints[i].parent.map_or(base, |p| a[p]);
        let ai = work[i].0.e * parent;
        let b = &work[i].1;
        let f = Force {
            n: b.h.cross(&ai),
            f: ai * b.m,
        };
        tau[i] = motion_subspace::<T>(&model.joints[i]).dot(&f);
        a.push(ai);
    }
    tau
}

/// Forward dynamics q̈ = M⁻¹(τ − C q̇ − g) by the articulated-body algorithm (ABA).
/// Returns `None` when an articulated inertia vanishes (a joint moves no mass).
pub fn aba(model: &Model, q: &[f64], qd: &[f64], tau: &[f64]) -> Option<DVector<f64>> {
    let n = model.dof();
    let mut x = Vec::with_capacity(n);
    let mut v = vec![Motion::zero(); n];
    let mut c = vec![Vector6::zeros(); n];
    let mut ia: Vec<Matrix6<f64>> = Vec::with_capacity(n);
    let mut pa: Vec<Vector6<f64>> = Vec::with_capacity(n);
    for (i, j) in model.joints.iter().enumerate() {
        let xi = joint_transform(j, q[i]);
        let vj = motion_subspace::<f64>(j).scale(qd[i]);
        let vp = j.parent.map_or(Motion::zero(), |p| v[p]);
        v[i] = xi.motion(&vp).add(&vj);
        c[i] = v[i].cross_motion(&vj).to_vector();
        ia.push(inertia_matrix(&j.body));
        let h = inertia_times(&j.body, &v[i]);
        let bias = v[i].cross_force(&h);
        pa.push(bias.to_vector());
        x.push(xi);
    }
    let xm: Vec<Matrix6<f64>> = x.iter().map(Transform::motion_matrix).collect();
    let s: Vec<Vector6<f64>> = model
        .joints
        .iter()
        .map(|j| motion_subspace::<f64>(j).to_vector())
        .collect();
    let mut u_vec = vec![Vector6::zeros(); n];
    let mut d = vec![0.0; n];
    let mut u = vec![0.0; n];
    for i in (0..n).rev() {
        u_vec[i] = ia[i] * s[i];
        d[i] = s[i].dot(&u_vec[i]);
        if !(d[i].is_finite() && d[i] > 0.0) {
            return None;
        }
        u[i] = tau[i] - s[i].dot(&pa[i]);
        if let Some(p) = model.joints[i].parent {
            let ia_art = ia[i] - u_vec[i] * u_vec[i].transpose() / d[i];
            let pa_art = pa[i] + ia_art * c[i] + u_vec[i] * (u[i] / d[i]);
            let add_i = xm[i].transpose() * ia_art * xm[i];
            let add_p = xm[i].transpose() * pa_art;
            ia[p] += add_i;
            pa[p] += add_p;
        }
    }
    let a0 = base_acceleration::<f64>(model, true).to_vector();
    let mut a = vec![Vector6::zeros(); n];
    let mut qdd = DVector::zeros(n);
    for i in 0..n {
        let ap = model.joints[i].parent.map_or(a0, |p| a[p]);
        let a_prime = xm[i] * ap + c[i];
        qdd[i] = (u[i] - u_vec[i].dot(&a_prime)) / d[i];
        a[i] = a_prime + s[i] * qdd[i];
    }
    Some(qdd)
}

/// Sub-intervals of the segment in [`potential_rise_bound`].
const POTENTIAL_PIECES: usize = 64;

/// A proved upper bound of U(to) − U(from), the rise of the potential energy (J) from
/// `from` to `to`.
///
/// U(to) − U(from) = ∫₀¹ g(from + t·e)ᵀe dt with e = to − from (g = ∂U/∂q). The
/// segment is cut into 64 pieces; on each, g is enclosed by interval arithmetic
/// over the piece (outward rounding), so the sum of the pieces' upper ends is an
/// upper bound of the integral, not an estimate (e itself is enclosed, so rounding
/// of to − from cannot move the segment). Its excess over the true value is at most
/// about k_g‖e‖²/64.
pub fn potential_rise_bound(model: &Model, from: &[f64], to: &[f64]) -> f64 {
    // e = to − from as an enclosure (outward rounded), so the pieces cover the exact
    // segment and the products its exact direction.
    let e: Vec<Interval> = to
        .iter()
        .zip(from)
        .map(|(a, b)| Interval::point(*a) - Interval::point(*b))
        .collect();
    let h = 1.0 / POTENTIAL_PIECES as f64;
    let mut total = Interval::point(0.0);
    for k in 0..POTENTIAL_PIECES {
        let t = Interval::new(k as f64 * h, (k + 1) as f64 * h);
        let q: Vec<Interval> = from
            .iter()
            .zip(&e)
            .map(|(a, b)| Interval::point(*a) + t * *b)
            .collect();
        let g = gravity_generic(model, &q);
        let dot = g
            .iter()
            .zip(&e)
            .fold(Interval::point(0.0), |acc, (gi, ei)| acc + *gi * *ei);
        total += dot * Interval::point(h);
    }
    total.hi
}

/// An enclosure of |gᵢ(q)| per joint: the upper end of the interval evaluation of g
/// at the point q (outward rounding), N m.
pub fn gravity_magnitude_bound(model: &Model, q: &[f64]) -> Vec<f64> {
    let q: Vec<Interval> = q.iter().map(|v| Interval::point(*v)).collect();
    gravity_generic(model, &q)
        .iter()
        .map(Interval::mag)
        .collect()
}
