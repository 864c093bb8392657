//! How far the certified controller period is from the one at which the simulated
//! loop actually stops settling (issue #31, part 1): for PD and PID with gravity
//! compensation on the Pelican (preset) and the UR5 (URDF), and Kasac's saturated
//! PID on its paper's 2R arm (preset) and the UR5, `check` gives
//! `sampled_data.max_period` h_c; then `simulate` with `controller_rate` 1/h (the
//! whole torque held between updates, as the claim) is bisected on log h above h_c
//! for the longest h whose run settles: every joint within 1e-3 rad of the target at
//! t_final and no divergence. Prints h_c, that empirical h_e and h_c/h_e.
//! The gains are the examples' and the answers' (tests/fixtures/answers): inputs.
//! Then the cost of one `max_period` search (the α, ε grid and its bisections) on
//! the Pelican example's given bounds and on the UR5 tune's box bounds.
//! The PID under a disturbance (a payload range, a bias, k₂) is bisected at both
//! ends of its payload range.
//! `cargo run --release --example sampled_period`
use gaintune::execute::{Kind, parse_value, run};
use gaintune::work::WorkLimit;
use serde_json::{Value, json};

fn answer(kind: Kind, request: &Value) -> Value {
    let parsed = parse_value(kind, request).unwrap_or_else(|e| panic!("{e:?}: {request}"));
    let provenance = parsed.provenance.clone();
    run(&parsed, &WorkLimit::none())
        .expect("runs")
        .to_json(&provenance)
}

/// The run at period h settles (`status` "settled"), every joint within 1e-3 rad.
fn settles(base: &Value, h: f64, t_final: f64) -> bool {
    let mut r = base.clone();
    r["controller_rate"] = json!(1.0 / h);
    r["t_final"] = json!(t_final);
    r["samples"] = json!(16);
    let v = answer(Kind::Simulate, &r);
    let finished = v["status"] == "settled";
    let near = v["metrics"]["final_error"]
        .as_array()
        .is_some_and(|e| e.iter().all(|x| x.as_f64().is_some_and(|x| x.abs() < 1e-3)));
    finished && near
}

