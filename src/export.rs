//! Gain exports (issue #13): a certified `tune` response of a gravity-compensated law
//! as the parameters its controllers read.
//!
//! - **ros2_control**: a `gains` block per joint, by URDF joint name, with the keys
//!   `control_toolbox::PidROS` reads (control_toolbox 6.3, checked against its
//!   `pid_ros.cpp`): `p`, `i`, `d`, `i_clamp_max`, `i_clamp_min`, `u_clamp_max`,
//!   `u_clamp_min`, `saturation`, `antiwindup_strategy`, `tracking_time_constant`,
//!   `error_deadband` (the legacy `antiwindup` flag is gone).
//! - **MuJoCo**: an `<actuator>` element per joint: `<position kp kv>` for PD and the
//!   native `<pid kp ki kv imax>` for PID (checked with MuJoCo 4.1.0: `kp` and `kv`
//!   become `biasprm` [0, −kp, −kv], `ki` becomes `gainprm[0]` on the integral state,
//!   which `imax` clamps, in rad·s).
//!
//! The clamps, per joint i, with uᵢ = u_max,i and Gᵢ the largest gravity torque found
//! over the motion's box (`tuning.gravity_torque_max`: its corners and 64 interior
//! points; sampled, not a bound, and for this motion only: an overshoot leaves the
//! box, and another task needs its own export):
//! - the law is PID plus the model's gravity g(q), so the PID's own output may use
//!   what gravity leaves of the limit wherever the arm is in that box:
//!   `u_clamp = ±(uᵢ − Gᵢ)`;
//! - at rest at the target the P and D terms vanish and the integral term is what the
//!   compensation misses; it needs no more than that headroom, and more only winds
//!   up: `i_clamp = ±(uᵢ − Gᵢ)` (control_toolbox clamps the integral *term*, in N m;
//!   MuJoCo clamps the integral *state*, so `imax = (uᵢ − Gᵢ)/K_I,i`);
//! - back-calculation anti-windup with T_t = √(T_i·T_d) = √(K_D/K_I) (Åström and
//!   Hägglund's rule, control_toolbox's own default).
//!
//! The verification ran without these clamps: when one binds (the PID's output, or
//! its integral term alone, beyond uᵢ − Gᵢ) the loop differs from the verified one,
//! and the certificate's assumption that the commanded torque is delivered no longer
//! holds.
//!
//! What the controller must do to be the verified law (the exports' headers say it):
//! - ros2_control: damp the velocity, not the error's finite difference: the block
//!   asks for `reference_and_state_interfaces: [position, velocity]` with a velocity
//!   reference of 0, so that ė = −q̇ (with the position interface only,
//!   control_toolbox differentiates the error, and a step gives a derivative kick);
//!   and add g(q) outside the PID (`pid_controller`'s feed-forward is a gain on the
//!   reference, not a gravity torque).
//! - MuJoCo: a `<pid>` has two controls per joint, `ctrl[2k]` the position target and
//!   `ctrl[2k + 1]` the velocity target (keep it 0); its only anti-windup is the
//!   `imax` clamp (no back-calculation), so under saturation it differs from the
//!   ros2_control export. Gravity: the body's `gravcomp` or `qfrc_applied`.
//!
//! The export refuses a response that is not certified, or of a law these formats cannot express
//! (Kasac's saturated PID: its integral of a saturated error and its shaped K_P are
//! not a control_toolbox PID).

use crate::error::InvalidInput;

/// The formats `export` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Ros2Control,
    Mujoco,
}

/// One joint's exported parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct JointGains {
    pub joint: String,
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// uᵢ − Gᵢ, N m (module doc).
    pub clamp: f64,
    /// √(K_D/K_I), s (0 for PD).
    pub tracking_time_constant: f64,
}

/// What an export reads from a response.
#[derive(Debug, Clone, PartialEq)]
pub struct Exported {
    pub law: String,
    pub pid: bool,
    pub input_sha256: Option<String>,
    pub joints: Vec<JointGains>,
}

fn numbers(v: &serde_json::Value, pointer: &str) -> Result<Vec<f64>, InvalidInput> {
    let list = v
        .pointer(pointer)
        .and_then(|x| x.as_array())
        .ok_or_else(|| InvalidInput::field(pointer, "required: an array of numbers"))?;
    list.iter()
        .enumerate()
        .map(|(i, x)| {
            x.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                InvalidInput::field(format!("{pointer}/{i}"), "must be a finite number")
            })
        })
        .collect()
}

