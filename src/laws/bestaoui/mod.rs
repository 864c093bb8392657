//! Bestaoui's decentralised PD and PID regulators (IEE Proc. D 136(4), 1989): a
//! two-level controller that tracks a trajectory.
//!
//! **Discrete level** (the "central processor", every Δ seconds, held in between):
//! the nominal torque Γᵈᵐ = Â(q_dᵐ)q̈_dᵐ + B̂(q_dᵐ, q̇_dᵐ) + Ĝ(q_dᵐ) of (3) by
//! Newton–Euler on the *nominal* model (which may differ from the arm, as in the
//! paper's ±50 % load mass), and the coordination terms of (21), with e = q − q_d,
//! - PD:  wᵐ = −(Â(q_dᵐ) − A′(q_dᵐ))(p²eᵐ − 2pėᵐ),
//! - PID: wᵐ = −(Â(q_dᵐ) − A′(q_dᵐ))(−p³∫eᵐ + 3p²eᵐ − 3pėᵐ),
//!
//! where A′ is the diagonal of Â: w carries the coupling the local loops ignore.
//!
//! **Continuous level** (one loop per joint, (20) and (24)):
//! Γ = Γᵈᵐ + wᵐ + K_p(q_d − q) + K_v(q̇_d − q̇) [+ K_I∫(q_d − q)dt], with the gains of
//! (22) and (25) scheduled on the interpolated inertia diagonal M(τ) of (23):
//! - PD:  K_p = p²M, K_v = −2pM;
//! - PID: K_p = 3p²M, K_v = −3pM, K_I = −p³M;
//!
//! for a pole p < 0 (all gains positive). They place every joint's error poles at p
//! (a double pole for PD, a triple one for PID) when the model is exact:
//! ë + K₁ė + K₂e = 0 with K₁ = −2p, K₂ = p² (6), (8), and the PID analogue (7), (9)
//! (the transcription's signs in (8), (9) are OCR slips: `../shared/reference`).
//!
//! **The derivation of w (checked here, the paper prints it three times).** Splitting
//! Â = A′ + (Â − A′) in the computed-torque correction (4) (with (6)–(8): K₁ = −2p
//! multiplies the velocity error and K₂ = p² the position error, whichever way (4)
//! is typeset), ΔΓ = −Â(p²e − 2pė) gives the diagonal loops
//! K_p(q_d − q) + K_v(q̇_d − q̇) with K_p = p²A′, K_v = −2pA′, and the rest
//! −(Â − A′)(p²e − 2pė), which is (21) and agrees with (26). For PID, (5) with
//! K′₁ = −3p, K′₂ = 3p², K′₃ = −p³ gives −Â(3p²e − 3pė − p³∫e): (21)'s PID form.
//! Eqs. (15) and (16) as printed lack the leading minus sign of (21) and (26) (their
//! P and D terms have the wrong sign; (16)'s integral term then matches (21)):
//! this module follows (21), and a two-joint toy with an exact model confirms it
//! (the error obeys (s − p)² and (s − p)³ exactly; (15)'s sign leaves a 1.7e-2 error).
//!
//! **The inertia schedule** (17)–(19): with A⁰, Aᵐ, Aᶠ the nominal diagonal at
//! q_d(0), q_d(t_f/2) and q_d(t_f), Mᵢ(τ) = αᵢτ + βᵢ on two halves of τ = t/t_f:
//! αᵢ = 2(Aᵐᵢᵢ − A⁰ᵢᵢ), βᵢ = A⁰ᵢᵢ for τ ≤ ½; αᵢ = 2(Aᶠᵢᵢ − Aᵐᵢᵢ), βᵢ = 2Aᵐᵢᵢ − Aᶠᵢᵢ for
//! τ ≥ ½; held at its end value for t > t_f. Each half is linear, so Mᵢ > 0 over the
//! motion exactly when A⁰ᵢᵢ, Aᵐᵢᵢ, Aᶠᵢᵢ > 0 (M ≻ 0 makes them so).

pub mod answer;
pub mod problem;
pub mod request;
pub mod stability;
pub mod study;
pub mod tune;

use nalgebra::DMatrix;

use crate::model::Model;
use crate::model::dynamics::{mass_matrix, rnea};
use crate::sim::closed_loop::LoopController;
use crate::sim::reference::Reference;

/// PD (20)–(23) or PID (24)–(25).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    Pd,
    Pid,
}

/// The interpolated inertia diagonal M(τ) of (17)–(19), per joint.
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct InertiaSchedule {
    /// The nominal diagonal Aᵢᵢ at q_d(0), q_d(t_f/2), q_d(t_f), kg m² (kg for a
    /// prismatic joint).
    pub start: Vec<f64>,
    pub middle: Vec<f64>,
    pub end: Vec<f64>,
    /// [αᵢ, βᵢ] for τ ≤ ½ (18) and for τ ≥ ½ (19).
    pub first_half: Vec<[f64; 2]>,
    pub second_half: Vec<[f64; 2]>,
    /// t_f, s.
    pub arrival: f64,
}

