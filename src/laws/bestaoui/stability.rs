//! What can be computed of Bestaoui's stability theorem (Sec. 5) for a model and a
//! motion, and what cannot.
//!
//! Computed:
//! - the positivity of M(τ) = diag(αᵢτ + βᵢ) over [0, t_f] (M ≻ 0 is needed to write
//!   M = U², (44)); each half of (17)–(19) is linear, so the least entry over the
//!   motion is the least of its three knots, exactly;
//! - σᵐ ≤ inf aᵐ and σᴹ ≥ sup aᴹ, the least and greatest eigenvalues of M over the
//!   motion (M is diagonal, so its entries; exact for the same reason). Units mix as
//!   the paper's do: kg m² for a revolute joint, kg for a prismatic one;
//! - μ = −2p (PD, (28)) or −3p (PID, (58) read as the correction `u = −3n` → μ = −3p;
//!   (57)'s z coefficient −μ²/27 is not consistent with that μ either, another slip);
//! - the sampling condition (55)–(56): k ≥ sup ‖dÂ/dt‖ along the motion and the bound
//!   kΔ on how far Â moves within one hold. k is **sampled** (central differences of
//!   Â(q_d(t)) at `samples` instants): an estimate, never a bound; beside it, the
//!   largest ‖Â(q_d(t)) − Â(q_d(mΔ))‖₂ actually met within a hold at those instants.
//!
//! Not checked (qualitative in the theorem: it names constants it does not define):
//! μ > μ₀ of (37) (μ₀ needs the bound K of the perturbation s, uniform over C, which
//! the paper leaves open); the initial-error ball (35) (β^m ≤ 1 and b_max ≥ 1 are free
//! constants); the uniform bound of s (30) (model errors, sampling); the region C
//! itself. The theorem is a practical-stability (boundedness on [0, t_f]) result, not
//! asymptotic stability: no certificate is issued from it.

use nalgebra::DMatrix;

use super::{InertiaSchedule, Variant};
use crate::model::Model;
use crate::model::dynamics::mass_matrix;
use crate::sim::reference::Reference;

/// The computable quantities of Sec. 5 (module doc).
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct StabilityQuantities {
    /// min over [0, t_f] of αᵢτ + βᵢ, every joint > 0.
    pub schedule_positive: bool,
    /// σᵐ: the least entry of M over the motion, kg m².
    pub sigma_min: f64,
    /// σᴹ: the greatest entry of M over the motion, kg m².
    pub sigma_max: f64,
    /// μ, 1/s.
    pub mu: f64,
    /// k of (56): the largest ‖dÂ/dt‖₂ found at the sampled instants (an estimate).
    pub inertia_rate: f64,
    /// kΔ of (55).
    pub hold_bound: f64,
    /// The largest ‖Â(q_d(t)) − Â(q_d(mΔ))‖₂ within a hold at the sampled instants.
    pub hold_change: f64,
    pub samples: usize,
    /// What the theorem needs and is not checked here.
    pub not_checked: Vec<&'static str>,
}

fn spectral_norm(m: &DMatrix<f64>) -> f64 {
    let sym = (m + m.transpose()) * 0.5;
    sym.symmetric_eigenvalues()
        .iter()
        .fold(0.0f64, |a, v| a.max(v.abs()))
}

/// The quantities for `variant` with pole `pole` and hold `delta` on the nominal
/// model along `reference`, k sampled at `samples` instants of [0, t_f].
pub fn quantities(
    nominal: &Model,
    reference: &dyn Reference,
    variant: Variant,
    pole: f64,
    delta: f64,
    samples: usize,
) -> StabilityQuantities {
    let schedule = InertiaSchedule::new(nominal, reference);
    let t_f = reference.arrival();
    let samples = samples.max(2);
    let a_at = |t: f64| mass_matrix(nominal, &reference.at(t).0);
    let h = (t_f * 1e-6).max(1e-9);
    let mut rate = 0.0f64;
    let mut change = 0.0f64;
    for k in 0..=samples {
        let t = t_f * k as f64 / samples as f64;
        let (lo, hi) = ((t - h).max(0.0), (t + h).min(t_f.max(h)));
        if hi > lo {
            rate = rate.max(spectral_norm(&((a_at(hi) - a_at(lo)) / (hi - lo))));
        }
        let held = ((t / delta) + 1e-9).floor() * delta;
        change = change.max(spectral_norm(&(a_at(t) - a_at(held))));
    }
    StabilityQuantities {
        schedule_positive: schedule.least() > 0.0,
        sigma_min: schedule.least(),
        sigma_max: schedule.greatest(),
        mu: match variant {
            Variant::Pd => -2.0 * pole,
            Variant::Pid => -3.0 * pole,
        },
        inertia_rate: rate,
        hold_bound: rate * delta,
        hold_change: change,
        samples,
        not_checked: vec![
            "μ > μ₀ of (37): μ₀ needs the uniform bound K of the perturbation s (30), which the paper leaves undefined",
            "the initial-error ball (35): β^m ≤ 1 and b_max ≥ 1 are free constants",
            "s uniformly bounded on C (model errors, the hold Δ): assumed, not computed",
            "the theorem bounds e on [0, t_f] (practical stability); it is not asymptotic stability and gives no certificate",
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::presets::stanford_arm_3;
    use crate::sim::reference::PointToPoint;

    #[test]
    fn the_hold_change_stays_within_k_delta_and_grows_with_the_hold() {
        let model = stanford_arm_3().expect("preset");
        let r = PointToPoint::new(&[0.0, 0.0, 0.5], &[1.0, 1.0, 1.0], &[5.0; 3], &[7.5; 3])
            .expect("plans");
        for delta in [0.0025, 0.01, 0.025] {
            let s = quantities(&model, &r, Variant::Pid, -30.0, delta, 2000);
            assert!(s.schedule_positive);
            assert_eq!(s.mu, 90.0);
            // Mean value theorem: the change within a hold is at most k·Δ (up to the
            // sampling of k).
            assert!(s.hold_change <= s.hold_bound * 1.01 + 1e-12, "{s:?}");
            assert!(s.hold_change > 0.0 && s.inertia_rate > 0.0);
            // A longer hold lets Â move further.
            let longer = quantities(&model, &r, Variant::Pid, -30.0, 4.0 * delta, 2000);
            assert!(longer.hold_change > s.hold_change, "{longer:?} vs {s:?}");
        }
    }
}
