//! Rigid-body algorithms over a [`Model`]: RNEA (inverse dynamics), CRBA (M(q)),
//! g(q), the Coriolis matrix C(q, q̇) in Christoffel form (so Ṁ − 2C is
//! skew-symmetric), and ABA (forward dynamics). Featherstone, "Rigid Body Dynamics
//! Algorithms" (2008), Tables 5.1, 6.2 and 7.1.
//!
//! Each function takes the model and the state and allocates its own workspace
//! ([`mass_matrix`] and [`aba`] keep it on the stack for up to 8 joints).
//!
//! The algorithms written over any scalar ([`Real`]) are the ones the sound bounds
//! run with intervals and duals. [`mass_matrix`] is an `f64` specialisation of
//! [`mass_matrix_generic`] (same algorithm, cheaper evaluation of each step) and
//! [`aba`] exists for `f64` only; both were tuned against Pinocchio's C++ (see
//! BENCHMARKS.md).

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::scalar::{Interval, Real};
use super::spatial::{BodyInertia, Force, Motion, SpatialInertia, Transform, inertia_times, skew};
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

/// [`joint_transform`] for `f64`, equal to it up to rounding but cheaper: Rᵀ is
/// written out entry by entry as c·1 + (1 − c)·a aᵀ − s·\[a\]×, and for an axis along
/// ±x, ±y or ±z (most URDF joints, and those Pinocchio specialises as RX, RY, RZ)
/// E = Rᵀ·originᵀ mixes two rows of originᵀ by (c, s) instead of a 3×3 product.
/// The generic version stays the one the interval and dual scalars use.
#[inline(always)]
fn joint_transform_f64(j: &Joint, q: f64) -> Transform<f64> {
    let o = &j.origin;
    match j.kind {
        JointKind::Revolute => {
            let (s, c) = q.sin_cos();
            let e = if let Some((k, sign)) = coordinate_axis(&j.axis) {
                // Rotation about e_k by ±q: with (i, l) the next two indices, row i
                // of E is c·colᵢ + s·col_l, row l is c·col_l − s·colᵢ and row k is
                // col_k, where col are the columns of the origin's rotation (the
                // rows of its transpose). Spelled out per k: no indexed stores.
                let s = s * sign;
                let r = &o.rotation;
                let (c0, c1, c2) = (r.column(0), r.column(1), r.column(2));
                let rows = |r0: Vector3<f64>, r1: Vector3<f64>, r2: Vector3<f64>| {
                    Matrix3::new(r0.x, r0.y, r0.z, r1.x, r1.y, r1.z, r2.x, r2.y, r2.z)
                };
                match k {
                    0 => rows(c0.into_owned(), c1 * c + c2 * s, c2 * c - c1 * s),
                    1 => rows(c0 * c - c2 * s, c1.into_owned(), c2 * c + c0 * s),
                    _ => rows(c0 * c + c1 * s, c1 * c - c0 * s, c2.into_owned()),
                }
            } else {
                let a = &j.axis;
                let t = 1.0 - c;
                let (x, y, z) = (a.x, a.y, a.z);
                let rt = Matrix3::new(
                    c + t * x * x,
                    t * x * y + s * z,
                    t * x * z - s * y,
                    t * x * y - s * z,
                    c + t * y * y,
                    t * y * z + s * x,
                    t * x * z + s * y,
                    t * y * z - s * x,
                    c + t * z * z,
                );
                rt * o.rotation.transpose()
            };
            Transform {
                e,
                r: o.translation,
            }
        }
        JointKind::Prismatic => Transform {
            e: o.rotation.transpose(),
            r: o.translation + o.rotation * j.axis * q,
        },
    }
}

