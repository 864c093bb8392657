//! Arimoto–Miyazaki Sec. 4: PID in task-oriented coordinates, (51)–(58) (issue #16).
//!
//! # The law
//!
//! y = F(θ) ∈ ℝᵐ is the position of the model's tip point on the task axes chosen
//! (`x`, `y`, `z` of the base frame; m ≤ n, (51)), J = ∂F/∂θ its m × n Jacobian (52),
//! ẏ = Jθ̇ (53). With the controller's gravity estimate ĝ (the nominal model's) the
//! law (54) is
//!
//! τ = ĝ(θ) − Aθ̇ − Jᵀ(θ)[B(y − y₀) + Cξ],   ξ̇ = y − y₀,
//!
//! A = diag(aⱼ) ≻ 0 per joint (N m s/rad), B = diag(bᵢ) ≻ 0 per task axis (N/m),
//! C = diag(cᵢ) ⪰ 0 per axis (N/(m s)). C = 0 is Takegaki and Arimoto's task-space PD.
//!
//! # What the paper argues, re-derived
//!
//! Write p = Mθ̇, e = y − y₀, J⁺ = Jᵀ(JJᵀ)⁻¹ (so JJ⁺ = I_m and Π = J⁺J is the
//! orthogonal projector onto J's row space; Π = I only when n = m). With exact
//! compensation and the torque delivered, ṗ = ∂T/∂θ + τ − g with
//! (∂T/∂θ)ₖ = ½θ̇ᵀ(∂M/∂θₖ)θ̇ (Ṁ = C + Cᵀ for the Christoffel C), which is (55).
//! The paper's W (56) in x = (p, e, ξ) is, in θ̇,
//!
//! W = ½θ̇ᵀMθ̇ + αθ̇ᵀMJ⁺e + ½eᵀBe + eᵀCξ + ½αξᵀCξ.
//!
//! Differentiating term by term (d/dt ½θ̇ᵀMθ̇ = θ̇ᵀ(τ − g) by the skew symmetry of
//! Ṁ − 2C; αṗᵀJ⁺e gives α(∂T/∂θ)ᵀJ⁺e − αθ̇ᵀAJ⁺e − α(Be + Cξ)ᵀe since JJ⁺ = I;
//! αpᵀJ⁺ė = αθ̇ᵀMΠθ̇; the integral terms cancel the ±ėᵀ(Be + Cξ) and ±αξᵀCe):
//!
//! Ẇ = −θ̇ᵀAθ̇ + αθ̇ᵀMΠθ̇ − eᵀ(αB − C)e − αθ̇ᵀAJ⁺e + α(∂T/∂θ)ᵀJ⁺e + αθ̇ᵀM(dJ⁺/dt)e.
//!
//! This differs from the printed (58) in two places, both recorded here because a
//! reader checking gaintune against the paper will meet them:
//! - the second term is αθ̇ᵀMΠθ̇, not αθ̇ᵀMθ̇ (pᵀR⁻¹αRR⁻¹p in the paper's notation):
//!   the two agree only for n = m. The sufficient form used below holds for both,
//!   since |θ̇ᵀMΠθ̇| ≤ ‖M‖‖θ̇‖‖Πθ̇‖ ≤ λ_max{M}‖θ̇‖²;
//! - the ∂T/∂θ term carries +α; (58) prints it as −eᵀ(JJᵀ)⁻¹J ∂T/∂θ, without α.
//!   It is cubic in the state either way, so the paper's conclusion is unchanged.
//!
//! The quadratic part of Ẇ is negative definite in (θ̇, e) when
//! 1. αbᵢ > cᵢ for every axis, i.e. α > α_lo = maxᵢ cᵢ/bᵢ (the paper's αB > C), and
//! 2. λ_m{A} > αλ_max{M}, i.e. α < α_hi = λ_m{A}/λ_max{M} (the paper's A > αR, in
//!    the sufficient form that survives Π ≠ I), which some α meets together exactly
//!    when α_lo < α_hi (`task_space.alpha_interval`), and
//! 3. the cross term −αθ̇ᵀAJ⁺e is dominated: with P = λ_m{A} − αλ_max{M} and
//!    S = minᵢ(αbᵢ − cᵢ), both positive and 4PS > α²λ_M{A}²/σ_min(J)², which
//!    depends on θ through σ_min(J) and is evaluated along the simulated run only
//!    ([`quadratic_part_margin`]; `quadratic_margin_least` of a run, a sampled
//!    quantity, at the run's α).
//!
//! W itself is positive definite in (θ̇, e, ξ) when αbᵢ > cᵢ (the ξ block's Schur
//! complement is B − C/α) and the m × m matrix D = (B − C/α) − α²J⁺ᵀMJ⁺ ≻ 0 (the
//! (θ̇, e) block's Schur complement on M); λ_min(D) is reported along the run
//! ([`lyapunov_definite_margin`], sampled, at the run's α). An axis with cᵢ = 0
//! leaves W only semidefinite in its ξᵢ, which never enters the torque: W is then
//! definite in the ξ components with cᵢ > 0.
//!
//! The remaining terms of Ẇ are cubic (‖θ̇‖²‖e‖ through ∂T/∂θ and dJ⁺/dt, whose
//! entries are linear in θ̇), so they are dominated in *some* neighbourhood Ω of the
//! target. The paper leaves Ω's size (β₁, β₂, β₃) and the constants γ₁, γ₂
//! unspecified, and two facts keep it from being a theorem about a given start:
//! - for n > m the target is a manifold F⁻¹(y₀) of postures (self-motion), and W does
//!   not bound θ, so nothing in the argument keeps θ away from singular postures,
//!   where J⁺ (and W itself) is undefined;
//! - JJᵀ ≻ 0 "while maneuvering" is an assumption on the trajectory, not a
//!   consequence of the gains.
//!
//! So gaintune issues **no certificate** for this law (`task_space.no_certificate`).
//! It evaluates conditions 1–2 from the robot's bounds, 3 and W's definiteness along
//! the run, σ_min(J) at the start and its least value along the run (read on the
//! integrator's dense output every 1 ms: an observation, not a bound), and shows by
//! simulation what the loop did. For C = 0 and α = 0, W is the energy
//! V = ½θ̇ᵀMθ̇ + ½eᵀBe with V̇ = −θ̇ᵀAθ̇ ≤ 0 exactly (no Π, no J⁺): the run reports
//! it; the unit test `the_derivative_of_w_is_the_corrected_58` checks the identity
//! by differences and `tests/task_space.rs` holds runs to V never rising.
//!
//! What a run shows (observed, not proved): in a seeded sweep of 40 Pelican PID runs
//! from rest with the α interval nonempty, exact compensation and the torque
//! delivered (2026-12-18), W rose in 14, each with condition 3 failing along the
//! run; in the 14 runs where condition 3 held at every sample, W never rose. The
//! interval alone is therefore no certificate (`tests/task_space.rs`,
//! `conditions_1_and_2_alone_do_not_keep_w_from_rising`, keeps one such run).
//!
//! Sec. 4 gives an argument, not a theorem with constants: the answers say "argues",
//! and the review that checked this derivation by differences (n = 3, m = 2 and
//! n = m = 2, to 1e-9) also found the printed (58) off by up to 56 % and 118 %.

