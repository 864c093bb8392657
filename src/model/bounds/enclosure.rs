//! The enclosure of a quantity over one box (module doc of `model::bounds`, steps
//! 2–4): first-order Taylor forms (mean value, trigonometric, pencil), the bound of
//! a form by vertices, eigenvectors or entries, λ_min by Cholesky and congruence.

#[allow(unused_imports)]
use super::*;

/// A first-order Taylor form of `f` over a box B with centre c (module doc, step 2):
/// for every p ∈ B and output e, fₑ(p) = f0ₑ + Σₖ δₖ·Aₖₑ + Eₑ with δₖ = pₖ − cₖ ∈
/// [−rₖ, rₖ] and |Eₑ| ≤ remₑ.
pub(super) struct Taylor {
    /// f(B) ∩ [f(c) + Σₖ ∂f/∂pₖ(B)·[−rₖ, rₖ]]: the first-order enclosure, entrywise.
    pub(super) mean_value: Vec<Interval>,
    /// The midpoints of the enclosure of f(c).
    pub(super) f0: Vec<f64>,
    /// (rₖ, Aₖ) per coordinate of positive width, Aₖ = ∂f/∂pₖ(c) in f64 (any f64
    /// matrix would do: the remainder is measured against it).
    pub(super) lin: Vec<(f64, Vec<f64>)>,
    /// remₑ ≥ |f(c)ₑ − f0ₑ| + Σₖ rₖ·sup_B |∂fₑ/∂pₖ − Aₖₑ|.
    pub(super) rem: Vec<f64>,
    /// Per coordinate, its part of the remainder (Σₑ rₖ·sup_B |∂fₑ/∂pₖ − Aₖₑ|): the
    /// coordinate to split when the second-order bound is the tighter one.
    pub(super) share: Vec<f64>,
    /// Per coordinate, its part of the first-order width (Σₑ rₖ·sup_B |∂fₑ/∂pₖ|):
    /// the coordinate to split when the entrywise bound is the tighter one.
    pub(super) width_share: Vec<f64>,
    /// Per coordinate k and output e, rₖ·sup_B |∂fₑ/∂pₖ − Aₖₑ| and rₖ·sup_B |∂fₑ/∂pₖ|
    /// (empty for a coordinate of zero width): the shares of a rescaled form.
    pub(super) terms: Vec<(Vec<f64>, Vec<f64>)>,
}

impl Taylor {
    /// The form from its parts: the remainder widened for the f64 rounding of the
    /// vertex sums f0 + Σ ±rₖAₖ (a NaN or ∞ gives an infinite remainder), and the
    /// mean-value enclosure intersected with the natural one.
    #[allow(clippy::too_many_arguments)]
    fn assemble(
        f0: Vec<f64>,
        lin: Vec<(f64, Vec<f64>)>,
        mut rem: Vec<f64>,
        natural: Vec<Interval>,
        mv: Vec<Interval>,
        share: Vec<f64>,
        width_share: Vec<f64>,
        terms: Vec<(Vec<f64>, Vec<f64>)>,
    ) -> Self {
        for (e, v) in rem.iter_mut().enumerate() {
            let scale = f0[e].abs() + lin.iter().map(|(r, a)| r * a[e].abs()).sum::<f64>();
            *v = *v * (1.0 + 1e-12) + 1e-12 * scale;
            if !v.is_finite() {
                *v = f64::INFINITY;
            }
        }
        let mean_value = natural
            .into_iter()
            .zip(mv)
            .map(|(a, b)| a.intersect(b))
            .collect();
        Self {
            mean_value,
            f0,
            lin,
            rem,
            share,
            width_share,
            terms,
        }
    }
}

pub(super) fn taylor<F: BoxFunction>(f: &F, model: &Model, b: &[Interval]) -> Taylor {
    let c: Vec<f64> = b.iter().map(Interval::mid).collect();
    let cpt: Vec<Interval> = c.iter().map(|&v| Interval::point(v)).collect();
    let fc = f.eval::<Interval>(model, &cpt);
    let len = fc.len();
    let f0: Vec<f64> = fc.iter().map(Interval::mid).collect();
    let mut rem: Vec<f64> = fc
        .iter()
        .zip(&f0)
        .map(|(e, &m)| e.radius_about(m))
        .collect();
    let mut mv = fc.clone();
    let mut natural: Option<Vec<Interval>> = None;
    let mut lin = Vec::new();
    let mut share = vec![0.0; b.len()];
    let mut width_share = vec![0.0; b.len()];
    let mut terms = vec![(Vec::new(), Vec::new()); b.len()];
    for k in 0..b.len() {
        if b[k].hi <= b[k].lo {
            continue;
        }
        // The mid-point may round: rₖ is rounded up so c ± rₖ covers the box.
        let r = (b[k].hi - c[k]).max(c[k] - b[k].lo).next_up();
        let seeded: Vec<Dual<Interval>> = b
            .iter()
            .enumerate()
            .map(|(i, &v)| Dual::new(v, Interval::point(if i == k { 1.0 } else { 0.0 })))
            .collect();
        let d_box = f.eval::<Dual<Interval>>(model, &seeded);
        if natural.is_none() {
            // The real parts of a dual-interval pass are the natural extension f(B).
            natural = Some(d_box.iter().map(|d| d.re).collect());
        }
        let seeded_c: Vec<Dual<f64>> = c
            .iter()
            .enumerate()
            .map(|(i, &v)| Dual::new(v, if i == k { 1.0 } else { 0.0 }))
            .collect();
        let a: Vec<f64> = f
            .eval::<Dual<f64>>(model, &seeded_c)
            .into_iter()
            .map(|d| d.du)
            .collect();
        let offset = Interval::new(-r, r);
        for e in 0..len {
            let term = r * (d_box[e].du - Interval::point(a[e])).mag();
            rem[e] += term;
            share[k] += term;
            width_share[k] += r * d_box[e].du.mag();
            terms[k].0.push(term);
            terms[k].1.push(r * d_box[e].du.mag());
            mv[e] += d_box[e].du * offset;
        }
        lin.push((r, a));
    }
    // rem is a sum of non-negative f64 products (relative rounding ≤ (d + 2)ε); the
    // factor and the absolute term cover it, and the rounding of the vertex sums
    // f0 + Σ ±rₖAₖ in `vertex_bound`. A NaN or ∞ anywhere gives an infinite remainder.
    let natural = natural.unwrap_or_else(|| fc.clone());
    Taylor::assemble(f0, lin, rem, natural, mv, share, width_share, terms)
}

