//! The decentralised laws' own part of a request (issue #29): the pole and Δ in
//! `controller`, the motion's limits (`motion`) and `tune`'s pole search
//! (`pole_search`), their wire types and their validation, each error with its
//! pointer. The contract validates what every request shares and calls these.

use serde::Deserialize;

use super::problem::decentralised_defaults as d;
use crate::bounds::Sign;
use crate::laws::{CommandKind, RawController};
use crate::validate::{Checker, PerJoint};

/// The point-to-point motion from `q0` to `q_d` (Bestaoui Sec. 6: 5 and 7.5).
#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawMotion {
    /// Largest joint speed, rad/s (m/s for a prismatic joint), per joint: default 5.
    pub v_max: Option<PerJoint>,
    /// Largest joint acceleration, rad/s² (m/s²), per joint: default 7.5.
    pub a_max: Option<PerJoint>,
}

/// The pole search of the decentralised laws' `tune`.
#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawPoleSearch {
    /// [p_lo, p_hi], 1/s, both negative: default [−80, −5].
    pub range: Option<Vec<f64>>,
    /// Poles on the reported curve: default 12, an integer from 3 to 60.
    pub grid: Option<f64>,
    /// w of the cost RMS(‖e‖) + w·oscillation: default 1, from 0 to 100.
    pub oscillation_weight: Option<f64>,
    /// When given, `tune` also picks the largest Δ whose cost at the chosen pole is
    /// within this relative tolerance of the cost at the shortest Δ tried (from 0 to
    /// 10, e.g. 0.1 for 10 %).
    pub delta_tolerance: Option<f64>,
}

/// `controller`'s part for the decentralised laws: the other laws' gains refused,
/// the pole p (required but for `tune`, which searches it) and Δ. `None` where a
/// field is wrong (its error pushed); the pole is `Some(None)` for a `tune` that
/// searches it.
pub fn controller_part(
    c: &mut Checker,
    ctl: &RawController,
    kind: CommandKind,
) -> (Option<Option<f64>>, Option<f64>) {
    let why = "not used by the decentralised laws";
    for (pointer, v) in [
        ("/controller/kp", &ctl.kp),
        ("/controller/kp_bar", &ctl.kp_bar),
        ("/controller/kd", &ctl.kd),
        ("/controller/ki", &ctl.ki),
        ("/controller/kd_ratio", &ctl.kd_ratio),
        ("/controller/ki_ratio", &ctl.ki_ratio),
    ] {
        c.forbid(
            pointer,
            v,
            "the decentralised laws' gains come from the pole and the inertia schedule (22), (25)",
        );
    }
    c.forbid("/controller/sigma_p", &ctl.sigma_p, why);
    c.forbid("/controller/s_max", &ctl.s_max, why);
    let pole = match (ctl.pole, kind) {
        (None, CommandKind::Tune) => Some(None),
        (None, _) => {
            c.push(
                "/controller/pole",
                "required: the pole p < 0, 1/s (e.g. -30)",
            );
            None
        }
        (Some(p), _) if p.is_finite() && (-1e4..=-1e-3).contains(&p) => Some(Some(p)),
        (Some(p), _) => {
            c.push(
                "/controller/pole",
                format!("must be negative, between -10000 and -0.001 1/s, got {p}"),
            );
            None
        }
    };
    let delta = c
        .optional("/controller/delta", ctl.delta, Sign::Positive, d::DELTA)
        .filter(|v| {
            let ok = *v <= 600.0;
            if !ok {
                c.push(
                    "/controller/delta",
                    format!("must be at most 600 s, got {v}"),
                );
            }
            ok
        });
    (pole, delta)
}

/// `motion`: the largest joint speed and acceleration, per joint (defaults 5 rad/s
/// and 7.5 rad/s², Bestaoui Sec. 6).
pub fn motion_limits(
    c: &mut Checker,
    motion: Option<&RawMotion>,
    dof: Option<usize>,
) -> (Option<Vec<f64>>, Option<Vec<f64>>) {
    let motion = motion.cloned().unwrap_or_default();
    let v_max = c.per_joint_or(
        "/motion/v_max",
        motion.v_max.as_ref(),
        dof,
        Sign::Positive,
        d::V_MAX,
    );
    let a_max = c.per_joint_or(
        "/motion/a_max",
        motion.a_max.as_ref(),
        dof,
        Sign::Positive,
        d::A_MAX,
    );
    (v_max, a_max)
}

/// `tune`'s pole search, validated: each field `None` when wrong (its error pushed).
pub struct PoleSearch {
    /// [p_lo, p_hi], 1/s.
    pub pole_range: Option<[f64; 2]>,
    pub grid: Option<usize>,
    pub oscillation_weight: Option<f64>,
    /// `Some(None)`: no Δ search.
    pub delta_tolerance: Option<Option<f64>>,
}

/// `pole_search`, with the defaults of `decentralised_defaults`.
pub fn pole_search(c: &mut Checker, search: Option<&RawPoleSearch>) -> PoleSearch {
    let search = search.cloned().unwrap_or_default();
    let pole_range = match &search.range {
        None => Some(d::POLE_RANGE),
        Some(r) => match r.as_slice() {
            [lo, hi]
                if lo.is_finite() && hi.is_finite() && *lo >= -1e4 && lo < hi && *hi <= -1e-3 =>
            {
                Some([*lo, *hi])
            }
            _ => {
                c.push(
                    "/pole_search/range",
                    format!("must be [p_lo, p_hi] with -10000 ≤ p_lo < p_hi ≤ -0.001, got {r:?}"),
                );
                None
            }
        },
    };
    let grid = match search.grid {
        None => Some(d::GRID),
        Some(g) if g.fract() == 0.0 && (3.0..=60.0).contains(&g) => Some(g as usize),
        Some(g) => {
            c.push(
                "/pole_search/grid",
                format!("must be an integer from 3 to 60, got {g}"),
            );
            None
        }
    };
    let oscillation_weight = c
        .optional(
            "/pole_search/oscillation_weight",
            search.oscillation_weight,
            Sign::NonNegative,
            d::OSCILLATION_WEIGHT,
        )
        .filter(|w| {
            let ok = *w <= 100.0;
            if !ok {
                c.push(
                    "/pole_search/oscillation_weight",
                    format!("must be at most 100, got {w}"),
                );
            }
            ok
        });
    let delta_tolerance = match search.delta_tolerance {
        None => Some(None),
        Some(x) if x.is_finite() && (0.0..=10.0).contains(&x) => Some(Some(x)),
        Some(x) => {
            c.push(
                "/pole_search/delta_tolerance",
                format!("must be between 0 and 10 (a relative cost increase), got {x}"),
            );
            None
        }
    };
    PoleSearch {
        pole_range,
        grid,
        oscillation_weight,
        delta_tolerance,
    }
}
