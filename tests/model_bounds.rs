//! Bounds from models: the Pelican's published numbers, soundness of `sound` bounds
//! against dense sampling on every preset and fixture URDF, payload ranges, and the
//! interval enclosure the sound method rests on.

use gaintune::model::Model;
use gaintune::model::bounds::{
    BoundsDomain, BoundsSettings, Method, ModelBounds, SearchStatus, joint_domain, model_bounds,
    quantities_at,
};
use gaintune::model::dynamics::{gravity_torque, mass_matrix, rnea_generic};
use gaintune::model::presets::{Arimoto3dof, Planar2r, stanford_arm_3};
use gaintune::model::scalar::Interval;
use gaintune::model::urdf::model_from_urdf;
use gaintune::work::WorkLimit;
use nalgebra::Vector3;
use proptest::prelude::*;

fn bounds(model: &Model, method: Method, settings: &BoundsSettings) -> ModelBounds {
    model_bounds(
        &[(model.clone(), None)],
        method,
        settings,
        &WorkLimit::none(),
        1.0,
    )
    .expect("bounds")
}

/// shared/reference/README.md, "Pelican": λ_max{M} = 0.36143, λ_min{M} = 0.01090
/// (both at q₂ = 0), tight k_c = sup‖C(q,x)x‖ = 0.02003, tight k_g = sup‖∂g/∂q‖₂ = 11.986.
const PELICAN_REFERENCE: [f64; 4] = [0.36143, 0.01090, 0.02003, 11.986];

#[test]
fn pelican_sampled_bounds_match_the_reference_notes() {
    let m = Planar2r::PELICAN.model("pelican").expect("preset");
    let b = bounds(&m, Method::Sampled, &BoundsSettings::default());
    let got = [
        b.lambda_max.value,
        b.lambda_min.value,
        b.k_c.value,
        b.k_g.value,
    ];
    for (g, r) in got.iter().zip(PELICAN_REFERENCE) {
        // The reference values carry 5 significant digits.
        assert!(
            (g - r).abs() / r < 1e-4 + 5e-6 / r,
            "sampled {g} vs reference {r}"
        );
    }
    assert_eq!(b.lambda_max.status, SearchStatus::Sampled);
}

#[test]
fn pelican_sound_bounds_enclose_the_reference_within_tolerance() {
    let m = Planar2r::PELICAN.model("pelican").expect("preset");
    let settings = BoundsSettings {
        tolerance: 0.05,
        ..BoundsSettings::default()
    };
    let b = bounds(&m, Method::Sound, &settings);
    let [lmax, lmin, kc, kg] = PELICAN_REFERENCE;
    let half_digit = |r: f64| r * (1.0 + 1e-4);
    for (name, q, r) in [
        ("lambda_max", &b.lambda_max, lmax),
        ("k_c", &b.k_c, kc),
        ("k_g", &b.k_g, kg),
    ] {
        assert_eq!(q.status, SearchStatus::ToleranceReached, "{name}");
        assert!(
            q.value >= r * (1.0 - 1e-4),
            "{name}: sound {} below the true {r}",
            q.value
        );
        assert!(
            q.value <= half_digit(r) * 1.05,
            "{name}: sound {} not within 5 % of {r}",
            q.value
        );
    }
    assert!(
        b.lambda_min.value <= half_digit(lmin),
        "λ_min sound {} above {lmin}",
        b.lambda_min.value
    );
    assert!(
        b.lambda_min.value >= lmin * (1.0 - 1e-4) * 0.95,
        "λ_min not within 5 %"
    );
    assert!(b.lambda_min.value > 0.0);
}

#[test]
fn kasac_2r_sound_bounds_cover_its_constants() {
    // Reference notes: λ_max{M} = 1.33; tight k_c = 0.2878, k_g = 38.66 (below Kasac's
    // entry-wise 0.7 and 75.46, so gains tuned on those are certified for this arm).
    let m = Planar2r::KASAC_2R.model("kasac_2r").expect("preset");
    let b = bounds(&m, Method::Sound, &BoundsSettings::default());
    assert!(b.lambda_max.value >= 1.33 * (1.0 - 1e-4) && b.lambda_max.value <= 1.33 * 1.06);
    assert!(b.k_c.value >= 0.2878 * (1.0 - 2e-4) && b.k_c.value < 0.7);
    assert!(b.k_g.value >= 38.66 * (1.0 - 2e-4) && b.k_g.value < 75.46);
}

