//! Arimoto–Miyazaki Sec. 3: armature-controlled DC motors between the controller and
//! the joints (issue #16).
//!
//! # The motor, in joint-torque units
//! Motor k (armature resistance R_k, inductance L_k, torque constant K_k, gear
//! ratio N_k = motor turns per joint turn) obeys (39)–(41):
//! L_k i̇_k + R_k i_k + K_k ω_k = v_k with ω_k = N_k θ̇_k, and it drives its joint with
//! the torque τ_k = N_k K_k i_k. (The paper writes θ̇ = r_k ω_k, i.e. r_k = 1/N_k,
//! and takes the motor torque K_k i_k as the joint's, (40), so its ζ = K²/(rR) grows
//! like N where the joint sees N²; through a gear the joint torque is N K i by
//! the balance of power, so gaintune's constants are the paper's with K_k replaced
//! by N_k K_k and r_k = 1. With N = 1 they are the paper's exactly.) Multiplying the
//! circuit equation by N_k K_k / R_k:
//!
//! ```text
//! ε_k τ̇_k + τ_k = γ_k v_k − ζ_k θ̇_k,
//! ε_k = L_k/R_k (46),  ζ_k = (N_k K_k)²/R_k,  γ_k = N_k K_k/R_k   (42)
//! ```
//!
//! The controller of (44) sends the voltage v = Γ⁻¹(ĝ(θ) − Aθ̇ − B(θ − θ₀) − C∫(θ −
//! θ₀)) = Γ⁻¹τ_c: the torque the law asks for, scaled by the motor.
//!
//! # The rotor's inertia
//! A rotor of inertia J_m,k spins at N_k θ̇_k relative to its stator, so its kinetic
//! energy ½J_m(N θ̇)² adds D = diag(N_k²J_m,k) to the arm's inertia: the plant is
//! (M(θ) + D)θ̈ + … The paper's Sec. 3 does not model rotor inertia; this is the
//! high-gear-ratio model (Spong's reduced model; MuJoCo's and Pinocchio's
//! `armature`), and an assumption of the certificate: a rotor carried on link k − 1
//! also turns with that link, adding J_k(N_k e_k + a_k)(N_k e_k + a_k)ᵀ (a_k the
//! carried axes' cosines) instead of N_k²J_k e_k e_kᵀ, an error of relative order
//! 1/N (a review found λ_max{M + D} 0.46 against 0.59 on the Pelican with N = 1,
//! J_m = 0.1). Below [`MIN_GEAR_RATIO_FOR_ROTOR_INERTIA`] the request is not
//! certified (`arimoto.rotor_coupling`). `motors.rotor_inertia` puts D on the
//! model's diagonal (`Model::armature`: CRBA, RNEA and ABA include it), so the
//! simulated arm, the tuner's shaping (Mᵢᵢ + Dᵢᵢ) and (A.10)'s r₁₁ carry it. The
//! bounds are not searched again: D is constant, so Ṁ, the Christoffel terms and g
//! are unchanged (k_c, k_g, k_m stay), and Weyl's inequalities give λ_max{M + D} ≤
//! λ_max{M} + maxₖ Dₖₖ and λ_min{M + D} ≥ λ_min{M} + minₖ Dₖₖ for every θ: sound
//! bounds stay sound, and the certificate's conditions are evaluated on them.
//!
//! # No inductance (ε = 0): certified, with the back-EMF as damping
//! With ε_k = 0 the torque is algebraic, τ = τ_c − Gθ̇, G = diag(ζ_k), so the closed
//! loop is (45): exactly (27) with A replaced by A + G, as long as the command is
//! not clamped by `u_max` (the simulator clamps τ_c, a voltage limit in torque units,
//! and sat(τ_c) − Gθ̇ is not sat(τ_c − Gθ̇); the certificate assumes the voltage is
//! delivered, as it says). G is diagonal and positive,
//! so every condition of (32)–(34) (and of the disturbance analysis, and PD's) holds
//! for the motor-driven loop exactly when it holds for the gains (A + G, B, C): the
//! certificate is the law's on those gains, word for word the paper's conclusion
//! after (45). Its conditions are reported with λ_m{A + G} where they read λ_m{A}.
//!
//! # Inductance (ε > 0): not certified
//! With ε > 0 the currents are states and the loop is the singularly perturbed
//! system (47). The paper argues stability for ε "sufficiently small" through the
//! stability theorem for singular perturbations, without a bound on ε ("a precise
//! discussion will be presented elsewhere"), and its appendix proves one joint only
//! (the base, PD, no gravity) with O(√ε) terms left unbounded. No computable bound on
//! ε is proved here either, so gaintune does not certify such a request
//! (`arimoto.motor_inductance`). It reports the reduced (ε = 0) loop's conditions,
//! which the motor-driven loop approaches as ε → 0, the time constants beside the
//! closed loop's fastest pole, and the appendix's base-joint condition (A.10)
//! a₁ + ζ₁ > max|ṙ₁₁| along `simulate`'s run (a sampled maximum, so evidence, not a
//! guarantee), whose simulation includes the electrical states.

