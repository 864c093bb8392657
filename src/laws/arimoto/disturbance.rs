//! Arimoto–Miyazaki Sec. 2 with its disturbance: friction, a bias and a wrong gravity
//! model, made into conditions that can be checked (issue #16).
//!
//! # The disturbance
//! The plant is ṗ = ∂T/∂θ − ∂P/∂θ − f + u, the controller u = ĝ(θ) + v with v the PID
//! (24). Everything the compensation leaves is the disturbance f of (18), split as
//! (19)–(20) into a bias d = f(0, θ₀) and g(p, e) = f − d, e = θ − θ₀. gaintune
//! builds f from what it knows, term by term:
//!
//! - **a payload other than the nominal one** (mass m at the tip point instead of m̂):
//!   Δg(θ) = (m − m̂)·γ(θ), γ the gravity torque of a unit point mass at the tip.
//!   Its part of d is (m − m̂)γ(θ₀), its part of g is (m − m̂)(γ(θ) − γ(θ₀)), and
//!   ‖γ(θ) − γ(θ₀)‖ ≤ L_γ‖e‖ with L_γ ≥ sup‖∂γ/∂θ‖₂ (mean value theorem on the
//!   segment). [`unit_payload_gravity_lipschitz`] proves such an L_γ below;
//! - **viscous friction**, joint by joint φᵢ = F_v,ᵢθ̇ᵢ (the request's `friction`,
//!   or a URDF's `<dynamics damping>`, issue #27): 0 at θ̇ᵢ = 0, of the sign of θ̇ᵢ (it
//!   dissipates: θ̇ᵀφ ≥ 0), ‖φ‖ ≤ k_f‖θ̇‖ with k_f = maxᵢ F_v,ᵢ, no bias. Coulomb
//!   friction, ±F_c at any speed however small (and anywhere in [−F_c, F_c] at rest),
//!   has no bound of the form (21) and is not covered: the PID's certificate is
//!   withheld under it (`arimoto.coulomb_friction`), and the PD's converges to within
//!   F_c,ᵢ/bᵢ ([`super::pd_coulomb_offset`]). (Until issue #27 the simulator's
//!   smoothed F_c·tanh(θ̇/v_s) entered here with F_c/v_s in k_f: a bound of the
//!   simulated plant, not of the arm, and at v_s = 1e-3 rad/s one no gains met.)
//! - **the user's own constants**: a bias b (into d) and k₁, k₂ of (21)
//!   (‖g‖ ≤ k₁‖e‖ + k₂‖p‖), taken as the user's claim on the region reported below.
//!   Since ‖p‖ = ‖Rθ̇‖ ≤ λ_max{M}‖θ̇‖, k₂ adds k₂λ_max{M} to the velocity constant.
//!
//! Together g = g_r + φ with ‖g_r(p, e)‖ ≤ k₁‖e‖ + k_v‖θ̇‖ (k₁ = |m − m̂|_max·L_γ
//! + k₁,user, k_v = k₂λ_max{M}) and the friction φ apart, ‖φ‖ ≤ k_f‖θ̇‖, θ̇ᵀφ ≥ 0.
//!
//! # The condition (from (35), proved here)
//! Let α satisfy gaintune's form of (32) and (34) (`α_lo < α ≤ α_hi`, module doc of
//! [`super`]). Then (35) holds along (27) — its derivation does not use g — and
//! with θ̇ = R⁻¹p:
//!
//! ```text
//! Ẇ ≤ −eᵀ(α/2·A + C)e − ½θ̇ᵀAθ̇ − θ̇ᵀg − αeᵀg
//!   ≤ −S‖e‖² − P‖θ̇‖² + Q‖e‖‖θ̇‖,
//! P = ½λ_m{A} − k_v,  S(α) = minᵢ(αaᵢ/2 + cᵢ) − αk₁,  Q(α) = k₁ + α(k_v + k_f),
//! ```
//!
//! using −θ̇ᵀφ ≤ 0, |θ̇ᵀg_r| ≤ k_v‖θ̇‖² + k₁‖θ̇‖‖e‖ and α|eᵀg| ≤ αk₁‖e‖² + α(k_v +
//! k_f)‖e‖‖θ̇‖: friction costs no damping, only the cross term. The
//! quadratic form in (‖θ̇‖, ‖e‖) is negative definite exactly when
//!
//! ```text
//! P > 0   and   4·P·S(α) > Q(α)²        (`arimoto.disturbance_damping`, `arimoto.disturbance_alpha`)
//! ```
//!
//! (with P > 0 the second forces S > 0; gaintune requires P > 0 before it reads
//! the second, since with P < 0 and S < 0 the product is positive too). Then Ẇ ≤ −λ(‖θ̇‖² + ‖e‖²) with λ > 0 on Ω = {‖e‖ < π}; Ẇ = 0
//! forces θ̇ = 0 and e = 0, and then ṗ = −g(0, 0) − Cξ = −Cξ, which stays 0 only at
//! ξ = 0 (g(0, 0) = 0 by (21)): LaSalle gives θ → θ₀, θ̇ → 0, and the integral
//! η → −C⁻¹d (the integral term has learnt the bias: Cη = −d cancels it). This is the reading of (36)–(37)
//! that bounds alone support: the paper leaves k₃…k₆ open.
//!
//! 4PS − Q² is concave in α (S is a minimum of affine functions, Q² is convex), so the
//! α where it is positive form an interval, found by a scan and bisection; the report's
//! `alpha_interval` is its intersection with (α_lo, α_hi], so that every α it reports
//! makes W nonincreasing.
//!
//! "Gains needed": P > 0 needs λ_m{A} > 2k_v. Then, since S(α) ≥ α(λ_m{A}/2 − k₁) +
//! λ_m{C}, a small k₁ is absorbed by the damping at a large α as well as by C at a
//! small one. The second condition is reported at the α of the interval that best
//! meets it and the start together (the larger of their relative margins' minimum),
//! and a note gives 2k_v against λ_m{A} and the direction that widens the interval
//! (a larger A, or a larger C with a B large enough for a small α): the least A at
//! fixed B, C is the root of a piecewise-quadratic and is not reported.
//!
//! # The region of attraction Ω₀
//! The integral's coordinate. f enters the plant as −f, so ṗ = … − d − Cη = … − Cξ
//! with ξ = η + C⁻¹d: the equilibrium is η* = −C⁻¹d. (The paper's printed (26),
//! ξ = η − C⁻¹d, has the opposite sign, which its own (23)–(24) contradict; a review
//! found gaintune had followed the print here, and a start it certified left Ω:
//! `a_start_certified_with_the_printed_sign_of_26_left_the_domain` in
//! `tests/disturbance.rs`.) From rest at q0 with a zero integral, x(0) = (0, e₀,
//! ξ₀), ξ₀ = +C⁻¹d, and (29) gives W(x(0)) = ½(e₀ᵀBe₀ + 2e₀ᵀd + α·dᵀC⁻¹d). As in [`super`], W ≥ ½c(α)‖e‖²
//! (c(α) = minᵢ(bᵢ − cᵢ/α) − α²λ_max{M}), so if W(x(0)) < ½c(α)π² the sublevel set
//! through x(0) stays inside Ω and the trajectory never leaves it. W(x(0)) is convex
//! in d and d is affine in the payload, so over a payload interval its largest value
//! is at an end: both ends are checked. On that sublevel set W ≥ ½x̄ᵀP̄x̄, P̄ the
//! matrix of (29) with R⁻¹ replaced by λ_max{M}⁻¹I (joint by joint the 3×3 blocks
//! [[1/λ_max, α, 0], [α, bᵢ, cᵢ], [0, cᵢ, αcᵢ]]), so ‖p‖ and ‖ξ‖ stay below
//! β = √(2W(x(0))/λ_min(P̄)): the β₁, β₂ of (28) this derivation gives. The
//! user's k₁, k₂ need to hold on ‖e‖ < π, ‖p‖ ≤ β₁ only; gaintune's own terms hold
//! everywhere.

