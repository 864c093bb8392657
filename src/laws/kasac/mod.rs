//! Kasac, Novakovic, Majetic, Brezak: "Performance optimization of saturated PID
//! controller for robot manipulators". The stability certificate (34), the
//! performance-index bound Î (49) and its minimisation (52)–(55), and K_P from a
//! torque limit (57).
//!
//! Notation (paper, Sec. 4): k_jm = λ_m{K_j}, k_jM = λ_M{K_j}, μ_j = k_jM/k_jm,
//! n joints, s(x) = s_M·tanh(x/s_M) componentwise.
//!
//! # Two steps of the printed proof, and the sufficient forms gaintune certifies
//!
//! The paper prints m̄ = λ_M{M} + k_c·s_M and k₁ = λ_m{K_P} − k_g. Neither step
//! that leads to them holds for n ≥ 2 (reference notes, "Gaps"), so a certificate
//! uses [`Formulas::Sufficient`]:
//!
//! ```text
//! m̄ = λ_M{M} + √n·k_c·s_M,        k₁ = λ_m{K_P} − √n·k_g.
//! ```
//!
//! **The cross term of (30).** W₁ contains α·s(q̃)ᵀ(Ṁ − C)q̇ = α·q̇ᵀC(q,q̇)s(q̃),
//! with C in Christoffel form (Ṁq̇ and C(q,q̇)q̇ do not depend on the factorisation,
//! and Ṁ − C = Cᵀ for the Christoffel C). C(q,x)y is then a symmetric bilinear map
//! of (x, y), and for a symmetric bilinear map on a Hilbert space sup‖B(x,y)‖ over
//! unit x, y equals sup‖B(x,x)‖ over unit x (apply the scalar polarisation theorem to
//! wᵀB for each unit w). So ‖C(q,x)y‖ ≤ k_c‖x‖‖y‖ with the k_c of Property 3, and
//! |q̇ᵀC(q,q̇)s| ≤ k_c‖q̇‖²‖s‖₂ ≤ √n·k_c·s_M‖q̇‖², since ‖s‖₂ ≤ √n·s_M for a
//! componentwise saturation (the paper uses s_M, which bounds ‖s‖∞ only). Hence
//! (30)–(31) hold with m̄ = λ_M{M} + √n·k_c·s_M.
//!
//! **Property 5, (8).** With k₁ = λ_m{K_P} − k_g, (8) needs s(q̃)ᵀ(g(q) − g(q_d)) ≥
//! −k_g·s(q̃)ᵀq̃, which fails for n ≥ 2 (a potential with Hessian 2k·vvᵀ/‖v‖² − kI
//! and one joint saturated is a counterexample). What does hold: Cauchy–Schwarz and
//! (7) give s(q̃)ᵀ(g(q) − g(q_d)) ≥ −k_g‖s(q̃)‖‖q̃‖, and for s = s_M tanh(x/s_M)
//!
//! ```text
//! ‖s(q̃)‖₂·‖q̃‖₂ ≤ √n · s(q̃)ᵀq̃.                                            (★)
//! ```
//!
//! Proof of (★): write aᵢ = |q̃ᵢ|, bᵢ = |s(q̃ᵢ)| (s is odd), so s(q̃)ᵀq̃ = Σaᵢbᵢ. |s| is
//! nondecreasing in |x| and s(x)/x is nonincreasing in |x| (tanh is concave on
//! [0, ∞)). Let j maximise aⱼ; then bᵢ ≤ bⱼ and bᵢ ≥ (bⱼ/aⱼ)aᵢ for every i. Hence
//! Σbᵢ² ≤ n·bⱼ² and Σaᵢbᵢ ≥ (bⱼ/aⱼ)Σaᵢ², so
//! Σbᵢ²·Σaᵢ² ≤ n(bⱼ/aⱼ)²·aⱼ²·Σaᵢ² ≤ n(bⱼ/aⱼ)²(Σaᵢ²)² ≤ n(Σaᵢbᵢ)², using aⱼ² ≤ Σaᵢ².
//! (The constant is attained in the limit q̃ = (X, Y, …, Y), s_M ≪ Y ≪ X.) With
//! Ψ_P ≥ K_P (13), s(q̃)ᵀΨ_P q̃ + s(q̃)ᵀ(g(q) − g(q_d)) ≥ (λ_m{K_P} − √n·k_g)·s(q̃)ᵀq̃,
//! which is (8) with k₁ = λ_m{K_P} − √n·k_g. (9) holds for it too: U(q) − U(q_d) −
//! q̃ᵀg(q_d) = ∫₀¹(g(q_d + tq̃) − g(q_d))ᵀq̃ dt ≥ −½k_g‖q̃‖², so the left side of (9) is
//! ≥ ½(λ_m{K_P} − k_g)‖q̃‖² ≥ ½k₁‖q̃‖².
//!
//! With these m̄ and k₁ the rest of Sec. 3 goes through as printed: (26)–(34) and
//! LaSalle. The theorem is global, so the bounds must hold on all of Rⁿ (for
//! revolute joints a full turn); it assumes revolute joints, M ≻ 0, and that the
//! commanded torque is delivered.
//!
//! Everything here is pure arithmetic on validated inputs: no I/O, no panics.

