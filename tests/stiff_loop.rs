//! The gravity tuner's candidate runs are integrated by ode23s (issue #30): on the
//! xArm7, whose wrists under their K_D put a pole near −2.8e4 1/s, it gives the
//! figures the tuner reads (index, overshoot, settling, peak torque) as DOPRI5 at a
//! tight tolerance does, in a fraction of the steps. The gains are the ones
//! `gaintune tune` chose for `benches/motion_tune.sh xarm7`'s request (inputs).

use std::sync::Arc;
use std::time::Duration;

use gaintune::gains::Saturation;
use gaintune::laws::arimoto::{GravityCompensatedGains, Pid};
use gaintune::sim::{Method, SimProblem, SimulationReport, Status, simulate};

fn xarm7(method: Method) -> SimulationReport {
    xarm7_limited(method, 1.0)
}

/// The same run with u_max scaled by `scale`.
fn xarm7_limited(method: Method, scale: f64) -> SimulationReport {
    let model = gaintune::model::urdf::model_from_urdf(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/fixtures/urdf_corpus/example-robot-data/xarm_description/xarm7.urdf"
        ))
        .expect("fixture"),
        None,
        nalgebra::Vector3::new(0.0, 0.0, -9.81),
    )
    .expect("xArm7 URDF");
    let q0 = vec![0.0, 0.0, 0.0, 1.5, 0.0, 1.5, 0.0];
    let q_d = q0.iter().map(|q| q + 0.3).collect();
    let p = SimProblem {
        plant: model.clone(),
        closed_form: None,
        controller_model: model,
        law: Arc::new(Pid(GravityCompensatedGains {
            kp: vec![
                86.4347, 79.3919, 85.8658, 48.6380, 86.4347, 56.3471, 13.3519,
            ],
            kd: vec![16.4536, 20.1316, 13.1775, 8.6250, 3.8596, 3.8596, 3.8596],
            ki: vec![4.8165, 4.0787, 5.0029, 2.7539, 5.6833, 3.6125, 0.6533],
        })),
        saturation: Saturation::new(1.0).expect("s_max"),
        q_d,
        q0,
        tau: 0.01,
        u_max: Some(
            [50.0, 50.0, 30.0, 30.0, 30.0, 20.0, 20.0]
                .iter()
                .map(|u| u * scale)
                .collect(),
        ),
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
        time_limit: Duration::from_secs(120),
        limit: gaintune::work::WorkLimit::none(),
    };
    simulate(&p).expect("runs")
}

fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-9)
}

#[test]
fn ode23s_reads_a_stiff_seven_joint_loop_as_dopri5_does_in_far_fewer_steps() {
    let reference = xarm7(Method::Dopri5 {
        rtol: 1e-9,
        atol: 1e-11,
    });
    let explicit = xarm7(Method::Dopri5 {
        rtol: 1e-6,
        atol: 1e-8,
    });
    let stiff = xarm7(Method::Rosenbrock23 {
        rtol: 1e-7,
        atol: 1e-9,
    });
    assert!(
        reference.integrator.fastest_pole > 2e4,
        "{:?}",
        reference.integrator
    );
    assert_eq!(stiff.status, Status::Settled);
    assert_eq!(stiff.status, reference.status);
    let (r, s) = (&reference.metrics, &stiff.metrics);
    assert!(
        relative(s.index, r.index) < 1e-5,
        "index {} vs {}",
        s.index,
        r.index
    );
    for j in 0..7 {
        let step = 0.3;
        assert!(
            (s.overshoot[j] - r.overshoot[j]).abs() < 1e-5 * step,
            "joint {j} overshoot {} vs {}",
            s.overshoot[j],
            r.overshoot[j]
        );
        let (ts, tr) = (
            s.settling_time[j].expect("settles"),
            r.settling_time[j].expect("settles"),
        );
        assert!((ts - tr).abs() < 1e-4, "joint {j} settling {ts} vs {tr}");
        assert!(
            relative(s.peak_torque[j], r.peak_torque[j]) < 1e-4,
            "joint {j} peak torque {} vs {}",
            s.peak_torque[j],
            r.peak_torque[j]
        );
    }
    // DOPRI5 is held at its stability limit by the wrist's pole; ode23s is not.
    assert!(
        stiff.integrator.steps * 4 < explicit.integrator.steps,
        "ode23s {:?} vs DOPRI5 {:?}",
        stiff.integrator,
        explicit.integrator
    );
    assert_eq!(stiff.integrator.method, "rosenbrock23");
}

/// Review of issue #30: with the command at its limit, the loop's Jacobian has no
/// gains in that row, but the linear one kept them: a stiffness the loop lacks, which
/// took ode23s 157 664 steps at 0.3 u_max (DOPRI5: 35 515). The linear Jacobian is
/// now declined while a command saturates, and the loop is differenced there.
#[test]
fn a_saturated_command_is_not_given_the_linear_jacobian() {
    let reference = xarm7_limited(
        Method::Dopri5 {
            rtol: 1e-9,
            atol: 1e-11,
        },
        0.3,
    );
    let stiff = xarm7_limited(
        Method::Rosenbrock23 {
            rtol: 1e-7,
            atol: 1e-9,
        },
        0.3,
    );
    // The command does reach its limit on some joint in this run.
    let limit = [50.0, 50.0, 30.0, 30.0, 30.0, 20.0, 20.0].map(|u: f64| 0.3 * u);
    assert!(
        reference
            .metrics
            .peak_torque
            .iter()
            .zip(limit)
            .any(|(p, u)| *p >= 0.999 * u),
        "{:?}",
        reference.metrics.peak_torque
    );
    assert!(
        stiff.integrator.steps < reference.integrator.steps / 2,
        "ode23s {:?} vs DOPRI5 {:?}",
        stiff.integrator,
        reference.integrator
    );
    assert!(relative(stiff.metrics.index, reference.metrics.index) < 1e-5);
    for j in 0..7 {
        assert!(
            relative(
                stiff.metrics.peak_torque[j],
                reference.metrics.peak_torque[j]
            ) < 1e-4,
            "joint {j}"
        );
    }
}