fn halton(index: usize, base: usize) -> f64 {
    let (mut f, mut r, mut i) = (1.0, 0.0, index);
    while i > 0 {
        f /= base as f64;
        r += f * (i % base) as f64;
        i /= base;
    }
    r
}

/// Dense quasi-random states (q in the domain, x on the sphere) and the sampled
/// method's local ascents never beat a sound bound.
fn assert_sound(model: &Model, b: &ModelBounds, samples: usize) {
    let worst = worst_excess(model, b, samples);
    assert!(
        worst <= 1e-12,
        "{}: a state beats a sound bound by {worst:e} (relative)",
        model.name
    );
}

/// The largest relative amount by which a state (dense quasi-random points, then the
/// sampled method's local ascents) beats a bound of `b`: ≤ 0 when none does.
fn worst_excess(model: &Model, b: &ModelBounds, samples: usize) -> f64 {
    let domain = joint_domain(model, BoundsDomain::JointLimits).expect("domain");
    let n = model.dof();
    let primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47];
    let excess = |v: f64, bound: f64| (v - bound) / bound.abs().max(1e-300);
    let mut worst = f64::NEG_INFINITY;
    for s in 1..=samples {
        let q: Vec<f64> = (0..n)
            .map(|i| domain[i][0] + halton(s, primes[i]) * (domain[i][1] - domain[i][0]))
            .collect();
        let x: Vec<f64> = (0..n)
            .map(|i| 2.0 * halton(s, primes[n + i]) - 1.0)
            .collect();
        let [lmax, lmin, kc, kg, km] = quantities_at(model, &q, &x);
        worst = worst
            .max(excess(lmax, b.lambda_max.value))
            .max(excess(-lmin, -b.lambda_min.value))
            .max(excess(kc, b.k_c.value))
            .max(excess(kg, b.k_g.value))
            .max(excess(km, b.k_m.value));
    }
    let sampled = bounds(
        model,
        Method::Sampled,
        &BoundsSettings {
            samples: 300,
            ..Default::default()
        },
    );
    for (s, v) in [
        (sampled.lambda_max.value, b.lambda_max.value),
        (-sampled.lambda_min.value, -b.lambda_min.value),
        (sampled.k_c.value, b.k_c.value),
        (sampled.k_g.value, b.k_g.value),
        (sampled.k_m.value, b.k_m.value),
    ] {
        worst = worst.max(excess(s, v));
    }
    worst
}

#[test]
fn a_three_per_cent_under_estimate_is_caught() {
    // The mutation check of the soundness test: Pelican bounds proved to 0.1 %, then
    // each lowered by 3 % (λ_min raised), must be beaten by some state.
    let m = Planar2r::PELICAN.model("pelican").expect("preset");
    let b = bounds(
        &m,
        Method::Sound,
        &BoundsSettings {
            tolerance: 1e-3,
            ..Default::default()
        },
    );
    assert!(
        worst_excess(&m, &b, 400) <= 1e-12,
        "the tight bounds are sound"
    );
    for k in 0..5 {
        let mut low = b.clone();
        let q = [
            &mut low.lambda_max,
            &mut low.lambda_min,
            &mut low.k_c,
            &mut low.k_g,
            &mut low.k_m,
        ];
        let f = if k == 1 { 1.03 } else { 0.97 };
        q.into_iter().nth(k).expect("five").value *= f;
        assert!(
            worst_excess(&m, &low, 400) > 0.01,
            "quantity {k}: a 3 % under-estimate went unnoticed"
        );
    }
}

