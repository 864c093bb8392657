//! # The sampled-data certificate of Kasac's saturated PID (issue #31)
//!
//! **Setting.** Kasac's law (10)–(12) with (56): u = −Ψ(e)e − Aq̇ − Cν, ν̇ = s(e),
//! e = q̃ = q − q_d, A = K_D, C = K_I diagonal and positive, Ψ(e) = diag ψᵢ(eᵢ) with
//! ψᵢ(x) = bᵢ + b̄'ᵢe^{−x²/(2σ_P)} (bᵢ = K_P,i, b̄'ᵢ = K̄_P,i ≥ 0; b̄ᵢ = bᵢ + b̄'ᵢ), and
//! s(x) = s_M tanh(x/s_M) componentwise; no gravity compensation: the integral
//! supplies g(q_d). No Coulomb friction, motors or disturbance (the plant's viscous
//! friction F_v, exactly as stated, is in the claim as damping: the held torque (K1)
//! keeps the controller's K_D, the plant adds −F_v q̇ between updates, and the proof
//! runs with A the loop's K_D + F_v, as Kasac's continuous certificate here does, as
//! [`crate::laws::hold`], "Viscous friction on the plant", adapts it); revolute
//! joints; from rest at
//! q0 with ν = 0. A digital controller measures q and q̇ at update instants
//! t₀ = 0 < t₁ < … whose intervals are all at most h, and holds between them (a
//! zero-order hold) the torque
//!
//! ```text
//! u_k = −Ψ(e_k)e_k − Aq̇_k − Cν̂_k,                                              (K1)
//! ```
//!
//! ν̂_k one of: (i) the continuous ∫₀^{t_k} s(e) dt; (ii) the rectangular sum
//! Σ_{j<k}(t_{j+1} − t_j)s(e_j), updated after the command; (iii) that sum with
//! (t_{k+1} − t_k)s(e_k) added before the command. Between updates
//! Mq̈ + Cor(q, q̇)q̇ + g(q) = u_k (+ F_v q̇ on the left with friction), Cor the
//! Christoffel matrix.
//!
//! **Coordinates.** ν* = −C⁻¹g(q_d) is the integral's equilibrium and z = ν − ν* (ν
//! the implemented integral state: in (ii), (iii) the piecewise-linear interpolation
//! of the sum, ν̇ = s(e_k) on [t_k, t_{k+1})); ζ = (|q̇|_A, ‖e‖, ‖z‖) with
//! |x|_A = √(xᵀAx), as in [`crate::laws::arimoto::sampled`]. Δg = g(q) − g(q_d).
//!
//! **Why a new Lyapunov function.** Kasac's V = V₁ + V₂ of (20)–(21) has V̇ = −W
//! (19) with W of (22)–(23) only semidefinite: nothing in W is negative in z, and the
//! paper concludes by LaSalle, which a hold does not inherit. Take
//!
//! ```text
//! V_ε = V + ε·U,   U = zᵀMq̇ + zᵀAe,   ε > 0,                                   (K2)
//! ```
//!
//! whose U̇ has −zᵀCz and no cross term of z with q̇ (the −zᵀAq̇ of zᵀMq̈ cancels
//! against d(zᵀAe)/dt).
//!
//! **Bounds.** Over every q (Kasac's theorem is global, its bounds over a full turn):
//! λ_min·I ⪯ M ⪯ λ̄·I, ‖Cor(q, x)y‖ ≤ k_c‖x‖‖y‖ (from ‖Cor(q,x)x‖ ≤ k_c‖x‖² by
//! polarisation, [`super`]'s docs), ‖∂g/∂q‖ ≤ k_g; ḡᵢ ≥ |gᵢ(q_d)| and
//! R ≥ U(q0) − U(q_d) (the potential's rise; on a model both are interval
//! enclosures, maximised over the payload range's ends: g and U are affine in the
//! payload mass; on bounds only, ḡ = `gravity_max` and R = Σ|e₀ᵢ|ḡᵢ + ½k_g‖e₀‖²).
//! a_m, a_M, b_m, b̄_M, c_m, c_M are the least and largest aᵢ, bᵢ, b̄ᵢ, cᵢ;
//! μ = a_M/λ_min, r = √(a_M/a_m).
//!
//! **Claim.** Let α > 0 and ε > 0 with αλ̄ < a_m, dᵢ = bᵢ − k_g − cᵢ/α > 0 for every i,
//! Hᵢ = [[bᵢ − k_g, cᵢ], [cᵢ, αcᵢ]] (≻ 0 exactly when dᵢ > 0), η = minᵢλ_min(Hᵢ), and
//!
//! ```text
//! κ = ε·√(λ̄/η + (a_M + αλ̄)²/η²) < 1,
//! V̂₀ = ½Σbᵢe₀ᵢ² + Σb̄'ᵢσ_P(1 − e^{−e₀ᵢ²/(2σ_P)}) + R
//!      + α(Σaᵢs_M²·ln cosh(e₀ᵢ/s_M) + ½Σḡᵢ²/cᵢ) + ε·Σaᵢ|e₀ᵢ|ḡᵢ/cᵢ,          (K3)
//! V̄ = V̂₀/(1 − κ),  ρᵢ = √(2V̄/dᵢ),  E = maxᵢρᵢ,  v̄ = √(2V̄·maxᵢ(1/λ_min + α²/dᵢ)),
//! z̄ = √(2V̄·maxᵢ(bᵢ − k_g)/(αcᵢdᵢ)),  S = min(√n·s_M, E),
//! σ = minᵢ s(ρᵢ)/ρᵢ,  f = min(√n, 1/σ),  k_e = minᵢ(αbᵢ − cᵢ) − αf·k_g − εa_M,
//! Q₀ = [[1 − (α(λ̄ + k_cS) + εk_c z̄)/a_m,  −½ελ̄/√a_m,   0              ],
//!       [ ·,                                 k_e·σ,        −½ε(k_g + b̄_M) ],
//!       [ 0,                                 ·,            εc_m          ]],
//! p₁ = (1, α√a_M, ε√a_M),  p₂ = (1/√a_m, α, ε),  p₃ = (ελ̄/√a_m, c_M + εa_M, αc_M),
//! ```
//!
//! and Q(h) of [`crate::laws::hold`] with b_h = b̄_M + k_g and b_δ = b̄_M. If the
//! spectral radius of Γ is below 1 and Q(h) ≻ 0, then from rest at q0 with ν = 0, for
//! every update sequence with intervals ≤ h and each integral (i)–(iii), V ≤ V̄, so
//! |eᵢ| ≤ ρᵢ, ‖q̇‖ ≤ v̄, ‖z‖ ≤ z̄ throughout, and (q̇, e, z) → 0 exponentially.
//!
//! **Proof.** (a) *V against its parts.* With y = q̇ + αs(e):
//! ½q̇ᵀMq̇ + αsᵀMq̇ = ½yᵀMy − ½α²sᵀMs, sᵀMs ≤ λ̄‖s‖² ≤ λ̄·sᵀe (|sᵢ| ≤ |eᵢ|, same
//! sign), and ∫₀ˣs ≥ ½x·s(x) (s is concave on [0, ∞) and odd), so
//! V₁ ≥ ½yᵀMy + ½αΣ(aᵢ − αλ̄)sᵢeᵢ ≥ ½yᵀMy. In V₂, ½eᵀK_Pe + ΣK̄_P,i∫₀^{eᵢ}ψ̄ξdξ ≥
//! ½Σbᵢeᵢ² ((15), ψ̄ ≥ 0) and U(q) − U(q_d) − eᵀg(q_d) = ∫₀¹(g(q_d + te) − g(q_d))ᵀe dt
//! ≥ −½k_g‖e‖², so V₂ ≥ ½Σᵢ(eᵢ, zᵢ)Hᵢ(eᵢ, zᵢ)ᵀ (the rest of V₂ is eᵀCz + ½αzᵀCz).
//! Hence V ≥ ½|y|²_M + ½η(‖e‖² + ‖z‖²). U = zᵀMy − αzᵀMs + zᵀAe, so
//! |U| ≤ √λ̄‖z‖|y|_M + (a_M + αλ̄)‖z‖‖e‖, a form in X = (|y|_M, ‖e‖, ‖z‖) whose
//! largest value against ½Xᵀdiag(1, η, η)X is the arrow matrix's eigenvalue: |U| ≤
//! (κ/ε)V, and (1 − κ)V ≤ V_ε ≤ (1 + κ)V. Cauchy–Schwarz in each Hᵢ (Hᵢ⁻¹'s entries:
//! 1/dᵢ for eᵢ, (bᵢ − k_g)/(αcᵢdᵢ) for zᵢ), with min_z of the Hᵢ form = dᵢeᵢ² and
//! ‖q̇‖ ≤ |y|_M/√λ_min + α‖e‖, gives |eᵢ| ≤ ρᵢ, ‖z‖ ≤ z̄, ‖q̇‖ ≤ v̄ on {V ≤ V̄}. At
//! the start q̇ = 0, z₀ = C⁻¹g(q_d): V₁(0) = αΣaᵢ∫₀^{e₀ᵢ}s (= s_M²ln cosh(e₀ᵢ/s_M)),
//! ∫₀ˣe^{−ξ²/(2σ_P)}ξdξ = σ_P(1 − e^{−x²/(2σ_P)}), e₀ᵀCz₀ = e₀ᵀg(q_d) cancels the
//! −e₀ᵀg(q_d) of V₂ leaving U(q0) − U(q_d) ≤ R, ½αz₀ᵀCz₀ ≤ ½αΣḡᵢ²/cᵢ and
//! εU(0) = εz₀ᵀAe₀ ≤ εΣaᵢ|e₀ᵢ|ḡᵢ/cᵢ: V_ε(0) ≤ V̂₀.
//!
//! (b) *The continuous part.* Write u_k = u(x(t)) + δ(t), u(x) the law (10) at the
//! current state, and ż = s(e) + w (w = 0 in (i), s(e_k) − s(e) in (ii), (iii)). Then
//! Mq̈ = −Cor q̇ − Δg − Ψ(e)e − Aq̇ − Cz + δ, and with Ṁ = Cor + Corᵀ (Christoffel),
//! exactly (Kasac's (19) re-derived with δ and w; s' = diag s'(eᵢ) ∈ (0, 1]):
//!
//! ```text
//! V̇ = −q̇ᵀAq̇ + αq̇ᵀs'Mq̇ + αq̇ᵀCor(q, q̇)s − sᵀ(αΨ − C)e − αsᵀΔg + yᵀδ + (Ce + αCz)ᵀw,
//! U̇ = −zᵀCz + sᵀMq̇ + sᵀAe + q̇ᵀCor(q, q̇)z − zᵀ(Δg + Ψe) + zᵀδ + (Mq̇ + Ae)ᵀw.
//! ```
//!
//! Bounds: |q̇ᵀs'Mq̇| ≤ λ̄‖q̇‖², |q̇ᵀCor s| ≤ k_c‖q̇‖²‖s‖ ≤ k_cS‖q̇‖² (‖s‖ ≤ √n·s_M and
//! ≤ ‖e‖ ≤ E), |q̇ᵀCor z| ≤ k_c z̄‖q̇‖², ‖q̇‖² ≤ |q̇|²_A/a_m; ψᵢ ≥ bᵢ and sᵢeᵢ ≥ 0 give
//! sᵀ(αΨ − C)e ≥ minᵢ(αbᵢ − cᵢ)·sᵀe; |sᵀΔg| ≤ k_g‖s‖‖e‖ ≤ f·k_g·sᵀe (★ of [`super`]
//! for √n; for 1/σ: ‖s‖ ≤ ‖e‖ and sᵢeᵢ ≥ σeᵢ², s(x)/x being non-increasing in |x|
//! and |eᵢ| ≤ ρᵢ); εsᵀAe ≤ εa_M·sᵀe; then k_e ≥ 0 and sᵀe ≥ σ‖e‖² give the e-term
//! −k_eσ‖e‖²; |sᵀMq̇| ≤ λ̄‖e‖|q̇|_A/√a_m, ‖Ψe‖ ≤ b̄_M‖e‖ (0 < ψᵢ ≤ b̄ᵢ). So the terms
//! without δ and w are at most −ζᵀQ₀ζ.
//!
//! (c) *The hold's error* ([`crate::laws::hold`]). With Δ = (|q̇ − q̇_k|_A,
//! ‖e − e_k‖, ‖z − z_k‖) on [t_k, t] inside the set: D⁺Δ_e ≤ ‖q̇‖, D⁺Δ_z ≤ ‖ż‖ ≤
//! ‖e_k‖ or ‖e‖ (‖s(x)‖ ≤ ‖x‖), and D⁺Δ_v ≤ |q̈|_A = ‖A^½M⁻¹(u_k − g(q) − Cor q̇)‖ with
//! u_k − g(q) = −Ψ(e_k)e_k − Aq̇_k − Cẑ_k − Δg(q), ẑ_k = z_k + σ's(e_k), 0 ≤ σ' ≤ h
//! ((iii); 0 otherwise), ‖Δg(q)‖ ≤ k_g‖e‖ ≤ k_g(‖e_k‖ + Δ_e): N and G of
//! [`crate::laws::hold`] with b_h = b̄_M + k_g. Then, with Δ ≤ Ψζ,
//! δ = −(Ψ(e_k)e_k − Ψ(e)e) − A(q̇_k − q̇) − C(ẑ_k − z), where x ↦ ψᵢ(x)x is
//! b̄ᵢ-Lipschitz (its derivative is bᵢ + b̄'ᵢ(1 − x²/σ_P)e^{−x²/(2σ_P)} ∈
//! [bᵢ − 2e^{−3/2}b̄'ᵢ, b̄ᵢ], 2e^{−3/2} ≈ 0.446): (y + εz)ᵀδ ≤ (p₁ᵀζ)Δ_v + (p₂ᵀζ)(b̄_MΔ_e + c_MΔ_z + hc_M‖e_k‖)
//! (|y + εz|_A ≤ |q̇|_A + √a_M(α‖s‖ + ε‖z‖)), and, s being 1-Lipschitz, ‖w‖ ≤ Δ_e and
//! (Ce + αCz + ε(Mq̇ + Ae))ᵀw ≤ (p₃ᵀζ)Δ_e. So V̇_ε ≤ −ζᵀQ(h)ζ ≤ −q‖ζ‖², q > 0.
//!
//! (d) *Invariance and convergence,* as in [`crate::laws::arimoto::sampled`] (d),
//! with the set {V < V̄₁}, V̄₁ slightly above V̄ (every hypothesis is strict and
//! continuous in V̄: k_e ≥ 0 is not strict as written, but Q(h)'s middle entry is at
//! most Q₀'s, k_e·σ, since every pⱼ and rⱼ is ≥ 0, so Q(h) ≻ 0 forces k_e > 0), no box to stay in (the bounds are global): V_ε ≤ V̂₀ throughout,
//! so V ≤ V̄, and V_ε ≤ c̄‖ζ‖² on the set (each term a product of ‖q̇‖, ‖e‖, ‖z‖ with
//! bounded factors) gives V_ε ≤ V̂₀e^{−qt/c̄}. ∎
//!
//! **What it does not cover.** As for the gravity-compensated law: a velocity
//! differenced from positions, a delay between measuring and applying, a torque the
//! drive does not deliver (the torque condition covers the proportional part only),
//! control_toolbox's sum under jitter; Coulomb friction.
//!
//! **How loose.** As for the gravity-compensated law, μ pairs the largest gain with
//! the least inertia and v̄ puts all of V̄ into the lightest direction; here V̄ also
//! carries the integral's whole build-up ½αΣḡᵢ²/cᵢ (z starts at C⁻¹g(q_d), far from
//! 0). BENCHMARKS.md, "Sampled-data periods", gives the ratio to the simulated limit.

