//! The dynamic bounds of a model over its joint domain: λ_max{M}, λ_min{M}, k_c, k_g
//! and k_m, by two methods.
//!
//! Definitions (Q is the box of joint limits, a continuous joint's range is [−π, π]):
//! - λ_max{M} = sup_Q λ_max(M(q)), λ_min{M} = inf_Q λ_min(M(q));
//! - k_c = sup_{q∈Q, ‖x‖=1} ‖C(q, x)x‖ (Kasac Property 3, eq. (6));
//! - k_g = sup_Q ‖∂g/∂q‖₂ (a Lipschitz constant of g on the convex Q, Property 4);
//! - k_m = sup_{q∈Q, ‖x‖=1} ‖Ṁ(q, x)‖₂ with Ṁ(q, x) = Σᵢ xᵢ ∂M/∂qᵢ (Arimoto–Miyazaki's
//!   bound on ∂R/∂θ, see [`crate::laws::arimoto`]).
//!
//! # `sound`: branch and bound over boxes with rigorous enclosures
//! The domain (q, and for k_c and k_m the direction x) is split into boxes kept in a
//! priority queue by their upper bound. For each box:
//! 1. the dynamics are evaluated once in interval arithmetic ([`Interval`], outward
//!    rounding on every operation): M(q) column by column as RNEA(q, 0, eⱼ) without
//!    gravity; ∂g/∂q as RNEA over [`Dual`]`<Interval>` seeded on each qₖ; C(q, x)x as
//!    RNEA(q, x, 0) without gravity; Ṁ(q, x) as the dual part of M(q + εx). By the
//!    inclusion property of interval arithmetic, the true value at every point of
//!    the box lies in the computed intervals.
//! 2. the enclosure of a matrix A ∈ [A_c − R, A_c + R] (entrywise) bounds its
//!    eigenvalues by Weyl's inequality: |λₖ(A) − λₖ(A_c)| ≤ ‖A − A_c‖₂ ≤ ‖R‖₂, and
//!    likewise its singular values. So λ_max ≤ λ_max(A_c) + ‖R‖₂ and
//!    λ_min ≥ λ_min(A_c) − ‖R‖₂ on the box, and ‖A‖₂ ≤ ‖A_c‖₂ + ‖R‖₂.
//! 3. directions: ‖C(q, x)x‖/‖x‖² and ‖Ṁ(q, x)‖₂/‖x‖ do not change when x is scaled
//!    or negated, so the unit sphere can be replaced by the faces xₖ = 1, |xᵢ| ≤ 1 of
//!    the cube (every direction meets one of them after a sign flip); on a face box
//!    ‖x‖² ≥ 1 + Σᵢ≠ₖ min xᵢ², which divides the enclosure of the numerator.
//! 4. the value at the box centre (plain f64) is a point of the true function, so
//!    the best of them is a lower bound of the supremum (the `estimate`).
//!
//! The search pops the box with the largest upper bound, which is therefore an upper
//! bound over the whole domain, and stops when it is within `tolerance` (relative)
//! of the estimate: the true supremum lies in [estimate, bound]. When the box or time
//! budget runs out first, the bound is still an upper bound, only looser; the result
//! says so. Rounding: intervals round outward; the eigenvalues and singular values
//! of the f64 centre and radius matrices come from backward-stable solvers, and a
//! slack of 1e-10·(‖A_c‖_F + ‖R‖_F) is added to cover their error.
//!
//! M(q), C and Ṁ do not depend on the coordinates of joints on the base (the whole
//! subtree moves rigidly, which leaves kinetic energy unchanged), so those are fixed
//! at 0 for λ, k_c and k_m.
//!
//! A payload range [m_lo, m_hi] is certified as a whole: M(q), C and ∂g/∂q are affine
//! in the payload mass, so λ_max, ‖C(q,x)x‖, ‖∂g/∂q‖₂ and ‖Ṁ‖₂ are convex in it (a
//! maximum of affine functions) and λ_min concave; each extremum over the range is
//! attained at an end, and the bounds are the worse of the two ends.
//!
//! # `sampled`: an estimate
//! Quasi-random points (a fixed-seed generator), then argmin's Nelder–Mead from the
//! best few ([`crate::optim::local_maximise`]). Tight and fast, but a sampled
//! maximum under-estimates the supremum: it is never labelled a guarantee.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::time::{Duration, Instant};

use nalgebra::DMatrix;

use super::dynamics::{
    coriolis_times_velocity, gravity_generic, mass_matrix, mass_matrix_generic, rnea_generic,
};
use super::scalar::{Dual, Interval, Real};
use super::{JointKind, Model};
use crate::work::{Cut, Phase, WorkLimit};

/// How the bounds were computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Sound,
    Sampled,
}

/// Settings of the bound computation. Every field has a default
/// ([`BoundsSettings::default`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundsSettings {
    /// `sound`: stop when (bound − estimate) ≤ tolerance·|estimate| (+ a 1e-12
    /// absolute floor for quantities that vanish). Dimensionless; default 0.05;
    /// typical 0.01–0.2.
    pub tolerance: f64,
    /// `sound`: most boxes evaluated per quantity; default 200 000.
    pub max_boxes: usize,
    /// Wall-clock budget for the whole computation; default 30 s.
    pub time_budget: Duration,
    /// `sampled`: number of quasi-random points per quantity; default 4000.
    pub samples: usize,
    /// The joint box the suprema are over; default [`BoundsDomain::FullTurn`].
    pub domain: BoundsDomain,
}

