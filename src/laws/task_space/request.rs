//! The task-space PID's own part of a request (issue #29): `controller.task_axes`,
//! the target `y_d` on them and the gains A, B, C (`controller.kd`, `kp`, `ki`),
//! each error with its pointer. The contract validates what every request shares
//! and calls these.

use super::{Axis, GAIN_FLOOR, TaskSpaceGains};
use crate::bounds::Sign;
use crate::laws::{CommandKind, RawController};
use crate::validate::{Checker, PerJoint};

/// Largest |y₀| component, m.
pub const MAX_TASK_COORDINATE: f64 = 100.0;

/// `controller.task_axes` (default x, y, z), distinct, at most as many as joints
/// (Sec. 4 needs n ≥ m).
pub fn task_axes(c: &mut Checker, ctl: &RawController, dof: Option<usize>) -> Option<Vec<Axis>> {
    let axes: Option<Vec<Axis>> = match &ctl.task_axes {
        None => Some(vec![Axis::X, Axis::Y, Axis::Z]),
        Some(names) => {
            let mut axes = Vec::new();
            let mut ok = !names.is_empty();
            if names.is_empty() {
                c.push(
                    "/controller/task_axes",
                    "must name at least one axis of \"x\", \"y\", \"z\"",
                );
            }
            for (i, name) in names.iter().enumerate() {
                match Axis::from_name(name) {
                    Some(a) if !axes.contains(&a) => axes.push(a),
                    Some(_) => {
                        c.push(
                            format!("/controller/task_axes/{i}"),
                            format!("{name:?} is named twice"),
                        );
                        ok = false;
                    }
                    None => {
                        c.push(
                            format!("/controller/task_axes/{i}"),
                            format!("must be \"x\", \"y\" or \"z\", got {name:?}"),
                        );
                        ok = false;
                    }
                }
            }
            ok.then_some(axes)
        }
    };
    let m = axes.as_ref().map(Vec::len);
    if let (Some(m), Some(n)) = (m, dof)
        && m > n
    {
        c.push(
            "/controller/task_axes",
            format!(
                "{m} task axes{} for a {n}-joint arm: Sec. 4 needs n ≥ m (choose at most {n} axes the tip moves along, e.g. [\"x\", \"y\"] for the Pelican, which moves in the base's x–y plane)",
                if ctl.task_axes.is_none() { " (the default x, y, z)" } else { "" }
            ),
        );
    }
    axes
}

/// How a per-axis field is read: one number per task axis (m of them), or one for
/// all; the length message names m, not the joints.
#[derive(Debug, Clone, Copy)]
pub struct PerAxis {
    /// The number of task axes, when they are valid.
    pub m: Option<usize>,
    /// Whether the axes are the default x, y, z (the message says so).
    pub default_axes: bool,
}

impl PerAxis {
    /// `v` at `pointer`: m numbers (or one), of `sign`.
    pub fn read(
        self,
        c: &mut Checker,
        pointer: &str,
        v: &PerJoint,
        sign: Sign,
    ) -> Option<Vec<f64>> {
        let m = self.m;
        if let (PerJoint::Array(xs), Some(m)) = (v, m)
            && xs.len() != m
        {
            c.push(
                pointer,
                format!(
                    "has {} entries; give one per task axis (m = {m}{}) or one number for all",
                    xs.len(),
                    if self.default_axes {
                        ", the default x, y, z"
                    } else {
                        ""
                    }
                ),
            );
            return None;
        }
        c.per_joint(pointer, v, m, sign)
    }
}

/// `y_d`: the tip's target on the task axes, m, required, each within
/// ±`MAX_TASK_COORDINATE`.
pub fn target(c: &mut Checker, y_d: Option<&Vec<f64>>, per_axis: PerAxis) -> Option<Vec<f64>> {
    match y_d {
        None => {
            c.push(
                "/y_d",
                "required: the tip's target on the task axes, m (one number per axis)",
            );
            None
        }
        Some(v) => {
            let got = per_axis.read(c, "/y_d", &PerJoint::Array(v.clone()), Sign::Any);
            got.filter(|y| {
                let bad = y.iter().position(|v| v.abs() > MAX_TASK_COORDINATE);
                if let Some(i) = bad {
                    c.push(
                        format!("/y_d/{i}"),
                        format!("must be within ±{MAX_TASK_COORDINATE} m, got {}", y[i]),
                    );
                }
                bad.is_none()
            })
        }
    }
}

/// The gains A (per joint), B and C (per axis): given for `check` and `simulate`,
/// designed by `tune` (`Some(None)`); each at least `GAIN_FLOOR` but C, which may be 0.
pub fn gains(
    c: &mut Checker,
    ctl: &RawController,
    kind: CommandKind,
    dof: Option<usize>,
    per_axis: PerAxis,
) -> Option<Option<TaskSpaceGains>> {
    match (kind, &ctl.kd, &ctl.kp, &ctl.ki) {
        (CommandKind::Tune, None, None, None) => Some(None),
        (CommandKind::Tune, ..) => {
            for (pointer, given) in [
                ("/controller/kd", ctl.kd.is_some()),
                ("/controller/kp", ctl.kp.is_some()),
                ("/controller/ki", ctl.ki.is_some()),
            ] {
                if given {
                    c.push(
                        pointer,
                        "tune designs the gains: give them to check or simulate",
                    );
                }
            }
            None
        }
        (_, kd, kp, ki) => {
            let mut need = |pointer: &str, v: Option<&PerJoint>, what: &str| {
                if v.is_none() {
                    c.push(pointer, format!("required: {what}"));
                }
            };
            need(
                "/controller/kd",
                kd.as_ref(),
                "A, joint damping per joint, N m s/rad",
            );
            need(
                "/controller/kp",
                kp.as_ref(),
                "B, task stiffness per axis, N/m",
            );
            need(
                "/controller/ki",
                ki.as_ref(),
                "C, task integral gain per axis, N/(m s) (0 for the task-space PD)",
            );
            let kd = kd
                .as_ref()
                .and_then(|v| c.per_joint("/controller/kd", v, dof, Sign::Positive));
            let kp = kp
                .as_ref()
                .and_then(|v| per_axis.read(c, "/controller/kp", v, Sign::Positive));
            let ki = ki
                .as_ref()
                .and_then(|v| per_axis.read(c, "/controller/ki", v, Sign::NonNegative));
            // Floors that keep c/b and a/λ finite (1e-300 made α_lo infinite, and
            // an infinite condition side is written as null): far below any arm's.
            let floor = |c: &mut Checker, pointer: &str, v: Option<Vec<f64>>, what: &str| {
                v.filter(|xs| {
                    let bad = xs.iter().position(|x| *x < GAIN_FLOOR);
                    if let Some(i) = bad {
                        c.push(
                            format!("{pointer}/{i}"),
                            format!("{what} must be at least {:e}, got {}", GAIN_FLOOR, xs[i]),
                        );
                    }
                    bad.is_none()
                })
            };
            let kd = floor(c, "/controller/kd", kd, "A (damping)");
            let kp = floor(c, "/controller/kp", kp, "B (stiffness)");
            match (kd, kp, ki) {
                (Some(kd), Some(kp), Some(ki)) => Some(Some(TaskSpaceGains { kd, kp, ki })),
                _ => None,
            }
        }
    }
}
