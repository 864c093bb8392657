//! Dynamic bounds of a robot: the few constants the stability conditions need.
//!
//! All bounds hold over the whole configuration space the robot moves in:
//! - λ_max{M}, λ_min{M}: extreme eigenvalues of the inertia matrix M(q) (Kasac (3)),
//! - k_c: ‖C(q, q̇)q̇‖ ≤ k_c‖q̇‖² (Kasac (6)),
//! - k_g: ‖g(x) − g(y)‖ ≤ k_g‖x − y‖ (Kasac (7)),
//! - k_m: ‖Σ_k x_k ∂M/∂q_k(q)‖₂ ≤ k_m‖x‖ for all q, x (used by the Arimoto–Miyazaki PID
//!   condition (34)).
//!
//! A certificate is only as good as these numbers, so every [`RobotBounds`] carries
//! its [`BoundsMethod`]: given by the user, proved (`sound`), or estimated (`sampled`).

use serde::Serialize;

/// Largest magnitude gaintune accepts for any input number. Products of two such
/// numbers stay far inside f64, so no condition or bound overflows.
pub const MAX_MAGNITUDE: f64 = 1e12;

/// Largest number of joints gaintune accepts.
pub const MAX_DOF: usize = 64;

/// How a set of bounds was obtained. Reported with every result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum BoundsMethod {
    /// Supplied by the user: the certificate holds if they are true bounds.
    Given,
    /// Guaranteed bounds computed from a model (upper bounds, lower for λ_min).
    Sound,
    /// Estimates from sampling a model: may under-estimate; never a guarantee.
    Sampled,
    /// Recorded with a model's hash by an earlier `bounds` run, and not proved for
    /// this request (its search ran out of the work limit before every box was
    /// within the recorded values): never certifies (`bounds.recorded_not_proved`).
    /// A record the search proves is [`BoundsMethod::Sound`].
    Recorded,
}

impl BoundsMethod {
    /// The contract's name: `given`, `sound`, `sampled` or `recorded`.
    pub fn name(self) -> &'static str {
        match self {
            BoundsMethod::Given => "given",
            BoundsMethod::Sound => "sound",
            BoundsMethod::Sampled => "sampled",
            BoundsMethod::Recorded => "recorded",
        }
    }

    /// What a certificate built on bounds of this kind means, in one sentence.
    pub fn guarantee(self) -> &'static str {
        match self {
            BoundsMethod::Given => {
                "conditional: holds if the given bounds are true bounds of the robot over every configuration (a full turn of each joint, all revolute)"
            }
            BoundsMethod::Sound => "guaranteed: the bounds are proved upper bounds of the model",
            BoundsMethod::Sampled => {
                "estimate only: sampled bounds may under-estimate the suprema, so this is not a guarantee"
            }
            BoundsMethod::Recorded => {
                "conditional: holds if the recorded bounds are true bounds of the model; the search that proves a record did not finish within the request's work limit, so they are a claim, not a proof"
            }
        }
    }
}

/// Why a bound was rejected. Carries the field name (as in the JSON contract) and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {}", self.field(), self.detail())]
pub enum BoundsError {
    NotFinite { field: &'static str, value: f64 },
    NotPositive { field: &'static str, value: f64 },
    Negative { field: &'static str, value: f64 },
    TooLarge { field: &'static str, value: f64 },
    MinAboveMax { lambda_min: f64, lambda_max: f64 },
    Dof { dof: usize },
}

/// The sign a number must have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sign {
    /// > 0
    Positive,
    /// ≥ 0
    NonNegative,
    /// any sign
    Any,
}

impl BoundsError {
    /// The contract's field name of the offending value.
    pub fn field(&self) -> &'static str {
        match self {
            BoundsError::NotFinite { field, .. }
            | BoundsError::NotPositive { field, .. }
            | BoundsError::Negative { field, .. }
            | BoundsError::TooLarge { field, .. } => field,
            BoundsError::MinAboveMax { .. } => "lambda_min",
            BoundsError::Dof { .. } => "dof",
        }
    }

    /// Why the value is rejected, with the value, without the field name.
    pub fn detail(&self) -> String {
        match self {
            BoundsError::NotFinite { value, .. } => format!("must be finite, got {value}"),
            BoundsError::NotPositive { value, .. } => format!("must be > 0, got {value}"),
            BoundsError::Negative { value, .. } => format!("must be ≥ 0, got {value}"),
            BoundsError::TooLarge { value, .. } => {
                format!("magnitude must be ≤ {MAX_MAGNITUDE:e}, got {value}")
            }
            BoundsError::MinAboveMax {
                lambda_min,
                lambda_max,
            } => format!("must be ≤ lambda_max = {lambda_max}, got {lambda_min}"),
            BoundsError::Dof { dof } => format!("must be between 1 and {MAX_DOF}, got {dof}"),
        }
    }
}

/// Validated dynamic bounds. Construct with [`RobotBounds::new`]; every instance is
/// finite, in range, and has λ_min ≤ λ_max.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotBounds {
    dof: usize,
    mass_matrix_max_eigenvalue: f64,
    mass_matrix_min_eigenvalue: Option<f64>,
    coriolis_bound: f64,
    gravity_lipschitz: f64,
    inertia_derivative_bound: Option<f64>,
    /// g_max,i ≥ sup_q |gᵢ(q)|, N m per joint, when given (bounds without a model).
    gravity_torque_max: Option<Vec<f64>>,
    method: BoundsMethod,
}

/// The raw numbers, as the contract names them (`lambda_max`, `k_c`, ...).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundsInput {
    pub dof: usize,
    /// λ_max{M} in kg m², > 0.
    pub lambda_max: f64,
    /// λ_min{M} in kg m², > 0 and ≤ λ_max, optional.
    pub lambda_min: Option<f64>,
    /// k_c in kg m², ≥ 0 (0 only for arms without Coriolis terms, e.g. one joint).
    pub k_c: f64,
    /// k_g in N m/rad, ≥ 0 (0 for an arm moving in a horizontal plane).
    pub k_g: f64,
    /// k_m in kg m²/rad, ≥ 0, optional.
    pub k_m: Option<f64>,
}

