//! Arimoto–Miyazaki's PD and PID with gravity compensation as [`Controller`]s: the
//! torque (7), (24) and the Lyapunov functions (the PD energy, W of (29)).

use crate::laws::report::StabilityReport;
use crate::laws::{ClosedLoop, Controller, LawName, Task};
use crate::model::dynamics::gravity_torque;

/// Gains of Arimoto–Miyazaki's PID with gravity compensation (24):
/// v = −A θ̇ − B(θ − θ₀) − C∫(θ − θ₀), with A = K_D, B = K_P, C = K_I.
#[derive(Debug, Clone, PartialEq)]
pub struct GravityCompensatedGains {
    /// B = K_P, N m/rad per joint.
    pub kp: Vec<f64>,
    /// A = K_D, N m s/rad per joint.
    pub kd: Vec<f64>,
    /// C = K_I, N m/(rad s) per joint; all zero for PD + gravity compensation.
    pub ki: Vec<f64>,
}

/// The PID law with gravity compensation (Sec. 2), certified by (32)–(34).
#[derive(Debug, Clone, PartialEq)]
pub struct Pid(pub GravityCompensatedGains);

/// The PD law with gravity compensation (Sec. 1): K_I is zero.
#[derive(Debug, Clone, PartialEq)]
pub struct Pd(pub GravityCompensatedGains);

impl GravityCompensatedGains {
    /// u = ĝ(q) − A q̇ − B q̃ − C ν, ĝ the controller model's gravity.
    fn torque(&self, cl: &ClosedLoop<'_>, q: &[f64], qd: &[f64], nu: &[f64]) -> Vec<f64> {
        let g = gravity_torque(cl.controller_model, q);
        (0..q.len())
            .map(|i| {
                g[i] - self.kd[i] * qd[i] - self.kp[i] * (q[i] - cl.q_d[i]) - self.ki[i] * nu[i]
            })
            .collect()
    }

    /// The PD energy V = ½q̇ᵀMq̇ + ½q̃ᵀBq̃ when K_I = 0 (exact only with ĝ = g), else
    /// Arimoto's W (29) = ½pᵀR⁻¹p + α pᵀe + ½eᵀBe + eᵀCξ + ½α ξᵀCξ with p = Mq̇ and
    /// ξ = ν + C⁻¹d, d = g(q_d) − ĝ(q_d) (the equilibrium C ν* = −d).
    fn lyapunov(
        &self,
        cl: &ClosedLoop<'_>,
        alpha: f64,
        q: &[f64],
        qd: &[f64],
        nu: &[f64],
    ) -> Option<f64> {
        let n = q.len();
        let (e, m, qdv, kinetic) = cl.kinetic_terms(q, qd);
        let d: Vec<f64> = {
            // d = f(0, θ₀) of (20): the gravity error and the bias at the target.
            let g = gravity_torque(cl.plant, cl.q_d);
            let gh = gravity_torque(cl.controller_model, cl.q_d);
            (0..n)
                .map(|i| g[i] - gh[i] + cl.bias.get(i).copied().unwrap_or(0.0))
                .collect()
        };
        let exact = d.iter().all(|v| v.abs() <= 1e-12);
        if self.ki.iter().all(|&c| c == 0.0) {
            return exact
                .then(|| kinetic + 0.5 * (0..n).map(|i| self.kp[i] * e[i] * e[i]).sum::<f64>());
        }
        if !exact && self.ki.iter().any(|&c| c <= 0.0) {
            return None;
        }
        let p = &m * &qdv;
        let xi: Vec<f64> = (0..n).map(|i| nu[i] + d[i] / self.ki[i]).collect();
        Some(
            kinetic
                + alpha * (0..n).map(|i| p[i] * e[i]).sum::<f64>()
                + (0..n)
                    .map(|i| {
                        0.5 * self.kp[i] * e[i] * e[i]
                            + e[i] * self.ki[i] * xi[i]
                            + 0.5 * alpha * self.ki[i] * xi[i] * xi[i]
                    })
                    .sum::<f64>(),
        )
    }