use nalgebra::{DMatrix, Matrix3};

use super::GravityCompensatedGains;
use crate::gains::min_entry;
use crate::laws::report::{AlphaLimit, Condition, StabilityReport};
use crate::model::{JointKind, Model};

/// The disturbance of a request, resolved into the constants of (21) and the biases
/// the start is checked at.
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbance {
    /// k₁ of ‖g‖ ≤ k₁‖e‖ + k_v‖θ̇‖, N m/rad.
    pub k1: f64,
    /// k_v = k₂λ_max{M}: the velocity constant of the part of g that may feed
    /// energy in, N m s/rad.
    pub k_velocity: f64,
    /// k₂ of (21) as given, 1/s: on the motion's box k_v is k₂ times that box's
    /// λ_max{M} (`region`, "Under a disturbance").
    pub k2: f64,
    /// k_f = maxᵢ F_v,ᵢ: viscous friction's velocity constant (it dissipates:
    /// θ̇ᵀφ ≥ 0, and enters (35) only through the cross term α·k_f), N m s/rad.
    /// Coulomb friction is not in it: the PID is not certified under it
    /// (`arimoto.coulomb_friction`).
    pub k_friction: f64,
    /// The bias d = f(0, θ₀) at each case the start must be checked at (the payload
    /// range's ends), N m per joint; empty when θ₀ is not known.
    pub biases: Vec<Vec<f64>>,
    /// Whether a payload other than the nominal one is part of it (its range is then
    /// covered by this analysis rather than refused).
    pub covers_payload_range: bool,
    /// Whether k₁ or k₂ came from the user (an assumption of the certificate).
    pub user_constants: bool,
    /// The user's constant bias b alone, N m per joint (empty: none): what a
    /// simulation of this request applies to its plant.
    pub plant_bias: Vec<f64>,
    /// How each part was obtained, for the report's notes.
    pub parts: Vec<String>,
}