use super::GravityCompensatedGains;
use crate::laws::report::StabilityReport;
use crate::model::Model;
use crate::model::dynamics::mass_matrix;
use crate::sim::MotorLag;

/// A request's motors as a response reports them.
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct MotorsReport {
    /// R, Ω per joint.
    pub resistance: Vec<f64>,
    /// L, H per joint.
    pub inductance: Vec<f64>,
    /// K, N m/A per joint.
    pub torque_constant: Vec<f64>,
    /// N, motor turns per joint turn.
    pub gear_ratio: Vec<f64>,
    /// `request`, `urdf` (its transmissions' reductions) or `default` (1).
    pub gear_ratio_source: &'static str,
    /// ζ = (N K)²/R, N m s/rad per joint: the back-EMF's damping.
    pub back_emf_damping: Vec<f64>,
    /// γ = N K/R, N m/V per joint: v = τ_c/γ.
    pub voltage_gain: Vec<f64>,
    /// J_m, kg m² per joint.
    pub rotor_inertia: Vec<f64>,
    /// N²J_m, kg m² per joint (kg for a prismatic joint, where N is in rad/m):
    /// added to M's diagonal (model and bounds).
    pub reflected_inertia: Vec<f64>,
}

impl Motors {
    /// What a response reports of them.
    pub fn report(&self) -> MotorsReport {
        MotorsReport {
            resistance: self.resistance.clone(),
            inductance: self.inductance.clone(),
            torque_constant: self.torque_constant.clone(),
            gear_ratio: self.gear_ratio.clone(),
            gear_ratio_source: self.gear_ratio_source,
            back_emf_damping: self.back_emf_damping(),
            voltage_gain: self.voltage_gain(),
            rotor_inertia: self.rotor_inertia.clone(),
            reflected_inertia: self.reflected_inertia(),
        }
    }
}

pub use crate::sim::BaseJointCondition;

/// Whether the appendix's analysis applies to the model's base joint: the first
/// joint is revolute, on the base, with its axis along gravity (so M does not depend
/// on θ₁ and gravity exerts no torque on it, as (48) needs).
pub fn base_joint_is_vertical(model: &Model) -> bool {
    let Some(j) = model.joints.first() else {
        return false;
    };
    let axis = j.origin.rotation * j.axis;
    let g = model.gravity;
    j.parent.is_none()
        && j.kind == crate::model::JointKind::Revolute
        && g.norm() > 0.0
        && axis.cross(&g).norm() <= 1e-9 * g.norm() * axis.norm()
}

/// (A.10) along a run's samples (q, q̇), for the base joint's a₁ = `base_damping`:
/// ṙ₁₁ by a central difference of M₁₁ along q̇ (exact to O(h²), h = 1e-6 s of
/// motion). `Err` (why) when the appendix does not apply: the first joint does not
/// turn about gravity ([`base_joint_is_vertical`]), or it is coupled to the others
/// (M₁ⱼ ≠ 0 for some j > 1 at a sample: (48)'s θ̇₁ = p₁/r₁₁ needs M₁ⱼ = 0). The
/// appendix's base joint is PD (49); a K_I,1 > 0 is outside it, which the report's
/// note says. `Ok(None)`: no inductance (the case (42), certified without it).
pub fn base_joint_condition(
    model: &Model,
    base_damping: f64,
    motors: &Motors,
    q: &[Vec<f64>],
    qdot: &[Vec<f64>],
) -> Result<Option<BaseJointCondition>, &'static str> {
    if motors.current_loop_free() {
        return Ok(None);
    }
    if !base_joint_is_vertical(model) {
        return Err(
            "the first joint does not turn about gravity (M then depends on θ₁, or gravity acts on it)",
        );
    }
    let coupled = q.iter().any(|q| {
        let m = mass_matrix(model, q);
        (1..m.ncols()).any(|j| m[(0, j)].abs() > 1e-9 * m[(0, 0)].abs())
    });
    if coupled {
        return Err(
            "the first joint is coupled to the others (M₁ⱼ ≠ 0 for some j > 1 along the run), so (48)'s θ̇₁ = p₁/r₁₁ does not hold",
        );
    }
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for (q, v) in q.iter().zip(qdot) {
        let ahead: Vec<f64> = q.iter().zip(v).map(|(a, b)| a + h * b).collect();
        let behind: Vec<f64> = q.iter().zip(v).map(|(a, b)| a - h * b).collect();
        let rate =
            (mass_matrix(model, &ahead)[(0, 0)] - mass_matrix(model, &behind)[(0, 0)]) / (2.0 * h);
        if rate.is_finite() {
            worst = worst.max(rate.abs());
        }
    }
    let damping = base_damping + motors.back_emf_damping().first().copied().unwrap_or(0.0);
    Ok(Some(BaseJointCondition {
        damping,
        max_inertia_rate: worst,
        holds: damping > worst,
    }))
}

