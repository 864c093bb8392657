//! Kasac's saturated PID as a [`Controller`]: its gains, the torque it commands
//! (10)–(12), (56), and its Lyapunov function (20)–(21).

use nalgebra::DVector;

use crate::gains::Saturation;
use crate::laws::report::StabilityReport;
use crate::laws::{ClosedLoop, Controller, LawName, Task};
use crate::model::Model;
use crate::model::dynamics::gravity_torque;

/// Gains of Kasac's saturated PID (10)–(12), (56):
/// u = −Ψ_P(q̃)q̃ − K_D q̇ − K_I ν, ν̇ = s(q̃), ψ_P,i(x) = K_P,i + K̄_P,i·exp(−x²/(2σ_P)).
#[derive(Debug, Clone, PartialEq)]
pub struct SaturatedPidGains {
    /// K_P, N m/rad per joint (the constant part of Ψ_P).
    pub kp: Vec<f64>,
    /// K̄_P, N m/rad per joint (the shaped part of Ψ_P, eq. (56)); 0 disables shaping.
    pub kp_bar: Vec<f64>,
    /// σ_P, rad² (a variance: exp(−x²/(2σ_P))), eq. (56).
    pub sigma_p: f64,
    pub saturation: Saturation,
    /// K_D, N m s/rad per joint.
    pub kd: Vec<f64>,
    /// K_I, N m/(rad s) per joint.
    pub ki: Vec<f64>,
}

impl SaturatedPidGains {
    /// ψ_P,i(x) = K_P,i + K̄_P,i·exp(−x²/(2σ_P)), Kasac eq. (56).
    /// Without shaping (K̄_P,i = 0) the exponential is not evaluated: K_P,i + 0·e^… is
    /// K_P,i exactly for every finite error (issue #30: a third of the loop's
    /// right-hand side was this exp).
    pub fn proportional_gain(&self, joint: usize, error: f64) -> f64 {
        if self.kp_bar[joint] == 0.0 && error.is_finite() {
            return self.kp[joint];
        }
        self.kp[joint] + self.kp_bar[joint] * (-error * error / (2.0 * self.sigma_p)).exp()
    }
}

impl Controller for SaturatedPidGains {
    fn law(&self) -> LawName {
        LawName::SaturatedPid
    }

    /// The certificate of the loop: with viscous friction F_v on the plant
    /// (issue #27), M q̈ + C q̇ + g = u − F_v q̇ is this law with K_D + F_v exactly, so
    /// the conditions are those gains'; Coulomb friction has no place in Kasac's
    /// Lyapunov argument (a discontinuous torque that does not vanish at rest, which
    /// the integral of a saturated error need not overcome in finite time), and
    /// withholds the certificate (`kasac.coulomb_friction`).
    fn certificate(&self, task: &Task<'_>) -> StabilityReport {
        let mut report = super::check::certificate_for_task(&self.with_friction(task), task);
        if let Some(f) = task.friction {
            if f.has_viscous() {
                report.notes.push(format!(
                    "the plant's viscous friction adds to K_D: the conditions are the loop's, K_D + F_v = {:?}",
                    self.with_friction(task).kd
                ));
            }
            if f.has_coulomb() {
                report.block(
                    "kasac.coulomb_friction",
                    format!(
                        "not certified: the plant has Coulomb friction (F_c = {:?} N m), which Kasac's theorem does not cover (it assumes no friction; a torque of ±F_c that does not vanish at rest has no bound of the form its proof needs); give friction.coulomb 0 if the drives compensate it",
                        f.coulomb
                    ),
                );
            }
        }
        report
    }

    fn complete(&self, report: &mut StabilityReport, task: &Task<'_>) {
        super::check::complete(&self.with_friction(task), report, task);
        super::sampled::push_sampled_data(report, self, task);
        // The nearest certified gains are the loop's: the controller's K_D is theirs
        // less the plant's viscous friction.
        if let (Some(f), Some(fields)) = (task.friction, report.kasac.as_mut())
            && f.has_viscous()
            && let Some(n) = fields.nearest_certified.as_mut()
        {
            for (kd, fv) in n.kd.iter_mut().zip(&f.viscous) {
                *kd = (*kd - fv).max(0.0);
            }
        }
    }

    fn saturation(&self) -> Saturation {
        self.saturation
    }
}

impl crate::sim::LoopLaw for SaturatedPidGains {
    fn torque(&self, cl: &ClosedLoop<'_>, q: &[f64], qd: &[f64], nu: &[f64]) -> Vec<f64> {
        let mut u = vec![0.0; q.len()];
        self.torque_into(cl, q, qd, nu, &mut u);
        u
    }

    fn torque_into(&self, cl: &ClosedLoop<'_>, q: &[f64], qd: &[f64], nu: &[f64], out: &mut [f64]) {
        for (i, u) in out.iter_mut().enumerate() {
            let e = q[i] - cl.q_d[i];
            *u = -self.proportional_gain(i, e) * e - self.kd[i] * qd[i] - self.ki[i] * nu[i];
        }
    }

