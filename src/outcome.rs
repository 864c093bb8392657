//! What the commands answer: the responses of `tune`, `check` and `bounds` (a
//! `simulate` answers [`crate::sim::SimulationReport`]), serialised as they are by
//! every edge (with the provenance keys of `execute`).

use serde::Serialize;

use crate::laws::LawName;
use crate::laws::report::StabilityReport;

pub use crate::laws::bestaoui::answer::{
    DecentralisedGains, DecentralisedMotion, DecentralisedResponse, DeltaSearch, TrackingReport,
};
pub use crate::laws::kasac::answer::{
    CrossCheckReport, GainsReport, OptimizerReport, TorqueFeasibility, TorqueReport, TuneResponse,
};
pub use crate::laws::report::BoundsReport;
pub use crate::laws::task_space::answer::TaskSpaceResponse;

/// What `tune` answers: Kasac's response, or the gravity-compensated tuner's.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum TuneOutcome {
    Kasac(Box<TuneResponse>),
    GravityCompensated(Box<GravityTuneResponse>),
}

impl TuneOutcome {
    /// The verdict of either response.
    pub fn certified(&self) -> bool {
        match self {
            Self::Kasac(r) => r.certified,
            Self::GravityCompensated(r) => r.certified,
        }
    }
}

/// `tune` for `pd_gravity_compensation` / `pid_gravity_compensation`: the chosen
/// gains with their full certificate and verification, and every candidate tried.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct GravityTuneResponse {
    /// True exactly when `reasons` is empty: gains were chosen, their certificate
    /// holds (the law's conditions and the model's), and the verification passed.
    pub certified: bool,
    /// What stands in the way: `tuning.no_admissible_gains`, failing conditions, and
    /// `verification.*`.
    pub reasons: Vec<String>,
    pub law: LawName,
    /// The chosen gains; null when no candidate was admissible.
    pub gains: Option<GravityGainsReport>,
    /// The chosen gains' certificate (null when none was chosen).
    pub stability: Option<StabilityReport>,
    pub bounds: BoundsReport,
    /// The chosen gains simulated on the nominal model for `t_final` (its default
    /// max(5, 2 · settle_within) s), each joint's band 2 % of its step, at least
    /// 1e-6 rad.
    pub verification: Option<crate::sim::SimulationReport>,
    /// With a payload range wider than a point: the same run with the plant at
    /// each end of the range (`plant_payload`), the controller's model at the
    /// nominal payload. Empty otherwise.
    pub payload_verifications: Vec<crate::sim::SimulationReport>,
    pub tuning: GravityTuningReport,
    /// The joints' DC motors the gains were tuned behind (Arimoto–Miyazaki Sec. 3),
    /// with ζ and γ; null without motors. The gains are torque gains sent as the
    /// voltage v = Γ⁻¹τ_c; the certificate counts on the motors' back-EMF damping.
    pub motors: Option<crate::laws::arimoto::motors::MotorsReport>,
    pub notes: Vec<String>,
}

/// Per-joint gains of a gravity-compensated law: B = K_P, A = K_D, C = K_I.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct GravityGainsReport {
    /// N m/rad.
    pub kp: Vec<f64>,
    /// N m s/rad.
    pub kd: Vec<f64>,
    /// N m/(rad s); all 0 for pd_gravity_compensation.
    pub ki: Vec<f64>,
}

