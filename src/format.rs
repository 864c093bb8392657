//! How numbers are written in every message, note and text report: one rule, so a
//! figure reads the same in a certificate's note, an error and `--format text`.
//! The lowest layer: it imports nothing of the crate.

use std::fmt::Write;

/// `x` as a message writes it: `0`, up to six decimals with trailing zeros dropped,
/// or exponent form with four decimals (`1.2346e6`) when |x| ≥ 1e6 or |x| < 1e-3.
pub(crate) fn num(x: f64) -> String {
    if x == 0.0 {
        "0".to_string()
    } else if x.abs() >= 1e6 || x.abs() < 1e-3 {
        format!("{x:.4e}")
    } else {
        format!("{:.6}", x)
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    }
}

/// One row of a text table: the label, then each value right-aligned in 12.
pub(crate) fn row(out: &mut String, label: &str, values: &[f64]) {
    let _ = write!(out, "  {label:<6}");
    for v in values {
        let _ = write!(out, " {:>12}", num(*v));
    }
    out.push('\n');
}

/// A period h, s, written with 5 significant digits rounded down (a comment may not
/// round a certified period up), e.g. `5.3687e-7`.
pub fn period_down(h: f64) -> String {
    if !(h.is_finite() && h > 0.0) {
        return format!("{h}");
    }
    // Below the normal range 10^e underflows (a review: "infe-308"): the shortest
    // text that reads back as h itself, which is not above it.
    if h < f64::MIN_POSITIVE {
        return format!("{h:e}");
    }
    let e = h.log10().floor() as i32;
    let m = (h / 10f64.powi(e) * 1e4).floor() / 1e4;
    // log10's rounding can leave m at 10 or just under 1: write what is below h.
    let (m, e) = if m >= 10.0 { (m / 10.0, e + 1) } else { (m, e) };
    let text = format!("{m}e{e}");
    match text.parse::<f64>() {
        Ok(v) if v <= h => text,
        _ => format!("{}e{e}", ((m - 1e-4) * 1e4).floor() / 1e4),
    }
}

/// The least whole rate r, Hz, whose period 1/r is below h: ⌊1/h⌋ + 1 (checked:
/// the rounding of 1/h could leave 1/r a hair at or above h). Strictly below,
/// because `sampled.period_within_certified` is the strict `max_period >
/// 1/controller_rate`: a YAML's `update_rate` of exactly 1/h would fail a `check` at
/// that rate (review of issue #31, L5).
pub(crate) fn least_rate(h: f64) -> u64 {
    let r = (1.0 / h).floor() + 1.0;
    let r = if 1.0 / r >= h { r + 1.0 } else { r };
    r.min(u64::MAX as f64) as u64
}

#[cfg(test)]
mod tests {
    use super::period_down;

    /// Regression (cold review of the MJCF timestep): below f64's normal range the
    /// text was "infe-308"; every text must read back as a number not above h.
    #[test]
    fn a_period_is_written_down_as_a_number_not_above_it() {
        for h in [
            5e-324,
            1e-310,
            2.2e-308,
            1e-4,
            3.282_671e-4,
            0.999_99e-3,
            1.0,
            7.128_3e-5,
        ] {
            let text = period_down(h);
            let v: f64 = text.parse().unwrap_or_else(|_| panic!("{h}: {text:?}"));
            assert!(v <= h && v > 0.0, "{h}: {text}");
        }
    }
}
