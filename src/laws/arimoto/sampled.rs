//! # The sampled-data certificate (issue #31, part 1): the longest control period
//!
//! **Setting.** PD or PID with exact gravity compensation, no Coulomb friction,
//! motors or other disturbance (the plant's viscous friction F_v, exactly as stated,
//! is in the claim as damping: the held torque (S1) keeps the controller's K_D, the
//! plant adds −F_vθ̇ between updates, and the proof below runs with A the loop's
//! K_D + F_v as [`crate::laws::hold`], "Viscous friction on the plant", adapts it),
//! revolute joints, from rest at q0 with a zero integral; the
//! notation of the parent module (A = K_D, B = K_P, C = K_I diagonal and positive,
//! e = θ − θ₀ with θ₀ = q_d, M = R(θ), W of (29); for the PD C = 0 and there is no
//! ξ). A digital controller measures θ and θ̇ at update instants
//! t₀ = 0 < t₁ < t₂ < … whose intervals are all at most h, and holds between them
//! (a zero-order hold) the whole torque, its gravity term included:
//!
//! ```text
//! u_k = g(θ_k) − Aθ̇_k − Be_k − Cξ̂_k,                                            (S1)
//! ```
//!
//! where ξ̂_k is one of: (i) the continuous ∫₀^{t_k} e dt (what `simulate` with
//! `controller_rate` integrates); (ii) the rectangular sum Σ_{j<k}(t_{j+1} − t_j)e_j,
//! updated after the command; (iii) that sum with (t_{k+1} − t_k)e_k added before
//! the command (the interval that starts at the update). control_toolbox's PID (its
//! pid.cpp) adds dt·e to its i_term after forming the command, dt the interval that
//! ends at the update: with equal intervals that is (ii) (up to its first update);
//! under jitter it is neither and is not covered.
//! Between updates the plant is Mθ̈ + Cor(θ, θ̇)θ̇ + g(θ) = u_k (+ F_vθ̇ on the left
//! with friction), Cor the Christoffel matrix.
//!
//! **Why a new Lyapunov function.** The PID's Ẇ of (29) is negative only in (θ̇, e)
//! and its convergence is LaSalle's, which a hold does not inherit: the hold's error
//! has a part in ξ (through θ̈) that nothing in Ẇ dominates. The proof uses
//!
//! ```text
//! V = W + ε·U,   U = ξᵀMθ̇ + ξᵀAe + ½ξᵀBξ,   ε ≥ 0,                              (S2)
//! ```
//!
//! whose U is chosen so that its derivative has −ξᵀCξ and no cross term of ξ with θ̇
//! or e (the −ξᵀAθ̇ and −ξᵀBe of ξᵀMθ̈ cancel against d(ξᵀAe)/dt and d(½ξᵀBξ)/dt);
//! for the PD, ε = 0 and V = W with C = 0, which is strict already. Velocities are
//! measured in the A-norm |x|_A = √(xᵀAx), so the hold's main error, the damping
//! term A(θ̇_k − θ̇), is compared with Ẇ's −θ̇ᵀAθ̇ in one metric.
//!
//! **Bounds.** On a set D of configurations (the motion's box 𝔅 of [`super::region`],
//! or every θ for bounds over the full turn): λ_min·I ⪯ M ⪯ λ̄·I; ‖Σᵢxᵢ∂M/∂θᵢ‖₂ ≤
//! k_m‖x‖; ‖Cor(θ, x)x‖ ≤ k_c‖x‖²; ‖∂g/∂θ‖₂ ≤ k_g; all proved by the certificate's own
//! search over D. a_m, a_M are the least and largest aᵢ, likewise b_m, b_M, c_m, c_M;
//! μ = a_M/λ_min ≥ ‖A^½M⁻¹A^½‖ and r = √(a_M/a_m).
//!
//! **Claim.** Let α > 0 and ε ≥ 0 with dᵢ = bᵢ − cᵢ/α − α²λ̄ > 0 for every i
//! (βᵢ = bᵢ − α²λ̄), and
//!
//! ```text
//! κ = ε·max(2λ̄/b_m, 2(a_M + αλ̄)²/(b_m·minᵢdᵢ)) < 1,    W̄ = W₀/(1 − κ),  W₀ = ½e₀ᵀBe₀,
//! E = √(2W̄/minᵢdᵢ),  ρᵢ = √(2W̄/dᵢ),  v̄ = √(2W̄·maxᵢ(1/λ_min + α²/dᵢ)),
//! ξ̄ = √(2W̄·maxᵢ βᵢ/(αcᵢdᵢ))   (0 for the PD),
//! ```
//!
//! and, when D is a box, ρᵢ < gᵢ (q_d's distance to its nearer face on joint i). In
//! the coordinates ζ = (|θ̇|_A, ‖e‖, ‖ξ‖) let
//!
//! ```text
//! Q₀ = [[1 − (αλ̄ + ½αk_mE + ½εk_mξ̄)/a_m,  −½(α√a_M + ελ̄/√a_m),  0  ],
//!       [ ·,                                minᵢ(αbᵢ − cᵢ) − εa_M,   0  ],
//!       [ 0,                                0,                       εc_m]],
//! N  = [[r·k_c v̄/λ_min,  √a_M·k_g/λ_min,  0], [1/√a_m, 0, 0], [0, 1, 0]],
//! G  = [[μ + r·k_c v̄/λ_min,  √a_M(b_M + hc_M)/λ_min,  √a_M·c_M/λ_min], [1/√a_m, 0, 0], [0, 1, 0]],
//! Γ  = (∫₀ʰ e^{Ns} ds)·G,    Ψ = (I − Γ)⁻¹Γ,
//! p₁ = (1, α√a_M, ε√a_M),   p₂ = (1/√a_m, α, ε),   p₃ = (ελ̄/√a_m, c_M + εa_M, αc_M + εb_M),
//! r₁ = Ψᵀ(1, 0, 0),  r₂ = Ψᵀ(0, k_g + b_M + hc_M, c_M) + hc_M·(0, 1, 0),  r₃ = Ψᵀ(0, 1, 0),
//! Q(h) = Q₀ − ½Σⱼ(pⱼrⱼᵀ + rⱼpⱼᵀ)
//! ```
//!
//! (for the PD, the leading 2×2 blocks: its ξ rows and columns are zero). If the
//! spectral radius of Γ is below 1 and Q(h) ≻ 0, then from rest at q0 with a zero
//! integral, for every update sequence with intervals ≤ h and each integral (i)–(iii),
//! the state stays in D with V ≤ W₀, hence W ≤ W̄ ((a): V ≥ (1 − κ)W needs θ ∈ D),
//! within |θᵢ − q_d,i| ≤ ρᵢ, and converges exponentially to the target.
//!
//! **Proof.** (a) *V against W.* For θ ∈ D, with z = θ̇ + αe, minimising W over ξ
//! (at ξ = −e/α) gives W ≥ ½zᵀMz + ½Σᵢdᵢeᵢ² ≥ ½zᵀMz + ½minᵢdᵢ‖e‖² (`region`'s (a)).
//! With θ̇ = z − αe, U = ξᵀMz + ξᵀ(A − αM)e + ½ξᵀBξ; |ξᵀMz| ≤ √λ̄‖ξ‖√(zᵀMz) ≤
//! ¼b_m‖ξ‖² + (λ̄/b_m)zᵀMz, ‖A − αM‖ ≤ a_M + αλ̄ gives |ξᵀ(A − αM)e| ≤ ¼b_m‖ξ‖² +
//! ((a_M + αλ̄)²/b_m)‖e‖², and ½ξᵀBξ ≥ ½b_m‖ξ‖²; so U ≥ −(κ/ε)W and
//! V ≥ (1 − κ)W ≥ 0. Hence V ≤ W₀ gives W ≤ W̄. From W ≥ Σᵢ½yᵢᵀHᵢyᵢ, yᵢ = (zᵢ, eᵢ, ξᵢ),
//! Hᵢ = diag(λ_min, [[βᵢ, cᵢ], [cᵢ, αcᵢ]]) ≻ 0 (`region`, "The torque on the set"),
//! Cauchy–Schwarz in each Hᵢ's inner product with ℓ = (0, 1, 0), (1, −α, 0) and
//! (0, 0, 1) (ℓᵀHᵢ⁻¹ℓ = 1/dᵢ, 1/λ_min + α²/dᵢ, βᵢ/(αcᵢdᵢ)) gives |eᵢ| ≤ ρᵢ,
//! ‖e‖ ≤ E, ‖θ̇‖ ≤ v̄ and ‖ξ‖ ≤ ξ̄ on {θ ∈ D, W ≤ W̄} (summing over i for the norms:
//! Σᵢ(ℓᵀyᵢ)² ≤ maxᵢ(ℓᵀHᵢ⁻¹ℓ)·Σᵢyᵢᵀ Hᵢyᵢ ≤ maxᵢ(ℓᵀHᵢ⁻¹ℓ)·2W). At the start V = W = W₀.
//!
//! (b) *The continuous part.* Write u_k = u(x(t)) + δ(t), u(x) = g(θ) − Aθ̇ − Be − Cξ
//! the law at the current state, and ξ̇ = e + w (w = 0 in (i), e_k − e in (ii), (iii)).
//! Then Mθ̈ = −Corθ̇ − Aθ̇ − Be − Cξ + δ. With (Ṁ − Cor)θ̇ = ∂T/∂θ (Euler–Lagrange) and
//! xᵀ∂T/∂θ = ½θ̇ᵀ(Σᵢxᵢ∂M/∂θᵢ)θ̇, W of (29) and U have, exactly,
//!
//! ```text
//! Ẇ = −θ̇ᵀ(A − αM)θ̇ + αeᵀ∂T/∂θ − eᵀ(αB − C)e − αeᵀAθ̇ + (θ̇ + αe)ᵀδ + (Ce + αCξ)ᵀw,
//! U̇ = eᵀMθ̇ + eᵀAe + ξᵀ∂T/∂θ − ξᵀCξ + ξᵀδ + (Mθ̇ + Ae + Bξ)ᵀw
//! ```
//!
//! (the first is Arimoto–Miyazaki (30) re-derived with δ and w; its printed sign of
//! the ∂T/∂θ term does not matter under the norm bound). With ‖θ̇‖ ≤ |θ̇|_A/√a_m,
//! θ̇ᵀMθ̇ ≤ (λ̄/a_m)|θ̇|²_A, |xᵀAθ̇| ≤ √a_M‖x‖|θ̇|_A, |eᵀ∂T/∂θ| ≤ ½k_mE‖θ̇‖²,
//! |ξᵀ∂T/∂θ| ≤ ½k_mξ̄‖θ̇‖² and the norms of B, C and M, the terms without δ and w are
//! at most −ζᵀQ₀ζ.
//!
//! (c) *The hold's error.* Fix an interval [t_k, t_{k+1}), t in it, the state in the
//! set on [t_k, t], and let Δ(s) = (|θ̇(s) − θ̇_k|_A, ‖e(s) − e_k‖, ‖ξ(s) − ξ_k‖),
//! ζ_k = ζ(t_k). Then D⁺Δ_e ≤ ‖θ̇‖ ≤ (ζ_k,v + Δ_v)/√a_m, D⁺Δ_ξ ≤ ‖ξ̇‖ ≤ ζ_k,e + Δ_e, and
//! D⁺Δ_v ≤ |θ̈|_A = ‖A^½M⁻¹(g(θ_k) − g(θ) − Aθ̇_k − Be_k − Cξ̂_k − Corθ̇)‖ with
//! ‖A^½M⁻¹A^½‖ ≤ μ, ‖A^½M⁻¹‖ ≤ √a_M/λ_min, ‖g(θ_k) − g(θ)‖ ≤ k_gΔ_e (the segment
//! lies in D: a box is convex), ξ̂_k = ξ_k + σe_k with 0 ≤ σ ≤ h, and ‖Corθ̇‖ ≤
//! k_c v̄‖θ̇‖: so D⁺Δ ≤ NΔ + Gζ_k with Δ(t_k) = 0. N ≥ 0 entrywise, so the comparison
//! lemma gives Δ(τ) ≤ (∫₀^τ e^{Ns}ds)Gζ_k ≤ Γζ_k (τ = t − t_k ≤ h; the integral is
//! entrywise non-decreasing in τ). Componentwise ζ_k ≤ ζ(t) + Δ(t), so
//! (I − Γ)Δ ≤ Γζ(t); with ρ(Γ) < 1, (I − Γ)⁻¹ = ΣΓʲ ≥ 0 and Δ ≤ Ψζ(t). Then
//! (θ̇ + αe + εξ)ᵀδ ≤ (p₁ᵀζ)Δ_v + (p₂ᵀζ)((k_g + b_M)Δ_e + c_MΔ_ξ + hc_M‖e_k‖) (the A
//! part of δ in the A-norm, the rest in the Euclidean norm; ‖e_k‖ ≤ ζ_e + Δ_e) and
//! the w terms are at most (p₃ᵀζ)Δ_e: with Δ ≤ Ψζ, V̇ ≤ −ζᵀQ(h)ζ ≤ −q‖ζ‖²,
//! q = λ_min(Q(h)) > 0.
//!
//! (d) *Invariance and convergence.* The hypotheses are strict and continuous in W̄,
//! so they hold with some W̄₁ > W̄ for W̄; let S₁ = {θ ∈ D, W < W̄₁}. The state starts
//! in S₁. If it left S₁, first at t*, then on [0, t*) V̇ ≤ 0 by (c) (V is continuous
//! and piecewise C¹), so V(t*) ≤ W₀, W(t*) ≤ W̄ < W̄₁ and |θᵢ − q_d,i| ≤ ρᵢ < gᵢ by (a):
//! x(t*) ∈ S₁ with θ(t*) inside D, and the state stays in S₁ a while longer, a
//! contradiction. So V ≤ W₀ throughout and V̇ ≤ −q‖ζ‖²; on the set V ≤ c̄‖ζ‖² (each
//! term of V is a product of ‖θ̇‖ ≤ ζ_v/√a_m, ‖e‖, ‖ξ‖ with the bounds above), so
//! V ≤ W₀e^{−qt/c̄}, and with (a) (θ̇, e, ξ) → 0 exponentially. ∎
//!
//! **What it does not cover.** A velocity differenced from positions (a further
//! delay), a computation delay between measuring and applying, a torque the drive
//! does not deliver (the certificate's own torque assumption, checked on the
//! simulated run), control_toolbox's integral under jitter or when its first update
//! adds dt·e₀ with a dt other than the first interval. Jitter is covered for (i)–(iii):
//! any intervals ≤ h. (A cold review found the jitter gap of control_toolbox's sum;
//! it could not falsify the claim in ~600 exact linear cases and on planar 2R arms
//! from 200 states on {V = W₀} each, with jitter and every variant.)
//!
//! **How loose.** Every bound is a norm over D and the set: v̄ lets all of W̄ go into
//! the lightest direction, and μ pairs the largest gain with the least inertia. On a
//! real arm both cost orders of magnitude against the period at which the simulated
//! loop loses stability (BENCHMARKS.md, "Sampled-data periods"). [`max_period`]
//! searches α and ε for the largest h; the search is not the proof: the reported h
//! passed [`check`] at its own (α, ε), as a request's period does.

