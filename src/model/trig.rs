//! Exact trigonometric forms of M(q) and ∂g/∂q for all-revolute models, from which
//! the `sound` bounds take box enclosures that stay tight on wide boxes.
//!
//! # The structure
//! A revolute joint's transform is affine in (cos qₖ, sin qₖ) (Rodrigues,
//! `dynamics::joint_transform`), and a product of joint transforms is affine in each
//! factor. So:
//! - every body's position (and centre of mass) is of degree ≤ 1 in each angle, the
//!   potential U(q) = −Σ m_b gᵀp_b(q) too, and so are g = ∂U/∂q and ∂g/∂q
//!   (differentiation keeps the harmonics of a trigonometric polynomial);
//! - CRBA gives, for j an ancestor of i or j = i, M_ij = S_iᵀ I_iᶜ X_{i←j} S_j, where
//!   the composite inertia I_iᶜ = Σ_{b ⪰ i} X_{b←i}ᵀ I_b X_{b←i} (in frame i) is a sum
//!   of quadratic forms in the transforms of the joints strictly below i, and the
//!   motion transform X_{i←j} is a product of the transforms of the joints on the path
//!   (j, i]. So M_ij is a trigonometric polynomial of degree ≤ 2 in each angle, it does
//!   not depend on the joints outside (j, i] ∪ {strict descendants of i} (in particular
//!   not on j nor on a base joint), and M_ij = 0 when neither joint is an ancestor of
//!   the other.
//!
//! The entry's polynomial is stored over the joints it depends on only, with the
//! harmonics of order 2 dropped along the path (j, i] (exactly 0 by the above): on a
//! 7-joint arm this keeps about 47 000 of the 130 000 coefficients.
//!
//! These claims are checked numerically in the tests (the forms below reproduce the
//! interval CRBA and the interval gravity at random points of arm6, the UR5 and the
//! Panda, which would fail if a degree were higher).
//!
//! # Exact coefficients, rigorously
//! A trigonometric polynomial of degree ≤ d in one angle is interpolated exactly by
//! its values at the N = 2d + 1 nodes θₘ = 2πm/N, m = 0..N: with vₘ its values,
//! a₀ = (1/N)Σ vₘ, a_k = (2/N)Σ vₘ cos kθₘ, b_k = (2/N)Σ vₘ sin kθₘ (k = 1..d), by the
//! discrete orthogonality of the harmonics of order ≤ d on N > 2d nodes. In several
//! angles the same transform is applied along each axis in turn (the tensor-product
//! basis). The nodes are enclosed in intervals (θₘ is not a float), the samples are the
//! interval CRBA (interval gravity) on those enclosures, the weights are interval
//! cosines and sines of enclosures of kθₘ, and every sum and product rounds outward:
//! so each computed interval coefficient contains the exact coefficient of the exact
//! function of the model's (f64) parameters.
//!
//! # Enclosures over a box
//! With c_α the coefficients and φ_h the basis (1, cos kθ, sin kθ), f(q) =
//! Σ_α c_α Πⱼ φ_{αⱼ}(qⱼ). Over a box, each φ_h(qⱼ) (and its derivatives, which are ±k,
//! ±k² times a basis function) is enclosed by the interval cosine and sine of kqⱼ,
//! which are exact ranges up to rounding; the sum is contracted one axis at a time
//! (last axis first: Σ_{α'} Π φ(·) Σ_h c_{α',h}Φ_h), which by the inclusion property
//! encloses f over the box. The same holds at a point (point intervals), and for
//! ∂f/∂qₖ (the basis of axis k replaced by its derivative). Differentiating the
//! coefficients instead (a cos kθ + b sin kθ ↦ k(b cos kθ − a sin kθ)) gives the
//! forms of ∂M/∂qᵢ (and of ∂g/∂q from g) exactly. The value contractions of the
//! last axes are shared by the derivatives along the earlier ones
//! ([`TrigPoly::enclose_all`]), so f and its whole gradient over a box cost about
//! three contractions of the full tensor.

use rayon::prelude::*;

use super::dynamics::{gravity_generic, mass_matrix_generic};
use super::scalar::{Interval, Real};
use super::{JointKind, Model};

/// Most samples (interval CRBA passes) a form may take: 5⁷ = 78 125, seven angles
/// of degree 2 (an 8-joint arm with a base joint). Larger models fall back to the
/// interval CRBA enclosures.
pub(crate) const MAX_SAMPLES: usize = 78_125;

/// A real trigonometric polynomial in the angles q_{axes[0]}, q_{axes[1]}, …, of
/// degree ≤ (widths[p] − 1)/2 in axis p, with interval coefficients that contain the
/// exact ones.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TrigPoly {
    /// Joint indices, ascending.
    axes: Vec<usize>,
    /// 2d + 1 per axis (d ≤ 2).
    widths: Vec<usize>,
    /// Row-major over the axes (the first axis most significant); along each axis the
    /// harmonic index h: 0 ↦ 1, 2k − 1 ↦ cos kθ, 2k ↦ sin kθ (k = 1..=d).
    coef: Vec<Interval>,
    /// The f64 midpoints m_α of `coef`, and ρ ≥ Σ_α |c_α − m_α| for every c_α in
    /// `coef` (rounded up): the box enclosures contract the midpoints and add ρ
    /// times a bound of |Π φ| at the end ([`TrigPoly::enclose_all`]).
    mid: Vec<f64>,
    rad: f64,
    /// Σ_α |m_α| and Σ_α |c_α − m_α| (unrounded, in coefficient order): the terms
    /// of [`TrigPoly::point_all`]'s bound on its f64 value, fixed with the
    /// coefficients so that a point costs only the contractions.
    abs_sum: f64,
    rad_sum: f64,
}

