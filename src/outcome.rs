//! What the commands answer: the responses of `tune`, `check` and `bounds` (a
//! `simulate` answers [`crate::sim::SimulationReport`]), serialised as they are by
//! every edge (with the provenance keys of `execute`).

use serde::Serialize;

use crate::bounds::{BoundsMethod, RobotBounds};
use crate::laws::LawName;
use crate::laws::kasac::{self, FixedPointStatus};
use crate::optim::CrossCheck;
use crate::report::StabilityReport;
use crate::robot::ModelContext;

use crate::problem::KpSource;

/// The bounds a result used, and how they were obtained.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct BoundsReport {
    pub dof: usize,
    pub lambda_max: f64,
    pub lambda_min: Option<f64>,
    pub k_c: f64,
    pub k_g: f64,
    pub k_m: Option<f64>,
    pub method: BoundsMethod,
    /// For a model robot: how each bound was found (null for given bounds).
    pub detail: Option<crate::robot::BoundsDetail>,
    /// With `motors.rotor_inertia`: the N²J_m per joint added to M's diagonal. The
    /// top-level `lambda_max`/`lambda_min` are then those of M + D; `detail` (and
    /// its `model_hash`) stays the search on the arm without rotors: to record
    /// bounds for a later request, take `gaintune bounds`' output, not these.
    pub reflected_inertia: Option<Vec<f64>>,
}

impl BoundsReport {
    /// The report of bounds computed from a model.
    pub fn with_detail(b: &RobotBounds, model: Option<&ModelContext>) -> Self {
        Self {
            detail: model.map(|m| m.detail.clone()),
            ..Self::from(b)
        }
    }

    /// The report of bounds shifted by the motors' reflected inertia (the
    /// validation's `with_reflected_inertia`), which it then lists; unchanged
    /// without motors or with no rotor inertia.
    pub fn with_motors(mut self, motors: Option<&crate::laws::arimoto::motors::Motors>) -> Self {
        self.reflected_inertia = motors
            .map(|m| m.reflected_inertia())
            .filter(|d| d.iter().any(|x| *x > 0.0));
        self
    }
}

impl From<&RobotBounds> for BoundsReport {
    fn from(b: &RobotBounds) -> Self {
        Self {
            dof: b.dof(),
            lambda_max: b.mass_matrix_max_eigenvalue(),
            lambda_min: b.mass_matrix_min_eigenvalue(),
            k_c: b.coriolis_bound(),
            k_g: b.gravity_lipschitz(),
            k_m: b.inertia_derivative_bound(),
            method: b.method(),
            detail: None,
            reflected_inertia: None,
        }
    }
}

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

/// The gains `tune` returns. `kd`/`ki` are null when no certified gains exist.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct GainsReport {
    pub kp: Vec<f64>,
    pub kp_bar: Vec<f64>,
    pub sigma_p: f64,
    pub s_max: f64,
    pub kd: Option<Vec<f64>>,
    pub ki: Option<Vec<f64>>,
    /// μ_D = λ_M{K_D}/λ_m{K_D}, from `kd_ratio`.
    pub mu_d: f64,
    /// μ_I = λ_M{K_I}/λ_m{K_I}, from `ki_ratio`.
    pub mu_i: f64,
    pub kp_source: KpSource,
}

/// The argmin cross-check of the fixed point.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct CrossCheckReport {
    pub method: &'static str,
    pub start: [f64; 2],
    pub kd: Vec<f64>,
    pub ki: Vec<f64>,
    pub performance_bound: f64,
    /// max(|Δk_Dm|/k_Dm, |Δk_IM|/k_IM) between the fixed point and this minimiser.
    pub relative_difference: f64,
    pub iterations: u64,
    pub termination: String,
    pub converged: bool,
}

impl CrossCheckReport {
    pub fn new(
        result: &CrossCheck,
        start: (f64, f64),
        kd: Vec<f64>,
        ki: Vec<f64>,
        relative_difference: f64,
    ) -> Self {
        Self {
            method: "argmin Nelder–Mead on (ln k_Dm, ln k_IM)",
            start: [start.0, start.1],
            kd,
            ki,
            performance_bound: result.performance_bound,
            relative_difference,
            iterations: result.iterations,
            termination: result.termination.clone(),
            converged: result.converged,
        }
    }
}

/// How the minimisation of Î went.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct OptimizerReport {
    pub method: &'static str,
    pub status: FixedPointStatus,
    pub converged: bool,
    pub iterations: u32,
    pub tolerance: f64,
    pub max_iterations: u32,
    /// Relative residual of (54)–(55) at the returned point.
    pub residual: f64,
    /// max(|∂Î/∂k_Dm|·k_Dm, |∂Î/∂k_IM|·k_IM)/Î at the returned point.
    pub relative_gradient: Option<f64>,
    pub cross_check: Option<CrossCheckReport>,
    /// The constants Î was minimised with (`optimizer.formulas`).
    pub formulas: kasac::Formulas,
}

