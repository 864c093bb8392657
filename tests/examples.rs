//! Every request file in examples/ is valid and gets the documented exit status.

use std::process::Command;

fn status(command: &str, file: &str) -> Option<i32> {
    status_with(command, file, &[])
}

fn status_with(command: &str, file: &str, flags: &[&str]) -> Option<i32> {
    let path = format!("{}/examples/{file}", env!("CARGO_MANIFEST_DIR"));
    Command::new(env!("CARGO_BIN_EXE_gaintune"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .arg(command)
        .args(flags)
        .arg(&path)
        .output()
        .expect("binary runs")
        .status
        .code()
}

#[test]
fn example_requests_give_their_documented_status() {
    assert_eq!(status("tune", "kasac_case1.json"), Some(0));
    assert_eq!(status("tune", "kasac_case2.json"), Some(0));
    assert_eq!(status("tune", "tune_torque_limit.json"), Some(0));
    assert_eq!(status("check", "check_kasac_published.json"), Some(0));
    assert_eq!(status("check", "check_arimoto_pid.json"), Some(0));
    assert_eq!(status("check", "check_failing.json"), Some(1));
    // Arimoto–Miyazaki Sec. 2: a bias, k₂ and a payload range, certified (README).
    assert_eq!(status("check", "check_pid_disturbance.json"), Some(0));
    // Arimoto–Miyazaki Sec. 3: certified through the motors' back-EMF (README).
    assert_eq!(status("check", "check_pid_motors.json"), Some(0));
    assert_eq!(status("tune", "tune_kasac_2r_preset.json"), Some(0));
    // PID with gravity compensation tuned per joint over simulations (issue #12).
    assert_eq!(status("tune", "tune_pelican_gravity_pid.json"), Some(0));
    // The UR5 of issue #12 from its URDF, as the README walks it.
    assert_eq!(
        status_with(
            "tune",
            "tune_ur5_pid.json",
            &["--urdf", "tests/fixtures/ur5.urdf", "--tip", "tool0"]
        ),
        Some(0)
    );
    // K_P from u_max by (57) bounds the proportional torque only: during the move
    // K_D q̇ pushes past the limit, which the verification simulation catches.
    assert_eq!(status("tune", "tune_pelican_payload.json"), Some(1));
    assert_eq!(status("simulate", "simulate_kasac_2r.json"), Some(0));
    assert_eq!(
        status("simulate", "simulate_pelican_payload_mismatch.json"),
        Some(0)
    );
    // Bestaoui's regulators (issue #15): never certified (exit 1), the tracking run
    // with a 2 kg payload the controller does not know settles (exit 0).
    assert_eq!(status("tune", "tune_decentralised_stanford.json"), Some(1));
    assert_eq!(
        status("simulate", "simulate_decentralised_stanford.json"),
        Some(0)
    );
    // The task-space PID (issue #16, Sec. 4): never certified (exit 1); its run with a
    // payload the controller does not know settles (exit 0, README).
    assert_eq!(
        status("simulate", "simulate_task_space_pelican.json"),
        Some(0)
    );
    assert_eq!(
        status_with(
            "tune",
            "tune_task_space_ur5.json",
            &["--urdf", "tests/fixtures/ur5.urdf", "--tip", "tool0"]
        ),
        Some(1)
    );
    assert_eq!(status("bounds", "bounds_pelican.json"), Some(0));
    assert_eq!(status("bounds", "bounds_urdf_3dof.json"), Some(0));
}

#[test]
fn every_json_example_is_covered_above() {
    let covered = [
        "kasac_case1.json",
        "kasac_case2.json",
        "tune_torque_limit.json",
        "check_kasac_published.json",
        "check_arimoto_pid.json",
        "check_failing.json",
        "check_pid_disturbance.json",
        "check_pid_motors.json",
        "tune_kasac_2r_preset.json",
        "tune_pelican_payload.json",
        "tune_pelican_gravity_pid.json",
        "tune_ur5_pid.json",
        "simulate_task_space_pelican.json",
        "tune_task_space_ur5.json",
        "bounds_pelican.json",
        "bounds_urdf_3dof.json",
        "simulate_kasac_2r.json",
        "simulate_pelican_payload_mismatch.json",
        "tune_decentralised_stanford.json",
        "simulate_decentralised_stanford.json",
    ];
    let dir = format!("{}/examples", env!("CARGO_MANIFEST_DIR"));
    for entry in std::fs::read_dir(dir).expect("examples/ exists") {
        let name = entry
            .expect("entry")
            .file_name()
            .to_string_lossy()
            .into_owned();
        if name.ends_with(".json") {
            assert!(
                covered.contains(&name.as_str()),
                "examples/{name} has no test"
            );
        }
    }
}