fn main() {
    let ur5 = include_str!("../tests/fixtures/ur5.urdf");
    let ur5_example: Value = serde_json::from_str(include_str!("tune_ur5_pid.json")).expect("JSON");
    let (ur5_q0, ur5_qd) = (ur5_example["q0"].clone(), ur5_example["q_d"].clone());
    let disturbed: Value =
        serde_json::from_str(include_str!("check_pid_disturbance.json")).expect("JSON");
    let mut disturbed_heavy = disturbed.clone();
    disturbed_heavy["plant"] = json!({"payload_mass": 0.3});
    let cases: Vec<(&str, Value, f64)> = vec![
        (
            "Pelican PID, examples/check_arimoto_pid.json gains",
            json!({"robot": {"preset": "pelican"},
                   "controller": {"law": "pid_gravity_compensation", "kp": 30, "kd": 5, "ki": 10},
                   "q_d": [0.3141592653589793, 0.10471975511965977]}),
            20.0,
        ),
        (
            "Pelican PD, kp 30, kd 5",
            json!({"robot": {"preset": "pelican"},
                   "controller": {"law": "pd_gravity_compensation", "kp": 30, "kd": 5},
                   "q_d": [0.3141592653589793, 0.10471975511965977]}),
            20.0,
        ),
        (
            "Pelican PID, tuned (tune_pelican_gravity_pid)",
            json!({"robot": {"preset": "pelican"},
                   "controller": {"law": "pid_gravity_compensation",
                                  "kp": [258.2457063023928, 32.84998298740304],
                                  "kd": [20.957728411497218, 1.403098659118628],
                                  "ki": [67.98911317201892, 9.010341764917332]},
                   "q_d": [0.5, 0.4]}),
            10.0,
        ),
        (
            "UR5 PID, tuned (tune_ur5_pid)",
            json!({"robot": {"urdf": ur5},
                   "controller": {"law": "pid_gravity_compensation",
                                  "kp": [249.82246281419185, 249.82246281419185, 249.82246281419185, 62.56382937412502, 63.000000000000014, 58.805553092469474],
                                  "kd": [48.28344455418737, 57.83572626856645, 32.98469907294613, 8.821277963739467, 9.023689265031484, 5.8810563258956465],
                                  "ki": [15.712914808823786, 14.968174707855903, 16.905675826040305, 4.190018087866228, 4.208243046907171, 4.126238760973838]},
                   "q0": ur5_q0, "q_d": ur5_qd}),
            40.0,
        ),
        (
            "Pelican PID under a payload range, a bias and k₂ (examples/check_pid_disturbance.json), plant at 0 kg",
            disturbed,
            20.0,
        ),
        (
            "the same, plant at 0.3 kg (the range's other end)",
            disturbed_heavy,
            20.0,
        ),
        (
            "Kasac 2R (preset kasac_2r), saturated PID tuned (tune_kasac_2r_preset)",
            json!({"robot": {"preset": "kasac_2r"},
                   "controller": {"law": "saturated_pid", "kp": 500, "s_max": 0.5,
                                  "kd": 34.4280678205401, "ki": 525.6538911100685},
                   "q_d": [std::f64::consts::FRAC_PI_4, std::f64::consts::FRAC_PI_3]}),
            5.0,
        ),
        (
            "UR5 saturated PID, kp 400, K_D and K_I tuned (Kasac (54)–(55))",
            json!({"robot": {"urdf": ur5},
                   "controller": {"law": "saturated_pid", "kp": 400,
                                  "kd": 79.61688204939374, "ki": 199.39474497483553},
                   "q0": ur5_q0, "q_d": ur5_qd}),
            20.0,
        ),
    ];
    println!("| case | certified h_c | simulated limit h_e | h_c/h_e |");
    println!("|---|---|---|---|");
    for (name, request, t_final) in cases {
        // `plant` is the simulated plant's (simulate only).
        let mut checked = request.clone();
        if let Some(o) = checked.as_object_mut() {
            o.remove("plant");
        }
        let check = answer(Kind::Check, &checked);
        let sampled = &check["sampled_data"];
        let Some(h_c) = sampled["max_period"].as_f64() else {
            println!("| {name} | none ({}) | | |", sampled["reason"]);
            continue;
        };
        // Bisect log h on [h_c, 1 s] for the settling boundary (the run at h_c itself
        // is the falsification tests' business; here the boundary above it).
        // `simulate` takes at most 1 MHz.
        let (mut lo, mut hi) = (h_c.max(1e-6).ln(), 1f64.ln());
        if settles(&request, 1.0, t_final) {
            println!("| {name} | {h_c:.3e} s | ≥ 1 s | |");
            continue;
        }
        for _ in 0..18 {
            let mid = 0.5 * (lo + hi);
            if settles(&request, mid.exp(), t_final) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let h_e = lo.exp();
        println!(
            "| {name} | {h_c:.3e} s ({:.0} Hz) | {h_e:.3e} s ({:.0} Hz) | {:.2e} |",
            1.0 / h_c,
            1.0 / h_e,
            h_c / h_e
        );
    }
    use gaintune::laws::arimoto::GravityCompensatedGains;
    use gaintune::laws::arimoto::sampled::{SampledInputs, max_period};
    let pelican = GravityCompensatedGains {
        kp: vec![30.0; 2],
        kd: vec![5.0; 2],
        ki: vec![10.0; 2],
    };
    let ur5 = GravityCompensatedGains {
        kp: vec![249.82, 249.82, 249.82, 62.56, 63.0, 58.81],
        kd: vec![48.28, 57.84, 32.98, 8.82, 9.02, 5.88],
        ki: vec![15.71, 14.97, 16.91, 4.19, 4.21, 4.13],
    };
    let near = [1.96; 6];
    let inputs = [
        (
            "Pelican (given bounds, 2 joints)",
            SampledInputs {
                gains: &pelican,
                integral: true,
                lambda_max: 0.36143,
                lambda_min: 0.0109,
                k_m: 0.029407,
                k_c: 0.02003,
                k_g: 11.986,
                start_level: 0.5
                    * 30.0
                    * (0.3141592653589793f64.powi(2) + 0.10471975511965977f64.powi(2)),
                near: None,
                plant_damping: 0.0,
                disturbance: None,
            },
        ),
        (
            "UR5 (box bounds, 6 joints)",
            SampledInputs {
                gains: &ur5,
                integral: true,
                lambda_max: 5.346,
                lambda_min: 0.00666,
                k_m: 5.64,
                k_c: 6.21,
                k_g: 94.6,
                start_level: 74.7,
                near: Some(&near),
                plant_damping: 0.0,
                disturbance: None,
            },
        ),
    ];
    for (name, input) in inputs {
        let runs = 50;
        let start = std::time::Instant::now();
        let mut last = None;
        for _ in 0..runs {
            last = max_period(std::hint::black_box(&input));
        }
        let each = start.elapsed() / runs;
        println!(
            "max_period on {name}: {:.2} ms per search (h = {:.4e} s)",
            each.as_secs_f64() * 1e3,
            last.map_or(f64::NAN, |p| p.period)
        );
    }
}
