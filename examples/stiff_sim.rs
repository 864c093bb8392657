//! The gravity tuner's candidate run on a 7-joint arm (issue #30): the xArm7 under
//! PID with gravity compensation, 0.3 rad on every joint from [0, 0, 0, 1.5, 0, 1.5, 0],
//! 4 s (the tuner's `settle_within` 3 s + 1 s), u_max [50, 50, 30, 30, 30, 20, 20],
//! timed with DOPRI5 at the tolerance the tuner used before (rtol 1e-6) and with
//! ode23s (rtol 1e-7) the tuner uses now, and the figures the tuner reads from each
//! (index, overshoot, settling, peak torque) side by side.
//! The gains are the ones `gaintune tune` chose for that request (its README-style
//! benchmark in `benches/motion_tune.sh xarm7`): an input here, not a result.
//! `cargo run --release --example stiff_sim`
use std::sync::Arc;
use std::time::{Duration, Instant};

use gaintune::gains::Saturation;
use gaintune::laws::arimoto::{GravityCompensatedGains, Pid};
use gaintune::sim::{Method, SimProblem, simulate};

fn main() {
    let model = gaintune::model::urdf::model_from_urdf(
        include_str!(
            "../tests/fixtures/urdf_corpus/example-robot-data/xarm_description/xarm7.urdf"
        ),
        None,
        nalgebra::Vector3::new(0.0, 0.0, -9.81),
    )
    .expect("xArm7 URDF");
    let gains = GravityCompensatedGains {
        kp: vec![
            86.4347, 79.3919, 85.8658, 48.6380, 86.4347, 56.3471, 13.3519,
        ],
        kd: vec![16.4536, 20.1316, 13.1775, 8.6250, 3.8596, 3.8596, 3.8596],
        ki: vec![4.8165, 4.0787, 5.0029, 2.7539, 5.6833, 3.6125, 0.6533],
    };
    let q0 = vec![0.0, 0.0, 0.0, 1.5, 0.0, 1.5, 0.0];
    let q_d: Vec<f64> = q0.iter().map(|q| q + 0.3).collect();
    let problem = |method| SimProblem {
        plant: model.clone(),
        closed_form: None,
        controller_model: model.clone(),
        law: Arc::new(Pid(gains.clone())),
        saturation: Saturation::new(1.0).expect("s_max"),
        q_d: q_d.clone(),
        q0: q0.clone(),
        tau: 0.01,
        u_max: Some(vec![50.0, 50.0, 30.0, 30.0, 30.0, 20.0, 20.0]),
        viscous: vec![0.0; 7],
        coulomb: vec![0.0; 7],
        bias: Vec::new(),
        motors: None,
        controller_rate: None,
        t_final: 4.0,
        method,
        samples: 200,
        performance_bound: None,
        alpha: None,
        max_steps: 2_000_000,
        time_limit: Duration::from_secs(60),
        limit: gaintune::work::WorkLimit::none(),
    };
    let mut reports = Vec::new();
    for (name, method, repeats) in [
        (
            "dopri5 rtol 1e-6",
            Method::Dopri5 {
                rtol: 1e-6,
                atol: 1e-8,
            },
            5,
        ),
        (
            "ode23s rtol 1e-7",
            Method::Rosenbrock23 {
                rtol: 1e-7,
                atol: 1e-9,
            },
            50,
        ),
    ] {
        let p = problem(method);
        std::hint::black_box(simulate(&p).expect("runs"));
        let start = Instant::now();
        let mut report = None;
        for _ in 0..repeats {
            report = Some(simulate(&p).expect("runs"));
        }
        let ms = start.elapsed().as_secs_f64() * 1e3 / f64::from(repeats);
        let r = report.expect("a run");
        println!(
            "xarm7 4 s, {name}: {ms:.1} ms per run ({} steps, {} rejected, {} evaluations; fastest pole {:.0} 1/s)",
            r.integrator.steps,
            r.integrator.rejected_steps,
            r.integrator.evaluations,
            r.integrator.fastest_pole
        );
        reports.push(r);
    }
    let (a, b) = (&reports[0].metrics, &reports[1].metrics);
    let rel = |x: f64, y: f64| (x - y).abs() / x.abs().max(1e-12);
    let worst = |x: &[f64], y: &[f64]| {
        x.iter()
            .zip(y)
            .map(|(p, q)| rel(*p, *q))
            .fold(0.0, f64::max)
    };
    let settle = |m: &gaintune::sim::Metrics| -> Vec<f64> {
        m.settling_time
            .iter()
            .map(|t| t.unwrap_or(f64::NAN))
            .collect()
    };
    println!(
        "relative differences, ode23s vs dopri5: index {:.1e}, overshoot {:.1e}, settling {:.1e}, peak torque {:.1e}",
        rel(a.index, b.index),
        worst(&a.overshoot, &b.overshoot),
        worst(&settle(a), &settle(b)),
        worst(&a.peak_torque, &b.peak_torque),
    );
}
