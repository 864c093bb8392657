//! Explicit integrators on nalgebra state vectors: the classical fixed-step RK4 and
//! the adaptive Dormand–Prince 5(4) with its 4th-order dense output (Hairer, Nørsett,
//! Wanner, "Solving ODEs I", Sec. II.5 and II.6, code DOPRI5/CONTD5).
//!
//! Both call `dense(t0, t1, interpolant)` for every accepted step, so that the caller
//! (the closed-loop engine) can read the state anywhere within it. A run
//! ends early with [`StopReason::Diverged`] when the state is not finite or exceeds
//! `divergence_limit`, and with [`StopReason::Budget`] when the step or time budget
//! runs out: outcomes are values, never panics or hangs.

use crate::work::Phase;

use nalgebra::DVector;

/// Why an integration stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// Reached the final time.
    Finished,
    /// The state became non-finite or exceeded the divergence limit.
    Diverged,
    /// The step budget or the wall-clock deadline ran out.
    Budget,
    /// DOPRI5's step fell below its minimum (the problem is too stiff for the
    /// tolerance or has a singularity).
    StepTooSmall,
}

/// What an integration did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    pub steps: usize,
    pub rejected: usize,
    pub evaluations: usize,
    pub dt_min: f64,
    pub dt_max: f64,
    pub stop: StopReason,
    /// The time reached.
    pub t_end: f64,
}

impl Stats {
    fn starting_at(t0: f64) -> Self {
        Self {
            steps: 0,
            rejected: 0,
            evaluations: 0,
            dt_min: f64::INFINITY,
            dt_max: 0.0,
            stop: StopReason::Finished,
            t_end: t0,
        }
    }
}

/// Limits shared by both integrators.
#[derive(Debug, Clone, Copy)]
pub struct Budget<'a> {
    pub max_steps: usize,
    /// The wall-clock deadline and cancellation of the run (None: steps only).
    pub phase: Option<Phase<'a>>,
    /// ‖x‖∞ above which the run counts as diverged.
    pub divergence_limit: f64,
}

/// Steps between two readings of the clock (issue #30: reading it on every step was
/// 5 % of a 2R loop's time); a cancellation is read on every step.
const CLOCK_EVERY: usize = 32;

impl Budget<'_> {
    /// Whether the run must stop before its step number `count` (steps and rejected
    /// ones so far): cancelled, or, every [`CLOCK_EVERY`] steps, past its deadline.
    fn out_of_time(&self, count: usize) -> bool {
        self.phase.as_ref().is_some_and(|p| {
            if count.is_multiple_of(CLOCK_EVERY) {
                p.should_stop()
            } else {
                p.is_cancelled()
            }
        })
    }
}

fn diverged(x: &DVector<f64>, limit: f64) -> bool {
    x.iter().any(|v| !v.is_finite() || v.abs() > limit)
}

/// Reports stay finite: a non-finite state is not kept (the last finite one is).
fn keep_if_finite(x: &mut DVector<f64>, x1: &DVector<f64>) {
    if x1.iter().all(|v| v.is_finite()) {
        x.copy_from(x1);
    }
}

/// A local interpolant over one accepted step [t0, t0 + h].
pub enum Interpolant<'a> {
    /// Cubic Hermite from the end values and derivatives (RK4).
    Hermite {
        x0: &'a DVector<f64>,
        f0: &'a DVector<f64>,
        x1: &'a DVector<f64>,
        f1: &'a DVector<f64>,
        h: f64,
    },
    /// DOPRI5's continuous extension (CONTD5), 4th order.
    Dopri { r: &'a [DVector<f64>; 5] },
}