impl Default for BoundsSettings {
    fn default() -> Self {
        Self {
            tolerance: 0.05,
            max_boxes: 200_000,
            time_budget: Duration::from_secs(30),
            samples: 4000,
            domain: BoundsDomain::FullTurn,
        }
    }
}

/// Whether a sound search met its tolerance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum SearchStatus {
    /// bound − estimate within the tolerance.
    ToleranceReached,
    /// The box or time budget ran out: a sound bound is valid but looser; a sampled
    /// estimate explored fewer points than asked.
    BudgetExhausted,
    /// Sampled: no tolerance applies.
    Sampled,
}

impl SearchStatus {
    pub fn name(self) -> &'static str {
        match self {
            Self::ToleranceReached => "tolerance_reached",
            Self::BudgetExhausted => "budget_exhausted",
            Self::Sampled => "sampled",
        }
    }
}

/// One quantity's result (serialised as is in the `bounds` report's detail).
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct QuantityBound {
    /// The reported value: an upper bound (a lower bound for λ_min) when sound, the
    /// best sampled value when sampled.
    pub value: f64,
    /// The best value found at a point: a lower bound of a supremum (upper of an
    /// infimum).
    pub estimate: f64,
    /// |value − estimate| / |estimate| (0 when both vanish).
    pub relative_gap: f64,
    /// Where the estimate was found.
    pub at_q: Vec<f64>,
    /// The unit direction x of the estimate, for k_c and k_m.
    pub at_x: Option<Vec<f64>>,
    /// The payload mass of the estimate, kg (when the model has a payload).
    pub at_payload: Option<f64>,
    /// Boxes (sound) or points (sampled) evaluated.
    pub evaluations: usize,
    /// `tolerance_reached`, `budget_exhausted` (sound: still a valid bound, looser;
    /// sampled: fewer points than asked), `sampled`.
    pub status: SearchStatus,
}

/// All five bounds of a model.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelBounds {
    pub dof: usize,
    pub method: Method,
    pub lambda_max: QuantityBound,
    pub lambda_min: QuantityBound,
    pub k_c: QuantityBound,
    pub k_g: QuantityBound,
    pub k_m: QuantityBound,
    /// The joint domain used, per joint.
    pub domain: Vec<[f64; 2]>,
    /// Which domain that is.
    pub domain_kind: BoundsDomain,
    pub tolerance: f64,
    pub elapsed: Duration,
    /// Set when the request (its work-time limit, or a cancellation) stopped a
    /// search before its own budget did: a sentence for the report.
    pub cut: Option<String>,
}

/// Why bounds cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BoundsFromModelError {
    #[error("joint {joint}: a prismatic joint needs finite limits")]
    UnlimitedPrismatic { joint: String },
    #[error("joint {joint}: limits must be finite with lower < upper, got {limits:?}")]
    BadLimits { joint: String, limits: [f64; 2] },
    #[error("the model set is empty")]
    NoModel,
}

/// The joint domain the bounds are taken over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum BoundsDomain {
    /// Every revolute joint over a full turn [−π, π], whatever its limits: M, C and g
    /// are 2π-periodic in a revolute angle, so these bounds hold on all of Rⁿ, as
    /// Kasac's global theorem and Arimoto's Ω = {‖θ − θ₀‖ < π} need (nothing keeps
    /// the state inside the joint limits). Prismatic joints over their limits.
    #[default]
    FullTurn,
    /// The URDF joint limits (a full turn for continuous joints): information only,
    /// never the basis of a certificate.
    JointLimits,
}

impl BoundsDomain {
    pub fn name(self) -> &'static str {
        match self {
            Self::FullTurn => "full_turn",
            Self::JointLimits => "joint_limits",
        }
    }
}

/// The box the bounds are taken over, per joint ([`BoundsDomain`]).
pub fn joint_domain(
    model: &Model,
    domain: BoundsDomain,
) -> Result<Vec<[f64; 2]>, BoundsFromModelError> {
    let turn = [-std::f64::consts::PI, std::f64::consts::PI];
    model
        .joints
        .iter()
        .map(|j| match (j.limits, j.kind, domain) {
            (_, JointKind::Revolute, BoundsDomain::FullTurn) => Ok(turn),
            (Some([lo, hi]), _, _) if lo.is_finite() && hi.is_finite() && lo < hi => Ok([lo, hi]),
            (Some(l), _, _) => Err(BoundsFromModelError::BadLimits {
                joint: j.name.clone(),
                limits: l,
            }),
            (None, JointKind::Revolute, _) => Ok(turn),
            (None, JointKind::Prismatic, _) => Err(BoundsFromModelError::UnlimitedPrismatic {
                joint: j.name.clone(),
            }),
        })
        .collect()
}

// ---------------------------------------------------------------------------------
// Point (f64) evaluations.

fn gravity_jacobian(model: &Model, q: &[f64]) -> DMatrix<f64> {
    let n = model.dof();
    DMatrix::from_row_slice(n, n, &GravityJacobianFn.eval(model, q))
}

