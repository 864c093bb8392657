//! Bestaoui's Sec. 6 study on the Stanford arm's first three joints (the
//! `stanford_arm_3` preset), or on a user-supplied arm (the paper's MA23 has no
//! published parameters: give its URDF), every case as a table.
//!
//! Run: `cargo run --release --example bestaoui_study`, or
//! `cargo run --release --example bestaoui_study -- ARM.urdf TIP_LINK` (the third
//! body's mass is the one varied, nominal 4 kg, as in the paper).

use gaintune::laws::bestaoui::Variant;
use gaintune::laws::bestaoui::study::{Study, paper_cases};
use gaintune::model::presets::stanford_arm_3;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let loaded = match args.as_slice() {
        [] => stanford_arm_3().map_err(|e| e.to_string()),
        [path, tip] => std::fs::read_to_string(path)
            .map_err(|e| format!("{path}: {e}"))
            .and_then(|text| {
                gaintune::model::urdf::model_from_urdf(
                    &text,
                    Some(tip),
                    nalgebra::Vector3::new(0.0, 0.0, -9.81),
                )
                .map_err(|e| e.to_string())
            }),
        _ => Err("usage: bestaoui_study [ARM.urdf TIP_LINK]".into()),
    };
    let model = match loaded {
        Ok(m) if m.dof() == 3 => m,
        Ok(m) => {
            eprintln!(
                "the study needs 3 joints (the paper's first three axes); this chain has {}",
                m.dof()
            );
            std::process::exit(2);
        }
        Err(e) => {
            eprintln!("the arm did not load: {e}");
            std::process::exit(2);
        }
    };
    let study = Study::default();
    let t_f = study
        .motion()
        .map(|m| gaintune::sim::reference::Reference::arrival(&m));
    println!(
        "{} (3 joints), (0,0,0.5) -> (1,1,1.0) (the paper's motion, joint 3 shifted into its travel), qdot_max 5, qddot_max 7.5, t_f = {:.4} s, p = {}, RK4 dt = {} s, nominal m3 = {} kg",
        model.name,
        t_f.unwrap_or(f64::NAN),
        study.pole,
        study.dt,
        study.nominal_mass
    );
    match study.interpolation_error(&model, 400) {
        Ok(e) => println!(
            "linear law (17)-(19) vs the nominal A_ii along the motion: largest relative error {}",
            e.iter()
                .map(|x| format!("{:.2} %", 100.0 * x))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        Err(e) => println!("interpolation error not computed: {e}"),
    }
    println!(
        "{:>6} {:>8} {:>4} {:>10} {:>14} {:>14} {:>14} {:>12} {:>10}",
        "m3 kg",
        "Delta s",
        "law",
        "status",
        "max |e| joint",
        "max |e| tip m",
        "final |e|",
        "int |e|^2",
        "overshoot"
    );
    let started = std::time::Instant::now();
    let mut steps = 0usize;
    let cases = paper_cases();
    for case in cases.iter().copied() {
        match study.run(&model, case) {
            Ok(r) => println!(
                "{:>6} {:>8} {:>4} {:>10} {:>14.4e} {:>14.4e} {:>14.4e} {:>12.4e} {:>10.2e}",
                r.plant_mass,
                r.delta,
                match r.variant {
                    Variant::Pd => "PD",
                    Variant::Pid => "PID",
                },
                format!("{:?}", r.status),
                r.max_joint_error,
                r.max_cartesian_error,
                r.final_joint_error,
                r.integral_squared_error,
                r.overshoot
            ),
            Err(e) => println!("{case:?}: {e}"),
        }
        steps += study.steps();
    }
    let wall = started.elapsed().as_secs_f64();
    println!(
        "the {} cases: {:.3} s wall, {} RK4 steps, {:.0} steps/s (each step: 4 ABA evaluations of the 3-joint arm, the reference and the held terms)",
        cases.len(),
        wall,
        steps,
        steps as f64 / wall
    );
    // The pole's trade-off (the paper's Figs. 24-27: PID, Delta = 0.025 s, m3 = 2 kg).
    let case = gaintune::laws::bestaoui::study::Case {
        variant: Variant::Pid,
        delta: 0.025,
        plant_mass: 2.0,
    };
    match study.tune_pole(&model, case, -80.0, -10.0, 15) {
        Ok(Some(t)) => {
            println!("pole tuning (PID, Delta 0.025 s, m3 2 kg): cost = RMS|e| + oscillation");
            println!(
                "{:>8} {:>12} {:>12} {:>12}",
                "p", "cost", "RMS |e|", "oscillation"
            );
            for p in &t.curve {
                println!(
                    "{:>8.2} {:>12.4e} {:>12.4e} {:>12.4e}",
                    p.pole, p.cost, p.rms_error, p.oscillation
                );
            }
            println!(
                "best p = {:.3} (cost {:.4e}; Brent {} iterations, converged {})",
                t.best.pole, t.best.cost, t.brent_iterations, t.brent_converged
            );
        }
        Ok(None) => println!("pole tuning: empty range"),
        Err(e) => println!("pole tuning failed: {e}"),
    }
}