pub mod answer;
pub mod problem;
pub mod request;

use std::borrow::Cow;

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use crate::laws::report::Condition;
use crate::model::Model;
use crate::model::dynamics::{gravity_torque, mass_matrix, tip_jacobian, tip_position};
use crate::sim::closed_loop::LoopController;

/// A task axis of the base frame: y's components are the tip's coordinates on these.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    /// The row of the tip Jacobian (0, 1, 2).
    pub fn index(self) -> usize {
        match self {
            Self::X => 0,
            Self::Y => 1,
            Self::Z => 2,
        }
    }

    /// `x`, `y` or `z`.
    pub fn name(self) -> &'static str {
        match self {
            Self::X => "x",
            Self::Y => "y",
            Self::Z => "z",
        }
    }

    /// The axis named `x`, `y` or `z`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "x" => Some(Self::X),
            "y" => Some(Self::Y),
            "z" => Some(Self::Z),
            _ => None,
        }
    }
}

/// The gains of (54), validated: every entry finite, A and B positive, C ≥ 0.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TaskSpaceGains {
    /// A = diag(aⱼ): joint damping, N m s/rad per joint (N s/m for a prismatic one).
    pub kd: Vec<f64>,
    /// B = diag(bᵢ): task stiffness, N/m per task axis.
    pub kp: Vec<f64>,
    /// C = diag(cᵢ): task integral gain, N/(m s) per task axis (all 0: task-space PD).
    pub ki: Vec<f64>,
}