/// Ṁ(q, x) = Σᵢ xᵢ ∂M/∂qᵢ.
fn mass_matrix_derivative(model: &Model, q: &[f64], x: &[f64]) -> DMatrix<f64> {
    let n = model.dof();
    let p: Vec<f64> = q.iter().chain(x).copied().collect();
    DMatrix::from_row_slice(n, n, &MassMatrixDerivativeFn.eval(model, &p))
}

/// Most sweeps the SVD may take before [`spectral_norm`] gives up (it converges in
/// a few per singular value; the cap only stops a pathological input).
const MAX_SVD_ITERATIONS: usize = 10_000;

/// ‖A‖₂, the largest singular value; 0 for an empty matrix.
///
/// Never panics: nalgebra's ordered SVD panics on a NaN singular value ("Singular
/// value was NaN") and may iterate forever on non-finite input, so a matrix with a
/// NaN or ∞ entry gives +∞ without calling it, and so does an SVD that does not
/// converge or yields a NaN. +∞ is a sound (useless) upper bound of the norm, and
/// the searches skip non-finite point values. Validated models are finite and
/// capped (see [`crate::model::urdf::MAX_LENGTH`]), so this is a safety net.
fn spectral_norm(a: &DMatrix<f64>) -> f64 {
    if a.is_empty() {
        return 0.0;
    }
    if !a.iter().all(|x| x.is_finite()) {
        return f64::INFINITY;
    }
    let svd = nalgebra::SVD::try_new_unordered(
        a.clone(),
        false,
        false,
        5.0 * f64::EPSILON,
        MAX_SVD_ITERATIONS,
    );
    match svd {
        Some(svd) => {
            svd.singular_values.iter().fold(
                0.0,
                |m, &s| {
                    if s.is_nan() { f64::INFINITY } else { m.max(s) }
                },
            )
        }
        None => f64::INFINITY,
    }
}

/// (λ_min, λ_max) of the symmetric part of `a`.
///
/// Never panics: a matrix with a NaN or ∞ entry (on which nalgebra's symmetric
/// eigen-solver may loop or return NaN) gives (−∞, +∞) without calling the solver,
/// a sound enclosure of both (a lower bound of λ_min, an upper bound of λ_max), and
/// so do a NaN eigenvalue and a non-square matrix; an empty matrix gives (0, 0). On finite input the
/// implicit QR iteration converges (the solver scales by the largest entry first).
fn symmetric_extremes(a: &DMatrix<f64>) -> (f64, f64) {
    if a.is_empty() {
        return (0.0, 0.0);
    }
    if !a.is_square() || !a.iter().all(|x| x.is_finite()) {
        return (f64::NEG_INFINITY, f64::INFINITY);
    }
    let sym = (a + a.transpose()) * 0.5;
    if !sym.iter().all(|x| x.is_finite()) {
        // (a + aᵀ) overflowed: entries near f64::MAX.
        return (f64::NEG_INFINITY, f64::INFINITY);
    }
    let e = sym.symmetric_eigenvalues();
    if e.iter().any(|x| x.is_nan()) {
        return (f64::NEG_INFINITY, f64::INFINITY);
    }
    (e.min(), e.max())
}

/// Which of the five quantities.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Quantity {
    LambdaMax,
    LambdaMin,
    Kc,
    Kg,
    Km,
}

impl Quantity {
    fn has_direction(self) -> bool {
        matches!(self, Self::Kc | Self::Km)
    }
    /// Quantities of M, C, Ṁ ignore the base joints.
    fn ignores_base_joints(self) -> bool {
        !matches!(self, Self::Kg)
    }
}

/// The quantity at a point (x is normalised here), signed so that larger is worse:
/// λ_min is returned negated.
fn point_value(model: &Model, q: Quantity, qv: &[f64], x: &[f64]) -> f64 {
    match q {
        Quantity::LambdaMax => symmetric_extremes(&mass_matrix(model, qv)).1,
        Quantity::LambdaMin => -symmetric_extremes(&mass_matrix(model, qv)).0,
        Quantity::Kg => spectral_norm(&gravity_jacobian(model, qv)),
        Quantity::Kc => {
            let norm2: f64 = x.iter().map(|v| v * v).sum();
            if norm2 <= 0.0 {
                return 0.0;
            }
            coriolis_times_velocity(model, qv, x).norm() / norm2
        }
        Quantity::Km => {
            let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm <= 0.0 {
                return 0.0;
            }
            spectral_norm(&mass_matrix_derivative(model, qv, x)) / norm
        }
    }
}

// ---------------------------------------------------------------------------------
// Box (interval) evaluations.

/// A function of the box coordinates p = (q, x), written once over any [`Real`]: it
/// is evaluated in f64, enclosed over a box in intervals, and differentiated with
/// duals (for the mean-value form).
trait BoxFunction {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T>;
}

/// M(q), row-major; p = (q, ·). One CRBA pass.
struct MassMatrixFn;
impl BoxFunction for MassMatrixFn {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T> {
        mass_matrix_generic(model, &p[..model.dof()])
    }
}