/// The search: the settings used, the bandwidth caps, and every candidate.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct GravityTuningReport {
    pub settle_within: f64,
    pub max_overshoot: f64,
    pub torque_headroom: f64,
    pub margin: f64,
    pub integral_ratio: f64,
    pub max_simulations: usize,
    /// Per joint, the bandwidth its torque limit allows, rad/s (null: no step).
    pub bandwidth_caps: Vec<Option<f64>>,
    /// The torque limit per joint, N m (the request's `u_max`).
    pub u_max: Vec<f64>,
    /// Per joint, the largest gravity torque |gᵢ(q)| found over the motion's box
    /// (corners and 64 interior points; sampled, not a bound), N m: what the
    /// compensation takes of u_max (used by `gaintune export` for the clamps).
    pub gravity_torque_max: Vec<f64>,
    /// Index into `candidates` of the chosen gains (admissible, least index).
    pub chosen: Option<usize>,
    /// When none is admissible: the candidate whose gains are given uncertified
    /// (it meets every simulated aim and its law's conditions hold; what blocks its
    /// certificate is in `reasons`). Null when one is chosen or none meets the aims.
    pub proposed: Option<usize>,
    pub candidates: Vec<GravityCandidateReport>,
    /// When a candidate's simulation was stopped by its own time budget (30 s), so
    /// that the machine's speed may have decided the search: the sentence, which the
    /// answer's top-level `clock_cut` carries. Absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clock_cut: Option<String>,
}

/// One candidate of the search (figures are the worst over the payload ends).
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct GravityCandidateReport {
    /// ω, rad/s.
    pub bandwidth: f64,
    /// ζ.
    pub damping_ratio: f64,
    pub gains: GravityGainsReport,
    /// The law's conditions hold (the model's are the same for every candidate).
    pub certified: bool,
    /// The smallest relative margin of its conditions (null when one fails).
    pub margin: Option<f64>,
    /// The simulated index I (35) (null: a run did not finish).
    pub index: Option<f64>,
    /// When the last joint settled, s (null: some joint did not).
    pub settling_time: Option<f64>,
    /// The largest overshoot, a fraction of its joint's step.
    pub overshoot_ratio: Option<f64>,
    /// The largest peak torque, a fraction of its joint's u_max.
    pub torque_ratio: Option<f64>,
    /// Certified, settled within `settle_within`, overshoot and torque within limits.
    pub admissible: bool,
    /// On the Pareto front of (margin ↑, index ↓) among the admissible.
    pub pareto: bool,
    /// The margin its PID repairs were made with (the requested one, or larger in
    /// the sweep that shows what more margin costs).
    pub design_margin: f64,
    /// Its law's conditions hold and its simulations meet the aims (settling,
    /// overshoot, torque): admissible but for blockers common to every candidate.
    pub meets_aims: bool,
}

/// The `check` response: the verdict, the bounds used, then the certificate.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct CheckResponse {
    /// The verdict: true exactly when `reasons` is empty.
    pub certified: bool,
    /// What stands in the way of a certificate, by id: failing conditions, then
    /// `bounds.sampled`, `bounds.domain_joint_limits`, `model.prismatic_joint`, ...
    pub reasons: Vec<String>,
    /// The bounds the conditions were evaluated with (for a model robot, with how
    /// each was found: method, domain, gaps).
    pub bounds: BoundsReport,
    /// With `u_max` on a model: the closed loop simulated with the nominal payload,
    /// which checks the commanded torque along the motion (no condition bounds it
    /// there); null otherwise.
    pub verification: Option<crate::sim::SimulationReport>,
    /// The same at each end of the payload range (empty without a range).
    pub payload_verifications: Vec<crate::sim::SimulationReport>,
    /// The motors the certificate is through (their gear ratio's source among it),
    /// null without `motors`.
    pub motors: Option<crate::laws::arimoto::motors::MotorsReport>,
    #[serde(flatten)]
    pub stability: StabilityReport,
}

/// The documented body of `POST /v1/tune`: a law's tune response.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum TuneAnswer {
    Tune(TuneOutcome),
    Decentralised(Box<DecentralisedResponse>),
    TaskSpace(Box<TaskSpaceResponse>),
}

/// The documented body of `POST /v1/check`.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum CheckAnswer {
    Check(Box<CheckResponse>),
    Decentralised(Box<DecentralisedResponse>),
    TaskSpace(Box<TaskSpaceResponse>),
}

/// The documented body of `POST /v1/simulate`.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum SimulateAnswer {
    Simulation(Box<crate::sim::SimulationReport>),
    Decentralised(Box<DecentralisedResponse>),
    TaskSpace(Box<TaskSpaceResponse>),
}