impl TaskSpaceGains {
    /// Whether C = 0 (Takegaki–Arimoto PD).
    pub fn is_pd(&self) -> bool {
        self.ki.iter().all(|c| *c == 0.0)
    }
}

/// The task: which tip coordinates, and their target y₀.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskTarget {
    pub axes: Vec<Axis>,
    /// y₀, m, one per axis.
    pub y_d: Vec<f64>,
}

impl TaskTarget {
    /// y = F(θ) on the axes and the m × n Jacobian J (52), from the model's tip.
    pub fn kinematics(&self, model: &Model, q: &[f64]) -> (DVector<f64>, DMatrix<f64>) {
        let (tip, jac) = tip_jacobian(model, q);
        let m = self.axes.len();
        let y = DVector::from_iterator(m, self.axes.iter().map(|a| tip[a.index()]));
        let j = DMatrix::from_fn(m, jac.ncols(), |r, c| jac[(self.axes[r].index(), c)]);
        (y, j)
    }

    /// e = F(θ) − y₀ (forward kinematics only: the engine asks for it at every
    /// evaluation, for ξ̇).
    pub fn error(&self, model: &Model, q: &[f64]) -> DVector<f64> {
        let tip = tip_position(model, q);
        DVector::from_iterator(
            self.axes.len(),
            self.axes
                .iter()
                .zip(&self.y_d)
                .map(|(a, y)| tip[a.index()] - y),
        )
    }
}

/// σ_min(J), m, by SVD (√λ_min(JJᵀ) has a rounding floor near √ε·σ_max, which a
/// review found passing exactly singular postures): 0 at a singular posture for the
/// task.
pub fn smallest_singular_value(j: &DMatrix<f64>) -> f64 {
    singular_value_range(j).0
}

/// (σ_min(J), σ_max(J)), m: from the eigenvalues of the m × m JJᵀ where J is well
/// conditioned (λ_min ≥ [`EIGEN_CONDITION`]·λ_max, where √λ_min is accurate to about
/// ε·σ_max/σ_min ≤ 1e-5 relative), else by SVD of J, which resolves a singular
/// posture (a review found √λ_min(JJᵀ) reading 6.6e-9 m at an exact one). The
/// run asks every 1 ms, so the cheap path matters: SVD of a 3 × 6 J cost more than
/// the dynamics.
pub fn singular_value_range(j: &DMatrix<f64>) -> (f64, f64) {
    let eig = (j * j.transpose()).symmetric_eigenvalues();
    let lo = eig.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = eig.iter().copied().fold(0.0, f64::max);
    if hi > 0.0 && lo >= EIGEN_CONDITION * hi {
        return (lo.sqrt(), hi.sqrt());
    }
    let s = j.clone().svd(false, false).singular_values;
    let least = s.iter().copied().fold(f64::INFINITY, f64::min);
    let most = s.iter().copied().fold(0.0, f64::max);
    (least.max(0.0), most)
}

/// The least λ_min/λ_max of JJᵀ for which [`singular_value_range`] trusts the
/// eigenvalues (σ_min/σ_max ≥ 1e-3).
pub const EIGEN_CONDITION: f64 = 1e-6;

/// Whether J has full row rank in floating point: σ_min(J) > [`RANK_TOLERANCE`]·σ_max(J).
pub fn full_row_rank(j: &DMatrix<f64>) -> bool {
    let (least, most) = singular_value_range(j);
    most > 0.0 && least > RANK_TOLERANCE * most
}

/// The least entry of A and of B, N m s/rad and N/m: far below any arm's, and
/// enough to keep c/b and a/λ_max finite (1e-300 made α_lo infinite).
pub const GAIN_FLOOR: f64 = 1e-6;