/// What a request says about its disturbance (the user's part, and the simulated
/// friction), before it is resolved against the model.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DisturbanceSpec {
    /// k₁ of (21), N m/rad.
    pub k1: f64,
    /// k₂ of (21), on ‖p‖, 1/s.
    pub k2: f64,
    /// A constant bias torque on the plant, N m per joint (empty: none).
    pub bias: Vec<f64>,
    /// The plant's viscous friction F_v, per joint (empty: none).
    pub viscous: Vec<f64>,
}

impl Disturbance {
    /// Whether the plant's viscous friction is all of it: no bias, no k₁, k₂, no
    /// payload error (the motion's box then counts the friction as damping,
    /// `region`, "Viscous friction").
    pub fn is_viscous_friction_only(&self) -> bool {
        self.k1 == 0.0
            && self.k_velocity == 0.0
            && !self.covers_payload_range
            && !self.user_constants
            && self.plant_bias.iter().all(|b| *b == 0.0)
            && self.biases.iter().flatten().all(|b| *b == 0.0)
    }

    /// The disturbance the motion's box certifies against (`region`, "Under a
    /// disturbance"): the plant's viscous friction is the loop's damping there
    /// (A + F_v), so k_f and its note leave; `None` when nothing else is left.
    pub fn on_box(&self) -> Option<Self> {
        if self.is_viscous_friction_only() {
            return None;
        }
        Some(Self {
            k_friction: 0.0,
            parts: self
                .parts
                .iter()
                .filter(|p| !p.starts_with(FRICTION_PART))
                .cloned()
                .collect(),
            ..self.clone()
        })
    }

    /// The largest |dᵢ| over the biases (the payload range's ends), N m per joint
    /// (`n` entries).
    pub fn largest_bias(&self, n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| {
                self.biases
                    .iter()
                    .map(|b| b.get(i).copied().unwrap_or(0.0).abs())
                    .fold(0.0, f64::max)
            })
            .collect()
    }
}

/// How the viscous friction's part of [`Disturbance::parts`] begins.
const FRICTION_PART: &str = "viscous friction: k_f";