/// Torque at the start of the move, against the limit.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TorqueReport {
    pub u_max: Option<Vec<f64>>,
    /// |u(0)| = |ψ_P(q̃(0))·q̃(0)| per joint (Kasac (10), (56)).
    pub initial_torque: Vec<f64>,
    pub within_limit: Option<bool>,
    /// With u_max, when Kasac's k₁ condition fails (λ_m{K_P} ≤ √n·k_g): what the
    /// torque limits allow. Null otherwise.
    pub feasibility: Option<TorqueFeasibility>,
}

/// What would make Kasac's saturated PID feasible under the torque limits
/// (`kasac::tune::torque_feasibility`): every joint needs K_P,i > √n·k_g (Property 5,
/// sufficient form) and a proportional torque K_P,i|Δᵢ| + K̄_P,i·shaped_peak(|Δᵢ|)
/// within u_max,i; one k_g for the whole arm binds the weakest joint.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TorqueFeasibility {
    /// √n·k_g, N m/rad: what λ_m{K_P} must exceed.
    pub kp_threshold: f64,
    /// |q_d − q0| per joint, rad: the requested steps.
    pub requested_step: Vec<f64>,
    /// Per joint, rad: the steps its torque limit allows with some K_P,i above the
    /// threshold (K_P set per joint) are those below this (the supremum).
    pub largest_step: Vec<f64>,
    /// The same step on every joint is allowed below this, rad (the least of
    /// `largest_step`; what (57)'s one K_P rule allows for equal steps).
    pub largest_step_eq57: f64,
    /// Per joint, N m: the limit must exceed this for the requested steps; with K_P
    /// from (57) (no `controller.kp`) also √n·k_g·maxⱼ|Δⱼ|, as (57) divides every
    /// joint's limit by the largest step.
    pub least_u_max: Vec<f64>,
    /// When every requested step is allowed: a K_P per joint that meets both
    /// conditions (the midpoint of the threshold and the torque-limited ceiling), to
    /// give as `controller.kp`. Null when the steps or limits must change.
    pub suggested_kp: Option<Vec<f64>>,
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

/// The `tune` response.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TuneResponse {
    /// The verdict: the certificate's conditions and assumptions, its bounds, and on a
    /// model the verification run. True exactly when `reasons` is empty.
    pub certified: bool,
    /// What stands in the way, by id: failing conditions (`kasac.eq34`, ...),
    /// `bounds.sampled`, `model.*`, and `verification.*` (`not_settled`, `diverged`,
    /// `budget_exhausted`, `torque_limit_exceeded`, `not_run`).
    pub reasons: Vec<String>,
    pub gains: GainsReport,
    /// A proved upper bound of the index I (35) at the returned gains, for a start
    /// at rest at q0 (Kasac Sec. 4 with the exact V(0); `kasac::proved_index_bound`):
    /// on a model robot whose certificate conditions hold; otherwise null (`notes`
    /// says why).
    pub performance_bound: Option<f64>,
    /// Kasac's Î (49) as printed, at the returned gains: the quantity the optimiser
    /// minimises, an estimate of I (a bound only where (41)–(42) are).
    pub performance_estimate: Option<f64>,
    pub stability: StabilityReport,
    pub bounds: BoundsReport,
    pub optimizer: OptimizerReport,
    pub torque: TorqueReport,
    /// Simulation of the closed loop on a model; null for a bounds-only robot.
    pub verification: Option<crate::sim::SimulationReport>,
    /// On a model with a payload range: the plant simulated at each end of it (the
    /// controller knows nothing of the payload; the certificate covers the range).
    pub payload_verifications: Vec<crate::sim::SimulationReport>,
    pub notes: Vec<String>,
}

/// What `tune`, `check` and `simulate` answer for Bestaoui's decentralised laws.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct DecentralisedResponse {
    pub law: LawName,
    /// Which command answered.
    pub mode: crate::problem::CommandKind,
    /// Always false: the paper's theorem (Sec. 5) is qualitative (its μ₀ and the
    /// initial-error ball use constants it does not define), so gaintune issues no
    /// certificate for these laws. `reasons` says so.
    pub certified: bool,
    pub reasons: Vec<String>,
    pub joints: Vec<String>,
    /// The tip link of a URDF's chain (where the payload sits), null for a preset.
    pub tip: Option<String>,
    /// "preset stanford_arm_3", "urdf `<name>`".
    pub source: String,
    pub motion: DecentralisedMotion,
    pub gains: DecentralisedGains,
    pub stability: crate::laws::bestaoui::stability::StabilityQuantities,
    /// `tune`: the cost J(p) over the pole range and the pole chosen.
    pub pole_tuning: Option<crate::laws::bestaoui::tune::PoleTuning>,
    /// `tune` with `pole_search.delta_tolerance`: J at the chosen pole for each Δ
    /// tried, and the Δ chosen (the largest within the tolerance).
    pub delta_search: Option<DeltaSearch>,
    /// `tune` (at the chosen pole) and `simulate`: the tracking run.
    pub verification: Option<TrackingReport>,
    pub notes: Vec<String>,
}

