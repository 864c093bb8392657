//! The `controller` fields of Kasac's saturated PID, validated (the edge part of
//! the law: it reads the contract's raw types).

use std::sync::Arc;

use super::SaturatedPidGains;
use super::problem::{DEFAULT_SIGMA_P, MIN_SHAPING};
use crate::bounds::Sign;
use crate::gains::Saturation;
use crate::laws::RawController;
use crate::laws::{ControllerFields, Gains, Law, LawName};
use crate::validate::Checker;

/// Kasac's saturated PID in the registry.
pub struct SaturatedPid;

impl Law for SaturatedPid {
    fn name(&self) -> LawName {
        LawName::SaturatedPid
    }

    fn gains_from(&self, f: &mut ControllerFields<'_>) -> Option<Gains> {
        let law = self.name();
        let ctl = f.controller;
        let kp = f.required(law, "kp", ctl.kp.as_ref());
        let kd = f.required(law, "kd", ctl.kd.as_ref());
        let ki = f.required(law, "ki", ctl.ki.as_ref());
        let (kp_bar, sigma_p, s_max) = gain_shaping(f.checker, ctl, f.dof);
        let gains = SaturatedPidGains {
            kp: kp?,
            kp_bar: kp_bar?,
            sigma_p: sigma_p?,
            saturation: Saturation::new(s_max?)?,
            kd: kd?,
            ki: ki?,
        };
        Some(Arc::new(gains))
    }

    fn tunes(&self) -> bool {
        true
    }

    fn certifies_sampled_data(&self) -> bool {
        true
    }
}

/// K̄_P, σ_P and s_max of Kasac's saturated PID (56), with their defaults
/// (K̄_P 0, σ_P [`DEFAULT_SIGMA_P`], s_max 0.5 rad) and physical ranges
/// (σ_P, s_max ≥ [`MIN_SHAPING`]).
pub fn gain_shaping(
    c: &mut Checker,
    ctl: &RawController,
    dof: Option<usize>,
) -> (Option<Vec<f64>>, Option<f64>, Option<f64>) {
    let kp_bar = c.per_joint_or(
        "/controller/kp_bar",
        ctl.kp_bar.as_ref(),
        dof,
        Sign::NonNegative,
        0.0,
    );
    let sigma_p = c.optional(
        "/controller/sigma_p",
        ctl.sigma_p,
        Sign::Positive,
        DEFAULT_SIGMA_P,
    );
    let s_max = c.optional(
        "/controller/s_max",
        ctl.s_max,
        Sign::Positive,
        Saturation::default().level(),
    );
    // Physical ranges: below them the gains' arithmetic leaves f64 (e^{−x²/2σ} and
    // tanh(x/s_max) at 1e-300 give NaN gains), and no real controller is there.
    let sigma_p = c.within("/controller/sigma_p", sigma_p, MIN_SHAPING, 1e6, "rad²");
    let s_max = c.within("/controller/s_max", s_max, MIN_SHAPING, 1e3, "rad");
    (kp_bar, sigma_p, s_max)
}
