//! Times the `sound` bounds of the presets, the fixture arms and the real arms (UR5,
//! Panda) and prints, per arm and per quantity, the time, the sound bound, the best
//! state found (the sound search's own estimate, or the `sampled` method with many
//! points and local ascent, whichever is worse) and their ratio:
//!
//! `cargo run --release --example model_bounds [time_limit_s] [tolerance] [arm ...]`
//!
//! `time_limit_s` is the whole budget of one arm's five sound searches (default 30);
//! `tolerance` the relative stop gap (default 0.1); arms are any of `pelican`,
//! `kasac_2r`, `stanford_arm_3`, `arimoto_3dof`, `arm3`, `arm6`, `ur5`, `panda`, or
//! `small` (the first six); default `arm6 ur5 panda`.
//!
//! `cargo run --release --example model_bounds compare [arm ...]` compares the box
//! bounds of the interval CRBA and of the trigonometric forms on random boxes.
use std::time::Duration;

use gaintune::model::Model;
use gaintune::model::bounds::{BoundsSettings, Method, compare_enclosures, model_bounds};
use gaintune::model::presets::{Arimoto3dof, Planar2r, stanford_arm_3};
use gaintune::model::urdf::model_from_urdf;
use gaintune::work::WorkLimit;
use nalgebra::Vector3;

fn arm(name: &str) -> Option<Model> {
    let earth = Vector3::new(0.0, 0.0, -9.81);
    let urdf = |text: &str, tip: Option<&str>| model_from_urdf(text, tip, earth).ok();
    match name {
        "pelican" => Planar2r::PELICAN.model("pelican").ok(),
        "kasac_2r" => Planar2r::KASAC_2R.model("kasac_2r").ok(),
        "stanford_arm_3" => stanford_arm_3().ok(),
        "arimoto_3dof" => Arimoto3dof::EXAMPLE.model("arimoto_3dof").ok(),
        "arm3" => urdf(include_str!("../tests/fixtures/arm3.urdf"), None),
        "arm6" => urdf(include_str!("../tests/fixtures/arm6.urdf"), None),
        "ur5" => urdf(include_str!("../tests/fixtures/ur5.urdf"), Some("tool0")),
        "panda" => urdf(
            include_str!("../tests/fixtures/panda.urdf"),
            Some("panda_link8"),
        ),
        _ => None,
    }
}

/// `compare [arm]`: the box bounds of λ_max, λ_min and k_g by the interval CRBA and
/// by the trigonometric form on random boxes of widths 2π, 1 and 0.3 rad.
fn compare(name: &str) {
    let Some(m) = arm(name) else {
        println!("{name}: unknown arm");
        return;
    };
    println!(
        "{name}: box bounds, interval CRBA vs trigonometric form (5 random boxes per width, 2000 samples each)"
    );
    println!(
        "    {:6} {:10} {:>12} {:>12} {:>12} {:>9} {:>9}",
        "width", "quantity", "crba", "trig", "sampled", "w crba", "w trig"
    );
    let mut seed = 0x1234_5678_u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for width in [std::f64::consts::TAU, 1.0, 0.3] {
        for _ in 0..5 {
            let b: Vec<[f64; 2]> = (0..m.dof())
                .map(|_| {
                    let c = if width >= 6.0 {
                        0.0
                    } else {
                        -3.0 + 6.0 * next()
                    };
                    [c - width / 2.0, c + width / 2.0]
                })
                .collect();
            for r in compare_enclosures(&m, &b, 2000) {
                println!(
                    "    {:6.2} {:10} {:12.5} {:>12} {:12.5} {:9.2} {:>9}",
                    width,
                    r.quantity,
                    r.crba,
                    r.trig.map_or("-".into(), |v| format!("{v:.5}")),
                    r.sampled,
                    r.entry_widths.0,
                    r.entry_widths.1.map_or("-".into(), |v| format!("{v:.2}")),
                );
            }
            if width >= 6.0 {
                break;
            }
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().is_some_and(|a| a == "compare") {
        for name in args.iter().skip(1) {
            compare(name);
        }
        return;
    }
    let limit: f64 = args.first().and_then(|s| s.parse().ok()).unwrap_or(30.0);
    let tolerance: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0.1);
    let mut names: Vec<String> = args.iter().skip(2).cloned().collect();
    if names.is_empty() {
        names = ["arm6", "ur5", "panda"].map(String::from).to_vec();
    }
    if names.iter().any(|n| n == "small") {
        names = [
            "pelican",
            "kasac_2r",
            "stanford_arm_3",
            "arimoto_3dof",
            "arm3",
        ]
        .map(String::from)
        .to_vec();
    }
    let settings = BoundsSettings {
        tolerance,
        max_boxes: 100_000_000,
        time_budget: Some(Duration::from_secs_f64(limit)),
        ..BoundsSettings::default()
    };
    println!("budget {limit} s per arm, tolerance {tolerance}");
    for name in names {
        let Some(m) = arm(&name) else {
            println!("{name}: unknown arm");
            continue;
        };
        let sampled = model_bounds(
            &[(m.clone(), None)],
            Method::Sampled,
            &BoundsSettings {
                samples: 40_000,
                time_budget: Some(Duration::from_secs(600)),
                ..settings
            },
            &WorkLimit::none(),
            1.0,
        )
        .expect("bounds");
        let sound = model_bounds(
            &[(m.clone(), None)],
            Method::Sound,
            &settings,
            &WorkLimit::none(),
            1.0,
        )
        .expect("bounds");
        println!(
            "{name} ({} joints): sound {:.2} s in all, sampled {:.2} s",
            m.dof(),
            sound.elapsed.as_secs_f64(),
            sampled.elapsed.as_secs_f64()
        );
        println!(
            "    {:10} {:>8} {:>12} {:>12} {:>8} {:>10}  status",
            "quantity", "time s", "sound", "best state", "ratio", "boxes"
        );
        for (i, (q, s, p)) in [
            ("lambda_max", &sound.lambda_max, &sampled.lambda_max),
            ("lambda_min", &sound.lambda_min, &sampled.lambda_min),
            ("k_c", &sound.k_c, &sampled.k_c),
            ("k_g", &sound.k_g, &sampled.k_g),
            ("k_m", &sound.k_m, &sampled.k_m),
        ]
        .into_iter()
        .enumerate()
        {
            // The best state: the largest point value found (the smallest for λ_min).
            let best = if i == 1 {
                s.estimate.min(p.value)
            } else {
                s.estimate.max(p.value)
            };
            let ratio = if i == 1 {
                best / s.value
            } else {
                s.value / best
            };
            println!(
                "    {q:10} {:8.2} {:12.6} {:12.6} {:8.4} {:10}  {}",
                sound.quantity_elapsed[i].as_secs_f64(),
                s.value,
                best,
                ratio,
                s.evaluations,
                s.status.name(),
            );
        }
    }
}