/// The basis (1, cos θ, sin θ, cos 2θ, …) of degree `degree` or its `order`-th
/// derivative (order ≤ 2), enclosed over the interval `t`.
pub(crate) fn basis(t: Interval, degree: usize, order: usize) -> Vec<Interval> {
    let mut out = Vec::with_capacity(2 * degree + 1);
    out.push(Interval::point(if order == 0 { 1.0 } else { 0.0 }));
    for k in 1..=degree {
        let kf = k as f64;
        let (s, c) = (Interval::point(kf) * t).sin_cos();
        match order {
            0 => {
                out.push(c);
                out.push(s);
            }
            1 => {
                out.push(-(Interval::point(kf) * s));
                out.push(Interval::point(kf) * c);
            }
            _ => {
                let k2 = Interval::point(kf * kf);
                out.push(-(k2 * c));
                out.push(-(k2 * s));
            }
        }
    }
    out
}

/// The f64 basis (1, cos c, sin c, cos 2c, sin 2c) at c, or its derivative.
pub(crate) fn basis_f64(c: f64, order: usize) -> Vec<f64> {
    let (s1, c1) = c.sin_cos();
    let (s2, c2) = (2.0 * c).sin_cos();
    if order == 0 {
        vec![1.0, c1, s1, c2, s2]
    } else {
        vec![0.0, -s1, c1, -2.0 * s2, 2.0 * c2]
    }
}

/// Contracts the last axis (of width `w`) of a row-major tensor with `phi`:
/// [`dot_enclosure`] per row, with the product's ends picked by sign instead of as
/// the min and max of four corners (see [`dot_enclosure_by_sign`]).
fn contract(cur: &[Interval], w: usize, phi: &[Interval]) -> Vec<Interval> {
    let signs: Vec<Sign> = phi.iter().map(Sign::of).collect();
    cur.chunks(w)
        .map(|c| dot_enclosure_by_sign(c, phi, &signs))
        .collect()
}

/// The sign of a basis enclosure, fixed for a whole contraction.
#[derive(Clone, Copy)]
enum Sign {
    NonNegative,
    NonPositive,
    Mixed,
}

impl Sign {
    fn of(p: &Interval) -> Self {
        if p.lo >= 0.0 {
            Self::NonNegative
        } else if p.hi <= 0.0 {
            Self::NonPositive
        } else {
            Self::Mixed
        }
    }
}

/// [`dot_enclosure`], bit for bit, at half the cost: when φ's sign is known, each
/// end of x·φ is one corner, chosen by the sign of one end of x (φ ≥ 0: the low end
/// is x.lo·φ.lo if x.lo ≥ 0, else x.lo·φ.hi; the high end x.hi·φ.hi if x.hi ≥ 0,
/// else x.hi·φ.lo; φ ≤ 0 mirrored). Rounding to nearest is monotone, so the
/// computed corner that is exactly the least (greatest) is also the least
/// (greatest) computed corner: the same f64 as the min (max) of the four, up to
/// the sign of a zero, which cannot change a sum that starts at +0 and the
/// magnitudes. A row whose sums are not finite (an infinite or NaN input) is
/// redone by [`dot_enclosure`], whose min/max treat NaN corners as documented there.
#[inline]
fn dot_enclosure_by_sign(a: &[Interval], phi: &[Interval], signs: &[Sign]) -> Interval {
    let (mut lo, mut hi, mut mag) = (0.0_f64, 0.0_f64, 0.0_f64);
    for ((x, p), s) in a.iter().zip(phi).zip(signs) {
        let (l, h) = match s {
            Sign::NonNegative => (
                x.lo * if x.lo >= 0.0 { p.lo } else { p.hi },
                x.hi * if x.hi >= 0.0 { p.hi } else { p.lo },
            ),
            Sign::NonPositive => (
                x.hi * if x.hi >= 0.0 { p.lo } else { p.hi },
                x.lo * if x.lo >= 0.0 { p.hi } else { p.lo },
            ),
            Sign::Mixed => {
                let (c1, c2, c3, c4) = (x.lo * p.lo, x.lo * p.hi, x.hi * p.lo, x.hi * p.hi);
                (c1.min(c2).min(c3.min(c4)), c1.max(c2).max(c3.max(c4)))
            }
        };
        lo += l;
        hi += h;
        mag += l.abs().max(h.abs());
    }
    if !(lo.is_finite() && hi.is_finite() && mag.is_finite()) {
        return dot_enclosure(a, phi);
    }
    finish_dot(lo, hi, mag, a.len().min(phi.len()))
}

/// Contracts the last axis of a row-major f64 tensor (the coefficient midpoints)
/// with two interval bases at once, the value basis and its derivative, in one pass
/// over the largest tensor: [`dot_enclosure`] with point left factors, whose
/// products are the two ends m·φ.lo, m·φ.hi (ordered by the sign of m).
fn contract_mid_pair(
    cur: &[f64],
    w: usize,
    phi: &[Interval],
    dphi: &[Interval],
) -> (Vec<Interval>, Vec<Interval>) {
    let rows = cur.len() / w.max(1);
    let (mut value, mut deriv) = (Vec::with_capacity(rows), Vec::with_capacity(rows));
    let n = w.min(phi.len());
    let nd = w.min(dphi.len());
    for c in cur.chunks(w) {
        let (mut lo, mut hi, mut mag) = (0.0_f64, 0.0_f64, 0.0_f64);
        let (mut dlo, mut dhi, mut dmag) = (0.0_f64, 0.0_f64, 0.0_f64);
        for (h, &m) in c.iter().enumerate() {
            if let Some(p) = phi.get(h) {
                let (a, b) = (m * p.lo, m * p.hi);
                let (l, u) = if m >= 0.0 { (a, b) } else { (b, a) };
                lo += l;
                hi += u;
                mag += l.abs().max(u.abs());
            }
            if let Some(p) = dphi.get(h) {
                let (a, b) = (m * p.lo, m * p.hi);
                let (l, u) = if m >= 0.0 { (a, b) } else { (b, a) };
                dlo += l;
                dhi += u;
                dmag += l.abs().max(u.abs());
            }
        }
        value.push(finish_dot(lo, hi, mag, c.len().min(n)));
        deriv.push(finish_dot(dlo, dhi, dmag, c.len().min(nd)));
    }
    (value, deriv)
}