pub mod answer;
pub mod check;
mod gains;
pub mod problem;
mod request;
pub mod sampled;
pub mod tune;

pub use check::{NearestCertified, ReportFields};
pub use gains::SaturatedPidGains;
pub use request::{SaturatedPid, gain_shaping};

use crate::bounds::RobotBounds;
use crate::gains::{Saturation, max_entry, min_entry};
use crate::laws::LawName;
use crate::laws::report::{AlphaLimit, Condition, StabilityReport};

/// The region Kasac's certificate covers.
pub const DOMAIN: &str = "global: every initial state (q, q̇, ν)";

/// Which form of Kasac's constants m̄ and k₁ to use (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Formulas {
    /// m̄ = λ_M{M} + √n·k_c·s_M, k₁ = λ_m{K_P} − √n·k_g: proved sufficient (module
    /// docs). Certificates always use these; `tune` by default.
    #[default]
    Sufficient,
    /// m̄ = λ_M{M} + k_c·s_M, k₁ = λ_m{K_P} − k_g, as the paper prints them: reproduces
    /// its table (Sec. 5); a certificate is still evaluated with the sufficient forms.
    AsPrinted,
}

impl Formulas {
    /// The factor on k_c and k_g: √n, or 1 as printed.
    pub fn factor(self, dof: usize) -> f64 {
        match self {
            Self::Sufficient => (dof as f64).sqrt(),
            Self::AsPrinted => 1.0,
        }
    }
}

/// m̄ = λ_M{M} + √n·k_c·s_M (sufficient form of Kasac (31); module docs), kg m².
pub fn effective_inertia(bounds: &RobotBounds, saturation: Saturation, formulas: Formulas) -> f64 {
    bounds.mass_matrix_max_eigenvalue()
        + formulas.factor(bounds.dof()) * bounds.coriolis_bound() * saturation.level()
}

/// k₁ = λ_m{K_P} − √n·k_g (sufficient form of Kasac Property 5; module docs), N m/rad.
/// Must be > 0.
pub fn k1(bounds: &RobotBounds, kp: &[f64], formulas: Formulas) -> f64 {
    min_entry(kp) - formulas.factor(bounds.dof()) * bounds.gravity_lipschitz()
}

/// The condition k₁ > 0, i.e. λ_m{K_P} > √n·k_g (Property 5 in its sufficient form,
/// needed by (28)).
pub fn k1_condition(bounds: &RobotBounds, kp: &[f64]) -> Condition {
    Condition::greater(
        "kasac.k1_positive",
        "Kasac et al., Property 5 / eq. (28), sufficient form (8) for n joints",
        "k₁ = λ_m{K_P} − √n·k_g > 0: lhs λ_m{K_P}, rhs √n·k_g",
        min_entry(kp),
        Formulas::Sufficient.factor(bounds.dof()) * bounds.gravity_lipschitz(),
    )
}

