//! Integrators on nalgebra state vectors: the classical fixed-step RK4, the adaptive
//! Dormand–Prince 5(4) with its 4th-order dense output (Hairer, Nørsett, Wanner,
//! "Solving ODEs I", Sec. II.5 and II.6, code DOPRI5/CONTD5), and, for stiff loops,
//! the modified Rosenbrock triple of MATLAB's ode23s (Shampine and Reichelt, "The
//! MATLAB ODE Suite", SIAM J. Sci. Comput. 18, 1997, Sec. 3.1 and 4.1): a
//! Rosenbrock-W method of order 2 whatever the Jacobian used, L-stable, with a
//! 3rd-order error estimate and a free 2nd-order interpolant (issue #30).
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
    /// ode23s's interpolant (Shampine–Reichelt Sec. 3.1), 2nd order:
    /// x(t₀ + θh) = x₀ + h[θ(1−θ)/(1−2d)·k₁ + θ(θ−2d)/(1−2d)·k₂].
    Rosenbrock {
        x0: &'a DVector<f64>,
        k1: &'a DVector<f64>,
        k2: &'a DVector<f64>,
        x1: &'a DVector<f64>,
        h: f64,
    },
}

impl Interpolant<'_> {
    /// The state at θ ∈ [0, 1] of the step.
    pub fn at(&self, theta: f64) -> DVector<f64> {
        let n = match self {
            Interpolant::Hermite { x0, .. } => x0.len(),
            Interpolant::Dopri { r } => r[0].len(),
            Interpolant::Rosenbrock { x0, .. } => x0.len(),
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
            Interpolant::Rosenbrock { x1, .. } if theta == 1.0 => out.copy_from(x1),
            Interpolant::Rosenbrock { x0, k1, k2, h, .. } => {
                let a = h * theta * (1.0 - theta) / (1.0 - 2.0 * ROS_D);
                let b = h * theta * (theta - 2.0 * ROS_D) / (1.0 - 2.0 * ROS_D);
                for i in 0..out.len() {
                    out[i] = x0[i] + a * k1[i] + b * k2[i];
                }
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

/// Tolerances of DOPRI5 and ode23s: the error of a step, scaled by atol + rtol·|x|,
/// must have RMS norm ≤ 1.
#[derive(Debug, Clone, Copy)]
pub struct Tolerance {
    pub rtol: f64,
    pub atol: f64,
}

impl Tolerance {
    /// The RMS over the state of eᵢ/(atol + rtol·max(|xᵢ|, |x₁ᵢ|)), `error(i)` = eᵢ,
    /// the step's error estimate (≤ 1: accepted). Summed in index order, as both
    /// integrators always did.
    fn scaled_rms(&self, x: &DVector<f64>, x1: &DVector<f64>, error: impl Fn(usize) -> f64) -> f64 {
        let n = x.len();
        ((0..n)
            .map(|i| {
                let sc = self.atol + self.rtol * x[i].abs().max(x1[i].abs());
                (error(i) / sc).powi(2)
            })
            .sum::<f64>()
            / n.max(1) as f64)
            .sqrt()
    }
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
        let err = tol.scaled_rms(x, &x1, |i| {
            (k1[i] * E1 + k3[i] * E3 + k4[i] * E4 + k5[i] * E5 + k6[i] * E6 + k7[i] * E7) * h
        });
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

/// ode23s's γ = d = 1/(2 + √2) (Shampine–Reichelt Sec. 3.1): W = I − h·d·J.
const ROS_D: f64 = 0.292_893_218_813_452_5;
/// ode23s's e₃₂ = 6 + √2.
const ROS_E32: f64 = 7.414_213_562_373_095;
/// The finite-difference Jacobian ∂f/∂x at (t, x) into `jac` and ∂f/∂t into `dfdt`
/// (forward differences, δⱼ = √ε·max(|xⱼ|, 1); ∂f/∂t backward when a forward probe
/// would pass `t1`); `f0` = f(t, x). Returns the evaluations it made.
#[allow(clippy::too_many_arguments)]
fn jacobian<F>(
    f: &mut F,
    t: f64,
    t1: f64,
    x: &DVector<f64>,
    f0: &DVector<f64>,
    jac: &mut nalgebra::DMatrix<f64>,
    dfdt: &mut DVector<f64>,
    probe: &mut DVector<f64>,
    out: &mut DVector<f64>,
) -> usize
where
    F: FnMut(f64, &DVector<f64>, &mut DVector<f64>),
{
    let n = x.len();
    let root_eps = f64::EPSILON.sqrt();
    probe.copy_from(x);
    for j in 0..n {
        let delta = root_eps * x[j].abs().max(1.0);
        probe[j] = x[j] + delta;
        // The step actually represented.
        let delta = probe[j] - x[j];
        f(t, probe, out);
        for i in 0..n {
            jac[(i, j)] = (out[i] - f0[i]) / delta;
        }
        probe[j] = x[j];
    }
    // Backward in time when a forward probe would pass the run's end `t1` (where f
    // may not be defined: review of issue #30).
    let mut dt = root_eps * t.abs().max(1.0);
    if t + dt > t1 {
        dt = -dt;
    }
    f(t + dt, x, out);
    for i in 0..n {
        dfdt[i] = (out[i] - f0[i]) / dt;
    }
    n + 1
}

/// Non-finite entries of a Jacobian or of ∂f/∂t replaced by 0: a W-method keeps its
/// order with any matrix and with T = 0 (the method on the system with t appended to
/// the state), so a probe that met a non-finite f costs steps, never the run
/// (review of issue #30: a NaN Jacobian was kept through every retry).
fn finite_or_zero<'a>(entries: impl Iterator<Item = &'a mut f64>) {
    for v in entries {
        if !v.is_finite() {
            *v = 0.0;
        }
    }
}

/// Adaptive ode23s (the modified Rosenbrock triple, Shampine–Reichelt Sec. 3.1) from
/// `t0` to `t1`, for stiff loops whose explicit steps are held at the stability
/// limit of their fastest pole (a 7-joint arm's wrist under its K_D: DOPRI5 takes
/// 1.6e-4 s steps where the motion needs milliseconds). Per step: the Jacobian, W =
/// I − h·d·J factorised once, three solves, two new evaluations (the third is the
/// next step's first). `jac(t, x, f(t, x), J)` writes an approximation of ∂f/∂x at (t, x) and
/// returns true (∂f/∂t is then taken as 0: an autonomous loop), or returns false for
/// forward differences (J and ∂f/∂t, n + 1 evaluations). A W-method keeps its order
/// with any J, and a J that misses a stiff mode costs steps only; but a J with a
/// stiffness the problem lacks misleads the error estimate h/6(k₁ − 2k₂ + k₃) and can
/// cost accuracy (a cold review measured ẏ = 1 under J = −10⁴ ending 0.9 % short), so
/// a caller gives its J only where it holds (`closed_loop::linear_jacobian` declines
/// a saturated command). The
/// error of a step, scaled by atol + rtol·|x|, must have RMS norm ≤ 1, as
/// [`dopri5`]'s. `h0` is the first step tried; the step to try next is returned with
/// the stats.
#[allow(clippy::too_many_arguments)]
pub fn rosenbrock23<F, G, D>(
    f: &mut F,
    jac: &mut G,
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
    G: FnMut(f64, &DVector<f64>, &DVector<f64>, &mut nalgebra::DMatrix<f64>) -> bool,
    D: FnMut(f64, f64, &Interpolant<'_>),
{
    let n = x.len();
    let mut t = t0;
    let mut h = h0.min(t1 - t0).max(1e-14);
    let mut stats = Stats::starting_at(t0);
    let h_min = 1e-14 * (t1 - t0).abs().max(1.0);
    let [
        mut f0,
        mut f1,
        mut f2,
        mut k1,
        mut k2,
        mut k3,
        mut stage,
        mut x1,
        mut dfdt,
        mut probe,
        mut scratch,
    ] = std::array::from_fn(|_| DVector::<f64>::zeros(n));
    let mut j = nalgebra::DMatrix::<f64>::zeros(n, n);

    f(t, x, &mut f0);
    stats.evaluations += 1;
    // Whether J (and ∂f/∂t) are those of the current (t, x): a rejected step keeps
    // them, an accepted one moves on.
    let mut jac_fresh = false;
    while t < t1 {
        let count = stats.steps + stats.rejected;
        if count >= budget.max_steps || budget.out_of_time(count) {
            stats.stop = StopReason::Budget;
            break;
        }
        if !jac_fresh {
            if jac(t, x, &f0, &mut j) {
                dfdt.fill(0.0);
            } else {
                stats.evaluations += jacobian(
                    f,
                    t,
                    t1,
                    x,
                    &f0,
                    &mut j,
                    &mut dfdt,
                    &mut probe,
                    &mut scratch,
                );
            }
            finite_or_zero(j.iter_mut());
            finite_or_zero(dfdt.iter_mut());
            jac_fresh = true;
        }
        let last = t + h >= t1;
        if last {
            h = t1 - t;
        }
        let hd = h * ROS_D;
        let mut w = j.clone();
        w.iter_mut().for_each(|v| *v *= -hd);
        for i in 0..n {
            w[(i, i)] += 1.0;
        }
        let lu = w.lu();
        // k₁ = W⁻¹(F₀ + h·d·T)
        for i in 0..n {
            k1[i] = f0[i] + hd * dfdt[i];
        }
        let solved_k1 = lu.solve_mut(&mut k1);
        // F₁ = f(t + h/2, x + h/2·k₁); k₂ = W⁻¹(F₁ − k₁) + k₁
        for i in 0..n {
            stage[i] = x[i] + 0.5 * h * k1[i];
        }
        f(t + 0.5 * h, &stage, &mut f1);
        for i in 0..n {
            k2[i] = f1[i] - k1[i];
        }
        let solved_k2 = lu.solve_mut(&mut k2);
        for i in 0..n {
            k2[i] += k1[i];
            x1[i] = x[i] + h * k2[i];
        }
        // F₂ = f(t + h, x₁); k₃ = W⁻¹(F₂ − e₃₂(k₂ − F₁) − 2(k₁ − F₀) + h·d·T)
        f(t + h, &x1, &mut f2);
        for i in 0..n {
            k3[i] = f2[i] - ROS_E32 * (k2[i] - f1[i]) - 2.0 * (k1[i] - f0[i]) + hd * dfdt[i];
        }
        let solved_k3 = lu.solve_mut(&mut k3);
        stats.evaluations += 2;
        let err = if solved_k1 && solved_k2 && solved_k3 {
            tol.scaled_rms(x, &x1, |i| h / 6.0 * (k1[i] - 2.0 * k2[i] + k3[i]))
        } else {
            f64::NAN
        };
        if !err.is_finite() {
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
            dense(
                t,
                t + h,
                &Interpolant::Rosenbrock {
                    x0: x,
                    k1: &k1,
                    k2: &k2,
                    x1: &x1,
                    h,
                },
            );
            std::mem::swap(x, &mut x1);
            std::mem::swap(&mut f0, &mut f2);
            t = if last { t1 } else { t + h };
            stats.steps += 1;
            stats.dt_min = stats.dt_min.min(h);
            stats.dt_max = stats.dt_max.max(h);
            jac_fresh = false;
            h *= (0.9 * err.max(1e-10).powf(-1.0 / 3.0)).clamp(0.2, 5.0);
        } else {
            stats.rejected += 1;
            h *= (0.9 * err.powf(-1.0 / 3.0)).clamp(0.1, 1.0);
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

    /// No Jacobian of the caller's: forward differences.
    fn no_jacobian(
        _t: f64,
        _x: &DVector<f64>,
        _f0: &DVector<f64>,
        _j: &mut nalgebra::DMatrix<f64>,
    ) -> bool {
        false
    }

    /// A stiff linear loop, ẋ = A x with eigenvalues −1 and −1e4 (a slow mode and a
    /// fast one, as a wrist under its K_D), from (1, 1): exact x(t) = V e^{Λt} V⁻¹ x₀.
    fn stiff(_t: f64, x: &DVector<f64>, dx: &mut DVector<f64>) {
        // A = V diag(−1, −1e4) V⁻¹ with V = [[1, 1], [1, −1]].
        let (a, b) = (-0.5 * (1.0 + 1e4), -0.5 * (1.0 - 1e4));
        dx[0] = a * x[0] + b * x[1];
        dx[1] = b * x[0] + a * x[1];
    }

    fn stiff_exact(t: f64) -> [f64; 2] {
        // x₀ = (1, 1) is the slow eigenvector (1, 1) alone... plus a fast part:
        // start from (1, 0) = ½(1, 1) + ½(1, −1).
        let (slow, fast) = (0.5 * (-t).exp(), 0.5 * (-1e4 * t).exp());
        [slow + fast, slow - fast]
    }

    /// ode23s follows the slow mode of a stiff loop to its tolerance, its dense
    /// output too, in a small fraction of the steps DOPRI5 needs at its stability
    /// limit (issue #30; Shampine–Reichelt Sec. 3.1).
    #[test]
    fn rosenbrock23_is_accurate_and_cheap_on_a_stiff_loop() {
        let tol = Tolerance {
            rtol: 1e-6,
            atol: 1e-9,
        };
        let mut worst_dense: f64 = 0.0;
        let mut dense = |t0: f64, t1: f64, p: &Interpolant<'_>| {
            for k in 1..4 {
                let th = f64::from(k) / 4.0;
                let v = p.at(th);
                let e = stiff_exact(t0 + th * (t1 - t0));
                worst_dense = worst_dense
                    .max((v[0] - e[0]).abs())
                    .max((v[1] - e[1]).abs());
            }
        };
        let mut x = DVector::from_vec(vec![1.0, 0.0]);
        let (ros, _) = rosenbrock23(
            &mut stiff,
            &mut no_jacobian,
            0.0,
            5.0,
            &mut x,
            tol,
            1e-5,
            &budget(),
            &mut dense,
        );
        assert_eq!(ros.stop, StopReason::Finished);
        let e = stiff_exact(5.0);
        assert!(
            (x[0] - e[0]).abs() < 1e-5 && (x[1] - e[1]).abs() < 1e-5,
            "{x:?} vs {e:?}"
        );
        assert!(worst_dense < 1e-4, "dense output error {worst_dense}");
        let mut y = DVector::from_vec(vec![1.0, 0.0]);
        let (dp, _) = dopri5(
            &mut stiff,
            0.0,
            5.0,
            &mut y,
            tol,
            1e-5,
            &budget(),
            &mut |_, _, _| {},
        );
        assert_eq!(dp.stop, StopReason::Finished);
        // DOPRI5 is held near 3.3/1e4 s per step (~15 000 steps); ode23s is not.
        assert!(dp.steps > 10_000, "{dp:?}");
        assert!(ros.steps * 20 < dp.steps, "ode23s {ros:?} vs DOPRI5 {dp:?}");
    }

    /// With the caller's Jacobian ode23s differences nothing (two evaluations a step
    /// and one to start) and is as accurate; with a Jacobian that misses the stiff
    /// mode it stays accurate (a W-method's order holds with any matrix) and pays in
    /// steps, not in error.
    #[test]
    fn rosenbrock23_takes_the_callers_jacobian() {
        let tol = Tolerance {
            rtol: 1e-6,
            atol: 1e-9,
        };
        let (a, b) = (-0.5 * (1.0 + 1e4), -0.5 * (1.0 - 1e4));
        let mut exact_jacobian =
            |_t: f64, _x: &DVector<f64>, _f: &DVector<f64>, j: &mut nalgebra::DMatrix<f64>| {
                j.copy_from(&nalgebra::DMatrix::from_row_slice(2, 2, &[a, b, b, a]));
                true
            };
        let mut x = DVector::from_vec(vec![1.0, 0.0]);
        let (s, _) = rosenbrock23(
            &mut stiff,
            &mut exact_jacobian,
            0.0,
            5.0,
            &mut x,
            tol,
            1e-5,
            &budget(),
            &mut |_, _, _| {},
        );
        assert_eq!(s.stop, StopReason::Finished);
        assert_eq!(s.evaluations, 1 + 2 * (s.steps + s.rejected), "{s:?}");
        let e = stiff_exact(5.0);
        assert!(
            (x[0] - e[0]).abs() < 1e-5 && (x[1] - e[1]).abs() < 1e-5,
            "{x:?} vs {e:?}"
        );
        // The slow mode's Jacobian alone (−1 on the diagonal of the eigenbasis).
        let mut slow_only =
            |_t: f64, _x: &DVector<f64>, _f: &DVector<f64>, j: &mut nalgebra::DMatrix<f64>| {
                j.copy_from(&nalgebra::DMatrix::from_row_slice(
                    2,
                    2,
                    &[-0.5, -0.5, -0.5, -0.5],
                ));
                true
            };
        let mut y = DVector::from_vec(vec![1.0, 0.0]);
        let (poor, _) = rosenbrock23(
            &mut stiff,
            &mut slow_only,
            0.0,
            5.0,
            &mut y,
            tol,
            1e-5,
            &budget(),
            &mut |_, _, _| {},
        );
        assert_eq!(poor.stop, StopReason::Finished);
        assert!(
            (y[0] - e[0]).abs() < 1e-5 && (y[1] - e[1]).abs() < 1e-5,
            "{y:?} vs {e:?}"
        );
        assert!(poor.steps > 5 * s.steps, "{poor:?} vs {s:?}");
    }

    /// On a smooth non-stiff loop ode23s converges at its order, 2: with the error
    /// per step held to the tolerance, ten times the accuracy asked costs
    /// 10^(1/3) ≈ 2.15 times the steps and divides the global error by
    /// 10^(2/3) ≈ 4.6.
    #[test]
    fn rosenbrock23_converges_at_order_two() {
        let mut steps = Vec::new();
        let mut errors = Vec::new();
        for rtol in [1e-5, 1e-6, 1e-7, 1e-8] {
            let tol = Tolerance {
                rtol,
                atol: rtol * 1e-2,
            };
            let mut x = DVector::from_vec(vec![1.0, 0.0]);
            let (s, _) = rosenbrock23(
                &mut rhs,
                &mut no_jacobian,
                0.0,
                2.0,
                &mut x,
                tol,
                1e-3,
                &budget(),
                &mut |_, _, _| {},
            );
            assert_eq!(s.stop, StopReason::Finished);
            let e = exact(2.0);
            errors.push((x[0] - e[0]).abs().max((x[1] - e[1]).abs()));
            steps.push(s.steps as f64);
        }
        for k in 1..steps.len() {
            let r = steps[k] / steps[k - 1];
            assert!((1.8..2.6).contains(&r), "step ratio {r} ({steps:?})");
            let g = errors[k - 1] / errors[k];
            assert!((3.5..6.0).contains(&g), "error ratio {g} ({errors:?})");
        }
    }

    /// Review of issue #30: ∂f/∂t was probed past the run's end, where f may be
    /// undefined (NaN for t > 1 here), and the NaN Jacobian was kept through every
    /// retry, ending a healthy run as diverged with no step. The probe now looks
    /// back, and a non-finite Jacobian entry (the caller's too) counts as 0.
    #[test]
    fn rosenbrock23_neither_probes_past_the_end_nor_keeps_a_nan_jacobian() {
        let tol = Tolerance {
            rtol: 1e-6,
            atol: 1e-9,
        };
        let mut f = |t: f64, x: &DVector<f64>, dx: &mut DVector<f64>| {
            dx[0] = if t > 1.0 { f64::NAN } else { -x[0] };
        };
        let mut x = DVector::from_vec(vec![1.0]);
        let (s, _) = rosenbrock23(
            &mut f,
            &mut no_jacobian,
            1.0 - 1e-9,
            1.0,
            &mut x,
            tol,
            1e-3,
            &budget(),
            &mut |_, _, _| {},
        );
        assert_eq!(s.stop, StopReason::Finished, "{s:?}");
        assert!(
            s.steps >= 1 && (x[0] - (-1e-9f64).exp()).abs() < 1e-12,
            "{x:?}"
        );
        let mut nan_jacobian =
            |_t: f64, _x: &DVector<f64>, _f: &DVector<f64>, j: &mut nalgebra::DMatrix<f64>| {
                j.fill(f64::NAN);
                true
            };
        let mut y = DVector::from_vec(vec![1.0]);
        let mut decay = |_t: f64, x: &DVector<f64>, dx: &mut DVector<f64>| dx[0] = -x[0];
        let (s, _) = rosenbrock23(
            &mut decay,
            &mut nan_jacobian,
            0.0,
            1.0,
            &mut y,
            tol,
            1e-3,
            &budget(),
            &mut |_, _, _| {},
        );
        assert_eq!(s.stop, StopReason::Finished, "{s:?}");
        assert!((y[0] - (-1.0f64).exp()).abs() < 1e-4, "{y:?}");
    }

    /// A blow-up ends the run as diverged, not in a hang or a panic.
    #[test]
    fn rosenbrock23_ends_a_blow_up_as_diverged() {
        let mut f = |_t: f64, x: &DVector<f64>, dx: &mut DVector<f64>| dx[0] = x[0] * x[0];
        let mut x = DVector::from_vec(vec![1.0]);
        let b = Budget {
            divergence_limit: 1e8,
            ..budget()
        };
        let tol = Tolerance {
            rtol: 1e-6,
            atol: 1e-9,
        };
        let (s, _) = rosenbrock23(
            &mut f,
            &mut no_jacobian,
            0.0,
            2.0,
            &mut x,
            tol,
            1e-3,
            &b,
            &mut |_, _, _| {},
        );
        assert!(
            matches!(s.stop, StopReason::Diverged | StopReason::StepTooSmall),
            "{s:?}"
        );
        assert!(s.t_end < 1.01, "{s:?}");
    }
}