    fn lyapunov_function(&self) -> &'static str {
        if self.ki.iter().all(|&c| c == 0.0) {
            "energy ½q̇ᵀMq̇ + ½q̃ᵀK_Pq̃ (PD with exact gravity compensation)"
        } else {
            "Arimoto–Miyazaki (29)"
        }
    }

    fn stiffness(&self) -> Vec<f64> {
        self.kp.clone()
    }
}

/// The payload range of the task's model, if it has one.
fn payload_range(task: &Task<'_>) -> Option<[f64; 2]> {
    task.model.map(|m| m.robot.payload_range)
}

/// The closed-loop part of [`Controller`], the same for PD and PID.
macro_rules! gravity_compensated_loop {
    ($law:ty) => {
        impl crate::sim::LoopLaw for $law {
            fn torque(&self, cl: &ClosedLoop<'_>, q: &[f64], qd: &[f64], nu: &[f64]) -> Vec<f64> {
                self.0.torque(cl, q, qd, nu)
            }
            fn integral_rate(&self, error: f64) -> f64 {
                error
            }
            fn linear_gains(&self) -> Option<crate::sim::closed_loop::LinearGains> {
                // u = ĝ(q) − A q̇ − B q̃ − C ν and ν̇ = q̃ (24): linear but for ĝ.
                Some(crate::sim::closed_loop::LinearGains {
                    kp: self.0.kp.clone(),
                    kd: self.0.kd.clone(),
                    ki: self.0.ki.clone(),
                    compensates_gravity: true,
                })
            }
            fn damping(&self) -> &[f64] {
                &self.0.kd
            }
            fn stiffness(&self) -> Vec<f64> {
                self.0.stiffness()
            }
            fn lyapunov(
                &self,
                cl: &ClosedLoop<'_>,
                alpha: f64,
                q: &[f64],
                qd: &[f64],
                nu: &[f64],
            ) -> Option<f64> {
                self.0.lyapunov(cl, alpha, q, qd, nu)
            }
            fn lyapunov_function(&self) -> &'static str {
                self.0.lyapunov_function()
            }
        }
    };
}

gravity_compensated_loop!(Pid);
gravity_compensated_loop!(Pd);

impl Controller for Pid {
    fn law(&self) -> LawName {
        LawName::PidGravityCompensation
    }

