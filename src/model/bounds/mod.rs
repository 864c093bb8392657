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
//!
//! # Files
//! This file holds the interface (settings, statuses, [`ModelBounds`],
//! [`model_bounds`], the records' proofs [`verify_model_bounds`], the enclosures'
//! comparison); `quantities.rs` the five quantities at a point and over a box's
//! coordinates; `enclosure.rs` one box's enclosure (steps 2–4); `search.rs` the
//! searches over boxes (step 5) and how their runs become a [`QuantityBound`].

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

mod enclosure;
mod quantities;
mod search;

pub(super) use enclosure::interval_cholesky_positive;
use enclosure::*;
use quantities::*;
use search::*;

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
                include_str!("../../../tests/fixtures/ur5.urdf"),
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
            include_str!("../../../tests/fixtures/ur5.urdf"),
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
