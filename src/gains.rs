//! Law-neutral pieces of controller gains: diagonal matrices stored per joint, and
//! the saturation s(x) (each law's gains live in its folder under `laws/`).
//!
//! A diagonal matrix's eigenvalues are its entries, so λ_m{K} and λ_M{K} (Kasac's
//! notation) are [`min_entry`] and [`max_entry`].

/// The saturation of Kasac's integral action (11): s(x) = s_max·tanh(x/s_max).
///
/// It meets the paper's requirements for every s_max > 0: s(x)x ≥ 0, |s(x)| ≤ s_max,
/// 0 ≤ s′(x) ≤ 1. Kasac's example ½tanh(2x) is s_max = 0.5.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturation {
    s_max: f64,
}

impl Saturation {
    /// `s_max` in rad (Kasac's s_M), > 0 and finite. Default 0.5 (Kasac Sec. 5);
    /// typical range 0.1–2 rad. Returns `None` otherwise.
    pub fn new(s_max: f64) -> Option<Self> {
        (s_max.is_finite() && s_max > 0.0).then_some(Self { s_max })
    }
    /// s_M, the saturation level (rad).
    pub fn level(&self) -> f64 {
        self.s_max
    }
    /// s(x) = s_max·tanh(x/s_max).
    pub fn eval(&self, x: f64) -> f64 {
        self.s_max * (x / self.s_max).tanh()
    }
    /// s′(x) = 1 − tanh²(x/s_max), in (0, 1].
    pub fn derivative(&self, x: f64) -> f64 {
        let t = (x / self.s_max).tanh();
        1.0 - t * t
    }
    /// ∫₀ᶻ s(ξ) dξ = s_max²·ln cosh(z/s_max), evaluated without overflow and to full
    /// relative precision ([`ln_cosh`]).
    pub fn integral(&self, z: f64) -> f64 {
        self.s_max * self.s_max * ln_cosh(z / self.s_max)
    }
}

/// ln cosh x to full relative precision for every finite x: ½·ln(1 + sinh²x) below
/// |x| = 20 (no cancellation: ≈ x²/2 for small x), |x| + ln(1 + e^{−2|x|}) − ln 2
/// above (no overflow). Regression (cold review of issue #31's Kasac claim): the
/// second form alone loses every digit below |x| ≈ 10⁻⁸ (it returned 0 at 10⁻⁹),
/// which understated Kasac's V(0) and the sampled claim's level.
pub fn ln_cosh(x: f64) -> f64 {
    let a = x.abs();
    if a < 20.0 {
        0.5 * a.sinh().powi(2).ln_1p()
    } else {
        a + (-2.0 * a).exp().ln_1p() - std::f64::consts::LN_2
    }
}

impl Default for Saturation {
    fn default() -> Self {
        Self { s_max: 0.5 }
    }
}

/// λ_m{K} of a diagonal K: its smallest entry (`+∞` for an empty slice).
pub fn min_entry(diagonal: &[f64]) -> f64 {
    diagonal.iter().copied().fold(f64::INFINITY, f64::min)
}

/// λ_M{K} of a diagonal K: its largest entry (`−∞` for an empty slice).
pub fn max_entry(diagonal: &[f64]) -> f64 {
    diagonal.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// μ = λ_M{K}/λ_m{K} (Kasac Sec. 4), or `None` when λ_m{K} = 0.
pub fn spread(diagonal: &[f64]) -> Option<f64> {
    let lo = min_entry(diagonal);
    (lo > 0.0).then(|| max_entry(diagonal) / lo)
}

/// ‖a − b‖₂, e.g. the step ‖q0 − q_d‖ of a motion (rad).
pub fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// maxᵢ torqueᵢ/u_max,i: the fraction of a torque limit that the worst joint uses
/// (0 for no joints), the rhs of every torque condition.
pub fn limit_fraction(torque: &[f64], u_max: &[f64]) -> f64 {
    torque
        .iter()
        .zip(u_max)
        .map(|(t, u)| t / u)
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saturation_meets_kasac_requirements() {
        let s = Saturation::new(0.5).unwrap();
        for i in -200..=200 {
            let x = i as f64 * 0.05;
            assert!(s.eval(x) * x >= 0.0);
            assert!(s.eval(x).abs() <= 0.5);
            let d = s.derivative(x);
            assert!((0.0..=1.0).contains(&d));
        }
        // Kasac Sec. 5: s(x) = ½ tanh(2x).
        assert!((s.eval(0.3) - 0.5 * (0.6f64).tanh()).abs() < 1e-15);
    }

    #[test]
    fn saturation_integral_matches_quadrature_and_kasac_14() {
        let s = Saturation::new(0.5).unwrap();
        for &z in &[-3.0, -0.4, 0.0, 0.2, 0.49, 1.0, 7.0, 800.0] {
            let n = 20_000;
            let h = z / n as f64;
            let quad: f64 = (0..n)
                .map(|k| {
                    let a = k as f64 * h;
                    h / 6.0 * (s.eval(a) + 4.0 * s.eval(a + h / 2.0) + s.eval(a + h))
                })
                .sum();
            assert!(
                (s.integral(z) - quad).abs() < 1e-9 * (1.0 + quad.abs()),
                "z={z}"
            );
            // Kasac (14): ∫ s ≤ ½z² below s_M, ≤ s_M|z| above.
            let cap = if z.abs() < 0.5 {
                0.5 * z * z
            } else {
                0.5 * z.abs()
            };
            assert!(s.integral(z) <= cap + 1e-15);
        }
    }
}
