//! The validated request of Bestaoui's decentralised regulators and the defaults
//! its validation fills in (Bestaoui Sec. 6 where the paper gives one).

use crate::laws::CommandKind;
use crate::sim::friction::Friction;

/// A validated request for Bestaoui's decentralised regulators
/// ([`crate::laws::bestaoui`]): a model, a point-to-point motion, the pole (given, or
/// searched by `tune`) and the hold Δ.
#[derive(Debug, Clone)]
pub struct DecentralisedProblem {
    /// `tune`, `check` or `simulate`.
    pub kind: CommandKind,
    pub variant: crate::laws::bestaoui::Variant,
    /// The controller's model (Γᵈ, w and the schedule are computed on it).
    pub nominal: crate::model::Model,
    /// The simulated arm (`plant.payload_mass`, else the nominal payload).
    pub plant: crate::model::Model,
    pub plant_payload: f64,
    pub source: String,
    pub q0: Vec<f64>,
    pub q_d: Vec<f64>,
    pub v_max: Vec<f64>,
    pub a_max: Vec<f64>,
    /// p < 0, 1/s; `None` for a `tune` that searches it.
    pub pole: Option<f64>,
    /// Δ, s.
    pub delta: f64,
    /// RK4 step δ, s.
    pub dt: f64,
    /// Simulated time, s (≥ the motion's t_f; default t_f + 1).
    pub t_final: Option<f64>,
    pub u_max: Option<Vec<f64>>,
    /// `tune`: [p_lo, p_hi], the grid and w.
    pub pole_range: [f64; 2],
    pub grid: usize,
    pub oscillation_weight: f64,
    /// `tune`: search the largest Δ within this relative cost tolerance.
    pub delta_tolerance: Option<f64>,
    /// The simulated plant's friction (request `friction`, else the URDF's).
    pub friction: Friction,
}

/// Defaults of the decentralised laws (Bestaoui Sec. 6 where the paper gives one).
pub mod decentralised_defaults {
    /// q̇_max, rad/s (Sec. 6).
    pub const V_MAX: f64 = 5.0;
    /// q̈_max, rad/s² (Sec. 6).
    pub const A_MAX: f64 = 7.5;
    /// Δ, s (Sec. 6 finds 0.01 s as good as 0.0025 s).
    pub const DELTA: f64 = 0.01;
    /// RK4 step δ, s (Sec. 6), shortened for fast poles to 2.785/(12|p|).
    pub const DT: f64 = 0.0025;
    /// The pole search range, 1/s.
    pub const POLE_RANGE: [f64; 2] = [-80.0, -5.0];
    pub const GRID: usize = 12;
    pub const OSCILLATION_WEIGHT: f64 = 1.0;
    /// The holds Δ a Δ search tries, s (those not shorter than the RK4 step).
    pub const DELTAS: [f64; 8] = [0.0025, 0.005, 0.01, 0.02, 0.025, 0.05, 0.1, 0.2];
    /// Simulated time after the motion's arrival, s.
    pub const SETTLE: f64 = 1.0;
}