/// σ_min/σ_max at or below this is a singular posture in floating point (SVD's
/// relative accuracy is about ε·σ_max; this leaves rounding well behind).
pub const RANK_TOLERANCE: f64 = 1e-8;

/// The task-space PID (54) as a controller of the closed-loop engine: continuous, its
/// integral state ξ ∈ ℝᵐ (the engine's ν), ξ̇ = F(θ) − y₀.
pub struct TaskSpacePid<'a> {
    /// The controller's model: ĝ and the kinematics F, J.
    pub model: &'a Model,
    pub target: &'a TaskTarget,
    pub gains: &'a TaskSpaceGains,
}

impl LoopController for TaskSpacePid<'_> {
    fn period(&self) -> Option<f64> {
        None
    }
    fn update(&mut self, _t: f64, _q: &[f64], _qdot: &[f64], _nu: &[f64]) {}
    fn torque(&self, _t: f64, q: &[f64], qdot: &[f64], nu: &[f64]) -> Vec<f64> {
        let (y, j) = self.target.kinematics(self.model, q);
        let m = self.target.axes.len();
        let force = DVector::from_fn(m, |i, _| {
            self.gains.kp[i] * (y[i] - self.target.y_d[i])
                + self.gains.ki[i] * nu.get(i).copied().unwrap_or(0.0)
        });
        let pull = j.transpose() * force;
        let g = gravity_torque(self.model, q);
        (0..q.len())
            .map(|k| g[k] - self.gains.kd[k] * qdot[k] - pull[k])
            .collect()
    }
    /// The law has no joint reference: the observers see an empty q_d.
    fn reference(&self, _t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        (Vec::new(), Vec::new(), Vec::new())
    }
    fn target(&self, _t: f64) -> Cow<'_, [f64]> {
        Cow::Borrowed(&[])
    }
    fn integral_states(&self, _n: usize) -> usize {
        self.target.axes.len()
    }
    fn integral_rates(&self, _t: f64, q: &[f64], _target: &[f64], rate: &mut [f64]) {
        let e = self.target.error(self.model, q);
        for (r, v) in rate.iter_mut().zip(e.iter()) {
            *r = *v;
        }
    }
}

/// The α interval of conditions 1–2 (module doc), (α_lo, α_hi); empty when
/// α_lo ≥ α_hi.
pub fn alpha_interval(gains: &TaskSpaceGains, lambda_max: f64) -> (f64, f64) {
    let lo = gains
        .kp
        .iter()
        .zip(&gains.ki)
        .map(|(b, c)| c / b)
        .fold(0.0, f64::max);
    let a_min = gains.kd.iter().copied().fold(f64::INFINITY, f64::min);
    (lo, a_min / lambda_max)
}

/// The α at which W and the sampled quantities are evaluated along a run: 0 for the
/// PD (W is then the energy V); else the α of the open interval (α_lo, α_hi) that
/// maximises condition 3's margin at the start (σ_min = `sigma_at_start`), on a
/// grid of [`ALPHA_GRID`] points (the margins depend on α, so the one α shown is the
/// best the start allows, not an arbitrary one); `None` when the interval is empty.
pub fn evaluation_alpha(
    gains: &TaskSpaceGains,
    lambda_max: f64,
    sigma_at_start: f64,
) -> Option<f64> {
    let (lo, hi) = alpha_interval(gains, lambda_max);
    if gains.is_pd() {
        return Some(0.0);
    }
    if !(lo < hi && lo > 0.0) {
        return None;
    }
    let at = |k: usize| lo + (hi - lo) * (k as f64 + 0.5) / ALPHA_GRID as f64;
    let score = |a: f64| {
        quadratic_part_margin(gains, a, lambda_max, sigma_at_start).unwrap_or(f64::NEG_INFINITY)
    };
    let best = (0..ALPHA_GRID)
        .map(at)
        .fold((at(0), f64::NEG_INFINITY), |(ba, bs), a| {
            let s = score(a);
            if s > bs { (a, s) } else { (ba, bs) }
        });
    Some(if best.1 > f64::NEG_INFINITY {
        best.0
    } else {
        (lo * hi).sqrt()
    })
}

