//! The searches over boxes (module doc of `model::bounds`, step 5): the sound
//! branch-and-bound with its ascents and work budget, the sampled search, and how
//! their runs become a `QuantityBound`.

#[allow(unused_imports)]
use super::*;

pub(super) struct Node {
    pub(super) upper: f64,
    pub(super) mode: Mode,
    pub(super) b: Vec<Interval>,
    pub(super) share: Vec<f64>,
    pub(super) centre_term: f64,
    /// The trigonometric parts of k_c's or k_m's unfolding over the q-box, kept for
    /// the children that only split a direction (within [`PARTS_MEMORY`]).
    pub(super) parts: Option<Arc<TrigParts>>,
}

impl PartialEq for Node {
    fn eq(&self, o: &Self) -> bool {
        self.upper.total_cmp(&o.upper) == Ordering::Equal
    }
}
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Node {
    fn cmp(&self, o: &Self) -> Ordering {
        self.upper.total_cmp(&o.upper)
    }
}

pub(super) fn centre(b: &[Interval]) -> Vec<f64> {
    b.iter().map(Interval::mid).collect()
}

/// The coordinate to split: the largest share of the remainder, or the relatively
/// widest when no share is positive.
pub(super) fn split_coordinate(b: &[Interval], share: &[f64], initial: &[f64]) -> Option<usize> {
    let pick = |score: &dyn Fn(usize) -> f64| {
        (0..b.len())
            .filter(|&i| b[i].hi > b[i].lo)
            .map(|i| (i, score(i)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
    };
    match pick(&|i| share[i]) {
        Some((i, s)) if s > 0.0 => Some(i),
        _ => pick(&|i| (b[i].hi - b[i].lo) / initial[i]).map(|(i, _)| i),
    }
}

/// Whether the gravity potential, hence g and ∂g/∂q, does not depend on joint `j`:
/// a revolute joint on the base whose axis, in the root frame, is parallel to
/// gravity (turning the whole arm about the vertical leaves every height unchanged).
/// Decided in interval arithmetic, so only an exactly parallel axis qualifies.
pub(super) fn gravity_ignores(model: &Model, j: &crate::model::Joint) -> bool {
    if j.parent.is_some() || j.kind != JointKind::Revolute {
        return false;
    }
    let r = &j.origin.rotation;
    let world: Vec<Interval> = (0..3)
        .map(|i| {
            (0..3).fold(Interval::point(0.0), |acc, k| {
                acc + Interval::point(r[(i, k)]) * Interval::point(j.axis[k])
            })
        })
        .collect();
    let g: Vec<Interval> = (0..3).map(|i| Interval::point(model.gravity[i])).collect();
    (0..3).all(|i| {
        let (a, b) = ((i + 1) % 3, (i + 2) % 3);
        let c = world[a] * g[b] - world[b] * g[a];
        c.lo == 0.0 && c.hi == 0.0
    })
}

/// Per joint, whether g does not depend on it ([`gravity_ignores`]).
pub(super) fn gravity_fixed_joints(model: &Model) -> Vec<bool> {
    model
        .joints
        .iter()
        .map(|j| gravity_ignores(model, j))
        .collect()
}

/// A box bound that is NaN (a model with non-finite numbers) as +∞: `f64::min`
/// would otherwise drop it in favour of the other operand.
pub(super) fn nan_as_infinite(x: f64) -> f64 {
    if x.is_nan() { f64::INFINITY } else { x }
}

/// Boxes evaluated in parallel per step of the search (two per core is enough to
/// keep both cores of the target machine busy without splitting far below the top).
pub(super) const BATCH: usize = 8;

/// A box to evaluate: its coordinates, what it stands for, its parent's bound and
/// the parent's cached trigonometric parts.
pub(super) type Job = (Vec<Interval>, Mode, f64, Option<Arc<TrigParts>>);

/// The memory the boxes of one search may keep in cached trigonometric parts (bytes).
pub(super) const PARTS_MEMORY: usize = 64 << 20;

/// Local ascents from the incumbent: every this many box evaluations, when it moved.
pub(super) const ASCENT_EVERY: usize = 1024;

/// The least value a state must reach to refute a claimed bound t: t plus what the
/// rounding of one f64 evaluation of the quantity could add (a record that equals
/// the supremum is not refuted by its own rounding).
pub(super) fn refutes(t: f64) -> f64 {
    t + 1e-9 * t.abs() + 1e-12
}

/// Branch and bound for one quantity on one model; returns (bound, estimate, point,
/// boxes, status) with the signed convention of [`point_value`].
///
/// With a `target` t (signed like the quantity), the search proves or refutes
/// sup ≤ t instead of tightening: it stops as soon as every box is within t (the
/// bound returned is then ≤ t: proved), or a state exceeds t (the estimate returned
/// is then > t: refuted), or the budget runs out (neither). A box is split only
/// while its bound is above t, so it needs no tolerance and prunes every box that
/// is already within t, however far its bound is from the supremum.
pub(super) fn sound_search(
    model: &Model,
    q: Quantity,
    domain: &[[f64; 2]],
    settings: &BoundsSettings,
    phase: &Phase<'_>,
    trig: Option<&TrigForms>,
    target: Option<f64>,
) -> (f64, f64, Vec<f64>, usize, SearchStatus) {
    let n = model.dof();
    let qbox = joint_box(model, domain, q);
    let mut initial_widths: Vec<f64> = qbox.iter().map(|i| (i.hi - i.lo).max(1.0)).collect();
    initial_widths.extend(std::iter::repeat_n(2.0, n));
    // The incumbent starts from the sampled search (points of the true function).
    let (v0, p0, _, _) = sampled_search(model, q, domain, settings, phase);
    let mut best = if v0.is_finite() {
        (v0, p0)
    } else {
        (f64::NEG_INFINITY, vec![0.0; 2 * n])
    };
    let mut evaluations = 0usize;
    // A local ascent (Nelder–Mead) from a point: its value is the quantity at a state.
    let ascend = |start: &[f64]| -> (Vec<f64>, f64) {
        let dims = if q.has_direction() { 2 * n } else { n };
        let clamp = |p: &[f64]| -> Vec<f64> {
            let mut v: Vec<f64> = p[..n]
                .iter()
                .zip(domain)
                .map(|(v, d)| v.clamp(d[0], d[1]))
                .collect();
            if q.has_direction() {
                v.extend_from_slice(&p[n..]);
            } else {
                v.extend(std::iter::repeat_n(0.0, n));
            }
            v
        };
        let eval = |p: &[f64]| -> f64 {
            let p = clamp(p);
            point_value(model, q, &p[..n], &p[n..])
        };
        let (p, v) = crate::optim::local_maximise(&eval, &start[..dims], 0.02, 300);
        (clamp(&p), v)
    };
    let mut b0 = qbox.clone();
    b0.extend((0..n).map(|_| Interval::point(0.0)));
    let mode0 = if q.has_direction() {
        Mode::DirectionFree
    } else {
        Mode::Plain
    };
    // Step 9: λ_min ≥ the kinetic-energy bound on every box (it holds for every q).
    let mut cap = match q {
        Quantity::LambdaMin => kinetic_lambda_min(model).map_or(f64::INFINITY, |t| -t),
        _ => f64::INFINITY,
    };
    // A state below the cap contradicts it (a model the argument does not cover):
    // then it is not used. A NaN box bound counts as +∞, never as "below the cap".
    if best.0 > cap {
        cap = f64::INFINITY;
    }
    let (mut e0, parts0) = box_bound_with(model, q, &b0, mode0, trig, None);
    e0.upper = nan_as_infinite(e0.upper).min(cap);
    evaluations += 1;
    // How many boxes may hold cached parts: PARTS_MEMORY over the size of one.
    let parts_limit = parts0.as_ref().map_or(0, |p| {
        let per_entry = 32 + p.partials.len() * 24;
        PARTS_MEMORY / (p.fc.len() * per_entry).max(1)
    });
    let mut parts_held = 0usize;
    let mut heap = BinaryHeap::new();
    heap.push(Node {
        upper: e0.upper,
        mode: mode0,
        b: b0,
        share: e0.share,
        centre_term: e0.centre_term,
        parts: None,
    });
    let floor = 1e-12;
    let mut last_ascent = (evaluations, f64::NEG_INFINITY);
    loop {
        let Some(top_upper) = heap.peek().map(|t| t.upper) else {
            return (
                best.0,
                best.0,
                best.1,
                evaluations,
                SearchStatus::ToleranceReached,
            );
        };
        let within = |upper: f64, best: f64| match target {
            Some(t) => upper <= t || best > refutes(t),
            None => upper - best <= settings.tolerance * best.abs() + floor,
        };
        if within(top_upper, best.0) {
            return (
                top_upper,
                best.0,
                best.1,
                evaluations,
                SearchStatus::ToleranceReached,
            );
        }
        if evaluations >= settings.max_boxes || phase.should_stop() {
            return (
                top_upper,
                best.0,
                best.1,
                evaluations,
                SearchStatus::BudgetExhausted,
            );
        }
        // Pop a batch of the worst boxes and split each (or, for a direction-free
        // box resolved in q, open its direction faces).
        let mut jobs: Vec<Job> = Vec::new();
        while jobs.len() < BATCH {
            let take = heap
                .peek()
                .is_some_and(|t| jobs.is_empty() || !within(t.upper, best.0));
            if !take {
                break;
            }
            let Some(top) = heap.pop() else { break };
            if top.parts.is_some() {
                parts_held -= 1;
            }
            // Splitting q cannot help more once the bound is near its centre term
            // (or, proving a target, once the centre term itself is above it).
            let scale = target.unwrap_or(best.0).abs();
            let resolved = top.mode == Mode::DirectionFree
                && (top.upper - top.centre_term <= 0.25 * settings.tolerance * scale
                    || target.is_some_and(|t| top.centre_term > t));
            let axis = split_coordinate(&top.b, &top.share, &initial_widths);
            match (top.mode, axis) {
                (Mode::DirectionFree, axis) if resolved || axis.is_none() => {
                    for face in 0..n {
                        let mut b = top.b.clone();
                        for (i, x) in b[n..].iter_mut().enumerate() {
                            *x = if i == face {
                                Interval::point(1.0)
                            } else {
                                Interval::new(-1.0, 1.0)
                            };
                        }
                        jobs.push((b, Mode::Face(face), top.upper, top.parts.clone()));
                    }
                }
                (mode, Some(axis)) => {
                    let mid = top.b[axis].mid();
                    for half in [
                        Interval::new(top.b[axis].lo, mid),
                        Interval::new(mid, top.b[axis].hi),
                    ] {
                        let mut b = top.b.clone();
                        b[axis] = half;
                        jobs.push((b, mode, top.upper, top.parts.clone()));
                    }
                }
                (_, None) => {
                    // A point box: its bound is exact up to rounding.
                    if jobs.is_empty() {
                        return (
                            top.upper,
                            best.0,
                            best.1,
                            evaluations,
                            SearchStatus::ToleranceReached,
                        );
                    }
                    if top.parts.is_some() {
                        parts_held += 1;
                    }
                    heap.push(top);
                    break;
                }
            }
        }
        evaluations += jobs.len();
        let done: Vec<(Node, f64, Vec<f64>)> = jobs
            .into_par_iter()
            .map(|(b, mode, parent, cached)| {
                let (e, parts) = box_bound_with(model, q, &b, mode, trig, cached.as_ref());
                let c = centre_state(model, q, mode, trig.is_some(), centre(&b));
                let v = match mode {
                    Mode::DirectionFree => f64::NEG_INFINITY,
                    _ => point_value(model, q, &c[..n], &c[n..]),
                };
                let node = Node {
                    // A sub-box's bound never exceeds its parent's.
                    upper: nan_as_infinite(e.upper).min(parent).min(cap),
                    mode,
                    b,
                    share: e.share,
                    centre_term: e.centre_term,
                    parts,
                };
                (node, v, c)
            })
            .collect();
        for (mut node, v, c) in done {
            if v > best.0 {
                best = (v, c);
            }
            if node.parts.is_some() {
                if parts_held < parts_limit {
                    parts_held += 1;
                } else {
                    node.parts = None;
                }
            }
            heap.push(node);
        }
        if evaluations >= last_ascent.0 + ASCENT_EVERY && best.0 > last_ascent.1 {
            let (p, v) = ascend(&best.1);
            if v > best.0 {
                best = (v, p);
            }
            last_ascent = (evaluations, best.0);
        }
    }
}

/// The state (q, x) a box centre `c` stands for. For k_c on a pencil face (step 10)
/// the coordinates past the joints are z, not a velocity: x is then a unit
/// eigenvector of Σₖ zₖΓₖ(q) for its eigenvalue of largest magnitude, the x that
/// attains max_x |zᵀΓ(x, x)|/‖z‖ there, so the value read at the state is the
/// quantity at a real state (and at least the pencil's value, since
/// ‖Γ(x, x)‖ ≥ |zᵀΓ(x, x)|/‖z‖). Any other box: `c` itself. A non-finite matrix
/// keeps `c` (its point value is then skipped as non-finite anyway).
pub(super) fn centre_state(
    model: &Model,
    q: Quantity,
    mode: Mode,
    pencil: bool,
    c: Vec<f64>,
) -> Vec<f64> {
    let n = model.dof();
    if !(pencil && q == Quantity::Kc && matches!(mode, Mode::Face(_))) {
        return c;
    }
    let gamma = ChristoffelUnfoldingFn.eval::<f64>(model, &c);
    let g = DMatrix::from_fn(n, n, |a, b| {
        (0..n)
            .map(|k| c[n + k] * gamma[k * n * n + a * n + b])
            .sum::<f64>()
    });
    if !g.iter().all(|v| v.is_finite()) {
        return c;
    }
    let sym = (&g + g.transpose()) * 0.5;
    let eig = sym.symmetric_eigen();
    let Some(top) = (0..n).max_by(|&i, &j| {
        eig.eigenvalues[i]
            .abs()
            .total_cmp(&eig.eigenvalues[j].abs())
    }) else {
        return c;
    };
    let mut state = c[..n].to_vec();
    state.extend(eig.eigenvectors.column(top).iter());
    if state.iter().all(|v| v.is_finite()) {
        state
    } else {
        c
    }
}

/// A small deterministic generator (SplitMix64) for the sampled method.
pub(super) struct SplitMix(pub(super) u64);

impl SplitMix {
    pub(super) fn next_unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

pub(super) fn sampled_search(
    model: &Model,
    q: Quantity,
    domain: &[[f64; 2]],
    settings: &BoundsSettings,
    phase: &Phase<'_>,
) -> (f64, Vec<f64>, usize, bool) {
    let n = model.dof();
    let dims = if q.has_direction() { 2 * n } else { n };
    let clamp = |p: &[f64]| -> Vec<f64> {
        p.iter()
            .enumerate()
            .map(|(i, &v)| {
                if i < n {
                    v.clamp(domain[i][0], domain[i][1])
                } else {
                    v
                }
            })
            .collect()
    };
    let eval = |p: &[f64]| -> f64 {
        let p = clamp(p);
        let (pq, px) = p.split_at(n);
        let x: Vec<f64> = if q.has_direction() {
            px.to_vec()
        } else {
            vec![0.0; n]
        };
        point_value(model, q, pq, &x)
    };
    let mut rng = SplitMix(0x6761_696E_7475_6E65);
    let mut top: Vec<(f64, Vec<f64>)> = Vec::new();
    let keep = 6;
    let samples = settings.samples.max(1);
    let mut out_of_time = false;
    let mut evaluations = 0;
    for s in 0..samples {
        // The first point is always evaluated; after that the deadline stops sampling.
        if s > 0 && phase.should_stop() {
            out_of_time = true;
            break;
        }
        evaluations += 1;
        let p: Vec<f64> = (0..dims)
            .map(|i| {
                if i < n {
                    // The first sample is the domain centre, then uniform points.
                    let u = if s == 0 { 0.5 } else { rng.next_unit() };
                    domain[i][0] + u * (domain[i][1] - domain[i][0])
                } else {
                    2.0 * rng.next_unit() - 1.0
                }
            })
            .collect();
        let v = eval(&p);
        if !v.is_finite() {
            continue;
        }
        top.push((v, p));
        top.sort_by(|a, b| b.0.total_cmp(&a.0));
        top.truncate(keep);
    }
    let mut best = top
        .first()
        .cloned()
        .unwrap_or((f64::NEG_INFINITY, vec![0.0; dims]));
    for (_, start) in &top {
        if phase.should_stop() {
            out_of_time = true;
            break;
        }
        let (p, v) = crate::optim::local_maximise(&eval, start, 0.05, 400);
        evaluations += 400;
        if v > best.0 {
            best = (v, p);
        }
    }
    let mut p = clamp(&best.1);
    if !q.has_direction() {
        p.extend(std::iter::repeat_n(0.0, n));
    }
    (best.0, p, evaluations, out_of_time)
}

/// One search on one model: (bound, estimate, point, evaluations, status, payload),
/// in the signed convention of [`point_value`].
pub(super) type SearchRun = (f64, f64, Vec<f64>, usize, SearchStatus, Option<f64>);

pub(super) fn finish(q: Quantity, n: usize, runs: Vec<SearchRun>) -> QuantityBound {
    // Worst over the payload ends (signed: larger is worse).
    let value = runs.iter().map(|r| r.0).fold(f64::NEG_INFINITY, f64::max);
    let best = runs
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .cloned()
        .unwrap_or((0.0, 0.0, vec![0.0; 2 * n], 0, SearchStatus::Sampled, None));
    let status = if runs.iter().any(|r| r.4 == SearchStatus::BudgetExhausted) {
        SearchStatus::BudgetExhausted
    } else {
        best.4
    };
    let evaluations = runs.iter().map(|r| r.3).sum();
    let sign = if q == Quantity::LambdaMin { -1.0 } else { 1.0 };
    let (value, estimate) = (sign * value, sign * best.1);
    let relative_gap = if estimate.abs() > 0.0 {
        (value - estimate).abs() / estimate.abs()
    } else {
        0.0
    };
    let (qv, xv) = best.2.split_at(n);
    let at_x = q.has_direction().then(|| {
        let norm = xv.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
        xv.iter().map(|v| v / norm).collect()
    });
    QuantityBound {
        value,
        estimate,
        relative_gap,
        at_q: qv.to_vec(),
        at_x,
        at_payload: best.5,
        evaluations,
        status,
    }
}
