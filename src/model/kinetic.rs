//! A lower bound of λ_min{M} that holds for every q at once, from the kinetic energy,
//! with no search over the joint domain (step 9 of [`super::bounds`]).
//!
//! # The argument
//! Let vᵦ be the spatial velocity of body b in its own frame and v = (v₁, …, vₙ) ∈
//! ℝ⁶ⁿ. The kinetic energy is ½q̇ᵀM(q)q̇ = ½Σᵦ vᵦᵀIᵦvᵦ = ½vᵀ𝕀v, with Iᵦ the body's
//! spatial inertia about its frame origin and 𝕀 = blockdiag(Iᵦ) (this is how CRBA
//! defines M). The velocities obey vᵦ = Xᵦ(qᵦ)v_p + Sᵦq̇ᵦ (p the parent body, v_p = 0
//! on the base), with Xᵦ(q) = X_J(q)X_T: the fixed placement X_T, then the joint's
//! motion X_J(q). Pairing with Sᵦ = (a, 0) (revolute joints only: a model with a
//! prismatic joint gets no bound here, and cannot be certified anyway): X_J(q) is the
//! rotation R(q)ᵀ, and Rodrigues' R = I + sin q·K + (1 − cos q)·K₂ as
//! `dynamics::joint_transform` builds it (K = [a]×, so Ka = 0 exactly; K₂ = fl(aaᵀ − I)
//! = aaᵀ − I + Δ with ‖Δ‖_F ≤ 2u(‖a‖² + √3), so ‖Δa‖ ≤ 4ε‖a‖) maps a to
//! a + (1 − cos q)·((‖a‖² − 1)a + Δa). For an exact unit axis and exact K₂ this is a:
//! the axis is fixed by a rotation about itself.
//!
//! Hence ‖a‖²q̇ᵦ = Sᵦᵀvᵦ − Sᵦᵀ X_T v_p − dᵦ(q)ᵀX_T v_p with ‖dᵦ‖ ≤ 2(|‖a‖² − 1| + 4ε)‖a‖:
//! q̇ = Av + Ev with a *constant* matrix A (row b: Sᵦᵀ/‖a‖² at block b, −(X_TᵀSᵦ)ᵀ/‖a‖²
//! at block p) and an error E whose row b has norm ≤ ηᵦ = ‖dᵦ‖·‖X_T‖₂/‖a‖² (‖X_T‖₂ ≤
//! its Frobenius norm ‖E_T‖_F(2 + 2‖r_T‖²)^½), so ‖E‖₂ ≤ η = (Σηᵦ²)^½, about 1e-15.
//! With (u + w)² ≤ (1 + δ)u² + (1 + 1/δ)w² for any δ > 0,
//!
//!   ‖q̇‖² ≤ (1 + δ)‖Av‖² + (1 + 1/δ)η²‖v‖².
//!
//! So if H(t) = 𝕀 − t(1 + δ)AᵀA − t(1 + 1/δ)η²·I ⪰ 0 for some t > 0, then
//! q̇ᵀMq̇ = vᵀ𝕀v ≥ t‖q̇‖² for every q and q̇: λ_min(M(q)) ≥ t on the whole
//! configuration space, whatever the joint domain. H(t) does not depend on q. It is
//! tested by interval Cholesky (positive pivots prove H(t) ≻ 0; every entry is
//! computed in outward-rounded interval arithmetic from the model's f64 parameters),
//! at t a little below the f64 estimate 1/λ_max(A𝕀⁻¹Aᵀ), the largest t for which
//! H(t) ⪰ 0 when η = 0 (a Schur complement). δ = 2⁻²⁰ (so 1 + δ and 1 + 1/δ are exact).
//!
//! The argument needs the model's numbers as the CRBA uses them: finite, every
//! rotational inertia exactly symmetric (the CRBA reads both triangles of it, this
//! bound one), every placement rotation orthonormal; [`applies`] checks that
//! (a cold review found a false bound for each of an asymmetric inertia and a NaN
//! placement before the check).
//!
//! # What it needs and how tight it is
//! Every body's spatial inertia must be positive definite (mass > 0 and a rotational
//! inertia about the centre of mass ≻ 0); otherwise no t > 0 passes and the bound is
//! `None`. The bound relaxes the kinematics (it minimises over all v ∈ ℝ⁶ⁿ, not only
//! over the velocities the joints can produce), so it is below the true λ_min: the
//! tests and `cargo run --release --example model_bounds` report how far.