/// The rounding bound of [`dot_enclosure`] applied to computed sums of `w` terms.
#[inline]
fn finish_dot(lo: f64, hi: f64, mag: f64, w: usize) -> Interval {
    let w = w as f64;
    let err = 4.0 * (w + 2.0) * f64::EPSILON * mag + (w + 1.0) * 1e-300;
    if !(lo.is_finite() && hi.is_finite() && err.is_finite()) {
        return Interval::new(f64::NEG_INFINITY, f64::INFINITY);
    }
    Interval::new((lo - err).next_down(), (hi + err).next_up())
}

/// An enclosure of Σₕ aₕφₕ over intervals, with one rounding bound for the whole sum
/// instead of outward rounding at every operation (the contractions are most of the
/// cost of a box). Each product's ends are the min and max of its four corner
/// products, computed in f64 (round to nearest): a corner has relative error ≤ u
/// (u = ε/2) plus an absolute 2⁻¹⁰⁷⁵ below the normal range, and rounding is
/// monotone, so the computed ends are within u·|end| + 2⁻¹⁰⁷⁵ of the exact ends of
/// the corner products. Recursive summation of the w terms adds at most
/// γ_w = wu/(1 − wu) times the sum of their magnitudes. So with S the computed
/// Σ max(|loₕ|, |hiₕ|), widening both ends by 4(w + 2)ε·S + (w + 1)·1e-300 (more than
/// (w + 1)u·S(1 + 2γ_w) + (w + 1)2⁻¹⁰⁷⁵, for w ≤ 10⁶) and rounding outward once
/// encloses the exact sum of the exact interval products. A NaN corner is dropped by
/// f64::min/max only when another corner is a number; then the factor with an
/// infinite end meets a zero end of the other, whose true product (of finite
/// values) is 0, and the number is that; a NaN or infinite result gives (−∞, ∞).
#[inline]
fn dot_enclosure(a: &[Interval], phi: &[Interval]) -> Interval {
    let (mut lo, mut hi, mut mag) = (0.0_f64, 0.0_f64, 0.0_f64);
    for (x, p) in a.iter().zip(phi) {
        let (c1, c2, c3, c4) = (x.lo * p.lo, x.lo * p.hi, x.hi * p.lo, x.hi * p.hi);
        let l = c1.min(c2).min(c3.min(c4));
        let h = c1.max(c2).max(c3.max(c4));
        lo += l;
        hi += h;
        mag += l.abs().max(h.abs());
    }
    finish_dot(lo, hi, mag, a.len().min(phi.len()))
}

/// Contracts the last axis (of width `w`) of a row-major f64 tensor with `phi`
/// (each row's sum in order, from −0.0 as `Iterator::sum` does).
fn contract_f(cur: &[f64], w: usize, phi: &[f64]) -> Vec<f64> {
    cur.chunks(w)
        .map(|ch| ch.iter().zip(phi).map(|(x, p)| x * p).sum())
        .collect()
}

/// [`contract_f`] with two bases in one pass over `cur`: the same sums, in the
/// same order, as two calls.
fn contract_f_pair(cur: &[f64], w: usize, phi: &[f64], dphi: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let rows = cur.len() / w.max(1);
    let (mut value, mut deriv) = (Vec::with_capacity(rows), Vec::with_capacity(rows));
    for ch in cur.chunks(w) {
        let (mut v, mut d) = (-0.0_f64, -0.0_f64);
        for (h, &x) in ch.iter().enumerate() {
            if let Some(p) = phi.get(h) {
                v += x * p;
            }
            if let Some(p) = dphi.get(h) {
                d += x * p;
            }
        }
        value.push(v);
        deriv.push(d);
    }
    (value, deriv)
}

/// The enclosure of f(c) around its f64 contraction `value`, with the error bound
/// of [`TrigPoly::point_all`] (`spread` = Σ|c_j| over the axes).
fn point_value_bound(value: f64, spread: f64, abs_sum: f64, rad_sum: f64) -> Interval {
    let err = (1e-12 * (1.0 + spread) * abs_sum + 1.01 * rad_sum) * (1.0 + 1e-9) + 1e-300;
    if value.is_finite() && err.is_finite() {
        Interval::new((value - err).next_down(), (value + err).next_up())
    } else {
        Interval::new(f64::NEG_INFINITY, f64::INFINITY)
    }
}

impl TrigPoly {
    /// The polynomial of these coefficients, with their midpoints and total radius.
    fn new(axes: Vec<usize>, widths: Vec<usize>, coef: Vec<Interval>) -> Self {
        let mid: Vec<f64> = coef.iter().map(Interval::mid).collect();
        // A sum of non-negative terms: relative rounding ≤ len·u, covered by the factor.
        let rad: f64 = coef
            .iter()
            .zip(&mid)
            .map(|(c, &m)| c.radius_about(m))
            .sum::<f64>()
            * (1.0 + 1e-9);
        let rad = if rad.is_finite() {
            rad.next_up()
        } else {
            f64::INFINITY
        };
        let (mut abs_sum, mut rad_sum) = (0.0, 0.0);
        for (iv, &m) in coef.iter().zip(&mid) {
            abs_sum += m.abs();
            rad_sum += iv.radius_about(m);
        }
        Self {
            axes,
            widths,
            coef,
            mid,
            rad,
            abs_sum,
            rad_sum,
        }
    }

    /// The zero polynomial (no axes).
    pub(crate) fn zero() -> Self {
        Self::new(Vec::new(), Vec::new(), vec![Interval::point(0.0)])
    }