// `!(x < y)` is meant: it is true for a NaN too, which must fail every hypothesis.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::SaturatedPidGains;
use crate::gains::{ln_cosh, max_entry, min_entry};
use crate::laws::Task;
use crate::laws::hold::{self, M3, PIVOT_FLOOR, relative_pivot};
use crate::laws::report::{Condition, SampledData, StabilityReport};

/// What the claim covers and assumes (the report's `sampled_data.covers`).
pub const COVERS: &str = "a digital controller that measures q and q̇ at each update and holds the saturated PID's torque −Ψ_P(q̃_k)q̃_k − K_D q̇_k − K_I ν̂_k until the next (a zero-order hold), every interval between updates at most max_period (jitter below it included), ν̂ the continuous integral of s(q̃) or a rectangular sum of s(q̃_k) updated after the command, or before it with the interval that starts there; from rest at q0 with ν = 0; exactly the plant's viscous friction stated (acting continuously; a plant with less or more is not covered), no Coulomb friction, motors or disturbance; not covered: a velocity differenced from positions, a delay between measuring and applying, an undelivered torque, control_toolbox's sum under jitter (laws::kasac::sampled)";

/// What the claim reads: the gains, the global bounds, the start and the gravity at
/// the target.
#[derive(Debug, Clone, Copy)]
pub struct SampledInputs<'a> {
    pub gains: &'a SaturatedPidGains,
    /// λ̄ ≥ λ_max{M} over every q, kg m².
    pub lambda_max: f64,
    /// λ_min ≤ λ_min{M} over every q, kg m², > 0.
    pub lambda_min: f64,
    /// k_c ≥ ‖Cor(q, x)x‖/‖x‖², kg m².
    pub k_c: f64,
    /// k_g ≥ ‖∂g/∂q‖, N m/rad.
    pub k_g: f64,
    /// e₀ = q0 − q_d, rad.
    pub start_error: &'a [f64],
    /// ḡᵢ ≥ |gᵢ(q_d)|, N m.
    pub gravity_at_target: &'a [f64],
    /// R ≥ U(q0) − U(q_d), J.
    pub potential_rise: f64,
    /// f_M = maxᵢ F_v,i, N m s/rad: the plant's viscous friction, acting continuously
    /// (0 without). With friction `gains.kd` must be the loop's K_D + F_v
    /// ([`crate::laws::hold`], "Viscous friction on the plant").
    pub plant_damping: f64,
}