/// A trigonometric form over a box, before it becomes a Taylor form: per output entry
/// enclosures of f(c) and of f(B) (the natural extension), and per joint k of
/// positive width (k, rₖ, ∂f/∂qₖ(c) in f64, an enclosure of ∂f/∂qₖ(B)).
pub(super) struct TrigParts {
    /// The address of the form they were computed from (its identity for the cache).
    pub(super) form: usize,
    /// The joint coordinates of the box they were computed over.
    pub(super) qbox: Vec<Interval>,
    pub(super) fc: Vec<Interval>,
    pub(super) natural: Vec<Interval>,
    pub(super) partials: Vec<Partial>,
}

/// One coordinate of a Taylor form: (its index in the box, rₖ, ∂f/∂pₖ(c) in f64,
/// an enclosure of ∂f/∂pₖ over the box).
pub(super) type Partial = (usize, f64, Vec<f64>, Vec<Interval>);

/// rₖ ≥ |pₖ − cₖ| on the box: the mid-point may round, so it is rounded up.
pub(super) fn half_width(b: Interval, c: f64) -> f64 {
    (b.hi - c).max(c - b.lo).next_up()
}

/// The pieces of the trigonometric form of f over the joints of `b` (step 6 of the
/// module doc): f(c), ∂f/∂qₖ(c) and ∂f/∂qₖ(B) from the coefficients, with exact
/// ranges of every harmonic over the box. Coordinates of `b` past the joints are
/// not read.
pub(super) fn trig_parts(form: &TrigForm, n: usize, b: &[Interval]) -> TrigParts {
    let c: Vec<f64> = b[..n].iter().map(Interval::mid).collect();
    let at = |t: Interval, order: usize| basis(t, 2, order);
    let pt0: Vec<Vec<f64>> = (0..n).map(|j| basis_f64(c[j], 0)).collect();
    let pt1: Vec<Vec<f64>> = (0..n).map(|j| basis_f64(c[j], 1)).collect();
    let bx0: Vec<Vec<Interval>> = (0..n).map(|j| at(b[j], 0)).collect();
    let bx1: Vec<Vec<Interval>> = (0..n).map(|j| at(b[j], 1)).collect();
    // Per distinct polynomial: the value and the derivative along each of its axes,
    // at the centre and over the box (derivatives along other joints are 0).
    let at_c: Vec<(Interval, Vec<(usize, f64)>)> = form
        .polys
        .iter()
        .map(|p| p.point_all(&pt0, &pt1, &c))
        .collect();
    let over_b: Vec<(Interval, Vec<(usize, Interval)>)> = form
        .polys
        .iter()
        .map(|p| p.enclose_all(&bx0, &bx1))
        .collect();
    let spread = |f: &dyn Fn(usize) -> Interval| -> Vec<Interval> {
        form.index.iter().map(|&i| f(i)).collect()
    };
    let fc = spread(&|i| at_c[i].0);
    let natural = spread(&|i| over_b[i].0);
    let partials = (0..n)
        .filter(|&k| b[k].hi > b[k].lo)
        .map(|k| {
            let a: Vec<f64> = form
                .index
                .iter()
                .map(|&i| {
                    at_c[i]
                        .1
                        .iter()
                        .find(|(j, _)| *j == k)
                        .map_or(0.0, |(_, d)| *d)
                })
                .collect();
            let d_box = spread(&|i| {
                over_b[i]
                    .1
                    .iter()
                    .find(|(j, _)| *j == k)
                    .map_or(Interval::point(0.0), |(_, d)| *d)
            });
            (k, half_width(b[k], c[k]), a, d_box)
        })
        .collect();
    TrigParts {
        form: std::ptr::from_ref(form) as usize,
        qbox: b[..n].to_vec(),
        fc,
        natural,
        partials,
    }
}

/// The Taylor form of step 2 from enclosures of f(c) and f(B) and the partials of
/// every coordinate of positive width, over a box of `dims` coordinates.
pub(super) fn taylor_from_partials(
    fc: Vec<Interval>,
    natural: Vec<Interval>,
    partials: Vec<Partial>,
    dims: usize,
) -> Taylor {
    taylor_with_remainders(fc, natural, partials, dims, &[])
}