impl RobotBounds {
    /// Validates every field; the first offending field is returned. Use
    /// [`RobotBounds::validate`] to get all of them.
    pub fn new(input: BoundsInput, method: BoundsMethod) -> Result<Self, BoundsError> {
        match Self::validate(input, method) {
            Ok(b) => Ok(b),
            Err(mut errors) => Err(errors.remove(0)),
        }
    }

    /// Validates every field and returns every offending one.
    pub fn validate(input: BoundsInput, method: BoundsMethod) -> Result<Self, Vec<BoundsError>> {
        let mut errors = Vec::new();
        if input.dof == 0 || input.dof > MAX_DOF {
            errors.push(BoundsError::Dof { dof: input.dof });
        }
        let mut check = |field: &'static str, value: f64, strictly_positive: bool| {
            let sign = if strictly_positive {
                Sign::Positive
            } else {
                Sign::NonNegative
            };
            if let Err(e) = check_number(field, value, sign) {
                errors.push(e);
                false
            } else {
                true
            }
        };
        let max_ok = check("lambda_max", input.lambda_max, true);
        let min_ok = input
            .lambda_min
            .is_none_or(|v| check("lambda_min", v, true));
        check("k_c", input.k_c, false);
        check("k_g", input.k_g, false);
        if let Some(v) = input.k_m {
            check("k_m", v, false);
        }
        if let (true, true, Some(lambda_min)) = (max_ok, min_ok, input.lambda_min)
            && lambda_min > input.lambda_max
        {
            errors.push(BoundsError::MinAboveMax {
                lambda_min,
                lambda_max: input.lambda_max,
            });
        }
        if !errors.is_empty() {
            return Err(errors);
        }
        Ok(Self {
            dof: input.dof,
            mass_matrix_max_eigenvalue: input.lambda_max,
            mass_matrix_min_eigenvalue: input.lambda_min,
            coriolis_bound: input.k_c,
            gravity_lipschitz: input.k_g,
            inertia_derivative_bound: input.k_m,
            gravity_torque_max: None,
            method,
        })
    }

    /// These bounds with a per-joint bound on the gravity torque, g_max,i ≥
    /// sup_q |gᵢ(q)| (N m; `robot.bounds.gravity_max`, validated by the contract: one
    /// finite entry ≥ 0 per joint): what a torque limit's statics are checked against
    /// when there is no model (`commands::finish_certificate`).
    pub fn with_gravity_torque_max(mut self, gravity_max: Vec<f64>) -> Self {
        self.gravity_torque_max = Some(gravity_max);
        self
    }

    /// The bounds of M + D for a constant diagonal D ⪰ 0 with entries in
    /// [d_min, d_max] (a rotor's reflected inertia): λ_max + d_max and λ_min + d_min
    /// by Weyl's inequalities (an unknown λ_min{M} counting as 0, since M ⪰ 0), each
    /// sum rounded outward (one ulp up, resp. down);
    /// k_c, k_g and k_m unchanged (D does not depend on q). The method stays (sound
    /// bounds stay proved).
    pub fn with_constant_diagonal(&self, d_min: f64, d_max: f64) -> Result<Self, BoundsError> {
        Self::new(
            BoundsInput {
                dof: self.dof,
                lambda_max: (self.mass_matrix_max_eigenvalue + d_max).next_up(),
                // M ⪰ 0 always (a kinetic energy), so an unknown λ_min{M} counts as
                // 0 once D > 0 makes the sum positive.
                lambda_min: match (self.mass_matrix_min_eigenvalue, d_min > 0.0) {
                    (l, true) => Some((l.unwrap_or(0.0).max(0.0) + d_min).next_down()),
                    (l, false) => l,
                },
                k_c: self.coriolis_bound,
                k_g: self.gravity_lipschitz,
                k_m: self.inertia_derivative_bound,
            },
            self.method,
        )
        .map(|b| Self {
            gravity_torque_max: self.gravity_torque_max.clone(),
            ..b
        })
    }

    /// The same bounds under another method: recorded bounds once a search has
    /// proved them ([`BoundsMethod::Sound`]) or failed to within the request's work
    /// limit ([`BoundsMethod::Recorded`]).
    pub fn with_method(mut self, method: BoundsMethod) -> Self {
        self.method = method;
        self
    }

    /// Number of joints n.
    pub fn dof(&self) -> usize {
        self.dof
    }
    /// λ_max{M} (Kasac's λ_M{M}), kg m²: the largest eigenvalue of M(q) over all q.
    pub fn mass_matrix_max_eigenvalue(&self) -> f64 {
        self.mass_matrix_max_eigenvalue
    }
    /// λ_min{M}, kg m²: the smallest eigenvalue of M(q) over all q, when known.
    pub fn mass_matrix_min_eigenvalue(&self) -> Option<f64> {
        self.mass_matrix_min_eigenvalue
    }
    /// k_c, kg m²: ‖C(q, q̇)q̇‖ ≤ k_c‖q̇‖² (Kasac (6)).
    pub fn coriolis_bound(&self) -> f64 {
        self.coriolis_bound
    }
    /// k_g, N m/rad: Lipschitz constant of the gravity torque g(q) (Kasac (7)).
    pub fn gravity_lipschitz(&self) -> f64 {
        self.gravity_lipschitz
    }
    /// k_m, kg m²/rad: bound on the inertia derivative, ‖Σ_k x_k ∂M/∂q_k‖₂ ≤ k_m‖x‖.
    pub fn inertia_derivative_bound(&self) -> Option<f64> {
        self.inertia_derivative_bound
    }
    /// g_max,i ≥ sup_q |gᵢ(q)|, N m per joint, when given with bounds-only robots.
    pub fn gravity_torque_max(&self) -> Option<&[f64]> {
        self.gravity_torque_max.as_deref()
    }
    /// How these bounds were obtained.
    pub fn method(&self) -> BoundsMethod {
        self.method
    }
}