/// ∂g/∂q, row-major (row i = ∂gᵢ); p = (q, ·). Dual parts of the composite-body
/// gravity (`gravity_generic`), one seeded pass per column.
struct GravityJacobianFn;
impl BoxFunction for GravityJacobianFn {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T> {
        let n = model.dof();
        let mut out = vec![T::zero(); n * n];
        for k in 0..n {
            let qk: Vec<Dual<T>> = p[..n]
                .iter()
                .enumerate()
                .map(|(i, &v)| Dual::new(v, if i == k { T::one() } else { T::zero() }))
                .collect();
            for (i, ti) in gravity_generic(model, &qk).into_iter().enumerate() {
                out[i * n + k] = ti.du;
            }
        }
        out
    }
}

/// C(q, x)x; p = (q, x).
struct CoriolisFn;
impl BoxFunction for CoriolisFn {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T> {
        let n = model.dof();
        let zero = vec![T::zero(); n];
        rnea_generic(model, &p[..n], &p[n..], &zero, false)
    }
}

/// Ṁ(q, x) = Σᵢ xᵢ ∂M/∂qᵢ, row-major; p = (q, x): the dual part of CRBA at q + εx.
struct MassMatrixDerivativeFn;
impl BoxFunction for MassMatrixDerivativeFn {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T> {
        let n = model.dof();
        let qd: Vec<Dual<T>> = p[..n]
            .iter()
            .zip(&p[n..])
            .map(|(&a, &b)| Dual::new(a, b))
            .collect();
        mass_matrix_generic(model, &qd)
            .into_iter()
            .map(|v| v.du)
            .collect()
    }
}

fn intersect(a: Interval, b: Interval) -> Interval {
    let lo = a.lo.max(b.lo);
    let hi = a.hi.min(b.hi);
    if lo <= hi { Interval::new(lo, hi) } else { a }
}

/// Encloses `f` over box `b` by the natural interval extension intersected with the
/// mean-value form f(c) + Σₖ ∂f/∂pₖ(B)·[−rₖ, rₖ] (∂f/∂pₖ over the whole box by
/// dual-interval evaluation). Also returns, per coordinate, its share of the width
/// (Σ over outputs of |∂f/∂pₖ(B)|·rₖ), which picks the coordinate to split.
fn enclose<F: BoxFunction>(f: &F, model: &Model, b: &[Interval]) -> (Vec<Interval>, Vec<f64>) {
    let natural = f.eval::<Interval>(model, b);
    let c: Vec<Interval> = b.iter().map(|i| Interval::point(i.mid())).collect();
    let mut mv = f.eval::<Interval>(model, &c);
    let mut share = vec![0.0; b.len()];
    for k in 0..b.len() {
        let r = b[k].radius();
        if r <= 0.0 {
            continue;
        }
        let seeded: Vec<Dual<Interval>> = b
            .iter()
            .enumerate()
            .map(|(i, &v)| Dual::new(v, Interval::point(if i == k { 1.0 } else { 0.0 })))
            .collect();
        // The mid-point may round: widen the offset a little so c ± r covers the box.
        let offset = Interval::new(-r * (1.0 + 1e-12), r * (1.0 + 1e-12));
        for (o, d) in mv.iter_mut().zip(f.eval::<Dual<Interval>>(model, &seeded)) {
            *o += d.du * offset;
            share[k] += d.du.mag() * r;
        }
    }
    let out = natural
        .into_iter()
        .zip(mv)
        .map(|(a, b)| intersect(a, b))
        .collect();
    (out, share)
}

fn centre_radius(n: usize, entries: &[Interval], symmetric: bool) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut c = DMatrix::from_fn(n, n, |i, j| entries[i * n + j].mid());
    let mut r = DMatrix::from_fn(n, n, |i, j| {
        let e = entries[i * n + j];
        (e.hi - e.mid()).max(e.mid() - e.lo)
    });
    if symmetric {
        // The true matrix is symmetric: centre on the symmetric part and widen the
        // radius by the asymmetry of the centres, so the box still contains it.
        let cs = (&c + c.transpose()) * 0.5;
        let asym = (&c - &cs).abs();
        r = r.zip_map(&r.transpose(), f64::max) + asym;
        c = cs;
    }
    (c, r)
}

fn slack(c: &DMatrix<f64>, r: &DMatrix<f64>) -> f64 {
    1e-10 * (c.norm() + r.norm())
}