/// Points of [`evaluation_alpha`]'s grid.
pub const ALPHA_GRID: usize = 256;

/// What the robot's bounds and the start let us check (module doc): conditions 1
/// and 2 bound α from either side, so they can hold together exactly when the
/// interval (α_lo, α_hi) is nonempty (`task_space.alpha_interval`; one condition,
/// not three equivalent ones); and JJᵀ ≻ 0 at the start, σ_min(J(q₀)) >
/// [`RANK_TOLERANCE`]·σ_max(J(q₀)) (`task_space.jacobian_full_rank_at_start`,
/// relative to the Jacobian's own scale so that a rounding residue at a singular
/// posture does not pass).
pub fn conditions(
    gains: &TaskSpaceGains,
    lambda_max: f64,
    j_start: &DMatrix<f64>,
) -> Vec<Condition> {
    let (lo, hi) = alpha_interval(gains, lambda_max);
    let (least, most) = singular_value_range(j_start);
    vec![
        Condition::greater(
            "task_space.alpha_interval",
            "Arimoto–Miyazaki (58): αB − C ≻ 0 and A − αR ≻ 0 (sufficient form λ_m{A} > αλ_max{M})",
            "α_hi = λ_m{A}/λ_max{M} > α_lo = maxᵢ cᵢ/bᵢ: some α makes both diagonal quadratic terms of Ẇ negative (conditions 1 and 2; the cross term, condition 3, is only evaluated along a run)",
            hi,
            lo,
        ),
        Condition::greater(
            "task_space.jacobian_full_rank_at_start",
            "Arimoto–Miyazaki Sec. 4: JJᵀ nonsingular",
            "σ_min(J(q0)) > 1e-8·σ_max(J(q0)): the task Jacobian has full row rank at the start",
            least,
            RANK_TOLERANCE * most,
        ),
    ]
}

