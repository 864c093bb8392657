//! Kasac et al., Sec. 5: the paper's table, reproduced from the printed formulas.
//!
//! | K_P | K̄_P | published K_D | published K_I |
//! |-----|-----|---------------|---------------|
//! | 500 |   0 | 37.4          | 921.4         |
//! | 150 | 350 | 44.8          | 367.1         |
//!
//! Bounds λ_M{M} = 1.33, k_c = 0.7, k_g = 75.46, s(x) = ½tanh(2x), τ = 0.01, μ = 1,
//! q_d = (π/4, π/3) (shared/reference/README.md, "Golden numbers").

mod common;

use common::*;
use gaintune::contract::TuneResponse;
use gaintune::gains::Saturation;
use gaintune::laws::kasac::{PerformanceBound, StepWeights};

/// The printed formulas (42)–(43), (50), (52)–(55), evaluated independently of the
/// library: plain scalars, the printed −b + √(b² + 4ac) form of (55), iterated to a
/// fixed point from k_IM = 0.
fn paper_fixed_point(kp: f64, kp_bar: f64, tau: f64) -> (f64, f64) {
    let (lambda_m, k_c, k_g, s_m) = (1.33, 0.7, 75.46, 0.5);
    let qd_norm = (KASAC_Q_D[0].powi(2) + KASAC_Q_D[1].powi(2)).sqrt();
    let w2 = 0.5 * qd_norm * qd_norm;
    let ws = if qd_norm < s_m { w2 } else { s_m * qd_norm };
    let k1 = kp - k_g;
    let m_bar = lambda_m + k_c * s_m;
    let (mu_d, mu_i) = (1.0, 1.0);
    let t2 = tau * tau;
    let k_p_star = w2 * (m_bar + t2 * k1) * (kp + kp_bar);
    let w2_bar = w2 * mu_i * k_g * k_g;
    let mut k_im: f64 = 0.0;
    let mut k_dm: f64 = 0.0;
    for _ in 0..500 {
        let a_d = k1 * ws * mu_d;
        let b_d = 2.0 * m_bar * ws * mu_d * k_im;
        let c_d = m_bar * (ws * mu_d * t2 * k_im * k_im + w2_bar) + k1 * (k_p_star + w2_bar * t2);
        k_dm = (b_d + (b_d * b_d + 4.0 * a_d * c_d).sqrt()) / (2.0 * a_d);
        let a_i = m_bar * (k_p_star + w2_bar * t2) + ws * mu_d * (m_bar + k1 * t2) * k_dm * k_dm;
        let b_i = 2.0 * m_bar * w2_bar * k_dm;
        let c_i = k1 * w2_bar * k_dm * k_dm;
        k_im = (-b_i + (b_i * b_i + 4.0 * a_i * c_i).sqrt()) / (2.0 * a_i);
    }
    (k_dm, k_im)
}

fn gains(kp: f64, kp_bar: f64, tau: f64) -> (f64, f64, TuneResponse) {
    let r = tune_json(&kasac_tune(kp, kp_bar, tau));
    assert!(r.certified, "Kasac's case must be certified");
    let kd = r.gains.kd.clone().expect("feasible")[0];
    let ki = r.gains.ki.clone().expect("feasible")[0];
    (kd, ki, r)
}

#[test]
fn case1_matches_the_exact_fixed_point_of_the_printed_formulas() {
    let (kd, ki, _) = gains(500.0, 0.0, 0.01);
    let (kd_ref, ki_ref) = paper_fixed_point(500.0, 0.0, 0.01);
    assert!(relative(kd, kd_ref) < 1e-9, "K_D {kd} vs {kd_ref}");
    assert!(relative(ki, ki_ref) < 1e-9, "K_I {ki} vs {ki_ref}");
}

