//! Times the `sound` bounds (5 % tolerance) of 2-, 3- and 6-joint models and prints
//! each quantity's bound, estimate and box count, beside the `sampled` values:
//! `cargo run --release --example model_bounds [time_limit_s]`.
use std::time::Duration;

use gaintune::model::bounds::{BoundsSettings, Method, model_bounds};
use gaintune::model::presets::{Arimoto3dof, Planar2r, stanford_arm_3};
use gaintune::model::urdf::model_from_urdf;
use gaintune::work::WorkLimit;
use nalgebra::Vector3;

fn main() {
    let limit: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(60.0);
    let earth = Vector3::new(0.0, 0.0, -9.81);
    let models = vec![
        (
            "pelican (2)",
            Planar2r::PELICAN.model("pelican").expect("preset"),
        ),
        (
            "kasac_2r (2)",
            Planar2r::KASAC_2R.model("kasac_2r").expect("preset"),
        ),
        ("stanford_arm_3 (3)", stanford_arm_3().expect("preset")),
        (
            "arimoto_3dof example (3)",
            Arimoto3dof::EXAMPLE.model("arimoto_3dof").expect("preset"),
        ),
        (
            "arm3.urdf (3)",
            model_from_urdf(include_str!("../tests/fixtures/arm3.urdf"), None, earth)
                .expect("urdf"),
        ),
        (
            "arm6.urdf (6)",
            model_from_urdf(include_str!("../tests/fixtures/arm6.urdf"), None, earth)
                .expect("urdf"),
        ),
    ];
    let settings = BoundsSettings {
        tolerance: 0.05,
        max_boxes: 10_000_000,
        time_budget: Duration::from_secs_f64(limit),
        ..BoundsSettings::default()
    };
    for (name, m) in models {
        let sampled = model_bounds(
            &[(m.clone(), None)],
            Method::Sampled,
            &settings,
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
            "{name}: sound {:.2} s, sampled {:.3} s",
            sound.elapsed.as_secs_f64(),
            sampled.elapsed.as_secs_f64()
        );
        for (q, s, p) in [
            ("lambda_max", &sound.lambda_max, &sampled.lambda_max),
            ("lambda_min", &sound.lambda_min, &sampled.lambda_min),
            ("k_c", &sound.k_c, &sampled.k_c),
            ("k_g", &sound.k_g, &sampled.k_g),
            ("k_m", &sound.k_m, &sampled.k_m),
        ] {
            println!(
                "    {q:10} sound {:12.6} (estimate {:12.6}, gap {:6.2} %, {:7} boxes, {}), sampled {:12.6}",
                s.value,
                s.estimate,
                100.0 * s.relative_gap,
                s.evaluations,
                s.status.name(),
                p.value
            );
        }
    }
}
