//! Simulation throughput (issue #4): simulated seconds per wall second for the
//! Pelican under Kasac's case-1 gains (RK4 at half its stability limit, DOPRI5 at
//! rtol 1e-8), and the wall time of 1000 five-second verifications of the
//! Kasac-consistent 2R arm; and the cost of DC motors' electrical states (issue #16).
//! `cargo run --release --example sim_throughput`
//! (benches/sim_compare.sh runs it beside the NumPy/SciPy loop).
use std::time::{Duration, Instant};

use gaintune::gains::Saturation;
use gaintune::laws::kasac::SaturatedPidGains;
use gaintune::model::Model;
use gaintune::model::presets::Planar2r;
use gaintune::sim::{Method, RK4_STABILITY, SimProblem, fastest_pole, simulate};

fn problem(model: Model, method: Method, t_final: f64) -> SimProblem {
    SimProblem {
        plant: model.clone(),
        closed_form: None,
        controller_model: model,
        law: std::sync::Arc::new(SaturatedPidGains {
            kp: vec![500.0; 2],
            kp_bar: vec![0.0; 2],
            sigma_p: 0.5,
            saturation: Saturation::new(0.5).expect("s_max"),
            kd: vec![37.4; 2],
            ki: vec![921.4; 2],
        }),
        saturation: Saturation::new(0.5).expect("s_max"),
        q_d: vec![std::f64::consts::FRAC_PI_4, std::f64::consts::FRAC_PI_3],
        q0: vec![0.0; 2],
        tau: 0.01,
        u_max: None,
        viscous: vec![0.0; 2],
        coulomb: vec![0.0; 2],
        bias: Vec::new(),
        motors: None,
        controller_rate: None,
        t_final,
        method,
        samples: 200,
        performance_bound: None,
        alpha: None,
        max_steps: 50_000_000,
        time_limit: Duration::from_secs(600),
        limit: gaintune::work::WorkLimit::none(),
    }
}

fn rate(p: &SimProblem, repeats: u32) -> (f64, usize) {
    // One run first, untimed: the first figure of a process was 20–40 % low
    // (cold caches and clock), which read as a regression that was not there.
    std::hint::black_box(simulate(p).expect("stable"));
    let start = Instant::now();
    let mut steps = 0;
    for _ in 0..repeats {
        steps = simulate(p).expect("stable").integrator.steps;
    }
    let wall = start.elapsed().as_secs_f64() / f64::from(repeats);
    (p.t_final / wall, steps)
}

fn main() {
    let pelican = Planar2r::PELICAN.model("pelican").expect("preset");
    let dopri = Method::Dopri5 {
        rtol: 1e-8,
        atol: 1e-10,
    };
    let dt = 0.5 * RK4_STABILITY / fastest_pole(&problem(pelican.clone(), dopri, 5.0));
    let urdf = gaintune::model::urdf::model_from_urdf(
        include_str!("../tests/fixtures/pelican.urdf"),
        None,
        nalgebra::Vector3::new(9.81, 0.0, 0.0),
    )
    .expect("pelican URDF");
    for (label, model, closed) in [
        ("closed-form", pelican.clone(), Some(Planar2r::PELICAN)),
        ("URDF (ABA)", urdf, None),
    ] {
        for (name, method) in [
            (format!("rk4 dt={dt:.3e}"), Method::Rk4 { dt }),
            ("dopri5 rtol 1e-8".to_string(), dopri),
        ] {
            let mut p = problem(model.clone(), method, 5.0);
            p.closed_form = closed;
            let (r, s) = rate(&p, 5);
            println!("pelican {label} {name}: {r:.1} simulated s per wall s ({s} steps)");
        }
    }
    // DC motors between the controller and the joints (issue #16): R = 2 Ω,
    // K = 0.05 N m/A, N = 50 (ζ = 3.125 N m s/rad), without inductance and with
    // ε = L/R = 1 ms and 0.1 ms, whose electrical pole −1/ε DOPRI5 must follow.
    for (label, eps) in [
        ("no motors", None),
        ("motors, L = 0", Some(0.0)),
        ("motors, ε = 1 ms", Some(1e-3)),
        ("motors, ε = 0.1 ms", Some(1e-4)),
    ] {
        let mut p = problem(pelican.clone(), dopri, 5.0);
        p.closed_form = Some(Planar2r::PELICAN);
        p.motors = eps.map(|e| gaintune::sim::MotorLag {
            back_emf_damping: vec![3.125; 2],
            time_constant: vec![e; 2],
            initial_torque: vec![0.0; 2],
        });
        let (r, s) = rate(&p, 5);
        println!(
            "pelican closed-form dopri5 rtol 1e-8, {label}: {r:.1} simulated s per wall s ({s} steps)"
        );
    }
    let arm = Planar2r::KASAC_2R.model("kasac_2r").expect("preset");
    let mut p = problem(arm, dopri, 5.0);
    p.closed_form = Some(Planar2r::KASAC_2R);
    let start = Instant::now();
    for _ in 0..1000 {
        std::hint::black_box(simulate(&p).expect("runs"));
    }
    println!(
        "1000 five-second verifications of kasac_2r (closed form, dopri5 1e-8): {:.2} s",
        start.elapsed().as_secs_f64()
    );
    // The same on every core, as batch runs its jobs (rayon's pool).
    use rayon::prelude::*;
    let start = Instant::now();
    (0..1000).into_par_iter().for_each(|_| {
        std::hint::black_box(simulate(&p).expect("runs"));
    });
    println!(
        "1000 five-second verifications of kasac_2r on {} threads (rayon): {:.2} s",
        rayon::current_num_threads(),
        start.elapsed().as_secs_f64()
    );
}