/// An upper bound of the (signed) quantity over the box `b` = (q, x), and each
/// coordinate's share of the enclosure width.
fn box_upper_bound(model: &Model, q: Quantity, b: &[Interval], face: usize) -> (f64, Vec<f64>) {
    let n = model.dof();
    let xb = &b[n..];
    // inf ‖x‖² over a face box: x_face = 1 and the others' smallest squares.
    let min_norm2 = || -> f64 {
        xb.iter()
            .enumerate()
            .map(|(i, x)| if i == face { 1.0 } else { x.mig() * x.mig() })
            .sum::<f64>()
            * (1.0 - 4.0 * f64::EPSILON)
    };
    match q {
        Quantity::LambdaMax => {
            let (e, share) = enclose(&MassMatrixFn, model, b);
            let (c, r) = centre_radius(n, &e, true);
            let ub = symmetric_extremes(&c).1 + symmetric_extremes(&r).1.max(0.0) + slack(&c, &r);
            (ub, share)
        }
        Quantity::LambdaMin => {
            let (e, share) = enclose(&MassMatrixFn, model, b);
            let (c, r) = centre_radius(n, &e, true);
            let lb = symmetric_extremes(&c).0 - symmetric_extremes(&r).1.max(0.0) - slack(&c, &r);
            (-lb, share)
        }
        Quantity::Kg => {
            let (e, share) = enclose(&GravityJacobianFn, model, b);
            let (c, r) = centre_radius(n, &e, false);
            (spectral_norm(&c) + spectral_norm(&r) + slack(&c, &r), share)
        }
        Quantity::Kc => {
            let (h, share) = enclose(&CoriolisFn, model, b);
            let sup2: f64 = h.iter().map(|v| v.mag() * v.mag()).sum();
            let product = sup2.sqrt() * (1.0 + 4.0 * f64::EPSILON) / min_norm2();
            (product.min(direction_free_if_wide(model, b, q)), share)
        }
        Quantity::Km => {
            let (e, share) = enclose(&MassMatrixDerivativeFn, model, b);
            let (c, r) = centre_radius(n, &e, true);
            let (lo, hi) = symmetric_extremes(&c);
            let norm = lo.abs().max(hi.abs()) + symmetric_extremes(&r).1.max(0.0) + slack(&c, &r);
            let product = norm / min_norm2().sqrt();
            (product.min(direction_free_if_wide(model, b, q)), share)
        }
    }
}

/// [`direction_free_bound`] while the direction box is still wide (some |xᵢ| range
/// ≥ 0.5), where it can beat the product-space bound; +∞ (no help) afterwards, to
/// keep the cost of refined boxes down.
fn direction_free_if_wide(model: &Model, b: &[Interval], q: Quantity) -> f64 {
    let n = model.dof();
    if b[n..].iter().any(|x| x.hi - x.lo >= 0.5) {
        direction_free_bound(model, &b[..n], q)
    } else {
        f64::INFINITY
    }
}

/// A bound of k_c or k_m over a q-box that holds for every direction x at once, from
/// enclosures of the partial derivatives Dᵢ = ∂M/∂qᵢ (dual-interval RNEA):
/// - ‖Ṁ(q, x)‖₂ = ‖Σᵢ xᵢDᵢ‖₂ ≤ ‖x‖·(Σᵢ‖Dᵢ‖₂²)^½ (Cauchy–Schwarz);
/// - C(q, x)x has entries xᵀΓₖx with the Christoffel matrices
///   Γₖ[i][j] = ½(Dᵢ[k][j] + Dⱼ[k][i] − Dₖ[i][j]), so ‖C(q, x)x‖ ≤ ‖x‖²·(Σₖ‖Γₖ‖₂²)^½.
///
/// Looser than the product-space bound on small boxes, far tighter on wide ones
/// (many joints), where the direction coordinates have not been split yet; the
/// search uses the smaller of the two.
fn direction_free_bound(model: &Model, qb: &[Interval], q: Quantity) -> f64 {
    let n = model.dof();
    // d[i][(r, c)]: ∂M_rc/∂q_i over the box.
    let mut d: Vec<Vec<Interval>> = Vec::with_capacity(n);
    for i in 0..n {
        let seeded: Vec<Dual<Interval>> = qb
            .iter()
            .enumerate()
            .map(|(k, &v)| Dual::new(v, Interval::point(if k == i { 1.0 } else { 0.0 })))
            .collect();
        if qb[i].lo == qb[i].hi && model.joints[i].parent.is_none() {
            // M does not depend on a base joint: ∂M/∂qᵢ = 0 exactly.
            d.push(vec![Interval::point(0.0); n * n]);
            continue;
        }
        d.push(
            mass_matrix_generic(model, &seeded)
                .into_iter()
                .map(|v| v.du)
                .collect(),
        );
    }
    let norm_of = |entries: &[Interval]| -> f64 {
        let (c, r) = centre_radius(n, entries, true);
        let (lo, hi) = symmetric_extremes(&c);
        lo.abs().max(hi.abs()) + symmetric_extremes(&r).1.max(0.0) + slack(&c, &r)
    };
    let sum_sq: f64 = match q {
        Quantity::Km => d.iter().map(|di| norm_of(di).powi(2)).sum(),
        _ => (0..n)
            .map(|k| {
                let gamma: Vec<Interval> = (0..n * n)
                    .map(|ij| {
                        let (i, j) = (ij / n, ij % n);
                        (d[i][k * n + j] + d[j][k * n + i] - d[k][i * n + j]) * Interval::point(0.5)
                    })
                    .collect();
                norm_of(&gamma).powi(2)
            })
            .sum(),
    };
    sum_sq.sqrt() * (1.0 + 8.0 * f64::EPSILON)
}

struct Node {
    upper: f64,
    face: usize,
    b: Vec<Interval>,
    share: Vec<f64>,
}

impl PartialEq for Node {
    fn eq(&self, o: &Self) -> bool {
        self.upper.total_cmp(&o.upper) == Ordering::Equal
    }
}
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Node {
    fn cmp(&self, o: &Self) -> Ordering {
        self.upper.total_cmp(&o.upper)
    }
}