/// As [`taylor_from_partials`], except that for the coordinates listed in
/// `remainders` their part of the remainder (per output entry) is the one given,
/// not rₖ·sup_B |∂f/∂pₖ − Aₖ| (the partial still gives the linear term and the
/// first-order enclosure).
pub(super) fn taylor_with_remainders(
    fc: Vec<Interval>,
    natural: Vec<Interval>,
    partials: Vec<Partial>,
    dims: usize,
    remainders: &[(usize, Vec<f64>)],
) -> Taylor {
    let len = fc.len();
    let f0: Vec<f64> = fc.iter().map(Interval::mid).collect();
    let mut rem: Vec<f64> = fc
        .iter()
        .zip(&f0)
        .map(|(e, &m)| e.radius_about(m))
        .collect();
    let mut mv = fc;
    let mut lin = Vec::new();
    let mut share = vec![0.0; dims];
    let mut width_share = vec![0.0; dims];
    let mut terms = vec![(Vec::new(), Vec::new()); dims];
    for (k, r, a, d_box) in partials {
        let offset = Interval::new(-r, r);
        let given = remainders.iter().find(|(j, _)| *j == k).map(|(_, t)| t);
        for e in 0..len {
            let term = match given {
                Some(t) => t[e],
                None => r * (d_box[e] - Interval::point(a[e])).mag(),
            };
            rem[e] += term;
            share[k] += term;
            width_share[k] += r * d_box[e].mag();
            terms[k].0.push(term);
            terms[k].1.push(r * d_box[e].mag());
            mv[e] += d_box[e] * offset;
        }
        lin.push((r, a));
    }
    Taylor::assemble(f0, lin, rem, natural, mv, share, width_share, terms)
}

/// The Taylor form of step 2 from the exact trigonometric form of f (step 6 of the
/// module doc); the coordinates of `b` past the joints (directions) must be points.
pub(super) fn trig_taylor(form: &TrigForm, n: usize, b: &[Interval]) -> Taylor {
    let parts = trig_parts(form, n, b);
    taylor_from_partials(parts.fc, parts.natural, parts.partials, b.len())
}

/// Which n × n blocks of an n × n² unfolding F make the pencil P(q, z) = Σₖ zₖPₖ(q)
/// of step 10 of the module doc.
#[derive(Clone, Copy)]
pub(super) enum Pencil {
    /// Pₖ\[a\]\[b\] = F\[k, (a, b)\]: the Christoffel unfolding gives Pₖ = Γₖ.
    Rows,
    /// Pₖ\[a\]\[b\] = F\[a, (b, k)\]: the ∂M/∂q unfolding gives Pₖ = ∂M/∂qₖ.
    Strided,
}

impl Pencil {
    fn index(self, n: usize, k: usize, a: usize, b: usize) -> usize {
        match self {
            Self::Rows => k * n * n + a * n + b,
            Self::Strided => a * n * n + b * n + k,
        }
    }
}

