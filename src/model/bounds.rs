//! The dynamic bounds of a model over its joint domain: λ_max{M}, λ_min{M}, k_c, k_g
//! and k_m, by two methods.
//!
//! Definitions (Q is the box of joint limits, a continuous joint's range is [−π, π]):
//! - λ_max{M} = sup_Q λ_max(M(q)), λ_min{M} = inf_Q λ_min(M(q));
//! - k_c = sup_{q∈Q, ‖x‖=1} ‖C(q, x)x‖ (Kasac Property 3, eq. (6));
//! - k_g = sup_Q ‖∂g/∂q‖₂ (a Lipschitz constant of g on the convex Q, Property 4);
//! - k_m = sup_{q∈Q, ‖x‖=1} ‖Ṁ(q, x)‖₂ with Ṁ(q, x) = Σᵢ xᵢ ∂M/∂qᵢ (Arimoto–Miyazaki's
//!   bound on ∂R/∂θ, see `laws::arimoto`).
//!
//! # `sound`: branch and bound over boxes with rigorous enclosures
//! The domain (q, and for k_c and k_m the direction x) is split into boxes kept in a
//! priority queue by their upper bound. Each box bound is the smaller of two
//! enclosures of one function f of the box coordinates p (a matrix or vector: M(q);
//! ∂g/∂q; C(q, x)x/‖x‖²; Ṁ(q, x)/‖x‖; or the unfoldings of step 4), built from the
//! same evaluations ([`Interval`]: outward rounding on every operation; [`Dual`]:
//! exact derivatives, nestable, also over intervals). Let B be the box, c its f64
//! centre and rₖ ≥ |pₖ − cₖ| on B (rounded up). By the inclusion property, the
//! interval evaluation at the point c encloses f(c), a dual-interval evaluation over
//! B seeded on pₖ encloses ∂f/∂pₖ(B) (its real parts are the natural extension
//! f(B)), and any f64 matrix Aₖ (taken as ∂f/∂pₖ(c) by f64 duals) may serve as the
//! linear term.
//! 1. first order, entrywise: f(B) ∩ [f(c) + Σₖ ∂f/∂pₖ(B)·[−rₖ, rₖ]] (mean-value
//!    theorem entry by entry) is an enclosure [C − R, C + R] of every entry, and by
//!    Weyl's inequality |λₖ(A) − λₖ(C)| ≤ ‖A − C‖₂ ≤ ‖R‖₂ (‖E‖₂ ≤ ‖R‖₂ for |E| ≤ R
//!    entrywise: a non-negative matrix's norm bounds every matrix it dominates), so
//!    λ_max ≤ λ_max(C) + ‖R‖₂, λ_min ≥ λ_min(C) − ‖R‖₂, ‖A‖₂ ≤ ‖C‖₂ + ‖R‖₂ on B.
//! 2. second order, by vertices: for each entry e, the mean-value theorem on the
//!    segment from c to p ∈ B (inside the convex box) gives
//!    fₑ(p) = fₑ(c) + Σₖ δₖ ∂ₖfₑ(ξₑ) = f0ₑ + Σₖ δₖAₖₑ + Eₑ with δₖ = pₖ − cₖ and
//!    |Eₑ| ≤ remₑ = |fₑ(c) − f0ₑ| + Σₖ rₖ·sup_B |∂ₖfₑ − Aₖₑ| (the sup read off the
//!    dual-interval enclosure). So f(p) = S(δ) + E with S(δ) = f0 + Σₖ δₖAₖ affine
//!    in δ ∈ ∏[−rₖ, rₖ]. Every quantity φ used (λ_max and −λ_min of the symmetric
//!    part, spectral and Euclidean norms) is convex, so φ∘S is convex in δ and its
//!    supremum over the box is attained at a vertex δ ∈ {±rₖ}: the bound is
//!    max over vertices of φ(S(δ)) + ‖rem‖ (as in step 1). At most 2⁶ vertices are
//!    enumerated (2¹⁰ for a vector); the smaller linear terms are moved into the
//!    remainder (|δₖAₖ| ≤ rₖ|Aₖ|). The remainder is the product of rₖ and the width
//!    of an enclosure of ∂f/∂pₖ over B, both O(r), so the bound converges
//!    quadratically in the box width where step 1 converges linearly; it is only
//!    computed when φ(f0) + ‖rem‖ (a lower bound of it) beats step 1.
//! 3. directions: ‖C(q, x)x‖/‖x‖² and ‖Ṁ(q, x)‖₂/‖x‖ do not change when x is scaled
//!    or negated, so the unit sphere can be replaced by the faces xₖ = 1, |xᵢ| ≤ 1 of
//!    the cube (every direction meets one of them after a sign flip); on a face
//!    ‖x‖² ≥ 1, so the normalised functions are smooth there and steps 1–2 apply
//!    to them over (q, x) (the interval reciprocal and square root round outward).
//! 4. direction-free first: k_c and k_m start over q alone. With Dᵢ = ∂M/∂qᵢ,
//!    C(q, x)x = Γ₍₁₎(x ⊗ x) with the mode-1 unfolding Γ₍₁₎[k, (i, j)] = Γₖᵢⱼ =
//!    ½(Dᵢ\[k\]\[j\] + Dⱼ\[k\]\[i\] − Dₖ\[i\]\[j\]), so ‖C(q, x)x‖ ≤ ‖Γ₍₁₎‖₂‖x‖²; and
//!    Ṁ(q, x)v = T₍₁₎(v ⊗ x) with T₍₁₎\[r, (c, i)\] = Dᵢ\[r\]\[c\], so ‖Ṁ(q, x)‖₂ ≤
//!    ‖T₍₁₎‖₂‖x‖. Steps 1–2 bound these norms over a q-box (their derivatives in q
//!    are second derivatives of M, from nested duals); the norm of an n × n² matrix
//!    is √λ_max(SSᵀ), plus 1e-12‖S‖_F² under the root for the rounding of the
//!    Gram matrix. A q-box whose bound is within a quarter of the tolerance of its
//!    centre term (splitting q cannot help more) is replaced by its n face boxes
//!    (step 3), each bounded by the smaller of its own bound and its parent's.
//! 5. the incumbent (the `estimate`) is the best of: the `sampled` method's points
//!    (quasi-random, then Nelder–Mead), the box centres, and a local ascent from the
//!    incumbent every 1024 boxes. Each is the quantity at a state (f64), so their
//!    best is a lower bound of the supremum; it only decides when to stop.
//! 6. trigonometric forms (all-revolute models, `src/model/trig.rs`): M(q) and ∂g/∂q are
//!    trigonometric polynomials of degree ≤ 2 (M) and ≤ 1 (g) in each angle, with
//!    interval coefficients that contain the exact ones (interval DFT of interval
//!    CRBA samples at enclosures of the nodes; the argument is that module's doc).
//!    For λ_max, λ_min, k_g and the direction-free k_c and k_m (step 4: Dᵢ = ∂M/∂qᵢ
//!    is the exact derivative of M's form, and Γₖᵢⱼ an exact combination of three
//!    of them, so both unfoldings are forms too, with their derivatives in q) the
//!    Taylor form of step 2 is built from them instead of from the interval CRBA: f(c) and ∂f/∂pₖ(c) are the forms evaluated at point
//!    intervals, ∂f/∂pₖ(B) and the natural f(B) the forms evaluated with the exact
//!    (outward-rounded) ranges of cos kqⱼ, sin kqⱼ over the box, contracted one axis
//!    at a time. Each is an enclosure of the same quantity that step 2 asks for, so
//!    steps 1–2 hold unchanged. The harmonics of one angle are enclosed as a whole,
//!    not through a chain of interval rotations, which is what keeps them tight on
//!    wide boxes (`cargo run --release --example model_bounds compare ur5`). A model
//!    with a prismatic joint, or more than 5⁷ samples, keeps the CRBA enclosures.
//! 7. λ_min by a diagonal congruence: for any positive diagonal D (here D⁻¹ᐟ² =
//!    diag(s), sᵢ = 1/√f0ᵢᵢ in f64) and B = D⁻¹ᐟ²MD⁻¹ᐟ², with y = D¹ᐟ²x,
//!    xᵀMx = yᵀBy and d_min‖x‖² ≤ ‖y‖² ≤ d_max‖x‖², so λ_min(B) ≥ β on the box
//!    gives λ_min(M) ≥ β·d_min when β ≥ 0 and ≥ β·d_max when β < 0. B's Taylor
//!    form is s·f0·s, s·Aₖ·s with the remainder s·rem·s (rounded up) plus 4ε of the
//!    scaled centre and linear terms for the rounding of the products; β is read
//!    off it by steps 1–2. The better of the scaled and unscaled bounds is kept.
//! 8. λ_min by interval Cholesky: if the Cholesky factorisation of an interval
//!    matrix \[A\] − tI, in interval arithmetic, meets only pivots with positive lower
//!    ends, then every symmetric A in \[A\] has A − tI ≻ 0 (each pivot of the point
//!    factorisation lies in its interval pivot, by inclusion), so λ_min > t. Applied
//!    (a) to the entrywise enclosure of step 1, and (b) to the matrices S(v) ± rem
//!    at the vertices v of the second-order form of step 2: for p in the box with
//!    remainder E_p (|E_p| ≤ rem), δ ↦ λ_min(S(δ) + E_p) is concave (S is affine),
//!    so λ_min(M(p)) ≥ min over vertices of λ_min(S(v) + E_p), and S(v) + E_p lies in
//!    [S(v) − rem, S(v) + rem] (rem widened by 1e-12 relative and of the terms for
//!    the f64 vertex sums). t is the largest value found by bisection between 0 and
//!    λ_min at the centre for which the test passes at every vertex (any passing t
//!    is a bound; none passing gives no bound from this step). The pivots are taken
//!    from the last joint to the first (a symmetric permutation keeps the
//!    eigenvalues), so the small wrist pivots see little of the over-estimation the
//!    large entries accumulate.
//! 9. λ_min from the kinetic energy, for every q at once (`src/model/kinetic.rs`): with
//!    v the stacked body velocities, q̇ᵀMq̇ = vᵀ𝕀v and q̇ = Av (+ a rounding-sized
//!    term) with a constant A, because a joint's motion subspace is fixed by its own
//!    motion; so 𝕀 − tAᵀA ⪰ 0 (checked by interval Cholesky) gives λ_min(M(q)) ≥ t on
//!    the whole configuration space. Every box of the search is capped by it, so the
//!    search only has to improve on it. It needs every body's spatial inertia ≻ 0,
//!    and is 0.3–0.8 of the true λ_min on the real arms (0.96 on the Pelican).
//! 10. k_c's and k_m's faces as matrix pencils (trigonometric forms only). With Γₖ the
//!     symmetric n × n matrix \[Γₖᵢⱼ\]ᵢⱼ, zᵀC(q, x)x = xᵀ(Σₖ zₖΓₖ(q))x, so
//!     sup_{‖x‖=1} ‖C(q, x)x‖ = sup_{‖x‖=‖z‖=1} xᵀG(q, z)x = sup_{‖z‖=1} ‖G(q, z)‖₂ with
//!     G(q, z) = Σₖ zₖΓₖ(q) (for each x the best z is C(q, x)x/‖C(q, x)x‖; ±z give
//!     λ_max and −λ_min, so one sign of each face suffices). k_c is thus the supremum
//!     of ‖H(q, z)‖₂, H = G/‖z‖, over q and the faces z_face = 1 of step 3: the exact
//!     inner maximum over x replaces x's coordinates by z's, and H is linear in z up
//!     to the normalisation. k_m is already of this form: Ṁ(q, x)/‖x‖ = Σᵢ xᵢDᵢ/‖x‖.
//!     H's Taylor form over a (q, z) box is composed from the enclosures of the
//!     unfolding's form (Pₖ, ∂Pₖ/∂qⱼ over the box and at its centre, Pₖ = Γₖ or Dₖ):
//!     H(c), H(B), ∂H/∂qⱼ = Σₖ zₖ∂Pₖ/∂qⱼ/‖z‖ and ∂H/∂zₘ = Pₘ/‖z‖ − H·zₘ/‖z‖² are
//!     interval evaluations of exact expressions. The remainder splits as
//!     [H(q, z) − H(c_q, z) − A_q·δ_q] + [H(c_q, z) − H(c) − A_z·δ_z]; the first is the
//!     mean-value term of step 2 over the whole box, the second, per entry, the
//!     smaller of its mean-value term and Σₘ rₘ|∂ₘH(\[c\]) − Aₘ| + ½ Σₘₗ rₘrₗ|∂²H/∂zₘ∂zₗ|
//!     over {c_q} × Z (Taylor's theorem with the integral remainder; the Hessian of
//!     G/‖z‖ in z is −(Pₘzₗ + Pₗzₘ)/‖z‖³ − Gδₘₗ/‖z‖³ + 3Gzₘzₗ/‖z‖⁵). The state a box
//!     centre stands for is (q, x) with x a top eigenvector of G(q, z), whose value
//!     ‖C(q, x)x‖ is at least ‖H‖₂ there, so the incumbent is still a value at a state.
//!     The parts of the unfolding's form over a q-box (most of a box's cost) are kept
//!     with the box and reused by children that split only z (the same form and the
//!     same q-box exactly; at most 64 MiB a search).
//! 11. an eigenvector bound for the symmetric shapes (λ_max, −λ_min, ‖·‖₂ of a
//!     symmetric matrix), second order in every coordinate with one eigen-decomposition
//!     (step 2 enumerates six coordinates and folds the others in at first order). Let
//!     S = σ·sym(f0) (σ = ±1), v a unit top eigenvector of S in f64, ρ = vᵀSv,
//!     w = Sv − ρv, and L = σ·sym(Σₖ δₖAₖ + E) the rest, |E| ≤ R = sym(rem). In the basis
//!     (v, v⊥), S + L has the corner ρ + vᵀLv ≤ ρ + α with α = Σₖ rₖ|vᵀAₖv| + |v|ᵀR|v|,
//!     the column Q⊥ᵀ(S + L)v of norm ≤ β = ‖w‖ + Σₖ rₖ‖(I − vvᵀ)Aₖv‖ + λ_max(R), and the
//!     block Q⊥ᵀ(S + L)Q⊥ with λ_max ≤ μ + γ, γ = Σₖ rₖ‖Aₖ‖_F + λ_max(R) ≥ ‖L‖₂, where μ
//!     bounds λ_max(Q⊥ᵀSQ⊥): S differs by ‖w‖ (in norm) from the matrix that has v as an
//!     exact eigenvector with eigenvalue ρ and the same compression, so by Weyl μ =
//!     λ̃₂ + ‖w‖ if ρ > λ̃₂ + ‖w‖, else λ̃₁ + ‖w‖ (λ̃ the computed eigenvalues, with the
//!     slack of the end of this list for their error). If the top eigenvalue λ of S + L
//!     exceeds μ + γ, the Schur complement gives λ − ρ − α ≤ β²/(λ − μ − γ); so λ is at
//!     most the larger root, (a + b)/2 + √(((a − b)/2)² + β²) with a = ρ + α,
//!     b = μ + γ, and that holds as well when λ ≤ b. Taken with the bounds of steps 1–2.
//!
//! The search pops the boxes with the largest upper bounds (a batch of 8, evaluated
//! in parallel with rayon; the order of evaluation cannot change a box's bound), so
//! the largest bound in the queue is an upper bound over the whole domain, and it
//! stops when that is within `tolerance` (relative) of the estimate: the true
//! supremum lies in [estimate, bound]. When the box or time budget runs out first,
//! the bound is still an upper bound, only looser; the result says so. Rounding:
//! intervals round outward; the eigenvalues and singular values of the f64
//! matrices come from backward-stable solvers, and a slack of 1e-10·(the Frobenius
//! norms of the centre, the enumerated linear terms and the radius) is added to
//! cover their error and that of the f64 vertex sums (≤ 20ε relative).
//!
//! M(q), C and Ṁ do not depend on the coordinates of joints on the base (the whole
//! subtree moves rigidly, which leaves kinetic energy unchanged), so those are fixed
//! at 0 for λ, k_c and k_m, and their ∂M/∂qᵢ is exactly 0. g and ∂g/∂q do not depend
//! on a revolute base joint whose axis (in the root frame) is exactly parallel to
//! gravity (turning the whole arm about the vertical changes no height; checked in
//! interval arithmetic, so a nearly parallel axis does not qualify): it is fixed at
//! 0 for k_g.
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
use std::sync::Arc;
use std::time::{Duration, Instant};