/// Reads the gains, joints and clamps out of a `tune` response document.
pub fn read(response: &serde_json::Value) -> Result<Exported, InvalidInput> {
    let law = response
        .get("law")
        .and_then(|l| l.as_str())
        .unwrap_or("saturated_pid")
        .to_string();
    let pid = match law.as_str() {
        "pid_gravity_compensation" => true,
        "pd_gravity_compensation" => false,
        "decentralised_pd" | "decentralised_pid" => {
            return Err(InvalidInput::field(
                "/law",
                format!(
                    "{law}: Bestaoui's gains are schedules K(t) = p-scaled M(τ) of (22)/(25) beside a feedforward Γᵈ and coordination terms w recomputed every Δ; a control_toolbox PID and a MuJoCo pid hold constant gains and no feedforward, so they cannot express it (the schedule is in the response's gains.schedule)"
                ),
            ));
        }
        other => {
            return Err(InvalidInput::field(
                "/law",
                format!(
                    "{other}: export writes the gravity-compensated laws (pid_gravity_compensation, pd_gravity_compensation); Kasac's saturated PID (a saturated integral, a shaped K_P) is not a control_toolbox PID or a MuJoCo actuator"
                ),
            ));
        }
    };
    if response.get("motors").is_some_and(|m| !m.is_null()) {
        return Err(InvalidInput::field(
            "/motors",
            "the gains were tuned behind DC motors (Arimoto–Miyazaki Sec. 3): they are torque gains sent as the voltage v = Γ⁻¹τ_c, and the certificate counts on the motors' back-EMF damping ζ (in the response's motors); a control_toolbox PID or a MuJoCo actuator driving the joint torque has no such damping, so it is a different loop and export refuses it",
        ));
    }
    if response.get("certified").and_then(|c| c.as_bool()) != Some(true) {
        let reasons = response
            .get("reasons")
            .map(|r| r.to_string())
            .unwrap_or_default();
        return Err(InvalidInput::field(
            "/certified",
            format!(
                "the response is not certified (reasons {reasons}): export writes certified gains only"
            ),
        ));
    }
    let kp = numbers(response, "/gains/kp")?;
    let kd = numbers(response, "/gains/kd")?;
    let ki = numbers(response, "/gains/ki")?;
    let u_max = numbers(response, "/tuning/u_max")?;
    let gravity = numbers(response, "/tuning/gravity_torque_max")?;
    let names = response
        .pointer("/bounds/detail/joints")
        .and_then(|j| j.as_array())
        .ok_or_else(|| {
            InvalidInput::field("/bounds/detail/joints", "required: the joints' names")
        })?;
    let n = kp.len();
    for (pointer, len) in [
        ("/gains/kd", kd.len()),
        ("/gains/ki", ki.len()),
        ("/tuning/u_max", u_max.len()),
        ("/tuning/gravity_torque_max", gravity.len()),
        ("/bounds/detail/joints", names.len()),
    ] {
        if len != n {
            return Err(InvalidInput::field(
                pointer,
                format!("has {len} entries; the gains have {n}"),
            ));
        }
    }
    let joints = (0..n)
        .map(|i| {
            let joint = names[i]
                .as_str()
                .filter(|s| !s.is_empty() && s.chars().all(|c| c.is_ascii_graphic()) && !s.contains(['"', '<', '>', '&', '\'', ':', '#']))
                .ok_or_else(|| {
                    InvalidInput::field(
                        format!("/bounds/detail/joints/{i}"),
                        "must be a joint name of printable characters without quotes, <, >, &, : or #",
                    )
                })?
                .to_string();
            let clamp = u_max[i] - gravity[i];
            if clamp <= 0.0 {
                return Err(InvalidInput::field(
                    format!("/tuning/gravity_torque_max/{i}"),
                    format!(
                        "is {} N m, at least u_max {} N m: no torque is left for the PID (a certified tune leaves some)",
                        gravity[i], u_max[i]
                    ),
                ));
            }
            let ki_i = if pid { ki[i] } else { 0.0 };
            Ok(JointGains {
                joint,
                kp: kp[i],
                ki: ki_i,
                kd: kd[i],
                clamp,
                tracking_time_constant: if ki_i > 0.0 { (kd[i] / ki_i).sqrt() } else { 0.0 },
            })
        })
        .collect::<Result<Vec<_>, InvalidInput>>()?;
    Ok(Exported {
        law,
        pid,
        input_sha256: response
            .get("input_sha256")
            .and_then(|h| h.as_str())
            .map(str::to_string),
        joints,
    })
}