    /// Enclosures of f and of ∂f/∂q_j for each axis j (in the order of the axes),
    /// where `bases[j]` holds the enclosures of the basis functions of q_j (at least
    /// as many as its width) and `dbases[j]` those of their first derivatives (the
    /// coefficients' spread is added with |φ′| ≤ 2, which holds for degree ≤ 2). The value
    /// contractions are shared: the suffix contractions of the last axes serve every
    /// derivative along an earlier axis.
    pub(crate) fn enclose_all(
        &self,
        bases: &[Vec<Interval>],
        dbases: &[Vec<Interval>],
    ) -> (Interval, Vec<(usize, Interval)>) {
        let a = self.axes.len();
        if a == 0 {
            let c = self.coef.first().copied().unwrap_or(Interval::point(0.0));
            return (c, Vec::new());
        }
        // The midpoints are contracted, and the coefficients' spread ρ added at the
        // end: |Σ_α (c_α − m_α) Πφ(q)| ≤ ρ·max|Πφ| ≤ ρ for the values (|1|, |cos|,
        // |sin| ≤ 1) and ≤ 2ρ with one derivative factor (|k| ≤ 2).
        let spread =
            |v: Interval, factor: f64| v + Interval::new(-factor * self.rad, factor * self.rad);
        let last = a - 1;
        // suffix[p]: axes p.. contracted with the value bases (midpoints).
        let mut suffix: Vec<Vec<Interval>> = vec![Vec::new(); a];
        let (value_last, mut deriv_last) = contract_mid_pair(
            &self.mid,
            self.widths[last],
            &bases[self.axes[last]],
            &dbases[self.axes[last]],
        );
        suffix[last] = value_last;
        for p in (0..last).rev() {
            suffix[p] = contract(&suffix[p + 1], self.widths[p], &bases[self.axes[p]]);
        }
        let first = |v: &[Interval]| v.first().copied().unwrap_or(Interval::point(0.0));
        let value = spread(first(&suffix[0]), 1.0);
        let derivs = (0..a)
            .map(|p| {
                let mut cur = if p == last {
                    std::mem::take(&mut deriv_last)
                } else {
                    contract(&suffix[p + 1], self.widths[p], &dbases[self.axes[p]])
                };
                for q in (0..p).rev() {
                    cur = contract(&cur, self.widths[q], &bases[self.axes[q]]);
                }
                (self.axes[p], spread(first(&cur), 2.0))
            })
            .collect();
        (value, derivs)
    }

    /// f at a point c in f64, enclosed, and the f64 derivatives along each axis (any
    /// f64 numbers serve as the linear terms of the Taylor form, so only the value
    /// needs a bound). `bases[j]`, `dbases[j]` are the f64 basis (1, cos kc_j,
    /// sin kc_j, …) and its derivative. The value is the nested contraction of the
    /// mid-points m_α of the coefficients; with ρ_α their radii, |f(c) − f̃| ≤
    /// Σ ρ_α (1 + δ)^a + (L u + a δ(1 + δ)^a) Σ |m_α|, where a ≤ 10 axes, L ≤ 6a
    /// roundings on each term's path (one product and ≤ 5 sums per axis), u = ε/2,
    /// and δ ≤ 1 ulp the error of a computed cos kc_j, sin kc_j (2c_j is exact; the
    /// libm accuracy that [`Interval`] also assumes). 1e-12·(1 + Σ|c_j|)·Σ|m_α| +
    /// 1.01·Σρ_α is more than that at every point (1e-12 ≥ 100·L·u; the Σ|c_j| term
    /// is margin of about 900 ulp per basis value against a worse libm), and covers
    /// the f64 rounding of the two sums (relative ≤ 78 125·u < 1e-9). An absolute
    /// 1e-300 covers underflow in the products (the bound is otherwise relative).
    /// Reviewed (issue #11): sound, with ~100× headroom in the constants.
    pub(crate) fn point_all(
        &self,
        bases: &[Vec<f64>],
        dbases: &[Vec<f64>],
        c: &[f64],
    ) -> (Interval, Vec<(usize, f64)>) {
        let a = self.axes.len();
        let (abs_sum, rad_sum) = (self.abs_sum, self.rad_sum);
        let first = |v: &[f64]| v.first().copied().unwrap_or(0.0);
        if a == 0 {
            return (
                point_value_bound(first(&self.mid), 0.0, abs_sum, rad_sum),
                Vec::new(),
            );
        }
        let last = a - 1;
        // suffix[p]: axes p.. contracted with the value bases. The largest tensor
        // (the midpoints) is read once, for the value and the last axis's derivative.
        let mut suffix: Vec<Vec<f64>> = vec![Vec::new(); a];
        let (value_last, mut deriv_last) = contract_f_pair(
            &self.mid,
            self.widths[last],
            &bases[self.axes[last]],
            &dbases[self.axes[last]],
        );
        suffix[last] = value_last;
        for p in (0..last).rev() {
            suffix[p] = contract_f(&suffix[p + 1], self.widths[p], &bases[self.axes[p]]);
        }
        let value = first(&suffix[0]);
        let derivs = (0..a)
            .map(|p| {
                let mut cur = if p == last {
                    std::mem::take(&mut deriv_last)
                } else {
                    contract_f(&suffix[p + 1], self.widths[p], &dbases[self.axes[p]])
                };
                for q in (0..p).rev() {
                    cur = contract_f(&cur, self.widths[q], &bases[self.axes[q]]);
                }
                (self.axes[p], first(&cur))
            })
            .collect();
        let spread: f64 = self.axes.iter().map(|&j| c[j].abs()).sum();
        (point_value_bound(value, spread, abs_sum, rad_sum), derivs)
    }

    /// An enclosure of f (see [`TrigPoly::enclose_all`]).
    #[cfg(test)]
    pub(crate) fn enclose(&self, bases: &[Vec<Interval>]) -> Interval {
        let mut cur = self.coef.clone();
        for p in (0..self.axes.len()).rev() {
            cur = contract(&cur, self.widths[p], &bases[self.axes[p]]);
        }
        cur.first().copied().unwrap_or(Interval::point(0.0))
    }