/// A passing point of the claim.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledPoint {
    /// The longest update interval h this point certifies, s.
    pub period: f64,
    /// α of Kasac's V (20)–(21).
    pub alpha: f64,
    /// ε of V_ε (K2).
    pub epsilon: f64,
    /// V̄ = V̂₀/(1 − κ), J: the level of Kasac's V the state stays under.
    pub level: f64,
    /// v̄, rad/s: the bound of ‖q̇‖ on the set.
    pub velocity_bound: f64,
    /// The least pivot of Q(h)'s LDLᵀ, relative to its largest diagonal entry (> 0).
    pub margin: f64,
}

/// The figures at (α, ε) that do not depend on h.
#[derive(Debug, Clone)]
struct Fixed {
    level: f64,
    velocity_bound: f64,
    q0: M3,
    p: M3,
    hold: hold::HoldBounds,
}

/// η = minᵢ λ_min(Hᵢ), Hᵢ = [[bᵢ − k_g, cᵢ], [cᵢ, αcᵢ]]: det/λ_max (det = αcᵢdᵢ).
fn least_eigenvalue(inputs: &SampledInputs<'_>, alpha: f64, d: &[f64]) -> f64 {
    let g = inputs.gains;
    (0..d.len())
        .map(|i| {
            let (p, c, q) = (g.kp[i] - inputs.k_g, g.ki[i], alpha * g.ki[i]);
            let top = 0.5 * (p + q) + (0.25 * (p - q) * (p - q) + c * c).sqrt();
            alpha * c * d[i] / top
        })
        .fold(f64::INFINITY, f64::min)
}

