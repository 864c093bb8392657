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
    /// lhs − rhs: finite and positive exactly when the condition holds (a non-strict
    /// condition, e.g. the torque limit, says so in its doc).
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
            // A condition on a non-finite number never holds.
            holds: lhs.is_finite() && rhs.is_finite() && margin.is_finite() && margin > 0.0,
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

/// A certificate: every condition, whether all of them hold, and what else stands in
/// the way of a verdict.
///
/// `certified` and `reasons` are the verdict; they are not serialised here, because a
/// response states its verdict once, at its top level (`check`:
/// `contract::CheckResponse`; `tune`: its own `certified` and `reasons`).
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct StabilityReport {
    /// True exactly when `reasons` is empty: every condition holds with a finite
    /// positive margin, the bounds are not `sampled`, and no assumption is broken.
    #[serde(skip)]
    pub certified: bool,
    /// What stands in the way of a certificate, by id: each failing condition, then
    /// `bounds.sampled`, `bounds.domain_joint_limits`, `model.prismatic_joint`,
    /// `model.mass_matrix_not_proved_positive`, ... (empty when certified).
    #[serde(skip)]
    pub reasons: Vec<String>,
    /// Every condition holds on the bounds used (the conditions alone; the verdict
    /// also needs bounds that are not `sampled` and the theorem's assumptions).
    pub conditions_hold: bool,
    pub law: Law,
    /// The kind of bounds the conditions were evaluated with.
    pub bounds_method: BoundsMethod,
    /// What a certificate means given `bounds_method`.
    pub guarantee: &'static str,
    /// The region of the state space the certificate covers.
    pub domain: String,
    /// What the theorem assumes and gaintune does not check (the caller's to ensure).
    pub assumptions: Vec<&'static str>,
    pub conditions: Vec<Condition>,
    /// The open interval of the free Lyapunov parameter α that the conditions leave,
    /// when it is non-empty.
    pub alpha_interval: Option<[f64; 2]>,
    /// The limits that make up `alpha_interval`, each with its equation.
    pub alpha_limits: Vec<AlphaLimit>,
    /// Kasac's S_M (47) = k₁λ_m{K_D} − λ_M{K_I}·m̄, for `saturated_pid`.
    pub stability_margin: Option<f64>,
    /// A proved upper bound of Kasac's index I (35) at these gains (saturated_pid on a
    /// model, conditions holding, q_d given); null otherwise, with the reason in `notes`.
    pub performance_bound: Option<f64>,
    /// Kasac's Î (49) as printed (sufficient m̄ and k₁): an estimate of I.
    pub performance_estimate: Option<f64>,
    pub nearest_certified: Option<NearestCertified>,
    /// Explanations: why something is null, what a failure means.
    pub notes: Vec<String>,
    /// Reasons other than failing conditions (set by [`Self::block`]).
    #[serde(skip)]
    blockers: Vec<String>,
}

impl StabilityReport {
    pub(crate) fn from_conditions(
        law: Law,
        bounds_method: BoundsMethod,
        domain: impl Into<String>,
        conditions: Vec<Condition>,
    ) -> Self {
        let mut report = Self {
            certified: false,
            reasons: Vec::new(),
            conditions_hold: false,
            law,
            bounds_method,
            guarantee: bounds_method.guarantee(),
            domain: domain.into(),
            assumptions: Vec::new(),
            conditions,
            alpha_interval: None,
            alpha_limits: Vec::new(),
            stability_margin: None,
            performance_bound: None,
            performance_estimate: None,
            nearest_certified: None,
            notes: Vec::new(),
            blockers: Vec::new(),
        };
        report.refresh();
        if report.conditions_hold && bounds_method == BoundsMethod::Sampled {
            report.notes.push("not certified: the conditions hold on sampled bounds, which may under-estimate the robot's suprema; use bounds_method \"sound\" for a certificate".to_string());
        }
        report
    }

    /// Recomputes `conditions_hold`, `reasons` and `certified`.
    fn refresh(&mut self) {
        self.conditions_hold = self.conditions.iter().all(|c| c.holds);
        let mut reasons: Vec<String> = self
            .conditions
            .iter()
            .filter(|c| !c.holds)
            .map(|c| c.id.to_string())
            .collect();
        if self.bounds_method == BoundsMethod::Sampled {
            reasons.push("bounds.sampled".into());
        }
        for b in &self.blockers {
            if !reasons.contains(b) {
                reasons.push(b.clone());
            }
        }
        self.certified = reasons.is_empty();
        self.reasons = reasons;
    }

    /// Adds a condition to the certificate (and to the verdict).
    pub fn push_condition(&mut self, condition: Condition) {
        self.conditions.push(condition);
        self.refresh();
    }

    /// Withholds the certificate for `reason` (an id), explained by `note`.
    pub fn block(&mut self, reason: &str, note: impl Into<String>) {
        if !self.blockers.iter().any(|b| b == reason) {
            self.blockers.push(reason.to_string());
        }
        self.notes.push(note.into());
        self.refresh();
    }

    /// The first condition that fails, if any.
    pub fn first_failure(&self) -> Option<&Condition> {
        self.conditions.iter().find(|c| !c.holds)
    }
}