    /// ∂f/∂q_joint, exactly (on the coefficients).
    pub(crate) fn derivative(&self, joint: usize) -> Self {
        let Some(pos) = self.axes.iter().position(|&a| a == joint) else {
            return Self::zero();
        };
        let w = self.widths[pos];
        let stride: usize = self.widths[pos + 1..].iter().product();
        let mut coef = vec![Interval::point(0.0); self.coef.len()];
        for (idx, out) in coef.iter_mut().enumerate() {
            let h = (idx / stride) % w;
            if h == 0 {
                continue;
            }
            let k = h.div_ceil(2) as f64;
            // d/dθ (a cos kθ + b sin kθ) = k b cos kθ − k a sin kθ.
            *out = if h % 2 == 1 {
                Interval::point(k) * self.coef[idx + stride]
            } else {
                -(Interval::point(k) * self.coef[idx - stride])
            };
        }
        Self::new(self.axes.clone(), self.widths.clone(), coef)
    }

    /// Σ cₜ·pₜ over the union of the axes (each at its largest width).
    pub(crate) fn combine(terms: &[(f64, &TrigPoly)]) -> Self {
        let mut union: Vec<(usize, usize)> = Vec::new();
        for (_, p) in terms {
            for (&a, &w) in p.axes.iter().zip(&p.widths) {
                match union.iter_mut().find(|(b, _)| *b == a) {
                    Some(slot) => slot.1 = slot.1.max(w),
                    None => union.push((a, w)),
                }
            }
        }
        union.sort_unstable();
        let axes: Vec<usize> = union.iter().map(|u| u.0).collect();
        let widths: Vec<usize> = union.iter().map(|u| u.1).collect();
        let stride_of = |a: usize| -> usize {
            let pos = axes.iter().position(|&b| b == a).unwrap_or(axes.len());
            widths[(pos + 1).min(widths.len())..].iter().product()
        };
        let mut coef = vec![Interval::point(0.0); widths.iter().product()];
        for (c, p) in terms {
            let strides: Vec<usize> = p.axes.iter().map(|&a| stride_of(a)).collect();
            for (idx, v) in p.coef.iter().enumerate() {
                let (mut rest, mut target) = (idx, 0);
                for q in (0..p.axes.len()).rev() {
                    target += (rest % p.widths[q]) * strides[q];
                    rest /= p.widths[q];
                }
                coef[target] += Interval::point(*c) * *v;
            }
        }
        Self::new(axes, widths, coef)
    }

    /// The same polynomial with the harmonics above 1 dropped along the axes in
    /// `linear` (their coefficients are exactly 0 by the module doc's structure).
    fn truncate(&self, linear: &[usize]) -> Self {
        let widths: Vec<usize> = self
            .axes
            .iter()
            .zip(&self.widths)
            .map(|(a, &w)| if linear.contains(a) { w.min(3) } else { w })
            .collect();
        let len: usize = widths.iter().product();
        let coef = (0..len)
            .map(|idx| {
                // Same harmonic indices, old strides.
                let (mut rest, mut old, mut stride) = (idx, 0, 1);
                for p in (0..widths.len()).rev() {
                    old += (rest % widths[p]) * stride;
                    rest /= widths[p];
                    stride *= self.widths[p];
                }
                self.coef[old]
            })
            .collect();
        Self::new(self.axes.clone(), widths, coef)
    }
}

/// The nodes θₘ = 2πm/N enclosed in intervals (2π·m/N in f64 is within 3 ulps).
fn nodes(count: usize) -> Vec<Interval> {
    (0..count)
        .map(|m| {
            let x = std::f64::consts::TAU * m as f64 / count as f64;
            let e = 4.0 * f64::EPSILON * (1.0 + x.abs());
            if m == 0 {
                Interval::point(0.0)
            } else {
                Interval::new(x - e, x + e)
            }
        })
        .collect()
}

/// The 1-D interpolation weights w[h][m] with coefficient_h = Σₘ w[h][m]·vₘ.
fn dft_weights(degree: usize) -> Vec<Vec<Interval>> {
    let count = 2 * degree + 1;
    let theta = nodes(count);
    let inv = Real::recip(Interval::point(count as f64));
    let two_inv = Interval::point(2.0) * inv;
    let mut w = vec![vec![inv; count]];
    for k in 1..=degree {
        let (mut cs, mut ss) = (Vec::new(), Vec::new());
        for t in &theta {
            let (s, c) = (Interval::point(k as f64) * *t).sin_cos();
            cs.push(two_inv * c);
            ss.push(two_inv * s);
        }
        w.push(cs);
        w.push(ss);
    }
    w
}

/// Samples of `f` on the grid of nodes over `axes` (other joints at 0): one vector of
/// outputs per grid point, the first axis most significant.
fn sample_grid<F>(model: &Model, axes: &[usize], degree: usize, f: F) -> Vec<Vec<Interval>>
where
    F: Fn(&Model, &[Interval]) -> Vec<Interval> + Sync,
{
    let n = model.dof();
    let count = 2 * degree + 1;
    let theta = nodes(count);
    let total = count.pow(axes.len() as u32);
    (0..total)
        .into_par_iter()
        .map(|idx| {
            let mut q = vec![Interval::point(0.0); n];
            let mut rest = idx;
            for &a in axes.iter().rev() {
                q[a] = theta[rest % count];
                rest /= count;
            }
            f(model, &q)
        })
        .collect()
}

/// The coefficients of output `out` over `sub` ⊂ `axes` from the grid: the slice with
/// the other axes at node 0 (the output does not depend on them), transformed along
/// each axis of `sub`.
fn coefficients(
    grid: &[Vec<Interval>],
    axes: &[usize],
    sub: &[usize],
    degree: usize,
    out: usize,
    weights: &[Vec<Interval>],
) -> TrigPoly {
    let count = 2 * degree + 1;
    let len = count.pow(sub.len() as u32);
    // Grid index of a sub-index: the position of each sub axis among the axes.
    let strides: Vec<usize> = sub
        .iter()
        .map(|s| {
            let pos = axes.iter().position(|a| a == s).unwrap_or(0);
            count.pow((axes.len() - 1 - pos) as u32)
        })
        .collect();
    let mut vals: Vec<Interval> = (0..len)
        .map(|idx| {
            let mut rest = idx;
            let mut g = 0;
            for st in strides.iter().rev() {
                g += (rest % count) * st;
                rest /= count;
            }
            grid[g][out]
        })
        .collect();
    // Transform along each sub axis (stride of position p).
    for p in 0..sub.len() {
        let stride = count.pow((sub.len() - 1 - p) as u32);
        let mut next = vec![Interval::point(0.0); len];
        for (idx, slot) in next.iter_mut().enumerate() {
            let h = (idx / stride) % count;
            let base = idx - h * stride;
            *slot = (0..count).fold(Interval::point(0.0), |acc, m| {
                acc + weights[h][m] * vals[base + m * stride]
            });
        }
        vals = next;
    }
    TrigPoly::new(sub.to_vec(), vec![count; sub.len()], vals)
}