/// The one range rule for every input number: finite, of the given sign, and at most
/// [`MAX_MAGNITUDE`] in magnitude.
pub fn check_number(field: &'static str, value: f64, sign: Sign) -> Result<(), BoundsError> {
    if !value.is_finite() {
        Err(BoundsError::NotFinite { field, value })
    } else if sign == Sign::Positive && value <= 0.0 {
        Err(BoundsError::NotPositive { field, value })
    } else if sign == Sign::NonNegative && value < 0.0 {
        Err(BoundsError::Negative { field, value })
    } else if value.abs() > MAX_MAGNITUDE {
        Err(BoundsError::TooLarge { field, value })
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input() -> BoundsInput {
        BoundsInput {
            dof: 2,
            lambda_max: 1.33,
            lambda_min: None,
            k_c: 0.7,
            k_g: 75.46,
            k_m: None,
        }
    }

    #[test]
    fn accepts_kasac_constants() {
        let b = RobotBounds::new(input(), BoundsMethod::Given).unwrap();
        assert_eq!(b.mass_matrix_max_eigenvalue(), 1.33);
        assert_eq!(b.method(), BoundsMethod::Given);
    }

    #[test]
    fn reports_every_offending_field() {
        let bad = BoundsInput {
            lambda_max: -1.0,
            k_c: f64::NAN,
            k_g: -2.0,
            ..input()
        };
        let errors = RobotBounds::validate(bad, BoundsMethod::Given).unwrap_err();
        let fields: Vec<_> = errors.iter().map(|e| e.field()).collect();
        assert_eq!(fields, ["lambda_max", "k_c", "k_g"]);
    }

    #[test]
    fn lambda_min_above_lambda_max_is_rejected() {
        let bad = BoundsInput {
            lambda_min: Some(2.0),
            ..input()
        };
        assert_eq!(
            RobotBounds::new(bad, BoundsMethod::Given).unwrap_err(),
            BoundsError::MinAboveMax {
                lambda_min: 2.0,
                lambda_max: 1.33
            }
        );
    }
}
