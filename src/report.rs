//! Outcomes as values: stability conditions, reports, laws.

use serde::Serialize;

use crate::bounds::BoundsMethod;

/// The control law a certificate is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Law {
    /// Kasac et al.: saturated PID without gravity compensation.
    SaturatedPid,
    /// Arimoto–Miyazaki: PID with gravity compensation.
    PidGravityCompensation,
    /// Arimoto–Miyazaki Sec. 1: PD with gravity compensation.
    PdGravityCompensation,
}

impl Law {
    pub fn name(self) -> &'static str {
        match self {
            Law::SaturatedPid => "saturated_pid",
            Law::PidGravityCompensation => "pid_gravity_compensation",
            Law::PdGravityCompensation => "pd_gravity_compensation",
        }
    }
}

/// One sufficient condition of a certificate, as an inequality lhs > rhs.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Condition {
    /// Stable identifier, e.g. `kasac.eq34`.
    pub id: &'static str,
    /// Where the condition comes from, e.g. `Kasac et al., eq. (34)`.
    pub source: &'static str,
    /// The inequality in words and symbols.
    pub statement: &'static str,
    pub lhs: f64,
    pub rhs: f64,
    /// lhs − rhs: positive exactly when the condition holds.
    pub margin: f64,
    pub holds: bool,
}

impl Condition {
    /// The strict inequality `lhs > rhs`.
    pub fn greater(
        id: &'static str,
        source: &'static str,
        statement: &'static str,
        lhs: f64,
        rhs: f64,
    ) -> Self {
        let margin = lhs - rhs;
        Self {
            id,
            source,
            statement,
            lhs,
            rhs,
            margin,
            holds: margin > 0.0,
        }
    }
}

/// One end of the interval of a free Lyapunov parameter α, and the equation that sets it.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct AlphaLimit {
    /// `lower` (α > value) or `upper` (α < value).
    pub kind: &'static str,
    pub value: f64,
    pub source: &'static str,
}

/// The least-squares-nearest gains that satisfy a failed condition with a margin.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct NearestCertified {
    pub kd: Vec<f64>,
    pub ki: Vec<f64>,
    /// √(Σ((K_D,i − K⁰_D,i)/K⁰_D,i)² + Σ((K_I,i − K⁰_I,i)/K⁰_I,i)²).
    pub relative_distance: f64,
    /// The relative margin asked for: k₁λ_m{K_D} ≥ (1 + margin)·λ_M{K_I}·m̄.
    pub required_margin: f64,
    /// k₁λ_m{K_D}/(λ_M{K_I}·m̄) − 1 at the returned gains.
    pub achieved_margin: f64,
    /// Solver used and its status.
    pub solver: String,
    pub solver_status: String,
    pub solver_iterations: u32,
}

/// A certificate: every condition, and whether all of them hold.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct StabilityReport {
    /// True exactly when every condition holds (every margin > 0).
    pub certified: bool,
    /// Every condition holds on the bounds used (`certified` also needs bounds that
    /// are not `sampled`).
    pub conditions_hold: bool,
    pub law: Law,
    /// The kind of bounds the conditions were evaluated with.
    pub bounds_method: BoundsMethod,
    /// What `certified` means given `bounds_method`.
    pub guarantee: &'static str,
    /// The region of the state space the certificate covers.
    pub domain: &'static str,
    pub conditions: Vec<Condition>,
    /// The open interval of the free Lyapunov parameter α that the conditions leave,
    /// when it is non-empty.
    pub alpha_interval: Option<[f64; 2]>,
    /// The limits that make up `alpha_interval`, each with its equation.
    pub alpha_limits: Vec<AlphaLimit>,
    /// Kasac's S_M (47) = k₁λ_m{K_D} − λ_M{K_I}·m̄, for `saturated_pid`.
    pub stability_margin: Option<f64>,
    /// Kasac's Î (49) at these gains, when it is defined (saturated_pid, certified, q_d given).
    pub performance_bound: Option<f64>,
    pub nearest_certified: Option<NearestCertified>,
    /// Explanations: why something is null, what a failure means.
    pub notes: Vec<String>,
}

impl StabilityReport {
    pub(crate) fn from_conditions(
        law: Law,
        bounds_method: BoundsMethod,
        domain: &'static str,
        conditions: Vec<Condition>,
    ) -> Self {
        let conditions_hold = conditions.iter().all(|c| c.holds);
        // A certificate is only as good as its bounds: sampled ones are estimates.
        let certified = conditions_hold && bounds_method != BoundsMethod::Sampled;
        let mut notes = Vec::new();
        if conditions_hold && !certified {
            notes.push("not certified: the conditions hold on sampled bounds, which may under-estimate the robot's suprema; use bounds_method \"sound\" for a certificate".to_string());
        }
        Self {
            certified,
            conditions_hold,
            law,
            bounds_method,
            guarantee: bounds_method.guarantee(),
            domain,
            conditions,
            alpha_interval: None,
            alpha_limits: Vec::new(),
            stability_margin: None,
            performance_bound: None,
            nearest_certified: None,
            notes,
        }
    }

    /// The first condition that fails, if any.
    pub fn first_failure(&self) -> Option<&Condition> {
        self.conditions.iter().find(|c| !c.holds)
    }
}