/// κ/ε at α: √(λ̄/η + (a_M + αλ̄)²/η²), with the dᵢ; None when some dᵢ ≤ 0.
fn kappa_per_epsilon(inputs: &SampledInputs<'_>, alpha: f64) -> Option<(f64, Vec<f64>)> {
    let g = inputs.gains;
    let d: Vec<f64> =
        g.kp.iter()
            .zip(&g.ki)
            .map(|(b, c)| b - inputs.k_g - c / alpha)
            .collect();
    if d.is_empty() || !d.iter().all(|v| *v > 0.0 && v.is_finite()) {
        return None;
    }
    let eta = least_eigenvalue(inputs, alpha, &d);
    let lm = inputs.lambda_max;
    let k = (lm / eta + ((max_entry(&g.kd) + alpha * lm) / eta).powi(2)).sqrt();
    (eta > 0.0 && k.is_finite() && k > 0.0).then_some((k, d))
}

/// V̂₀ of (K3) at (α, ε), rounded up.
fn start_level(inputs: &SampledInputs<'_>, alpha: f64, epsilon: f64) -> f64 {
    let g = inputs.gains;
    let s_m = g.saturation.level();
    let (mut fixed, mut per_alpha, mut per_epsilon) = (inputs.potential_rise, 0.0, 0.0);
    for (i, e) in inputs.start_error.iter().enumerate() {
        let gbar = inputs.gravity_at_target[i];
        fixed += 0.5 * g.kp[i] * e * e
            + g.kp_bar[i] * g.sigma_p * -(-(e * e) / (2.0 * g.sigma_p)).exp_m1();
        per_alpha += g.kd[i] * s_m * s_m * ln_cosh(e / s_m) + 0.5 * gbar * gbar / g.ki[i];
        per_epsilon += g.kd[i] * e.abs() * gbar / g.ki[i];
    }
    // Every term but R is ≥ 0; R may be negative (the start below the target), so the
    // rounding allowance is relative to the terms' magnitudes, not to their sum.
    let total = fixed + alpha * per_alpha + epsilon * per_epsilon;
    let magnitude =
        fixed.abs() + 2.0 * inputs.potential_rise.abs() + alpha * per_alpha + epsilon * per_epsilon;
    (total + 1e-12 * magnitude).next_up()
}

fn fixed(inputs: &SampledInputs<'_>, alpha: f64, epsilon: f64) -> Option<Fixed> {
    let g = inputs.gains;
    let n = g.kp.len();
    let (lambda_max, lambda_min) = (inputs.lambda_max, inputs.lambda_min);
    let positive = |v: &[f64]| v.iter().all(|x| *x > 0.0 && x.is_finite());
    let non_negative = |v: &[f64]| v.iter().all(|x| *x >= 0.0 && x.is_finite());
    if !(n > 0
        && [g.kd.len(), g.ki.len(), g.kp_bar.len()] == [n, n, n]
        && inputs.start_error.len() == n
        && inputs.gravity_at_target.len() == n
        && alpha > 0.0
        && alpha.is_finite()
        && epsilon > 0.0
        && epsilon.is_finite()
        && lambda_min > 0.0
        && lambda_max >= lambda_min
        && lambda_max.is_finite()
        && inputs.k_c >= 0.0
        && inputs.k_c.is_finite()
        && inputs.k_g >= 0.0
        && inputs.k_g.is_finite()
        && inputs.potential_rise.is_finite()
        && inputs.plant_damping >= 0.0
        && inputs.plant_damping.is_finite()
        && g.sigma_p > 0.0
        && g.sigma_p.is_finite()
        && inputs.start_error.iter().all(|e| e.is_finite())
        && non_negative(inputs.gravity_at_target)
        && non_negative(&g.kp_bar)
        && positive(&g.kp)
        && positive(&g.kd)
        && positive(&g.ki))
    {
        return None;
    }
    let (a_min, a_max) = (min_entry(&g.kd), max_entry(&g.kd));
    if !(alpha * lambda_max < a_min) {
        return None;
    }
    let (kpe, d) = kappa_per_epsilon(inputs, alpha)?;
    let kappa = epsilon * kpe;
    if !(kappa < 1.0) {
        return None;
    }
    let start = start_level(inputs, alpha, epsilon);
    if !(start >= 0.0 && start.is_finite()) {
        return None;
    }
    let level = start / (1.0 - kappa);
    let reach: Vec<f64> = d.iter().map(|di| (2.0 * level / di).sqrt()).collect();
    let error_bound = max_entry(&reach);
    let velocity_bound = (2.0
        * level
        * d.iter()
            .map(|di| 1.0 / lambda_min + alpha * alpha / di)
            .fold(0.0, f64::max))
    .sqrt();
    let integral_bound = (2.0
        * level
        * (0..n)
            .map(|i| (g.kp[i] - inputs.k_g) / (alpha * g.ki[i] * d[i]))
            .fold(0.0, f64::max))
    .sqrt();
    let s_m = g.saturation.level();
    let root_n = (n as f64).sqrt();
    let saturated = (root_n * s_m).min(error_bound);
    // σ = minᵢ s(ρᵢ)/ρᵢ (1 at ρᵢ = 0, the limit).
    let slope = reach
        .iter()
        .map(|r| {
            if *r > 0.0 {
                s_m * (r / s_m).tanh() / r
            } else {
                1.0
            }
        })
        .fold(1.0, f64::min);
    if !(slope > 0.0) {
        return None;
    }
    let factor = root_n.min(1.0 / slope);
    let b_min_damping = (0..n)
        .map(|i| alpha * g.kp[i] - g.ki[i])
        .fold(f64::INFINITY, f64::min);
    let k_e = b_min_damping - alpha * factor * inputs.k_g - epsilon * a_max;
    if !(k_e >= 0.0) {
        return None;
    }
    let b_bar_max = (0..n).map(|i| g.kp[i] + g.kp_bar[i]).fold(0.0, f64::max);
    let (c_min, c_max) = (min_entry(&g.ki), max_entry(&g.ki));
    let (sa_min, sa_max) = (a_min.sqrt(), a_max.sqrt());
    let vv = 1.0
        - (alpha * (lambda_max + inputs.k_c * saturated) + epsilon * inputs.k_c * integral_bound)
            / a_min;
    let ve = -0.5 * epsilon * lambda_max / sa_min;
    let ez = -0.5 * epsilon * (inputs.k_g + b_bar_max);
    let q0 = [
        [vv, ve, 0.0],
        [ve, k_e * slope, ez],
        [0.0, ez, epsilon * c_min],
    ];
    let p = [
        [1.0, alpha * sa_max, epsilon * sa_max],
        [1.0 / sa_min, alpha, epsilon],
        [
            epsilon * lambda_max / sa_min,
            c_max + epsilon * a_max,
            alpha * c_max,
        ],
    ];
    let finite = q0
        .iter()
        .flatten()
        .chain(p.iter().flatten())
        .all(|v| v.is_finite())
        && velocity_bound.is_finite()
        && integral_bound.is_finite();
    finite.then_some(Fixed {
        level,
        velocity_bound,
        q0,
        p,
        hold: hold::HoldBounds {
            lambda_min,
            a_min,
            a_max,
            k_c: inputs.k_c,
            velocity_bound,
            k_g: inputs.k_g,
            held_position_gain: b_bar_max + inputs.k_g,
            position_lipschitz: b_bar_max,
            c_max,
            plant_damping: inputs.plant_damping,
            disturbance_position: 0.0,
            disturbance_velocity: 0.0,
        },
    })
}