    /// (32)–(34) with the k_m of the bounds (a `check` on given bounds requires it; a
    /// model's bounds always have it).
    fn certificate(&self, task: &Task<'_>) -> StabilityReport {
        // Through DC motors without inductance the loop is (45): these gains with
        // A + G (module doc of `motors`).
        let gains = match task.motors {
            Some(m) => super::motors::effective_gains(&self.0, m),
            None => self.0.clone(),
        };
        // Bounds proved on the motion's box (issue #28): the region's certificate.
        let region = task
            .model
            .filter(|m| m.detail.domain_kind == crate::model::bounds::BoundsDomain::Motion)
            .map(|m| m.detail.domain.as_slice());
        // On the box the plant's viscous friction is the loop's damping, A + F_v
        // (`region`, "Viscous friction"), in place of the disturbance analysis's
        // cross term; the rest of the disturbance goes through the box's argument
        // (`region`, "Under a disturbance").
        let friction_as_damping = super::friction_is_damping(task);
        let viscous = task.friction.map_or(&[][..], |f| f.viscous.as_slice());
        let gains = if friction_as_damping {
            super::region::with_viscous_damping(&gains, viscous)
        } else {
            gains
        };
        let boxed = region
            .and(task.disturbance)
            .and_then(super::disturbance::Disturbance::on_box);
        let disturbance = if region.is_some() {
            boxed.as_ref()
        } else {
            task.disturbance
        };
        let mut report = match task.bounds.inertia_derivative_bound() {
            Some(k_m) => super::pid_certificate(
                task.bounds,
                k_m,
                &gains,
                task.q_d,
                task.q0,
                disturbance,
                region,
            ),
            None => {
                let mut report = super::pid_certificate(
                    task.bounds,
                    f64::INFINITY,
                    &gains,
                    task.q_d,
                    task.q0,
                    disturbance,
                    region,
                );
                report.block(
                    "bounds.k_m_missing",
                    "not certified: Arimoto–Miyazaki (34) needs k_m, a bound on ∂M/∂q",
                );
                report
            }
        };
        // A payload range the disturbance analysis covers is certified by it.
        if !task.disturbance.is_some_and(|d| d.covers_payload_range) {
            super::block_inexact_compensation(&mut report, payload_range(task));
        }
        if let Some(m) = task.motors {
            super::motors::certify(&mut report, &self.0, m);
        }
        super::push_start_torque(&mut report, &self.0, task);
        if let Some(region) = region {
            super::push_torque_on_region(&mut report, (&gains, &self.0), task, region);
        }
        if friction_as_damping {
            for note in &mut report.notes {
                if note.starts_with("assumes exact gravity compensation, no friction") {
                    *note = note.replacen(
                        "no friction",
                        "the plant's viscous friction as given (counted as damping, A + F_v), no Coulomb friction",
                        1,
                    );
                }
            }
            report.notes.push(format!(
                "the plant's viscous friction F_v = {viscous:?} N m s/rad is damping on the motion's box: the conditions are evaluated on the loop's damping {:?} (K_D{} + F_v; laws::arimoto::region, \"Viscous friction\")",
                gains.kd,
                if task.motors.is_some() { " + G" } else { "" }
            ));
        }
        if let Some(f) = task.friction.filter(|f| f.has_coulomb()) {
            report.block(
                "arimoto.coulomb_friction",
                format!(
                    "not certified: the plant has Coulomb friction (F_c = {:?} N m); Arimoto–Miyazaki's PID theorem needs the disturbance bounded as (21), ‖g‖ ≤ k₁‖e‖ + k₂‖p‖, which a torque of ±F_c that does not vanish at rest is not (the integral then hunts for the target; stick–slip is possible). pd_gravity_compensation is certified to within |eᵢ| ≤ F_c,ᵢ/bᵢ of the target; give friction.coulomb 0 if the drives compensate it",
                    f.coulomb
                ),
            );
        }
        report
    }

    /// The sampled-data certificate (`sampled`), once the whole certificate stands.
    fn complete(&self, report: &mut StabilityReport, task: &Task<'_>) {
        super::sampled::push_sampled_data(report, &self.0, true, task);
    }

    fn gravity_compensated(&self) -> Option<&GravityCompensatedGains> {
        Some(&self.0)
    }
}

impl Controller for Pd {
    fn law(&self) -> LawName {
        LawName::PdGravityCompensation
    }

    fn certificate(&self, task: &Task<'_>) -> StabilityReport {
        let gains = match task.motors {
            Some(m) => super::motors::effective_gains(&self.0, m),
            None => self.0.clone(),
        };
        let mut report = super::pd_certificate(task.bounds, &gains);
        super::block_inexact_compensation(&mut report, payload_range(task));
        if let Some(d) = task.disturbance {
            super::block_pd_disturbance(&mut report, d);
        }
        if let Some(m) = task.motors {
            super::motors::certify(&mut report, &self.0, m);
        }
        super::push_start_torque(&mut report, &self.0, task);
        if let Some(f) = task.friction.filter(|f| f.has_coulomb()) {
            super::pd_coulomb_offset(&mut report, &gains, f, task);
        }
        report
    }

    /// The sampled-data certificate (`sampled`), once the whole certificate stands.
    fn complete(&self, report: &mut StabilityReport, task: &Task<'_>) {
        super::sampled::push_sampled_data(report, &self.0, false, task);
    }

    fn gravity_compensated(&self) -> Option<&GravityCompensatedGains> {
        Some(&self.0)
    }
}