/// Kasac's certificate of global asymptotic stability for the saturated PID (10)–(12).
///
/// Conditions, all strict:
/// - `kasac.ki_positive_definite`: λ_m{K_I} > 0 (Sec. 2.2 requires K_I positive
///   definite; without it ν* = −K_I⁻¹g(q_d) does not exist).
/// - `kasac.k1_positive`: k₁ = λ_m{K_P} − √n·k_g > 0 (Property 5, sufficient form).
/// - `kasac.eq34`: k₁·λ_m{K_D} > λ_M{K_I}·m̄ with m̄ = λ_M{M} + √n·k_c·s_M; its margin
///   is S_M (47).
///
/// The free parameter α of the Lyapunov function (20)–(21) must satisfy
/// λ_M{K_I}/k₁ < α (28), (33) and α < λ_m{K_D}/λ_M{M} (26), α < λ_m{K_D}/m̄ (31);
/// the report gives that interval when (34) holds. (29) is implied by (34) and is
/// not listed separately.
pub fn certificate(bounds: &RobotBounds, gains: &SaturatedPidGains) -> StabilityReport {
    let m_bar = effective_inertia(bounds, gains.saturation, Formulas::Sufficient);
    let kd_min = min_entry(&gains.kd);
    let ki_min = min_entry(&gains.ki);
    let ki_max = max_entry(&gains.ki);
    let k1 = k1(bounds, &gains.kp, Formulas::Sufficient);
    let conditions = vec![
        Condition::greater(
            "kasac.ki_positive_definite",
            "Kasac et al., Sec. 2.2 (K_I positive definite)",
            "λ_m{K_I} > 0",
            ki_min,
            0.0,
        ),
        k1_condition(bounds, &gains.kp),
        Condition::greater(
            "kasac.eq34",
            "Kasac et al., eq. (34), sufficient form for n joints",
            "k₁·λ_m{K_D} > λ_M{K_I}·m̄, k₁ = λ_m{K_P} − √n·k_g, m̄ = λ_M{M} + √n·k_c·s_M",
            k1 * kd_min,
            ki_max * m_bar,
        ),
    ];
    let mut report = StabilityReport::from_conditions(
        LawName::SaturatedPid,
        bounds.method(),
        DOMAIN,
        conditions,
    );
    report.kasac = Some(ReportFields {
        stability_margin: Some(k1 * kd_min - ki_max * m_bar),
        ..ReportFields::default()
    });
    let mut limits = Vec::new();
    if k1 > 0.0 {
        limits.push(AlphaLimit {
            kind: "lower",
            value: ki_max / k1,
            source: "Kasac et al., eqs. (28), (33): α > λ_M{K_I}/k₁ (k₁ = λ_m{K_P} − √n·k_g)",
        });
    }
    limits.push(AlphaLimit {
        kind: "upper",
        value: kd_min / bounds.mass_matrix_max_eigenvalue(),
        source: "Kasac et al., eq. (26): α < λ_m{K_D}/λ_M{M}",
    });
    limits.push(AlphaLimit {
        kind: "upper",
        value: kd_min / m_bar,
        source: "Kasac et al., eq. (31): α < λ_m{K_D}/m̄, m̄ = λ_M{M} + √n·k_c·s_M",
    });
    if k1 > 0.0 {
        let lo = ki_max / k1;
        let hi = (kd_min / m_bar).min(kd_min / bounds.mass_matrix_max_eigenvalue());
        if lo < hi {
            report.alpha_interval = Some([lo, hi]);
        }
    } else {
        report.notes.push(format!(
            "λ_m{{K_P}} = {} does not exceed √n·k_g = {}: no K_D, K_I certify this K_P; raise K_P above it",
            min_entry(&gains.kp),
            Formulas::Sufficient.factor(bounds.dof()) * bounds.gravity_lipschitz()
        ));
    }
    report.alpha_limits = limits;
    report
}