use nalgebra::{DMatrix, Matrix6, Vector3};

use super::dynamics::joint_transform;
use super::scalar::{Interval, Real};
use super::spatial::{Force, Motion, inertia_times};
use super::{JointKind, Model};

/// δ of the module doc: 2⁻²⁰, so that 1 + δ and 1 + 1/δ are exact in f64.
const DELTA: f64 = 1.0 / 1_048_576.0;

/// The constant parts of the argument, in interval arithmetic.
struct Energy {
    n: usize,
    /// 𝕀, 6n × 6n row-major (block diagonal).
    inertia: Vec<Interval>,
    /// AᵀA, 6n × 6n row-major.
    gram: Vec<Interval>,
    /// An upper bound of η².
    eta_squared: f64,
    /// The f64 rows of A and blocks of 𝕀 (for the estimate).
    rows: Vec<Vec<f64>>,
    blocks: Vec<Matrix6<f64>>,
}

fn force_entries(f: &Force<Interval>) -> [Interval; 6] {
    [f.n.x, f.n.y, f.n.z, f.f.x, f.f.y, f.f.z]
}

fn energy(model: &Model) -> Energy {
    let n = model.dof();
    let size = 6 * n;
    let mut inertia = vec![Interval::point(0.0); size * size];
    let mut blocks = Vec::with_capacity(n);
    let mut rows: Vec<Vec<Interval>> = Vec::with_capacity(n);
    let mut eta_squared = Interval::point(0.0);
    for (b, j) in model.joints.iter().enumerate() {
        // Iᵦ column by column: the momentum of each unit motion.
        let mut block = Matrix6::zeros();
        for k in 0..6 {
            let mut w = Vector3::<Interval>::zeros();
            let mut v = Vector3::<Interval>::zeros();
            if k < 3 {
                w[k] = Interval::point(1.0);
            } else {
                v[k - 3] = Interval::point(1.0);
            }
            let col = force_entries(&inertia_times(&j.body, &Motion { w, v }));
            for (r, e) in col.iter().enumerate() {
                inertia[(6 * b + r) * size + 6 * b + k] = *e;
                block[(r, k)] = e.mid();
            }
        }
        blocks.push(block);
        // Sᵦ as a force-like row (pairs with a motion by n·ω + f·v).
        let axis: Vector3<Interval> = j.axis.map(Interval::point);
        let zero = Vector3::<Interval>::zeros();
        // Revolute only ([`applies`]): S = (a, 0).
        let s = Force { n: axis, f: zero };
        let norm2 = axis.dot(&axis);
        let inv = Real::recip(norm2);
        let mut row = vec![Interval::point(0.0); size];
        for (r, e) in force_entries(&s).iter().enumerate() {
            row[6 * b + r] = *e * inv;
        }
        if let Some(p) = j.parent {
            // X_T = X(0) (R(0) = I), enclosed; X_TᵀSᵦ.
            let xt0 = joint_transform::<Interval>(j, Interval::point(0.0));
            let back = force_entries(&xt0.force_to_parent(&s));
            for (r, e) in back.iter().enumerate() {
                row[6 * p + r] = -(*e * inv);
            }
            // R(q)a = a + (1 − cos q)·((‖a‖² − 1)a + Δa) with Δ = fl(aaᵀ − I) − (aaᵀ − I),
            // ‖Δa‖ ≤ 4ε‖a‖ (module doc); the deviation reaches v_p through X_T, whose
            // 2-norm is at most its Frobenius norm ‖E‖_F·√(2 + 2‖r‖²).
            let e_f2 = xt0
                .e
                .iter()
                .fold(Interval::point(0.0), |acc, v| acc + v.square());
            let r2 = xt0
                .r
                .iter()
                .fold(Interval::point(0.0), |acc, v| acc + v.square());
            let xt_norm = Real::sqrt(e_f2 * (Interval::point(2.0) + Interval::point(2.0) * r2));
            let dev = Interval::point((norm2 - Interval::point(1.0)).mag() + 4.0 * f64::EPSILON);
            let eta_b = Interval::point(2.0) * dev * Real::sqrt(norm2) * xt_norm * inv;
            eta_squared += eta_b.square();
        }
        rows.push(row);
    }
    let mut gram = vec![Interval::point(0.0); size * size];
    for row in &rows {
        let nz: Vec<usize> = (0..size)
            .filter(|&i| row[i] != Interval::point(0.0))
            .collect();
        for &i in &nz {
            for &k in &nz {
                gram[i * size + k] += row[i] * row[k];
            }
        }
    }
    Energy {
        n,
        inertia,
        gram,
        eta_squared: eta_squared.hi,
        rows: rows
            .iter()
            .map(|r| r.iter().map(Interval::mid).collect())
            .collect(),
        blocks,
    }
}