// `!(x < y)` is meant: it is true for a NaN too, which must fail every hypothesis.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::gains::min_entry;
use crate::laws::Task;
use crate::laws::report::{Condition, SampledData, StabilityReport};

use super::GravityCompensatedGains;
use crate::laws::hold::{self, M3, PIVOT_FLOOR, relative_pivot};

/// What the claim covers and assumes (the report's `sampled_data.covers`).
pub const COVERS: &str = "a digital controller that measures q and q̇ at each update and holds the whole torque ĝ(q_k) − K_D q̇_k − K_P e_k − K_I ξ̂_k until the next (a zero-order hold, the gravity term included), every interval between updates at most max_period (jitter below it included), ξ̂ the continuous integral or a rectangular sum updated after the command, or before it with the interval that starts there (with equal intervals, control_toolbox's i_term, updated after the command, is the first); exact gravity compensation, exactly the plant's viscous friction stated (acting continuously; a plant with less or more is not covered), no Coulomb friction, motors or other disturbance; not covered: a velocity differenced from positions, a delay between measuring and applying, an undelivered torque, control_toolbox's sum under jitter (laws::arimoto::sampled)";

/// Why the claim does not apply to `task`'s loop, if it does not.
fn not_applicable(report: &StabilityReport, task: &Task<'_>) -> Option<String> {
    if !report.conditions_hold {
        return Some("the continuous-time conditions do not all hold".to_string());
    }
    // Whatever withholds the continuous certificate (sampled or unproved recorded
    // bounds, a prismatic joint, bounds over the joint limits, a payload range the
    // compensation does not know, Coulomb friction, ...) withholds the sampled one,
    // which assumes all of it.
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
    // The plant's viscous friction alone is in the claim, as damping (hold's doc).
    if task
        .disturbance
        .is_some_and(|d| !d.is_viscous_friction_only())
    {
        return Some("the certificate is under a disturbance (a bias, payload error or range, or the user's k₁, k₂); the sampled-data claim assumes exact gravity compensation".to_string());
    }
    if task.motors.is_some() {
        return Some(
            "DC motors between the command and the joints are not in the sampled-data claim"
                .to_string(),
        );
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
    if task.bounds.inertia_derivative_bound().is_none() {
        return Some("no bound k_m of ∂M/∂q (bounds.k_m)".to_string());
    }
    None
}

/// The sampled-data certificate of a gravity-compensated law at the end of its
/// certificate ([`crate::laws::Controller::complete`]): `stability.sampled_data` with
/// the longest period [`max_period`] certifies for `task`, and, when the request gives
/// its controller's rate, the condition `sampled.period_within_certified` (the claim
/// at the certified period covers every shorter interval).
pub fn push_sampled_data(
    report: &mut StabilityReport,
    gains: &GravityCompensatedGains,
    integral: bool,
    task: &Task<'_>,
) {
    use crate::model::bounds::BoundsDomain;
    // The loop's damping K_D + F_v and the plant's f_M ([`hold`], "Viscous friction
    // on the plant").
    let viscous = task
        .friction
        .filter(|f| f.has_viscous())
        .map_or(&[][..], |f| f.viscous.as_slice());
    let loop_gains = super::region::with_viscous_damping(gains, viscous);
    let plant_damping = viscous.iter().copied().fold(0.0, f64::max);
    let gains = &loop_gains;
    let point = match not_applicable(report, task) {
        Some(reason) => Err(reason),
        None => {
            let q_d = task.q_d.unwrap_or_default();
            let near = task
                .model
                .filter(|m| m.detail.domain_kind == BoundsDomain::Motion)
                .map(|m| super::region::RegionGeometry::new(&m.detail.domain, q_d).near);
            let inputs = SampledInputs {
                gains,
                integral,
                lambda_max: task.bounds.mass_matrix_max_eigenvalue(),
                lambda_min: task.bounds.mass_matrix_min_eigenvalue().unwrap_or(0.0),
                k_m: task
                    .bounds
                    .inertia_derivative_bound()
                    .unwrap_or(f64::INFINITY),
                k_c: task.bounds.coriolis_bound(),
                k_g: task.bounds.gravity_lipschitz(),
                start_level: super::region::start_level(gains, task.q0, q_d),
                near: near.as_deref(),
                plant_damping,
            };
            max_period(&inputs).ok_or_else(|| {
                "no α, ε and period pass the claim's conditions on these bounds (laws::arimoto::sampled)".to_string()
            })
        }
    };
    let ok = point.as_ref().ok();
    // The integral term on the sampled loop's set (review of issue #31, W2): the set
    // is {θ ∈ D, W ≤ W̄} at the claim's own α, so the region's bound
    // √(2W̄·cᵢβᵢ/(α·dᵢ)) of ξ there, plus cᵢ·h·ρᵢ for an integral updated before the
    // command (ξ̂_k = ξ_k + σe_k, σ ≤ h, |eᵢ| ≤ ρᵢ = √(2W̄/dᵢ)).
    let integral_bound = ok.filter(|_| integral).map(|p| {
        let lambda_max = task.bounds.mass_matrix_max_eigenvalue();
        let d = super::region::curvatures(gains, lambda_max, p.alpha);
        super::region::pid_integral_bound(gains, lambda_max, p.alpha, p.level)
            .iter()
            .zip(&gains.ki)
            .zip(&d)
            .map(|((v, c), d)| {
                let reach = if *d > 0.0 {
                    (2.0 * p.level / d).sqrt()
                } else {
                    f64::INFINITY
                };
                (v + c * p.period * reach).next_up()
            })
            .collect()
    });
    report.sampled_data = Some(SampledData {
        max_period: ok.map(|p| p.period),
        min_rate: ok.map(|p| 1.0 / p.period),
        controller_period: task.controller_period,
        alpha: ok.map(|p| p.alpha),
        epsilon: ok.map(|p| p.epsilon),
        level: ok.map(|p| p.level),
        velocity_bound: ok.map(|p| p.velocity_bound),
        integral_bound,
        covers: COVERS,
        reason: point.as_ref().err().cloned(),
    });
    if let Some(period) = task.controller_period {
        report.push_condition(Condition::greater(
            "sampled.period_within_certified",
            "gaintune's sampled-data claim (laws::arimoto::sampled, issue #31): the certificate with a zero-order hold at the request's controller_rate",
            "max_period > 1/controller_rate: lhs the longest certified interval between updates (0 when none), rhs the request's",
            ok.map_or(0.0, |p| p.period),
            period,
        ));
        if let Err(reason) = &point {
            report.notes.push(format!(
                "not certified at controller_rate {} Hz: no sampled-data period is certified ({reason})",
                crate::format::num(1.0 / period)
            ));
        }
    }
}

/// What the claim reads: the gains, the bounds over D and the start.
#[derive(Debug, Clone, Copy)]
pub struct SampledInputs<'a> {
    /// The law's gains A = K_D, B = K_P, C = K_I (C ignored for the PD).
    pub gains: &'a GravityCompensatedGains,
    /// PID (true) or PD (false: C = 0, no integral state).
    pub integral: bool,
    /// λ̄ ≥ λ_max{M} over D, kg m².
    pub lambda_max: f64,
    /// λ_min ≤ λ_min{M} over D, kg m², > 0.
    pub lambda_min: f64,
    /// k_m ≥ ‖Σᵢxᵢ∂M/∂θᵢ‖/‖x‖ over D, kg m²/rad.
    pub k_m: f64,
    /// k_c ≥ ‖Cor(θ, x)x‖/‖x‖² over D, kg m².
    pub k_c: f64,
    /// k_g ≥ ‖∂g/∂θ‖ over D, N m/rad.
    pub k_g: f64,
    /// W₀ = ½e₀ᵀBe₀, J.
    pub start_level: f64,
    /// Per joint, the distance from q_d to D's nearer face, rad (None: D is every θ).
    pub near: Option<&'a [f64]>,
    /// f_M = maxᵢ F_v,i, N m s/rad: the plant's viscous friction, acting continuously
    /// (0 without). With friction `gains.kd` must be the loop's K_D + F_v
    /// ([`crate::laws::hold`], "Viscous friction on the plant").
    pub plant_damping: f64,
}