/// The step weights of Kasac (42)–(43) for a move from `q0` to `q_d`:
/// w₂ = ½‖Δ‖², w_s = ½‖Δ‖² if ‖Δ‖ < s_M, else s_M‖Δ‖, with Δ = q_d − q0.
///
/// The paper starts at q = 0 (Δ = q_d). w_s jumps at ‖Δ‖ = s_M (from ½s_M² to s_M²)
/// exactly as (43) is printed: the bound (44) holds on both sides of the jump.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepWeights {
    pub w2: f64,
    pub ws: f64,
    /// ‖Δ‖, rad.
    pub step_norm: f64,
}

impl StepWeights {
    pub fn new(q_d: &[f64], q0: &[f64], saturation: Saturation) -> Self {
        let step_norm = q_d
            .iter()
            .zip(q0)
            .map(|(d, s)| (d - s) * (d - s))
            .sum::<f64>()
            .sqrt();
        let w2 = 0.5 * step_norm * step_norm;
        let s_m = saturation.level();
        let ws = if step_norm < s_m { w2 } else { s_m * step_norm };
        Self { w2, ws, step_norm }
    }
}

/// sup over 0 ≤ x ≤ d of x·e^{−x²/(2σ_P)}: the shaped part of the proportional torque
/// per unit K̄_P along an approach of length d (the function peaks at x = √σ_P).
pub fn shaped_peak(d: f64, sigma_p: f64) -> f64 {
    let knee = sigma_p.sqrt();
    if d <= knee {
        d * (-(d * d) / (2.0 * sigma_p)).exp()
    } else {
        knee * (-0.5f64).exp()
    }
}

/// The largest proportional torque the law (10), (56) commands while |q̃ᵢ| ≤ |Δᵢ|
/// (from the start to the target), per joint: sup over |x| ≤ |Δᵢ| of ψ_P,i(x)|x| ≤
/// K_P,i|Δᵢ| + K̄_P,i·[`shaped_peak`](|Δᵢ|, σ_P), with equality when |Δᵢ| ≤ √σ_P. At
/// t = 0 the whole torque is this term (rest, ν = 0), so it bounds |u(0)| too.
pub fn proportional_torque_peak(gains: &SaturatedPidGains, q_d: &[f64], q0: &[f64]) -> Vec<f64> {
    q_d.iter()
        .zip(q0)
        .enumerate()
        .map(|(i, (d, s))| {
            let step = (d - s).abs();
            let kp = gains.kp.get(i).copied().unwrap_or(0.0);
            let bar = gains.kp_bar.get(i).copied().unwrap_or(0.0);
            kp * step + bar * shaped_peak(step, gains.sigma_p)
        })
        .collect()
}

/// K_P from a torque limit: Kasac (57), shaped so that the proportional torque stays
/// within the limit all the way from the start to the target when K̄_P > 0.
///
/// (57) alone, k_P,i = u_max,i/q_d,max (q_d,max = maxᵢ|Δᵢ|, Δ = q_d − q0, the paper's
/// k_PM ≤ |u_max/q_d,max|), ignores K̄_P: at t = 0 the law commands
/// (K_P,i + K̄_P,i e^{−Δᵢ²/(2σ_P)})|Δᵢ|, and with K̄_P ≫ K_P the proportional torque
/// peaks later, near |q̃| = √σ_P. gaintune takes the largest K_P,i with
/// K_P,i|Δᵢ| + K̄_P,i·shaped_peak(|Δᵢ|) ≤ u_max,i ([`proportional_torque_peak`]):
///
/// ```text
/// K_P,i = min( u_max,i/q_d,max,  (u_max,i − K̄_P,i·shaped_peak(|Δᵢ|, σ_P))/|Δᵢ| )   (second: ∞ when Δᵢ = 0)
/// ```
///
/// clamped at 0 (then K̄_P alone exceeds the limit, and the torque condition fails).
/// With K̄_P = 0 this is (57). Returns `None` for a zero step.
pub fn proportional_gain_from_torque_limit(
    u_max: &[f64],
    q_d: &[f64],
    q0: &[f64],
    kp_bar: &[f64],
    sigma_p: f64,
) -> Option<Vec<f64>> {
    let steps: Vec<f64> = q_d.iter().zip(q0).map(|(d, s)| (d - s).abs()).collect();
    let step_max = steps.iter().copied().fold(0.0, f64::max);
    (step_max > 0.0).then(|| {
        u_max
            .iter()
            .zip(&steps)
            .zip(kp_bar)
            .map(|((u, step), bar)| {
                let eq57 = u / step_max;
                let shaped = if *step > 0.0 {
                    (u - bar * shaped_peak(*step, sigma_p)) / step
                } else {
                    f64::INFINITY
                };
                eq57.min(shaped).max(0.0)
            })
            .collect()
    })
}

