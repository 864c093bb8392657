//! Property tests of the certificates and the optimiser on random bounds and gains.

mod common;

use gaintune::bounds::{BoundsInput, BoundsMethod, RobotBounds};
use gaintune::gains::{Saturation, max_entry, min_entry};
use gaintune::laws::arimoto;
use gaintune::laws::arimoto::GravityCompensatedGains;
use gaintune::laws::kasac::SaturatedPidGains;
use gaintune::laws::kasac::{
    self, FixedPointSettings, FixedPointStatus, PerformanceBound, StepWeights,
};
use gaintune::nearest;
use gaintune::report::StabilityReport;
use proptest::prelude::*;

fn bounds_strategy() -> impl Strategy<Value = RobotBounds> {
    (
        1usize..=6,
        0.01f64..10.0,
        0.0f64..5.0,
        0.0f64..200.0,
        0.0f64..5.0,
    )
        .prop_map(|(dof, lambda_max, k_c, k_g, k_m)| {
            RobotBounds::new(
                BoundsInput {
                    dof,
                    lambda_max,
                    lambda_min: None,
                    k_c,
                    k_g,
                    k_m: Some(k_m),
                },
                BoundsMethod::Given,
            )
            .unwrap()
        })
}

fn gains_for(dof: usize) -> impl Strategy<Value = SaturatedPidGains> {
    (
        prop::collection::vec(0.0f64..1000.0, dof),
        prop::collection::vec(0.0f64..500.0, dof),
        prop::collection::vec(0.0f64..200.0, dof),
        prop::collection::vec(0.0f64..3000.0, dof),
        0.05f64..2.0,
        0.05f64..2.0,
    )
        .prop_map(|(kp, kp_bar, kd, ki, sigma_p, s_max)| SaturatedPidGains {
            kp,
            kp_bar,
            sigma_p,
            saturation: Saturation::new(s_max).unwrap(),
            kd,
            ki,
        })
}

fn bounds_and_gains() -> impl Strategy<Value = (RobotBounds, SaturatedPidGains)> {
    bounds_strategy().prop_flat_map(|b| {
        let n = b.dof();
        (Just(b), gains_for(n))
    })
}

fn certified_iff_all_margins_positive(r: &StabilityReport) -> bool {
    r.certified == r.conditions.iter().all(|c| c.margin > 0.0)
        && r.conditions.iter().all(|c| c.holds == (c.margin > 0.0))
        && r.conditions.iter().all(|c| c.margin == c.lhs - c.rhs)
}