#[test]
fn case2_matches_the_exact_fixed_point_of_the_printed_formulas() {
    let (kd, ki, _) = gains(150.0, 350.0, 0.01);
    let (kd_ref, ki_ref) = paper_fixed_point(150.0, 350.0, 0.01);
    assert!(relative(kd, kd_ref) < 1e-9, "K_D {kd} vs {kd_ref}");
    assert!(relative(ki, ki_ref) < 1e-9, "K_I {ki} vs {ki_ref}");
}

#[test]
fn both_cases_agree_with_the_published_gains_within_1_5_percent() {
    // Kasac Sec. 5, Fig. 1 and Fig. 2 captions.
    for (kp, kp_bar, kd_pub, ki_pub) in [(500.0, 0.0, 37.4, 921.4), (150.0, 350.0, 44.8, 367.1)] {
        let (kd, ki, _) = gains(kp, kp_bar, 0.01);
        assert!(
            relative(kd, kd_pub) < 0.015,
            "K_P={kp}: K_D {kd} vs published {kd_pub}"
        );
        assert!(
            relative(ki, ki_pub) < 0.015,
            "K_P={kp}: K_I {ki} vs published {ki_pub}"
        );
    }
}

#[test]
fn without_the_tau_terms_the_published_gains_are_met_within_0_13_percent() {
    // Reference notes: "within 0.13 % with the τ² terms left out".
    for (kp, kp_bar, kd_pub, ki_pub) in [(500.0, 0.0, 37.4, 921.4), (150.0, 350.0, 44.8, 367.1)] {
        let (kd, ki, _) = gains(kp, kp_bar, 0.0);
        assert!(relative(kd, kd_pub) < 0.0013, "K_D {kd} vs {kd_pub}");
        assert!(relative(ki, ki_pub) < 0.0013, "K_I {ki} vs {ki_pub}");
    }
}

fn kasac_bound(kp: f64, kp_bar: f64, tau: f64) -> PerformanceBound {
    let sat = Saturation::new(0.5).unwrap();
    PerformanceBound {
        k1: kp - 75.46,
        m_bar: 1.33 + 0.7 * 0.5,
        kp_sum: kp + kp_bar,
        k_g: 75.46,
        mu_d: 1.0,
        mu_i: 1.0,
        weights: StepWeights::new(&KASAC_Q_D, &[0.0, 0.0], sat),
        tau,
    }
}

#[test]
fn the_gradient_of_the_bound_vanishes_at_the_fixed_point() {
    for (kp, kp_bar) in [(500.0, 0.0), (150.0, 350.0)] {
        let (kd, ki, _) = gains(kp, kp_bar, 0.01);
        let b = kasac_bound(kp, kp_bar, 0.01);
        // Central differences of Î, independent of the analytic gradient.
        let h = 1e-5;
        let f = |x: f64, y: f64| b.value(x, y).unwrap();
        let i0 = f(kd, ki);
        let d_kd = (f(kd * (1.0 + h), ki) - f(kd * (1.0 - h), ki)) / (2.0 * h) / i0;
        let d_ki = (f(kd, ki * (1.0 + h)) - f(kd, ki * (1.0 - h))) / (2.0 * h) / i0;
        assert!(
            d_kd.abs() < 1e-7 && d_ki.abs() < 1e-7,
            "relative gradient ({d_kd}, {d_ki})"
        );
    }
}

#[test]
fn a_grid_around_the_fixed_point_finds_no_lower_bound() {
    for (kp, kp_bar) in [(500.0, 0.0), (150.0, 350.0)] {
        let (kd, ki, parts) = gains(kp, kp_bar, 0.01);
        let b = kasac_bound(kp, kp_bar, 0.01);
        let best = parts.performance_estimate.unwrap();
        for i in -20..=20 {
            for j in -20..=20 {
                let x = kd * (1.0 + 0.02 * i as f64);
                let y = ki * (1.0 + 0.02 * j as f64);
                if let Some(v) = b.value(x, y) {
                    assert!(v >= best * (1.0 - 1e-12), "Î({x}, {y}) = {v} < {best}");
                }
            }
        }
    }
}