/// The Taylor form over a (q, z) box, z on a face of the cube (‖z‖ ≥ 1), of the
/// n × n matrix H(q, z) = Σₖ zₖPₖ(q)/‖z‖ (step 10), composed from the trigonometric
/// form of the unfolding: every enclosure is the interval evaluation of the exact
/// expression (H, ∂H/∂qⱼ = Σₖ zₖ∂Pₖ/∂qⱼ/‖z‖, ∂H/∂zₘ = Pₘ/‖z‖ − H·zₘ/‖z‖²) from
/// enclosures of Pₖ, ∂Pₖ/∂qⱼ over the box and at its centre.
pub(super) fn pencil_taylor(parts: &TrigParts, pencil: Pencil, n: usize, b: &[Interval]) -> Taylor {
    let z = &b[n..];
    let zc: Vec<f64> = z.iter().map(Interval::mid).collect();
    let zc_point: Vec<Interval> = zc.iter().map(|&v| Interval::point(v)).collect();
    let norm = |v: &[Interval]| {
        v.iter()
            .fold(Interval::point(0.0), |a, &x| a + x.square())
            .sqrt()
    };
    let inv_c = norm(&zc_point).recip();
    let inv_b = norm(z).recip();
    let zc_norm2: f64 = zc.iter().map(|v| v * v).sum();
    let s0 = 1.0 / zc_norm2.sqrt();
    let len = n * n;
    let contract = |w: &[Interval], f: &[Interval], e: usize| -> Interval {
        let (a, c) = (e / n, e % n);
        (0..n).fold(Interval::point(0.0), |acc, k| {
            acc + w[k] * f[pencil.index(n, k, a, c)]
        })
    };
    let contract_f64 = |w: &[f64], f: &[f64], e: usize| -> f64 {
        let (a, c) = (e / n, e % n);
        (0..n).map(|k| w[k] * f[pencil.index(n, k, a, c)]).sum()
    };
    let fc: Vec<Interval> = (0..len)
        .map(|e| contract(&zc_point, &parts.fc, e) * inv_c)
        .collect();
    let g_box: Vec<Interval> = (0..len).map(|e| contract(z, &parts.natural, e)).collect();
    let natural: Vec<Interval> = g_box.iter().map(|&g| g * inv_b).collect();
    let mut partials: Vec<Partial> = parts
        .partials
        .iter()
        .map(|(k, r, a, d_box)| {
            let a_h: Vec<f64> = (0..len).map(|e| s0 * contract_f64(&zc, a, e)).collect();
            let d_h: Vec<Interval> = (0..len).map(|e| contract(z, d_box, e) * inv_b).collect();
            (*k, *r, a_h, d_h)
        })
        .collect();
    let f0: Vec<f64> = parts.fc.iter().map(Interval::mid).collect();
    let g0: Vec<f64> = (0..len).map(|e| contract_f64(&zc, &f0, e)).collect();
    let inv_b2 = inv_b.square();
    for m in 0..n {
        if z[m].hi <= z[m].lo {
            continue;
        }
        let a_h: Vec<f64> = (0..len)
            .map(|e| {
                let (a, c) = (e / n, e % n);
                (f0[pencil.index(n, m, a, c)] - g0[e] * zc[m] / zc_norm2) * s0
            })
            .collect();
        let d_h: Vec<Interval> = (0..len)
            .map(|e| {
                let (a, c) = (e / n, e % n);
                (parts.natural[pencil.index(n, m, a, c)] - g_box[e] * z[m] * inv_b2) * inv_b
            })
            .collect();
        partials.push((n + m, half_width(z[m], zc[m]), a_h, d_h));
    }
    // The remainder along z, at q = c_q (step 10): with ∇_z H(c) enclosed and the
    // Hessian H_zz enclosed over {c_q} × Z, H(c_q, z) − H(c) − A_z·δ_z is at most
    // Σₘ rₘ|∇ₘH([c]) − Aₘ| + ½ Σₘₗ rₘrₗ|∂²H/∂zₘ∂zₗ(c_q, Z)| (Taylor's theorem with
    // the integral remainder, entry by entry); the q part of the remainder is the
    // mean-value term over the whole box, which covers the change with z as well.
    let zw: Vec<(usize, f64)> = (0..n)
        .filter(|&m| z[m].hi > z[m].lo)
        .map(|m| (m, half_width(z[m], zc[m])))
        .collect();
    let g_cz: Vec<Interval> = (0..len).map(|e| contract(z, &parts.fc, e)).collect();
    let g_cc: Vec<Interval> = (0..len)
        .map(|e| contract(&zc_point, &parts.fc, e))
        .collect();
    let inv3 = inv_b * inv_b2;
    let inv5 = inv3 * inv_b2;
    let inv_c2 = inv_c.square();
    let mut remainders: Vec<(usize, Vec<f64>)> = Vec::with_capacity(zw.len());
    for &(m, rm) in &zw {
        let a_m = &partials[partials.len() - zw.len() + remainders.len()].2;
        let terms: Vec<f64> = (0..len)
            .map(|e| {
                let (a, c) = (e / n, e % n);
                let pm = parts.fc[pencil.index(n, m, a, c)];
                // ∇ₘH at the centre, enclosed, against the f64 linear term.
                let grad_c = (pm - g_cc[e] * zc_point[m] * inv_c2) * inv_c;
                let mut t = rm * (grad_c - Interval::point(a_m[e])).mag();
                for &(l, rl) in &zw {
                    let pl = parts.fc[pencil.index(n, l, a, c)];
                    let mut h = (pm * z[l] + pl * z[m]) * (-inv3)
                        + g_cz[e] * z[m] * z[l] * inv5 * Interval::point(3.0);
                    if l == m {
                        h -= g_cz[e] * inv3;
                    }
                    t += 0.5 * rm * rl * h.mag();
                }
                t
            })
            .collect();
        remainders.push((n + m, terms));
    }
    // Per entry, the smaller of this and the mean-value remainder along z (both
    // bound the same term; wide boxes favour the mean-value one).
    let first_z = partials.len() - zw.len();
    for e in 0..len {
        let mean_value: Vec<f64> = partials[first_z..]
            .iter()
            .map(|(_, r, a, d)| r * (d[e] - Interval::point(a[e])).mag())
            .collect();
        let taylor: f64 = remainders.iter().map(|(_, t)| t[e]).sum();
        if mean_value.iter().sum::<f64>() < taylor {
            for ((_, t), mv) in remainders.iter_mut().zip(&mean_value) {
                t[e] = *mv;
            }
        }
    }
    taylor_with_remainders(fc, natural, partials, b.len(), &remainders)
}

/// How a quantity is read off a matrix or vector of enclosures.
#[derive(Clone, Copy)]
pub(super) enum Shape {
    /// λ_max of the symmetric part of an n × n matrix.
    LambdaMax,
    /// −λ_min of the symmetric part.
    NegLambdaMin,
    /// The spectral norm of a symmetric n × n matrix (max |λ|).
    SymmetricNorm,
    /// The spectral norm of an n × n matrix.
    Norm,
    /// The Euclidean norm of a vector.
    VectorNorm,
    /// The spectral norm of an n × n² matrix (through its n × n Gram matrix).
    WideNorm,
}

impl Shape {
    /// The quantity of the matrix (or vector) `s`; convex in `s` for every shape.
    fn of(self, n: usize, s: &[f64]) -> f64 {
        let v = match self {
            Self::LambdaMax => symmetric_extremes(&DMatrix::from_row_slice(n, n, s)).1,
            Self::NegLambdaMin => -symmetric_extremes(&DMatrix::from_row_slice(n, n, s)).0,
            Self::SymmetricNorm => {
                let (lo, hi) = symmetric_extremes(&DMatrix::from_row_slice(n, n, s));
                lo.abs().max(hi.abs())
            }
            Self::Norm => spectral_norm(&DMatrix::from_row_slice(n, n, s)),
            Self::VectorNorm => s.iter().map(|v| v * v).sum::<f64>().sqrt(),
            Self::WideNorm => wide_norm(n, s),
        };
        if v.is_nan() { f64::INFINITY } else { v }
    }
    /// An upper bound of the quantity's change from adding any E with |E| ≤ `r`
    /// entrywise: ‖E‖₂ ≤ ‖ |E| ‖₂ ≤ ‖r‖₂ (a non-negative matrix's norm grows with its
    /// entries), and for the symmetric shapes ‖sym E‖₂ ≤ λ_max(sym r) (Perron).
    fn of_radius(self, n: usize, r: &[f64]) -> f64 {
        let v = match self {
            Self::LambdaMax | Self::NegLambdaMin | Self::SymmetricNorm => {
                symmetric_extremes(&DMatrix::from_row_slice(n, n, r))
                    .1
                    .max(0.0)
            }
            Self::Norm => spectral_norm(&DMatrix::from_row_slice(n, n, r)),
            Self::VectorNorm => r.iter().map(|v| v * v).sum::<f64>().sqrt(),
            Self::WideNorm => wide_norm(n, r),
        };
        if v.is_nan() { f64::INFINITY } else { v }
    }
    /// How many linear terms `vertex_bound` enumerates (2^this vertices).
    fn enumerated_terms(self) -> usize {
        match self {
            Self::VectorNorm => 10,
            _ => 6,
        }
    }
}

