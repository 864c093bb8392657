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
//! # What the paper proves, re-derived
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
//! 1. αbᵢ > cᵢ for every axis, i.e. α > α_lo = maxᵢ cᵢ/bᵢ (the paper's αB > C;
//!    `task_space.integral_below_stiffness`), with
//! 2. λ_m{A} > αλ_max{M}, i.e. α < α_hi = λ_m{A}/λ_max{M} (the paper's A > αR, in
//!    the sufficient form that survives Π ≠ I; `task_space.damping_above_inertia`),
//!    so that an α exists: α_lo < α_hi (`task_space.alpha_interval`), and
//! 3. the cross term −αθ̇ᵀAJ⁺e is dominated: with P = λ_m{A} − αλ_max{M} and
//!    S = minᵢ(αbᵢ − cᵢ), 4PS > α²λ_M{A}²/σ_min(J)², which depends on θ through
//!    σ_min(J) and is evaluated along the simulated run only
//!    (`quadratic_part_definite`, a sampled quantity).
//!
//! W itself is positive definite in (θ̇, e, ξ) when αbᵢ > cᵢ (the ξ block's Schur
//! complement is B − C/α) and the m × m matrix D = (B − C/α) − α²J⁺ᵀMJ⁺ ≻ 0 (the
//! (θ̇, e) block's Schur complement on M); λ_min(D) is reported along the run
//! (`lyapunov_definite_margin`, sampled).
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
//! it, and a test holds it to that identity.

pub mod answer;

use std::borrow::Cow;

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use crate::model::Model;
use crate::model::dynamics::{gravity_torque, mass_matrix, tip_jacobian};
use crate::report::Condition;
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

    /// e = F(θ) − y₀.
    pub fn error(&self, model: &Model, q: &[f64]) -> DVector<f64> {
        let (y, _) = self.kinematics(model, q);
        y - DVector::from_column_slice(&self.y_d)
    }
}

/// σ_min(J) = √λ_min(JJᵀ), m: the distance of J from losing rank (0 at a singular
/// posture for the task).
pub fn smallest_singular_value(j: &DMatrix<f64>) -> f64 {
    let jjt = j * j.transpose();
    let eig = jjt.symmetric_eigenvalues();
    eig.iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
        .max(0.0)
        .sqrt()
}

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

/// The α at which W is evaluated along a run: 0 for the PD (W is then the energy V),
/// else the geometric mean of a nonempty interval (None when it is empty).
pub fn evaluation_alpha(gains: &TaskSpaceGains, lambda_max: f64) -> Option<f64> {
    let (lo, hi) = alpha_interval(gains, lambda_max);
    if gains.is_pd() {
        Some(0.0)
    } else if lo < hi && lo > 0.0 {
        Some((lo * hi).sqrt())
    } else {
        None
    }
}

/// Conditions 1 and 2 and the α interval of the module doc, at α's best case: 1 at
/// α = α_hi (its weakest demand), 2 at α = α_lo, and the interval's existence.
pub fn conditions(gains: &TaskSpaceGains, lambda_max: f64) -> Vec<Condition> {
    let (lo, hi) = alpha_interval(gains, lambda_max);
    let a_min = gains.kd.iter().copied().fold(f64::INFINITY, f64::min);
    // αbᵢ > cᵢ at the largest admissible α, hi: hi·bᵢ − cᵢ > 0 for all i.
    let integral = gains
        .kp
        .iter()
        .zip(&gains.ki)
        .map(|(b, c)| hi * b - c)
        .fold(f64::INFINITY, f64::min);
    vec![
        Condition::greater(
            "task_space.integral_below_stiffness",
            "Arimoto–Miyazaki (58): αB − C ≻ 0",
            "α_hi·bᵢ > cᵢ for every task axis (α_hi = λ_m{A}/λ_max{M}): αB − C ≻ 0 is possible for an α that condition 2 allows",
            integral,
            0.0,
        ),
        Condition::greater(
            "task_space.damping_above_inertia",
            "Arimoto–Miyazaki (58): A − αR ≻ 0, sufficient form λ_m{A} > αλ_max{M}",
            "λ_m{A} > α_lo·λ_max{M} (α_lo = maxᵢ cᵢ/bᵢ): A − αR ≻ 0 for an α that condition 1 allows",
            a_min,
            lo * lambda_max,
        ),
        Condition::greater(
            "task_space.alpha_interval",
            "Arimoto–Miyazaki (58): conditions 1 and 2 together",
            "α_hi = λ_m{A}/λ_max{M} > α_lo = maxᵢ cᵢ/bᵢ: some α makes both quadratic terms of Ẇ negative",
            hi,
            lo,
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
/// positive. `None` where J is singular.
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
        Arimoto3dof::DEFAULT.model("arimoto_3dof").expect("preset")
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
        let svd = j.clone().svd(false, false);
        let least = svd.singular_values.iter().copied().fold(f64::INFINITY, f64::min);
        assert!((s - least).abs() < 1e-10, "{s} vs {least}");
    }
}