#[test]
fn the_fixed_point_and_the_argmin_minimiser_agree() {
    for (kp, kp_bar) in [(500.0, 0.0), (150.0, 350.0)] {
        let (kd, ki, parts) = gains(kp, kp_bar, 0.01);
        let x = parts.optimizer.cross_check.expect("cross-check ran");
        assert!(x.converged, "argmin: {}", x.termination);
        assert!(relative(x.kd[0], kd) < 1e-5, "K_D {} vs {kd}", x.kd[0]);
        assert!(relative(x.ki[0], ki) < 1e-5, "K_I {} vs {ki}", x.ki[0]);
        assert!(x.relative_difference < 1e-5);
        let best = parts.performance_estimate.unwrap();
        assert!(relative(x.performance_bound, best) < 1e-9);
        // The fixed point is at least as low as what argmin found.
        assert!(best <= x.performance_bound * (1.0 + 1e-12));
    }
}

#[test]
fn the_optimiser_reports_convergence_and_a_tiny_residual() {
    let (_, _, parts) = gains(500.0, 0.0, 0.01);
    let o = parts.optimizer;
    assert!(o.converged);
    assert!(
        o.iterations > 1 && o.iterations < 50,
        "{} iterations",
        o.iterations
    );
    assert!(o.residual < 1e-12, "residual {}", o.residual);
}

#[test]
fn the_published_gains_are_certified_and_no_better_than_the_optimum() {
    // Certified with the sufficient forms (m̄ = λ_M + √2·k_c·s_M, k₁ = K_P − √2·k_g), and
    // their estimate Î (49) with those forms is no lower than the optimum of the same Î.
    let published = format!(
        r#"{{"robot": {KASAC_BOUNDS}, "controller": {{"kp": 500, "kd": 37.4, "ki": 921.4}}, "q_d": [{}, {}]}}"#,
        KASAC_Q_D[0], KASAC_Q_D[1]
    );
    let report = check_json(&published);
    assert!(report.certified, "{:?}", report.reasons);
    let optimum = tune_json(&kasac_tune_with(500.0, 0.0, 0.01, "sufficient"));
    assert!(optimum.stability.certified);
    let best = optimum.performance_estimate.unwrap();
    let kasac = report.kasac.as_ref().expect("Kasac's report fields");
    let at_published = kasac.performance_estimate.unwrap();
    assert!(at_published >= best, "{at_published} < {best}");
    // On given bounds no proved bound exists: g(q_d) and U are unknown.
    assert!(kasac.performance_bound.is_none());
}

#[test]
fn the_analytic_gradient_matches_central_differences() {
    let b = kasac_bound(500.0, 0.0, 0.01);
    for (kd, ki) in [(30.0, 500.0), (50.0, 900.0), (100.0, 3000.0)] {
        let g = b.gradient(kd, ki).unwrap();
        let h = 1e-6;
        let fd_kd = (b.value(kd + h * kd, ki).unwrap() - b.value(kd - h * kd, ki).unwrap())
            / (2.0 * h * kd);
        let fd_ki = (b.value(kd, ki + h * ki).unwrap() - b.value(kd, ki - h * ki).unwrap())
            / (2.0 * h * ki);
        assert!(
            (g[0] - fd_kd).abs() <= 1e-6 * fd_kd.abs().max(1e-9),
            "{} vs {fd_kd}",
            g[0]
        );
        assert!(
            (g[1] - fd_ki).abs() <= 1e-6 * fd_ki.abs().max(1e-9),
            "{} vs {fd_ki}",
            g[1]
        );
    }
}

#[test]
fn w_s_jumps_at_the_saturation_level_as_printed_in_eq_43() {
    // Kasac (43): ½‖q_d‖² below s_M, s_M‖q_d‖ at and above.
    let sat = Saturation::new(0.5).unwrap();
    let below = StepWeights::new(&[0.5 - 1e-9], &[0.0], sat);
    let at = StepWeights::new(&[0.5], &[0.0], sat);
    assert!(relative(below.ws, 0.125) < 1e-7);
    assert!(relative(at.ws, 0.25) < 1e-15);
}