impl Interpolant<'_> {
    /// The state at θ ∈ [0, 1] of the step.
    pub fn at(&self, theta: f64) -> DVector<f64> {
        let n = match self {
            Interpolant::Hermite { x0, .. } => x0.len(),
            Interpolant::Dopri { r } => r[0].len(),
        };
        let mut out = DVector::zeros(n);
        self.at_into(theta, &mut out);
        out
    }

    /// [`Interpolant::at`] into `out` (of the state's length), allocating nothing:
    /// the form the closed loop reads every accepted step's end with (issue #30).
    /// Each entry is computed in the order `at` always used, so both agree bit for bit.
    pub fn at_into(&self, theta: f64, out: &mut DVector<f64>) {
        match self {
            Interpolant::Hermite { x1, .. } if theta == 1.0 => out.copy_from(x1),
            Interpolant::Hermite { x0, f0, x1, f1, h } => {
                let t2 = theta * theta;
                let t3 = t2 * theta;
                let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
                let h10 = t3 - 2.0 * t2 + theta;
                let h01 = -2.0 * t3 + 3.0 * t2;
                let h11 = t3 - t2;
                out.copy_from(x0);
                *out *= h00;
                out.axpy(h10 * h, f0, 1.0);
                out.axpy(h01, x1, 1.0);
                out.axpy(h11 * h, f1, 1.0);
            }
            Interpolant::Dopri { r } => {
                // r0 + θ(r1 + s(r2 + θ(r3 + s·r4))), s = 1 − θ, by Horner from inside.
                let s = 1.0 - theta;
                out.copy_from(&r[4]);
                *out *= s;
                *out += &r[3];
                *out *= theta;
                *out += &r[2];
                *out *= s;
                *out += &r[1];
                *out *= theta;
                *out += &r[0];
            }
        }
    }
}