fn diagonal(m: &DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows()).map(|i| m[(i, i)]).collect()
}

impl InertiaSchedule {
    /// The schedule of the nominal model along the reference (computed offline).
    pub fn new(nominal: &Model, reference: &dyn Reference) -> Self {
        let t_f = reference.arrival();
        let at = |t: f64| diagonal(&mass_matrix(nominal, &reference.at(t).0));
        let (start, middle, end) = (at(0.0), at(0.5 * t_f), at(t_f));
        let first_half = start
            .iter()
            .zip(&middle)
            .map(|(a0, am)| [2.0 * (am - a0), *a0])
            .collect();
        let second_half = middle
            .iter()
            .zip(&end)
            .map(|(am, af)| [2.0 * (af - am), 2.0 * am - af])
            .collect();
        Self {
            start,
            middle,
            end,
            first_half,
            second_half,
            arrival: t_f,
        }
    }

    /// M(τ) of (23) at time t (τ = t/t_f in [0, 1]).
    pub fn at(&self, t: f64) -> Vec<f64> {
        let tau = if self.arrival > 0.0 {
            (t / self.arrival).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let half = if tau <= 0.5 {
            &self.first_half
        } else {
            &self.second_half
        };
        half.iter().map(|[a, b]| a * tau + b).collect()
    }

    /// σᵐ: the least entry of M over the motion (its pieces are linear, so the least
    /// of the three knots), the paper's inf aᵐ (Sec. 5). Positive means M ≻ 0.
    pub fn least(&self) -> f64 {
        self.start
            .iter()
            .chain(&self.middle)
            .chain(&self.end)
            .copied()
            .fold(f64::INFINITY, f64::min)
    }

    /// σᴹ: the greatest entry of M over the motion.
    pub fn greatest(&self) -> f64 {
        self.start
            .iter()
            .chain(&self.middle)
            .chain(&self.end)
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// The regulator on a nominal model, tracking a reference.
pub struct DecentralisedRegulator<'a> {
    pub variant: Variant,
    /// The pole p < 0, 1/s.
    pub pole: f64,
    /// Δ, s: the discrete level's period.
    pub delta: f64,
    nominal: &'a Model,
    reference: &'a dyn Reference,
    pub schedule: InertiaSchedule,
    /// Held over [mΔ, (m+1)Δ): Γᵈᵐ and wᵐ.
    feedforward: Vec<f64>,
    coordination: Vec<f64>,
}

impl<'a> DecentralisedRegulator<'a> {
    /// The regulator; `pole` must be negative and `delta` positive (callers check).
    pub fn new(
        variant: Variant,
        pole: f64,
        delta: f64,
        nominal: &'a Model,
        reference: &'a dyn Reference,
    ) -> Self {
        let n = nominal.dof();
        Self {
            variant,
            pole,
            delta,
            nominal,
            reference,
            schedule: InertiaSchedule::new(nominal, reference),
            feedforward: vec![0.0; n],
            coordination: vec![0.0; n],
        }
    }

    /// The gains (K_p, K_v, K_I) per joint at time t, from M(τ) by (22) or (25);
    /// K_I is zero for PD.
    pub fn gains(&self, t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let p = self.pole;
        let m = self.schedule.at(t);
        let (kp, kv, ki) = match self.variant {
            Variant::Pd => (p * p, -2.0 * p, 0.0),
            Variant::Pid => (3.0 * p * p, -3.0 * p, -p * p * p),
        };
        (
            m.iter().map(|x| kp * x).collect(),
            m.iter().map(|x| kv * x).collect(),
            m.iter().map(|x| ki * x).collect(),
        )
    }
}

impl LoopController for DecentralisedRegulator<'_> {
    fn period(&self) -> Option<f64> {
        Some(self.delta)
    }

    fn update(&mut self, t: f64, q: &[f64], qd: &[f64], nu: &[f64]) {
        let (r, rd, rdd) = self.reference.at(t);
        let n = r.len();
        self.feedforward = rnea(self.nominal, &r, &rd, &rdd).iter().copied().collect();
        let a = mass_matrix(self.nominal, &r);
        let p = self.pole;
        // The bracket of (21), per joint, with e = q − q_d.
        let v: Vec<f64> = (0..n)
            .map(|j| {
                let (e, ed) = (q[j] - r[j], qd[j] - rd[j]);
                match self.variant {
                    Variant::Pd => p * p * e - 2.0 * p * ed,
                    Variant::Pid => -p * p * p * nu[j] + 3.0 * p * p * e - 3.0 * p * ed,
                }
            })
            .collect();
        self.coordination = (0..n)
            .map(|i| {
                -(0..n)
                    .filter(|&j| j != i)
                    .map(|j| a[(i, j)] * v[j])
                    .sum::<f64>()
            })
            .collect();
    }

    fn torque(&self, t: f64, q: &[f64], qd: &[f64], nu: &[f64]) -> Vec<f64> {
        let (r, rd, _) = self.reference.at(t);
        let (kp, kv, ki) = self.gains(t);
        (0..r.len())
            .map(|i| {
                // ∫(q_d − q)dt = −ν.
                self.feedforward[i]
                    + self.coordination[i]
                    + kp[i] * (r[i] - q[i])
                    + kv[i] * (rd[i] - qd[i])
                    - ki[i] * nu[i]
            })
            .collect()
    }

    fn reference(&self, t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        self.reference.at(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::presets::stanford_arm_3;
    use crate::sim::observers::ErrorNorms;
    use crate::sim::reference::PointToPoint;
    use crate::sim::tracking::{TrackingSettings, simulate_tracking};
    use crate::work::WorkLimit;

    fn motion() -> PointToPoint {
        PointToPoint::new(&[0.0, 0.0, 0.5], &[1.0, 1.0, 1.0], &[5.0; 3], &[7.5; 3]).expect("plans")
    }

    #[test]
    fn the_schedule_meets_the_nominal_diagonal_at_its_three_knots() {
        let model = stanford_arm_3().expect("preset");
        let r = motion();
        let s = InertiaSchedule::new(&model, &r);
        for (t, knot) in [
            (0.0, &s.start),
            (0.5 * r.arrival(), &s.middle),
            (r.arrival(), &s.end),
        ] {
            let exact = diagonal(&mass_matrix(&model, &r.at(t).0));
            for (m, e) in s.at(t).iter().zip(&exact) {
                assert!(
                    (m - e).abs() < 1e-12 * e.abs().max(1.0),
                    "{m} vs {e} at {t}"
                );
            }
            assert_eq!(knot, &exact);
        }
        assert!(s.least() > 0.0 && s.greatest() >= s.least());
    }

    /// With the exact model, Δ = δ and the arm starting on the reference, the
    /// computed torque cancels the dynamics up to the held feedforward's lag: the
    /// joint error stays tiny. A wrong sign anywhere in (20)–(25) makes it grow.
    #[test]
    fn on_the_exact_model_the_regulators_track_closely() {
        let model = stanford_arm_3().expect("preset");
        let r = motion();
        for variant in [Variant::Pd, Variant::Pid] {
            let mut c = DecentralisedRegulator::new(variant, -30.0, 0.0025, &model, &r);
            let mut norms = ErrorNorms::new(Some(&model), &r.q0, &r.qf, r.arrival());
            let settings = TrackingSettings {
                t_final: r.arrival() + 0.5,
                dt: 0.0025,
                max_steps: 1_000_000,
                limit: WorkLimit::none(),
                viscous: Vec::new(),
                coulomb: Vec::new(),
            };
            let run = simulate_tracking(&model, &mut c, &r.q0, &settings, &mut [&mut norms]);
            assert_eq!(run.status, crate::sim::tracking::TrackingStatus::Finished);
            assert!(
                norms.max_joint() < 2e-3,
                "{variant:?}: max error {}",
                norms.max_joint()
            );
            assert!(
                norms.final_joint() < 1e-4,
                "{variant:?}: final {}",
                norms.final_joint()
            );
        }
    }

    #[test]
    fn the_gains_place_the_poles_at_p() {
        let model = stanford_arm_3().expect("preset");
        let r = motion();
        let pd = DecentralisedRegulator::new(Variant::Pd, -30.0, 0.01, &model, &r);
        let (kp, kv, ki) = pd.gains(0.0);
        let m = pd.schedule.at(0.0);
        for i in 0..3 {
            // s² + (K_v/M)s + K_p/M = (s + 30)².
            assert!((kv[i] / m[i] - 60.0).abs() < 1e-12 && (kp[i] / m[i] - 900.0).abs() < 1e-9);
            assert_eq!(ki[i], 0.0);
        }
        let pid = DecentralisedRegulator::new(Variant::Pid, -30.0, 0.01, &model, &r);
        let (kp, kv, ki) = pid.gains(0.0);
        for i in 0..3 {
            // s³ + 90s² + 2700s + 27000 = (s + 30)³.
            assert!((kv[i] / m[i] - 90.0).abs() < 1e-12);
            assert!((kp[i] / m[i] - 2700.0).abs() < 1e-9);
            assert!((ki[i] / m[i] - 27000.0).abs() < 1e-7);
        }
    }
}