/// The condition that the proportional torque stays within u_max from the start to
/// the target, as the fraction of the limit used: lhs 1, rhs
/// maxᵢ [`proportional_torque_peak`]ᵢ/u_max,i. It covers |u(0)| ≤ u_max. Non-strict
/// (K_P from [`proportional_gain_from_torque_limit`] meets it with equality): it
/// holds when the margin is finite and ≥ −1e-12 (rounding). Kasac's theorem assumes
/// the commanded torque is delivered; the damping and integral torques of later
/// times are not bounded by it (a model's verification run checks them).
pub fn torque_condition(peak: &[f64], u_max: &[f64]) -> Condition {
    let used = crate::gains::limit_fraction(peak, u_max);
    let mut c = Condition::greater(
        "kasac.proportional_torque_within_limit",
        "Kasac et al., (56)–(57): the proportional torque within u_max from start to target, u(0) included (the theorem assumes the torque is delivered)",
        "maxᵢ supₓ ψ_P,i(x)|x| / u_max,i ≤ 1 over |x| ≤ |Δᵢ|, bounded by (K_P,i|Δᵢ| + K̄_P,i·sup x e^{−x²/(2σ_P)})/u_max,i: lhs 1, rhs the fraction used",
        1.0,
        used,
    );
    c.holds = c.margin.is_finite() && c.margin >= -1e-12;
    c
}

/// |u(0)| per joint: at t = 0, q̃ = q0 − q_d, q̇ = 0, ν = 0, so u = −Ψ_P(q̃)q̃ (10).
pub fn initial_torque(gains: &SaturatedPidGains, q_d: &[f64], q0: &[f64]) -> Vec<f64> {
    q_d.iter()
        .zip(q0)
        .enumerate()
        .map(|(i, (d, s))| {
            let e = s - d;
            (gains.proportional_gain(i, e) * e).abs()
        })
        .collect()
}

/// Kasac's bound Î (49) as a function of k_Dm = λ_m{K_D} and k_IM = λ_M{K_I}, every
/// other quantity fixed:
///
/// Î = [w₂(k_PM + k̄_PM)(m̄ + τ²k₁) + w_s μ_D(k_Dm² + τ²k_Dm k_IM) + w₂μ_I k_g²(k_Dm/k_IM + τ²)] / S_M,
/// S_M = k₁k_Dm − k_IM m̄ (47).
///
/// This is (49) with the transcription's "k_IM k_g²/k_IM" in (48) read as μ_I k_g²
/// (reference notes). As printed, the paper's V(0) bound (41) drops the −U(q_d) term
/// and (42) bounds ‖g(q_d)‖ by k_g‖q_d‖ (true when g(0) = 0); gaintune evaluates the
/// bound as printed and reports it as the paper's estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerformanceBound {
    /// k₁ (λ_m{K_P} − √n·k_g, or as printed λ_m{K_P} − k_g: [`Formulas`]).
    pub k1: f64,
    /// m̄ (λ_M{M} + √n·k_c·s_M, or as printed λ_M{M} + k_c·s_M: [`Formulas`]).
    pub m_bar: f64,
    /// k_PM + k̄_PM.
    pub kp_sum: f64,
    /// k_g.
    pub k_g: f64,
    /// μ_D = λ_M{K_D}/λ_m{K_D} ≥ 1.
    pub mu_d: f64,
    /// μ_I = λ_M{K_I}/λ_m{K_I} ≥ 1.
    pub mu_i: f64,
    pub weights: StepWeights,
    /// τ, s: the weight of I₂ in I = I₁ + τ²I₂ (35). Default 0.01 (Kasac Sec. 5).
    pub tau: f64,
}