/// ‖S‖₂ of an n × m matrix (row-major, m = len/n) as √λ_max(SSᵀ). The Gram matrix and
/// its eigenvalue are computed in f64; the added 1e-12·‖S‖_F² covers their rounding
/// (relative error of SSᵀ ≤ mε, backward-stable eigen-solver), so the result is an
/// upper bound.
pub(super) fn wide_norm(n: usize, s: &[f64]) -> f64 {
    if n == 0 || s.is_empty() {
        return 0.0;
    }
    let m = s.len() / n;
    let a = DMatrix::from_row_slice(n, m, s);
    let gram = &a * a.transpose();
    let top = symmetric_extremes(&gram).1;
    let frob2: f64 = s.iter().map(|v| v * v).sum();
    let v = (top.max(0.0) + 1e-12 * frob2).sqrt();
    if v.is_nan() { f64::INFINITY } else { v }
}

/// The second-order bound of the module doc (step 2): the quantity φ is convex in the
/// matrix, so sup over δ ∈ ∏[−rₖ, rₖ] of φ(f0 + Σ δₖAₖ) is attained at a vertex; the
/// largest `Shape::enumerated_terms` linear terms are enumerated, the others folded
/// into the remainder (|δₖAₖ| ≤ rₖ|Aₖ|), and the remainder adds its norm.
pub(super) fn vertex_bound(t: &Taylor, n: usize, shape: Shape) -> f64 {
    let len = t.f0.len();
    let size = |k: usize| t.lin[k].0 * t.lin[k].1.iter().map(|a| a.abs()).sum::<f64>();
    let mut order: Vec<usize> = (0..t.lin.len()).collect();
    order.sort_by(|&a, &b| size(b).total_cmp(&size(a)));
    let (keep, fold) = order.split_at(order.len().min(shape.enumerated_terms()));
    let mut rem = t.rem.clone();
    for &k in fold {
        let (r, a) = &t.lin[k];
        for (re, ae) in rem.iter_mut().zip(a) {
            *re += r * ae.abs();
        }
    }
    if !fold.is_empty() {
        // Sums of non-negative products: relative rounding below 1e-12.
        rem.iter_mut().for_each(|v| *v *= 1.0 + 1e-12);
    }
    let mut best = f64::NEG_INFINITY;
    let mut s = vec![0.0; len];
    for mask in 0u32..(1u32 << keep.len()) {
        s.copy_from_slice(&t.f0);
        for (bit, &k) in keep.iter().enumerate() {
            let (r, a) = &t.lin[k];
            let d = if (mask >> bit) & 1 == 1 { *r } else { -*r };
            for (se, ae) in s.iter_mut().zip(a) {
                *se += d * ae;
            }
        }
        best = best.max(shape.of(n, &s));
    }
    let frob = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let scale = frob(&t.f0)
        + keep
            .iter()
            .map(|&k| t.lin[k].0 * frob(&t.lin[k].1))
            .sum::<f64>()
        + frob(&rem);
    let v = best + shape.of_radius(n, &rem) + 1e-10 * scale;
    if v.is_nan() { f64::INFINITY } else { v }
}

