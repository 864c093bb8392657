//! Choosing Bestaoui's pole p: the trade-off of the paper's Figs. 24–27 (a larger |p|
//! tracks more closely, but with a coarse hold Δ it oscillates).
//!
//! Cost of a pole, from the simulated run (its joint error norm E(t) = ‖q − q_d‖):
//! J(p) = RMS(E) + w·O, with O = TV(E) − (2·max E − E(0) − E(T)) the oscillation: the
//! total variation of E beyond what one rise and one fall need (0 for an error that
//! rises once and decays; every extra wiggle adds twice its height). Both terms are
//! in rad (m for a prismatic joint); w (default 1) weighs oscillation against error.
//! A diverged run, or one that commands more than a given torque limit, costs +∞.
//!
//! Known limit (review of #15): E is the norm of all joints, so a triangle motion's
//! error, which passes near zero where the acceleration reverses, and the sawtooth a
//! hold leaves both count as oscillation; a per-joint, filtered measure would single
//! out the oscillations of Figs. 24–27 better.
//!
//! The curve J(p) is evaluated on a grid over [p_lo, p_hi] (reported), then argmin's
//! Brent method refines the best grid point's bracket.

use super::{DecentralisedRegulator, Variant};
use crate::model::Model;
use crate::sim::observers::{ErrorNorms, PeakTorque};
use crate::sim::reference::Reference;
use crate::sim::tracking::{TrackingSettings, TrackingStatus, simulate_tracking};
use crate::work::WorkLimit;

/// One point of the curve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct PolePoint {
    pub pole: f64,
    pub cost: f64,
    pub rms_error: f64,
    pub oscillation: f64,
}

/// The tuner's answer.
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct PoleTuning {
    pub curve: Vec<PolePoint>,
    pub best: PolePoint,
    pub brent_iterations: u64,
    pub brent_converged: bool,
}

/// The problem the tuner solves.
pub struct PoleProblem<'a> {
    pub plant: &'a Model,
    pub nominal: &'a Model,
    pub reference: &'a dyn Reference,
    pub q0: &'a [f64],
    pub variant: Variant,
    pub delta: f64,
    /// RK4 step, s.
    pub dt: f64,
    /// Simulated time after t_f, s.
    pub settle: f64,
    /// w, the oscillation's weight.
    pub oscillation_weight: f64,
    /// Torque limits: a pole whose run commands more on some joint is infeasible
    /// (cost +∞). The paper assumes unlimited torque (A3); without a limit the
    /// fastest pole of the range usually wins.
    pub u_max: Option<Vec<f64>>,
    pub limit: WorkLimit,
    /// The plant's friction per joint (empty: none).
    pub viscous: &'a [f64],
    pub coulomb: &'a [f64],
}

/// TV(E) − (2 max E − E(0) − E(T)) (module doc).
pub fn oscillation(e: &[f64]) -> f64 {
    let (Some(first), Some(last)) = (e.first(), e.last()) else {
        return 0.0;
    };
    let tv: f64 = e.windows(2).map(|w| (w[1] - w[0]).abs()).sum();
    let peak = e.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (tv - (2.0 * peak - first - last)).max(0.0)
}

impl PoleProblem<'_> {
    /// J(p) and its parts.
    pub fn evaluate(&self, pole: f64) -> PolePoint {
        let mut controller = DecentralisedRegulator::new(
            self.variant,
            pole,
            self.delta,
            self.nominal,
            self.reference,
        );
        let target = self.reference.at(self.reference.arrival()).0;
        let mut norms = ErrorNorms::new(None, self.q0, &target, self.reference.arrival());
        let mut peak = PeakTorque::default();
        let settings = TrackingSettings {
            t_final: self.reference.arrival() + self.settle,
            dt: self.dt,
            max_steps: 10_000_000,
            limit: self.limit.clone(),
            viscous: self.viscous.to_vec(),
            coulomb: self.coulomb.to_vec(),
        };
        let run = simulate_tracking(
            self.plant,
            &mut controller,
            self.q0,
            &settings,
            &mut [&mut norms, &mut peak],
        );
        let over_limit = self
            .u_max
            .as_ref()
            .is_some_and(|l| peak.peak.iter().zip(l).any(|(p, l)| *p > *l));
        if run.status != TrackingStatus::Finished || over_limit {
            return PolePoint {
                pole,
                cost: f64::INFINITY,
                rms_error: f64::INFINITY,
                oscillation: f64::INFINITY,
            };
        }
        let rms = norms.rms_joint();
        let osc = oscillation(&norms.joint);
        PolePoint {
            pole,
            cost: rms + self.oscillation_weight * osc,
            rms_error: rms,
            oscillation: osc,
        }
    }

    /// The curve on `grid` poles over [lo, hi] (lo < hi < 0), then Brent around the
    /// best grid point.
    pub fn tune(&self, lo: f64, hi: f64, grid: usize) -> Option<PoleTuning> {
        if !(lo < hi && hi < 0.0) {
            return None;
        }
        let grid = grid.max(3);
        let curve: Vec<PolePoint> = (0..grid)
            .map(|k| self.evaluate(lo + (hi - lo) * k as f64 / (grid - 1) as f64))
            .collect();
        let (best_k, _) = curve
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.cost.total_cmp(&b.1.cost))?;
        let a = curve[best_k.saturating_sub(1)].pole;
        let b = curve[(best_k + 1).min(grid - 1)].pole;
        let refined = crate::optim::minimise_scalar(&|p| self.evaluate(p).cost, a, b, 1e-3, 40);
        let grid_best = curve[best_k];
        let (best, iterations, converged) = match refined {
            Some((p, c, it, conv)) if c <= grid_best.cost => (self.evaluate(p), it, conv),
            Some((_, _, it, conv)) => (grid_best, it, conv),
            None => (grid_best, 0, false),
        };
        Some(PoleTuning {
            curve,
            best,
            brent_iterations: iterations,
            brent_converged: converged,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_oscillation_of_a_single_hump_is_zero_and_a_wiggle_adds_twice_its_height() {
        assert_eq!(oscillation(&[0.0, 1.0, 2.0, 1.0, 0.5]), 0.0);
        let wiggle = oscillation(&[0.0, 2.0, 1.0, 1.5, 0.0]);
        assert!((wiggle - 1.0).abs() < 1e-12, "{wiggle}");
        assert_eq!(oscillation(&[]), 0.0);
    }
}