/// The terms of V(0) that the printed Î (41)–(42) estimates from k_g alone, known
/// exactly (up to a proved upper bound) on a model: the rise of the potential energy
/// and the gravity torque at the target. On given bounds they are unknown, and Î is
/// only an estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProvedTerms<'a> {
    /// An upper bound of U(q0) − U(q_d), J.
    pub potential_rise: f64,
    /// g(q_d) per joint, N m (each entry an upper bound of |g_i(q_d)| suffices).
    pub gravity_at_target: &'a [f64],
}

/// A proved upper bound of the index I = I₁ + τ²I₂ (35) of a run from rest at `q0`
/// with ν(0) = 0, for certified gains (`None` when (34) in its sufficient form fails).
///
/// Derivation (Kasac Sec. 4 with the exact V(0)): along the run V(T) ≥ 0 and
/// V(0) − V(T) = ∫₀ᵀW, so (39) holds for every α in [k_IM/k₁, k_Dm/m̄] (V ≥ 0 and the
/// bounds (30), (32) on W hold on that closed interval). At t = 0, q̃ = −Δ (Δ = q_d − q0),
/// q̇ = 0, z = ν − ν* = K_I⁻¹g(q_d), and (20)–(21) give exactly
///
/// ```text
/// V(0) = A + αB,  A = ½ΣK_P,iΔᵢ² + ΣK̄_P,i σ_P(1 − e^{−Δᵢ²/(2σ_P)}) + U(q0) − U(q_d),
///                 B = ½Σ g_i(q_d)²/K_I,i + ΣK_D,i S(Δᵢ),   S(x) = ∫₀ˣ s = s_M² ln cosh(x/s_M)
/// ```
///
/// (the cross terms q̃ᵀK_I z and −q̃ᵀg(q_d) cancel). α = k_Dm/m̄ in (39) bounds I₁,
/// α = k_IM/k₁ bounds I₂, and adding them:
///
/// ```text
/// I ≤ [A(m̄ + τ²k₁) + B(k_Dm + τ²k_IM)] / S_M,   S_M = k₁k_Dm − k_IM m̄ > 0.
/// ```
///
/// With A, B replaced by the paper's estimates (‖g(q_d)‖ ≤ k_g‖q_d‖, U dropped) this
/// is (49) exactly, which is how the printed Î arises; (49) is a bound only when those
/// estimates are upper bounds (g(0) = 0 and U(q0) ≤ U(q_d) for q0 = 0).
pub fn proved_index_bound(
    bounds: &RobotBounds,
    gains: &SaturatedPidGains,
    q_d: &[f64],
    q0: &[f64],
    tau: f64,
    terms: ProvedTerms<'_>,
) -> Option<f64> {
    let m_bar = effective_inertia(bounds, gains.saturation, Formulas::Sufficient);
    let k1 = k1(bounds, &gains.kp, Formulas::Sufficient);
    let kd_min = min_entry(&gains.kd);
    let ki_max = max_entry(&gains.ki);
    let s_m = k1 * kd_min - ki_max * m_bar;
    if !(s_m > 0.0 && min_entry(&gains.ki) > 0.0 && k1 > 0.0) {
        return None;
    }
    let sigma = gains.sigma_p;
    let mut a = terms.potential_rise;
    let mut b = 0.0;
    for i in 0..q_d.len().min(q0.len()) {
        let step = q_d[i] - q0[i];
        let kp = gains.kp.get(i).copied().unwrap_or(0.0);
        let kp_bar = gains.kp_bar.get(i).copied().unwrap_or(0.0);
        let kd = gains.kd.get(i).copied().unwrap_or(0.0);
        let ki = gains.ki.get(i).copied().unwrap_or(f64::INFINITY);
        let g = terms.gravity_at_target.get(i).copied().unwrap_or(0.0);
        a += 0.5 * kp * step * step
            + kp_bar * sigma * (-(step * step / (2.0 * sigma))).exp_m1().abs();
        b += 0.5 * g * g / ki + kd * gains.saturation.integral(step);
    }
    let t2 = tau * tau;
    let value = (a * (m_bar + t2 * k1) + b * (kd_min + t2 * ki_max)) / s_m;
    value.is_finite().then_some(value.max(0.0))
}