/// The eigenvector bound of step 11 of the module doc: an upper bound of
/// λ_max(σ·sym(f0 + Σₖ δₖAₖ + E)) over the box (σ = ±1), second order in the box
/// width on every coordinate at the cost of one eigen-decomposition (the vertex bound
/// of step 2 enumerates only six coordinates and folds the others in at first order).
pub(super) fn eigenvector_bound(t: &Taylor, n: usize, sign: f64) -> f64 {
    let sym = |v: &[f64], factor: f64| -> DMatrix<f64> {
        let a = DMatrix::from_row_slice(n, n, v);
        (&a + a.transpose()) * (0.5 * factor)
    };
    let s = sym(&t.f0, sign);
    let r = sym(&t.rem, 1.0);
    if n == 0 || !s.iter().chain(r.iter()).all(|x| x.is_finite()) {
        return f64::INFINITY;
    }
    let eig = s.clone().symmetric_eigen();
    let values = &eig.eigenvalues;
    if values.iter().any(|x| !x.is_finite()) {
        return f64::INFINITY;
    }
    let Some(top) = (0..n).max_by(|&i, &j| values[i].total_cmp(&values[j])) else {
        return f64::INFINITY;
    };
    let l1 = values[top];
    let l2 = (0..n)
        .filter(|&i| i != top)
        .map(|i| values[i])
        .fold(f64::NEG_INFINITY, f64::max);
    let v = eig.eigenvectors.column(top).normalize();
    let sv = &s * &v;
    let rho = v.dot(&sv);
    let w = (&sv - &v * rho).norm();
    // ‖E‖₂ ≤ λ_max(R) for |E| ≤ R (Perron); vᵀEv ≤ |v|ᵀR|v|.
    let rem_norm = symmetric_extremes(&r).1.max(0.0);
    let abs_v = v.abs();
    let mut alpha = abs_v.dot(&(&r * &abs_v));
    let mut beta = rem_norm + w;
    let mut gamma = rem_norm;
    let mut scale = s.norm() + r.norm();
    for (rk, a) in &t.lin {
        let ak = sym(a, sign);
        let akv = &ak * &v;
        let c = v.dot(&akv);
        alpha += rk * c.abs();
        beta += rk * (&akv - &v * c).norm();
        let frob = ak.norm();
        gamma += rk * frob;
        scale += rk * frob;
    }
    let slack = 1e-10 * scale;
    if !(alpha.is_finite() && beta.is_finite() && gamma.is_finite() && slack.is_finite()) {
        return f64::INFINITY;
    }
    // An upper bound of λ_max of the compression of f0 to v⊥.
    let second = if n == 1 {
        f64::NEG_INFINITY
    } else if rho > l2 + w + slack {
        l2 + w + slack
    } else {
        l1 + w + slack
    };
    let upper_top = rho + alpha + slack;
    if n == 1 {
        return upper_top + 1e-12 * upper_top.abs() + slack;
    }
    let lower_block = second + gamma;
    let c = 0.5 * (upper_top + lower_block);
    let d = 0.5 * (upper_top - lower_block);
    let v = c + (d * d + beta * beta).sqrt();
    let v = v + 1e-12 * (c.abs() + d.abs() + beta) + slack;
    if v.is_nan() { f64::INFINITY } else { v }
}

/// The first-order bound from the entrywise enclosure [C − R, C + R] (module doc,
/// step 1): φ(C) + φ-norm of R, by Weyl's inequality.
pub(super) fn entrywise_bound(t: &Taylor, n: usize, shape: Shape) -> f64 {
    let c: Vec<f64> = t.mean_value.iter().map(Interval::mid).collect();
    let r: Vec<f64> = t
        .mean_value
        .iter()
        .zip(&c)
        .map(|(e, &m)| e.radius_about(m))
        .collect();
    let frob = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let v = shape.of(n, &c) + shape.of_radius(n, &r) + 1e-10 * (frob(&c) + frob(&r));
    if v.is_nan() { f64::INFINITY } else { v }
}

/// What a search box stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Mode {
    /// A box of q (and nothing else) for a quantity without direction.
    Plain,
    /// k_c or k_m over a q-box for every direction at once (the unfoldings).
    DirectionFree,
    /// k_c or k_m over a (q, x) box on the face x_face = 1 of the cube.
    Face(usize),
}

/// One box's evaluation: the upper bound, the split shares, and for a
/// direction-free box the value of its bound's centre term (how far splitting q
/// alone can bring it down).
pub(super) struct BoxBound {
    pub(super) upper: f64,
    pub(super) share: Vec<f64>,
    pub(super) centre_term: f64,
}

/// An upper bound of the (signed) quantity over the box `b` = (q, x).
pub(super) fn box_bound(
    model: &Model,
    q: Quantity,
    b: &[Interval],
    mode: Mode,
    trig: Option<&TrigForms>,
) -> BoxBound {
    box_bound_with(model, q, b, mode, trig, None).0
}

