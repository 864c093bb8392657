//! The validated request of the task-space PID (Arimoto–Miyazaki Sec. 4).

use crate::laws::CommandKind;

/// A validated request for the task-space PID of Arimoto–Miyazaki Sec. 4
/// ([`crate::laws::task_space`]): a model (its tip's kinematics and its gravity), the
/// target y₀ on the task axes, the gains (given, or designed by `tune`) and the run.
#[derive(Debug, Clone)]
pub struct TaskSpaceProblem {
    pub kind: CommandKind,
    /// The controller's model (ĝ, F and J are computed on it).
    pub nominal: crate::model::Model,
    /// The simulated arm (`plant.payload_mass`, else the nominal payload).
    pub plant: crate::model::Model,
    pub plant_payload: f64,
    /// The controller's payload, kg (the nominal model's).
    pub nominal_payload: f64,
    /// The payload range the robot's bounds hold for, kg.
    pub payload_range: [f64; 2],
    pub source: String,
    /// The robot's bounds (λ_max{M} enters conditions 1–2) and their report.
    pub bounds: crate::bounds::RobotBounds,
    pub bounds_report: crate::laws::report::BoundsReport,
    pub target: crate::laws::task_space::TaskTarget,
    pub q0: Vec<f64>,
    /// The gains; `None` for a `tune` that designs them.
    pub gains: Option<crate::laws::task_space::TaskSpaceGains>,
    pub u_max: Option<Vec<f64>>,
    pub viscous: Vec<f64>,
    pub coulomb: Vec<f64>,
    /// Simulated time, s.
    pub t_final: f64,
    pub method: crate::sim::Method,
    /// Points of the reported trajectory.
    pub samples: usize,
    pub max_steps: usize,
    pub time_limit: std::time::Duration,
    /// `tune`: its settings.
    pub tuning: crate::laws::task_space::answer::TaskTuneSettings,
}