/// How the fixed-point iteration ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum FixedPointStatus {
    /// Successive iterates agree to the tolerance.
    Converged,
    /// The iteration cap was reached first; the last iterate is returned.
    DidNotConverge,
    /// k₁ ≤ 0: no K_D, K_I satisfy (34) for this K_P.
    Infeasible,
    /// k_g = 0: Î decreases as k_IM → 0, so the infimum is not attained with K_I > 0.
    InfimumAtZeroIntegralGain,
}

/// Settings of the fixed-point iteration (54)–(55).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedPointSettings {
    /// Stop when both relative changes |Δk|/k fall below this. Default 1e-12; typical 1e-8–1e-14.
    pub tolerance: f64,
    /// Iteration cap. Default 200; the paper's cases converge in 12–16.
    pub max_iterations: u32,
}

impl Default for FixedPointSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-12,
            max_iterations: 200,
        }
    }
}

/// Result of minimising Î by the fixed point (54)–(55).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedPointOutcome {
    pub status: FixedPointStatus,
    /// k_Dm at the last iterate (0 when infeasible).
    pub kd_min: f64,
    /// k_IM at the last iterate (0 when infeasible).
    pub ki_max: f64,
    pub iterations: u32,
    /// max(|k_Dm − (54)(k_IM)|/k_Dm, |k_IM − (55)(k_Dm)|/k_IM) at the returned point.
    pub residual: f64,
}

impl PerformanceBound {
    /// S_M = k₁k_Dm − k_IM m̄ (47).
    pub fn stability_margin(&self, kd_min: f64, ki_max: f64) -> f64 {
        self.k1 * kd_min - ki_max * self.m_bar
    }

    fn numerator(&self, kd: f64, ki: f64) -> f64 {
        let w = self.weights;
        let t2 = self.tau * self.tau;
        w.w2 * self.kp_sum * (self.m_bar + t2 * self.k1)
            + w.ws * self.mu_d * (kd * kd + t2 * kd * ki)
            + w.w2 * self.mu_i * self.k_g * self.k_g * (kd / ki + t2)
    }

    /// Î (49), or `None` where it is not defined (k_Dm ≤ 0, k_IM ≤ 0 or S_M ≤ 0).
    pub fn value(&self, kd_min: f64, ki_max: f64) -> Option<f64> {
        let s = self.stability_margin(kd_min, ki_max);
        (kd_min > 0.0 && ki_max > 0.0 && s > 0.0).then(|| self.numerator(kd_min, ki_max) / s)
    }

    /// (∂Î/∂k_Dm, ∂Î/∂k_IM), where Î is defined.
    pub fn gradient(&self, kd: f64, ki: f64) -> Option<[f64; 2]> {
        let s = self.stability_margin(kd, ki);
        if !(kd > 0.0 && ki > 0.0 && s > 0.0) {
            return None;
        }
        let w = self.weights;
        let t2 = self.tau * self.tau;
        let b0 = w.w2 * self.mu_i * self.k_g * self.k_g;
        let n = self.numerator(kd, ki);
        let n_kd = w.ws * self.mu_d * (2.0 * kd + t2 * ki) + b0 / ki;
        let n_ki = w.ws * self.mu_d * t2 * kd - b0 * kd / (ki * ki);
        Some([
            (n_kd * s - n * self.k1) / (s * s),
            (n_ki * s + n * self.m_bar) / (s * s),
        ])
    }