/// [`box_bound`], reusing `cached` (the trigonometric parts of k_c's or k_m's
/// unfolding over the same q-box, e.g. the parent's when only a direction was
/// split) and returning the parts it used: a box of k_c or k_m with trigonometric
/// forms spends most of its time on them.
pub(super) fn box_bound_with(
    model: &Model,
    q: Quantity,
    b: &[Interval],
    mode: Mode,
    trig: Option<&TrigForms>,
    cached: Option<&Arc<TrigParts>>,
) -> (BoxBound, Option<Arc<TrigParts>>) {
    let n = model.dof();
    let parts_of = |form: &TrigForm| -> Arc<TrigParts> {
        match cached {
            Some(p) if p.form == std::ptr::from_ref(form) as usize && p.qbox[..] == b[..n] => {
                Arc::clone(p)
            }
            _ => Arc::new(trig_parts(form, n, b)),
        }
    };
    let mut used = None;
    let mut pencil = |form: &TrigForm, kind: Pencil| -> Taylor {
        let parts = parts_of(form);
        let t = pencil_taylor(&parts, kind, n, b);
        used = Some(parts);
        t
    };
    let (t, shape) = match (q, mode, trig) {
        (Quantity::LambdaMax, _, Some(f)) => (trig_taylor(&f.mass, n, b), Shape::LambdaMax),
        (Quantity::LambdaMin, _, Some(f)) => (trig_taylor(&f.mass, n, b), Shape::NegLambdaMin),
        (Quantity::Kg, _, Some(f)) => (trig_taylor(&f.gravity_jacobian, n, b), Shape::Norm),
        (Quantity::LambdaMax, _, None) => (taylor(&MassMatrixFn, model, b), Shape::LambdaMax),
        (Quantity::LambdaMin, _, None) => (taylor(&MassMatrixFn, model, b), Shape::NegLambdaMin),
        (Quantity::Kg, _, None) => (taylor(&GravityJacobianFn, model, b), Shape::Norm),
        (Quantity::Kc, Mode::Face(_), Some(f)) => {
            (pencil(&f.christoffel, Pencil::Rows), Shape::SymmetricNorm)
        }
        (Quantity::Km, Mode::Face(_), Some(f)) => (
            pencil(&f.mass_derivative, Pencil::Strided),
            Shape::SymmetricNorm,
        ),
        (Quantity::Kc, Mode::Face(_), _) => {
            (taylor(&NormalisedCoriolisFn, model, b), Shape::VectorNorm)
        }
        (Quantity::Km, Mode::Face(_), _) => (
            taylor(&NormalisedMassMatrixDerivativeFn, model, b),
            Shape::SymmetricNorm,
        ),
        (Quantity::Kc | Quantity::Km, _, Some(f)) => {
            let form = if q == Quantity::Kc {
                &f.christoffel
            } else {
                &f.mass_derivative
            };
            let parts = parts_of(form);
            let t = taylor_from_partials(
                parts.fc.clone(),
                parts.natural.clone(),
                parts.partials.clone(),
                b.len(),
            );
            used = Some(parts);
            (t, Shape::WideNorm)
        }
        (Quantity::Kc, _, None) => (taylor(&ChristoffelUnfoldingFn, model, b), Shape::WideNorm),
        (Quantity::Km, _, None) => (
            taylor(&MassDerivativeUnfoldingFn, model, b),
            Shape::WideNorm,
        ),
    };
    let centre_term = shape.of(n, &t.f0);
    let (mut upper, mut share) = bound_of(&t, n, shape);
    let scaled_form = match q {
        Quantity::LambdaMin => congruence(&t, n),
        _ => None,
    };
    if let Some((scaled, d_min, d_max)) = &scaled_form {
        let (d_min, d_max) = (*d_min, *d_max);
        // Step 7: β ≤ λ_min(D^{-1/2} M D^{-1/2}) on the box gives λ_min(M) ≥ β·d_min
        // (β ≥ 0) or β·d_max (β < 0).
        let (neg_beta, scaled_share) = bound_of(scaled, n, Shape::NegLambdaMin);
        let beta = -neg_beta;
        let lower = if beta >= 0.0 {
            beta * d_min
        } else {
            beta * d_max
        };
        if -lower < upper {
            upper = -lower;
            share = scaled_share;
        }
    }
    if q == Quantity::LambdaMin {
        // Step 8: interval Cholesky, entrywise and at the vertices; it is invariant
        // under a diagonal scaling, so the coordinate to split is the one with the
        // largest relative (congruence-scaled) width.
        let lower = cholesky_lambda_min(&t, n);
        if -lower < upper {
            upper = -lower;
            if let Some((scaled, _, _)) = &scaled_form {
                share = scaled.width_share.clone();
            }
        }
    }
    (
        BoxBound {
            upper,
            centre_term,
            share,
        },
        used,
    )
}

/// Whether every symmetric matrix A with Aᵢⱼ ∈ `a`ᵢⱼ (lower triangle read) has
/// A − tI ≻ 0: the interval Cholesky factorisation of [a] − tI has positive pivots
/// (step 8).
pub(in crate::model) fn interval_cholesky_positive(a: &[Interval], n: usize, t: f64) -> bool {
    // Pivot on the last joint first: the small wrist pivots then carry little of
    // the over-estimation that the large entries accumulate (a symmetric
    // permutation PAPᵀ has the eigenvalues of A).
    let a: Vec<Interval> = (0..n * n)
        .map(|e| a[(n - 1 - e / n) * n + (n - 1 - e % n)])
        .collect();
    let mut l = vec![Interval::point(0.0); n * n];
    for j in 0..n {
        let mut d = a[j * n + j] - Interval::point(t);
        for k in 0..j {
            d -= l[j * n + k].square();
        }
        if d.lo.is_nan() || d.lo <= 0.0 {
            return false;
        }
        let root = Real::sqrt(d);
        let inv = Real::recip(root);
        l[j * n + j] = root;
        for i in j + 1..n {
            let mut v = a[i * n + j];
            for k in 0..j {
                v -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + j] = v * inv;
        }
    }
    true
}

/// A lower bound of λ_min(M) over the box from interval Cholesky (step 8): the
/// largest t found by bisection between the Weyl bound and λ_min at the centre for
/// which (a) the entrywise enclosure, or (b) every vertex matrix S(v) ± rem of the
/// second-order form, passes [`interval_cholesky_positive`].
pub(super) fn cholesky_lambda_min(t: &Taylor, n: usize) -> f64 {
    let hi0 = symmetric_extremes(&DMatrix::from_row_slice(n, n, &t.f0)).0;
    if !hi0.is_finite() || hi0 <= 0.0 {
        return f64::NEG_INFINITY;
    }
    let bisect = |pass: &dyn Fn(f64) -> bool| -> f64 {
        if !pass(0.0) {
            return f64::NEG_INFINITY;
        }
        let (mut lo, mut hi) = (0.0, hi0);
        for _ in 0..12 {
            let mid = 0.5 * (lo + hi);
            if pass(mid) { lo = mid } else { hi = mid }
        }
        lo
    };
    let entrywise = bisect(&|x| interval_cholesky_positive(&t.mean_value, n, x));
    // (b): the largest linear terms at their vertices, the others and the remainder
    // as intervals (as in `vertex_bound`).
    let size = |k: usize| t.lin[k].0 * t.lin[k].1.iter().map(|a| a.abs()).sum::<f64>();
    let mut order: Vec<usize> = (0..t.lin.len()).collect();
    order.sort_by(|&a, &b| size(b).total_cmp(&size(a)));
    let (keep, fold) = order.split_at(order.len().min(6));
    let mut rem = t.rem.clone();
    for &k in fold {
        let (r, a) = &t.lin[k];
        for (re, ae) in rem.iter_mut().zip(a) {
            *re += r * ae.abs();
        }
    }
    // Sums of non-negative products, and the f64 vertex sums below (≤ 8 terms):
    // 1e-12 relative and of the terms covers their rounding.
    let len = t.f0.len();
    let vertices: Vec<Vec<Interval>> = (0u32..(1u32 << keep.len()))
        .map(|mask| {
            let mut s = t.f0.clone();
            let mut mag: Vec<f64> = t.f0.iter().map(|v| v.abs()).collect();
            for (bit, &k) in keep.iter().enumerate() {
                let (r, a) = &t.lin[k];
                let d = if (mask >> bit) & 1 == 1 { *r } else { -*r };
                for e in 0..len {
                    s[e] += d * a[e];
                    mag[e] += r * a[e].abs();
                }
            }
            (0..len)
                .map(|e| {
                    let w = rem[e] * (1.0 + 1e-12) + 1e-12 * mag[e];
                    Interval::new((s[e] - w).next_down(), (s[e] + w).next_up())
                })
                .collect()
        })
        .collect();
    let at_vertices = if rem.iter().all(|v| v.is_finite()) {
        bisect(&|x| vertices.iter().all(|v| interval_cholesky_positive(v, n, x)))
    } else {
        f64::NEG_INFINITY
    };
    entrywise.max(at_vertices)
}