use nalgebra::DMatrix;
use rayon::prelude::*;

use super::dynamics::{
    coriolis_times_velocity, gravity_generic, mass_matrix, mass_matrix_generic, rnea_generic,
};
use super::kinetic::kinetic_lambda_min;
use super::scalar::{Dual, Interval, Real};
use super::trig::{TrigForm, TrigForms, basis, basis_f64, trig_forms};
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
    /// `sound`: most boxes evaluated per quantity and payload end; default
    /// [`DEFAULT_MAX_BOXES`]. This, not the clock, ends a default search, so the
    /// same request gives the same bounds on every machine and run (issue #28).
    pub max_boxes: usize,
    /// Wall-clock budget for the whole computation; default `None` (none: the box
    /// budget ends the search). A time budget ends it wherever the machine's speed
    /// gets it, so its result is not reproducible; the answer says so.
    pub time_budget: Option<Duration>,
    /// `sampled`: number of quasi-random points per quantity; default 4000.
    pub samples: usize,
    /// The joint box the suprema are over; default [`BoundsDomain::FullTurn`].
    pub domain: BoundsDomain,
}

/// The default box budget of a sound search, per quantity and payload end: a 2- or
/// 3-joint model meets its tolerance long before it; a 6-joint arm over a full turn
/// ends here in a few seconds on two cores (BENCHMARKS.md).
pub const DEFAULT_MAX_BOXES: usize = 1500;