fn eq34_holds(r: &StabilityReport) -> bool {
    r.conditions.iter().any(|c| c.id == "kasac.eq34" && c.holds)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, max_global_rejects: 65536, ..ProptestConfig::default() })]

    #[test]
    fn kasac_certified_iff_every_margin_is_positive((b, g) in bounds_and_gains()) {
        let r = kasac::certificate(&b, &g);
        prop_assert!(certified_iff_all_margins_positive(&r));
        // The α interval exists exactly when (34) and k₁ > 0 hold.
        let k1_and_34 = r.conditions.iter().filter(|c| c.id != "kasac.ki_positive_definite").all(|c| c.holds);
        prop_assert_eq!(r.alpha_interval.is_some(), k1_and_34);
    }

    #[test]
    fn arimoto_certified_iff_every_margin_is_positive((b, g) in bounds_and_gains()) {
        let gains = GravityCompensatedGains { kp: g.kp.clone(), kd: g.kd.clone(), ki: g.ki.clone() };
        let k_m = b.inertia_derivative_bound().unwrap();
        let at_rest = vec![0.0; gains.kp.len()];
        let pid = arimoto::pid_certificate(&b, k_m, &gains, Some(&at_rest), &at_rest, None, None);
        prop_assert!(certified_iff_all_margins_positive(&pid));
        if let Some([lo, hi]) = pid.alpha_interval {
            // Every α in the interval satisfies B > A + 2α⁻¹C on every joint.
            let alpha = 0.5 * (lo + hi);
            for i in 0..gains.kp.len() {
                prop_assert!(gains.kp[i] > gains.kd[i] + 2.0 * gains.ki[i] / alpha);
            }
        }
        let pd = arimoto::pd_certificate(&b, &gains);
        prop_assert!(certified_iff_all_margins_positive(&pd));
        prop_assert_eq!(pd.certified, min_entry(&gains.kp) > 0.0 && min_entry(&gains.kd) > 0.0);
    }

    #[test]
    fn raising_kd_or_lowering_ki_never_breaks_eq34(
        (b, g) in bounds_and_gains(),
        joint in 0usize..6,
        kd_factor in 1.0f64..10.0,
        ki_factor in 0.0f64..1.0,
    ) {
        let before = kasac::certificate(&b, &g);
        prop_assume!(eq34_holds(&before));
        let j = joint % g.kd.len();
        let mut raised = g.clone();
        raised.kd[j] *= kd_factor;
        prop_assert!(eq34_holds(&kasac::certificate(&b, &raised)));
        let mut lowered = g.clone();
        lowered.ki[j] *= ki_factor;
        prop_assert!(eq34_holds(&kasac::certificate(&b, &lowered)));
    }

    #[test]
    fn nearest_certified_gains_satisfy_eq34_and_are_nearest(
        (b, g) in bounds_and_gains(),
        margin in 0.01f64..0.5,
        samples in prop::collection::vec((prop::collection::vec(0.5f64..2.0, 6), prop::collection::vec(0.05f64..1.5, 6)), 64),
    ) {
        let k1 = kasac::k1(&b, &g.kp, kasac::Formulas::Sufficient);
        let m_bar = kasac::effective_inertia(&b, g.saturation, kasac::Formulas::Sufficient);
        let before = kasac::certificate(&b, &g);
        prop_assume!(k1 > 0.0 && !eq34_holds(&before) && min_entry(&g.kd) > 0.0 && min_entry(&g.ki) > 0.0);
        let n = nearest::nearest_certified(&g.kd, &g.ki, k1, m_bar, margin).unwrap();
        let mut fixed = g.clone();
        fixed.kd = n.kd.clone();
        fixed.ki = n.ki.clone();
        let after = kasac::certificate(&b, &fixed);
        prop_assert!(after.certified, "nearest gains not certified: {:?}", after.conditions);
        prop_assert!(n.achieved_margin >= margin * (1.0 - 1e-9));
        // No certified gain set sampled nearby (with the same margin) is closer.
        let dof = g.kd.len();
        for (kd_scale, ki_scale) in &samples {
            let kd: Vec<f64> = (0..dof).map(|i| g.kd[i] * kd_scale[i]).collect();
            let ki: Vec<f64> = (0..dof).map(|i| g.ki[i] * ki_scale[i]).collect();
            let ok = k1 * min_entry(&kd) >= (1.0 + margin) * max_entry(&ki) * m_bar;
            if ok {
                let d: f64 = (0..dof)
                    .map(|i| ((kd[i] - g.kd[i]) / g.kd[i]).powi(2) + ((ki[i] - g.ki[i]) / g.ki[i]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                prop_assert!(n.relative_distance <= d + 1e-6, "sample at {d} beats nearest at {}", n.relative_distance);
            }
        }
    }

    #[test]
    fn the_fixed_point_is_a_certified_stationary_point(
        b in bounds_strategy(),
        kp_excess in 1.0f64..1000.0,
        kp_bar in 0.0f64..500.0,
        step in 0.05f64..3.0,
        tau in 0.0f64..0.1,
    ) {
        prop_assume!(b.gravity_lipschitz() > 0.0);
        let n = b.dof();
        let sat = Saturation::default();
        // k₁ > 0 in the sufficient form: λ_m{K_P} > √n·k_g.
        let kp = vec![(n as f64).sqrt() * b.gravity_lipschitz() + kp_excess; n];
        let q_d = vec![step / (n as f64).sqrt(); n];
        let bound = PerformanceBound {
            k1: kasac::k1(&b, &kp, kasac::Formulas::Sufficient),
            m_bar: kasac::effective_inertia(&b, sat, kasac::Formulas::Sufficient),
            kp_sum: kp[0] + kp_bar,
            k_g: b.gravity_lipschitz(),
            mu_d: 1.0,
            mu_i: 1.0,
            weights: StepWeights::new(&q_d, &vec![0.0; n], sat),
            tau,
        };
        let out = bound.minimise(FixedPointSettings::default());
        prop_assert_eq!(out.status, FixedPointStatus::Converged);
        prop_assert!(out.residual < 1e-10);
        prop_assert!(bound.stability_margin(out.kd_min, out.ki_max) > 0.0);
        prop_assert!(bound.relative_gradient(out.kd_min, out.ki_max).unwrap() < 1e-8);
        let best = bound.value(out.kd_min, out.ki_max).unwrap();
        for (fx, fy) in [(1.01, 1.0), (0.99, 1.0), (1.0, 1.01), (1.0, 0.99), (1.01, 1.01), (0.99, 0.99)] {
            if let Some(v) = bound.value(out.kd_min * fx, out.ki_max * fy) {
                prop_assert!(v >= best * (1.0 - 1e-12));
            }
        }
    }
}
