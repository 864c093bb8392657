//! Outcomes as values: stability conditions and the certificate's report.

use serde::Serialize;

use crate::bounds::{BoundsMethod, RobotBounds};
use crate::laws::{LawName, kasac};
use crate::robot::ModelContext;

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

/// The commanded torque bounded over the whole set a certificate keeps the state in
/// (issue #28, item 2; `laws::arimoto::region`, "The torque on the set"): a proof,
/// not a simulation, that no state of the set saturates. Informational: the
/// certificate's domain is the one start, whose run the simulation checks against
/// u_max; when `proved` the simulation only confirms it.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TorqueOnSet {
    /// Every |uᵢ| over the set is below u_max,i (`fraction` < 1).
    pub proved: bool,
    /// maxᵢ bound_i/u_max,i.
    pub fraction: f64,
    /// The proved bound of |uᵢ| on the set, N m per joint.
    pub bound: Vec<f64>,
    /// Its gravity part, sup |ĝᵢ| over the set's configurations, N m.
    pub gravity: Vec<f64>,
    /// The integral term |K_I,i ηᵢ| bounded on the set, N m (issue #31, part 4): an
    /// integral clamp at or above it never acts on a certified motion.
    pub integral: Vec<f64>,
    /// The set it holds on.
    pub set: &'static str,
}

/// The largest `controller_rate` a request may give, Hz (`contract::validation`;
/// the exports say when a certificate needs more).
pub const MAX_CONTROLLER_RATE: f64 = 1e6;

/// The least f64 rate r with 1/r < h, for a period h > 0: 1/h, or the next floats up
/// when 1/(1/h) rounds back to h or above (a review found a `controller_rate` of
/// exactly the reported `min_rate` refused by the strict condition). None for a
/// period that is not positive and finite.
pub fn least_certified_rate(h: f64) -> Option<f64> {
    if !(h.is_finite() && h > 0.0) {
        return None;
    }
    let mut r = 1.0 / h;
    for _ in 0..8 {
        if !r.is_finite() {
            return None;
        }
        if 1.0 / r < h {
            return Some(r);
        }
        r = r.next_up();
    }
    None
}

/// The sampled-data certificate (issue #31; `laws::arimoto::sampled`): the longest
/// interval between a digital controller's updates, the whole torque held in between
/// (zero-order hold, gravity term included), for which the certificate still holds.
/// Informational unless the request gives `controller_rate`: then the condition
/// `sampled.period_within_certified` decides.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct SampledData {
    /// The longest interval h between updates that the claim certifies, s (every
    /// sequence of intervals ≤ h, so jitter below it too); null when none is.
    pub max_period: Option<f64>,
    /// The least update rate certified, Hz: 1/max_period, raised by the last bits
    /// where needed so that a `controller_rate` of exactly it passes the strict
    /// `sampled.period_within_certified` ([`least_certified_rate`]).
    pub min_rate: Option<f64>,
    /// The request's update interval 1/controller_rate, s, when it gives one.
    pub controller_period: Option<f64>,
    /// The Lyapunov function's α and ε at which h is proved (the gravity laws: α of
    /// W (29), ε of (S2), `laws::arimoto::sampled`; the saturated PID: α of Kasac's V
    /// (20)–(21), ε of (K2), `laws::kasac::sampled`).
    pub alpha: Option<f64>,
    pub epsilon: Option<f64>,
    /// J: the level the sampled loop's state stays under, of W (29) for the gravity
    /// laws (W̄), of Kasac's V (20)–(21) for the saturated PID (V̄).
    pub level: Option<f64>,
    /// v̄, rad/s: the bound of ‖q̇‖ on that set, which with k_c sets most of h.
    pub velocity_bound: Option<f64>,
    /// The controller's integral term |K_I,i ξ̂ᵢ| bounded on that set, N m per joint
    /// (the PID; null for the PD): an integral clamp at or above it (and at or above
    /// `torque_on_set.integral`) never acts on a motion the claim covers. For the
    /// saturated PID, |K_I,i ν̂ᵢ|, the gravity at the target it holds included.
    pub integral_bound: Option<Vec<f64>>,
    /// What the claim covers and what it does not.
    pub covers: &'static str,
    /// Why no period is certified (when `max_period` is null).
    pub reason: Option<String>,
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
    pub law: LawName,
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
    /// when it is non-empty; [α, α] for a certificate proved at one α (the motion's
    /// region, `laws::arimoto::region`, whose admissible α need not be an interval).
    pub alpha_interval: Option<[f64; 2]>,
    /// The limits that make up `alpha_interval`, each with its equation.
    pub alpha_limits: Vec<AlphaLimit>,
    /// The fields only Kasac's law has (`stability_margin`, `performance_bound`,
    /// `performance_estimate`, `nearest_certified`), at this level of the JSON;
    /// absent for the other laws.
    #[serde(flatten)]
    #[schema(value_type = kasac::ReportFields)]
    pub kasac: Option<kasac::ReportFields>,
    /// The torque bounded on the certified set (the motion domain's PID only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_on_set: Option<TorqueOnSet>,
    /// The longest controller period the certificate holds at (the gravity laws).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sampled_data: Option<SampledData>,
    /// Explanations: why something is null, what a failure means.
    pub notes: Vec<String>,
    /// Reasons other than failing conditions (set by [`Self::block`]).
    #[serde(skip)]
    blockers: Vec<String>,
}