impl DisturbanceSpec {
    /// Whether the request states any disturbance at all.
    pub fn is_none(&self) -> bool {
        self.k1 == 0.0
            && self.k2 == 0.0
            && self.bias.iter().all(|b| *b == 0.0)
            && self.viscous.iter().all(|b| *b == 0.0)
    }
}

/// A payload other than the controller's: the bare model, the nominal mass and the
/// range of actual masses, kg.
#[derive(Debug, Clone, Copy)]
pub struct PayloadError<'a> {
    pub bare: &'a Model,
    pub nominal: f64,
    pub range: [f64; 2],
}

/// A proved L_γ ≥ sup_θ ‖∂γ/∂θ‖₂, γ the gravity torque of a unit point mass at the
/// model's tip point, N m/(rad kg); `None` when a joint on the tip's chain is not
/// revolute.
///
/// Proof. With U = −m g⃗·r(θ), γᵢ = −g⃗·(zᵢ × (r − oᵢ)) for a revolute joint i on the
/// chain (axis zᵢ through oᵢ), 0 off it. Differentiating: for j before i, a turn
/// about zⱼ rotates zᵢ, r and oᵢ together, so ∂/∂θⱼ(zᵢ × (r − oᵢ)) = zⱼ × (zᵢ × (r −
/// oᵢ)); for j at or after i, zᵢ and oᵢ stay and ∂r/∂θⱼ = zⱼ × (r − oⱼ). With unit
/// axes, |∂γᵢ/∂θⱼ| ≤ |g⃗|·‖r − o_k‖, k = the later of i, j. The distance from a joint
/// origin to the tip is at most the sum of the fixed lengths along the chain after
/// it (each joint frame's origin sits at a fixed offset in its parent's body, and
/// the parent turns about an axis through its own origin): D_k = Σ_{l after k}
/// ‖t_l‖ + ‖tip point‖. Then |∂γ/∂θ| ≤ D̄ entrywise with D̄ᵢⱼ = |g⃗|·D_max(i,j) ≥ 0,
/// and ‖X‖₂ ≤ ‖|X|‖₂ ≤ ‖D̄‖₂ (Perron–Frobenius), the largest eigenvalue of the
/// symmetric D̄.
pub fn unit_payload_gravity_lipschitz(model: &Model) -> Option<f64> {
    let n = model.dof();
    // The chain from the base to the tip body.
    let mut chain = Vec::new();
    let mut at = Some(model.tip_body);
    while let Some(j) = at {
        chain.push(j);
        at = model.joints.get(j)?.parent;
    }
    chain.reverse();
    let mut reach = vec![0.0; n];
    let mut after = model.tip_point.norm();
    for &j in chain.iter().rev() {
        let joint = model.joints.get(j)?;
        if joint.kind != JointKind::Revolute {
            return None;
        }
        reach[j] = after;
        after += joint.origin.translation.norm();
    }
    let on_chain: Vec<bool> = (0..n).map(|j| chain.contains(&j)).collect();
    let g = model.gravity.norm();
    // Joint indices increase along a chain (parents come first), so "the later of
    // i, j" is the one with the larger index.
    let d = DMatrix::from_fn(n, n, |i, j| {
        if on_chain[i] && on_chain[j] {
            g * reach[i.max(j)]
        } else {
            0.0
        }
    });
    let l = d.symmetric_eigenvalues().max().max(0.0);
    l.is_finite().then_some(l)
}

