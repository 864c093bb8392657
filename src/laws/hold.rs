//! The zero-order hold's error over one period, shared by the sampled-data claims
//! of [`super::arimoto::sampled`] and [`super::kasac::sampled`] (issue #31).
//!
//! Both claims measure the state in ζ = (|q̇|_A, ‖e‖, ‖ξ‖) (A = K_D, |x|_A = √(xᵀAx),
//! e the position error, ξ the integral state measured from its equilibrium) and
//! bound the hold's deviation Δ(s) = (|q̇(s) − q̇_k|_A, ‖e(s) − e_k‖, ‖ξ(s) − ξ_k‖)
//! over an update interval by the comparison system D⁺Δ ≤ NΔ + Gζ_k, Δ(t_k) = 0
//! (each claim's proof, part (c)), with
//!
//! ```text
//! N = [[r(k_c v̄ + f_M + k_v)/λ_min,  √a_M(k_g + k₁)/λ_min,  0], [1/√a_m, 0, 0], [0, 1, 0]],
//! G = [[μ + r(k_c v̄ + k_v)/λ_min,  √a_M(b_h + k₁ + hc_M)/λ_min,  √a_M·c_M/λ_min], [1/√a_m, 0, 0], [0, 1, 0]],
//! Γ = (∫₀ʰ e^{Ns} ds)·G,   Ψ = (I − Γ)⁻¹Γ   (Δ ≤ Ψζ when ρ(Γ) < 1),
//! r₁ = Ψᵀ(1, 0, 0),  r₂ = Ψᵀ(0, b_δ + hc_M, c_M) + hc_M·(0, 1, 0),  r₃ = Ψᵀ(0, 1, 0),
//! Q(h) = Q₀ − ½Σⱼ(pⱼrⱼᵀ + rⱼpⱼᵀ),
//! ```
//!
//! μ = a_M/λ_min, r = √(a_M/a_m).
//!
//! **Viscous friction on the plant** (Mq̈ + Cor q̇ + g + F_v q̇ = u_k, F_v = diag fᵢ ≥ 0,
//! f_M = maxᵢfᵢ, exactly as stated: a plant with less or more is not covered, since
//! the proof counts on this much damping and the cross terms of a difference have
//! no sign). Friction acts continuously, not through the hold. Both claims then
//! run on the loop's damping A' = K_D + F_v (the continuous law at the current state
//! with A' is the continuous loop: Kasac's certificate and the PID's on the motion's
//! box treat it so; on full-turn bounds the PID's treats it as a disturbance), with
//! every a, norm and ζ in A' (a_m, a_M of A'), and the hold's error in the damping is
//! still only the controller's K_D(q̇_k − q̇): since 0 ⪯ K_D ⪯ A' (diagonal),
//! |xᵀK_D y| ≤ |x|_{A'}|y|_{A'}, so the pⱼ are unchanged. In the acceleration,
//! −K_D q̇_k − F_v q̇ = −A'q̇_k − F_v(q̇ − q̇_k), and ‖A'^½M⁻¹F_v(q̇ − q̇_k)‖ ≤
//! (√a_M f_M/λ_min)·Δ_v/√a_m: the term r·f_M/λ_min of N's first entry (and not of G,
//! whose terms are in ζ_k). Without friction f_M = 0 and A' = K_D. The back-EMF of DC
//! motors without inductance, −Gq̇ at the current velocity with the voltage held, is
//! such a damping too: F_v + G for F_v ([`super::arimoto::sampled`], "Through DC
//! motors").
//!
//! **A disturbance of Arimoto–Miyazaki (21) on the plant** (the gravity-compensated
//! laws only; [`super::arimoto::sampled`], "Under a disturbance"): a force g_r(θ, θ̇)
//! with ‖g_r‖ ≤ k₁‖e‖ + k_v‖θ̇‖ acts on the plant continuously, besides the held torque
//! (its constant part, the bias, is absorbed by the integral's shifted coordinate).
//! In the acceleration, ‖A'^½M⁻¹g_r‖ ≤ (√a_M/λ_min)(k₁(‖e_k‖ + Δ_e) + k_v(ζ_k,v +
//! Δ_v)/√a_m): k₁ joins k_g in N's and b_h in G's first row, and r·k_v/λ_min joins the
//! Coriolis term in both (the same shape: a force linear in the velocity). Without a
//! disturbance k₁ = k_v = 0, as for Kasac's law, which compensates nothing.
//!
//! What differs between the laws is Q₀ and the pⱼ
//! (the Lyapunov function's decrease and its gradient along the hold's error), and
//! two coefficients of the position error: b_h, the held torque's growth with
//! ‖e_k‖ in the acceleration (Arimoto–Miyazaki: b_M, gravity being compensated at
//! the sample; Kasac: b̄_M + k_g, gravity acting uncompensated), and b_δ, the held
//! torque's error per unit Δ_e (Arimoto–Miyazaki: k_g + b_M, the held ĝ(q_k) included;
//! Kasac: b̄_M). Everything here is arithmetic on finite inputs: no I/O, no panics.