/// `{}` of a finite f64 (every number here was checked finite): the shortest decimal
/// that reads back to the same number, never in exponent form, with a `.0` added to
/// a whole number so that YAML reads a float.
fn num(x: f64) -> String {
    let s = format!("{x}");
    if s.contains('.') { s } else { format!("{s}.0") }
}

fn header(e: &Exported, comment: &str) -> String {
    format!(
        "{comment} gaintune {} export: {} gains, certified{}\n{comment} The law is this PID plus the model's gravity torque g(q): add g(q) to the effort\n{comment} command outside the PID; these gains alone do not compensate gravity.\n{comment} Clamps: u_max minus the gravity torque sampled over this motion (src/export.rs).\n",
        env!("CARGO_PKG_VERSION"),
        e.law,
        e.input_sha256
            .as_ref()
            .map_or(String::new(), |h| format!(" (input_sha256 {h})"))
    )
}

/// The ros2_control parameters: a `pid_controller`-style `ros__parameters` block
/// with `dof_names` and one `gains.<joint>` entry per joint (control_toolbox
/// `PidROS` keys).
pub fn ros2_control(e: &Exported) -> String {
    let mut out = header(e, "#");
    out.push_str("# D damps the velocity (the verified law): keep the velocity reference 0, so that\n# the error's derivative is -q_dot, not a finite difference of a step.\n");
    out.push_str("gaintune_pid_controller:\n  ros__parameters:\n    dof_names:\n");
    for j in &e.joints {
        out.push_str(&format!("      - \"{}\"\n", j.joint));
    }
    out.push_str("    command_interface: effort\n    reference_and_state_interfaces: [\"position\", \"velocity\"]\n    gains:\n");
    for j in &e.joints {
        let strategy = if e.pid { "back_calculation" } else { "none" };
        let i_clamp = if e.pid { j.clamp } else { 0.0 };
        out.push_str(&format!(
            "      \"{}\":\n        p: {}\n        i: {}\n        d: {}\n        i_clamp_max: {}\n        i_clamp_min: {}\n        u_clamp_max: {}\n        u_clamp_min: {}\n        saturation: true\n        antiwindup_strategy: {strategy}\n        tracking_time_constant: {}\n        error_deadband: 0.0\n",
            j.joint,
            num(j.kp),
            num(j.ki),
            num(j.kd),
            num(i_clamp),
            num(-i_clamp),
            num(j.clamp),
            num(-j.clamp),
            num(j.tracking_time_constant),
        ));
    }
    out
}

/// The MuJoCo actuators, as a document to `<include>` in the robot's MJCF (its
/// joints named as in the URDF): `<position>` for PD, `<pid>` for PID.
pub fn mujoco(e: &Exported) -> String {
    let mut out = String::from("<!--\n");
    out.push_str(&header(e, " "));
    out.push_str("  MuJoCo 4.1 (checked): position kp/kv; pid kp/ki/kv with imax clamping the\n  integral state (rad s), imax = (u_max - G)/K_I. A pid has two controls per\n  joint: ctrl[2k] the position target, ctrl[2k+1] the velocity target (keep 0).\n  Its only anti-windup is imax. Gravity: gravcomp or qfrc_applied.\n-->\n<mujoco model=\"gaintune-actuators\">\n  <actuator>\n");
    for j in &e.joints {
        let force = format!(
            "forcelimited=\"true\" forcerange=\"{} {}\"",
            num(-j.clamp),
            num(j.clamp)
        );
        if e.pid {
            let imax = if j.ki > 0.0 { j.clamp / j.ki } else { 0.0 };
            out.push_str(&format!(
                "    <pid name=\"gaintune_{0}\" joint=\"{0}\" kp=\"{1}\" ki=\"{2}\" kv=\"{3}\" imax=\"{4}\" {force}/>\n",
                j.joint,
                num(j.kp),
                num(j.ki),
                num(j.kd),
                num(imax)
            ));
        } else {
            out.push_str(&format!(
                "    <position name=\"gaintune_{0}\" joint=\"{0}\" kp=\"{1}\" kv=\"{2}\" {force}/>\n",
                j.joint,
                num(j.kp),
                num(j.kd)
            ));
        }
    }
    out.push_str("  </actuator>\n</mujoco>\n");
    out
}

/// Reads a response document and writes it in `format`.
pub fn export(response: &serde_json::Value, format: Format) -> Result<String, InvalidInput> {
    let e = read(response)?;
    Ok(match format {
        Format::Ros2Control => ros2_control(&e),
        Format::Mujoco => mujoco(&e),
    })
}