/// The claim at (α, ε, h): the point when every hypothesis holds.
pub fn check(inputs: &SampledInputs<'_>, alpha: f64, epsilon: f64, h: f64) -> Option<SampledPoint> {
    if !(h > 0.0 && h.is_finite()) {
        return None;
    }
    let f = fixed(inputs, alpha, epsilon)?;
    point(&f, alpha, epsilon, h)
}

fn point(f: &Fixed, alpha: f64, epsilon: f64, h: f64) -> Option<SampledPoint> {
    let q = hold::decay_matrix(&f.q0, &f.p, &f.hold, h)?;
    let margin = relative_pivot(&q, 3);
    (margin > PIVOT_FLOOR && margin.is_finite()).then_some(SampledPoint {
        period: h,
        alpha,
        epsilon,
        level: f.level,
        velocity_bound: f.velocity_bound,
        margin,
    })
}

/// The α grid's points, geometric strictly inside (c_M/(b_m − k_g), a_m/λ̄), the
/// interval outside which dᵢ > 0 or αλ̄ < a_m fails.
const ALPHA_POINTS: usize = 24;
/// The ε grid: geometric from 10⁻⁸ to 0.9 times the ε at which κ = 1.
const EPSILON_POINTS: usize = 12;

/// The longest period the claim certifies, over a fixed grid of α and ε refined
/// twice around the best point; None when no point passes. Deterministic (a fixed
/// grid, no clock): the same inputs give the same point on every machine.
pub fn max_period(inputs: &SampledInputs<'_>) -> Option<SampledPoint> {
    let g = inputs.gains;
    if g.kp.is_empty() || g.kd.is_empty() || g.ki.is_empty() {
        return None;
    }
    let lo = max_entry(&g.ki) / (min_entry(&g.kp) - inputs.k_g);
    let hi = min_entry(&g.kd) / inputs.lambda_max;
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return None;
    }
    let longest = |alpha: f64, epsilon: f64| -> Option<SampledPoint> {
        let f = fixed(inputs, alpha, epsilon)?;
        hold::longest(|h| point(&f, alpha, epsilon, h))
    };
    let mut best: Option<SampledPoint> = None;
    let consider = |p: Option<SampledPoint>, best: &mut Option<SampledPoint>| {
        if let Some(p) = p
            && best.is_none_or(|b| p.period > b.period)
        {
            *best = Some(p);
        }
    };
    for i in 0..ALPHA_POINTS {
        let alpha = lo * (hi / lo).powf((i as f64 + 0.5) / ALPHA_POINTS as f64);
        let Some((k, _)) = kappa_per_epsilon(inputs, alpha) else {
            continue;
        };
        let top = 0.9 / k;
        for j in 0..EPSILON_POINTS {
            let epsilon = top * 1e-8f64.powf(j as f64 / (EPSILON_POINTS - 1) as f64);
            consider(longest(alpha, epsilon), &mut best);
        }
    }
    for _ in 0..2 {
        let Some(b) = best else { break };
        for da in [-0.15, -0.07, 0.07, 0.15] {
            for de in [0.5, 0.8, 1.0, 1.25, 2.0] {
                consider(longest(b.alpha * (1.0 + da), b.epsilon * de), &mut best);
            }
        }
    }
    best
}

/// Why the claim does not apply to `task`'s loop, if it does not.
fn not_applicable(report: &StabilityReport, task: &Task<'_>) -> Option<String> {
    if !report.certified {
        return Some(format!(
            "the continuous-time certificate is withheld ({})",
            report.reasons.join(", ")
        ));
    }
    if task.q_d.is_none() {
        return Some(
            "no target q_d: the claim is for the motion from rest at q0 to q_d".to_string(),
        );
    }
    if task
        .disturbance
        .is_some_and(|d| !d.is_viscous_friction_only())
        || task.motors.is_some()
    {
        return Some("a disturbance or DC motors are not in the sampled-data claim".to_string());
    }
    if task.friction.is_some_and(|f| f.has_coulomb()) {
        return Some(
            "the plant has Coulomb friction, which the sampled-data claim does not cover (viscous friction it does, as damping)".to_string(),
        );
    }
    if task
        .bounds
        .mass_matrix_min_eigenvalue()
        .is_none_or(|l| !(l > 0.0))
    {
        return Some("no positive lower bound λ_min{M} (bounds.lambda_min)".to_string());
    }
    None
}