// `!(x < y)` is meant: it is true for a NaN too, which must fail every hypothesis.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

/// A 3×3 matrix in the coordinates ζ = (|q̇|_A, ‖e‖, ‖ξ‖).
pub(crate) type M3 = [[f64; 3]; 3];

const IDENTITY: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

pub(crate) fn mul(a: &M3, b: &M3) -> M3 {
    let mut c = [[0.0; 3]; 3];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, slot) in row.iter_mut().enumerate() {
            *slot = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

/// What the comparison system of the hold's error reads (module docs).
#[derive(Debug, Clone, Copy)]
pub(crate) struct HoldBounds {
    /// λ_min ≤ λ_min{M} on the set, kg m², > 0.
    pub lambda_min: f64,
    /// a_m, a_M: the least and largest K_D,i, N m s/rad.
    pub a_min: f64,
    pub a_max: f64,
    /// k_c ≥ ‖C(q, x)x‖/‖x‖², kg m².
    pub k_c: f64,
    /// v̄ ≥ ‖q̇‖ on the set, rad/s.
    pub velocity_bound: f64,
    /// k_g ≥ ‖∂g/∂q‖, N m/rad.
    pub k_g: f64,
    /// b_h, N m/rad: the held torque's growth with ‖e_k‖ in the acceleration.
    pub held_position_gain: f64,
    /// b_δ, N m/rad: the held torque's error per unit of Δ_e.
    pub position_lipschitz: f64,
    /// c_M: the largest K_I,i (0 without integral), N m/(rad s).
    pub c_max: f64,
    /// f_M: the plant's largest viscous friction coefficient F_v,i, N m s/rad (0
    /// without friction); a_m, a_M are then those of the loop's K_D + F_v.
    pub plant_damping: f64,
    /// k₁ of a disturbance ‖g_r‖ ≤ k₁‖e‖ + k_v‖q̇‖ acting on the plant, N m/rad (0
    /// without; module docs).
    pub disturbance_position: f64,
    /// k_v of that disturbance, N m s/rad (0 without).
    pub disturbance_velocity: f64,
}

/// The most terms of ∫₀ʰ e^{Ns}ds = Σ_{j≥0} N^j h^{j+1}/(j+1)!; used only when
/// ‖N‖_∞h ≤ 1, where the remainder after 30 terms is below h/30! relative to h
/// (every term is non-negative: nothing cancels).
const SERIES_TERMS: usize = 30;

/// 31!, for the series' remainder.
const FACTORIAL_31: f64 = 8.222838654177922e33;

/// Relative inflation of each computed non-negative matrix, for rounding (each entry a
/// short sum of non-negative products, relative error far below it).
const ROUNDING: f64 = 1e-12;

/// N and G of the comparison system D⁺Δ ≤ NΔ + Gζ_k at period h (module docs).
fn comparison_system(b: &HoldBounds, h: f64) -> (M3, M3) {
    let lm = b.lambda_min;
    let (sa_min, sa_max) = (b.a_min.sqrt(), b.a_max.sqrt());
    let r = (b.a_max / b.a_min).sqrt();
    // The velocity-proportional forces: Coriolis and the disturbance's k_v.
    // (Written so that without a disturbance the figures are bit for bit those
    // before it.)
    let coriolis = r * b.k_c * b.velocity_bound / lm + r * b.disturbance_velocity / lm;
    // The plant's friction acts on q̇ − q̇_k only (module docs): N, not G.
    let friction = r * b.plant_damping / lm;
    let n: M3 = [
        [
            coriolis + friction,
            sa_max * (b.k_g + b.disturbance_position) / lm,
            0.0,
        ],
        [1.0 / sa_min, 0.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    let mu = b.a_max / lm;
    let g: M3 = [
        [
            mu + coriolis,
            sa_max * (b.held_position_gain + b.disturbance_position + h * b.c_max) / lm,
            sa_max * b.c_max / lm,
        ],
        [1.0 / sa_min, 0.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    (n, g)
}

/// Q(h) = Q₀ − ½Σⱼ(pⱼrⱼᵀ + rⱼpⱼᵀ) (module docs), or None when ρ(Γ) ≤
/// [`RADIUS_CAP`] is not shown or the series' range is left.
pub(crate) fn decay_matrix(q0: &M3, p: &M3, b: &HoldBounds, h: f64) -> Option<M3> {
    let (n, g) = comparison_system(b, h);
    let norm = n.iter().map(|r| r.iter().sum::<f64>()).fold(0.0, f64::max);
    if !(norm * h <= 1.0) {
        return None;
    }
    let mut phi = [[0.0; 3]; 3];
    let mut term: M3 = [[h, 0.0, 0.0], [0.0, h, 0.0], [0.0, 0.0, h]];
    for j in 1..=SERIES_TERMS {
        for (p, t) in phi.iter_mut().flatten().zip(term.iter().flatten()) {
            *p += t;
        }
        term = mul(&n, &term);
        let scale = h / (j as f64 + 1.0);
        for t in term.iter_mut().flatten() {
            *t *= scale;
        }
    }
    // The remainder Σ_{j≥30} N^j h^{j+1}/(j+1)! is ≥ 0 entrywise and each entry is at
    // most its ∞-norm, ≤ h·Σ_{j≥30} x^j/(j+1)! ≤ 2h·x³⁰/31! with x = ‖N‖_∞h ≤ 1
    // (a review: a bound by the next term alone fails entrywise, where N's powers
    // alternate zeros).
    let remainder = 2.0 * h * (norm * h).powi(SERIES_TERMS as i32) / FACTORIAL_31;
    for p in phi.iter_mut().flatten() {
        *p = (*p + remainder) * (1.0 + ROUNDING);
    }
    let gamma = mul(&phi, &g);
    let psi = neumann_tail(&gamma)?;
    let column = |v: [f64; 3]| -> [f64; 3] {
        let mut out = [0.0; 3];
        for (j, o) in out.iter_mut().enumerate() {
            *o = (0..3).map(|i| v[i] * psi[i][j]).sum();
        }
        out
    };
    let r1 = column([1.0, 0.0, 0.0]);
    let mut r2 = column([0.0, b.position_lipschitz + h * b.c_max, b.c_max]);
    r2[1] += h * b.c_max;
    let r3 = column([0.0, 1.0, 0.0]);
    let r = [r1, r2, r3];
    let mut q = *q0;
    for (i, row) in q.iter_mut().enumerate() {
        for (j, slot) in row.iter_mut().enumerate() {
            let cross: f64 = (0..3).map(|k| p[k][i] * r[k][j] + r[k][i] * p[k][j]).sum();
            *slot -= 0.5 * cross;
        }
    }
    Some(q)
}

/// The most ρ(Γ) accepted: (I − Γ)⁻¹ then has a condition number of at most about
/// 1/(1 − 0.9) = 10 in the weighted norm, so its computed entries are good to ~10⁻¹⁴.
pub(crate) const RADIUS_CAP: f64 = 0.9;

/// Relative inflation of the computed Ψ (a 3×3 inverse of condition ≤ ~10): a
/// rounding allowance argued ample (I − Γ is an M-matrix with ρ(Γ) ≤ 0.9, whose
/// minors cancel mildly), not proved.
const INVERSE_ROUNDING: f64 = 1e-9;

/// Ψ = (I − Γ)⁻¹Γ = Σ_{j≥1}Γʲ for Γ ≥ 0, when ρ(Γ) ≤ [`RADIUS_CAP`] is shown: by the
/// Collatz–Wielandt bound ρ(Γ) ≤ maxᵢ(Γx)ᵢ/xᵢ for any x > 0, with x from a few
/// power iterations (any positive x gives a true bound; the iterations only make it
/// tight, which Γ's mixed units need: a plain ‖Γ‖_∞ mixes rad/s with rad). Ψ is then
/// the adjugate formula, entrywise at least 0 in exact arithmetic, clamped at 0 and
/// inflated by [`INVERSE_ROUNDING`].
pub(crate) fn neumann_tail(gamma: &M3) -> Option<M3> {
    if !gamma.iter().flatten().all(|v| *v >= 0.0 && v.is_finite()) {
        return None;
    }
    let apply = |x: &[f64; 3]| -> [f64; 3] {
        let mut y = [0.0; 3];
        for (i, yi) in y.iter_mut().enumerate() {
            *yi = (0..3).map(|k| gamma[i][k] * x[k]).sum();
        }
        y
    };
    // Power iterations on Γ + 10⁻³·max(Γ)·J keep x positive (J all ones).
    let top = gamma.iter().flatten().copied().fold(0.0, f64::max);
    let mut x = [1.0; 3];
    for _ in 0..60 {
        let y = apply(&x);
        let sum: f64 = x.iter().sum();
        let mut next = [0.0; 3];
        for i in 0..3 {
            next[i] = y[i] + 1e-3 * top * sum;
        }
        let norm = next.iter().copied().fold(0.0, f64::max);
        if !(norm > 0.0 && norm.is_finite()) {
            break;
        }
        for i in 0..3 {
            x[i] = next[i] / norm;
        }
    }
    if !x.iter().all(|v| *v > 0.0 && v.is_finite()) {
        x = [1.0; 3];
    }
    let y = apply(&x);
    let radius = (0..3).map(|i| y[i] / x[i]).fold(0.0, f64::max);
    if !(radius <= RADIUS_CAP) {
        return None;
    }
    let a: M3 = std::array::from_fn(|i| std::array::from_fn(|j| IDENTITY[i][j] - gamma[i][j]));
    let det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
    if !(det > 0.0 && det.is_finite()) {
        return None;
    }
    let cof =
        |r0: usize, r1: usize, c0: usize, c1: usize| a[r0][c0] * a[r1][c1] - a[r0][c1] * a[r1][c0];
    let adj: M3 = [
        [cof(1, 2, 1, 2), -cof(0, 2, 1, 2), cof(0, 1, 1, 2)],
        [-cof(1, 2, 0, 2), cof(0, 2, 0, 2), -cof(0, 1, 0, 2)],
        [cof(1, 2, 0, 1), -cof(0, 2, 0, 1), cof(0, 1, 0, 1)],
    ];
    let inverse: M3 = std::array::from_fn(|i| std::array::from_fn(|j| adj[i][j] / det));
    let mut psi = mul(&inverse, gamma);
    for v in psi.iter_mut().flatten() {
        *v = v.max(0.0) * (1.0 + INVERSE_ROUNDING);
    }
    Some(psi)
}

/// Whether the symmetric `dim`×`dim` leading block of `q` is positive definite, as
/// its least LDLᵀ pivot relative to its largest diagonal entry (Sylvester: all pivots
/// positive exactly when it is); ≤ 0 when it is not.
pub(crate) fn relative_pivot(q: &M3, dim: usize) -> f64 {
    let scale = (0..dim).map(|i| q[i][i].abs()).fold(0.0, f64::max);
    if !(scale > 0.0 && scale.is_finite()) {
        return f64::NEG_INFINITY;
    }
    let mut l = [[0.0; 3]; 3];
    let mut d = [0.0; 3];
    let mut least = f64::INFINITY;
    for j in 0..dim {
        let mut v = q[j][j];
        for k in 0..j {
            v -= l[j][k] * l[j][k] * d[k];
        }
        d[j] = v;
        least = least.min(v / scale);
        if !(v > 0.0) {
            return least.min(0.0);
        }
        for i in j + 1..dim {
            let mut w = q[i][j];
            for k in 0..j {
                w -= l[i][k] * l[j][k] * d[k];
            }
            l[i][j] = w / v;
        }
    }
    least
}

/// The least relative pivot accepted: Q(h) must be positive definite by more than
/// rounding could hide (its entries are sums of a few dozen products); an allowance
/// argued ample, not proved.
pub(crate) const PIVOT_FLOOR: f64 = 1e-9;

/// Halvings of the bracket of log h (10⁻¹² … 10 s): a relative resolution of 2⁻³⁴
/// of the bracket's 27.6 e-folds, about 1.6·10⁻⁹.
const BISECTIONS: usize = 34;

/// The longest h for which `check` passes, by bisection of log h on 10⁻¹² … 10 s;
/// None when not even 10⁻¹² s passes. The point returned passed `check` at its own h.
pub(crate) fn longest<P>(check: impl Fn(f64) -> Option<P>) -> Option<P> {
    let mut best = check(1e-12)?;
    if let Some(p) = check(10.0) {
        return Some(p);
    }
    let (mut lo, mut hi) = (1e-12f64.ln(), 10f64.ln());
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (lo + hi);
        match check(mid.exp()) {
            Some(p) => {
                best = p;
                lo = mid;
            }
            None => hi = mid,
        }
    }
    Some(best)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounds(plant_damping: f64) -> HoldBounds {
        HoldBounds {
            lambda_min: 0.02,
            a_min: 4.0,
            a_max: 9.0,
            k_c: 0.05,
            velocity_bound: 30.0,
            k_g: 10.0,
            held_position_gain: 310.0,
            position_lipschitz: 300.0,
            c_max: 40.0,
            plant_damping,
            disturbance_position: 0.0,
            disturbance_velocity: 0.0,
        }
    }

    #[test]
    fn the_comparison_system_has_its_documented_entries() {
        // The module doc's N and G, entry by entry (r = √(a_M/a_m) = 1.5, μ = 450).
        let h = 1e-4;
        let (n, g) = comparison_system(&bounds(6.0), h);
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs().max(1.0);
        assert!(close(n[0][0], 1.5 * (0.05 * 30.0 + 6.0) / 0.02), "{n:?}");
        assert!(close(n[0][1], 3.0 * 10.0 / 0.02));
        assert!(close(n[1][0], 0.5) && n[2][1] == 1.0 && n[0][2] == 0.0);
        // The friction is not in G: G's terms are in ζ_k, the friction's in Δ_v.
        assert!(close(g[0][0], 450.0 + 1.5 * 0.05 * 30.0 / 0.02), "{g:?}");
        assert!(close(g[0][1], 3.0 * (310.0 + h * 40.0) / 0.02));
        assert!(close(g[0][2], 3.0 * 40.0 / 0.02));
        let (n0, g0) = comparison_system(&bounds(0.0), h);
        assert!(close(n[0][0] - n0[0][0], 1.5 * 6.0 / 0.02));
        assert_eq!(g, g0);
        // A disturbance k₁ = 7, k_v = 2: k₁ beside k_g in N and b_h in G, r·k_v/λ_min
        // beside the Coriolis term in both.
        let disturbed = HoldBounds {
            disturbance_position: 7.0,
            disturbance_velocity: 2.0,
            ..bounds(0.0)
        };
        let (nd, gd) = comparison_system(&disturbed, h);
        assert!(close(nd[0][0] - n0[0][0], 1.5 * 2.0 / 0.02), "{nd:?}");
        assert!(close(nd[0][1], 3.0 * 17.0 / 0.02));
        assert!(close(gd[0][0] - g0[0][0], 1.5 * 2.0 / 0.02));
        assert!(close(gd[0][1], 3.0 * (317.0 + h * 40.0) / 0.02));
        assert_eq!((nd[1], nd[2], gd[1], gd[2]), (n0[1], n0[2], g0[1], g0[2]));
        assert_eq!(gd[0][2], g0[0][2]);
    }
}

#[cfg(test)]
pub(crate) mod test_support {
    /// The spectral radius of the exact zero-order-hold discretisation of the one-joint
    /// loop m θ̈ = u_k, u_k = −aθ̇_k − bθ_k − cξ_k (ξ̇ = θ, continuous integral), over
    /// one period h: x_{k+1} = F x_k with F from the matrix exponential of
    /// [[0, 1, 0, 0], [0, 0, 0, 1/m], [1, 0, 0, 0], [0, 0, 0, 0]] (state θ, θ̇, ξ, u),
    /// by a long Taylor series in f64 (the test's independent oracle).
    pub(crate) fn zoh_radius(m: f64, a: f64, b: f64, c: f64, h: f64) -> f64 {
        zoh_radius_with_friction(m, a, b, c, 0.0, h)
    }

    /// [`zoh_radius`] of the plant m θ̈ = u_k − fθ̇: viscous friction f acting
    /// continuously, the controller's damping a held.
    pub(crate) fn zoh_radius_with_friction(m: f64, a: f64, b: f64, c: f64, f: f64, h: f64) -> f64 {
        zoh_radius_perturbed(m, a, b, c, f, 0.0, h)
    }

    /// [`zoh_radius`] of the plant m θ̈ = u_k − fθ̇ − sθ: a force acting continuously
    /// besides the held torque, f < 0 and s < 0 feeding energy in (a linear instance
    /// of Arimoto–Miyazaki (21) with k₁ = |s|, k_v = |f|).
    pub(crate) fn zoh_radius_perturbed(
        m: f64,
        a: f64,
        b: f64,
        c: f64,
        f: f64,
        s: f64,
        h: f64,
    ) -> f64 {
        let z = [
            [0.0, 1.0, 0.0, 0.0],
            [-s / m, -f / m, 0.0, 1.0 / m],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0],
        ];
        let mut e = [[0.0f64; 4]; 4];
        let mut term: [[f64; 4]; 4] =
            std::array::from_fn(|i| std::array::from_fn(|j| if i == j { 1.0 } else { 0.0 }));
        for k in 1..200 {
            for i in 0..4 {
                for j in 0..4 {
                    e[i][j] += term[i][j];
                }
            }
            let mut next = [[0.0f64; 4]; 4];
            for i in 0..4 {
                for j in 0..4 {
                    next[i][j] = (0..4).map(|l| z[i][l] * term[l][j]).sum::<f64>() * h / k as f64;
                }
            }
            term = next;
        }
        // x = (θ, θ̇, ξ); u = −bθ − aθ̇ − cξ held: F = E[0..3, 0..3] + E[0..3, 3]·kᵀ.
        let k = [-b, -a, -c];
        let f: Vec<Vec<f64>> = (0..3)
            .map(|i| (0..3).map(|j| e[i][j] + e[i][3] * k[j]).collect())
            .collect();
        let fm = nalgebra::Matrix3::from_fn(|i, j| f[i][j]);
        fm.complex_eigenvalues()
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max)
    }

    /// The next update interval of a held-loop test: `period`, or with `jitter` a
    /// xorshift draw of it times [0.05, 1) (every interval at most the period, as
    /// the claims allow).
    pub(crate) fn next_interval(seed: &mut u64, period: f64, jitter: bool) -> f64 {
        if !jitter {
            return period;
        }
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        period * (0.05 + 0.95 * (*seed >> 11) as f64 / (1u64 << 53) as f64)
    }

    /// One held interval of a one-joint test plant: (q, q̇, integral) integrated over
    /// `tau` by 16 classical RK4 steps of (q̇, q̈, integral rate) = `rhs(q, q̇)` (the
    /// held torque inside `rhs`; the integral enters nothing), calling `each` with
    /// the state after every step.
    pub(crate) fn held_interval(
        x: &mut (f64, f64, f64),
        tau: f64,
        rhs: impl Fn(f64, f64) -> (f64, f64, f64),
        mut each: impl FnMut(f64, f64, f64),
    ) {
        let (q, v, nu) = x;
        let dt = tau / 16.0;
        for _ in 0..16 {
            let k1 = rhs(*q, *v);
            let k2 = rhs(*q + 0.5 * dt * k1.0, *v + 0.5 * dt * k1.1);
            let k3 = rhs(*q + 0.5 * dt * k2.0, *v + 0.5 * dt * k2.1);
            let k4 = rhs(*q + dt * k3.0, *v + dt * k3.1);
            *q += dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            *v += dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
            *nu += dt / 6.0 * (k1.2 + 2.0 * k2.2 + 2.0 * k3.2 + k4.2);
            each(*q, *v, *nu);
        }
    }

    /// The exact ZOH stability limit of [`zoh_radius`]'s loop above `from` (where it
    /// is stable): bisection of log h on [from, 10 s] for where the radius crosses 1.
    pub(crate) fn exact_limit(m: f64, a: f64, b: f64, c: f64, from: f64) -> f64 {
        let (mut lo, mut hi) = (from, 10.0);
        for _ in 0..80 {
            let mid = (lo * hi).sqrt();
            if zoh_radius(m, a, b, c, mid) < 1.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }
}