/// A matrix (or vector) of trigonometric polynomials, with equal entries shared:
/// output e is `polys[index[e]]`.
#[derive(Debug, Clone)]
pub(crate) struct TrigForm {
    pub(crate) polys: Vec<TrigPoly>,
    pub(crate) index: Vec<usize>,
}

/// The trigonometric forms of one model: M(q) (row-major, symmetric entries shared)
/// and ∂g/∂q (row-major, row i = ∂gᵢ).
#[derive(Debug, Clone)]
pub(crate) struct TrigForms {
    pub(crate) mass: TrigForm,
    pub(crate) gravity_jacobian: TrigForm,
    /// The mode-1 unfolding of the Christoffel tensor, n × n² (Γₖᵢⱼ at row k,
    /// column (i, j), shared between (i, j) and (j, i)).
    pub(crate) christoffel: TrigForm,
    /// The mode-1 unfolding of ∂M/∂q, n × n² (∂M_rc/∂qᵢ at row r, column (c, i)).
    pub(crate) mass_derivative: TrigForm,
}

fn is_ancestor(model: &Model, a: usize, mut b: usize) -> bool {
    // Whether a is b or an ancestor of b.
    loop {
        if a == b {
            return true;
        }
        match model.joints[b].parent {
            Some(p) => b = p,
            None => return false,
        }
    }
}

/// The joints M_ij depends on (module doc): for j ⪯ i, the path (j, i] (of degree 1,
/// the second list) and the strict descendants of i; `None` when neither is an
/// ancestor of the other (M_ij = 0).
fn mass_entry_axes(model: &Model, i: usize, j: usize) -> Option<(Vec<usize>, Vec<usize>)> {
    let (lo, hi) = if is_ancestor(model, j, i) {
        (j, i)
    } else if is_ancestor(model, i, j) {
        (i, j)
    } else {
        return None;
    };
    let n = model.dof();
    let on_path = |k: usize| k != lo && is_ancestor(model, lo, k) && is_ancestor(model, k, hi);
    let below = |k: usize| k != hi && is_ancestor(model, hi, k);
    Some((
        (0..n).filter(|&k| on_path(k) || below(k)).collect(),
        (0..n).filter(|&k| on_path(k)).collect(),
    ))
}

