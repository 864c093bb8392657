//! The law-neutral optimisation adaptor: argmin's Nelder–Mead for two jobs, and its
//! Brent method for one ([`minimise_scalar`]: Bestaoui's pole):
//! an independent minimisation of Kasac's Î (49)
//! from a different start than the fixed point, to cross-check (54)–(55); and the
//! local refinement of `sampled` model bounds ([`local_maximise`]).
//!
//! This is the only module that uses argmin. Both runs switch off argmin's per-iteration
//! bookkeeping (`counting(false)`: a `String`-keyed map of evaluation counts copied
//! every iteration; `timer(false)`: an `Instant` per iteration): nothing here reads
//! them. The cross-check's parameter is a stack `Vector2` (argmin-math's nalgebra
//! backend), so its iterations do not allocate.

use argmin::core::{CostFunction, Error, Executor, State, TerminationReason, TerminationStatus};
use argmin::solver::neldermead::NelderMead;
use nalgebra::Vector2;

/// Result of the cross-check.
#[derive(Debug, Clone, PartialEq)]
pub struct CrossCheck {
    pub kd_min: f64,
    pub ki_max: f64,
    pub performance_bound: f64,
    pub iterations: u64,
    /// argmin's termination reason, as text.
    pub termination: String,
    pub converged: bool,
}

/// An objective of two positive arguments over their logarithms (positivity is
/// built in), +∞ where it is undefined (`None`: for Kasac's Î, where S_M ≤ 0).
struct LogObjective<'a, F>(&'a F);

impl<F: Fn(f64, f64) -> Option<f64>> CostFunction for LogObjective<'_, F> {
    type Param = Vector2<f64>;
    type Output = f64;
    fn cost(&self, p: &Self::Param) -> Result<f64, Error> {
        let (kd, ki) = (p[0].exp(), p[1].exp());
        Ok((self.0)(kd, ki).unwrap_or(f64::INFINITY))
    }
}

/// Settings: Nelder–Mead stops when the standard deviation of the simplex's Î values
/// falls below `sd_tolerance` (relative to Î at the start), or after `max_iterations`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrossCheckSettings {
    /// Default 1e-13.
    pub sd_tolerance: f64,
    /// Default 1000.
    pub max_iterations: u64,
}

impl Default for CrossCheckSettings {
    fn default() -> Self {
        Self {
            sd_tolerance: 1e-13,
            max_iterations: 1000,
        }
    }
}

/// Minimises `value` (Kasac's Î as a function of (k_Dm, k_IM), both positive) from
/// `start`. Returns `None` when it is undefined at the start (for Î: k₁ ≤ 0 or
/// S_M ≤ 0 there) or the solver fails to produce a finite point.
pub fn minimise<F: Fn(f64, f64) -> Option<f64>>(
    value: &F,
    start: (f64, f64),
    settings: CrossCheckSettings,
) -> Option<CrossCheck> {
    let scale = value(start.0, start.1)?;
    let x0 = Vector2::new(start.0.ln(), start.1.ln());
    let simplex = vec![x0, x0 + Vector2::new(0.3, 0.0), x0 + Vector2::new(0.0, 0.3)];
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(settings.sd_tolerance * scale)
        .ok()?;
    let result = Executor::new(LogObjective(value), solver)
        .configure(|state| state.max_iters(settings.max_iterations).counting(false))
        .timer(false)
        .run()
        .ok()?;
    let state = result.state();
    let best = state.get_best_param()?;
    let (kd, ki) = (best[0].exp(), best[1].exp());
    let best_value = value(kd, ki)?;
    let (termination, converged) = match state.get_termination_status() {
        TerminationStatus::Terminated(TerminationReason::SolverConverged) => {
            ("solver converged".to_string(), true)
        }
        TerminationStatus::Terminated(reason) => (reason.text().to_string(), false),
        TerminationStatus::NotTerminated => ("not terminated".to_string(), false),
    };
    Some(CrossCheck {
        kd_min: kd,
        ki_max: ki,
        performance_bound: best_value,
        iterations: state.get_iter(),
        termination,
        converged,
    })
}

struct Scalar<'a, F>(&'a F);

impl<F: Fn(f64) -> f64> CostFunction for Scalar<'_, F> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, p: &f64) -> Result<f64, Error> {
        let v = (self.0)(*p);
        Ok(if v.is_finite() { v } else { f64::INFINITY })
    }
}

/// Minimises `f` over [lo, hi] by Brent's method (argmin's `BrentOpt`: golden
/// section with parabolic steps), to the relative tolerance `tolerance`, in at most
/// `max_iterations`. Returns (x, f(x), iterations, converged); `None` when the
/// interval is empty or not finite, or the solver produced no point.
pub fn minimise_scalar<F: Fn(f64) -> f64>(
    f: &F,
    lo: f64,
    hi: f64,
    tolerance: f64,
    max_iterations: u64,
) -> Option<(f64, f64, u64, bool)> {
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return None;
    }
    let solver = argmin::solver::brent::BrentOpt::new(lo, hi).set_tolerance(tolerance, 1e-12);
    let result = Executor::new(Scalar(f), solver)
        .configure(|state| state.max_iters(max_iterations).counting(false))
        .timer(false)
        .run()
        .ok()?;
    let state = result.state();
    let x = *state.get_best_param()?;
    let converged = matches!(
        state.get_termination_status(),
        TerminationStatus::Terminated(TerminationReason::SolverConverged)
    );
    Some((x, f(x), state.get_iter(), converged))
}

struct Negated<'a, F>(&'a F);

impl<F: Fn(&[f64]) -> f64> CostFunction for Negated<'_, F> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Self::Param) -> Result<f64, Error> {
        let v = (self.0)(p);
        Ok(if v.is_finite() { -v } else { f64::INFINITY })
    }
}

/// Maximises `f` locally by Nelder–Mead from `start`, with an initial simplex of
/// edge `step` along each coordinate, for at most `max_iterations`. Returns the best
/// point and value found (never worse than the start); `f` should clamp its
/// argument to its domain itself.
pub fn local_maximise<F: Fn(&[f64]) -> f64>(
    f: &F,
    start: &[f64],
    step: f64,
    max_iterations: u64,
) -> (Vec<f64>, f64) {
    let start_value = f(start);
    let mut simplex = vec![start.to_vec()];
    for i in 0..start.len() {
        let mut p = start.to_vec();
        p[i] += step;
        simplex.push(p);
    }
    let fallback = (start.to_vec(), start_value);
    let Ok(solver) = NelderMead::new(simplex).with_sd_tolerance(1e-15) else {
        return fallback;
    };
    let Ok(result) = Executor::new(Negated(f), solver)
        .configure(|state| state.max_iters(max_iterations).counting(false))
        .timer(false)
        .run()
    else {
        return fallback;
    };
    match result.state().get_best_param() {
        Some(best) => {
            let value = f(best);
            if value > start_value {
                (best.clone(), value)
            } else {
                fallback
            }
        }
        None => fallback,
    }
}
