//! The `controller` fields of Arimoto–Miyazaki's PD and PID with gravity
//! compensation, validated (the edge part of the law).

use std::sync::Arc;

use super::{GravityCompensatedGains, Pd, Pid};
use crate::laws::{ControllerFields, Gains, Law, LawName};

/// Arimoto–Miyazaki's PID with gravity compensation in the registry.
pub struct PidGravityCompensation;

/// Arimoto–Miyazaki's PD with gravity compensation in the registry.
pub struct PdGravityCompensation;

fn forbid_kasac_fields(f: &mut ControllerFields<'_>) {
    let why = "used only by saturated_pid";
    let ctl = f.controller;
    f.forbid("kp_bar", &ctl.kp_bar, why);
    f.forbid("sigma_p", &ctl.sigma_p, why);
    f.forbid("s_max", &ctl.s_max, why);
}

impl Law for PidGravityCompensation {
    fn name(&self) -> LawName {
        LawName::PidGravityCompensation
    }

    fn compensates_gravity(&self) -> bool {
        true
    }

    fn certifies_sampled_data(&self) -> bool {
        true
    }

    fn certifies_on_motion_box(&self) -> bool {
        true
    }

    fn gains_from(&self, f: &mut ControllerFields<'_>) -> Option<Gains> {
        let law = self.name();
        forbid_kasac_fields(f);
        let ctl = f.controller;
        let kp = f.required(law, "kp", ctl.kp.as_ref());
        let kd = f.required(law, "kd", ctl.kd.as_ref());
        let ki = f.required(law, "ki", ctl.ki.as_ref());
        if let Some(b) = f.given_bounds
            && b.inertia_derivative_bound().is_none()
        {
            f.checker.push(
                "/robot/bounds/k_m",
                "required by pid_gravity_compensation: Arimoto–Miyazaki (34) needs a bound on ∂M/∂q",
            );
            return None;
        }
        Some(Arc::new(Pid(GravityCompensatedGains {
            kp: kp?,
            kd: kd?,
            ki: ki?,
        })))
    }
}

impl Law for PdGravityCompensation {
    fn name(&self) -> LawName {
        LawName::PdGravityCompensation
    }

    fn compensates_gravity(&self) -> bool {
        true
    }

    fn certifies_sampled_data(&self) -> bool {
        true
    }

    fn gains_from(&self, f: &mut ControllerFields<'_>) -> Option<Gains> {
        let law = self.name();
        forbid_kasac_fields(f);
        let ctl = f.controller;
        let kp = f.required(law, "kp", ctl.kp.as_ref());
        let kd = f.required(law, "kd", ctl.kd.as_ref());
        f.forbid(
            "ki",
            &ctl.ki,
            "pd_gravity_compensation has no integral gain (use pid_gravity_compensation)",
        );
        let kp = kp?;
        let n = kp.len();
        Some(Arc::new(Pd(GravityCompensatedGains {
            kp,
            kd: kd?,
            ki: vec![0.0; n],
        })))
    }
}