/// 1/λ_max(A𝕀⁻¹Aᵀ) in f64, or `None` when a body's spatial inertia is not
/// positive definite.
fn estimate(e: &Energy) -> Option<f64> {
    let n = e.n;
    let mut inverse = Vec::with_capacity(n);
    for block in &e.blocks {
        inverse.push(block.cholesky()?.inverse());
    }
    let k = DMatrix::from_fn(n, n, |i, j| {
        (0..n)
            .map(|b| {
                let ri = nalgebra::Vector6::from_fn(|r, _| e.rows[i][6 * b + r]);
                let rj = nalgebra::Vector6::from_fn(|r, _| e.rows[j][6 * b + r]);
                (ri.transpose() * inverse[b] * rj)[(0, 0)]
            })
            .sum::<f64>()
    });
    let top = k.symmetric_eigenvalues().max();
    (top.is_finite() && top > 0.0).then(|| 1.0 / top)
}

/// Whether H(t) ≻ 0, by interval Cholesky.
fn passes(e: &Energy, t: f64) -> bool {
    let size = 6 * e.n;
    let tg = Interval::point(t) * Interval::point(1.0 + DELTA);
    let shift =
        (Interval::point(t) * Interval::point(1.0 + 1.0 / DELTA) * Interval::point(e.eta_squared))
            .hi;
    let h: Vec<Interval> = (0..size * size)
        .map(|idx| {
            let mut v = e.inertia[idx] - tg * e.gram[idx];
            if idx / size == idx % size {
                v -= Interval::point(shift.next_up());
            }
            v
        })
        .collect();
    super::bounds::interval_cholesky_positive(&h, size, 0.0)
}

/// Whether the argument applies to the model as it stands: all joints revolute,
/// every number finite, every rotational inertia exactly symmetric (the CRBA reads
/// both triangles, this bound one), every placement rotation orthonormal to 1e-12.
/// The fields of a [`Model`] are public, so this is checked here and not only in
/// [`Model::new`] (review of issue #11: an asymmetric inertia and a NaN placement
/// each gave a bound above the true λ_min before).
fn applies(model: &Model) -> bool {
    model.joints.iter().all(|j| {
        let r = &j.origin.rotation;
        let orthonormal = (r.transpose() * r - nalgebra::Matrix3::identity())
            .abs()
            .max()
            <= 1e-12;
        j.kind == JointKind::Revolute
            && j.axis.iter().all(|v| v.is_finite())
            && j.origin.translation.iter().all(|v| v.is_finite())
            && r.iter().all(|v| v.is_finite())
            && orthonormal
            && j.body.mass.is_finite()
            && j.body.com.iter().all(|v| v.is_finite())
            && j.body.inertia.iter().all(|v| v.is_finite())
            && j.body.inertia == j.body.inertia.transpose()
    })
}