/// ḡ ≥ |g(q_d)| and R ≥ U(q0) − U(q_d): on a model, interval enclosures at the
/// payload range's ends; on bounds, `gravity_max` and R = Σ|e₀ᵢ|ḡᵢ + ½k_g‖e₀‖².
fn gravity_terms(task: &Task<'_>, q_d: &[f64]) -> Result<(Vec<f64>, f64), String> {
    if let Some(model) = task.model {
        let (rise, gravity) = super::check::proved_terms(model, q_d, task.q0)
            .map_err(|e| format!("the payload model could not be built ({e})"))?;
        return Ok((gravity, rise));
    }
    let Some(gmax) = task.bounds.gravity_torque_max() else {
        return Err("on given bounds the claim needs |g(q_d)|: give robot.bounds.gravity_max (or a model robot)".to_string());
    };
    let e: Vec<f64> = task.q0.iter().zip(q_d).map(|(a, b)| a - b).collect();
    let rise = e.iter().zip(gmax).map(|(e, g)| e.abs() * g).sum::<f64>()
        + 0.5 * task.bounds.gravity_lipschitz() * e.iter().map(|x| x * x).sum::<f64>();
    Ok((gmax.to_vec(), rise.next_up()))
}

/// `stability.sampled_data` for Kasac's law, at the end of its certificate, and the
/// condition `sampled.period_within_certified` when the request gives its
/// controller's rate (as [`crate::laws::arimoto::sampled::push_sampled_data`]).
pub fn push_sampled_data(report: &mut StabilityReport, gains: &SaturatedPidGains, task: &Task<'_>) {
    // The loop's damping K_D + F_v and the plant's f_M ([`hold`], "Viscous friction
    // on the plant").
    let loop_gains = gains.with_friction(task);
    let gains = &loop_gains;
    let plant_damping = task
        .friction
        .filter(|f| f.has_viscous())
        .map_or(0.0, |f| f.viscous.iter().copied().fold(0.0, f64::max));
    let computed = match not_applicable(report, task) {
        Some(reason) => Err(reason),
        None => {
            let q_d = task.q_d.unwrap_or_default();
            gravity_terms(task, q_d).and_then(|(gravity, rise)| {
                let start_error: Vec<f64> = task.q0.iter().zip(q_d).map(|(a, b)| a - b).collect();
                let inputs = SampledInputs {
                    gains,
                    lambda_max: task.bounds.mass_matrix_max_eigenvalue(),
                    lambda_min: task.bounds.mass_matrix_min_eigenvalue().unwrap_or(0.0),
                    k_c: task.bounds.coriolis_bound(),
                    k_g: task.bounds.gravity_lipschitz(),
                    start_error: &start_error,
                    gravity_at_target: &gravity,
                    potential_rise: rise,
                    plant_damping,
                };
                let point = max_period(&inputs).ok_or_else(|| {
                    "no α, ε and period pass the claim's conditions on these bounds (laws::kasac::sampled)".to_string()
                })?;
                let integral = integral_bound(&inputs, &point);
                Ok((point, integral))
            })
        }
    };
    let ok = computed.as_ref().ok();
    report.sampled_data = Some(SampledData {
        max_period: ok.map(|(p, _)| p.period),
        min_rate: ok.and_then(|(p, _)| crate::laws::report::least_certified_rate(p.period)),
        controller_period: task.controller_period,
        alpha: ok.map(|(p, _)| p.alpha),
        epsilon: ok.map(|(p, _)| p.epsilon),
        level: ok.map(|(p, _)| p.level),
        velocity_bound: ok.map(|(p, _)| p.velocity_bound),
        integral_bound: ok.map(|(_, i)| i.clone()),
        covers: COVERS,
        reason: computed.as_ref().err().cloned(),
    });
    if let Some(period) = task.controller_period {
        report.push_condition(Condition::greater(
            "sampled.period_within_certified",
            "gaintune's sampled-data claim (laws::kasac::sampled, issue #31): the certificate with a zero-order hold at the request's controller_rate",
            "max_period > 1/controller_rate: lhs the longest certified interval between updates (0 when none), rhs the request's",
            ok.map_or(0.0, |(p, _)| p.period),
            period,
        ));
        if let Err(reason) = &computed {
            report.notes.push(format!(
                "not certified at controller_rate {} Hz: no sampled-data period is certified ({reason})",
                crate::format::num(1.0 / period)
            ));
        }
    }
}