/// Resolves a request's disturbance against its model (`payload`), its target and
/// λ_max{M}. `None` when there is nothing to resolve (no disturbance).
pub fn resolve(
    spec: &DisturbanceSpec,
    payload: Option<PayloadError<'_>>,
    q_d: Option<&[f64]>,
    lambda_max: f64,
) -> Option<Disturbance> {
    let payload = payload.filter(|p| p.range[1] > p.range[0] || p.range[0] != p.nominal);
    if spec.is_none() && payload.is_none() {
        return None;
    }
    let mut parts = Vec::new();
    let mut k1 = spec.k1;
    let k_velocity = spec.k2 * lambda_max;
    let user_constants = spec.k1 > 0.0 || spec.k2 > 0.0;
    if user_constants {
        parts.push(format!(
            "k₁ = {:.6e} N m/rad and k₂ = {:.6e} 1/s of (21) as given (k₂λ_max{{M}} = {:.6e} N m s/rad)",
            spec.k1,
            spec.k2,
            spec.k2 * lambda_max
        ));
    }
    let k_friction = spec.viscous.iter().copied().fold(0.0, f64::max);
    if k_friction > 0.0 {
        parts.push(format!(
            "{FRICTION_PART} = maxᵢ F_v,ᵢ = {k_friction:.6e} N m s/rad; it dissipates, so it enters the cross term only (Coulomb friction has no bound (21): not part of this)"
        ));
    }
    let n = spec
        .bias
        .len()
        .max(q_d.map_or(0, <[f64]>::len))
        .max(payload.map_or(0, |p| p.bare.dof()));
    let base_bias: Vec<f64> = (0..n)
        .map(|i| spec.bias.get(i).copied().unwrap_or(0.0))
        .collect();
    if base_bias.iter().any(|b| *b != 0.0) {
        parts.push(format!("a constant bias b = {base_bias:?} N m (into d)"));
    }
    let mut biases = vec![base_bias.clone()];
    let mut covers_payload_range = false;
    if let Some(p) = payload {
        let worst = (p.range[0] - p.nominal)
            .abs()
            .max((p.range[1] - p.nominal).abs());
        match unit_payload_gravity_lipschitz(p.bare) {
            Some(l) => {
                k1 += worst * l;
                covers_payload_range = true;
                parts.push(format!(
                    "payloads in [{}, {}] kg against the nominal {} kg: + |Δm|·L_γ = {worst} kg × {l:.6e} N m/(rad kg) (a proved bound on ∂γ/∂θ)",
                    p.range[0], p.range[1], p.nominal
                ));
                biases = match q_d {
                    Some(q_d) => {
                        let gamma = unit_payload_gravity(p.bare, q_d);
                        [p.range[0], p.range[1]]
                            .iter()
                            .map(|m| {
                                (0..n)
                                    .map(|i| {
                                        base_bias[i]
                                            + (m - p.nominal) * gamma.get(i).copied().unwrap_or(0.0)
                                    })
                                    .collect()
                            })
                            .collect()
                    }
                    None => Vec::new(),
                };
            }
            None => parts.push(
                "the payload error cannot be bounded: a joint on the tip's chain is not revolute"
                    .into(),
            ),
        }
    } else if q_d.is_none() {
        biases = Vec::new();
    }
    Some(Disturbance {
        k1,
        k_velocity,
        k2: spec.k2,
        k_friction,
        biases,
        covers_payload_range,
        user_constants,
        plant_bias: spec.bias.clone(),
        parts,
    })
}

/// γ(q): the gravity torque of a unit point mass at the tip, N m/kg per joint.
fn unit_payload_gravity(bare: &Model, q: &[f64]) -> Vec<f64> {
    use crate::model::dynamics::gravity_torque;
    let g0 = gravity_torque(bare, q);
    match bare.with_payload(1.0) {
        Ok(m) => {
            let g1 = gravity_torque(&m, q);
            (0..g0.len()).map(|i| g1[i] - g0[i]).collect()
        }
        Err(_) => vec![0.0; g0.len()],
    }
}

/// The three numbers of the condition at α (module doc): P, S(α), Q(α).
fn pieces(gains: &GravityCompensatedGains, d: &Disturbance, alpha: f64) -> (f64, f64, f64) {
    pieces_with(gains, d, d.k_velocity, alpha)
}