/// The joints' armature-controlled DC motors, validated (every entry finite; R, K,
/// N > 0; L ≥ 0), one per joint.
#[derive(Debug, Clone, PartialEq)]
pub struct Motors {
    /// R_k, Ω (typical 0.1–10).
    pub resistance: Vec<f64>,
    /// L_k, H (default 0; typical 1e-4–1e-2).
    pub inductance: Vec<f64>,
    /// K_k, N m/A (equal to the back-EMF constant in V s/rad; typical 0.01–1).
    pub torque_constant: Vec<f64>,
    /// N_k, motor turns per joint turn (default 1; typical 1–200).
    pub gear_ratio: Vec<f64>,
    /// J_m,k, kg m²: the rotor's inertia about its own axis (default 0; typical
    /// 1e-6–1e-3). The joint sees N_k²J_m,k on M's diagonal (`reflected_inertia`).
    pub rotor_inertia: Vec<f64>,
    /// Where `gear_ratio` came from: `request`, `urdf` (the `<transmission>`s'
    /// `mechanicalReduction`, issue #27, 1 where a joint has none) or `default` (1).
    pub gear_ratio_source: &'static str,
}

impl Motors {
    /// N_k²J_m,k, kg m²: the rotor's inertia reflected through its gear, added to
    /// Mₖₖ (the joint turns N_k times slower than the rotor, so its kinetic energy
    /// ½J_m(N q̇)² is ½(N²J_m)q̇²).
    pub fn reflected_inertia(&self) -> Vec<f64> {
        self.gear_ratio
            .iter()
            .zip(&self.rotor_inertia)
            .map(|(n, j)| n * n * j)
            .collect()
    }

    /// ζ_k = (N_k K_k)²/R_k, N m s/rad: the back-EMF's damping (42).
    pub fn back_emf_damping(&self) -> Vec<f64> {
        (0..self.resistance.len())
            .map(|k| (self.gear_ratio[k] * self.torque_constant[k]).powi(2) / self.resistance[k])
            .collect()
    }

    /// γ_k = N_k K_k/R_k, N m/V: joint torque per volt at standstill (42).
    pub fn voltage_gain(&self) -> Vec<f64> {
        (0..self.resistance.len())
            .map(|k| self.gear_ratio[k] * self.torque_constant[k] / self.resistance[k])
            .collect()
    }

    /// ε_k = L_k/R_k, s (46).
    pub fn time_constant(&self) -> Vec<f64> {
        self.inductance
            .iter()
            .zip(&self.resistance)
            .map(|(l, r)| l / r)
            .collect()
    }

    /// Whether every inductance is zero (the case (42)–(45), which is certified).
    pub fn current_loop_free(&self) -> bool {
        self.inductance.iter().all(|l| *l == 0.0)
    }

    /// What the simulator needs: ζ, ε, and the torque the motors deliver at t = 0,
    /// `initial_torque` (the arm held at rest at q0 before the step: ĝ(q0)).
    pub fn lag(&self, initial_torque: &[f64]) -> MotorLag {
        MotorLag {
            back_emf_damping: self.back_emf_damping(),
            time_constant: self.time_constant(),
            initial_torque: initial_torque.to_vec(),
        }
    }
}

/// The gains of the loop the joints see through the motors: A + G (45).
pub fn effective_gains(
    gains: &GravityCompensatedGains,
    motors: &Motors,
) -> GravityCompensatedGains {
    let zeta = motors.back_emf_damping();
    GravityCompensatedGains {
        kp: gains.kp.clone(),
        kd: gains.kd.iter().zip(&zeta).map(|(a, z)| a + z).collect(),
        ki: gains.ki.clone(),
    }
}