/// A proved lower bound of λ_min(M(q)) over every q (module doc), or `None` when the
/// argument gives no positive bound (a body whose spatial inertia is singular) or
/// does not apply ([`applies`]: a prismatic joint, a non-finite number, an
/// asymmetric inertia).
pub(crate) fn kinetic_lambda_min(model: &Model) -> Option<f64> {
    if !applies(model) {
        return None;
    }
    let e = energy(model);
    let t0 = estimate(&e)?;
    [1.0 - 1e-5, 1.0 - 1e-3, 0.99, 0.9, 0.5, 0.1]
        .into_iter()
        .map(|f| t0 * f)
        .find(|&t| passes(&e, t))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::dynamics::mass_matrix;
    use crate::model::presets::{Planar2r, stanford_arm_3};
    use crate::model::urdf::model_from_urdf;

    fn arms() -> Vec<Model> {
        let earth = nalgebra::Vector3::new(0.0, 0.0, -9.81);
        vec![
            Planar2r::PELICAN.model("pelican").expect("preset"),
            stanford_arm_3().expect("preset"),
            model_from_urdf(include_str!("../../tests/fixtures/arm6.urdf"), None, earth)
                .expect("arm6"),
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
        ]
    }

    #[test]
    fn the_kinetic_bound_is_below_lambda_min_at_every_sampled_state() {
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for m in arms() {
            if m.joints.iter().any(|j| j.kind == JointKind::Prismatic) {
                assert_eq!(
                    kinetic_lambda_min(&m),
                    None,
                    "{}: revolute joints only",
                    m.name
                );
                continue;
            }
            let bound = kinetic_lambda_min(&m).expect("every body has a PD spatial inertia");
            assert!(bound > 0.0, "{}", m.name);
            let mut lowest = f64::INFINITY;
            for _ in 0..3000 {
                let q: Vec<f64> = m
                    .joints
                    .iter()
                    .map(|j| match j.limits {
                        Some([lo, hi]) if j.kind == JointKind::Prismatic => lo + next() * (hi - lo),
                        _ => (2.0 * next() - 1.0) * std::f64::consts::PI,
                    })
                    .collect();
                lowest = lowest.min(mass_matrix(&m, &q).symmetric_eigenvalues().min());
            }
            println!(
                "{}: kinetic bound {bound:.6e}, sampled min {lowest:.6e}",
                m.name
            );
            assert!(bound <= lowest, "{}: {bound} > {lowest}", m.name);
        }
    }

    /// Regression (cold review, issue #11): the CRBA reads both triangles of a body's
    /// inertia and this bound one, so an asymmetric inertia (reachable through the
    /// public fields) gave t = 1e-11 for an indefinite M.
    #[test]
    fn an_asymmetric_inertia_gives_no_kinetic_bound() {
        let joint = |name: &str, parent, axis, inertia| crate::model::Joint {
            name: name.into(),
            kind: JointKind::Revolute,
            parent,
            origin: crate::model::Placement::identity(),
            axis,
            limits: None,
            body: crate::model::Inertial {
                mass: 1e-6,
                com: nalgebra::Vector3::zeros(),
                inertia,
            },
        };
        let mut m = Model::new(
            "asymmetric",
            vec![
                joint(
                    "j0",
                    None,
                    nalgebra::Vector3::z(),
                    nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1e-9, 1e-9, 1e-11)),
                ),
                joint(
                    "j1",
                    Some(0),
                    nalgebra::Vector3::y(),
                    nalgebra::Matrix3::from_diagonal_element(1e-9),
                ),
            ],
            nalgebra::Vector3::new(0.0, 0.0, -9.81),
        )
        .expect("model");
        assert!(
            kinetic_lambda_min(&m).is_some(),
            "the symmetric model has a bound"
        );
        m.joints[1].body.inertia =
            nalgebra::Matrix3::new(1e-9, 9e-10, 0.0, 0.0, 1e-9, 0.0, 0.0, 9e-10, 1e-9);
        assert_eq!(kinetic_lambda_min(&m), None);
    }

    /// Regression (cold review, issue #11): a NaN placement never met the interval
    /// arithmetic (0·NaN was taken as 0), so a model with M = NaN got a bound.
    #[test]
    fn a_non_finite_placement_gives_no_kinetic_bound() {
        let mut m = Planar2r::PELICAN.model("pelican").expect("preset");
        m.joints[1].origin.translation.x = f64::NAN;
        assert_eq!(kinetic_lambda_min(&m), None);
        let mut m = Planar2r::PELICAN.model("pelican").expect("preset");
        m.joints[1].origin.rotation[(0, 1)] = 0.5;
        assert_eq!(
            kinetic_lambda_min(&m),
            None,
            "a rotation that is not orthonormal"
        );
    }

    #[test]
    fn a_body_without_rotational_inertia_gives_no_kinetic_bound() {
        // A planar 2R arm of point masses: each spatial inertia is singular.
        let mut m = Planar2r::PELICAN.model("pelican").expect("preset");
        for j in &mut m.joints {
            j.body.inertia = nalgebra::Matrix3::zeros();
        }
        assert_eq!(kinetic_lambda_min(&m), None);
    }
}