#[test]
fn no_sampled_state_beats_a_sound_bound_on_any_preset_or_fixture() {
    let arm3 = model_from_urdf(
        include_str!("fixtures/arm3.urdf"),
        None,
        Vector3::new(0.0, 0.0, -9.81),
    )
    .expect("arm3");
    let arm6 = model_from_urdf(
        include_str!("fixtures/arm6.urdf"),
        None,
        Vector3::new(0.0, 0.0, -9.81),
    )
    .expect("arm6");
    let ur5 = model_from_urdf(
        include_str!("fixtures/ur5.urdf"),
        Some("tool0"),
        Vector3::new(0.0, 0.0, -9.81),
    )
    .expect("ur5");
    let panda = model_from_urdf(
        include_str!("fixtures/panda.urdf"),
        Some("panda_link8"),
        Vector3::new(0.0, 0.0, -9.81),
    )
    .expect("panda");
    let models = [
        (Planar2r::PELICAN.model("pelican").expect("preset"), 400),
        (Planar2r::KASAC_2R.model("kasac_2r").expect("preset"), 400),
        (stanford_arm_3().expect("preset"), 60),
        (
            Arimoto3dof::EXAMPLE.model("arimoto_3dof").expect("preset"),
            60,
        ),
        (arm3, 60),
        (arm6, 8),
        (ur5, 8),
        (panda, 8),
    ];
    for (m, boxes) in models {
        // A small box budget: the bound is looser but must still be sound.
        let settings = BoundsSettings {
            max_boxes: boxes,
            ..Default::default()
        };
        let b = bounds(&m, Method::Sound, &settings);
        assert_sound(&m, &b, 400);
    }
}

#[test]
fn a_payload_range_is_bounded_as_a_whole() {
    let m = Planar2r::PELICAN.model("pelican").expect("preset");
    let ends = [
        (m.with_payload(0.0).expect("payload"), Some(0.0)),
        (m.with_payload(2.0).expect("payload"), Some(2.0)),
    ];
    let settings = BoundsSettings {
        max_boxes: 300,
        ..Default::default()
    };
    let b = model_bounds(&ends, Method::Sound, &settings, &WorkLimit::none(), 1.0).expect("bounds");
    for mass in [0.0, 0.5, 1.0, 1.7, 2.0] {
        let loaded = m.with_payload(mass).expect("payload");
        assert_sound(&loaded, &b, 100);
    }
    // A heavier tip raises λ_max: the range's bound exceeds the bare arm's value.
    let bare = bounds(&m, Method::Sampled, &BoundsSettings::default());
    assert!(b.lambda_max.estimate > bare.lambda_max.value);
    assert_eq!(b.lambda_max.at_payload, Some(2.0));
}

#[test]
fn arimoto_preset_reproduces_the_printed_inertia_and_potential() {
    // Arimoto & Miyazaki Sec. 1: R(θ) entries r11, r22, r23, r33 and P(θ) (2), with
    // the first coefficient of P read as (m2 s2 + m3 l2) (see the preset's docs).
    let p = Arimoto3dof::EXAMPLE;
    let m = p.model("arimoto_3dof").expect("preset");
    for th in [[0.3_f64, 0.7, -1.1], [-2.0, 1.9, 0.4], [1.0, -0.5, 2.5]] {
        let (s2, s23) = (th[1].sin(), (th[1] + th[2]).sin());
        let (c2, c23) = (th[1].cos(), (th[1] + th[2]).cos());
        let r11 = p.i1z
            + p.m2 * (p.s2 * s2).powi(2)
            + p.m3 * (p.l2 * s2 + p.s3 * s23).powi(2)
            + p.i2[1] * s2 * s2
            + p.i3[1] * s23 * s23
            + p.i2[2] * c2 * c2
            + p.i3[2] * c23 * c23;
        let r33 = p.m3 * p.s3 * p.s3 + p.i3[0];
        let r23 = r33 + p.m3 * p.l2 * p.s3 * th[2].cos();
        let r22 = p.m2 * p.s2 * p.s2
            + p.m3 * p.l2 * p.l2
            + p.i2[0]
            + r33
            + 2.0 * p.m3 * p.l2 * p.s3 * th[2].cos();
        let mm = mass_matrix(&m, &th);
        let expected = [[r11, 0.0, 0.0], [0.0, r22, r23], [0.0, r23, r33]];
        for i in 0..3 {
            for j in 0..3 {
                assert!(
                    (mm[(i, j)] - expected[i][j]).abs() < 1e-12,
                    "R[{i}][{j}] at {th:?}"
                );
            }
        }
        // g = ∂P/∂θ with P = (m2 s2 + m3 l2) g cos θ2 + m3 s3 g cos(θ2 + θ3).
        let a = (p.m2 * p.s2 + p.m3 * p.l2) * p.g;
        let b = p.m3 * p.s3 * p.g;
        let g = gravity_torque(&m, &th);
        let expected_g = [0.0, -a * s2 - b * s23, -b * s23];
        for i in 0..3 {
            assert!((g[i] - expected_g[i]).abs() < 1e-12, "g[{i}] at {th:?}");
        }
    }
}

