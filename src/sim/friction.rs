//! The plant's joint friction (issue #27): what the simulated plant carries and
//! what each law's certificate says it covers.

use serde::Serialize;

/// Where one part of the plant's friction comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum FrictionSource {
    /// Neither the request nor the model states it: none.
    None,
    /// The URDF's `<dynamics damping friction>` (issue #27).
    Urdf,
    /// The request's `friction` (which overrides the URDF's).
    Request,
}

/// The plant's joint friction (issue #27): what the simulated plant carries and
/// what the certificate covers. Viscous friction F_v adds to the loop's damping
/// exactly (M q̈ + … = u − F_v q̇ is the law with K_D + F_v); Coulomb friction F_c
/// (simulated as F_c·tanh(q̇/1e-3)) has no bound of the form the theorems need, and
/// withholds the PID laws' certificates (each law's folder says what it covers).
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Friction {
    /// F_v, N m s/rad per joint (N s/m for a prismatic joint).
    pub viscous: Vec<f64>,
    /// F_c, N m per joint (N).
    pub coulomb: Vec<f64>,
    pub viscous_source: FrictionSource,
    pub coulomb_source: FrictionSource,
}

impl Friction {
    /// No friction on `n` joints.
    pub fn none(n: usize) -> Self {
        Self {
            viscous: vec![0.0; n],
            coulomb: vec![0.0; n],
            viscous_source: FrictionSource::None,
            coulomb_source: FrictionSource::None,
        }
    }

    /// Whether any joint has viscous friction.
    pub fn has_viscous(&self) -> bool {
        self.viscous.iter().any(|v| *v > 0.0)
    }

    /// Whether any joint has Coulomb friction.
    pub fn has_coulomb(&self) -> bool {
        self.coulomb.iter().any(|v| *v > 0.0)
    }

    /// A sentence for a report: what friction the plant has and where it came from;
    /// `None` without any.
    pub fn note(&self) -> Option<String> {
        if !self.has_viscous() && !self.has_coulomb() {
            return None;
        }
        let from = |s: FrictionSource| match s {
            FrictionSource::Urdf => {
                "the URDF's <dynamics> (give friction in the request to override it)"
            }
            FrictionSource::Request => "the request",
            FrictionSource::None => "none",
        };
        let list = |v: &[f64]| {
            v.iter()
                .map(|x| crate::format::num(*x))
                .collect::<Vec<_>>()
                .join(", ")
        };
        Some(format!(
            "plant friction: viscous [{}] N m s/rad from {}, Coulomb [{}] N m from {}; the simulated plant carries it (Coulomb as F_c·tanh(q̇/1e-3))",
            list(&self.viscous),
            from(self.viscous_source),
            list(&self.coulomb),
            from(self.coulomb_source)
        ))
    }
}