/// Fixed-step RK4 from `t0` to `t1` with step ≤ `dt` (the last step is shortened).
/// `f(t, x, dx)` writes ẋ into `dx` (issue #30: no vector is allocated per step;
/// each entry is computed in the same order as the vector expressions it replaced,
/// so the results are bit-identical).
pub fn rk4<F, D>(
    f: &mut F,
    t0: f64,
    t1: f64,
    x: &mut DVector<f64>,
    dt: f64,
    budget: &Budget,
    dense: &mut D,
) -> Stats
where
    F: FnMut(f64, &DVector<f64>, &mut DVector<f64>),
    D: FnMut(f64, f64, &Interpolant<'_>),
{
    let n = x.len();
    let mut t = t0;
    let mut stats = Stats::starting_at(t0);
    let [
        mut k1,
        mut k2,
        mut k3,
        mut k4,
        mut k1_next,
        mut stage,
        mut x1,
    ] = std::array::from_fn(|_| DVector::<f64>::zeros(n));
    f(t, x, &mut k1);
    stats.evaluations += 1;
    while t < t1 {
        if stats.steps >= budget.max_steps || budget.out_of_time(stats.steps) {
            stats.stop = StopReason::Budget;
            break;
        }
        let h = dt.min(t1 - t);
        let half = 0.5 * h;
        for i in 0..n {
            stage[i] = x[i] + k1[i] * half;
        }
        f(t + 0.5 * h, &stage, &mut k2);
        for i in 0..n {
            stage[i] = x[i] + k2[i] * half;
        }
        f(t + 0.5 * h, &stage, &mut k3);
        for i in 0..n {
            stage[i] = x[i] + k3[i] * h;
        }
        f(t + h, &stage, &mut k4);
        let sixth = h / 6.0;
        for i in 0..n {
            x1[i] = x[i] + (k1[i] + k2[i] * 2.0 + k3[i] * 2.0 + k4[i]) * sixth;
        }
        stats.evaluations += 3;
        if diverged(&x1, budget.divergence_limit) {
            stats.stop = StopReason::Diverged;
            keep_if_finite(x, &x1);
            t += h;
            break;
        }
        f(t + h, &x1, &mut k1_next);
        stats.evaluations += 1;
        dense(
            t,
            t + h,
            &Interpolant::Hermite {
                x0: x,
                f0: &k1,
                x1: &x1,
                f1: &k1_next,
                h,
            },
        );
        std::mem::swap(x, &mut x1);
        std::mem::swap(&mut k1, &mut k1_next);
        t += h;
        stats.steps += 1;
        stats.dt_min = stats.dt_min.min(h);
        stats.dt_max = stats.dt_max.max(h);
    }
    stats.t_end = t;
    stats
}

// Dormand–Prince 5(4) coefficients (Hairer's DOPRI5).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// Tolerances of DOPRI5: the error of a step, scaled by atol + rtol·|x|, must have
/// RMS norm ≤ 1.
#[derive(Debug, Clone, Copy)]
pub struct Tolerance {
    pub rtol: f64,
    pub atol: f64,
}

/// Adaptive DOPRI5 from `t0` to `t1`; `h0` is the first step tried. `f(t, x, dx)`
/// writes ẋ into `dx`; the stages, the error and the dense-output coefficients live
/// in buffers made once per call, each entry computed in the order of the vector
/// expressions they replaced (issue #30: bit-identical results, no allocation per
/// step).
#[allow(clippy::too_many_arguments)]
pub fn dopri5<F, D>(
    f: &mut F,
    t0: f64,
    t1: f64,
    x: &mut DVector<f64>,
    tol: Tolerance,
    h0: f64,
    budget: &Budget,
    dense: &mut D,
) -> (Stats, f64)
where
    F: FnMut(f64, &DVector<f64>, &mut DVector<f64>),
    D: FnMut(f64, f64, &Interpolant<'_>),
{
    let n = x.len();
    let mut t = t0;
    let mut h = h0.min(t1 - t0).max(1e-14);
    let mut stats = Stats::starting_at(t0);
    let h_min = 1e-14 * (t1 - t0).abs().max(1.0);
    let [
        mut k1,
        mut k2,
        mut k3,
        mut k4,
        mut k5,
        mut k6,
        mut k7,
        mut stage,
        mut x1,
    ] = std::array::from_fn(|_| DVector::<f64>::zeros(n));
    let mut r: [DVector<f64>; 5] = std::array::from_fn(|_| DVector::zeros(n));
    // The RMS of the scaled error divides by the state's length.
    let scale = n.max(1) as f64;
    f(t, x, &mut k1);
    stats.evaluations += 1;
    while t < t1 {
        let count = stats.steps + stats.rejected;
        if count >= budget.max_steps || budget.out_of_time(count) {
            stats.stop = StopReason::Budget;
            break;
        }
        let last = t + h >= t1;
        if last {
            h = t1 - t;
        }
        let h21 = h * A21;
        for i in 0..n {
            stage[i] = x[i] + k1[i] * h21;
        }
        f(t + C2 * h, &stage, &mut k2);
        for i in 0..n {
            stage[i] = x[i] + (k1[i] * A31 + k2[i] * A32) * h;
        }
        f(t + C3 * h, &stage, &mut k3);
        for i in 0..n {
            stage[i] = x[i] + (k1[i] * A41 + k2[i] * A42 + k3[i] * A43) * h;
        }
        f(t + C4 * h, &stage, &mut k4);
        for i in 0..n {
            stage[i] = x[i] + (k1[i] * A51 + k2[i] * A52 + k3[i] * A53 + k4[i] * A54) * h;
        }
        f(t + C5 * h, &stage, &mut k5);
        for i in 0..n {
            stage[i] =
                x[i] + (k1[i] * A61 + k2[i] * A62 + k3[i] * A63 + k4[i] * A64 + k5[i] * A65) * h;
        }
        f(t + h, &stage, &mut k6);
        for i in 0..n {
            x1[i] =
                x[i] + (k1[i] * A71 + k3[i] * A73 + k4[i] * A74 + k5[i] * A75 + k6[i] * A76) * h;
        }
        f(t + h, &x1, &mut k7);
        stats.evaluations += 6;
        let err = ((0..n)
            .map(|i| {
                let e =
                    (k1[i] * E1 + k3[i] * E3 + k4[i] * E4 + k5[i] * E5 + k6[i] * E6 + k7[i] * E7)
                        * h;
                let sc = tol.atol + tol.rtol * x[i].abs().max(x1[i].abs());
                (e / sc).powi(2)
            })
            .sum::<f64>()
            / scale)
            .sqrt();
        if !err.is_finite() {
            // A non-finite stage: shrink hard; give up as diverged if already tiny.
            if h <= h_min {
                stats.stop = StopReason::Diverged;
                break;
            }
            h *= 0.1;
            stats.rejected += 1;
            continue;
        }
        if err <= 1.0 {
            if diverged(&x1, budget.divergence_limit) {
                stats.stop = StopReason::Diverged;
                keep_if_finite(x, &x1);
                t += h;
                break;
            }
            for i in 0..n {
                let dx = x1[i] - x[i];
                let kh = k1[i] * h - dx;
                r[0][i] = x[i];
                r[1][i] = dx;
                r[2][i] = kh;
                r[3][i] = dx - k7[i] * h - kh;
                r[4][i] =
                    (k1[i] * D1 + k3[i] * D3 + k4[i] * D4 + k5[i] * D5 + k6[i] * D6 + k7[i] * D7)
                        * h;
            }
            dense(t, t + h, &Interpolant::Dopri { r: &r });
            std::mem::swap(x, &mut x1);
            std::mem::swap(&mut k1, &mut k7);
            t = if last { t1 } else { t + h };
            stats.steps += 1;
            stats.dt_min = stats.dt_min.min(h);
            stats.dt_max = stats.dt_max.max(h);
            let factor = (0.9 * err.max(1e-10).powf(-0.2)).clamp(0.2, 5.0);
            h *= factor;
        } else {
            stats.rejected += 1;
            h *= (0.9 * err.powf(-0.2)).clamp(0.1, 1.0);
            if h < h_min {
                stats.stop = StopReason::StepTooSmall;
                break;
            }
        }
    }
    stats.t_end = t;
    (stats, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn budget() -> Budget<'static> {
        Budget {
            max_steps: 1_000_000,
            phase: None,
            divergence_limit: 1e12,
        }
    }

    /// ẋ = A x with a rotation plus decay: x(t) = e^{−t/2}(cos 3t, −sin 3t).
    fn exact(t: f64) -> [f64; 2] {
        let d = (-0.5 * t).exp();
        [d * (3.0 * t).cos(), -d * (3.0 * t).sin()]
    }

    fn rhs(_t: f64, x: &DVector<f64>, dx: &mut DVector<f64>) {
        dx[0] = -0.5 * x[0] + 3.0 * x[1];
        dx[1] = -3.0 * x[0] - 0.5 * x[1];
    }

    #[test]
    fn dopri5_and_its_dense_output_match_the_exact_solution() {
        let mut x = DVector::from_vec(vec![1.0, 0.0]);
        let mut worst_dense: f64 = 0.0;
        let mut dense = |t0: f64, t1: f64, p: &Interpolant<'_>| {
            for k in 1..4 {
                let th = f64::from(k) / 4.0;
                let v = p.at(th);
                let e = exact(t0 + th * (t1 - t0));
                worst_dense = worst_dense
                    .max((v[0] - e[0]).abs())
                    .max((v[1] - e[1]).abs());
            }
        };
        let tol = Tolerance {
            rtol: 1e-10,
            atol: 1e-12,
        };
        let (stats, _) = dopri5(&mut rhs, 0.0, 2.0, &mut x, tol, 1e-3, &budget(), &mut dense);
        assert_eq!(stats.stop, StopReason::Finished);
        let e = exact(2.0);
        assert!((x[0] - e[0]).abs() < 1e-9 && (x[1] - e[1]).abs() < 1e-9);
        assert!(worst_dense < 1e-8, "dense output error {worst_dense}");
    }

    #[test]
    fn a_non_finite_state_ends_the_run_as_diverged() {
        // ẋ = x² blows up at t = 1 from x(0) = 1.
        let mut f = |_t: f64, x: &DVector<f64>, dx: &mut DVector<f64>| dx[0] = x[0] * x[0];
        let mut x = DVector::from_vec(vec![1.0]);
        let b = Budget {
            divergence_limit: 1e8,
            ..budget()
        };
        let stats = rk4(&mut f, 0.0, 2.0, &mut x, 1e-3, &b, &mut |_, _, _| {});
        assert_eq!(stats.stop, StopReason::Diverged);
        assert!(stats.t_end < 1.01);
    }
}