fn random_chain() -> impl Strategy<Value = Model> {
    use gaintune::model::{Inertial, Joint, JointKind, Placement};
    let joint = (
        prop::array::uniform3(-0.5..0.5f64),
        prop::array::uniform3(-1.0..1.0f64),
        prop::array::uniform3(-1.0..1.0f64),
        0.1..5.0f64,
        prop::array::uniform3(-0.3..0.3f64),
        prop::bool::ANY,
    );
    prop::collection::vec(joint, 1..5).prop_map(|js| {
        let joints = js
            .into_iter()
            .enumerate()
            .map(|(i, (xyz, rpy, axis, mass, com, prismatic))| Joint {
                name: format!("j{i}"),
                kind: if prismatic {
                    JointKind::Prismatic
                } else {
                    JointKind::Revolute
                },
                parent: i.checked_sub(1),
                origin: Placement::from_xyz_rpy(xyz, rpy),
                axis: Vector3::from(axis) + Vector3::new(0.0, 0.0, 1.5),
                limits: Some([-1.0, 1.0]),
                body: Inertial {
                    mass,
                    com: Vector3::from(com),
                    inertia: nalgebra::Matrix3::from_diagonal(&Vector3::new(0.02, 0.03, 0.04))
                        * mass,
                },
            })
            .collect();
        Model::new("random", joints, Vector3::new(0.0, 0.0, -9.81)).expect("valid")
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// The foundation of `sound`: RNEA in interval arithmetic over a box contains RNEA
    /// in f64 at every point of the box.
    #[test]
    fn interval_rnea_encloses_point_rnea(
        model in random_chain(),
        centre in prop::collection::vec(-0.8..0.8f64, 4),
        vel in prop::collection::vec(-1.0..1.0f64, 4),
        acc in prop::collection::vec(-1.0..1.0f64, 4),
        width in 0.0..0.4f64,
        t in prop::collection::vec(0.0..1.0f64, 12),
    ) {
        let n = model.dof();
        let boxed = |c: &[f64], w: f64| -> Vec<Interval> { c[..n].iter().map(|&x| Interval::new(x - w, x + w)).collect() };
        let (qb, vb, ab) = (boxed(&centre, width), boxed(&vel, width), boxed(&acc, width));
        let enclosure = rnea_generic(&model, &qb, &vb, &ab, true);
        let pick = |b: &[Interval], k: usize| -> Vec<f64> { b.iter().enumerate().map(|(i, iv)| iv.lo + t[(k * 4 + i) % 12] * (iv.hi - iv.lo)).collect() };
        let (q, v, a) = (pick(&qb, 0), pick(&vb, 1), pick(&ab, 2));
        let point = rnea_generic(&model, &q, &v, &a, true);
        for (e, p) in enclosure.iter().zip(&point) {
            prop_assert!(e.lo <= *p && *p <= e.hi, "{p} not in [{}, {}]", e.lo, e.hi);
        }
    }
}

#[test]
fn the_time_budget_also_stops_sampling() {
    let arm6 = model_from_urdf(
        include_str!("fixtures/arm6.urdf"),
        None,
        Vector3::new(0.0, 0.0, -9.81),
    )
    .expect("arm6");
    let settings = BoundsSettings {
        time_budget: Some(std::time::Duration::from_millis(20)),
        samples: 1_000_000,
        ..Default::default()
    };
    let b = bounds(&arm6, Method::Sampled, &settings);
    assert_eq!(b.k_m.status, SearchStatus::BudgetExhausted);
    assert!(b.k_m.evaluations < 1_000_000);
    assert!(b.k_m.value.is_finite() && b.k_m.value > 0.0);
}

/// Issue #11, reuse: the cache keeps only complete results (a search the request cut
/// short is sound but looser), answers a repeat exactly, and the model hash changes
/// with anything the bounds depend on.
#[test]
fn the_bounds_cache_keeps_what_was_proved_and_the_hash_tracks_the_model() {
    use gaintune::robot::{BoundsCache, RawModelFields, model_robot};
    use gaintune::work::WorkLimit;
    use std::sync::Arc;
    let robot = |payload: Option<f64>, domain: Option<&str>| {
        let mut fields = RawModelFields {
            preset: Some("pelican"),
            ..RawModelFields::default()
        };
        let payload_json = payload.map(|m| serde_json::json!({"mass": m}));
        let options_json = domain.map(|d| serde_json::json!({"domain": d}));
        let payload_raw = payload_json.map(|v| serde_json::from_value(v).expect("payload"));
        let options_raw = options_json.map(|v| serde_json::from_value(v).expect("options"));
        fields.payload = payload_raw.as_ref();
        fields.bounds_options = options_raw.as_ref();
        model_robot(&fields).expect("robot")
    };
    let base = robot(None, None);
    assert_eq!(base.model_hash(), robot(None, None).model_hash());
    assert_ne!(base.model_hash(), robot(Some(1.0), None).model_hash());
    assert_ne!(
        base.model_hash(),
        robot(None, Some("joint_limits")).model_hash()
    );

    let cache = Arc::new(BoundsCache::new(4));
    // A cancelled search may have proved next to nothing: never kept.
    let flag = gaintune::work::Cancel::new();
    flag.cancel();
    let cancelled = WorkLimit::none()
        .cancelled_by(flag)
        .with_cache(cache.clone());
    let (_, d, hit) = base.bounds_cached(&cancelled, 1.0).expect("bounds");
    assert!(!hit);
    assert!(d.clock_cut.is_some(), "{:?}", d.cut);
    assert!(cache.is_empty(), "a cancelled search must not be cached");
    // One the work limit cut is sound, only looser: kept (issue #28), and it says
    // that a clock shaped it.
    let other = robot(Some(1.0), None);
    let cut = WorkLimit::within(std::time::Duration::from_micros(1)).with_cache(cache.clone());
    std::thread::sleep(std::time::Duration::from_millis(2));
    let (_, cut_detail, hit) = other.bounds_cached(&cut, 1.0).expect("bounds");
    assert!(!hit);
    assert!(cut_detail.clock_cut.is_some());
    assert_eq!(cache.len(), 1, "a search the work limit cut is cached");
    // It answers a request with no more time than it had...
    let same = WorkLimit::within(std::time::Duration::from_micros(1)).with_cache(cache.clone());
    assert!(!same.clock_stopped());
    let (_, again, hit) = other.bounds_cached(&same, 1.0).expect("bounds");
    assert!(hit);
    assert_eq!(again.clock_cut, cut_detail.clock_cut);
    // Review of issue #28 (F3): using what a clock cut is a clock's answer too, so
    // the request's answer is not kept for repeats (a motion box's earlier round
    // would otherwise pass it on with no clock_cut of its own).
    assert!(same.clock_stopped());
    // ...but one with all the time it needs recomputes, and replaces the entry.
    let unlimited = WorkLimit::none().with_cache(cache.clone());
    let (_, fresh, hit) = other.bounds_cached(&unlimited, 1.0).expect("bounds");
    assert!(!hit);
    assert!(fresh.clock_cut.is_none());
    let (_, again, hit) = other.bounds_cached(&unlimited, 1.0).expect("bounds");
    assert!(hit);
    assert_eq!(again, fresh);
    assert_eq!(cache.len(), 1);
    let whole = WorkLimit::none().with_cache(cache.clone());
    let (b1, d1, hit) = base.bounds_cached(&whole, 1.0).expect("bounds");
    assert!(!hit);
    assert!(d1.clock_cut.is_none());
    assert_eq!(cache.len(), 2);
    let (b2, d2, hit) = base.bounds_cached(&whole, 1.0).expect("bounds");
    assert!(hit);
    assert_eq!((b1, d1), (b2, d2));
    assert_eq!((cache.hits(), cache.misses()), (3, 4));
}