/// `Some((k, ±1))` when the unit axis `a` is ±e_k exactly.
#[inline]
fn coordinate_axis(a: &Vector3<f64>) -> Option<(usize, f64)> {
    let k = match (a.x == 0.0, a.y == 0.0, a.z == 0.0) {
        (false, true, true) => 0,
        (true, false, true) => 1,
        (true, true, false) => 2,
        _ => return None,
    };
    (a[k].abs() == 1.0).then_some((k, a[k]))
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
        let d = model.armature_of(i);
        if d != 0.0 {
            tau[i] += T::from_f64(d) * qdd[i];
        }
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

/// The gravity torque g(q) = ∂U/∂q: the RNEA at q̇ = q̈ = 0 with the terms that are
/// exactly zero there left out (the body velocities, their cross products, S q̈),
/// so the same f64 as `rnea(model, q, 0, 0)` up to the sign of a zero, at about
/// half its cost. (It is the controller's ĝ, evaluated at every step of every
/// simulation of a gravity-compensated law.)
pub fn gravity_torque(model: &Model, q: &[f64]) -> DVector<f64> {
    let n = model.dof();
    let a0 = base_acceleration::<f64>(model, true);
    let mut links: Vec<(Transform<f64>, Motion<f64>, Force<f64>)> = Vec::with_capacity(n);
    for (i, j) in model.joints.iter().enumerate() {
        let xi = joint_transform(j, q[i]);
        let ap = j.parent.map_or(a0, |p| links[p].1);
        let ai = xi.motion(&ap);
        links.push((xi, ai, inertia_times(&j.body, &ai)));
    }
    let mut tau = DVector::zeros(n);
    for i in (0..n).rev() {
        let j = &model.joints[i];
        let (xi, _, fi) = links[i];
        tau[i] = motion_subspace::<f64>(j).dot(&fi);
        if let Some(p) = j.parent {
            let fp = xi.force_to_parent(&fi);
            links[p].2 = links[p].2.add(&fp);
        }
    }
    tau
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
///
/// The same algorithm as [`mass_matrix_generic`], specialised to `f64` (see
/// `crba_f64`); the two agree to rounding (tests/dynamics.rs checks 1e-12).
pub fn mass_matrix(model: &Model, q: &[f64]) -> DMatrix<f64> {
    let n = model.dof();
    let mut m = DMatrix::zeros(n, n);
    // M is symmetric, so its row-major and column-major layouts coincide.
    if n <= STACK_DOF {
        let mut work = [CrbaSlot::zero(); STACK_DOF];
        crba_f64(model, q, m.as_mut_slice(), &mut work[..n]);
    } else {
        let mut work = vec![CrbaSlot::zero(); n];
        crba_f64(model, q, m.as_mut_slice(), &mut work);
    }
    for (i, d) in model.armature.iter().enumerate().take(n) {
        m[(i, i)] += d;
    }
    m
}

/// Models with at most this many joints keep the per-joint work of [`mass_matrix`]
/// and [`aba`] on the stack (larger ones allocate it once per call).
const STACK_DOF: usize = 8;

/// Scratch of [`crba_f64`] for one joint: the inertia its children have added to
/// its composite so far (for a root joint, only the scalar S·Iᶜ S they added), the
/// column force F of the joint once it is formed, and the joint whose frame F is
/// currently expressed in.
#[derive(Clone, Copy)]
struct CrbaSlot {
    children: BodyInertia,
    root_diagonal: f64,
    f: Force,
    frame: usize,
}

impl CrbaSlot {
    fn zero() -> Self {
        Self {
            children: BodyInertia::zero(),
            root_diagonal: 0.0,
            f: Force::zero(),
            frame: 0,
        }
    }
}

/// Marks a column force that needs no further lifting.
const DONE: usize = usize::MAX;

/// [`crba_into`] specialised to `f64`, into `m` (zero-initialised). The same
/// composite-inertia algorithm, arranged as Pinocchio arranges it so that each
/// joint transform is formed once, where it is used, and never stored: one
/// backward pass in which joint i
/// - completes its composite inertia Iᶜ = its body's + what its children added,
/// - forms its column force Fᵢ = Iᶜ S once,
/// - reads row/column i of M off every column force now expressed in its frame
///   (its own and those its children lifted: its subtree's), Mᵢₖ = S·Fₖ,
/// - lifts those forces to its parent's frame, Fₖ ← Xᵢᵀ Fₖ, and adds Iᶜ in the
///   parent's frame to the parent's composite.
///
/// When the parent p is a root joint, nothing above p needs the lifted forces or
/// p's full composite, only S_p·(Xᵢᵀ Fₖ) = (Xᵢ S_p)·Fₖ and S_p·(Xᵢᵀ Iᶜ Xᵢ) S_p =
/// (Xᵢ S_p)·Iᶜ(Xᵢ S_p): both come from p's axis carried into frame i, one motion
/// transform instead of the force transforms and the inertia congruence.
///
/// Each step is evaluated more cheaply than in the generic version:
/// [`joint_transform_f64`], [`BodyInertia::of`] and
/// [`BodyInertia::in_parent_frame_f64`] (Pinocchio's symmetric rotation); and, as
/// S is a unit axis a, F = (Ī a, a × h) for a revolute joint and (h × a, m a) for a
/// prismatic one, with S·F = a·n or a·f, components picked for a coordinate axis
/// ([`UnitSubspace`]). A root joint's transform is never formed (M does not depend
/// on its q). `work` (length n) is scratch, zero-initialised.
fn crba_f64(model: &Model, q: &[f64], m: &mut [f64], work: &mut [CrbaSlot]) {
    let n = model.dof();
    for (k, w) in work.iter_mut().enumerate() {
        w.frame = k;
    }
    for i in (0..n).rev() {
        let joint = &model.joints[i];
        let ic = BodyInertia::of(&joint.body).add(&work[i].children);
        let s = UnitSubspace::of(joint);
        work[i].f = s.column_force(&ic);
        let Some(p) = joint.parent else {
            // A root joint: only its own column is left in its frame.
            m[i * n + i] = s.dot(&work[i].f) + work[i].root_diagonal;
            continue;
        };
        let x = joint_transform_f64(joint, q[i]);
        let parent = &model.joints[p];
        if parent.parent.is_none() {
            let sp = x.motion(&subspace_times(parent, 1.0));
            for k in i..n {
                let slot = &mut work[k];
                if slot.frame == i {
                    let mik = s.dot(&slot.f);
                    m[i * n + k] = mik;
                    m[k * n + i] = mik;
                    let mpk = sp.dot(&slot.f);
                    m[p * n + k] = mpk;
                    m[k * n + p] = mpk;
                    slot.frame = DONE;
                }
            }
            work[p].root_diagonal += sp.dot(&ic.times(&sp));
        } else {
            for k in i..n {
                let slot = &mut work[k];
                if slot.frame == i {
                    let mik = s.dot(&slot.f);
                    m[i * n + k] = mik;
                    m[k * n + i] = mik;
                    slot.f = x.force_to_parent_f64(&slot.f);
                    slot.frame = p;
                }
            }
            let add = ic.in_parent_frame_f64(&x);
            work[p].children = work[p].children.add(&add);
        }
    }
}

/// A joint's motion subspace S as the f64 paths use it: a unit axis a, angular
/// (revolute) or linear (prismatic), and whether a is a coordinate axis ±e_k, in
/// which case Ī a, a × h and a·n pick and sign components instead of multiplying.
#[derive(Clone, Copy)]
struct UnitSubspace {
    revolute: bool,
    axis: Vector3<f64>,
    coordinate: Option<(usize, f64)>,
}

impl UnitSubspace {
    #[inline]
    fn of(j: &Joint) -> Self {
        Self {
            revolute: j.kind == JointKind::Revolute,
            axis: j.axis,
            coordinate: coordinate_axis(&j.axis),
        }
    }
    /// a·v.
    #[inline]
    fn along(&self, v: &Vector3<f64>) -> f64 {
        match self.coordinate {
            Some((0, sign)) => sign * v.x,
            Some((1, sign)) => sign * v.y,
            Some((_, sign)) => sign * v.z,
            None => self.axis.dot(v),
        }
    }
    /// S·f: a·n (revolute) or a·f (prismatic).
    #[inline]
    fn dot(&self, f: &Force<f64>) -> f64 {
        self.along(if self.revolute { &f.n } else { &f.f })
    }
    /// Iᶜ S: (Ī a, a × h) for a revolute joint, (h × a, m a) for a prismatic one.
    #[inline]
    fn column_force(&self, ic: &BodyInertia<f64>) -> Force<f64> {
        let (ia, axh) = match self.coordinate {
            Some((k, sign)) => {
                let h = ic.h * sign;
                let axh = match k {
                    0 => Vector3::new(0.0, -h.z, h.y),
                    1 => Vector3::new(h.z, 0.0, -h.x),
                    _ => Vector3::new(-h.y, h.x, 0.0),
                };
                (ic.i.column(k) * sign, axh)
            }
            None => (ic.i * self.axis, self.axis.cross(&ic.h)),
        };
        if self.revolute {
            Force { n: ia, f: axh }
        } else {
            Force {
                n: -axh,
                f: self.axis * ic.m,
            }
        }
    }
}

/// S·f for the joint's unit axis: a·n (revolute) or a·f (prismatic).
#[inline]
fn subspace_dot(j: &Joint, f: &Force<f64>) -> f64 {
    match j.kind {
        JointKind::Revolute => j.axis.dot(&f.n),
        JointKind::Prismatic => j.axis.dot(&f.f),
    }
}

/// The tip point ([`Model::tip_point`] on [`Model::tip_body`]) in the base frame at
/// `q`, m: forward kinematics along the chain to the tip body. `q` has length
/// `model.dof()` (callers check).
pub fn tip_position(model: &Model, q: &[f64]) -> Vector3<f64> {
    let (rot, pos) = body_frames(model, q);
    let b = model.tip_body.min(model.dof().saturating_sub(1));
    pos[b] + rot[b] * model.tip_point
}

/// The world rotation and origin of each body at `q`: R_w,i = R_w,parent·Eᵢᵀ and
/// p_w,i = p_w,parent + R_w,parent·rᵢ (the transform's E and r, Featherstone 2.8).
fn body_frames(model: &Model, q: &[f64]) -> (Vec<Matrix3<f64>>, Vec<Vector3<f64>>) {
    let n = model.dof();
    let mut rot = vec![Matrix3::identity(); n];
    let mut pos = vec![Vector3::zeros(); n];
    for (i, j) in model.joints.iter().enumerate() {
        let x = joint_transform_f64(j, q[i]);
        let (r_p, p_p) = match j.parent {
            Some(p) => (rot[p], pos[p]),
            None => (Matrix3::identity(), Vector3::zeros()),
        };
        rot[i] = r_p * x.e.transpose();
        pos[i] = p_p + r_p * x.r;
    }
    (rot, pos)
}

/// The tip point's position (as [`tip_position`]) and its Jacobian J = ∂p/∂q
/// (3 × dof, Arimoto–Miyazaki (52) for y = the tip's position): column i is
/// zᵢ × (p − oᵢ) for a revolute joint on the tip's chain (zᵢ its unit axis and oᵢ
/// its origin in the base frame), zᵢ for a prismatic one, 0 off the chain.
pub fn tip_jacobian(model: &Model, q: &[f64]) -> (Vector3<f64>, DMatrix<f64>) {
    let n = model.dof();
    let (rot, pos) = body_frames(model, q);
    let b = model.tip_body.min(n.saturating_sub(1));
    let tip = pos[b] + rot[b] * model.tip_point;
    let mut jac = DMatrix::zeros(3, n);
    let mut at = Some(b);
    while let Some(i) = at {
        let Some(j) = model.joints.get(i) else {
            break;
        };
        // The axis is fixed by the joint's own motion, so the body frame carries it.
        let z = rot[i] * j.axis;
        let column = match j.kind {
            JointKind::Revolute => z.cross(&(tip - pos[i])),
            JointKind::Prismatic => z,
        };
        jac.set_column(i, &column);
        at = j.parent;
    }
    (tip, jac)
}

/// CRBA over any scalar ([`Real`]): M(q) row-major. With intervals it encloses M over
/// a box in one pass; with duals it also gives a directional derivative of M.
pub fn mass_matrix_generic<T: Real>(model: &Model, q: &[T]) -> Vec<T> {
    let n = model.dof();
    let mut m = vec![T::zero(); n * n];
    crba_into(model, q, &mut m);
    for (i, d) in model.armature.iter().enumerate().take(n) {
        m[i * n + i] += T::from_f64(*d);
    }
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
///
/// Featherstone Table 7.1 in each body's frame, with the structure the dense 6×6
/// form hides made explicit: articulated inertias are kept as 3×3 blocks
/// (`SpatialInertia`) and carried to the parent by a block congruence; U = IᴬS
/// is a pair of 3×3-times-axis products since S is a unit axis; transforms are
/// applied as rotations plus cross products. The per-joint work lives on the stack
/// for models of up to 8 joints.
pub fn aba(model: &Model, q: &[f64], qd: &[f64], tau: &[f64]) -> Option<DVector<f64>> {
    let n = model.dof();
    let mut qdd = DVector::zeros(n);
    let ok = if n <= STACK_DOF {
        let mut work = [AbaNode::zero(); STACK_DOF];
        aba_in(model, q, qd, tau, &mut work[..n], qdd.as_mut_slice())
    } else {
        let mut work = vec![AbaNode::zero(); n];
        aba_in(model, q, qd, tau, &mut work, qdd.as_mut_slice())
    };
    ok.then_some(qdd)
}

/// The ABA's per-joint quantities, in the joint's child frame.
#[derive(Clone, Copy)]
struct AbaNode {
    /// Parent-to-child transform.
    x: Transform,
    /// Body velocity, then (third pass) acceleration.
    v: Motion,
    /// Velocity-product acceleration v × S q̇.
    c: Motion,
    /// Articulated inertia Iᴬ.
    ia: SpatialInertia,
    /// Articulated bias force pᴬ.
    pa: Force,
    /// U = Iᴬ S.
    u: Force,
    /// 1 / (S·U).
    d_inv: f64,
    /// τ − S·pᴬ.
    tau_bias: f64,
}

impl AbaNode {
    fn zero() -> Self {
        Self {
            x: Transform::identity(),
            v: Motion::zero(),
            c: Motion::zero(),
            ia: SpatialInertia::zero(),
            pa: Force::zero(),
            u: Force::zero(),
            d_inv: 0.0,
            tau_bias: 0.0,
        }
    }
}

/// The unit twist of joint `j` times `s`: (a s, 0) or (0, a s).
#[inline]
fn subspace_times(j: &Joint, s: f64) -> Motion<f64> {
    match j.kind {
        JointKind::Revolute => Motion {
            w: j.axis * s,
            v: Vector3::zeros(),
        },
        JointKind::Prismatic => Motion {
            w: Vector3::zeros(),
            v: j.axis * s,
        },
    }
}

/// The three ABA passes into `qdd`; false when some S·U is not a positive number.
fn aba_in(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    work: &mut [AbaNode],
    qdd: &mut [f64],
) -> bool {
    let n = model.dof();
    for i in 0..n {
        let j = &model.joints[i];
        let x = joint_transform_f64(j, q[i]);
        let vj = subspace_times(j, qd[i]);
        let v = match j.parent {
            Some(p) => x.motion(&work[p].v).add(&vj),
            None => vj,
        };
        let body = BodyInertia::of(&j.body);
        let node = &mut work[i];
        node.x = x;
        node.v = v;
        node.c = v.cross_motion(&vj);
        node.ia = SpatialInertia::from_body(&body);
        node.pa = v.cross_force(&body.times(&v));
    }
    for i in (0..n).rev() {
        let j = &model.joints[i];
        let node = work[i];
        let a = &j.axis;
        // U = Iᴬ S and D = S·U for S = (a, 0) or (0, a).
        let (u, d) = match j.kind {
            JointKind::Revolute => {
                let un = node.ia.a * a;
                (
                    Force {
                        n: un,
                        f: node.ia.b.tr_mul(a),
                    },
                    a.dot(&un),
                )
            }
            JointKind::Prismatic => {
                let uf = node.ia.c * a;
                (
                    Force {
                        n: node.ia.b * a,
                        f: uf,
                    },
                    a.dot(&uf),
                )
            }
        };
        // The rotor's reflected inertia adds to D (Featherstone's D = SᵀU + I_a).
        let d = d + model.armature_of(i);
        if !(d.is_finite() && d > 0.0) {
            return false;
        }
        let d_inv = 1.0 / d;
        let tau_bias = tau[i] - subspace_dot(j, &node.pa);
        work[i].u = u;
        work[i].d_inv = d_inv;
        work[i].tau_bias = tau_bias;
        if let Some(p) = j.parent {
            let ia = node.ia.minus_outer(&u, d_inv);
            let ia_c = ia.times(&node.c);
            let k = tau_bias * d_inv;
            let pa = Force {
                n: node.pa.n + ia_c.n + u.n * k,
                f: node.pa.f + ia_c.f + u.f * k,
            };
            let add_i = ia.in_parent_frame(&node.x);
            let add_p = node.x.force_to_parent_f64(&pa);
            let parent = &mut work[p];
            parent.ia.add_assign(&add_i);
            parent.pa = parent.pa.add(&add_p);
        }
    }
    let a0 = base_acceleration::<f64>(model, true);
    for i in 0..n {
        let j = &model.joints[i];
        let ap = j.parent.map_or(a0, |p| work[p].v);
        let node = &work[i];
        let a_prime = node.x.motion(&ap).add(&node.c);
        let qddi = (node.tau_bias - a_prime.dot(&node.u)) * node.d_inv;
        qdd[i] = qddi;
        // The velocity is no longer needed: the slot now holds the acceleration.
        work[i].v = a_prime.add(&subspace_times(j, qddi));
    }
    true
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

#[cfg(test)]
mod tests {
    use super::*;

    /// J of [`tip_jacobian`] against central differences of [`tip_position`] on
    /// the planar Pelican, a prismatic chain (the Stanford arm) and two URDF arms
    /// whose joint origins carry rotations (UR5, Panda), at quasi-random postures.
    #[test]
    fn the_tip_jacobian_is_the_derivative_of_the_tip_position() {
        use crate::model::urdf::model_from_urdf;
        let earth = Vector3::new(0.0, 0.0, -9.81);
        let arms = [
            crate::model::presets::Planar2r::PELICAN
                .model("pelican")
                .expect("preset"),
            crate::model::presets::stanford_arm_3().expect("preset"),
            model_from_urdf(
                include_str!("../../tests/fixtures/ur5.urdf"),
                Some("tool0"),
                earth,
            )
            .expect("ur5"),
            model_from_urdf(
                include_str!("../../tests/fixtures/panda.urdf"),
                Some("panda_link8"),
                earth,
            )
            .expect("panda"),
        ];
        for model in arms {
            let n = model.dof();
            for k in 0..20 {
                let q: Vec<f64> = (0..n)
                    .map(|i| ((k * 7 + i * 13) as f64 * 0.618_034).fract() * 2.0 - 1.0)
                    .collect();
                let (p, jac) = tip_jacobian(&model, &q);
                assert!((p - tip_position(&model, &q)).norm() < 1e-12);
                let h = 1e-6;
                for i in 0..n {
                    let (mut a, mut b) = (q.clone(), q.clone());
                    a[i] += h;
                    b[i] -= h;
                    let column = (tip_position(&model, &a) - tip_position(&model, &b)) / (2.0 * h);
                    let err = (column - jac.column(i)).norm();
                    assert!(err < 1e-7, "{} joint {i}: |ΔJ| = {err}", model.name);
                }
            }
        }
    }
}