/// [`pieces`] with the velocity constant k_v given (on the motion's box, k₂ times
/// that box's λ_max{M}: `region`).
pub(super) fn pieces_with(
    gains: &GravityCompensatedGains,
    d: &Disturbance,
    k_velocity: f64,
    alpha: f64,
) -> (f64, f64, f64) {
    let p = 0.5 * min_entry(&gains.kd) - k_velocity;
    let s = gains
        .kd
        .iter()
        .zip(&gains.ki)
        .map(|(a, c)| alpha * a / 2.0 + c)
        .fold(f64::INFINITY, f64::min)
        - alpha * d.k1;
    let q = d.k1 + alpha * (k_velocity + d.k_friction);
    (p, s, q)
}

/// 4PS(α) − Q(α)².
fn definiteness(gains: &GravityCompensatedGains, d: &Disturbance, alpha: f64) -> f64 {
    let (p, s, q) = pieces(gains, d, alpha);
    4.0 * p * s - q * q
}

/// W(x(0)) at α for a start from rest at e₀ with bias d (module doc).
pub(super) fn start_value(
    gains: &GravityCompensatedGains,
    e0: &[f64],
    bias: &[f64],
    alpha: f64,
) -> f64 {
    (0..e0.len())
        .map(|i| {
            let (b, c) = (gains.kp[i], gains.ki[i]);
            let d = bias.get(i).copied().unwrap_or(0.0);
            0.5 * (b * e0[i] * e0[i] + 2.0 * e0[i] * d + alpha * d * d / c)
        })
        .sum()
}

/// λ_min of P̄ (module doc): the least eigenvalue over the joints' 3×3 blocks.
pub(super) fn sublevel_floor(gains: &GravityCompensatedGains, lambda_max: f64, alpha: f64) -> f64 {
    (0..gains.kp.len())
        .map(|i| {
            let (b, c) = (gains.kp[i], gains.ki[i]);
            Matrix3::new(1.0 / lambda_max, alpha, 0.0, alpha, b, c, 0.0, c, alpha * c)
                .symmetric_eigenvalues()
                .min()
        })
        .fold(f64::INFINITY, f64::min)
}

/// The open interval of α in (lo, hi] where 4PS − Q² > 0 (concave in α: a scan, then
/// bisection at each end), if any.
fn valid_alphas(
    gains: &GravityCompensatedGains,
    d: &Disturbance,
    lo: f64,
    hi: f64,
) -> Option<[f64; 2]> {
    // P > 0 first: with P < 0 and S < 0 the product 4PS is positive too.
    if pieces(gains, d, lo).0 <= 0.0 {
        return None;
    }
    let f = |a: f64| definiteness(gains, d, a);
    const SCAN: usize = 400;
    let at = |k: usize| lo + (hi - lo) * k as f64 / SCAN as f64;
    let best = (1..=SCAN).max_by(|&a, &b| f(at(a)).total_cmp(&f(at(b))))?;
    if f(at(best)) <= 0.0 {
        return None;
    }
    let bisect = |mut inside: f64, mut outside: f64| {
        for _ in 0..80 {
            let mid = 0.5 * (inside + outside);
            if f(mid) > 0.0 {
                inside = mid;
            } else {
                outside = mid;
            }
        }
        inside
    };
    let left = if f(lo) > 0.0 {
        lo
    } else {
        bisect(at(best), lo)
    };
    let right = if f(hi) > 0.0 {
        hi
    } else {
        bisect(at(best), hi)
    };
    Some([left, right])
}