fn centre(b: &[Interval]) -> Vec<f64> {
    b.iter().map(Interval::mid).collect()
}

/// The coordinate to split: the largest share of the enclosure width, or the
/// relatively widest when no share is positive.
fn split_coordinate(b: &[Interval], share: &[f64], initial: &[f64]) -> Option<usize> {
    let pick = |score: &dyn Fn(usize) -> f64| {
        (0..b.len())
            .filter(|&i| b[i].hi > b[i].lo)
            .map(|i| (i, score(i)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
    };
    match pick(&|i| share[i]) {
        Some((i, s)) if s > 0.0 => Some(i),
        _ => pick(&|i| (b[i].hi - b[i].lo) / initial[i]).map(|(i, _)| i),
    }
}

/// Branch and bound for one quantity on one model; returns (bound, estimate, point,
/// boxes, status) with the signed convention of [`point_value`].
fn sound_search(
    model: &Model,
    q: Quantity,
    domain: &[[f64; 2]],
    settings: &BoundsSettings,
    phase: &Phase<'_>,
) -> (f64, f64, Vec<f64>, usize, SearchStatus) {
    let n = model.dof();
    let qbox: Vec<Interval> = model
        .joints
        .iter()
        .zip(domain)
        .map(|(j, d)| {
            if q.ignores_base_joints() && j.parent.is_none() {
                Interval::point(0.0)
            } else {
                Interval::new(d[0], d[1])
            }
        })
        .collect();
    let faces: Vec<usize> = if q.has_direction() {
        (0..n).collect()
    } else {
        vec![0]
    };
    let mut heap = BinaryHeap::new();
    let mut best = (f64::NEG_INFINITY, vec![0.0; 2 * n]);
    let mut evaluations = 0usize;
    let mut initial_widths = Vec::new();
    for &face in &faces {
        let mut b = qbox.clone();
        if q.has_direction() {
            b.extend((0..n).map(|i| {
                if i == face {
                    Interval::point(1.0)
                } else {
                    Interval::new(-1.0, 1.0)
                }
            }));
        } else {
            b.extend((0..n).map(|_| Interval::point(0.0)));
        }
        if initial_widths.is_empty() {
            initial_widths = b.iter().map(|i| (i.hi - i.lo).max(1.0)).collect();
        }
        let c = centre(&b);
        let v = point_value(model, q, &c[..n], &c[n..]);
        if v > best.0 {
            best = (v, c);
        }
        let (upper, share) = box_upper_bound(model, q, &b, face);
        evaluations += 1;
        heap.push(Node {
            upper,
            face,
            b,
            share,
        });
    }
    let floor = 1e-12;
    loop {
        let Some(top) = heap.pop() else {
            return (
                best.0,
                best.0,
                best.1,
                evaluations,
                SearchStatus::ToleranceReached,
            );
        };
        let gap = top.upper - best.0;
        if gap <= settings.tolerance * best.0.abs() + floor {
            return (
                top.upper,
                best.0,
                best.1,
                evaluations,
                SearchStatus::ToleranceReached,
            );
        }
        if evaluations >= settings.max_boxes || phase.should_stop() {
            return (
                top.upper,
                best.0,
                best.1,
                evaluations,
                SearchStatus::BudgetExhausted,
            );
        }
        let Some(axis) = split_coordinate(&top.b, &top.share, &initial_widths) else {
            // A point box: its bound is exact up to rounding.
            return (
                top.upper,
                best.0,
                best.1,
                evaluations,
                SearchStatus::ToleranceReached,
            );
        };
        let mid = top.b[axis].mid();
        for half in [
            Interval::new(top.b[axis].lo, mid),
            Interval::new(mid, top.b[axis].hi),
        ] {
            let mut b = top.b.clone();
            b[axis] = half;
            let c = centre(&b);
            let v = point_value(model, q, &c[..n], &c[n..]);
            if v > best.0 {
                best = (v, c);
            }
            let (upper, share) = box_upper_bound(model, q, &b, top.face);
            // A sub-box's bound never exceeds its parent's.
            let upper = upper.min(top.upper);
            evaluations += 1;
            heap.push(Node {
                upper,
                face: top.face,
                b,
                share,
            });
        }
    }
}

/// A small deterministic generator (SplitMix64) for the sampled method.
struct SplitMix(u64);

impl SplitMix {
    fn next_unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn sampled_search(
    model: &Model,
    q: Quantity,
    domain: &[[f64; 2]],
    settings: &BoundsSettings,
    phase: &Phase<'_>,
) -> (f64, Vec<f64>, usize, bool) {
    let n = model.dof();
    let dims = if q.has_direction() { 2 * n } else { n };
    let clamp = |p: &[f64]| -> Vec<f64> {
        p.iter()
            .enumerate()
            .map(|(i, &v)| {
                if i < n {
                    v.clamp(domain[i][0], domain[i][1])
                } else {
                    v
                }
            })
            .collect()
    };
    let eval = |p: &[f64]| -> f64 {
        let p = clamp(p);
        let (pq, px) = p.split_at(n);
        let x: Vec<f64> = if q.has_direction() {
            px.to_vec()
        } else {
            vec![0.0; n]
        };
        point_value(model, q, pq, &x)
    };
    let mut rng = SplitMix(0x6761_696E_7475_6E65);
    let mut top: Vec<(f64, Vec<f64>)> = Vec::new();
    let keep = 6;
    let samples = settings.samples.max(1);
    let mut out_of_time = false;
    let mut evaluations = 0;
    for s in 0..samples {
        // The first point is always evaluated; after that the deadline stops sampling.
        if s > 0 && phase.should_stop() {
            out_of_time = true;
            break;
        }
        evaluations += 1;
        let p: Vec<f64> = (0..dims)
            .map(|i| {
                if i < n {
                    // The first sample is the domain centre, then uniform points.
                    let u = if s == 0 { 0.5 } else { rng.next_unit() };
                    domain[i][0] + u * (domain[i][1] - domain[i][0])
                } else {
                    2.0 * rng.next_unit() - 1.0
                }
            })
            .collect();
        let v = eval(&p);
        if !v.is_finite() {
            continue;
        }
        top.push((v, p));
        top.sort_by(|a, b| b.0.total_cmp(&a.0));
        top.truncate(keep);
    }
    let mut best = top
        .first()
        .cloned()
        .unwrap_or((f64::NEG_INFINITY, vec![0.0; dims]));
    for (_, start) in &top {
        if phase.should_stop() {
            out_of_time = true;
            break;
        }
        let (p, v) = crate::optim::local_maximise(&eval, start, 0.05, 400);
        evaluations += 400;
        if v > best.0 {
            best = (v, p);
        }
    }
    let mut p = clamp(&best.1);
    if !q.has_direction() {
        p.extend(std::iter::repeat_n(0.0, n));
    }
    (best.0, p, evaluations, out_of_time)
}

/// One search on one model: (bound, estimate, point, evaluations, status, payload),
/// in the signed convention of [`point_value`].
type SearchRun = (f64, f64, Vec<f64>, usize, SearchStatus, Option<f64>);

fn finish(q: Quantity, n: usize, runs: Vec<SearchRun>) -> QuantityBound {
    // Worst over the payload ends (signed: larger is worse).
    let value = runs.iter().map(|r| r.0).fold(f64::NEG_INFINITY, f64::max);
    let best = runs
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .cloned()
        .unwrap_or((0.0, 0.0, vec![0.0; 2 * n], 0, SearchStatus::Sampled, None));
    let status = if runs.iter().any(|r| r.4 == SearchStatus::BudgetExhausted) {
        SearchStatus::BudgetExhausted
    } else {
        best.4
    };
    let evaluations = runs.iter().map(|r| r.3).sum();
    let sign = if q == Quantity::LambdaMin { -1.0 } else { 1.0 };
    let (value, estimate) = (sign * value, sign * best.1);
    let relative_gap = if estimate.abs() > 0.0 {
        (value - estimate).abs() / estimate.abs()
    } else {
        0.0
    };
    let (qv, xv) = best.2.split_at(n);
    let at_x = q.has_direction().then(|| {
        let norm = xv.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
        xv.iter().map(|v| v / norm).collect()
    });
    QuantityBound {
        value,
        estimate,
        relative_gap,
        at_q: qv.to_vec(),
        at_x,
        at_payload: best.5,
        evaluations,
        status,
    }
}

/// The bounds of a model, valid for every payload in `payloads` (the models given
/// are the ends of the payload range, or a single model). All models share the
/// joint structure and domain.
pub fn model_bounds(
    models: &[(Model, Option<f64>)],
    method: Method,
    settings: &BoundsSettings,
    limit: &WorkLimit,
    share: f64,
) -> Result<ModelBounds, BoundsFromModelError> {
    let start = Instant::now();
    let whole = limit.phase_share(settings.time_budget, share);
    let first = &models.first().ok_or(BoundsFromModelError::NoModel)?.0;
    let domain = joint_domain(first, settings.domain)?;
    let n = first.dof();
    let quantities_left = std::cell::Cell::new(5u32);
    let cut = std::cell::Cell::new(None);
    let run = |q: Quantity| -> QuantityBound {
        // Each quantity gets an equal share of the time that is left.
        let left = quantities_left.get().max(1);
        quantities_left.set(left - 1);
        let phase = whole.split(left);
        let runs: Vec<SearchRun> = models
            .iter()
            .map(|(m, payload)| match method {
                Method::Sound => {
                    let (b, e, p, evals, s) = sound_search(m, q, &domain, settings, &phase);
                    (b, e, p, evals, s, *payload)
                }
                Method::Sampled => {
                    let (v, p, evals, out_of_time) =
                        sampled_search(m, q, &domain, settings, &phase);
                    // Out of time: fewer points than asked (still an estimate).
                    let status = if out_of_time {
                        SearchStatus::BudgetExhausted
                    } else {
                        SearchStatus::Sampled
                    };
                    (v, v, p, evals, status, *payload)
                }
            })
            .collect();
        if cut.get().is_none() && runs.iter().any(|r| r.4 == SearchStatus::BudgetExhausted) {
            cut.set(if limit.is_cancelled() {
                Some(Cut::Cancelled)
            } else if phase.bound_by_request() && phase.should_stop() {
                Some(Cut::RequestLimit)
            } else {
                None
            });
        }
        finish(q, n, runs)
    };
    let lambda_max = run(Quantity::LambdaMax);
    let lambda_min = run(Quantity::LambdaMin);
    let k_c = run(Quantity::Kc);
    let k_g = run(Quantity::Kg);
    let k_m = run(Quantity::Km);
    Ok(ModelBounds {
        dof: n,
        method,
        lambda_max,
        lambda_min,
        k_c,
        k_g,
        k_m,
        domain,
        domain_kind: settings.domain,
        tolerance: settings.tolerance,
        elapsed: start.elapsed(),
        cut: cut.get().map(|c| {
            format!(
                "{}: the searches stopped early; every sound value is still a proved bound, only looser",
                whole.note_for(c)
            )
        }),
    })
}

/// The quantities at one state (q, unit x), for tests and soundness checks:
/// (λ_max(M), λ_min(M), ‖C(q,x)x‖/‖x‖², ‖∂g/∂q‖₂, ‖Ṁ(q,x)‖₂/‖x‖).
pub fn quantities_at(model: &Model, q: &[f64], x: &[f64]) -> [f64; 5] {
    [
        point_value(model, Quantity::LambdaMax, q, x),
        -point_value(model, Quantity::LambdaMin, q, x),
        point_value(model, Quantity::Kc, q, x),
        point_value(model, Quantity::Kg, q, x),
        point_value(model, Quantity::Km, q, x),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::presets::{Planar2r, stanford_arm_3};

    #[test]
    fn spectral_norm_of_a_nan_or_infinite_matrix_is_infinite_not_a_panic() {
        // Was: nalgebra's SVD panicked "Singular value was NaN" (a NaN rpy in a URDF).
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for n in [1, 2, 3, 4] {
                let mut a = DMatrix::from_element(n, n, 0.5);
                a[(0, n - 1)] = bad;
                assert_eq!(spectral_norm(&a), f64::INFINITY, "{bad} in {n}×{n}");
            }
        }
        let huge = DMatrix::from_element(4, 4, f64::MAX);
        assert!(
            spectral_norm(&huge) >= f64::MAX,
            "sound at the edge of the range"
        );
        assert_eq!(spectral_norm(&DMatrix::zeros(0, 0)), 0.0);
        let a = DMatrix::from_row_slice(2, 2, &[3.0, 0.0, 0.0, -4.0]);
        assert!((spectral_norm(&a) - 4.0).abs() < 1e-12);
    }

    #[test]
    fn symmetric_extremes_of_a_nan_or_infinite_matrix_enclose_everything_not_a_panic() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for n in [1, 2, 3, 5] {
                let mut a = DMatrix::identity(n, n);
                a[(n - 1, 0)] = bad;
                assert_eq!(
                    symmetric_extremes(&a),
                    (f64::NEG_INFINITY, f64::INFINITY),
                    "{bad} in {n}×{n}"
                );
            }
        }
        // a + aᵀ overflows: still an enclosure, no NaN.
        let huge = DMatrix::from_element(3, 3, f64::MAX);
        let (lo, hi) = symmetric_extremes(&huge);
        assert!(lo == f64::NEG_INFINITY && hi == f64::INFINITY);
        let a = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]);
        let (lo, hi) = symmetric_extremes(&a);
        assert!((lo - 1.0).abs() < 1e-12 && (hi - 3.0).abs() < 1e-12);
    }

    /// The invariant the search rests on: a box's upper bound is at or above the
    /// quantity at every point of the box. Small boxes make the enclosure tight, so
    /// a bound that is a few per cent too low anywhere fails here.
    #[test]
    fn box_bounds_cover_every_point_of_their_box() {
        let models = [
            Planar2r::PELICAN.model("pelican").expect("preset"),
            stanford_arm_3().expect("preset"),
        ];
        let mut rng = SplitMix(7);
        for m in &models {
            let n = m.dof();
            let domain = joint_domain(m, BoundsDomain::JointLimits).expect("domain");
            for q in [
                Quantity::LambdaMax,
                Quantity::LambdaMin,
                Quantity::Kc,
                Quantity::Kg,
                Quantity::Km,
            ] {
                for width in [1e-3, 3e-2, 0.3] {
                    for _ in 0..10 {
                        let face = (rng.next_unit() * n as f64) as usize % n;
                        let mut b: Vec<Interval> = domain
                            .iter()
                            .map(|d| {
                                let c = d[0] + rng.next_unit() * (d[1] - d[0]);
                                Interval::new(c - width, c + width)
                            })
                            .collect();
                        b.extend((0..n).map(|i| {
                            if i == face {
                                Interval::point(1.0)
                            } else {
                                let c = 2.0 * rng.next_unit() - 1.0;
                                Interval::new(c - width, c + width)
                            }
                        }));
                        let (upper, _) = box_upper_bound(m, q, &b, face);
                        for _ in 0..20 {
                            let p: Vec<f64> = b
                                .iter()
                                .map(|iv| iv.lo + rng.next_unit() * (iv.hi - iv.lo))
                                .collect();
                            let v = point_value(m, q, &p[..n], &p[n..]);
                            assert!(
                                v <= upper + 1e-12 * (1.0 + upper.abs()),
                                "{}: {q:?} {v} above its box bound {upper} (width {width})",
                                m.name
                            );
                        }
                    }
                }
            }
        }
    }
}