/// A passing point of the claim: its free parameters and what they give.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledPoint {
    /// The longest update interval h this point certifies, s.
    pub period: f64,
    /// α of W (29).
    pub alpha: f64,
    /// ε of V (S2) (0 for the PD).
    pub epsilon: f64,
    /// W̄ = W₀/(1 − κ), J: the level of W the state stays under.
    pub level: f64,
    /// v̄, rad/s: the bound of ‖θ̇‖ on the set.
    pub velocity_bound: f64,
    /// ξ̄, rad s: the bound of ‖ξ‖ on the set (0 for the PD).
    pub integral_bound: f64,
    /// The least pivot of Q(h)'s LDLᵀ, relative to its largest diagonal entry (> 0).
    pub margin: f64,
}

fn max_entry(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// The figures at (α, ε) that do not depend on h.
#[derive(Debug, Clone, Copy)]
struct Fixed {
    alpha: f64,
    epsilon: f64,
    level: f64,
    velocity_bound: f64,
    integral_bound: f64,
    q0: M3,
    p: [[f64; 3]; 3],
    a_min: f64,
    a_max: f64,
    b_max: f64,
    c_max: f64,
}

/// κ/ε of the claim at α: max(2λ̄/b_m, 2(a_M + αλ̄)²/(b_m·minᵢdᵢ)); None when some
/// dᵢ ≤ 0.
fn kappa_per_epsilon(inputs: &SampledInputs<'_>, alpha: f64) -> Option<f64> {
    let g = inputs.gains;
    let d_min = curvatures(inputs, alpha)?
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let b_min = min_entry(&g.kp);
    let a_max = max_entry(&g.kd);
    let lm = inputs.lambda_max;
    let k = (2.0 * lm / b_min).max(2.0 * (a_max + alpha * lm).powi(2) / (b_min * d_min));
    (k.is_finite() && k > 0.0).then_some(k)
}

/// dᵢ = bᵢ − cᵢ/α − α²λ̄ (the PD: bᵢ − α²λ̄), when every one is positive.
fn curvatures(inputs: &SampledInputs<'_>, alpha: f64) -> Option<Vec<f64>> {
    let g = inputs.gains;
    let mut d = Vec::with_capacity(g.kp.len());
    for i in 0..g.kp.len() {
        let beta = g.kp[i] - alpha * alpha * inputs.lambda_max;
        let c = if inputs.integral { g.ki[i] } else { 0.0 };
        let di = beta - c / alpha;
        if !(di > 0.0 && di.is_finite()) {
            return None;
        }
        d.push(di);
    }
    (!d.is_empty()).then_some(d)
}

fn fixed(inputs: &SampledInputs<'_>, alpha: f64, epsilon: f64) -> Option<Fixed> {
    let g = inputs.gains;
    let n = g.kp.len();
    let (lambda_max, lambda_min) = (inputs.lambda_max, inputs.lambda_min);
    let shapes = g.kd.len() == n && (!inputs.integral || g.ki.len() == n);
    let positive = |v: &[f64]| v.iter().all(|x| *x > 0.0 && x.is_finite());
    if !(shapes
        && alpha > 0.0
        && alpha.is_finite()
        && epsilon >= 0.0
        && epsilon.is_finite()
        && lambda_min > 0.0
        && lambda_max >= lambda_min
        && lambda_max.is_finite()
        && inputs.k_m >= 0.0
        && inputs.k_c >= 0.0
        && inputs.k_g >= 0.0
        && inputs.plant_damping >= 0.0
        && inputs.plant_damping.is_finite()
        && inputs.start_level >= 0.0
        && positive(&g.kp)
        && positive(&g.kd)
        && (!inputs.integral || positive(&g.ki)))
    {
        return None;
    }
    let epsilon = if inputs.integral { epsilon } else { 0.0 };
    let d = curvatures(inputs, alpha)?;
    let kappa = epsilon * kappa_per_epsilon(inputs, alpha)?;
    if !(kappa < 1.0) {
        return None;
    }
    let level = inputs.start_level / (1.0 - kappa);
    let d_min = min_entry(&d);
    let error_bound = (2.0 * level / d_min).sqrt();
    if let Some(near) = inputs.near {
        if near.len() != n {
            return None;
        }
        for (di, gi) in d.iter().zip(near) {
            if !((2.0 * level / di).sqrt() < *gi) {
                return None;
            }
        }
    }
    let spread = d
        .iter()
        .map(|di| 1.0 / lambda_min + alpha * alpha / di)
        .fold(0.0, f64::max);
    let velocity_bound = (2.0 * level * spread).sqrt();
    let integral_bound = if inputs.integral {
        let spread = (0..n)
            .map(|i| (g.kp[i] - alpha * alpha * lambda_max) / (alpha * g.ki[i] * d[i]))
            .fold(0.0, f64::max);
        (2.0 * level * spread).sqrt()
    } else {
        0.0
    };
    let (a_min, a_max) = (min_entry(&g.kd), max_entry(&g.kd));
    let b_max = max_entry(&g.kp);
    let (c_min, c_max) = if inputs.integral {
        (min_entry(&g.ki), max_entry(&g.ki))
    } else {
        (0.0, 0.0)
    };
    let damping = (0..n)
        .map(|i| alpha * g.kp[i] - if inputs.integral { g.ki[i] } else { 0.0 })
        .fold(f64::INFINITY, f64::min);
    let (sa_min, sa_max) = (a_min.sqrt(), a_max.sqrt());
    let vv = 1.0
        - (alpha * lambda_max
            + 0.5 * alpha * inputs.k_m * error_bound
            + 0.5 * epsilon * inputs.k_m * integral_bound)
            / a_min;
    let ve = -0.5 * (alpha * sa_max + epsilon * lambda_max / sa_min);
    let ee = damping - epsilon * a_max;
    let q0 = [[vv, ve, 0.0], [ve, ee, 0.0], [0.0, 0.0, epsilon * c_min]];
    let p = [
        [1.0, alpha * sa_max, epsilon * sa_max],
        [1.0 / sa_min, alpha, epsilon],
        [
            epsilon * lambda_max / sa_min,
            c_max + epsilon * a_max,
            alpha * c_max + epsilon * b_max,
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
        alpha,
        epsilon,
        level,
        velocity_bound,
        integral_bound,
        q0,
        p,
        a_min,
        a_max,
        b_max,
        c_max,
    })
}

/// Q(h) of the claim at `f` ([`hold::decay_matrix`]: b_h = b_M, b_δ = k_g + b_M, the
/// held ĝ(θ_k) being the only gravity term of the hold's error).
fn decay_matrix(inputs: &SampledInputs<'_>, f: &Fixed, h: f64) -> Option<M3> {
    let bounds = hold::HoldBounds {
        lambda_min: inputs.lambda_min,
        a_min: f.a_min,
        a_max: f.a_max,
        k_c: inputs.k_c,
        velocity_bound: f.velocity_bound,
        k_g: inputs.k_g,
        held_position_gain: f.b_max,
        position_lipschitz: inputs.k_g + f.b_max,
        c_max: f.c_max,
        plant_damping: inputs.plant_damping,
    };
    hold::decay_matrix(&f.q0, &f.p, &bounds, h)
}

/// The claim at (α, ε, h): the point when every hypothesis holds.
pub fn check(inputs: &SampledInputs<'_>, alpha: f64, epsilon: f64, h: f64) -> Option<SampledPoint> {
    if !(h > 0.0 && h.is_finite()) {
        return None;
    }
    let f = fixed(inputs, alpha, epsilon)?;
    let q = decay_matrix(inputs, &f, h)?;
    let margin = relative_pivot(&q, if inputs.integral { 3 } else { 2 });
    (margin > PIVOT_FLOOR && margin.is_finite()).then_some(SampledPoint {
        period: h,
        alpha: f.alpha,
        epsilon: f.epsilon,
        level: f.level,
        velocity_bound: f.velocity_bound,
        integral_bound: f.integral_bound,
        margin,
    })
}

/// The α grid: geometric on (10⁻⁴, 10) (nothing in the claim needs α < 1; Q₀'s
/// first entry needs α < a_m/λ̄).
const ALPHA_POINTS: usize = 24;
/// The ε grid: geometric from 10⁻⁸ to 0.9 times the ε at which κ = 1.
const EPSILON_POINTS: usize = 12;

/// The longest h at (α, ε) ([`hold::longest`]); None when not even 10⁻¹² s passes.
fn longest_at(inputs: &SampledInputs<'_>, alpha: f64, epsilon: f64) -> Option<SampledPoint> {
    hold::longest(|h| check(inputs, alpha, epsilon, h))
}

/// The longest period the claim certifies, over a fixed grid of α and ε refined
/// twice around the best point; None when no point passes. Deterministic: the same
/// inputs give the same point on every machine (a fixed grid, no clock).
pub fn max_period(inputs: &SampledInputs<'_>) -> Option<SampledPoint> {
    let mut best: Option<SampledPoint> = None;
    let consider = |p: Option<SampledPoint>, best: &mut Option<SampledPoint>| {
        if let Some(p) = p
            && best.is_none_or(|b| p.period > b.period)
        {
            *best = Some(p);
        }
    };
    let epsilons = |alpha: f64| -> Vec<f64> {
        if !inputs.integral {
            return vec![0.0];
        }
        let Some(k) = kappa_per_epsilon(inputs, alpha) else {
            return Vec::new();
        };
        let top = 0.9 / k;
        (0..EPSILON_POINTS)
            .map(|j| top * 1e-8f64.powf(j as f64 / (EPSILON_POINTS - 1) as f64))
            .collect()
    };
    for i in 0..ALPHA_POINTS {
        let alpha = 1e-4f64 * 1e5f64.powf((i as f64 + 0.5) / ALPHA_POINTS as f64);
        for epsilon in epsilons(alpha) {
            consider(longest_at(inputs, alpha, epsilon), &mut best);
        }
    }
    for _ in 0..2 {
        let Some(b) = best else { break };
        for da in [-0.15, -0.07, 0.07, 0.15] {
            let alpha = b.alpha * (1.0 + da);
            if inputs.integral {
                for de in [0.5, 0.8, 1.0, 1.25, 2.0] {
                    consider(longest_at(inputs, alpha, b.epsilon * de), &mut best);
                }
            } else {
                consider(longest_at(inputs, alpha, 0.0), &mut best);
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::laws::hold::test_support::{exact_limit, zoh_radius, zoh_radius_with_friction};

    fn gains(kp: &[f64], kd: &[f64], ki: &[f64]) -> GravityCompensatedGains {
        GravityCompensatedGains {
            kp: kp.to_vec(),
            kd: kd.to_vec(),
            ki: ki.to_vec(),
        }
    }

    fn one_joint<'a>(g: &'a GravityCompensatedGains, m: f64, integral: bool) -> SampledInputs<'a> {
        SampledInputs {
            gains: g,
            integral,
            lambda_max: m,
            lambda_min: m,
            k_m: 0.0,
            k_c: 0.0,
            k_g: 0.0,
            start_level: 0.5 * g.kp[0] * 0.25,
            near: None,
            plant_damping: 0.0,
        }
    }

    #[test]
    fn the_certified_period_of_one_joint_is_inside_its_exact_stability_limit() {
        // A falsification on the case with an exact answer: one joint, constant
        // inertia, no gravity or Coriolis terms. The exact ZOH loop at the certified
        // period must be stable (spectral radius < 1), and the exact limit, where the
        // radius crosses 1, must lie above it.
        for (m, a, b, c) in [
            (0.02, 1.4, 32.8, 9.0),
            (1.0, 20.0, 250.0, 60.0),
            (0.5, 3.0, 40.0, 2.0),
        ] {
            let g = gains(&[b], &[a], &[c]);
            let p = max_period(&one_joint(&g, m, true)).expect("a period is certified");
            let radius = zoh_radius(m, a, b, c, p.period);
            assert!(
                radius < 1.0,
                "m {m}: ρ = {radius} at the certified h = {}",
                p.period
            );
            let lo = exact_limit(m, a, b, c, p.period);
            assert!(
                lo > p.period,
                "the exact limit {lo} is above the certified {}",
                p.period
            );
            eprintln!(
                "m {m} a {a}: certified {:.3e} s, exact limit {lo:.3e} s, ratio {:.3e}",
                p.period,
                p.period / lo
            );
        }
    }

    #[test]
    fn with_viscous_friction_the_certified_period_is_inside_the_exact_limit_of_the_damped_loop() {
        // One joint, m θ̈ = u_k − fθ̇: the friction acts continuously, the controller's
        // a is held. The claim runs on the loop's a + f with f_M = f; the exact ZOH
        // loop at the certified period must be stable.
        for (m, a, b, c, f) in [(0.02, 1.4, 32.8, 9.0, 0.5), (1.0, 20.0, 250.0, 60.0, 30.0)] {
            let g = gains(&[b], &[a + f], &[c]);
            let inputs = SampledInputs {
                plant_damping: f,
                ..one_joint(&g, m, true)
            };
            let p = max_period(&inputs).expect("a period is certified");
            let radius = zoh_radius_with_friction(m, a, b, c, f, p.period);
            assert!(
                radius < 1.0,
                "m {m} f {f}: ρ = {radius} at h = {}",
                p.period
            );
            // Counting the friction as held damping (f_M = 0) would claim more than
            // the friction term of N allows: the period with f_M is strictly the
            // shorter (the exact limit cannot tell them apart, the claim being far
            // inside it: `hold::tests` checks the term itself).
            let held = max_period(&one_joint(&g, m, true)).expect("certified");
            assert!(p.period < held.period, "{} vs {}", p.period, held.period);
        }
    }

    #[test]
    fn the_point_reported_passes_the_check_at_its_own_period_and_shorter_ones() {
        let g = gains(&[258.2, 32.8], &[20.96, 1.40], &[67.99, 9.01]);
        let inputs = SampledInputs {
            gains: &g,
            integral: true,
            lambda_max: 0.3652,
            lambda_min: 0.01061,
            k_m: 0.0294,
            k_c: 0.0208,
            k_g: 12.5,
            start_level: 0.5 * (258.2 * 0.25 + 32.8 * 0.25),
            near: None,
            plant_damping: 0.0,
        };
        let p = max_period(&inputs).expect("certified");
        for h in [p.period, 0.5 * p.period, 1e-3 * p.period] {
            assert!(check(&inputs, p.alpha, p.epsilon, h).is_some(), "h = {h}");
        }
        assert!(check(&inputs, p.alpha, p.epsilon, 2.0 * p.period).is_none());
        // Same inputs, same answer (a fixed grid).
        assert_eq!(max_period(&inputs), Some(p));
    }

    #[test]
    fn non_finite_or_impossible_inputs_certify_nothing() {
        let g = gains(&[100.0], &[10.0], &[5.0]);
        let base = one_joint(&g, 1.0, true);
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
                start_level: f64::NAN,
                ..base
            },
        ] {
            assert_eq!(max_period(&bad), None);
        }
        let zero_ki = gains(&[100.0], &[10.0], &[0.0]);
        assert_eq!(max_period(&one_joint(&zero_ki, 1.0, true)), None);
        assert!(max_period(&one_joint(&zero_ki, 1.0, false)).is_some());
        // A box the set does not fit in: nothing.
        let near = [1e-6];
        assert_eq!(
            max_period(&SampledInputs {
                near: Some(&near),
                plant_damping: 0.0,
                ..base
            }),
            None
        );
    }
}