/// The search over Δ at the chosen pole.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct DeltaSearch {
    /// [Δ, J(p, Δ)] for each Δ tried, s and the cost's unit.
    pub costs: Vec<[f64; 2]>,
    pub tolerance: f64,
    pub chosen: f64,
}

/// The motion the regulators track.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct DecentralisedMotion {
    pub q0: Vec<f64>,
    pub q_d: Vec<f64>,
    pub v_max: Vec<f64>,
    pub a_max: Vec<f64>,
    /// The arrival time t_f, s.
    pub arrival: f64,
}

/// The gain schedules: p, Δ, the inertia schedule (17)–(19) and the gains (22)/(25)
/// at the start, middle and end of the motion.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct DecentralisedGains {
    pub pole: f64,
    pub delta: f64,
    pub variant: crate::laws::bestaoui::Variant,
    pub schedule: crate::laws::bestaoui::InertiaSchedule,
    /// K_p, K_v, K_I per joint at τ = 0, ½ and 1 (K_I zero for PD).
    pub kp: [Vec<f64>; 3],
    pub kv: [Vec<f64>; 3],
    pub ki: [Vec<f64>; 3],
}

/// A tracking run's report.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct TrackingReport {
    pub status: crate::sim::tracking::TrackingStatus,
    /// Tracked within the settling band at the end and within the torque limit.
    pub passed: bool,
    pub t_final: f64,
    /// RK4 step δ, s.
    pub dt: f64,
    pub steps: usize,
    /// Updates of the discrete level (every Δ).
    pub updates: usize,
    /// The payload the simulated arm carried, kg.
    pub plant_payload: f64,
    pub max_joint_error: f64,
    pub max_cartesian_error: f64,
    pub rms_joint_error: f64,
    pub final_joint_error: f64,
    /// The oscillation measure of the pole search (see `pole_tuning`).
    pub oscillation: f64,
    /// Largest (qᵢ − q_d,i)·sign of the step after t_f, per joint.
    pub overshoot: Vec<f64>,
    pub peak_torque: Vec<f64>,
    pub torque_limit_exceeded: bool,
    /// Every 10 ms: t, q, q_d, u.
    pub trajectory: crate::sim::observers::Recording,
}

/// What `tune`, `check` and `simulate` answer for the task-space PID
/// (Arimoto–Miyazaki Sec. 4, [`crate::laws::task_space`]).
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct TaskSpaceResponse {
    pub law: LawName,
    /// Which command answered.
    pub mode: crate::problem::CommandKind,
    /// Always false: Sec. 4's domain Ω is not sized by the paper and JJᵀ ≻ 0 along the
    /// motion is assumed, so gaintune issues no certificate for this law.
    pub certified: bool,
    /// `task_space.no_certificate`, then each failing condition,
    /// `verification.*` (`singular_posture` among them) and `tuning.no_design`.
    pub reasons: Vec<String>,
    pub joints: Vec<String>,
    /// The tip link of a URDF's chain (the point y is of), null for a preset.
    pub tip: Option<String>,
    pub source: String,
    /// The task axes, in the order of `y_d`, the gains and the trajectory's `y`.
    pub axes: Vec<crate::laws::task_space::Axis>,
    /// y₀, m.
    pub y_d: Vec<f64>,
    pub q0: Vec<f64>,
    /// The tip on the axes at q0, m.
    pub y0: Vec<f64>,
    /// The gains given (`check`, `simulate`) or designed (`tune`); null when `tune`
    /// found no design (J(q0) singular).
    pub gains: Option<crate::laws::task_space::TaskSpaceGains>,
    /// Conditions 1–2 of (58) and the α interval's existence, on the robot's bounds.
    pub conditions: Vec<crate::report::Condition>,
    /// (α_lo, α_hi) when nonempty.
    pub alpha_interval: Option<[f64; 2]>,
    /// What Sec. 4 leaves qualitative.
    pub not_checked: Vec<String>,
    pub bounds: BoundsReport,
    /// `tune`: the bandwidths tried and the one chosen.
    pub tuning: Option<crate::laws::task_space::answer::TaskTuning>,
    /// `tune` and `simulate`: the run.
    pub verification: Option<crate::laws::task_space::answer::TaskSpaceRun>,
    pub notes: Vec<String>,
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