    fn integral_rate(&self, error: f64) -> f64 {
        self.saturation.eval(error)
    }

    fn integral_rate_is(&self, saturation: Saturation) -> bool {
        self.saturation == saturation
    }

    fn damping(&self) -> &[f64] {
        &self.kd
    }

    fn stiffness(&self) -> Vec<f64> {
        self.kp
            .iter()
            .zip(&self.kp_bar)
            .map(|(a, b)| a + b)
            .collect()
    }

    /// Kasac's V = V₁ + V₂ (20)–(21) in the shifted integral z = ν + K_I⁻¹g(q_d)
    /// (the equilibrium K_I ν* = −g(q_d), (16)–(18)), with U(q) − U(q_d) by
    /// Gauss–Legendre quadrature of g along the segment from q_d to q.
    fn lyapunov(
        &self,
        cl: &ClosedLoop<'_>,
        alpha: f64,
        q: &[f64],
        qd: &[f64],
        nu: &[f64],
    ) -> Option<f64> {
        let n = q.len();
        if self.ki.iter().any(|&k| k <= 0.0) {
            return None;
        }
        let (e, m, qdv, kinetic) = cl.kinetic_terms(q, qd);
        let s = &self.saturation;
        let sv = DVector::from_iterator(n, e.iter().map(|&x| s.eval(x)));
        let g_d = gravity_torque(cl.plant, cl.q_d);
        let z: Vec<f64> = (0..n).map(|i| nu[i] + g_d[i] / self.ki[i]).collect();
        let v1 = kinetic
            + alpha * sv.dot(&(&m * &qdv))
            // The loop's damping: the controller's K_D plus the plant's F_v (the
            // certificate's α is the loop's; review of issue #27).
            + alpha
                * (0..n)
                    .map(|i| (self.kd[i] + cl.viscous.get(i).copied().unwrap_or(0.0)) * s.integral(e[i]))
                    .sum::<f64>();
        let du = potential_difference(cl.plant, cl.q_d, q);
        let sigma_p = self.sigma_p;
        let v2 = (0..n)
            .map(|i| {
                0.5 * self.kp[i] * e[i] * e[i] - e[i] * g_d[i]
                    + self.kp_bar[i] * sigma_p * (1.0 - (-e[i] * e[i] / (2.0 * sigma_p)).exp())
                    + e[i] * self.ki[i] * z[i]
                    + 0.5 * alpha * self.ki[i] * z[i] * z[i]
            })
            .sum::<f64>()
            + du;
        Some(v1 + v2)
    }

    fn lyapunov_function(&self) -> &'static str {
        "Kasac et al. (20)–(21)"
    }
}

fn gauss_legendre_8() -> ([f64; 8], [f64; 8]) {
    // Nodes and weights on [−1, 1].
    let x = [
        -0.960_289_856_497_536_3,
        -0.796_666_477_413_626_7,
        -0.525_532_409_916_329,
        -0.183_434_642_495_649_8,
        0.183_434_642_495_649_8,
        0.525_532_409_916_329,
        0.796_666_477_413_626_7,
        0.960_289_856_497_536_3,
    ];
    let w = [
        0.101_228_536_290_376_26,
        0.222_381_034_453_374_47,
        0.313_706_645_877_887_3,
        0.362_683_783_378_362,
        0.362_683_783_378_362,
        0.313_706_645_877_887_3,
        0.222_381_034_453_374_47,
        0.101_228_536_290_376_26,
    ];
    (x, w)
}

/// U(q) − U(q_d) = ∫₀¹ g(q_d + t·q̃)·q̃ dt (g = ∂U/∂q), by 2 × 8-point Gauss–Legendre.
fn potential_difference(model: &Model, q_d: &[f64], q: &[f64]) -> f64 {
    let (x, w) = gauss_legendre_8();
    let e: Vec<f64> = q.iter().zip(q_d).map(|(a, b)| a - b).collect();
    let mut total = 0.0;
    for half in [0.0, 0.5] {
        for (xi, wi) in x.iter().zip(&w) {
            let t = half + 0.25 * (xi + 1.0);
            let p: Vec<f64> = q_d.iter().zip(&e).map(|(a, b)| a + t * b).collect();
            let g = gravity_torque(model, &p);
            total += 0.25 * wi * g.iter().zip(&e).map(|(a, b)| a * b).sum::<f64>();
        }
    }
    total
}

impl SaturatedPidGains {
    /// The loop's gains: K_D + F_v with the task's viscous friction (itself without).
    pub(crate) fn with_friction(&self, task: &Task<'_>) -> Self {
        match task.friction.filter(|f| f.has_viscous()) {
            None => self.clone(),
            Some(f) => Self {
                kd: self
                    .kd
                    .iter()
                    .enumerate()
                    .map(|(i, k)| k + f.viscous.get(i).copied().unwrap_or(0.0))
                    .collect(),
                ..self.clone()
            },
        }
    }
}