impl Default for BoundsSettings {
    fn default() -> Self {
        Self {
            tolerance: 0.05,
            max_boxes: DEFAULT_MAX_BOXES,
            time_budget: None,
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
    /// Not proved: taken from a bounds record given with the model's hash, whose
    /// proof search ran out of budget before every box was within it.
    Recorded,
    /// A bounds record proved: its search stopped when every box was within the
    /// recorded value (the value reported).
    Proved,
    /// Not searched: no certificate on this domain reads it (k_c and k_g on the
    /// motion's box, whose only law is Arimoto–Miyazaki's PID: [`needed_on`]). The
    /// value is still sound, the enclosure of the whole domain (one box), and loose.
    NotNeeded,
}

impl SearchStatus {
    pub fn name(self) -> &'static str {
        match self {
            Self::ToleranceReached => "tolerance_reached",
            Self::BudgetExhausted => "budget_exhausted",
            Self::Sampled => "sampled",
            Self::Recorded => "recorded",
            Self::Proved => "proved",
            Self::NotNeeded => "not_needed",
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
    /// Wall-clock time of each quantity's search, in the order λ_max, λ_min, k_c,
    /// k_g, k_m (searches may overlap when they run in parallel).
    pub quantity_elapsed: [Duration; 5],
    /// Set when the request (its work-time limit, or a cancellation) stopped a
    /// search before its own budget did: a sentence for the report.
    pub cut: Option<String>,
    /// Set when a wall clock (the request's `bounds_options.time_limit`, its
    /// work-time limit) or a cancellation, not the box budget or the tolerance,
    /// ended a search: its bounds then depend on the machine's speed, and so does
    /// everything that rests on them. A sentence naming the quantities; the answer
    /// carries it at its top level (`clock_cut`).
    pub clock_cut: Option<String>,
    /// Whether a cancellation stopped a search (such a result is never cached).
    pub cancelled: bool,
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
    /// A box B around the motion (issue #28), carried as the limits of the model the
    /// search runs on (`ModelRobot::on_region`): the certificate of the PID with
    /// gravity compensation proves that its sublevel set keeps the state in B
    /// (`laws::arimoto::region`), and so needs the bounds on B only.
    Motion,
}

impl BoundsDomain {
    pub fn name(self) -> &'static str {
        match self {
            Self::FullTurn => "full_turn",
            Self::JointLimits => "joint_limits",
            Self::Motion => "motion",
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
    /// The contract's name ([`QUANTITY_NAMES`]).
    fn name(self) -> &'static str {
        match self {
            Self::LambdaMax => "lambda_max",
            Self::LambdaMin => "lambda_min",
            Self::Kc => "k_c",
            Self::Kg => "k_g",
            Self::Km => "k_m",
        }
    }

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

/// C(q, x)x/‖x‖²; p = (q, x). On a face box ‖x‖² ≥ 1, so the reciprocal is finite.
struct NormalisedCoriolisFn;
impl BoxFunction for NormalisedCoriolisFn {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T> {
        let n = model.dof();
        let zero = vec![T::zero(); n];
        let s = p[n..]
            .iter()
            .fold(T::zero(), |a, &x| a + x.square())
            .recip();
        rnea_generic(model, &p[..n], &p[n..], &zero, false)
            .into_iter()
            .map(|h| h * s)
            .collect()
    }
}

/// Ṁ(q, x)/‖x‖, row-major; p = (q, x).
struct NormalisedMassMatrixDerivativeFn;
impl BoxFunction for NormalisedMassMatrixDerivativeFn {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T> {
        let n = model.dof();
        let s = p[n..]
            .iter()
            .fold(T::zero(), |a, &x| a + x.square())
            .sqrt()
            .recip();
        MassMatrixDerivativeFn
            .eval(model, p)
            .into_iter()
            .map(|v| v * s)
            .collect()
    }
}

/// Dᵢ = ∂M/∂qᵢ (row-major) for every joint i, one dual CRBA pass each; 0 exactly for
/// a joint on the base, on which M does not depend (module doc).
fn mass_matrix_partials<T: Real>(model: &Model, q: &[T]) -> Vec<Vec<T>> {
    let n = model.dof();
    (0..n)
        .map(|i| {
            if model.joints[i].parent.is_none() {
                return vec![T::zero(); n * n];
            }
            let seeded: Vec<Dual<T>> = q
                .iter()
                .enumerate()
                .map(|(k, &v)| Dual::new(v, if k == i { T::one() } else { T::zero() }))
                .collect();
            mass_matrix_generic(model, &seeded)
                .into_iter()
                .map(|v| v.du)
                .collect()
        })
        .collect()
}

/// The mode-1 unfolding of the Christoffel tensor, n × n² row-major: row k, column
/// (i, j) holds Γₖᵢⱼ = ½(∂M_kj/∂qᵢ + ∂M_ki/∂qⱼ − ∂M_ij/∂qₖ); p = (q, ·).
struct ChristoffelUnfoldingFn;
impl BoxFunction for ChristoffelUnfoldingFn {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T> {
        let n = model.dof();
        let d = mass_matrix_partials(model, &p[..n]);
        let half = T::from_f64(0.5);
        let mut out = Vec::with_capacity(n * n * n);
        for k in 0..n {
            for i in 0..n {
                for j in 0..n {
                    out.push((d[i][k * n + j] + d[j][k * n + i] - d[k][i * n + j]) * half);
                }
            }
        }
        out
    }
}

/// The mode-1 unfolding of ∂M/∂q, n × n² row-major: row r, column (c, i) holds
/// ∂M_rc/∂qᵢ; p = (q, ·).
struct MassDerivativeUnfoldingFn;
impl BoxFunction for MassDerivativeUnfoldingFn {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T> {
        let n = model.dof();
        let d = mass_matrix_partials(model, &p[..n]);
        let mut out = Vec::with_capacity(n * n * n);
        for r in 0..n {
            for c in 0..n {
                for di in &d {
                    out.push(di[r * n + c]);
                }
            }
        }
        out
    }
}

/// A first-order Taylor form of `f` over a box B with centre c (module doc, step 2):
/// for every p ∈ B and output e, fₑ(p) = f0ₑ + Σₖ δₖ·Aₖₑ + Eₑ with δₖ = pₖ − cₖ ∈
/// [−rₖ, rₖ] and |Eₑ| ≤ remₑ.
struct Taylor {
    /// f(B) ∩ [f(c) + Σₖ ∂f/∂pₖ(B)·[−rₖ, rₖ]]: the first-order enclosure, entrywise.
    mean_value: Vec<Interval>,
    /// The midpoints of the enclosure of f(c).
    f0: Vec<f64>,
    /// (rₖ, Aₖ) per coordinate of positive width, Aₖ = ∂f/∂pₖ(c) in f64 (any f64
    /// matrix would do: the remainder is measured against it).
    lin: Vec<(f64, Vec<f64>)>,
    /// remₑ ≥ |f(c)ₑ − f0ₑ| + Σₖ rₖ·sup_B |∂fₑ/∂pₖ − Aₖₑ|.
    rem: Vec<f64>,
    /// Per coordinate, its part of the remainder (Σₑ rₖ·sup_B |∂fₑ/∂pₖ − Aₖₑ|): the
    /// coordinate to split when the second-order bound is the tighter one.
    share: Vec<f64>,
    /// Per coordinate, its part of the first-order width (Σₑ rₖ·sup_B |∂fₑ/∂pₖ|):
    /// the coordinate to split when the entrywise bound is the tighter one.
    width_share: Vec<f64>,
    /// Per coordinate k and output e, rₖ·sup_B |∂fₑ/∂pₖ − Aₖₑ| and rₖ·sup_B |∂fₑ/∂pₖ|
    /// (empty for a coordinate of zero width): the shares of a rescaled form.
    terms: Vec<(Vec<f64>, Vec<f64>)>,
}

impl Taylor {
    /// The form from its parts: the remainder widened for the f64 rounding of the
    /// vertex sums f0 + Σ ±rₖAₖ (a NaN or ∞ gives an infinite remainder), and the
    /// mean-value enclosure intersected with the natural one.
    #[allow(clippy::too_many_arguments)]
    fn assemble(
        f0: Vec<f64>,
        lin: Vec<(f64, Vec<f64>)>,
        mut rem: Vec<f64>,
        natural: Vec<Interval>,
        mv: Vec<Interval>,
        share: Vec<f64>,
        width_share: Vec<f64>,
        terms: Vec<(Vec<f64>, Vec<f64>)>,
    ) -> Self {
        for (e, v) in rem.iter_mut().enumerate() {
            let scale = f0[e].abs() + lin.iter().map(|(r, a)| r * a[e].abs()).sum::<f64>();
            *v = *v * (1.0 + 1e-12) + 1e-12 * scale;
            if !v.is_finite() {
                *v = f64::INFINITY;
            }
        }
        let mean_value = natural
            .into_iter()
            .zip(mv)
            .map(|(a, b)| a.intersect(b))
            .collect();
        Self {
            mean_value,
            f0,
            lin,
            rem,
            share,
            width_share,
            terms,
        }
    }
}

fn taylor<F: BoxFunction>(f: &F, model: &Model, b: &[Interval]) -> Taylor {
    let c: Vec<f64> = b.iter().map(Interval::mid).collect();
    let cpt: Vec<Interval> = c.iter().map(|&v| Interval::point(v)).collect();
    let fc = f.eval::<Interval>(model, &cpt);
    let len = fc.len();
    let f0: Vec<f64> = fc.iter().map(Interval::mid).collect();
    let mut rem: Vec<f64> = fc
        .iter()
        .zip(&f0)
        .map(|(e, &m)| e.radius_about(m))
        .collect();
    let mut mv = fc.clone();
    let mut natural: Option<Vec<Interval>> = None;
    let mut lin = Vec::new();
    let mut share = vec![0.0; b.len()];
    let mut width_share = vec![0.0; b.len()];
    let mut terms = vec![(Vec::new(), Vec::new()); b.len()];
    for k in 0..b.len() {
        if b[k].hi <= b[k].lo {
            continue;
        }
        // The mid-point may round: rₖ is rounded up so c ± rₖ covers the box.
        let r = (b[k].hi - c[k]).max(c[k] - b[k].lo).next_up();
        let seeded: Vec<Dual<Interval>> = b
            .iter()
            .enumerate()
            .map(|(i, &v)| Dual::new(v, Interval::point(if i == k { 1.0 } else { 0.0 })))
            .collect();
        let d_box = f.eval::<Dual<Interval>>(model, &seeded);
        if natural.is_none() {
            // The real parts of a dual-interval pass are the natural extension f(B).
            natural = Some(d_box.iter().map(|d| d.re).collect());
        }
        let seeded_c: Vec<Dual<f64>> = c
            .iter()
            .enumerate()
            .map(|(i, &v)| Dual::new(v, if i == k { 1.0 } else { 0.0 }))
            .collect();
        let a: Vec<f64> = f
            .eval::<Dual<f64>>(model, &seeded_c)
            .into_iter()
            .map(|d| d.du)
            .collect();
        let offset = Interval::new(-r, r);
        for e in 0..len {
            let term = r * (d_box[e].du - Interval::point(a[e])).mag();
            rem[e] += term;
            share[k] += term;
            width_share[k] += r * d_box[e].du.mag();
            terms[k].0.push(term);
            terms[k].1.push(r * d_box[e].du.mag());
            mv[e] += d_box[e].du * offset;
        }
        lin.push((r, a));
    }
    // rem is a sum of non-negative f64 products (relative rounding ≤ (d + 2)ε); the
    // factor and the absolute term cover it, and the rounding of the vertex sums
    // f0 + Σ ±rₖAₖ in `vertex_bound`. A NaN or ∞ anywhere gives an infinite remainder.
    let natural = natural.unwrap_or_else(|| fc.clone());
    Taylor::assemble(f0, lin, rem, natural, mv, share, width_share, terms)
}

/// A trigonometric form over a box, before it becomes a Taylor form: per output entry
/// enclosures of f(c) and of f(B) (the natural extension), and per joint k of
/// positive width (k, rₖ, ∂f/∂qₖ(c) in f64, an enclosure of ∂f/∂qₖ(B)).
struct TrigParts {
    /// The address of the form they were computed from (its identity for the cache).
    form: usize,
    /// The joint coordinates of the box they were computed over.
    qbox: Vec<Interval>,
    fc: Vec<Interval>,
    natural: Vec<Interval>,
    partials: Vec<Partial>,
}

/// One coordinate of a Taylor form: (its index in the box, rₖ, ∂f/∂pₖ(c) in f64,
/// an enclosure of ∂f/∂pₖ over the box).
type Partial = (usize, f64, Vec<f64>, Vec<Interval>);

/// rₖ ≥ |pₖ − cₖ| on the box: the mid-point may round, so it is rounded up.
fn half_width(b: Interval, c: f64) -> f64 {
    (b.hi - c).max(c - b.lo).next_up()
}

/// The pieces of the trigonometric form of f over the joints of `b` (step 6 of the
/// module doc): f(c), ∂f/∂qₖ(c) and ∂f/∂qₖ(B) from the coefficients, with exact
/// ranges of every harmonic over the box. Coordinates of `b` past the joints are
/// not read.
fn trig_parts(form: &TrigForm, n: usize, b: &[Interval]) -> TrigParts {
    let c: Vec<f64> = b[..n].iter().map(Interval::mid).collect();
    let at = |t: Interval, order: usize| basis(t, 2, order);
    let pt0: Vec<Vec<f64>> = (0..n).map(|j| basis_f64(c[j], 0)).collect();
    let pt1: Vec<Vec<f64>> = (0..n).map(|j| basis_f64(c[j], 1)).collect();
    let bx0: Vec<Vec<Interval>> = (0..n).map(|j| at(b[j], 0)).collect();
    let bx1: Vec<Vec<Interval>> = (0..n).map(|j| at(b[j], 1)).collect();
    // Per distinct polynomial: the value and the derivative along each of its axes,
    // at the centre and over the box (derivatives along other joints are 0).
    let at_c: Vec<(Interval, Vec<(usize, f64)>)> = form
        .polys
        .iter()
        .map(|p| p.point_all(&pt0, &pt1, &c))
        .collect();
    let over_b: Vec<(Interval, Vec<(usize, Interval)>)> = form
        .polys
        .iter()
        .map(|p| p.enclose_all(&bx0, &bx1))
        .collect();
    let spread = |f: &dyn Fn(usize) -> Interval| -> Vec<Interval> {
        form.index.iter().map(|&i| f(i)).collect()
    };
    let fc = spread(&|i| at_c[i].0);
    let natural = spread(&|i| over_b[i].0);
    let partials = (0..n)
        .filter(|&k| b[k].hi > b[k].lo)
        .map(|k| {
            let a: Vec<f64> = form
                .index
                .iter()
                .map(|&i| {
                    at_c[i]
                        .1
                        .iter()
                        .find(|(j, _)| *j == k)
                        .map_or(0.0, |(_, d)| *d)
                })
                .collect();
            let d_box = spread(&|i| {
                over_b[i]
                    .1
                    .iter()
                    .find(|(j, _)| *j == k)
                    .map_or(Interval::point(0.0), |(_, d)| *d)
            });
            (k, half_width(b[k], c[k]), a, d_box)
        })
        .collect();
    TrigParts {
        form: std::ptr::from_ref(form) as usize,
        qbox: b[..n].to_vec(),
        fc,
        natural,
        partials,
    }
}

/// The Taylor form of step 2 from enclosures of f(c) and f(B) and the partials of
/// every coordinate of positive width, over a box of `dims` coordinates.
fn taylor_from_partials(
    fc: Vec<Interval>,
    natural: Vec<Interval>,
    partials: Vec<Partial>,
    dims: usize,
) -> Taylor {
    taylor_with_remainders(fc, natural, partials, dims, &[])
}

/// As [`taylor_from_partials`], except that for the coordinates listed in
/// `remainders` their part of the remainder (per output entry) is the one given,
/// not rₖ·sup_B |∂f/∂pₖ − Aₖ| (the partial still gives the linear term and the
/// first-order enclosure).
fn taylor_with_remainders(
    fc: Vec<Interval>,
    natural: Vec<Interval>,
    partials: Vec<Partial>,
    dims: usize,
    remainders: &[(usize, Vec<f64>)],
) -> Taylor {
    let len = fc.len();
    let f0: Vec<f64> = fc.iter().map(Interval::mid).collect();
    let mut rem: Vec<f64> = fc
        .iter()
        .zip(&f0)
        .map(|(e, &m)| e.radius_about(m))
        .collect();
    let mut mv = fc;
    let mut lin = Vec::new();
    let mut share = vec![0.0; dims];
    let mut width_share = vec![0.0; dims];
    let mut terms = vec![(Vec::new(), Vec::new()); dims];
    for (k, r, a, d_box) in partials {
        let offset = Interval::new(-r, r);
        let given = remainders.iter().find(|(j, _)| *j == k).map(|(_, t)| t);
        for e in 0..len {
            let term = match given {
                Some(t) => t[e],
                None => r * (d_box[e] - Interval::point(a[e])).mag(),
            };
            rem[e] += term;
            share[k] += term;
            width_share[k] += r * d_box[e].mag();
            terms[k].0.push(term);
            terms[k].1.push(r * d_box[e].mag());
            mv[e] += d_box[e] * offset;
        }
        lin.push((r, a));
    }
    Taylor::assemble(f0, lin, rem, natural, mv, share, width_share, terms)
}

/// The Taylor form of step 2 from the exact trigonometric form of f (step 6 of the
/// module doc); the coordinates of `b` past the joints (directions) must be points.
fn trig_taylor(form: &TrigForm, n: usize, b: &[Interval]) -> Taylor {
    let parts = trig_parts(form, n, b);
    taylor_from_partials(parts.fc, parts.natural, parts.partials, b.len())
}

/// Which n × n blocks of an n × n² unfolding F make the pencil P(q, z) = Σₖ zₖPₖ(q)
/// of step 10 of the module doc.
#[derive(Clone, Copy)]
enum Pencil {
    /// Pₖ\[a\]\[b\] = F\[k, (a, b)\]: the Christoffel unfolding gives Pₖ = Γₖ.
    Rows,
    /// Pₖ\[a\]\[b\] = F\[a, (b, k)\]: the ∂M/∂q unfolding gives Pₖ = ∂M/∂qₖ.
    Strided,
}

impl Pencil {
    fn index(self, n: usize, k: usize, a: usize, b: usize) -> usize {
        match self {
            Self::Rows => k * n * n + a * n + b,
            Self::Strided => a * n * n + b * n + k,
        }
    }
}

/// The Taylor form over a (q, z) box, z on a face of the cube (‖z‖ ≥ 1), of the
/// n × n matrix H(q, z) = Σₖ zₖPₖ(q)/‖z‖ (step 10), composed from the trigonometric
/// form of the unfolding: every enclosure is the interval evaluation of the exact
/// expression (H, ∂H/∂qⱼ = Σₖ zₖ∂Pₖ/∂qⱼ/‖z‖, ∂H/∂zₘ = Pₘ/‖z‖ − H·zₘ/‖z‖²) from
/// enclosures of Pₖ, ∂Pₖ/∂qⱼ over the box and at its centre.
fn pencil_taylor(parts: &TrigParts, pencil: Pencil, n: usize, b: &[Interval]) -> Taylor {
    let z = &b[n..];
    let zc: Vec<f64> = z.iter().map(Interval::mid).collect();
    let zc_point: Vec<Interval> = zc.iter().map(|&v| Interval::point(v)).collect();
    let norm = |v: &[Interval]| {
        v.iter()
            .fold(Interval::point(0.0), |a, &x| a + x.square())
            .sqrt()
    };
    let inv_c = norm(&zc_point).recip();
    let inv_b = norm(z).recip();
    let zc_norm2: f64 = zc.iter().map(|v| v * v).sum();
    let s0 = 1.0 / zc_norm2.sqrt();
    let len = n * n;
    let contract = |w: &[Interval], f: &[Interval], e: usize| -> Interval {
        let (a, c) = (e / n, e % n);
        (0..n).fold(Interval::point(0.0), |acc, k| {
            acc + w[k] * f[pencil.index(n, k, a, c)]
        })
    };
    let contract_f64 = |w: &[f64], f: &[f64], e: usize| -> f64 {
        let (a, c) = (e / n, e % n);
        (0..n).map(|k| w[k] * f[pencil.index(n, k, a, c)]).sum()
    };
    let fc: Vec<Interval> = (0..len)
        .map(|e| contract(&zc_point, &parts.fc, e) * inv_c)
        .collect();
    let g_box: Vec<Interval> = (0..len).map(|e| contract(z, &parts.natural, e)).collect();
    let natural: Vec<Interval> = g_box.iter().map(|&g| g * inv_b).collect();
    let mut partials: Vec<Partial> = parts
        .partials
        .iter()
        .map(|(k, r, a, d_box)| {
            let a_h: Vec<f64> = (0..len).map(|e| s0 * contract_f64(&zc, a, e)).collect();
            let d_h: Vec<Interval> = (0..len).map(|e| contract(z, d_box, e) * inv_b).collect();
            (*k, *r, a_h, d_h)
        })
        .collect();
    let f0: Vec<f64> = parts.fc.iter().map(Interval::mid).collect();
    let g0: Vec<f64> = (0..len).map(|e| contract_f64(&zc, &f0, e)).collect();
    let inv_b2 = inv_b.square();
    for m in 0..n {
        if z[m].hi <= z[m].lo {
            continue;
        }
        let a_h: Vec<f64> = (0..len)
            .map(|e| {
                let (a, c) = (e / n, e % n);
                (f0[pencil.index(n, m, a, c)] - g0[e] * zc[m] / zc_norm2) * s0
            })
            .collect();
        let d_h: Vec<Interval> = (0..len)
            .map(|e| {
                let (a, c) = (e / n, e % n);
                (parts.natural[pencil.index(n, m, a, c)] - g_box[e] * z[m] * inv_b2) * inv_b
            })
            .collect();
        partials.push((n + m, half_width(z[m], zc[m]), a_h, d_h));
    }
    // The remainder along z, at q = c_q (step 10): with ∇_z H(c) enclosed and the
    // Hessian H_zz enclosed over {c_q} × Z, H(c_q, z) − H(c) − A_z·δ_z is at most
    // Σₘ rₘ|∇ₘH([c]) − Aₘ| + ½ Σₘₗ rₘrₗ|∂²H/∂zₘ∂zₗ(c_q, Z)| (Taylor's theorem with
    // the integral remainder, entry by entry); the q part of the remainder is the
    // mean-value term over the whole box, which covers the change with z as well.
    let zw: Vec<(usize, f64)> = (0..n)
        .filter(|&m| z[m].hi > z[m].lo)
        .map(|m| (m, half_width(z[m], zc[m])))
        .collect();
    let g_cz: Vec<Interval> = (0..len).map(|e| contract(z, &parts.fc, e)).collect();
    let g_cc: Vec<Interval> = (0..len)
        .map(|e| contract(&zc_point, &parts.fc, e))
        .collect();
    let inv3 = inv_b * inv_b2;
    let inv5 = inv3 * inv_b2;
    let inv_c2 = inv_c.square();
    let mut remainders: Vec<(usize, Vec<f64>)> = Vec::with_capacity(zw.len());
    for &(m, rm) in &zw {
        let a_m = &partials[partials.len() - zw.len() + remainders.len()].2;
        let terms: Vec<f64> = (0..len)
            .map(|e| {
                let (a, c) = (e / n, e % n);
                let pm = parts.fc[pencil.index(n, m, a, c)];
                // ∇ₘH at the centre, enclosed, against the f64 linear term.
                let grad_c = (pm - g_cc[e] * zc_point[m] * inv_c2) * inv_c;
                let mut t = rm * (grad_c - Interval::point(a_m[e])).mag();
                for &(l, rl) in &zw {
                    let pl = parts.fc[pencil.index(n, l, a, c)];
                    let mut h = (pm * z[l] + pl * z[m]) * (-inv3)
                        + g_cz[e] * z[m] * z[l] * inv5 * Interval::point(3.0);
                    if l == m {
                        h -= g_cz[e] * inv3;
                    }
                    t += 0.5 * rm * rl * h.mag();
                }
                t
            })
            .collect();
        remainders.push((n + m, terms));
    }
    // Per entry, the smaller of this and the mean-value remainder along z (both
    // bound the same term; wide boxes favour the mean-value one).
    let first_z = partials.len() - zw.len();
    for e in 0..len {
        let mean_value: Vec<f64> = partials[first_z..]
            .iter()
            .map(|(_, r, a, d)| r * (d[e] - Interval::point(a[e])).mag())
            .collect();
        let taylor: f64 = remainders.iter().map(|(_, t)| t[e]).sum();
        if mean_value.iter().sum::<f64>() < taylor {
            for ((_, t), mv) in remainders.iter_mut().zip(&mean_value) {
                t[e] = *mv;
            }
        }
    }
    taylor_with_remainders(fc, natural, partials, b.len(), &remainders)
}

/// How a quantity is read off a matrix or vector of enclosures.
#[derive(Clone, Copy)]
enum Shape {
    /// λ_max of the symmetric part of an n × n matrix.
    LambdaMax,
    /// −λ_min of the symmetric part.
    NegLambdaMin,
    /// The spectral norm of a symmetric n × n matrix (max |λ|).
    SymmetricNorm,
    /// The spectral norm of an n × n matrix.
    Norm,
    /// The Euclidean norm of a vector.
    VectorNorm,
    /// The spectral norm of an n × n² matrix (through its n × n Gram matrix).
    WideNorm,
}

impl Shape {
    /// The quantity of the matrix (or vector) `s`; convex in `s` for every shape.
    fn of(self, n: usize, s: &[f64]) -> f64 {
        let v = match self {
            Self::LambdaMax => symmetric_extremes(&DMatrix::from_row_slice(n, n, s)).1,
            Self::NegLambdaMin => -symmetric_extremes(&DMatrix::from_row_slice(n, n, s)).0,
            Self::SymmetricNorm => {
                let (lo, hi) = symmetric_extremes(&DMatrix::from_row_slice(n, n, s));
                lo.abs().max(hi.abs())
            }
            Self::Norm => spectral_norm(&DMatrix::from_row_slice(n, n, s)),
            Self::VectorNorm => s.iter().map(|v| v * v).sum::<f64>().sqrt(),
            Self::WideNorm => wide_norm(n, s),
        };
        if v.is_nan() { f64::INFINITY } else { v }
    }
    /// An upper bound of the quantity's change from adding any E with |E| ≤ `r`
    /// entrywise: ‖E‖₂ ≤ ‖ |E| ‖₂ ≤ ‖r‖₂ (a non-negative matrix's norm grows with its
    /// entries), and for the symmetric shapes ‖sym E‖₂ ≤ λ_max(sym r) (Perron).
    fn of_radius(self, n: usize, r: &[f64]) -> f64 {
        let v = match self {
            Self::LambdaMax | Self::NegLambdaMin | Self::SymmetricNorm => {
                symmetric_extremes(&DMatrix::from_row_slice(n, n, r))
                    .1
                    .max(0.0)
            }
            Self::Norm => spectral_norm(&DMatrix::from_row_slice(n, n, r)),
            Self::VectorNorm => r.iter().map(|v| v * v).sum::<f64>().sqrt(),
            Self::WideNorm => wide_norm(n, r),
        };
        if v.is_nan() { f64::INFINITY } else { v }
    }
    /// How many linear terms `vertex_bound` enumerates (2^this vertices).
    fn enumerated_terms(self) -> usize {
        match self {
            Self::VectorNorm => 10,
            _ => 6,
        }
    }
}

/// ‖S‖₂ of an n × m matrix (row-major, m = len/n) as √λ_max(SSᵀ). The Gram matrix and
/// its eigenvalue are computed in f64; the added 1e-12·‖S‖_F² covers their rounding
/// (relative error of SSᵀ ≤ mε, backward-stable eigen-solver), so the result is an
/// upper bound.
fn wide_norm(n: usize, s: &[f64]) -> f64 {
    if n == 0 || s.is_empty() {
        return 0.0;
    }
    let m = s.len() / n;
    let a = DMatrix::from_row_slice(n, m, s);
    let gram = &a * a.transpose();
    let top = symmetric_extremes(&gram).1;
    let frob2: f64 = s.iter().map(|v| v * v).sum();
    let v = (top.max(0.0) + 1e-12 * frob2).sqrt();
    if v.is_nan() { f64::INFINITY } else { v }
}

/// The second-order bound of the module doc (step 2): the quantity φ is convex in the
/// matrix, so sup over δ ∈ ∏[−rₖ, rₖ] of φ(f0 + Σ δₖAₖ) is attained at a vertex; the
/// largest `Shape::enumerated_terms` linear terms are enumerated, the others folded
/// into the remainder (|δₖAₖ| ≤ rₖ|Aₖ|), and the remainder adds its norm.
fn vertex_bound(t: &Taylor, n: usize, shape: Shape) -> f64 {
    let len = t.f0.len();
    let size = |k: usize| t.lin[k].0 * t.lin[k].1.iter().map(|a| a.abs()).sum::<f64>();
    let mut order: Vec<usize> = (0..t.lin.len()).collect();
    order.sort_by(|&a, &b| size(b).total_cmp(&size(a)));
    let (keep, fold) = order.split_at(order.len().min(shape.enumerated_terms()));
    let mut rem = t.rem.clone();
    for &k in fold {
        let (r, a) = &t.lin[k];
        for (re, ae) in rem.iter_mut().zip(a) {
            *re += r * ae.abs();
        }
    }
    if !fold.is_empty() {
        // Sums of non-negative products: relative rounding below 1e-12.
        rem.iter_mut().for_each(|v| *v *= 1.0 + 1e-12);
    }
    let mut best = f64::NEG_INFINITY;
    let mut s = vec![0.0; len];
    for mask in 0u32..(1u32 << keep.len()) {
        s.copy_from_slice(&t.f0);
        for (bit, &k) in keep.iter().enumerate() {
            let (r, a) = &t.lin[k];
            let d = if (mask >> bit) & 1 == 1 { *r } else { -*r };
            for (se, ae) in s.iter_mut().zip(a) {
                *se += d * ae;
            }
        }
        best = best.max(shape.of(n, &s));
    }
    let frob = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let scale = frob(&t.f0)
        + keep
            .iter()
            .map(|&k| t.lin[k].0 * frob(&t.lin[k].1))
            .sum::<f64>()
        + frob(&rem);
    let v = best + shape.of_radius(n, &rem) + 1e-10 * scale;
    if v.is_nan() { f64::INFINITY } else { v }
}

/// The eigenvector bound of step 11 of the module doc: an upper bound of
/// λ_max(σ·sym(f0 + Σₖ δₖAₖ + E)) over the box (σ = ±1), second order in the box
/// width on every coordinate at the cost of one eigen-decomposition (the vertex bound
/// of step 2 enumerates only six coordinates and folds the others in at first order).
fn eigenvector_bound(t: &Taylor, n: usize, sign: f64) -> f64 {
    let sym = |v: &[f64], factor: f64| -> DMatrix<f64> {
        let a = DMatrix::from_row_slice(n, n, v);
        (&a + a.transpose()) * (0.5 * factor)
    };
    let s = sym(&t.f0, sign);
    let r = sym(&t.rem, 1.0);
    if n == 0 || !s.iter().chain(r.iter()).all(|x| x.is_finite()) {
        return f64::INFINITY;
    }
    let eig = s.clone().symmetric_eigen();
    let values = &eig.eigenvalues;
    if values.iter().any(|x| !x.is_finite()) {
        return f64::INFINITY;
    }
    let Some(top) = (0..n).max_by(|&i, &j| values[i].total_cmp(&values[j])) else {
        return f64::INFINITY;
    };
    let l1 = values[top];
    let l2 = (0..n)
        .filter(|&i| i != top)
        .map(|i| values[i])
        .fold(f64::NEG_INFINITY, f64::max);
    let v = eig.eigenvectors.column(top).normalize();
    let sv = &s * &v;
    let rho = v.dot(&sv);
    let w = (&sv - &v * rho).norm();
    // ‖E‖₂ ≤ λ_max(R) for |E| ≤ R (Perron); vᵀEv ≤ |v|ᵀR|v|.
    let rem_norm = symmetric_extremes(&r).1.max(0.0);
    let abs_v = v.abs();
    let mut alpha = abs_v.dot(&(&r * &abs_v));
    let mut beta = rem_norm + w;
    let mut gamma = rem_norm;
    let mut scale = s.norm() + r.norm();
    for (rk, a) in &t.lin {
        let ak = sym(a, sign);
        let akv = &ak * &v;
        let c = v.dot(&akv);
        alpha += rk * c.abs();
        beta += rk * (&akv - &v * c).norm();
        let frob = ak.norm();
        gamma += rk * frob;
        scale += rk * frob;
    }
    let slack = 1e-10 * scale;
    if !(alpha.is_finite() && beta.is_finite() && gamma.is_finite() && slack.is_finite()) {
        return f64::INFINITY;
    }
    // An upper bound of λ_max of the compression of f0 to v⊥.
    let second = if n == 1 {
        f64::NEG_INFINITY
    } else if rho > l2 + w + slack {
        l2 + w + slack
    } else {
        l1 + w + slack
    };
    let upper_top = rho + alpha + slack;
    if n == 1 {
        return upper_top + 1e-12 * upper_top.abs() + slack;
    }
    let lower_block = second + gamma;
    let c = 0.5 * (upper_top + lower_block);
    let d = 0.5 * (upper_top - lower_block);
    let v = c + (d * d + beta * beta).sqrt();
    let v = v + 1e-12 * (c.abs() + d.abs() + beta) + slack;
    if v.is_nan() { f64::INFINITY } else { v }
}

/// The first-order bound from the entrywise enclosure [C − R, C + R] (module doc,
/// step 1): φ(C) + φ-norm of R, by Weyl's inequality.
fn entrywise_bound(t: &Taylor, n: usize, shape: Shape) -> f64 {
    let c: Vec<f64> = t.mean_value.iter().map(Interval::mid).collect();
    let r: Vec<f64> = t
        .mean_value
        .iter()
        .zip(&c)
        .map(|(e, &m)| e.radius_about(m))
        .collect();
    let frob = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let v = shape.of(n, &c) + shape.of_radius(n, &r) + 1e-10 * (frob(&c) + frob(&r));
    if v.is_nan() { f64::INFINITY } else { v }
}

/// What a search box stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// A box of q (and nothing else) for a quantity without direction.
    Plain,
    /// k_c or k_m over a q-box for every direction at once (the unfoldings).
    DirectionFree,
    /// k_c or k_m over a (q, x) box on the face x_face = 1 of the cube.
    Face(usize),
}

/// One box's evaluation: the upper bound, the split shares, and for a
/// direction-free box the value of its bound's centre term (how far splitting q
/// alone can bring it down).
struct BoxBound {
    upper: f64,
    share: Vec<f64>,
    centre_term: f64,
}

/// An upper bound of the (signed) quantity over the box `b` = (q, x).
fn box_bound(
    model: &Model,
    q: Quantity,
    b: &[Interval],
    mode: Mode,
    trig: Option<&TrigForms>,
) -> BoxBound {
    box_bound_with(model, q, b, mode, trig, None).0
}

/// [`box_bound`], reusing `cached` (the trigonometric parts of k_c's or k_m's
/// unfolding over the same q-box, e.g. the parent's when only a direction was
/// split) and returning the parts it used: a box of k_c or k_m with trigonometric
/// forms spends most of its time on them.
fn box_bound_with(
    model: &Model,
    q: Quantity,
    b: &[Interval],
    mode: Mode,
    trig: Option<&TrigForms>,
    cached: Option<&Arc<TrigParts>>,
) -> (BoxBound, Option<Arc<TrigParts>>) {
    let n = model.dof();
    let parts_of = |form: &TrigForm| -> Arc<TrigParts> {
        match cached {
            Some(p) if p.form == std::ptr::from_ref(form) as usize && p.qbox[..] == b[..n] => {
                Arc::clone(p)
            }
            _ => Arc::new(trig_parts(form, n, b)),
        }
    };
    let mut used = None;
    let mut pencil = |form: &TrigForm, kind: Pencil| -> Taylor {
        let parts = parts_of(form);
        let t = pencil_taylor(&parts, kind, n, b);
        used = Some(parts);
        t
    };
    let (t, shape) = match (q, mode, trig) {
        (Quantity::LambdaMax, _, Some(f)) => (trig_taylor(&f.mass, n, b), Shape::LambdaMax),
        (Quantity::LambdaMin, _, Some(f)) => (trig_taylor(&f.mass, n, b), Shape::NegLambdaMin),
        (Quantity::Kg, _, Some(f)) => (trig_taylor(&f.gravity_jacobian, n, b), Shape::Norm),
        (Quantity::LambdaMax, _, None) => (taylor(&MassMatrixFn, model, b), Shape::LambdaMax),
        (Quantity::LambdaMin, _, None) => (taylor(&MassMatrixFn, model, b), Shape::NegLambdaMin),
        (Quantity::Kg, _, None) => (taylor(&GravityJacobianFn, model, b), Shape::Norm),
        (Quantity::Kc, Mode::Face(_), Some(f)) => {
            (pencil(&f.christoffel, Pencil::Rows), Shape::SymmetricNorm)
        }
        (Quantity::Km, Mode::Face(_), Some(f)) => (
            pencil(&f.mass_derivative, Pencil::Strided),
            Shape::SymmetricNorm,
        ),
        (Quantity::Kc, Mode::Face(_), _) => {
            (taylor(&NormalisedCoriolisFn, model, b), Shape::VectorNorm)
        }
        (Quantity::Km, Mode::Face(_), _) => (
            taylor(&NormalisedMassMatrixDerivativeFn, model, b),
            Shape::SymmetricNorm,
        ),
        (Quantity::Kc | Quantity::Km, _, Some(f)) => {
            let form = if q == Quantity::Kc {
                &f.christoffel
            } else {
                &f.mass_derivative
            };
            let parts = parts_of(form);
            let t = taylor_from_partials(
                parts.fc.clone(),
                parts.natural.clone(),
                parts.partials.clone(),
                b.len(),
            );
            used = Some(parts);
            (t, Shape::WideNorm)
        }
        (Quantity::Kc, _, None) => (taylor(&ChristoffelUnfoldingFn, model, b), Shape::WideNorm),
        (Quantity::Km, _, None) => (
            taylor(&MassDerivativeUnfoldingFn, model, b),
            Shape::WideNorm,
        ),
    };
    let centre_term = shape.of(n, &t.f0);
    let (mut upper, mut share) = bound_of(&t, n, shape);
    let scaled_form = match q {
        Quantity::LambdaMin => congruence(&t, n),
        _ => None,
    };
    if let Some((scaled, d_min, d_max)) = &scaled_form {
        let (d_min, d_max) = (*d_min, *d_max);
        // Step 7: β ≤ λ_min(D^{-1/2} M D^{-1/2}) on the box gives λ_min(M) ≥ β·d_min
        // (β ≥ 0) or β·d_max (β < 0).
        let (neg_beta, scaled_share) = bound_of(scaled, n, Shape::NegLambdaMin);
        let beta = -neg_beta;
        let lower = if beta >= 0.0 {
            beta * d_min
        } else {
            beta * d_max
        };
        if -lower < upper {
            upper = -lower;
            share = scaled_share;
        }
    }
    if q == Quantity::LambdaMin {
        // Step 8: interval Cholesky, entrywise and at the vertices; it is invariant
        // under a diagonal scaling, so the coordinate to split is the one with the
        // largest relative (congruence-scaled) width.
        let lower = cholesky_lambda_min(&t, n);
        if -lower < upper {
            upper = -lower;
            if let Some((scaled, _, _)) = &scaled_form {
                share = scaled.width_share.clone();
            }
        }
    }
    (
        BoxBound {
            upper,
            centre_term,
            share,
        },
        used,
    )
}

/// Whether every symmetric matrix A with Aᵢⱼ ∈ `a`ᵢⱼ (lower triangle read) has
/// A − tI ≻ 0: the interval Cholesky factorisation of [a] − tI has positive pivots
/// (step 8).
pub(super) fn interval_cholesky_positive(a: &[Interval], n: usize, t: f64) -> bool {
    // Pivot on the last joint first: the small wrist pivots then carry little of
    // the over-estimation that the large entries accumulate (a symmetric
    // permutation PAPᵀ has the eigenvalues of A).
    let a: Vec<Interval> = (0..n * n)
        .map(|e| a[(n - 1 - e / n) * n + (n - 1 - e % n)])
        .collect();
    let mut l = vec![Interval::point(0.0); n * n];
    for j in 0..n {
        let mut d = a[j * n + j] - Interval::point(t);
        for k in 0..j {
            d -= l[j * n + k].square();
        }
        if d.lo.is_nan() || d.lo <= 0.0 {
            return false;
        }
        let root = Real::sqrt(d);
        let inv = Real::recip(root);
        l[j * n + j] = root;
        for i in j + 1..n {
            let mut v = a[i * n + j];
            for k in 0..j {
                v -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + j] = v * inv;
        }
    }
    true
}

/// A lower bound of λ_min(M) over the box from interval Cholesky (step 8): the
/// largest t found by bisection between the Weyl bound and λ_min at the centre for
/// which (a) the entrywise enclosure, or (b) every vertex matrix S(v) ± rem of the
/// second-order form, passes [`interval_cholesky_positive`].
fn cholesky_lambda_min(t: &Taylor, n: usize) -> f64 {
    let hi0 = symmetric_extremes(&DMatrix::from_row_slice(n, n, &t.f0)).0;
    if !hi0.is_finite() || hi0 <= 0.0 {
        return f64::NEG_INFINITY;
    }
    let bisect = |pass: &dyn Fn(f64) -> bool| -> f64 {
        if !pass(0.0) {
            return f64::NEG_INFINITY;
        }
        let (mut lo, mut hi) = (0.0, hi0);
        for _ in 0..12 {
            let mid = 0.5 * (lo + hi);
            if pass(mid) { lo = mid } else { hi = mid }
        }
        lo
    };
    let entrywise = bisect(&|x| interval_cholesky_positive(&t.mean_value, n, x));
    // (b): the largest linear terms at their vertices, the others and the remainder
    // as intervals (as in `vertex_bound`).
    let size = |k: usize| t.lin[k].0 * t.lin[k].1.iter().map(|a| a.abs()).sum::<f64>();
    let mut order: Vec<usize> = (0..t.lin.len()).collect();
    order.sort_by(|&a, &b| size(b).total_cmp(&size(a)));
    let (keep, fold) = order.split_at(order.len().min(6));
    let mut rem = t.rem.clone();
    for &k in fold {
        let (r, a) = &t.lin[k];
        for (re, ae) in rem.iter_mut().zip(a) {
            *re += r * ae.abs();
        }
    }
    // Sums of non-negative products, and the f64 vertex sums below (≤ 8 terms):
    // 1e-12 relative and of the terms covers their rounding.
    let len = t.f0.len();
    let vertices: Vec<Vec<Interval>> = (0u32..(1u32 << keep.len()))
        .map(|mask| {
            let mut s = t.f0.clone();
            let mut mag: Vec<f64> = t.f0.iter().map(|v| v.abs()).collect();
            for (bit, &k) in keep.iter().enumerate() {
                let (r, a) = &t.lin[k];
                let d = if (mask >> bit) & 1 == 1 { *r } else { -*r };
                for e in 0..len {
                    s[e] += d * a[e];
                    mag[e] += r * a[e].abs();
                }
            }
            (0..len)
                .map(|e| {
                    let w = rem[e] * (1.0 + 1e-12) + 1e-12 * mag[e];
                    Interval::new((s[e] - w).next_down(), (s[e] + w).next_up())
                })
                .collect()
        })
        .collect();
    let at_vertices = if rem.iter().all(|v| v.is_finite()) {
        bisect(&|x| vertices.iter().all(|v| interval_cholesky_positive(v, n, x)))
    } else {
        f64::NEG_INFINITY
    };
    entrywise.max(at_vertices)
}

/// The better of steps 1 and 2 for one Taylor form, and the split shares that go
/// with it.
fn bound_of(t: &Taylor, n: usize, shape: Shape) -> (f64, Vec<f64>) {
    let first = entrywise_bound(t, n, shape);
    let centre_term = shape.of(n, &t.f0);
    // The vertex bound is at least φ(f0) + ‖rem‖ (its centre term and remainder):
    // when that already exceeds the entrywise bound (wide boxes), skip its 2^k
    // eigen-problems.
    let second = if centre_term + shape.of_radius(n, &t.rem) < first {
        vertex_bound(t, n, shape)
    } else {
        f64::INFINITY
    };
    let third = match shape {
        Shape::LambdaMax => eigenvector_bound(t, n, 1.0),
        Shape::NegLambdaMin => eigenvector_bound(t, n, -1.0),
        Shape::SymmetricNorm => eigenvector_bound(t, n, 1.0).max(eigenvector_bound(t, n, -1.0)),
        _ => f64::INFINITY,
    };
    let second = second.min(third);
    if second < first {
        (second, t.share.clone())
    } else {
        (first, t.width_share.clone())
    }
}

/// The Taylor form of M′ = D^{-1/2} M D^{-1/2} (step 7) with D^{-1/2} = diag(s),
/// sᵢ = 1/√f0ᵢᵢ in f64 (any positive s defines a D), and the ends (d_min, d_max)
/// of D's diagonal 1/sᵢ² rounded outward; `None` when a diagonal entry of the
/// centre is not positive.
fn congruence(t: &Taylor, n: usize) -> Option<(Taylor, f64, f64)> {
    let s: Vec<f64> = (0..n)
        .map(|i| {
            let d = t.f0[i * n + i];
            (d > 0.0 && d.is_finite()).then(|| 1.0 / d.sqrt())
        })
        .collect::<Option<_>>()?;
    let w = |e: usize| s[e / n] * s[e % n];
    let len = t.f0.len();
    let f0: Vec<f64> = (0..len).map(|e| t.f0[e] * w(e)).collect();
    let lin: Vec<(f64, Vec<f64>)> = t
        .lin
        .iter()
        .map(|(r, a)| (*r, a.iter().enumerate().map(|(e, v)| v * w(e)).collect()))
        .collect();
    // The products sᵢ·x·sⱼ round (≤ 2ε relative each): 4ε of the centre and the
    // linear terms join the remainder, and the scaled remainder is rounded up.
    let rem: Vec<f64> = (0..len)
        .map(|e| {
            let lin_mag: f64 = lin.iter().map(|(r, a)| r * a[e].abs()).sum();
            let v = t.rem[e] * w(e) * (1.0 + 8.0 * f64::EPSILON)
                + 4.0 * f64::EPSILON * (f0[e].abs() + lin_mag) * (1.0 + 1e-12);
            if v.is_finite() { v } else { f64::INFINITY }
        })
        .collect();
    let mean_value: Vec<Interval> = t
        .mean_value
        .iter()
        .enumerate()
        .map(|(e, iv)| {
            let (a, b) = (iv.lo * w(e), iv.hi * w(e));
            let slack = 4.0 * f64::EPSILON * (a.abs().max(b.abs()));
            Interval::new((a - slack).next_down(), (b + slack).next_up())
        })
        .collect();
    let scaled_sum = |v: &[f64]| v.iter().enumerate().map(|(e, x)| x * w(e)).sum::<f64>();
    let share = t.terms.iter().map(|(a, _)| scaled_sum(a)).collect();
    let width_share = t.terms.iter().map(|(_, b)| scaled_sum(b)).collect();
    let d = |i: usize| 1.0 / (s[i] * s[i]);
    let d_min = (0..n).map(d).fold(f64::INFINITY, f64::min) * (1.0 - 8.0 * f64::EPSILON);
    let d_max = (0..n).map(d).fold(0.0, f64::max) * (1.0 + 8.0 * f64::EPSILON);
    Some((
        Taylor {
            mean_value,
            f0,
            lin,
            rem,
            share,
            width_share,
            terms: Vec::new(),
        },
        d_min,
        d_max,
    ))
}

struct Node {
    upper: f64,
    mode: Mode,
    b: Vec<Interval>,
    share: Vec<f64>,
    centre_term: f64,
    /// The trigonometric parts of k_c's or k_m's unfolding over the q-box, kept for
    /// the children that only split a direction (within [`PARTS_MEMORY`]).
    parts: Option<Arc<TrigParts>>,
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

/// The coordinate to split: the largest share of the remainder, or the relatively
/// widest when no share is positive.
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

/// Whether the gravity potential, hence g and ∂g/∂q, does not depend on joint `j`:
/// a revolute joint on the base whose axis, in the root frame, is parallel to
/// gravity (turning the whole arm about the vertical leaves every height unchanged).
/// Decided in interval arithmetic, so only an exactly parallel axis qualifies.
fn gravity_ignores(model: &Model, j: &super::Joint) -> bool {
    if j.parent.is_some() || j.kind != JointKind::Revolute {
        return false;
    }
    let r = &j.origin.rotation;
    let world: Vec<Interval> = (0..3)
        .map(|i| {
            (0..3).fold(Interval::point(0.0), |acc, k| {
                acc + Interval::point(r[(i, k)]) * Interval::point(j.axis[k])
            })
        })
        .collect();
    let g: Vec<Interval> = (0..3).map(|i| Interval::point(model.gravity[i])).collect();
    (0..3).all(|i| {
        let (a, b) = ((i + 1) % 3, (i + 2) % 3);
        let c = world[a] * g[b] - world[b] * g[a];
        c.lo == 0.0 && c.hi == 0.0
    })
}

/// Per joint, whether g does not depend on it ([`gravity_ignores`]).
fn gravity_fixed_joints(model: &Model) -> Vec<bool> {
    model
        .joints
        .iter()
        .map(|j| gravity_ignores(model, j))
        .collect()
}

/// A box bound that is NaN (a model with non-finite numbers) as +∞: `f64::min`
/// would otherwise drop it in favour of the other operand.
fn nan_as_infinite(x: f64) -> f64 {
    if x.is_nan() { f64::INFINITY } else { x }
}

/// Boxes evaluated in parallel per step of the search (two per core is enough to
/// keep both cores of the target machine busy without splitting far below the top).
const BATCH: usize = 8;

/// A box to evaluate: its coordinates, what it stands for, its parent's bound and
/// the parent's cached trigonometric parts.
type Job = (Vec<Interval>, Mode, f64, Option<Arc<TrigParts>>);

/// The memory the boxes of one search may keep in cached trigonometric parts (bytes).
const PARTS_MEMORY: usize = 64 << 20;

/// Local ascents from the incumbent: every this many box evaluations, when it moved.
const ASCENT_EVERY: usize = 1024;

/// The least value a state must reach to refute a claimed bound t: t plus what the
/// rounding of one f64 evaluation of the quantity could add (a record that equals
/// the supremum is not refuted by its own rounding).
fn refutes(t: f64) -> f64 {
    t + 1e-9 * t.abs() + 1e-12
}

/// Branch and bound for one quantity on one model; returns (bound, estimate, point,
/// boxes, status) with the signed convention of [`point_value`].
///
/// With a `target` t (signed like the quantity), the search proves or refutes
/// sup ≤ t instead of tightening: it stops as soon as every box is within t (the
/// bound returned is then ≤ t: proved), or a state exceeds t (the estimate returned
/// is then > t: refuted), or the budget runs out (neither). A box is split only
/// while its bound is above t, so it needs no tolerance and prunes every box that
/// is already within t, however far its bound is from the supremum.
fn sound_search(
    model: &Model,
    q: Quantity,
    domain: &[[f64; 2]],
    settings: &BoundsSettings,
    phase: &Phase<'_>,
    trig: Option<&TrigForms>,
    target: Option<f64>,
) -> (f64, f64, Vec<f64>, usize, SearchStatus) {
    let n = model.dof();
    let qbox = joint_box(model, domain, q);
    let mut initial_widths: Vec<f64> = qbox.iter().map(|i| (i.hi - i.lo).max(1.0)).collect();
    initial_widths.extend(std::iter::repeat_n(2.0, n));
    // The incumbent starts from the sampled search (points of the true function).
    let (v0, p0, _, _) = sampled_search(model, q, domain, settings, phase);
    let mut best = if v0.is_finite() {
        (v0, p0)
    } else {
        (f64::NEG_INFINITY, vec![0.0; 2 * n])
    };
    let mut evaluations = 0usize;
    // A local ascent (Nelder–Mead) from a point: its value is the quantity at a state.
    let ascend = |start: &[f64]| -> (Vec<f64>, f64) {
        let dims = if q.has_direction() { 2 * n } else { n };
        let clamp = |p: &[f64]| -> Vec<f64> {
            let mut v: Vec<f64> = p[..n]
                .iter()
                .zip(domain)
                .map(|(v, d)| v.clamp(d[0], d[1]))
                .collect();
            if q.has_direction() {
                v.extend_from_slice(&p[n..]);
            } else {
                v.extend(std::iter::repeat_n(0.0, n));
            }
            v
        };
        let eval = |p: &[f64]| -> f64 {
            let p = clamp(p);
            point_value(model, q, &p[..n], &p[n..])
        };
        let (p, v) = crate::optim::local_maximise(&eval, &start[..dims], 0.02, 300);
        (clamp(&p), v)
    };
    let mut b0 = qbox.clone();
    b0.extend((0..n).map(|_| Interval::point(0.0)));
    let mode0 = if q.has_direction() {
        Mode::DirectionFree
    } else {
        Mode::Plain
    };
    // Step 9: λ_min ≥ the kinetic-energy bound on every box (it holds for every q).
    let mut cap = match q {
        Quantity::LambdaMin => kinetic_lambda_min(model).map_or(f64::INFINITY, |t| -t),
        _ => f64::INFINITY,
    };
    // A state below the cap contradicts it (a model the argument does not cover):
    // then it is not used. A NaN box bound counts as +∞, never as "below the cap".
    if best.0 > cap {
        cap = f64::INFINITY;
    }
    let (mut e0, parts0) = box_bound_with(model, q, &b0, mode0, trig, None);
    e0.upper = nan_as_infinite(e0.upper).min(cap);
    evaluations += 1;
    // How many boxes may hold cached parts: PARTS_MEMORY over the size of one.
    let parts_limit = parts0.as_ref().map_or(0, |p| {
        let per_entry = 32 + p.partials.len() * 24;
        PARTS_MEMORY / (p.fc.len() * per_entry).max(1)
    });
    let mut parts_held = 0usize;
    let mut heap = BinaryHeap::new();
    heap.push(Node {
        upper: e0.upper,
        mode: mode0,
        b: b0,
        share: e0.share,
        centre_term: e0.centre_term,
        parts: None,
    });
    let floor = 1e-12;
    let mut last_ascent = (evaluations, f64::NEG_INFINITY);
    loop {
        let Some(top_upper) = heap.peek().map(|t| t.upper) else {
            return (
                best.0,
                best.0,
                best.1,
                evaluations,
                SearchStatus::ToleranceReached,
            );
        };
        let within = |upper: f64, best: f64| match target {
            Some(t) => upper <= t || best > refutes(t),
            None => upper - best <= settings.tolerance * best.abs() + floor,
        };
        if within(top_upper, best.0) {
            return (
                top_upper,
                best.0,
                best.1,
                evaluations,
                SearchStatus::ToleranceReached,
            );
        }
        if evaluations >= settings.max_boxes || phase.should_stop() {
            return (
                top_upper,
                best.0,
                best.1,
                evaluations,
                SearchStatus::BudgetExhausted,
            );
        }
        // Pop a batch of the worst boxes and split each (or, for a direction-free
        // box resolved in q, open its direction faces).
        let mut jobs: Vec<Job> = Vec::new();
        while jobs.len() < BATCH {
            let take = heap
                .peek()
                .is_some_and(|t| jobs.is_empty() || !within(t.upper, best.0));
            if !take {
                break;
            }
            let Some(top) = heap.pop() else { break };
            if top.parts.is_some() {
                parts_held -= 1;
            }
            // Splitting q cannot help more once the bound is near its centre term
            // (or, proving a target, once the centre term itself is above it).
            let scale = target.unwrap_or(best.0).abs();
            let resolved = top.mode == Mode::DirectionFree
                && (top.upper - top.centre_term <= 0.25 * settings.tolerance * scale
                    || target.is_some_and(|t| top.centre_term > t));
            let axis = split_coordinate(&top.b, &top.share, &initial_widths);
            match (top.mode, axis) {
                (Mode::DirectionFree, axis) if resolved || axis.is_none() => {
                    for face in 0..n {
                        let mut b = top.b.clone();
                        for (i, x) in b[n..].iter_mut().enumerate() {
                            *x = if i == face {
                                Interval::point(1.0)
                            } else {
                                Interval::new(-1.0, 1.0)
                            };
                        }
                        jobs.push((b, Mode::Face(face), top.upper, top.parts.clone()));
                    }
                }
                (mode, Some(axis)) => {
                    let mid = top.b[axis].mid();
                    for half in [
                        Interval::new(top.b[axis].lo, mid),
                        Interval::new(mid, top.b[axis].hi),
                    ] {
                        let mut b = top.b.clone();
                        b[axis] = half;
                        jobs.push((b, mode, top.upper, top.parts.clone()));
                    }
                }
                (_, None) => {
                    // A point box: its bound is exact up to rounding.
                    if jobs.is_empty() {
                        return (
                            top.upper,
                            best.0,
                            best.1,
                            evaluations,
                            SearchStatus::ToleranceReached,
                        );
                    }
                    if top.parts.is_some() {
                        parts_held += 1;
                    }
                    heap.push(top);
                    break;
                }
            }
        }
        evaluations += jobs.len();
        let done: Vec<(Node, f64, Vec<f64>)> = jobs
            .into_par_iter()
            .map(|(b, mode, parent, cached)| {
                let (e, parts) = box_bound_with(model, q, &b, mode, trig, cached.as_ref());
                let c = centre_state(model, q, mode, trig.is_some(), centre(&b));
                let v = match mode {
                    Mode::DirectionFree => f64::NEG_INFINITY,
                    _ => point_value(model, q, &c[..n], &c[n..]),
                };
                let node = Node {
                    // A sub-box's bound never exceeds its parent's.
                    upper: nan_as_infinite(e.upper).min(parent).min(cap),
                    mode,
                    b,
                    share: e.share,
                    centre_term: e.centre_term,
                    parts,
                };
                (node, v, c)
            })
            .collect();
        for (mut node, v, c) in done {
            if v > best.0 {
                best = (v, c);
            }
            if node.parts.is_some() {
                if parts_held < parts_limit {
                    parts_held += 1;
                } else {
                    node.parts = None;
                }
            }
            heap.push(node);
        }
        if evaluations >= last_ascent.0 + ASCENT_EVERY && best.0 > last_ascent.1 {
            let (p, v) = ascend(&best.1);
            if v > best.0 {
                best = (v, p);
            }
            last_ascent = (evaluations, best.0);
        }
    }
}

/// The state (q, x) a box centre `c` stands for. For k_c on a pencil face (step 10)
/// the coordinates past the joints are z, not a velocity: x is then a unit
/// eigenvector of Σₖ zₖΓₖ(q) for its eigenvalue of largest magnitude, the x that
/// attains max_x |zᵀΓ(x, x)|/‖z‖ there, so the value read at the state is the
/// quantity at a real state (and at least the pencil's value, since
/// ‖Γ(x, x)‖ ≥ |zᵀΓ(x, x)|/‖z‖). Any other box: `c` itself. A non-finite matrix
/// keeps `c` (its point value is then skipped as non-finite anyway).
fn centre_state(model: &Model, q: Quantity, mode: Mode, pencil: bool, c: Vec<f64>) -> Vec<f64> {
    let n = model.dof();
    if !(pencil && q == Quantity::Kc && matches!(mode, Mode::Face(_))) {
        return c;
    }
    let gamma = ChristoffelUnfoldingFn.eval::<f64>(model, &c);
    let g = DMatrix::from_fn(n, n, |a, b| {
        (0..n)
            .map(|k| c[n + k] * gamma[k * n * n + a * n + b])
            .sum::<f64>()
    });
    if !g.iter().all(|v| v.is_finite()) {
        return c;
    }
    let sym = (&g + g.transpose()) * 0.5;
    let eig = sym.symmetric_eigen();
    let Some(top) = (0..n).max_by(|&i, &j| {
        eig.eigenvalues[i]
            .abs()
            .total_cmp(&eig.eigenvalues[j].abs())
    }) else {
        return c;
    };
    let mut state = c[..n].to_vec();
    state.extend(eig.eigenvectors.column(top).iter());
    if state.iter().all(|v| v.is_finite()) {
        state
    } else {
        c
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

/// Whether a certificate on `domain` reads the quantity named `name` (`lambda_max`,
/// `lambda_min`, `k_c`, `k_g`, `k_m`). The motion's box serves only the PID with
/// gravity compensation (`laws::arimoto::region`), whose conditions read λ_max{M},
/// λ_min{M} and k_m: there k_c and k_g are not searched, only enclosed, and the
/// searches' time goes to the three it reads (issue #28: k_c's pencil boxes were
/// 8 of a Panda box's 14 s).
pub fn needed_on(domain: BoundsDomain, name: &str) -> bool {
    domain != BoundsDomain::Motion || !matches!(name, "k_c" | "k_g")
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
    let whole = limit.phase_share(settings.time_budget.unwrap_or(Duration::MAX), share);
    let first = &models.first().ok_or(BoundsFromModelError::NoModel)?.0;
    let domain = joint_domain(first, settings.domain)?;
    let n = first.dof();
    // The exact trigonometric forms (step 6), once per model; `None` for a model with
    // a prismatic joint or too many joints (the interval CRBA enclosures then).
    let forms: Vec<Option<TrigForms>> = match method {
        Method::Sound => models
            .iter()
            .map(|(m, _)| trig_forms(m, &gravity_fixed_joints(m)))
            .collect(),
        Method::Sampled => vec![None; models.len()],
    };
    // When the kinetic-energy bound (step 9) already proves λ_min > 0 on every model,
    // the λ_min search only sharpens it: it gets a quarter of an equal share, and
    // the rest goes to the quantities after it.
    let lambda_min_floored =
        method == Method::Sound && models.iter().all(|(m, _)| kinetic_lambda_min(m).is_some());
    let searched = [
        Quantity::LambdaMax,
        Quantity::LambdaMin,
        Quantity::Kc,
        Quantity::Kg,
        Quantity::Km,
    ]
    .iter()
    .filter(|q| needed_on(settings.domain, q.name()))
    .count() as u32;
    let quantities_left = std::cell::Cell::new(searched);
    let cut = std::cell::Cell::new(None);
    let clocked = std::cell::RefCell::new(Vec::new());
    let run = |q: Quantity| -> (QuantityBound, Duration) {
        let started = Instant::now();
        // Each quantity gets an equal share of the time that is left.
        let left = quantities_left.get().max(1);
        quantities_left.set(left - 1);
        // With a time budget of its own, the search shares it out (λ_min, already
        // floored by the kinetic bound, a quarter share); without one the box budget
        // ends each quantity and the request's deadline is only a guard, which every
        // quantity meets whole (a split would cut λ_min of a loaded server's request
        // at a quarter of a fifth of its time, and so make its answer the clock's).
        let phase = match (settings.time_budget, q) {
            (None, _) => whole.split(1),
            (Some(_), Quantity::LambdaMin) if lambda_min_floored => whole.split(4 * left),
            (Some(_), _) => whole.split(left),
        };
        let runs: Vec<SearchRun> = models
            .iter()
            .zip(&forms)
            .map(|((m, payload), trig)| match method {
                Method::Sound => {
                    let (b, e, p, evals, s) =
                        sound_search(m, q, &domain, settings, &phase, trig.as_ref(), None);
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
        // Ended by the clock: out of budget before the boxes (sound) or the points
        // (sampled, which then says so) were spent.
        if runs.iter().any(|r| {
            r.4 == SearchStatus::BudgetExhausted
                && (method == Method::Sampled || r.3 < settings.max_boxes)
        }) {
            clocked.borrow_mut().push(q.name());
        }
        if cut.get().is_none() && runs.iter().any(|r| r.4 == SearchStatus::BudgetExhausted) {
            cut.set(if limit.is_cancelled() {
                Some(Cut::Cancelled)
            } else if phase.bound_by_request() && phase.should_stop() {
                Some(Cut::RequestLimit)
            } else {
                None
            });
        }
        (finish(q, n, runs), started.elapsed())
    };
    // A quantity no certificate on this domain reads: the sound enclosure of the
    // whole domain (one box, a few sampled points for its estimate).
    let enclose = |q: Quantity| -> (QuantityBound, Duration) {
        let started = Instant::now();
        let one_box = BoundsSettings {
            max_boxes: 1,
            samples: 16,
            ..*settings
        };
        let phase = whole.split(1);
        let runs: Vec<SearchRun> = models
            .iter()
            .zip(&forms)
            .map(|((m, payload), trig)| {
                let (b, e, p, evals, _) =
                    sound_search(m, q, &domain, &one_box, &phase, trig.as_ref(), None);
                (b, e, p, evals, SearchStatus::NotNeeded, *payload)
            })
            .collect();
        (finish(q, n, runs), started.elapsed())
    };
    let quantity = |q: Quantity| {
        if method == Method::Sound && !needed_on(settings.domain, q.name()) {
            enclose(q)
        } else {
            run(q)
        }
    };
    let (lambda_max, t_lmax) = quantity(Quantity::LambdaMax);
    let (lambda_min, t_lmin) = quantity(Quantity::LambdaMin);
    let (k_c, t_kc) = quantity(Quantity::Kc);
    let (k_g, t_kg) = quantity(Quantity::Kg);
    let (k_m, t_km) = quantity(Quantity::Km);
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
        quantity_elapsed: [t_lmax, t_lmin, t_kc, t_kg, t_km],
        cut: cut.get().map(|c| {
            format!(
                "{}: the searches stopped early; every sound value is still a proved bound, only looser",
                whole.note_for(c)
            )
        }),
        clock_cut: clock_sentence(&clocked.borrow(), cut.get(), &whole, settings),
        cancelled: cut.get() == Some(Cut::Cancelled),
    })
}

/// The sentence of [`ModelBounds::clock_cut`] for the quantities a clock ended.
fn clock_sentence(
    quantities: &[&str],
    cut: Option<Cut>,
    whole: &Phase<'_>,
    settings: &BoundsSettings,
) -> Option<String> {
    if quantities.is_empty() {
        return None;
    }
    let by = match (cut, settings.time_budget) {
        (Some(c), _) => whole.note_for(c),
        (None, Some(t)) => format!(
            "the share of bounds_options.time_limit ({} s) each quantity gets ran out",
            t.as_secs_f64()
        ),
        (None, None) => "a wall clock ran out".to_string(),
    };
    Some(format!(
        "not reproducible: {by} before the box budget (max_boxes {}) ended the bounds search of {}, so these bounds, and the gains and margins that rest on them, depend on this machine's speed and load; drop the time limit (the box budget alone ends a search at the same place on every machine) or give more time",
        settings.max_boxes,
        quantities.join(", ")
    ))
}

/// What a proof search made of one recorded bound ([`verify_model_bounds`]).
#[derive(Debug, Clone, PartialEq)]
pub enum ClaimVerdict {
    /// Every box of the search is within the record: a proved upper bound (lower
    /// for λ_min), on every model given.
    Proved,
    /// A state exceeds the record beyond rounding: `estimate`, at `at_q` (and
    /// `at_x`, `at_payload`), is the quantity there.
    Refuted,
    /// The budget ran out first: neither proved nor refuted; `bound` is the least
    /// sound bound the search had reached (above the record).
    Unresolved { bound: f64 },
}

/// The proof search's account of one recorded quantity.
#[derive(Debug, Clone, PartialEq)]
pub struct ClaimProof {
    pub verdict: ClaimVerdict,
    /// The record, as given.
    pub recorded: f64,
    /// The best state found (the quantity there, a lower bound of a supremum, an
    /// upper one of λ_min's infimum) and where.
    pub estimate: f64,
    pub at_q: Vec<f64>,
    pub at_x: Option<Vec<f64>>,
    pub at_payload: Option<f64>,
    pub evaluations: usize,
}

/// The five recorded quantities, in the order λ_max, λ_min, k_c, k_g, k_m; `None`
/// for one the record leaves out (nothing to prove).
pub type RecordedBounds = [Option<f64>; 5];

/// The proof of a bounds record ([`verify_model_bounds`]), per quantity in the
/// order of [`RecordedBounds`].
#[derive(Debug, Clone, PartialEq)]
pub struct RecordProof {
    pub quantities: [Option<ClaimProof>; 5],
    pub domain: Vec<[f64; 2]>,
    pub elapsed: Duration,
    /// Set when the request (its work-time limit or a cancellation) stopped a search.
    pub cut: Option<String>,
    /// As [`ModelBounds::clock_cut`]: a clock, not the box budget, left a claim
    /// unresolved.
    pub clock_cut: Option<String>,
    pub cancelled: bool,
}

impl RecordProof {
    /// Every recorded quantity proved.
    pub fn proved(&self) -> bool {
        self.quantities
            .iter()
            .flatten()
            .all(|c| c.verdict == ClaimVerdict::Proved)
    }

    /// The first refuted quantity, by its contract name.
    pub fn refuted(&self) -> Option<(&'static str, &ClaimProof)> {
        QUANTITY_NAMES
            .iter()
            .zip(&self.quantities)
            .find_map(|(name, c)| match c {
                Some(c) if c.verdict == ClaimVerdict::Refuted => Some((*name, c)),
                _ => None,
            })
    }
}

/// The contract's names of the five quantities, in the order of [`RecordedBounds`].
pub const QUANTITY_NAMES: [&str; 5] = ["lambda_max", "lambda_min", "k_c", "k_g", "k_m"];

/// Proves or refutes a record of bounds on the models given (the ends of a payload
/// range, as in [`model_bounds`]): for each recorded quantity, the sound search of
/// [`sound_search`] with the record as its target, which stops when every box is
/// within it (proved), a state exceeds it (refuted), or the budget runs out. Each
/// quantity gets an equal share of what is left of `share` of the request's time
/// (and of `settings.time_budget`), and `settings.max_boxes` boxes per model.
pub fn verify_model_bounds(
    models: &[(Model, Option<f64>)],
    recorded: &RecordedBounds,
    settings: &BoundsSettings,
    limit: &WorkLimit,
    share: f64,
) -> Result<RecordProof, BoundsFromModelError> {
    let start = Instant::now();
    let whole = limit.phase_share(settings.time_budget.unwrap_or(Duration::MAX), share);
    let first = &models.first().ok_or(BoundsFromModelError::NoModel)?.0;
    let domain = joint_domain(first, settings.domain)?;
    let n = first.dof();
    let forms: Vec<Option<TrigForms>> = models
        .iter()
        .map(|(m, _)| trig_forms(m, &gravity_fixed_joints(m)))
        .collect();
    let quantities = [
        Quantity::LambdaMax,
        Quantity::LambdaMin,
        Quantity::Kc,
        Quantity::Kg,
        Quantity::Km,
    ];
    let mut left = recorded.iter().filter(|r| r.is_some()).count() as u32;
    let mut cut = None;
    let mut clocked: Vec<&'static str> = Vec::new();
    let mut proofs: [Option<ClaimProof>; 5] = Default::default();
    for ((q, record), proof) in quantities.iter().zip(recorded).zip(proofs.iter_mut()) {
        let Some(record) = *record else { continue };
        let phase = whole.split(left.max(1));
        left = left.saturating_sub(1);
        let sign = if *q == Quantity::LambdaMin { -1.0 } else { 1.0 };
        let target = sign * record;
        let mut verdict = ClaimVerdict::Proved;
        let mut best: Option<SearchRun> = None;
        let mut evaluations = 0;
        for ((m, payload), trig) in models.iter().zip(&forms) {
            let (bound, estimate, point, evals, status) = sound_search(
                m,
                *q,
                &domain,
                settings,
                &phase,
                trig.as_ref(),
                Some(target),
            );
            evaluations += evals;
            if best.as_ref().is_none_or(|b| estimate > b.1) {
                best = Some((bound, estimate, point, evals, status, *payload));
            }
            if estimate > refutes(target) {
                verdict = ClaimVerdict::Refuted;
                break;
            }
            if bound
                .partial_cmp(&target)
                .is_none_or(|o| o == Ordering::Greater)
            {
                if status == SearchStatus::BudgetExhausted
                    && evals < settings.max_boxes
                    && !clocked.contains(&q.name())
                {
                    clocked.push(q.name());
                }
                if status == SearchStatus::BudgetExhausted && cut.is_none() {
                    cut = if limit.is_cancelled() {
                        Some(Cut::Cancelled)
                    } else if phase.bound_by_request() && phase.should_stop() {
                        Some(Cut::RequestLimit)
                    } else {
                        None
                    };
                }
                let worse = match verdict {
                    ClaimVerdict::Unresolved { bound: b } => b.max(bound),
                    _ => bound,
                };
                verdict = ClaimVerdict::Unresolved { bound: worse };
            }
        }
        let (_, estimate, point, _, _, at_payload) =
            best.unwrap_or((0.0, 0.0, vec![0.0; 2 * n], 0, SearchStatus::Sampled, None));
        let (qv, xv) = point.split_at(n.min(point.len()));
        let verdict = match verdict {
            ClaimVerdict::Unresolved { bound } => ClaimVerdict::Unresolved {
                bound: sign * bound,
            },
            v => v,
        };
        *proof = Some(ClaimProof {
            verdict,
            recorded: record,
            estimate: sign * estimate,
            at_q: qv.to_vec(),
            at_x: q.has_direction().then(|| {
                let norm = xv.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
                xv.iter().map(|v| v / norm).collect()
            }),
            at_payload,
            evaluations,
        });
    }
    Ok(RecordProof {
        quantities: proofs,
        domain,
        elapsed: start.elapsed(),
        cut: cut.map(|c| {
            format!(
                "{}: the proof of the recorded bounds stopped before it was complete",
                whole.note_for(c)
            )
        }),
        clock_cut: clock_sentence(&clocked, cut, &whole, settings),
        cancelled: cut == Some(Cut::Cancelled),
    })
}

/// One row of [`compare_enclosures`].
#[derive(Debug, Clone, PartialEq)]
pub struct EnclosureComparison {
    /// `lambda_max`, `lambda_min` or `k_g`.
    pub quantity: &'static str,
    /// The box bound from the interval CRBA (interval gravity) Taylor form.
    pub crba: f64,
    /// The box bound from the trigonometric form (`None`: no form for the model).
    pub trig: Option<f64>,
    /// The best value at the sampled points of the box (a lower bound of the
    /// supremum; an upper bound of the infimum for λ_min).
    pub sampled: f64,
    /// Mean over the entries of (first-order enclosure width) / (sampled range),
    /// CRBA then trigonometric.
    pub entry_widths: (f64, Option<f64>),
}

/// Diagnostics (the `model_bounds` example): the box bounds of λ_max, λ_min and k_g
/// on one box `b` (per joint [lo, hi]) by the interval CRBA and by the
/// trigonometric form, against `samples` sampled points of the box. Base joints are
/// fixed at 0 as in the search.
#[doc(hidden)]
pub fn compare_enclosures(
    model: &Model,
    b: &[[f64; 2]],
    samples: usize,
) -> Vec<EnclosureComparison> {
    let n = model.dof();
    let forms = trig_forms(model, &gravity_fixed_joints(model));
    let mut rng = SplitMix(3);
    let mut out = Vec::new();
    for (name, q) in [
        ("lambda_max", Quantity::LambdaMax),
        ("lambda_min", Quantity::LambdaMin),
        ("k_g", Quantity::Kg),
    ] {
        let mut bx = joint_box(model, b, q);
        bx.extend((0..n).map(|_| Interval::point(0.0)));
        let points: Vec<Vec<f64>> = (0..samples.max(1))
            .map(|_| {
                bx[..n]
                    .iter()
                    .map(|t| t.lo + rng.next_unit() * (t.hi - t.lo))
                    .collect()
            })
            .collect();
        let zero = vec![0.0; n];
        let sampled = points
            .iter()
            .map(|p| point_value(model, q, p, &zero))
            .fold(f64::NEG_INFINITY, f64::max);
        let entries: Vec<Vec<f64>> = points
            .iter()
            .map(|p| match q {
                Quantity::Kg => GravityJacobianFn.eval(model, p),
                _ => MassMatrixFn.eval(model, p),
            })
            .collect();
        let width_ratio = |t: &Taylor| -> f64 {
            let mut sum = 0.0;
            let mut count = 0;
            for (e, enc) in t.mean_value.iter().enumerate() {
                let (lo, hi) = entries
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                        (a.min(v[e]), b.max(v[e]))
                    });
                if hi - lo > 1e-9 * (1.0 + hi.abs()) {
                    sum += (enc.hi - enc.lo) / (hi - lo);
                    count += 1;
                }
            }
            if count > 0 {
                sum / f64::from(count)
            } else {
                1.0
            }
        };
        let crba_t = match q {
            Quantity::Kg => taylor(&GravityJacobianFn, model, &bx),
            _ => taylor(&MassMatrixFn, model, &bx),
        };
        let trig_t = forms.as_ref().map(|f| match q {
            Quantity::Kg => trig_taylor(&f.gravity_jacobian, n, &bx),
            _ => trig_taylor(&f.mass, n, &bx),
        });
        let sign = if q == Quantity::LambdaMin { -1.0 } else { 1.0 };
        out.push(EnclosureComparison {
            quantity: name,
            crba: sign * box_bound(model, q, &bx, Mode::Plain, None).upper,
            trig: forms
                .as_ref()
                .map(|f| sign * box_bound(model, q, &bx, Mode::Plain, Some(f)).upper),
            sampled: sign * sampled,
            entry_widths: (width_ratio(&crba_t), trig_t.as_ref().map(width_ratio)),
        });
    }
    out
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

/// The joint box a quantity's search starts from: the domain, with the joints that
/// cannot matter fixed at 0 (base joints for λ, k_c, k_m; for k_g those whose axis
/// is parallel to gravity, [`gravity_ignores`]).
fn joint_box(model: &Model, domain: &[[f64; 2]], q: Quantity) -> Vec<Interval> {
    model
        .joints
        .iter()
        .zip(domain)
        .map(|(j, d)| {
            let fixed = if q.ignores_base_joints() {
                j.parent.is_none()
            } else {
                gravity_ignores(model, j)
            };
            if fixed {
                Interval::point(0.0)
            } else {
                Interval::new(d[0], d[1])
            }
        })
        .collect()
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

    /// The trigonometric forms of the unfoldings (step 6) meet the nested-dual
    /// interval CRBA ones at random points, and so do M and ∂g/∂q.
    #[test]
    fn trigonometric_unfoldings_agree_with_the_crba_at_points() {
        let m = ur5();
        let n = m.dof();
        let forms = trig_forms(&m, &gravity_fixed_joints(&m)).expect("revolute");
        let mut rng = SplitMix(19);
        for _ in 0..10 {
            let mut b: Vec<Interval> = (0..n)
                .map(|i| {
                    let v = if i == 0 {
                        0.0
                    } else {
                        6.0 * rng.next_unit() - 3.0
                    };
                    Interval::point(v)
                })
                .collect();
            b.extend((0..n).map(|_| Interval::point(0.0)));
            for (form, reference) in [
                (
                    &forms.christoffel,
                    ChristoffelUnfoldingFn.eval::<Interval>(&m, &b),
                ),
                (
                    &forms.mass_derivative,
                    MassDerivativeUnfoldingFn.eval::<Interval>(&m, &b),
                ),
                (&forms.mass, MassMatrixFn.eval::<Interval>(&m, &b)),
                (
                    &forms.gravity_jacobian,
                    GravityJacobianFn.eval::<Interval>(&m, &b),
                ),
            ] {
                let t = trig_taylor(form, n, &b);
                for (g, r) in t.mean_value.iter().zip(&reference) {
                    assert!(
                        g.lo <= r.hi + 1e-12 && r.lo - 1e-12 <= g.hi,
                        "form {g:?} misses {r:?}"
                    );
                }
            }
        }
    }

    /// The invariant the search rests on: a box's upper bound is at or above the
    /// quantity at every point of the box. Small boxes make the enclosure tight, so
    /// a bound that is a few per cent too low anywhere fails here.
    #[test]
    fn box_bounds_cover_every_point_of_their_box() {
        let models = [
            Planar2r::PELICAN.model("pelican").expect("preset"),
            stanford_arm_3().expect("preset"),
            crate::model::urdf::model_from_urdf(
                include_str!("../../tests/fixtures/ur5.urdf"),
                Some("tool0"),
                nalgebra::Vector3::new(0.0, 0.0, -9.81),
            )
            .expect("ur5"),
        ];
        let mut rng = SplitMix(7);
        // The interval CRBA enclosures, then the trigonometric forms (step 6) for the
        // quantities that use them.
        let runs = models.iter().map(|m| (m, None)).chain(
            models
                .iter()
                .map(|m| (m, trig_forms(m, &gravity_fixed_joints(m)))),
        );
        for (m, trig) in runs {
            let n = m.dof();
            let domain = joint_domain(m, BoundsDomain::JointLimits).expect("domain");
            for q in [
                Quantity::LambdaMax,
                Quantity::LambdaMin,
                Quantity::Kc,
                Quantity::Kg,
                Quantity::Km,
            ] {
                // The trigonometric forms also on full turns; their tightness check
                // on smaller boxes, since a quantity near 0 (the Pelican's k_g) moves
                // by more than 3 % across a 1e-3 box.
                let widths: &[f64] = if trig.is_some() {
                    &[1e-5, 3e-2, 0.3, 1.0, std::f64::consts::PI]
                } else {
                    &[1e-3, 3e-2, 0.3]
                };
                for &width in widths {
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
                        let mode = if q.has_direction() {
                            Mode::Face(face)
                        } else {
                            Mode::Plain
                        };
                        let upper = box_bound(m, q, &b, mode, trig.as_ref()).upper;
                        // The direction-free bound holds for every direction.
                        let free = q.has_direction().then(|| {
                            let mut bq = b.clone();
                            bq[n..].iter_mut().for_each(|x| *x = Interval::point(0.0));
                            box_bound(m, q, &bq, Mode::DirectionFree, trig.as_ref()).upper
                        });
                        // k_c's faces over trigonometric forms are pencil faces
                        // (step 10): their coordinates past the joints are z.
                        let pencil = trig.is_some() && q == Quantity::Kc;
                        let value = |p: &[f64]| {
                            if pencil {
                                pencil_value(m, &p[..n], &p[n..])
                            } else {
                                point_value(m, q, &p[..n], &p[n..])
                            }
                        };
                        // The mutation check: on the smallest boxes the bound is
                        // tight, so 3 % less would be beaten at the centre.
                        if width <= 1e-3 {
                            let c: Vec<f64> = b.iter().map(Interval::mid).collect();
                            let v = value(&c);
                            assert!(
                                upper - v <= 0.03 * upper.abs(),
                                "{}: {q:?} bound {upper} not tight at {v} (width {width})",
                                m.name
                            );
                        }
                        for _ in 0..20 {
                            let p: Vec<f64> = b
                                .iter()
                                .map(|iv| iv.lo + rng.next_unit() * (iv.hi - iv.lo))
                                .collect();
                            let v = value(&p);
                            assert!(
                                v <= upper + 1e-12 * (1.0 + upper.abs()),
                                "{}: {q:?} {v} above its box bound {upper} (width {width})",
                                m.name
                            );
                            if let Some(free) = free {
                                assert!(
                                    v <= free + 1e-12 * (1.0 + free.abs()),
                                    "{}: {q:?} {v} above its direction-free bound {free} (width {width})",
                                    m.name
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    /// The UR5 fixture with its `tool0` tip.
    fn ur5() -> Model {
        crate::model::urdf::model_from_urdf(
            include_str!("../../tests/fixtures/ur5.urdf"),
            Some("tool0"),
            nalgebra::Vector3::new(0.0, 0.0, -9.81),
        )
        .expect("ur5")
    }

    /// ‖Σₖ zₖΓₖ(q)‖₂/‖z‖ from the Christoffel symbols of the CRBA (step 10).
    fn pencil_value(m: &Model, q: &[f64], z: &[f64]) -> f64 {
        let n = m.dof();
        let mut p = q.to_vec();
        p.extend_from_slice(z);
        let gamma = ChristoffelUnfoldingFn.eval::<f64>(m, &p);
        let g = DMatrix::from_fn(n, n, |a, b| {
            (0..n)
                .map(|k| z[k] * gamma[k * n * n + a * n + b])
                .sum::<f64>()
        });
        let (lo, hi) = symmetric_extremes(&g);
        lo.abs().max(hi.abs()) / z.iter().map(|v| v * v).sum::<f64>().sqrt()
    }

    /// The identity step 10 rests on: for every state (q, x) there is a face point z
    /// (the direction of C(q, x)x, scaled onto its face) whose pencil value is at
    /// least ‖C(q, x)x‖/‖x‖², and the state a pencil box centre stands for
    /// (`centre_state`) has a value at least the pencil's there, so the pencil faces
    /// cover k_c and the search's incumbent stays a value at a real state.
    #[test]
    fn pencil_faces_cover_every_velocity_and_their_states_are_real() {
        let m = ur5();
        let n = m.dof();
        let mut rng = SplitMix(11);
        for _ in 0..200 {
            let q: Vec<f64> = (0..n)
                .map(|_| (2.0 * rng.next_unit() - 1.0) * 3.2)
                .collect();
            let x: Vec<f64> = (0..n).map(|_| 2.0 * rng.next_unit() - 1.0).collect();
            let kc = point_value(&m, Quantity::Kc, &q, &x);
            let h: Vec<f64> = coriolis_times_velocity(&m, &q, &x)
                .iter()
                .copied()
                .collect();
            let face = (0..n)
                .max_by(|&a, &b| h[a].abs().total_cmp(&h[b].abs()))
                .expect("joints");
            let z: Vec<f64> = h.iter().map(|v| v / h[face]).collect();
            let pv = pencil_value(&m, &q, &z);
            assert!(
                pv >= kc * (1.0 - 1e-12),
                "pencil {pv} below k_c's value {kc}"
            );
            let mut c = q.clone();
            c.extend_from_slice(&z);
            let state = centre_state(&m, Quantity::Kc, Mode::Face(face), true, c);
            let sv = point_value(&m, Quantity::Kc, &state[..n], &state[n..]);
            assert!(
                sv >= pv * (1.0 - 1e-12),
                "state value {sv} below the pencil {pv}"
            );
        }
    }

    /// Step 11 on random symmetric Taylor forms, with repeated and close top
    /// eigenvalues among them: the bound is at or above λ_max at random points of the
    /// box with random remainders |E| ≤ rem, and it tends to λ_max(f0) as the box
    /// shrinks (second order).
    #[test]
    fn eigenvector_bound_covers_its_box_even_for_repeated_eigenvalues() {
        let mut rng = SplitMix(5);
        let mut u = || 2.0 * rng.next_unit() - 1.0;
        let n = 4;
        let sym = |v: Vec<f64>| -> Vec<f64> {
            let a = DMatrix::from_row_slice(n, n, &v);
            let s = (&a + a.transpose()) * 0.5;
            s.transpose().as_slice().to_vec()
        };
        for case in 0..300 {
            // f0 = Q diag(d) Qᵀ with d[0] = d[1] in a third of the cases.
            let qm = DMatrix::from_fn(n, n, |_, _| u()).qr().q();
            let mut d: Vec<f64> = (0..n).map(|_| 3.0 * u()).collect();
            d.sort_by(|a, b| b.total_cmp(a));
            if case % 3 == 0 {
                d[1] = d[0];
            } else if case % 3 == 1 {
                d[1] = d[0] - 1e-9;
            }
            let f0m = &qm
                * DMatrix::from_diagonal(&nalgebra::DVector::from_vec(d.clone()))
                * qm.transpose();
            let f0 = sym(f0m.transpose().as_slice().to_vec());
            let scale = [1e-4, 1e-2, 0.3][case % 3];
            let lin: Vec<(f64, Vec<f64>)> = (0..5)
                .map(|_| (scale * u().abs(), sym((0..n * n).map(|_| u()).collect())))
                .collect();
            let rem: Vec<f64> = sym((0..n * n).map(|_| scale * scale * u().abs()).collect());
            let t = Taylor {
                mean_value: Vec::new(),
                f0: f0.clone(),
                lin: lin.clone(),
                rem: rem.clone(),
                share: Vec::new(),
                width_share: Vec::new(),
                terms: Vec::new(),
            };
            for sign in [1.0, -1.0] {
                let bound = eigenvector_bound(&t, n, sign);
                // The top eigenvector of σf0: the worst points push along it.
                let e0 = DMatrix::from_row_slice(n, n, &f0)
                    .scale(sign)
                    .symmetric_eigen();
                let top = (0..n)
                    .max_by(|&i, &j| e0.eigenvalues[i].total_cmp(&e0.eigenvalues[j]))
                    .expect("n > 0");
                let v0 = e0.eigenvectors.column(top).clone_owned();
                for trial in 0..50 {
                    let aligned = trial % 2 == 0;
                    let mut s = f0.clone();
                    for (r, a) in &lin {
                        let am = DMatrix::from_row_slice(n, n, a);
                        let dk = if aligned {
                            r * (sign * v0.dot(&(&am * &v0))).signum()
                        } else {
                            r * u()
                        };
                        s.iter_mut().zip(a).for_each(|(se, ae)| *se += dk * ae);
                    }
                    // A symmetric E with |E| ≤ rem: at its corners along v0, or random.
                    for i in 0..n {
                        for j in 0..=i {
                            let corner = sign * (v0[i] * v0[j]).signum();
                            let e = rem[i * n + j] * if aligned { corner } else { u() };
                            s[i * n + j] += e;
                            if i != j {
                                s[j * n + i] += e;
                            }
                        }
                    }
                    let v: Vec<f64> = s.iter().map(|x| sign * x).collect();
                    let top = symmetric_extremes(&DMatrix::from_row_slice(n, n, &v)).1;
                    assert!(
                        top <= bound + 1e-12 * (1.0 + bound.abs()),
                        "case {case}: λ_max {top} above the bound {bound}"
                    );
                }
                if scale <= 1e-4 {
                    let exact = sign * if sign > 0.0 { d[0] } else { d[n - 1] };
                    assert!(
                        bound - exact < 1e-2,
                        "case {case}: {bound} far above {exact}"
                    );
                }
            }
        }
    }
}