/// Adds the disturbance's conditions to a PID certificate whose (32)–(34) interval is
/// (α_lo, α_hi] (`alpha` = None when it is empty), and narrows the interval to the α
/// that also make W nonincreasing under the disturbance. Replaces the report's start
/// check (the bias moves the start's ξ).
pub fn certify(
    report: &mut StabilityReport,
    gains: &GravityCompensatedGains,
    d: &Disturbance,
    lambda_max: f64,
    alpha: Option<[f64; 2]>,
    q_d: Option<&[f64]>,
    q0: &[f64],
) {
    report.push_condition(Condition::greater(
        "arimoto.disturbance_damping",
        "Arimoto–Miyazaki (35) with the disturbance bound (21): the damping beats the velocity part of g",
        "½λ_m{A} > k_v = k₂λ_max{M} (friction dissipates and needs none)",
        0.5 * min_entry(&gains.kd),
        d.k_velocity,
    ));
    if d.k1 > 0.0 || d.k_velocity > 0.0 || d.k_friction > 0.0 {
        report.notes.push(format!(
            "the disturbance (k₁ = {:.6e} N m/rad, k_v = {:.6e}, k_f = {:.6e} N m s/rad) needs λ_m{{A}} > 2k_v = {:.6e} (have {:.6e}), and an α of (32)–(34) with 4PS(α) > Q(α)²: a larger A, or a larger C with B large enough for a small α, widens it",
            d.k1,
            d.k_velocity,
            d.k_friction,
            2.0 * d.k_velocity,
            min_entry(&gains.kd),
        ));
    }
    for part in &d.parts {
        report.notes.push(format!("disturbance: {part}"));
    }
    let Some([lo, hi]) = alpha else {
        return;
    };
    let valid = valid_alphas(gains, d, lo, hi);
    let e0: Option<Vec<f64>> = q_d.map(|q_d| q0.iter().zip(q_d).map(|(a, b)| a - b).collect());
    // The α that best meets both the definiteness and the start (each relative).
    let rel = |a: f64, b: f64| (a - b) / a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
    let start_margin = |a: f64| -> Option<(f64, f64)> {
        let e0 = e0.as_ref()?;
        let w0 = d
            .biases
            .iter()
            .map(|bias| start_value(gains, e0, bias, a))
            .fold(f64::NEG_INFINITY, f64::max);
        let c = super::sublevel_curvature(gains, lambda_max, a);
        Some((0.5 * c * std::f64::consts::PI.powi(2), w0))
    };
    let score = |a: f64| {
        let def = {
            let (p, s, q) = pieces(gains, d, a);
            rel(4.0 * p * s, q * q)
        };
        match start_margin(a) {
            Some((bound, w0)) => def.min(rel(bound, w0)),
            None => def,
        }
    };
    let [slo, shi] = valid.unwrap_or([lo, hi]);
    let chosen = (0..=400)
        .map(|k| slo + (shi - slo) * k as f64 / 400.0)
        .filter(|a| *a > lo)
        .max_by(|a, b| score(*a).total_cmp(&score(*b)))
        .unwrap_or(hi);
    let (p, s, q) = pieces(gains, d, chosen);
    // With P ≤ 0 the product of two negatives must not read as a margin.
    let lhs = if p > 0.0 {
        4.0 * p * s
    } else {
        (4.0 * p * s).min(0.0)
    };
    report.push_condition(Condition::greater(
        "arimoto.disturbance_alpha",
        "Arimoto–Miyazaki (35)–(37), sufficient form: Ẇ < 0 despite the disturbance g of (21)",
        "4(½λ_m{A} − k_v)(minᵢ(αaᵢ/2 + cᵢ) − αk₁) > (k₁ + α(k_v + k_f))², at the α reported (with ½λ_m{A} > k_v)",
        lhs,
        q * q,
    ));
    match valid {
        Some([vlo, vhi]) => {
            report.alpha_limits.push(AlphaLimit {
                kind: "disturbance",
                value: vlo,
                source: "Arimoto–Miyazaki (35) with (21): 4PS(α) > Q(α)² from this α (module doc of laws::arimoto::disturbance)",
            });
            report.alpha_limits.push(AlphaLimit {
                kind: "disturbance",
                value: vhi,
                source: "Arimoto–Miyazaki (35) with (21): 4PS(α) > Q(α)² up to this α",
            });
            report.alpha_interval = Some([vlo.max(lo), vhi.min(hi)]);
        }
        None => report.alpha_interval = None,
    }
    // The start: replaces the radius check of the undisturbed case.
    report.remove_condition("arimoto.initial_state_in_domain");
    if let Some((bound, w0)) = start_margin(chosen) {
        report.push_condition(Condition::greater(
            "arimoto.initial_state_in_domain",
            "Arimoto–Miyazaki, Ω₀ ⊂ Ω of (28): the start, with ξ(0) = C⁻¹d, lies in a sublevel set of W (29) inside ‖θ − θ₀‖ < π",
            "½c(α)π² > W(x(0)) = ½(e₀ᵀBe₀ + 2e₀ᵀd + α·dᵀC⁻¹d), at the worst payload",
            bound,
            w0,
        ));
        let floor = sublevel_floor(gains, lambda_max, chosen);
        let beta = if floor > 0.0 && w0 >= 0.0 {
            (2.0 * w0 / floor).sqrt()
        } else {
            f64::INFINITY
        };
        report.domain = format!(
            "local, under the disturbance: from rest at q0 (zero integral), the sublevel set W ≤ {w0:.6e} of (29) at α = {chosen:.6}, inside ‖θ − θ₀‖ < π, with ‖p‖ < β₁ = {beta:.6e} and ‖ξ‖ < β₂ = {beta:.6e} (Arimoto–Miyazaki (28))"
        );
        if d.user_constants {
            report.notes.push(format!(
                "the given k₁, k₂ must bound g on ‖θ − θ₀‖ < π, ‖p‖ ≤ {beta:.6e}: the certificate takes them as stated"
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::dynamics::gravity_torque;
    use crate::model::presets::Planar2r;

    /// L_γ bounds the payload's gravity Jacobian on every arm (against central
    /// differences at 300 random postures over a full turn), and it is not loose by
    /// orders of magnitude. A prismatic joint on the chain gives no bound.
    #[test]
    fn the_payload_lipschitz_bound_covers_the_gravity_jacobian() {
        use crate::model::urdf::model_from_urdf;
        let earth = nalgebra::Vector3::new(0.0, 0.0, -9.81);
        assert_eq!(
            unit_payload_gravity_lipschitz(
                &crate::model::presets::stanford_arm_3().expect("preset")
            ),
            None
        );
        for (model, loose) in [
            (Planar2r::PELICAN.model("pelican").expect("preset"), 1.5),
            (
                model_from_urdf(
                    include_str!("../../../tests/fixtures/ur5.urdf"),
                    Some("tool0"),
                    earth,
                )
                .expect("ur5"),
                4.0,
            ),
            (
                model_from_urdf(
                    include_str!("../../../tests/fixtures/panda.urdf"),
                    Some("panda_link8"),
                    earth,
                )
                .expect("panda"),
                4.0,
            ),
        ] {
            let l = unit_payload_gravity_lipschitz(&model).expect("revolute chain");
            let n = model.dof();
            let mut worst: f64 = 0.0;
            let mut seed = 7u64;
            let mut next = || {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 * std::f64::consts::PI
                    - std::f64::consts::PI
            };
            for _ in 0..300 {
                let q: Vec<f64> = (0..n).map(|_| next()).collect();
                let h = 1e-6;
                let jac = DMatrix::from_fn(n, n, |i, j| {
                    let mut a = q.clone();
                    let mut b = q.clone();
                    a[j] += h;
                    b[j] -= h;
                    (unit_payload_gravity(&model, &a)[i] - unit_payload_gravity(&model, &b)[i])
                        / (2.0 * h)
                });
                worst = worst.max(jac.singular_values().max());
            }
            assert!(
                worst <= l * (1.0 + 1e-6),
                "{}: sampled {worst} > bound {l}",
                model.name
            );
            assert!(
                l < loose * worst,
                "{}: bound {l} is loose against sampled {worst}",
                model.name
            );
            // γ is what a point mass at the tip adds to the gravity torque.
            let q = vec![0.3; n];
            let with = gravity_torque(&model.with_payload(2.0).expect("payload"), &q);
            let without = gravity_torque(&model, &q);
            let gamma = unit_payload_gravity(&model, &q);
            for i in 0..n {
                assert!((with[i] - without[i] - 2.0 * gamma[i]).abs() < 1e-9);
            }
        }
    }
}