/// The better of steps 1 and 2 for one Taylor form, and the split shares that go
/// with it.
pub(super) fn bound_of(t: &Taylor, n: usize, shape: Shape) -> (f64, Vec<f64>) {
    let first = entrywise_bound(t, n, shape);
    let centre_term = shape.of(n, &t.f0);
    // The vertex bound is at least φ(f0) + ‖rem‖ (its centre term and remainder):
    // when that already exceeds the entrywise bound (wide boxes), skip its 2^k
    // eigen-problems.
    let second = if centre_term + shape.of_radius(n, &t.rem) < first {
        vertex_bound(t, n, shape)
    } else {
        f64::INFINITY
    };
    let third = match shape {
        Shape::LambdaMax => eigenvector_bound(t, n, 1.0),
        Shape::NegLambdaMin => eigenvector_bound(t, n, -1.0),
        Shape::SymmetricNorm => eigenvector_bound(t, n, 1.0).max(eigenvector_bound(t, n, -1.0)),
        _ => f64::INFINITY,
    };
    let second = second.min(third);
    if second < first {
        (second, t.share.clone())
    } else {
        (first, t.width_share.clone())
    }
}

/// The Taylor form of M′ = D^{-1/2} M D^{-1/2} (step 7) with D^{-1/2} = diag(s),
/// sᵢ = 1/√f0ᵢᵢ in f64 (any positive s defines a D), and the ends (d_min, d_max)
/// of D's diagonal 1/sᵢ² rounded outward; `None` when a diagonal entry of the
/// centre is not positive.
pub(super) fn congruence(t: &Taylor, n: usize) -> Option<(Taylor, f64, f64)> {
    let s: Vec<f64> = (0..n)
        .map(|i| {
            let d = t.f0[i * n + i];
            (d > 0.0 && d.is_finite()).then(|| 1.0 / d.sqrt())
        })
        .collect::<Option<_>>()?;
    let w = |e: usize| s[e / n] * s[e % n];
    let len = t.f0.len();
    let f0: Vec<f64> = (0..len).map(|e| t.f0[e] * w(e)).collect();
    let lin: Vec<(f64, Vec<f64>)> = t
        .lin
        .iter()
        .map(|(r, a)| (*r, a.iter().enumerate().map(|(e, v)| v * w(e)).collect()))
        .collect();
    // The products sᵢ·x·sⱼ round (≤ 2ε relative each): 4ε of the centre and the
    // linear terms join the remainder, and the scaled remainder is rounded up.
    let rem: Vec<f64> = (0..len)
        .map(|e| {
            let lin_mag: f64 = lin.iter().map(|(r, a)| r * a[e].abs()).sum();
            let v = t.rem[e] * w(e) * (1.0 + 8.0 * f64::EPSILON)
                + 4.0 * f64::EPSILON * (f0[e].abs() + lin_mag) * (1.0 + 1e-12);
            if v.is_finite() { v } else { f64::INFINITY }
        })
        .collect();
    let mean_value: Vec<Interval> = t
        .mean_value
        .iter()
        .enumerate()
        .map(|(e, iv)| {
            let (a, b) = (iv.lo * w(e), iv.hi * w(e));
            let slack = 4.0 * f64::EPSILON * (a.abs().max(b.abs()));
            Interval::new((a - slack).next_down(), (b + slack).next_up())
        })
        .collect();
    let scaled_sum = |v: &[f64]| v.iter().enumerate().map(|(e, x)| x * w(e)).sum::<f64>();
    let share = t.terms.iter().map(|(a, _)| scaled_sum(a)).collect();
    let width_share = t.terms.iter().map(|(_, b)| scaled_sum(b)).collect();
    let d = |i: usize| 1.0 / (s[i] * s[i]);
    let d_min = (0..n).map(d).fold(f64::INFINITY, f64::min) * (1.0 - 8.0 * f64::EPSILON);
    let d_max = (0..n).map(d).fold(0.0, f64::max) * (1.0 + 8.0 * f64::EPSILON);
    Some((
        Taylor {
            mean_value,
            f0,
            lin,
            rem,
            share,
            width_share,
            terms: Vec::new(),
        },
        d_min,
        d_max,
    ))
}