/// The forms of a model whose joints are all revolute; `None` otherwise, or when a
/// form would take more than [`MAX_SAMPLES`] samples. `gravity_fixed[j]` marks the
/// joints g does not depend on (a base joint about the vertical).
pub(crate) fn trig_forms(model: &Model, gravity_fixed: &[bool]) -> Option<TrigForms> {
    let n = model.dof();
    if model.joints.iter().any(|j| j.kind != JointKind::Revolute) {
        return None;
    }
    // M: every joint that is not on the base.
    let m_axes: Vec<usize> = (0..n)
        .filter(|&k| model.joints[k].parent.is_some())
        .collect();
    let g_axes: Vec<usize> = (0..n).filter(|&k| !gravity_fixed[k]).collect();
    if 5usize.checked_pow(m_axes.len() as u32)? > MAX_SAMPLES
        || 3usize.checked_pow(g_axes.len() as u32)? > MAX_SAMPLES
    {
        return None;
    }
    let w2 = dft_weights(2);
    let grid = sample_grid(model, &m_axes, 2, mass_matrix_generic::<Interval>);
    let mut polys = Vec::new();
    let mut index = vec![0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let p = match mass_entry_axes(model, i, j) {
                Some((sub, linear)) => {
                    coefficients(&grid, &m_axes, &sub, 2, i * n + j, &w2).truncate(&linear)
                }
                None => TrigPoly::zero(),
            };
            index[i * n + j] = polys.len();
            index[j * n + i] = polys.len();
            polys.push(p);
        }
    }
    let mass = TrigForm { polys, index };
    let w1 = dft_weights(1);
    let ggrid = sample_grid(model, &g_axes, 1, gravity_generic::<Interval>);
    let g: Vec<TrigPoly> = (0..n)
        .map(|i| coefficients(&ggrid, &g_axes, &g_axes, 1, i, &w1))
        .collect();
    let mut jpolys = Vec::with_capacity(n * n);
    for gi in &g {
        for k in 0..n {
            jpolys.push(gi.derivative(k));
        }
    }
    let gravity_jacobian = TrigForm {
        index: (0..n * n).collect(),
        polys: jpolys,
    };
    // Dᵢ[r][c] = ∂M_rc/∂qᵢ, per distinct entry of M and joint i.
    let d_index = |r: usize, c: usize, i: usize| mass.index[r * n + c] * n + i;
    let d: Vec<TrigPoly> = mass
        .polys
        .iter()
        .flat_map(|p| (0..n).map(move |i| p.derivative(i)))
        .collect();
    let mass_derivative = TrigForm {
        index: (0..n * n * n)
            .map(|e| d_index(e / (n * n), (e / n) % n, e % n))
            .collect(),
        polys: d.clone(),
    };
    let mut cpolys = Vec::new();
    let mut cindex = vec![0; n * n * n];
    for k in 0..n {
        for i in 0..n {
            for j in 0..=i {
                let g = TrigPoly::combine(&[
                    (0.5, &d[d_index(k, j, i)]),
                    (0.5, &d[d_index(k, i, j)]),
                    (-0.5, &d[d_index(i, j, k)]),
                ]);
                cindex[k * n * n + i * n + j] = cpolys.len();
                cindex[k * n * n + j * n + i] = cpolys.len();
                cpolys.push(g);
            }
        }
    }
    let christoffel = TrigForm {
        polys: cpolys,
        index: cindex,
    };
    Some(TrigForms {
        mass,
        gravity_jacobian,
        christoffel,
        mass_derivative,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sign-picked products give the four-corner enclosure bit for bit, on
    /// intervals of every sign pattern, with zero ends and point intervals.
    #[test]
    fn dot_enclosure_by_sign_is_dot_enclosure_bit_for_bit() {
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let pick = |next: &mut dyn FnMut() -> f64| -> Interval {
            let end = |t: f64| match (t * 6.0) as u32 {
                0 => 0.0,
                1 => -0.0,
                _ => 3.0 * t - 1.7,
            };
            let (a, b) = (end(next()), end(next()));
            if next() < 0.15 {
                Interval::point(a)
            } else {
                Interval::new(a.min(b), a.max(b))
            }
        };
        for trial in 0..20_000 {
            let w = 1 + trial % 5;
            let a: Vec<Interval> = (0..w).map(|_| pick(&mut next)).collect();
            let phi: Vec<Interval> = (0..w).map(|_| pick(&mut next)).collect();
            let signs: Vec<Sign> = phi.iter().map(Sign::of).collect();
            let fast = dot_enclosure_by_sign(&a, &phi, &signs);
            let four = dot_enclosure(&a, &phi);
            assert!(
                fast.lo.to_bits() == four.lo.to_bits() && fast.hi.to_bits() == four.hi.to_bits(),
                "{a:?} · {phi:?}: {fast:?} against {four:?}"
            );
        }
    }

    #[test]
    fn dot_enclosures_contain_every_point_sum_and_stay_tight() {
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for trial in 0..2000 {
            let w = 1 + trial % 9;
            let scale = 10f64.powi((trial % 7) as i32 - 3);
            let iv = |c: f64, r: f64| Interval::new(c - r, c + r);
            let a: Vec<Interval> = (0..w)
                .map(|_| iv(scale * (2.0 * next() - 1.0), scale * next() * 0.3))
                .collect();
            let phi: Vec<Interval> = (0..w)
                .map(|_| iv(2.0 * next() - 1.0, next() * 0.5))
                .collect();
            let mid: Vec<f64> = a.iter().map(Interval::mid).collect();
            let e = dot_enclosure(&a, &phi);
            let m = contract_mid_pair(&mid, w, &phi, &phi).0[0];
            for _ in 0..20 {
                let pick = |v: &Interval, t: f64| v.lo + t * (v.hi - v.lo);
                let (x, p): (Vec<f64>, Vec<f64>) = a
                    .iter()
                    .zip(&phi)
                    .map(|(x, p)| (pick(x, next()), pick(p, next())))
                    .unzip();
                let sum: f64 = x.iter().zip(&p).map(|(x, p)| x * p).sum();
                assert!(e.lo <= sum && sum <= e.hi, "{sum} outside {e:?}");
                let at_mid: f64 = mid.iter().zip(&p).map(|(x, p)| x * p).sum();
                assert!(m.lo <= at_mid && at_mid <= m.hi, "{at_mid} outside {m:?}");
            }
        }
        // Point factors: the enclosure is the f64 sum to within ~1e-14 relative.
        let a = [
            Interval::point(0.1),
            Interval::point(-0.3),
            Interval::point(0.7),
        ];
        let phi = [
            Interval::point(0.2),
            Interval::point(0.9),
            Interval::point(-0.4),
        ];
        let e = dot_enclosure(&a, &phi);
        assert!(e.hi - e.lo < 1e-14, "{e:?}");
        // Non-finite input encloses everything rather than a wrong number.
        let bad = [Interval::new(f64::NAN, f64::NAN)];
        let r = dot_enclosure(&bad, &[Interval::new(-1.0, 1.0)]);
        assert!(r.lo == f64::NEG_INFINITY && r.hi == f64::INFINITY);
        let inf = [Interval::new(f64::NEG_INFINITY, 1.0)];
        let r = dot_enclosure(&inf, &[Interval::new(0.5, 1.0)]);
        assert!(r.lo == f64::NEG_INFINITY);
    }

    #[test]
    fn derivative_of_a_one_axis_polynomial() {
        // f = 1 + 2 cos θ + 3 sin θ − cos 2θ + 0.5 sin 2θ.
        let c = [1.0, 2.0, 3.0, -1.0, 0.5];
        let p = TrigPoly::new(
            vec![0],
            vec![5],
            c.iter().map(|&v| Interval::point(v)).collect(),
        );
        let t = 0.7_f64;
        let f =
            |t: f64| 1.0 + 2.0 * t.cos() + 3.0 * t.sin() - (2.0 * t).cos() + 0.5 * (2.0 * t).sin();
        let df = |t: f64| -2.0 * t.sin() + 3.0 * t.cos() + 2.0 * (2.0 * t).sin() + (2.0 * t).cos();
        let b0 = vec![basis(Interval::point(t), 2, 0)];
        let b1 = vec![basis(Interval::point(t), 2, 1)];
        let (v, d) = p.enclose_all(&b0, &b1);
        let d = d[0].1;
        let dd = p.derivative(0).enclose(&b0);
        assert!(v.lo <= f(t) + 1e-14 && f(t) - 1e-14 <= v.hi);
        assert!(d.lo <= df(t) + 1e-14 && df(t) - 1e-14 <= d.hi);
        assert!(dd.lo <= df(t) + 1e-14 && df(t) - 1e-14 <= dd.hi);
        // Over a box, the enclosure contains sampled values.
        let bx = Interval::new(-0.4, 1.9);
        let e = p.enclose(&[basis(bx, 2, 0)]);
        for k in 0..=100 {
            let t = -0.4 + 2.3 * f64::from(k) / 100.0;
            assert!(e.lo <= f(t) && f(t) <= e.hi);
        }
    }
}

#[cfg(test)]
mod model_tests {
    use super::*;
    use crate::model::scalar::Dual;
    use crate::model::urdf::model_from_urdf;
    use nalgebra::Vector3;

    fn arms() -> Vec<Model> {
        let earth = Vector3::new(0.0, 0.0, -9.81);
        [
            (include_str!("../../tests/fixtures/arm6.urdf"), None),
            (include_str!("../../tests/fixtures/ur5.urdf"), Some("tool0")),
            (
                include_str!("../../tests/fixtures/panda.urdf"),
                Some("panda_link8"),
            ),
        ]
        .into_iter()
        .map(|(text, tip)| model_from_urdf(text, tip, earth).expect("fixture"))
        .collect()
    }

    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    fn gravity_jacobian_interval(model: &Model, q: &[Interval]) -> Vec<Interval> {
        let n = model.dof();
        let mut out = vec![Interval::point(0.0); n * n];
        for k in 0..n {
            let qk: Vec<Dual<Interval>> = q
                .iter()
                .enumerate()
                .map(|(i, &v)| Dual::new(v, Interval::point(if i == k { 1.0 } else { 0.0 })))
                .collect();
            for (i, t) in gravity_generic(model, &qk).into_iter().enumerate() {
                out[i * n + k] = t.du;
            }
        }
        out
    }

    fn eval(form: &TrigForm, b: &[Interval]) -> Vec<Interval> {
        let b0: Vec<Vec<Interval>> = b.iter().map(|&t| basis(t, 2, 0)).collect();
        form.index
            .iter()
            .map(|&i| form.polys[i].enclose(&b0))
            .collect()
    }

    /// The degree claims of the module doc, and the rigour of the coefficients: at
    /// random q, the form's enclosure of M(q) (of ∂g/∂q) meets the interval CRBA's
    /// (the interval gravity's), and both are within rounding of each other. A
    /// missing harmonic (a degree above 2, resp. 1) would show as an O(1) residual.
    #[test]
    fn forms_reproduce_the_mass_matrix_and_gravity_jacobian_at_random_points() {
        let mut rng = Lcg(11);
        for m in arms() {
            let n = m.dof();
            // g over every joint (no joint is taken as one g ignores).
            let fixed = vec![false; n];
            let forms = trig_forms(&m, &fixed).expect("all revolute");
            let mut worst = [0.0_f64; 2];
            for _ in 0..40 {
                let q: Vec<f64> = (0..n).map(|_| -4.0 + 8.0 * rng.next()).collect();
                let qi: Vec<Interval> = q.iter().map(|&v| Interval::point(v)).collect();
                for (w, (form, reference)) in [
                    (&forms.mass, mass_matrix_generic(&m, &qi)),
                    (&forms.gravity_jacobian, gravity_jacobian_interval(&m, &qi)),
                ]
                .into_iter()
                .enumerate()
                {
                    let got = eval(form, &qi);
                    // The f64 evaluation with its a-priori error bound, too.
                    let b0: Vec<Vec<f64>> = q.iter().map(|&v| basis_f64(v, 0)).collect();
                    let b1: Vec<Vec<f64>> = q.iter().map(|&v| basis_f64(v, 1)).collect();
                    for (e, r) in reference.iter().enumerate() {
                        let (v, _) = form.polys[form.index[e]].point_all(&b0, &b1, &q);
                        assert!(
                            v.lo <= r.hi
                                && r.lo <= v.hi
                                && v.hi - v.lo < 1e-8 * (1.0 + v.mid().abs()),
                            "{}: f64 form {v:?} misses {r:?}",
                            m.name
                        );
                    }
                    for (g, r) in got.iter().zip(&reference) {
                        assert!(
                            g.lo <= r.hi && r.lo <= g.hi,
                            "{}: form {g:?} misses the interval dynamics {r:?} at {q:?}",
                            m.name
                        );
                        assert!(
                            g.hi - g.lo < 1e-8 * (1.0 + g.mid().abs()),
                            "{}: form too wide {g:?}",
                            m.name
                        );
                        worst[w] = worst[w].max((g.mid() - r.mid()).abs());
                    }
                }
            }
            eprintln!(
                "{}: largest |form − dynamics| at random points: M {:.1e}, dg/dq {:.1e}",
                m.name, worst[0], worst[1]
            );
            assert!(worst[0] < 1e-9 && worst[1] < 1e-8, "{}: {worst:?}", m.name);
        }
    }

    /// Box enclosures contain the sampled values of every entry.
    #[test]
    fn box_enclosures_contain_sampled_values() {
        let mut rng = Lcg(5);
        for m in arms() {
            let n = m.dof();
            let forms = trig_forms(&m, &vec![false; n]).expect("all revolute");
            for half in [std::f64::consts::PI, 0.5, 0.15] {
                for _ in 0..4 {
                    let b: Vec<Interval> = (0..n)
                        .map(|_| {
                            let c = -3.0 + 6.0 * rng.next();
                            Interval::new(c - half, c + half)
                        })
                        .collect();
                    let mb = eval(&forms.mass, &b);
                    let gb = eval(&forms.gravity_jacobian, &b);
                    for _ in 0..30 {
                        let q: Vec<f64> = b
                            .iter()
                            .map(|t| t.lo + rng.next() * (t.hi - t.lo))
                            .collect();
                        let mq = crate::model::dynamics::mass_matrix(&m, &q);
                        let qi: Vec<Interval> = q.iter().map(|&v| Interval::point(v)).collect();
                        let gq = gravity_jacobian_interval(&m, &qi);
                        for (e, enc) in mb.iter().enumerate() {
                            let v = mq[(e / n, e % n)];
                            assert!(
                                enc.lo - 1e-12 <= v && v <= enc.hi + 1e-12,
                                "{}: M {v} not in {enc:?}",
                                m.name
                            );
                        }
                        for (enc, v) in gb.iter().zip(&gq) {
                            assert!(
                                enc.lo <= v.hi && v.lo <= enc.hi,
                                "{}: dg/dq {v:?} not in {enc:?}",
                                m.name
                            );
                        }
                    }
                }
            }
        }
    }
}