impl StabilityReport {
    pub(crate) fn from_conditions(
        law: LawName,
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
            kasac: None,
            torque_on_set: None,
            sampled_data: None,
            notes: Vec::new(),
            blockers: Vec::new(),
        };
        report.refresh();
        if report.conditions_hold && bounds_method == BoundsMethod::Sampled {
            report.notes.push("not certified: the conditions hold on sampled bounds, which may under-estimate the robot's suprema; use bounds_method \"sound\" for a certificate".to_string());
        }
        if bounds_method == BoundsMethod::Recorded {
            report.notes.push("not certified: the recorded bounds were not proved for this model within the request's work limit (bounds.recorded_not_proved); the conditions are evaluated on them as a claim. Give more time (--work-time-limit, bounds_options.time_limit) or let the service's cache hold the model's bounds, or drop the record to compute them".to_string());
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
        match self.bounds_method {
            BoundsMethod::Sampled => reasons.push("bounds.sampled".into()),
            BoundsMethod::Recorded => reasons.push("bounds.recorded_not_proved".into()),
            BoundsMethod::Given | BoundsMethod::Sound => {}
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

    /// Takes a condition out of the certificate (and out of the verdict): a law that
    /// replaces a check by a stronger one.
    pub fn remove_condition(&mut self, id: &str) {
        self.conditions.retain(|c| c.id != id);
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

    /// Whether [`Self::block`] withheld the certificate for `reason`.
    pub fn is_blocked_by(&self, reason: &str) -> bool {
        self.blockers.iter().any(|b| b == reason)
    }

    /// The proved upper bound of the index I (35) the certificate carries, if any
    /// (Kasac's, on a model).
    pub fn proved_index_bound(&self) -> Option<f64> {
        self.kasac.as_ref().and_then(|k| k.performance_bound)
    }

    /// The first condition that fails, if any.
    pub fn first_failure(&self) -> Option<&Condition> {
        self.conditions.iter().find(|c| !c.holds)
    }
}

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

#[cfg(test)]
mod tests {
    /// The least certified rate's period is below h, and it is 1/h to a few ulps.
    #[test]
    fn the_least_certified_rate_is_just_above_one_over_the_period() {
        let mut h = 1e-9;
        while h < 10.0 {
            let r = super::least_certified_rate(h).expect("a rate");
            assert!(1.0 / r < h, "{h}: {r}");
            assert!(r <= (1.0 / h) * (1.0 + 1e-15), "{h}: {r}");
            h *= 1.000_37;
        }
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 5e-324] {
            assert!(super::least_certified_rate(bad).is_none(), "{bad}");
        }
    }
}
