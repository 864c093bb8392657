//! The task-space PID's cost (issue #16, Sec. 4): simulated seconds per wall second
//! of its run (forward kinematics and J at every evaluation, σ_min(J) by SVD every
//! 1 ms) on the Pelican and the UR5, beside the joint-space PID's on the same arm, and
//! the wall time of a whole `tune` (bandwidth search) on the UR5, through the
//! dispatcher as every edge calls it. The runs are timed alone (the request validated
//! once, untimed); the tune is the whole request.
//! `cargo run --release --example task_space_throughput`
use std::time::Instant;

use gaintune::execute::{Kind, execute};
use gaintune::laws::task_space::answer::simulate;
use gaintune::problem::CommandKind;
use gaintune::work::WorkLimit;
use gaintune::{commands, contract};

/// The best of `repeats` wall times of `f`, s, after one untimed run.
fn best(repeats: u32, mut f: impl FnMut()) -> f64 {
    f();
    (0..repeats)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// The wall time of the run alone, s, and its integrator steps: the request
/// validated once (bounds included, untimed), then only its simulation timed.
fn run_wall(json: &str) -> (f64, usize) {
    let raw = contract::parse_request(json).expect("parses");
    let none = WorkLimit::none();
    if contract::is_task_space(&raw) {
        let p = contract::task_space_problem(&raw, CommandKind::Simulate, &none).expect("valid");
        let gains = p.gains.clone().expect("gains");
        let steps = simulate(&p, &gains, &none).steps;
        let w = best(5, || {
            std::hint::black_box(simulate(&p, &gains, &none));
        });
        (w, steps)
    } else {
        let p = contract::simulate_problem(&raw).expect("valid");
        let steps = commands::simulate(&p).expect("runs").integrator.steps;
        let w = best(5, || {
            std::hint::black_box(commands::simulate(&p).expect("runs"));
        });
        (w, steps)
    }
}

fn main() {
    let urdf = serde_json::to_string(include_str!("../tests/fixtures/ur5.urdf")).expect("string");
    let ur5_q0 = "[0, -1.2, 1.5, -1.9, -1.57, 0]";
    let cases = [
        (
            "pelican task-space PID (x, y), dopri5 1e-8, 20 s",
            r#"{"robot": {"preset": "pelican", "bounds_method": "sampled"}, "controller": {"law": "task_space_pid", "task_axes": ["x", "y"], "kd": [2, 1], "kp": 300, "ki": 60}, "q0": [0.3, 0.5], "y_d": [0.3, 0.2], "t_final": 20}"#.to_string(),
            20.0,
        ),
        (
            "pelican joint-space PID (gravity compensation), dopri5 1e-8, 20 s",
            r#"{"robot": {"preset": "pelican", "bounds_method": "sampled"}, "controller": {"law": "pid_gravity_compensation", "kp": 300, "kd": [2, 1], "ki": 60}, "q0": [0.3, 0.5], "q_d": [0.5, 0.4], "t_final": 20}"#.to_string(),
            20.0,
        ),
        (
            "ur5 task-space PID (x, y, z), dopri5 1e-8, 5 s",
            format!(
                r#"{{"robot": {{"urdf": {urdf}, "tip": "tool0", "bounds_method": "sampled"}}, "controller": {{"law": "task_space_pid", "kd": [19, 30, 9.5, 2.7, 2.8, 0.2], "kp": [257, 116, 130], "ki": [2.6, 1.2, 1.3]}}, "q0": {ur5_q0}, "y_d": [0.4, 0.2, 0.3]}}"#
            ),
            5.0,
        ),
        (
            "ur5 joint-space PID (gravity compensation), dopri5 1e-8, 5 s",
            format!(
                r#"{{"robot": {{"urdf": {urdf}, "tip": "tool0", "bounds_method": "sampled"}}, "controller": {{"law": "pid_gravity_compensation", "kp": [400, 400, 200, 40, 40, 10], "kd": [40, 40, 20, 4, 4, 1], "ki": [40, 40, 20, 4, 4, 1]}}, "q0": {ur5_q0}, "q_d": [0.2, -1.0, 1.3, -1.7, -1.4, 0.1]}}"#
            ),
            5.0,
        ),
    ];
    for (label, json, t_final) in &cases {
        let (w, steps) = run_wall(json);
        println!(
            "{label}: {:.1} simulated s per wall s ({:.1} ms per run, {steps} steps, {:.1} µs per step)",
            t_final / w,
            1e3 * w,
            1e6 * w / steps.max(1) as f64
        );
    }
    let tune = format!(
        r#"{{"robot": {{"urdf": {urdf}, "tip": "tool0", "bounds_method": "sampled"}}, "controller": {{"law": "task_space_pid"}}, "q0": {ur5_q0}, "y_d": [0.4, 0.2, 0.3], "u_max": [150, 150, 150, 28, 28, 28], "tuning": {{"settle_within": 3}}}}"#
    );
    let w = best(3, || {
        std::hint::black_box(execute(Kind::Tune, &tune, &WorkLimit::none()).expect("valid"));
    });
    println!(
        "ur5 task-space tune, whole request (sampled bounds, 10 bandwidths, each simulated 5 s): {w:.3} s"
    );
}