/// Adds what the motors change to a certificate computed on [`effective_gains`]:
/// the constants, the voltage law (44), and the block when an inductance is not
/// zero.
/// The least gear ratio at which a given rotor inertia is certified as the diagonal
/// N²J_m (module doc): the neglected coupling is then at most a tenth of the
/// reflected term, relatively.
pub const MIN_GEAR_RATIO_FOR_ROTOR_INERTIA: f64 = 10.0;

pub fn certify(report: &mut StabilityReport, gains: &GravityCompensatedGains, motors: &Motors) {
    let zeta = motors.back_emf_damping();
    let gamma = motors.voltage_gain();
    let eps = motors.time_constant();
    report.notes.push(format!(
        "motors (Arimoto–Miyazaki Sec. 3): the controller sends v = Γ⁻¹(ĝ − Aθ̇ − B q̃ − C∫q̃) (44) with γ = N K/R = {gamma:?} N m/V; the back-EMF adds the damping ζ = (N K)²/R = {zeta:?} N m s/rad, so the conditions are evaluated on A + G = {:?} (45)",
        effective_gains(gains, motors).kd
    ));
    let reflected = motors.reflected_inertia();
    if reflected.iter().any(|d| *d > 0.0) {
        report.notes.push(format!(
            "the rotors add N²J_m = {reflected:?} kg m² to M's diagonal: the bounds used are those of M + D (λ_max{{M}} + max, λ_min{{M}} + min, by Weyl's inequalities; k_c, k_g, k_m unchanged), and the simulated arm carries it"
        ));
        let low: Vec<String> = motors
            .gear_ratio
            .iter()
            .zip(&motors.rotor_inertia)
            .enumerate()
            .filter(|(_, (n, j))| **j > 0.0 && **n < MIN_GEAR_RATIO_FOR_ROTOR_INERTIA)
            .map(|(k, (n, _))| format!("joint {} (N = {n})", k + 1))
            .collect();
        if !low.is_empty() {
            report.block(
                "arimoto.rotor_coupling",
                format!(
                    "not certified: the rotor inertia is modelled as N²J_m on M's diagonal, which neglects a rotor's coupling with the link that carries it (relative order 1/N); with gear ratios below {MIN_GEAR_RATIO_FOR_ROTOR_INERTIA} ({}) that coupling is not small, and the bounds do not cover it",
                    low.join(", ")
                ),
            );
        }
    }
    if !motors.current_loop_free() {
        let slowest = eps.iter().copied().fold(0.0, f64::max);
        report.block(
            "arimoto.motor_inductance",
            format!(
                "not certified: with armature inductance (ε = L/R = {eps:?} s, the slowest {slowest:.3e} s) the loop is the singularly perturbed system (47), which Arimoto–Miyazaki show stable only for ε \"sufficiently small\", with no bound on ε; the conditions shown are the reduced loop's (ε = 0, (45)), which this one approaches as ε → 0 (simulate includes the currents, and evaluates the base joint's (A.10))"
            ),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (42) by hand for one motor: R = 2 Ω, K = 0.1 N m/A, N = 50, L = 4 mH:
    /// ζ = (50·0.1)²/2 = 12.5 N m s/rad, γ = 50·0.1/2 = 2.5 N m/V, ε = 2 ms.
    #[test]
    fn the_motor_constants_are_those_of_eq_42_through_the_gear() {
        let m = Motors {
            resistance: vec![2.0],
            inductance: vec![4e-3],
            torque_constant: vec![0.1],
            gear_ratio: vec![50.0],
            rotor_inertia: vec![2e-5],
            gear_ratio_source: "request",
        };
        assert!((m.back_emf_damping()[0] - 12.5).abs() < 1e-12);
        // N²J_m = 2500·2e-5 = 0.05 kg m².
        assert!((m.reflected_inertia()[0] - 0.05).abs() < 1e-15);
        assert!((m.voltage_gain()[0] - 2.5).abs() < 1e-12);
        assert!((m.time_constant()[0] - 2e-3).abs() < 1e-15);
        assert!(!m.current_loop_free());
        let g = GravityCompensatedGains {
            kp: vec![10.0],
            kd: vec![1.0],
            ki: vec![0.5],
        };
        assert_eq!(effective_gains(&g, &m).kd, vec![13.5]);
    }
}