/// |K_I,i ν̂ᵢ| on the claim's set, N m: cᵢ|zᵢ| ≤ √(2V̄cᵢ(bᵢ − k_g)/(αdᵢ)) (Cauchy–Schwarz
/// in Hᵢ), |cᵢν*ᵢ| = |gᵢ(q_d)| ≤ ḡᵢ, and cᵢh·min(s_M, ρᵢ) for a sum updated before the
/// command.
fn integral_bound(inputs: &SampledInputs<'_>, p: &SampledPoint) -> Vec<f64> {
    let g = inputs.gains;
    let s_m = g.saturation.level();
    (0..g.kp.len())
        .map(|i| {
            let c = g.ki[i];
            let d = g.kp[i] - inputs.k_g - c / p.alpha;
            let z = (2.0 * p.level * c * (g.kp[i] - inputs.k_g) / (p.alpha * d)).sqrt();
            let reach = (2.0 * p.level / d).sqrt();
            (z + inputs.gravity_at_target[i] + c * p.period * s_m.min(reach)).next_up()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gains::Saturation;
    use crate::laws::hold::test_support::{
        exact_limit, held_interval, next_interval, zoh_radius, zoh_radius_with_friction,
    };

    fn gains(kp: &[f64], kd: &[f64], ki: &[f64], s_max: f64) -> SaturatedPidGains {
        SaturatedPidGains {
            kp: kp.to_vec(),
            kp_bar: vec![0.0; kp.len()],
            sigma_p: 0.5,
            saturation: Saturation::new(s_max).expect("valid"),
            kd: kd.to_vec(),
            ki: ki.to_vec(),
        }
    }

    /// One joint of constant inertia m, no gravity or Coriolis term, from the start
    /// error `start`, with the plant's viscous friction `f` (`g.kd` the loop's).
    fn one_joint<'a>(
        g: &'a SaturatedPidGains,
        m: f64,
        start: &'a [f64],
        f: f64,
    ) -> SampledInputs<'a> {
        SampledInputs {
            gains: g,
            lambda_max: m,
            lambda_min: m,
            k_c: 0.0,
            k_g: 0.0,
            start_error: start,
            gravity_at_target: &[0.0],
            potential_rise: 0.0,
            plant_damping: f,
        }
    }

    #[test]
    fn ln_cosh_has_full_relative_precision_at_small_arguments_regression() {
        // Regression (cold review of the Kasac claim): ln cosh x by
        // |x| + ln(1 + e^{−2|x|}) − ln 2 returned 0 at x = 1e-9, so V̂₀ fell below
        // V(0) for a start 1e-6 rad from the target with s_M = 1000. Reference: the
        // series x²/2 − x⁴/12 + x⁶/45 (small x), cosh(x).ln() where it is exact
        // enough, and x − ln 2 at large x.
        let series = |x: f64| x * x / 2.0 - x.powi(4) / 12.0 + x.powi(6) / 45.0;
        for x in [1e-150, 1e-12, 1e-9, -1e-7, 1e-5, 1e-3] {
            let rel = (ln_cosh(x) - series(x)).abs() / series(x);
            assert!(rel < 1e-14, "x = {x}: relative error {rel}");
        }
        for x in [0.7, -2.5, 19.9, 20.0, 20.1, 35.0] {
            let exact = f64::cosh(x).ln();
            assert!((ln_cosh(x) - exact).abs() <= 1e-15 * exact, "x = {x}");
        }
        assert_eq!(ln_cosh(1e3), 1e3 - std::f64::consts::LN_2);
        assert!(ln_cosh(f64::MAX).is_finite());
        assert_eq!(ln_cosh(0.0), 0.0);
    }

    #[test]
    fn the_point_reported_passes_the_check_at_its_own_period_and_shorter_ones() {
        let g = gains(&[300.0, 100.0], &[60.0, 20.0], &[40.0, 10.0], 0.5);
        let e0 = [-0.6, 0.4];
        let gbar = [8.0, 2.0];
        let inputs = SampledInputs {
            gains: &g,
            lambda_max: 0.4,
            lambda_min: 0.02,
            k_c: 0.05,
            k_g: 10.0,
            start_error: &e0,
            gravity_at_target: &gbar,
            potential_rise: 3.0,
            plant_damping: 0.0,
        };
        let p = max_period(&inputs).expect("certified");
        for h in [p.period, 0.5 * p.period, 1e-3 * p.period] {
            assert!(check(&inputs, p.alpha, p.epsilon, h).is_some(), "h = {h}");
        }
        assert!(check(&inputs, p.alpha, p.epsilon, 2.0 * p.period).is_none());
        assert_eq!(max_period(&inputs), Some(p));
    }

    #[test]
    fn the_certified_period_of_a_nearly_linear_joint_is_inside_its_exact_stability_limit() {
        // One joint, constant inertia, no gravity or Coriolis term, s_M = 1000 rad so
        // that s(e) = e to 3·10⁻⁷ on the set: the loop is the linear m q̈ = u_k,
        // u_k = −b e_k − a q̇_k − c ν_k, ν̇ = e, whose exact ZOH discretisation has a
        // spectral radius the test computes independently. At the certified period it
        // must be stable, and its exact limit must lie above.
        for (m, a, b, c, e0) in [
            (0.02, 1.4, 32.8, 9.0, 0.5),
            (1.0, 20.0, 250.0, 60.0, 0.3),
            (0.5, 3.0, 40.0, 2.0, 1.0),
        ] {
            let g = gains(&[b], &[a], &[c], 1000.0);
            let start = [e0];
            let inputs = one_joint(&g, m, &start, 0.0);
            let p = max_period(&inputs).expect("a period is certified");
            let radius = zoh_radius(m, a, b, c, p.period);
            assert!(radius < 1.0, "m {m}: ρ = {radius} at h = {}", p.period);
            let lo = exact_limit(m, a, b, c, p.period);
            assert!(lo > p.period, "limit {lo} vs certified {}", p.period);
            eprintln!(
                "m {m} a {a}: certified {:.3e} s, exact limit {lo:.3e} s, ratio {:.3e}",
                p.period,
                p.period / lo
            );
        }
    }

    #[test]
    fn with_viscous_friction_the_certified_period_is_inside_the_exact_limit_of_the_damped_loop() {
        // m q̈ = u_k − f q̇, s_M = 1000 rad (nearly linear): the claim on the loop's
        // K_D + F_v with f_M = f; the exact ZOH loop at its period must be stable.
        for (m, a, b, c, f) in [(0.02, 1.4, 32.8, 9.0, 0.5), (1.0, 20.0, 250.0, 60.0, 30.0)] {
            let g = gains(&[b], &[a + f], &[c], 1000.0);
            let inputs = one_joint(&g, m, &[0.4], f);
            let p = max_period(&inputs).expect("a period is certified");
            let radius = zoh_radius_with_friction(m, a, b, c, f, p.period);
            assert!(
                radius < 1.0,
                "m {m} f {f}: ρ = {radius} at h = {}",
                p.period
            );
        }
    }

    /// A pendulum I q̈ + mgl·sin q + f q̇ = u_k under Kasac's law held at the
    /// certified period, integrated here (RK4, 16 steps an interval; not the
    /// project's simulator) for every integral variant of the claim, with equal and
    /// jittered intervals: returns the largest V_ε(t)/V_ε(0) − 1 and V(t)/V̄ seen, and
    /// V(0)/V̄. V and U are the claim's (Kasac (20)–(21), (K2)) on the loop's K_D + f.
    fn held_pendulum(
        (inertia, mgl, f): (f64, f64, f64),
        g: &SaturatedPidGains,
        (q_d, q0): (f64, f64),
        p: &SampledPoint,
        variant: u8,
        jitter: bool,
    ) -> (f64, f64, f64) {
        let (a, b, c) = (g.kd[0], g.kp[0], g.ki[0]);
        let loop_a = a + f;
        let s = |x: f64| g.saturation.eval(x);
        let grav = |q: f64| mgl * q.sin();
        let nu_star = -grav(q_d) / c;
        let (alpha, eps) = (p.alpha, p.epsilon);
        let s_m = g.saturation.level();
        let v_of = |q: f64, v: f64, nu: f64| {
            let (e, z) = (q - q_d, nu - nu_star);
            let v1 = 0.5 * inertia * v * v
                + alpha * s(e) * inertia * v
                + alpha * loop_a * s_m * s_m * ln_cosh(e / s_m);
            let potential = -mgl * q.cos() + mgl * q_d.cos() - e * grav(q_d);
            let v2 = 0.5 * b * e * e + potential + e * c * z + 0.5 * alpha * c * z * z;
            (v1 + v2, z * inertia * v + z * loop_a * e)
        };
        let mut x = (q0, 0.0, 0.0);
        let (v0, u0) = v_of(x.0, x.1, x.2);
        let start = v0 + eps * u0;
        let (mut rise, mut top) = (0.0f64, v0 / p.level);
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut t = 0.0;
        while t < 4.0 {
            let tau = next_interval(&mut seed, p.period, jitter);
            let (q, nu) = (x.0, x.2);
            let e_k = q - q_d;
            let held_integral = if variant == 3 { nu + tau * s(e_k) } else { nu };
            let u = -b * e_k - a * x.1 - c * held_integral;
            // ν̇: the continuous integral s(e) in (i), the held s(e_k) in (ii), (iii).
            let rhs = |q: f64, v: f64| {
                let nu_rate = if variant == 1 { s(q - q_d) } else { s(e_k) };
                (v, (u - grav(q) - f * v) / inertia, nu_rate)
            };
            held_interval(&mut x, tau, rhs, |q, v, nu| {
                let (vv, uu) = v_of(q, v, nu);
                rise = rise.max((vv + eps * uu) / start - 1.0);
                top = top.max(vv / p.level);
            });
            t += tau;
        }
        (rise, top, v0 / p.level)
    }

    #[test]
    fn a_held_pendulum_keeps_the_claims_lyapunov_function_non_increasing() {
        // The claim's own conclusions, on a plant integrated here: V_ε never rises
        // (up to the integrator's error) and V stays under the reported level V̄, for
        // the integrals (i)–(iii), equal and jittered intervals, with and without
        // viscous friction, s_M from 0.3 rad to 1000 rad, a start 10⁻⁶ rad from the
        // target (the ln cosh regression: V(0) was 1.285·V̄ there; with the old
        // ln cosh this test fails) and far ones. Its power on the period: it fails at
        // 15 times the certified one (V_ε rises by 3 %), not at 5 times: the claim
        // is that conservative (BENCHMARKS.md, "Sampled-data periods").
        let (inertia, mgl) = (0.5, 4.905);
        for (s_max, q_d, q0, f) in [
            (1000.0, 0.0, 1e-6, 0.0),
            (0.3, 0.8, -1.0, 0.0),
            (0.3, 0.8, -1.0, 3.0),
            (1.0, -0.5, 2.5, 0.0),
            (1000.0, 0.4, -0.6, 1.0),
        ] {
            let g = gains(&[30.0], &[5.0], &[10.0], s_max);
            let loop_g = SaturatedPidGains {
                kd: vec![5.0 + f],
                ..g.clone()
            };
            let start = [q0 - q_d];
            let gbar = [(mgl * f64::sin(q_d)).abs()];
            let inputs = SampledInputs {
                gains: &loop_g,
                lambda_max: inertia,
                lambda_min: inertia,
                k_c: 0.0,
                k_g: mgl,
                start_error: &start,
                gravity_at_target: &gbar,
                potential_rise: (mgl * (q_d.cos() - q0.cos())).next_up(),
                plant_damping: f,
            };
            let p = max_period(&inputs).expect("a period");
            for variant in [1, 2, 3] {
                for jitter in [false, true] {
                    let (rise, top, first) =
                        held_pendulum((inertia, mgl, f), &g, (q_d, q0), &p, variant, jitter);
                    let case = format!(
                        "s_M {s_max} q_d {q_d} q0 {q0} f {f} ({variant}) jitter {jitter}: h {:.3e}",
                        p.period
                    );
                    assert!(first <= 1.0, "{case}: V(0) = {first}·V̄");
                    assert!(top <= 1.0, "{case}: V reached {top}·V̄");
                    assert!(rise <= 1e-9, "{case}: V_ε rose by {rise} of V_ε(0)");
                }
            }
        }
    }

    #[test]
    fn a_longer_integral_build_up_shortens_the_period() {
        // V̂₀ carries ½αΣḡᵢ²/cᵢ: more gravity to integrate at the target, a larger
        // set, a shorter period (the claim is monotone in its level).
        let g = gains(&[300.0, 100.0], &[60.0, 20.0], &[40.0, 10.0], 0.5);
        let e0 = [-0.6, 0.4];
        let light = [1.0, 0.5];
        let heavy = [20.0, 8.0];
        let base = SampledInputs {
            gains: &g,
            lambda_max: 0.4,
            lambda_min: 0.02,
            k_c: 0.05,
            k_g: 10.0,
            start_error: &e0,
            gravity_at_target: &light,
            potential_rise: 3.0,
            plant_damping: 0.0,
        };
        let short = max_period(&SampledInputs {
            gravity_at_target: &heavy,
            ..base
        })
        .expect("certified");
        let long = max_period(&base).expect("certified");
        assert!(short.period < long.period, "{short:?} vs {long:?}");
        assert!(short.level > long.level);
    }

    #[test]
    fn non_finite_or_impossible_inputs_certify_nothing() {
        let g = gains(&[100.0], &[10.0], &[5.0], 0.5);
        let e0 = [0.5];
        let gbar = [1.0];
        let base = SampledInputs {
            gains: &g,
            lambda_max: 0.5,
            lambda_min: 0.5,
            k_c: 0.0,
            k_g: 1.0,
            start_error: &e0,
            gravity_at_target: &gbar,
            potential_rise: 0.5,
            plant_damping: 0.0,
        };
        assert!(max_period(&base).is_some());
        for bad in [
            SampledInputs {
                lambda_min: 0.0,
                ..base
            },
            SampledInputs {
                lambda_min: f64::NAN,
                ..base
            },
            SampledInputs {
                k_c: f64::INFINITY,
                ..base
            },
            SampledInputs {
                potential_rise: f64::NAN,
                plant_damping: 0.0,
                ..base
            },
            // K_P at or below k_g: no dᵢ > 0.
            SampledInputs { k_g: 100.0, ..base },
        ] {
            assert_eq!(max_period(&bad), None);
        }
        let nan_start = [f64::NAN];
        assert_eq!(
            max_period(&SampledInputs {
                start_error: &nan_start,
                ..base
            }),
            None
        );
        let zero_ki = gains(&[100.0], &[10.0], &[0.0], 0.5);
        assert_eq!(
            max_period(&SampledInputs {
                gains: &zero_ki,
                ..base
            }),
            None
        );
    }
}