    /// max(|∂Î/∂k_Dm|·k_Dm, |∂Î/∂k_IM|·k_IM)/Î: the scale-free gradient size.
    pub fn relative_gradient(&self, kd: f64, ki: f64) -> Option<f64> {
        let g = self.gradient(kd, ki)?;
        let v = self.value(kd, ki)?;
        Some((g[0] * kd).abs().max((g[1] * ki).abs()) / v)
    }

    fn k_star(&self) -> f64 {
        // k_P* (50)
        self.weights.w2 * (self.m_bar + self.tau * self.tau * self.k1) * self.kp_sum
    }

    fn w2_bar(&self) -> f64 {
        self.weights.w2 * self.mu_i * self.k_g * self.k_g
    }

    /// k_Dm from (54) for a given k_IM: the positive root of (52).
    pub fn kd_update(&self, ki: f64) -> f64 {
        let (ws, mu, mb, t2) = (self.weights.ws, self.mu_d, self.m_bar, self.tau * self.tau);
        let w2b = self.w2_bar();
        let a = self.k1 * ws * mu;
        let b = 2.0 * mb * ws * mu * ki;
        let c = mb * (ws * mu * t2 * ki * ki + w2b) + self.k1 * (self.k_star() + w2b * t2);
        (b + (b * b + 4.0 * a * c).sqrt()) / (2.0 * a)
    }

    /// k_IM from (55) for a given k_Dm: the positive root of (53), written as
    /// 2c/(b + √(b² + 4ac)) (algebraically equal, without the cancellation of −b + √…).
    pub fn ki_update(&self, kd: f64) -> f64 {
        let (ws, mu, mb, t2) = (self.weights.ws, self.mu_d, self.m_bar, self.tau * self.tau);
        let w2b = self.w2_bar();
        let a = mb * (self.k_star() + w2b * t2) + ws * mu * (mb + self.k1 * t2) * kd * kd;
        let b = 2.0 * mb * w2b * kd;
        let c = self.k1 * w2b * kd * kd;
        let root = (b * b + 4.0 * a * c).sqrt();
        if b + root > 0.0 {
            2.0 * c / (b + root)
        } else {
            0.0
        }
    }

    /// Minimises Î over (k_Dm, k_IM) by iterating (54) and (55) alternately from k_IM = 0
    /// (the paper's "simple iterative procedure"). The fixed point solves (51); that it
    /// is the minimum is checked by the tests (gradient, grid, and argmin agreement).
    pub fn minimise(&self, settings: FixedPointSettings) -> FixedPointOutcome {
        if self.k1 <= 0.0 {
            return FixedPointOutcome {
                status: FixedPointStatus::Infeasible,
                kd_min: 0.0,
                ki_max: 0.0,
                iterations: 0,
                residual: f64::INFINITY,
            };
        }
        let mut ki = 0.0;
        let mut kd = self.kd_update(ki);
        let mut iterations = 0;
        let mut status = FixedPointStatus::DidNotConverge;
        while iterations < settings.max_iterations {
            iterations += 1;
            let ki_next = self.ki_update(kd);
            let kd_next = self.kd_update(ki_next);
            let change = relative_change(kd, kd_next).max(relative_change(ki, ki_next));
            kd = kd_next;
            ki = ki_next;
            if change <= settings.tolerance {
                status = FixedPointStatus::Converged;
                break;
            }
        }
        if ki <= 0.0 {
            status = FixedPointStatus::InfimumAtZeroIntegralGain;
        }
        let residual =
            relative_change(kd, self.kd_update(ki)).max(relative_change(ki, self.ki_update(kd)));
        FixedPointOutcome {
            status,
            kd_min: kd,
            ki_max: ki,
            iterations,
            residual,
        }
    }
}

fn relative_change(old: f64, new: f64) -> f64 {
    let scale = old.abs().max(new.abs());
    if scale == 0.0 {
        0.0
    } else {
        (new - old).abs() / scale
    }
}