/// What the paper's Sec. 4 leaves qualitative, so gaintune does not compute it.
pub fn not_checked() -> Vec<String> {
    [
        "the domain Ω of (58) (β₁, β₂, β₃) and the constants γ₁, γ₂: the paper does not define them",
        "that JJᵀ stays nonsingular along the motion: an assumption of Sec. 4, observed on the run here (σ_min), not proved",
        "for n > m, that θ stays away from singular postures on the target's self-motion manifold: W does not bound θ",
        "the cubic terms of Ẇ (∂T/∂θ and dJ⁺/dt): dominated only in an unspecified neighbourhood of the target",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// W (56) at one instant, in θ̇ (module doc), with the plant's M: for α = 0 and C = 0
/// the energy V = ½θ̇ᵀMθ̇ + ½eᵀBe. `None` where JJᵀ is singular and α > 0.
pub fn lyapunov(
    model: &Model,
    target: &TaskTarget,
    gains: &TaskSpaceGains,
    alpha: f64,
    q: &[f64],
    qdot: &[f64],
    xi: &[f64],
) -> Option<f64> {
    let (y, j) = target.kinematics(model, q);
    let m = target.axes.len();
    let e = y - DVector::from_column_slice(&target.y_d);
    let v = DVector::from_column_slice(qdot);
    let mass = mass_matrix(model, q);
    let mv = &mass * &v;
    let mut w = 0.5 * v.dot(&mv);
    for i in 0..m {
        let x = xi.get(i).copied().unwrap_or(0.0);
        w += 0.5 * gains.kp[i] * e[i] * e[i]
            + gains.ki[i] * e[i] * x
            + 0.5 * alpha * gains.ki[i] * x * x;
    }
    if alpha > 0.0 {
        let jplus = pseudo_inverse(&j)?;
        w += alpha * mv.dot(&(jplus * e));
    }
    Some(w)
}

/// λ_min(D), D = (B − C/α) − α²J⁺ᵀMJ⁺ (module doc): W is positive definite at θ
/// when it is positive. For α = 0 (the PD's energy) it is λ_min(B).
pub fn lyapunov_definite_margin(
    model: &Model,
    target: &TaskTarget,
    gains: &TaskSpaceGains,
    alpha: f64,
    q: &[f64],
) -> Option<f64> {
    let m = target.axes.len();
    let mut d = DMatrix::from_diagonal(&DVector::from_fn(m, |i, _| {
        if alpha > 0.0 {
            gains.kp[i] - gains.ki[i] / alpha
        } else {
            gains.kp[i]
        }
    }));
    if alpha > 0.0 {
        let (_, j) = target.kinematics(model, q);
        let jplus = pseudo_inverse(&j)?;
        let mass = mass_matrix(model, q);
        d -= alpha * alpha * (jplus.transpose() * mass * &jplus);
    }
    let d = 0.5 * (&d + d.transpose());
    Some(
        d.symmetric_eigenvalues()
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min),
    )
}

/// 4PS − α²λ_M{A}²/σ_min(J)² of condition 3 (module doc) at θ, with λ_max{M} the
/// robot's bound: the quadratic part of Ẇ is negative definite where it is
/// positive; −∞ when P ≤ 0 or S ≤ 0. `None` where J is singular.
pub fn quadratic_part_margin(
    gains: &TaskSpaceGains,
    alpha: f64,
    lambda_max: f64,
    sigma_min: f64,
) -> Option<f64> {
    if sigma_min <= 0.0 {
        return None;
    }
    let a_min = gains.kd.iter().copied().fold(f64::INFINITY, f64::min);
    let a_max = gains.kd.iter().copied().fold(0.0, f64::max);
    let p = a_min - alpha * lambda_max;
    let s = gains
        .kp
        .iter()
        .zip(&gains.ki)
        .map(|(b, c)| alpha * b - c)
        .fold(f64::INFINITY, f64::min);
    // 4PS > K² means a definite quadratic part only with P > 0 and S > 0 (a review
    // found it positive with both negative).
    if p <= 0.0 || s <= 0.0 {
        return Some(f64::NEG_INFINITY);
    }
    let cross = alpha * a_max / sigma_min;
    Some(4.0 * p * s - cross * cross)
}

/// J⁺ = Jᵀ(JJᵀ)⁻¹ (n × m), `None` when JJᵀ is not invertible.
pub fn pseudo_inverse(j: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let jjt = j * j.transpose();
    let inv = jjt.cholesky()?.inverse();
    Some(j.transpose() * inv)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::presets::Arimoto3dof;

    fn arm() -> Model {
        Arimoto3dof::EXAMPLE.model("arimoto_3dof").expect("preset")
    }

    /// x = (θ, θ̇, ξ) moved by h along the closed loop's vector field (exact
    /// compensation, torque delivered).
    fn flow(
        model: &Model,
        target: &TaskTarget,
        gains: &TaskSpaceGains,
        x: &(Vec<f64>, Vec<f64>, Vec<f64>),
        h: f64,
    ) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (q, v, xi) = x;
        let pid = TaskSpacePid {
            model,
            target,
            gains,
        };
        let tau = pid.torque(0.0, q, v, xi);
        let a = crate::model::dynamics::aba(model, q, v, &tau).expect("M ≻ 0");
        let e = target.error(model, q);
        (
            q.iter().zip(v).map(|(q, v)| q + h * v).collect(),
            v.iter().zip(a.iter()).map(|(v, a)| v + h * a).collect(),
            xi.iter().zip(e.iter()).map(|(x, e)| x + h * e).collect(),
        )
    }

    /// Ẇ of the module doc, term by term, with ∂M/∂θ and dJ⁺/dt by central
    /// differences; `printed` gives (58) as the paper prints it instead (αθ̇ᵀMθ̇ for
    /// the second term, −(∂T/∂θ)ᵀJ⁺e for the fifth).
    fn derivative_formula(
        model: &Model,
        target: &TaskTarget,
        gains: &TaskSpaceGains,
        alpha: f64,
        x: &(Vec<f64>, Vec<f64>, Vec<f64>),
        printed: bool,
    ) -> f64 {
        let (q, v, _) = x;
        let n = q.len();
        let vd = DVector::from_column_slice(v);
        let mass = mass_matrix(model, q);
        let (_, j) = target.kinematics(model, q);
        let jp = pseudo_inverse(&j).expect("regular");
        let e = target.error(model, q);
        let a = DMatrix::from_diagonal(&DVector::from_column_slice(&gains.kd));
        let h = 1e-6;
        let shifted = |s: f64| -> Vec<f64> { q.iter().zip(v).map(|(q, v)| q + s * v).collect() };
        let jp_at = |q: &[f64]| pseudo_inverse(&target.kinematics(model, q).1).expect("regular");
        let djp = (jp_at(&shifted(h)) - jp_at(&shifted(-h))) / (2.0 * h);
        // (∂T/∂θ)ₖ = ½θ̇ᵀ(∂M/∂θₖ)θ̇.
        let dt_dtheta = DVector::from_fn(n, |k, _| {
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[k] += h;
            qm[k] -= h;
            let dm = (mass_matrix(model, &qp) - mass_matrix(model, &qm)) / (2.0 * h);
            0.5 * vd.dot(&(dm * &vd))
        });
        let pi = &jp * &j;
        let stiff = DVector::from_fn(e.len(), |i, _| (alpha * gains.kp[i] - gains.ki[i]) * e[i]);
        let second = if printed {
            alpha * vd.dot(&(&mass * &vd))
        } else {
            alpha * vd.dot(&(&mass * (&pi * &vd)))
        };
        let fifth = if printed {
            -dt_dtheta.dot(&(&jp * &e))
        } else {
            alpha * dt_dtheta.dot(&(&jp * &e))
        };
        -vd.dot(&(&a * &vd)) + second - e.dot(&stiff) - alpha * vd.dot(&(&a * (&jp * &e)))
            + fifth
            + alpha * vd.dot(&(&mass * (djp * &e)))
    }

    /// The module doc's Ẇ is the derivative of W (56) along the loop: it matches a
    /// central difference of W along the vector field, for n > m (the 3-joint arm on
    /// x and z, where Π ≠ I) and n = m (on x, y, z). The printed (58) does not, in
    /// either case (its ∂T/∂θ term is off for every n; its Π term only for n > m):
    /// the regression that pins the two slips the doc records. For α = 0, C = 0 it
    /// is the PD's V̇ = −θ̇ᵀAθ̇.
    #[test]
    fn the_derivative_of_w_is_the_corrected_58() {
        let model = arm();
        for (axes, y_d) in [
            (vec![Axis::X, Axis::Z], vec![0.4, 0.3]),
            (vec![Axis::X, Axis::Y, Axis::Z], vec![0.4, 0.1, 0.3]),
        ] {
            let m = axes.len();
            let target = TaskTarget { axes, y_d };
            let gains = TaskSpaceGains {
                kd: vec![6.0, 5.0, 4.0],
                kp: vec![300.0; m],
                ki: vec![40.0; m],
            };
            let alpha = 0.4;
            let mut printed_gap: f64 = 0.0;
            for (k, x) in [
                (
                    vec![0.3, 0.7, -0.9],
                    vec![0.8, -0.5, 1.1],
                    vec![0.02, -0.01, 0.03],
                ),
                (
                    vec![-1.1, 0.2, 1.4],
                    vec![-0.3, 1.2, 0.4],
                    vec![-0.05, 0.04, 0.0],
                ),
                (
                    vec![2.0, -0.6, 0.8],
                    vec![1.5, 0.9, -1.3],
                    vec![0.01, 0.01, -0.02],
                ),
            ]
            .into_iter()
            .map(|(q, v, xi)| (q, v, xi[..m].to_vec()))
            .enumerate()
            {
                let w = |x: &(Vec<f64>, Vec<f64>, Vec<f64>)| {
                    lyapunov(&model, &target, &gains, alpha, &x.0, &x.1, &x.2).expect("regular")
                };
                let h = 1e-6;
                let numeric = (w(&flow(&model, &target, &gains, &x, h))
                    - w(&flow(&model, &target, &gains, &x, -h)))
                    / (2.0 * h);
                let formula = derivative_formula(&model, &target, &gains, alpha, &x, false);
                let printed = derivative_formula(&model, &target, &gains, alpha, &x, true);
                assert!(
                    (numeric - formula).abs() <= 1e-5 * numeric.abs().max(1.0),
                    "m = {m}, state {k}: Ẇ = {numeric}, formula {formula}"
                );
                printed_gap = printed_gap.max((numeric - printed).abs() / numeric.abs().max(1.0));
            }
            assert!(
                printed_gap > 1e-3,
                "m = {m}: the printed (58) matched too ({printed_gap})"
            );
        }
        // The PD: α = 0, C = 0, V̇ = −θ̇ᵀAθ̇.
        let target = TaskTarget {
            axes: vec![Axis::X, Axis::Z],
            y_d: vec![0.4, 0.3],
        };
        let pd = TaskSpaceGains {
            kd: vec![6.0, 5.0, 4.0],
            kp: vec![300.0; 2],
            ki: vec![0.0; 2],
        };
        let x = (vec![0.3, 0.7, -0.9], vec![0.8, -0.5, 1.1], vec![0.0, 0.0]);
        let w = |x: &(Vec<f64>, Vec<f64>, Vec<f64>)| {
            lyapunov(&model, &target, &pd, 0.0, &x.0, &x.1, &x.2).expect("W")
        };
        let h = 1e-6;
        let numeric = (w(&flow(&model, &target, &pd, &x, h))
            - w(&flow(&model, &target, &pd, &x, -h)))
            / (2.0 * h);
        let dissipation: f64 = -x.1.iter().zip(&pd.kd).map(|(v, a)| a * v * v).sum::<f64>();
        assert!(
            (numeric - dissipation).abs() <= 1e-6 * dissipation.abs(),
            "V̇ = {numeric}, −θ̇ᵀAθ̇ = {dissipation}"
        );
    }

    /// J⁺ is a right inverse (JJ⁺ = I) and σ_min(J)² is λ_min(JJᵀ).
    #[test]
    fn the_pseudo_inverse_is_a_right_inverse() {
        let model = arm();
        let target = TaskTarget {
            axes: vec![Axis::X, Axis::Z],
            y_d: vec![0.0, 0.0],
        };
        let (_, j) = target.kinematics(&model, &[0.3, 0.7, -0.9]);
        let jp = pseudo_inverse(&j).expect("regular posture");
        let id = &j * &jp;
        assert!((id - DMatrix::identity(2, 2)).norm() < 1e-12);
        let s = smallest_singular_value(&j);
        let eig = (&j * j.transpose()).symmetric_eigenvalues();
        let least = eig.iter().copied().fold(f64::INFINITY, f64::min).sqrt();
        assert!((s - least).abs() < 1e-10, "{s} vs {least}");
        assert!(full_row_rank(&j));
    }

    /// Regression (review): σ_min as √λ_min(JJᵀ) read 6.6e-9 m at the 3-joint arm's
    /// straight elbow (q = (0.5, 0.5, 0), exactly singular for x, y, z), above the
    /// old absolute threshold 1e-9; by SVD and relative to σ_max it is singular.
    #[test]
    fn a_straight_elbow_is_singular_for_the_full_position() {
        let model = arm();
        let target = TaskTarget {
            axes: vec![Axis::X, Axis::Y, Axis::Z],
            y_d: vec![0.0; 3],
        };
        let (_, j) = target.kinematics(&model, &[0.5, 0.5, 0.0]);
        assert!(!full_row_rank(&j), "{:?}", singular_value_range(&j));
        let (least, most) = singular_value_range(&j);
        assert!(least <= RANK_TOLERANCE * most);
        let (_, j) = target.kinematics(&model, &[0.5, 0.5, 0.4]);
        assert!(full_row_rank(&j));
    }

    /// Regression (review): 4PS − K² is positive with P < 0 and S < 0 (A = I,
    /// λ_max = 1, b = 1, c = 2, σ = 2, α = 1.5 gave +0.44); it is −∞ there.
    #[test]
    fn condition_3_needs_p_and_s_positive() {
        let gains = TaskSpaceGains {
            kd: vec![1.0],
            kp: vec![1.0],
            ki: vec![2.0],
        };
        let m = quadratic_part_margin(&gains, 1.5, 1.0, 2.0).expect("σ > 0");
        assert_eq!(m, f64::NEG_INFINITY);
    }
}
