//! `tune`, `check` and `simulate` for the decentralised laws, over a validated
//! [`DecentralisedProblem`].

use super::{DecentralisedRegulator, stability, tune};
use serde::Serialize;

use super::problem::{DecentralisedProblem, decentralised_defaults};
use crate::laws::CommandKind;
use crate::laws::LawName;
use crate::sim::observers::{ErrorNorms, PeakTorque, Recording};
use crate::sim::reference::{PointToPoint, Reference};
use crate::sim::settle_band;
use crate::sim::tracking::{TrackingSettings, TrackingStatus, simulate_tracking};
use crate::work::WorkLimit;

/// Instants at which Â's rate is sampled for (55)–(56).
const RATE_SAMPLES: usize = 1000;

fn run(
    p: &DecentralisedProblem,
    motion: &PointToPoint,
    pole: f64,
    delta: f64,
    limit: &WorkLimit,
) -> TrackingReport {
    let mut controller = DecentralisedRegulator::new(p.variant, pole, delta, &p.nominal, motion);
    let mut norms = ErrorNorms::new(Some(&p.plant), &p.q0, &p.q_d, motion.arrival());
    let mut peak = PeakTorque::default();
    let mut recording = Recording::every(0.01);
    let t_final = p
        .t_final
        .unwrap_or(motion.arrival() + decentralised_defaults::SETTLE);
    let settings = TrackingSettings {
        t_final,
        dt: p.dt,
        max_steps: 20_000_000,
        limit: limit.clone(),
        viscous: p.friction.viscous.clone(),
        coulomb: p.friction.coulomb.clone(),
    };
    let r = simulate_tracking(
        &p.plant,
        &mut controller,
        &p.q0,
        &settings,
        &mut [&mut norms, &mut peak, &mut recording],
    );
    let exceeded = crate::sim::exceeds_limit(&peak.peak, p.u_max.as_deref());
    // Within the 2 % band of every joint's step at the end, as the regulation runs.
    let settled =
        r.q.iter()
            .enumerate()
            .all(|(i, q)| (q - p.q_d[i]).abs() <= settle_band(p.q_d[i] - p.q0[i]))
            && t_final >= motion.arrival();
    TrackingReport {
        status: r.status,
        passed: r.status == TrackingStatus::Finished && settled && !exceeded,
        t_final: r.t_end,
        dt: p.dt,
        steps: r.steps,
        updates: r.updates,
        plant_payload: p.plant_payload,
        max_joint_error: norms.max_joint(),
        max_cartesian_error: norms.max_cartesian(),
        rms_joint_error: norms.rms_joint(),
        final_joint_error: norms.final_joint(),
        oscillation: tune::oscillation(&norms.joint),
        overshoot: norms.overshoot.clone(),
        peak_torque: peak.peak,
        torque_limit_exceeded: exceeded,
        trajectory: recording,
    }
}

/// The answer to a decentralised request.
pub fn answer(p: &DecentralisedProblem, limit: &WorkLimit) -> DecentralisedResponse {
    let mut notes = vec![
        "Bestaoui's theorem (Sec. 5) bounds the error on [0, t_f] for a μ above a μ₀ and initial errors in a ball, both with constants the paper does not define: gaintune issues no certificate for these laws; `stability` gives what can be computed, and the verification shows what the run did".to_string(),
    ];
    notes.extend(p.friction.note());
    let motion = match PointToPoint::new(&p.q0, &p.q_d, &p.v_max, &p.a_max) {
        Ok(m) => m,
        // Validation made every number finite and positive, so this does not happen;
        // if it did, the answer says so and shows the arm held at q0.
        Err(e) => {
            notes.push(format!("the motion could not be planned ({e}): held at q0"));
            PointToPoint::at_rest(&p.q0)
        }
    };
    // The closed loop a pole (and a hold Δ) is scored on.
    let pole_problem = |delta: f64| tune::PoleProblem {
        plant: &p.plant,
        nominal: &p.nominal,
        reference: &motion,
        q0: &p.q0,
        variant: p.variant,
        delta,
        dt: p.dt,
        settle: p.t_final.map_or(decentralised_defaults::SETTLE, |t| {
            (t - motion.arrival()).max(0.0)
        }),
        oscillation_weight: p.oscillation_weight,
        u_max: p.u_max.clone(),
        limit: limit.clone(),
        viscous: &p.friction.viscous,
        coulomb: &p.friction.coulomb,
    };
    let mut pole_tuning = None;
    let pole = match p.pole {
        Some(pole) => pole,
        None => {
            let problem = pole_problem(p.delta);
            let t = problem.tune(p.pole_range[0], p.pole_range[1], p.grid);
            let best = t.as_ref().map(|t| t.best);
            pole_tuning = t;
            match best {
                Some(b) if b.cost.is_finite() => {
                    if (b.pole - p.pole_range[0]).abs() <= 1e-9 * b.pole.abs().max(1.0)
                        || (b.pole - p.pole_range[1]).abs() <= 1e-9 * b.pole.abs().max(1.0)
                    {
                        notes.push(format!(
                            "the chosen pole {:.3} is at the end of the search range: the cost may fall further outside it (widen pole_search.range, or give u_max to bound the torque)",
                            b.pole
                        ));
                    }
                    b.pole
                }
                _ => {
                    notes.push("no pole of the range tracked within the torque limit without diverging: the run shown is at the range's slow end".into());
                    p.pole_range[1]
                }
            }
        }
    };
    let mut delta = p.delta;
    let mut delta_search = None;
    if let Some(tolerance) = p.delta_tolerance {
        let mut deltas: Vec<f64> = decentralised_defaults::DELTAS
            .iter()
            .copied()
            .chain(std::iter::once(p.delta))
            .filter(|d| *d >= p.dt * (1.0 - 1e-9))
            .collect();
        deltas.sort_by(f64::total_cmp);
        deltas.dedup();
        let costs: Vec<[f64; 2]> = deltas
            .iter()
            .map(|d| [*d, pole_problem(*d).evaluate(pole).cost])
            .collect();
        if let Some(base) = costs.first().map(|c| c[1]).filter(|c| c.is_finite()) {
            let within = |c: f64| c.is_finite() && c <= base * (1.0 + tolerance);
            delta = costs
                .iter()
                .filter(|c| within(c[1]))
                .map(|c| c[0])
                .fold(deltas[0], f64::max);
            notes.push(format!(
                "Δ = {delta} s is the largest hold tried whose cost is within {:.0} % of the shortest's ({} s)",
                100.0 * tolerance,
                deltas[0]
            ));
        }
        delta_search = Some(DeltaSearch {
            costs,
            tolerance,
            chosen: delta,
        });
    }
    let controller = DecentralisedRegulator::new(p.variant, pole, delta, &p.nominal, &motion);
    let at = |t: f64| controller.gains(t);
    let t_f = motion.arrival();
    let (g0, gm, gf) = (at(0.0), at(0.5 * t_f), at(t_f));
    let gains = DecentralisedGains {
        pole,
        delta,
        variant: p.variant,
        schedule: controller.schedule.clone(),
        kp: [g0.0, gm.0, gf.0],
        kv: [g0.1, gm.1, gf.1],
        ki: [g0.2, gm.2, gf.2],
    };
    let stability =
        stability::quantities(&p.nominal, &motion, p.variant, pole, p.delta, RATE_SAMPLES);
    let verification = match p.kind {
        CommandKind::Check => None,
        _ => Some(run(p, &motion, pole, delta, limit)),
    };
    let mut reasons = vec!["bestaoui.no_certificate".to_string()];
    if !stability.schedule_positive {
        reasons.push("bestaoui.schedule_not_positive".into());
    }
    if let Some(v) = &verification {
        match v.status {
            TrackingStatus::Finished if !v.passed && v.torque_limit_exceeded => {
                reasons.push("verification.torque_limit_exceeded".into())
            }
            TrackingStatus::Finished if !v.passed => {
                reasons.push("verification.not_settled".into())
            }
            TrackingStatus::Diverged => reasons.push("verification.diverged".into()),
            TrackingStatus::BudgetExhausted => reasons.push("verification.budget_exhausted".into()),
            TrackingStatus::Finished => {}
        }
    }
    notes.push(format!(
        "k of (56) is sampled at {RATE_SAMPLES} instants of the motion: an estimate, not a bound"
    ));
    DecentralisedResponse {
        law: match p.variant {
            super::Variant::Pd => crate::laws::LawName::DecentralisedPd,
            super::Variant::Pid => crate::laws::LawName::DecentralisedPid,
        },
        mode: p.kind,
        certified: false,
        reasons,
        joints: p.nominal.joint_names(),
        tip: p.nominal.tip_name.clone(),
        source: p.source.clone(),
        motion: DecentralisedMotion {
            q0: p.q0.clone(),
            q_d: p.q_d.clone(),
            v_max: p.v_max.clone(),
            a_max: p.a_max.clone(),
            arrival: t_f,
        },
        gains,
        stability,
        pole_tuning,
        delta_search,
        verification,
        notes,
    }
}

/// What `tune`, `check` and `simulate` answer for Bestaoui's decentralised laws.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct DecentralisedResponse {
    pub law: LawName,
    /// Which command answered.
    pub mode: CommandKind,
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

/// The `--format text` rendering of a decentralised law's answer.
fn text(d: &DecentralisedResponse) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} ({:?}): not certified (no certificate for this law: see notes)",
        d.law.name(),
        d.mode
    );
    let _ = writeln!(
        out,
        "robot: {}; motion t_f = {:.4} s",
        d.source, d.motion.arrival
    );
    let g = &d.gains;
    let _ = writeln!(out, "pole p = {:.4} 1/s, delta = {} s", g.pole, g.delta);
    let _ = writeln!(
        out,
        "{:<20} {:>12} {:>12} {:>12}",
        "joint", "K_p(0)", "K_v(0)", "K_I(0)"
    );
    for (i, name) in d.joints.iter().enumerate() {
        let v = |x: &[Vec<f64>; 3]| x[0].get(i).copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            out,
            "{:<20} {:>12.4} {:>12.4} {:>12.4}",
            name,
            v(&g.kp),
            v(&g.kv),
            v(&g.ki)
        );
    }
    let s = &d.stability;
    let _ = writeln!(
        out,
        "schedule positive: {}; sigma_m {:.4e}, sigma_M {:.4e}; k (sampled) {:.4e}, k*delta {:.4e}",
        s.schedule_positive, s.sigma_min, s.sigma_max, s.inertia_rate, s.hold_bound
    );
    if let Some(v) = &d.verification {
        let _ = writeln!(
            out,
            "verification: {:?}, passed {}; max |e| {:.4e}, final |e| {:.4e}, max tip error {:.4e} m",
            v.status, v.passed, v.max_joint_error, v.final_joint_error, v.max_cartesian_error
        );
    }
    if let Some(t) = &d.pole_tuning {
        let _ = writeln!(
            out,
            "pole search: best {:.4} (cost {:.4e})",
            t.best.pole, t.best.cost
        );
    }
    for r in &d.reasons {
        let _ = writeln!(out, "reason: {r}");
    }
    for n in &d.notes {
        let _ = writeln!(out, "note: {n}");
    }
    out
}

impl crate::laws::answer::Answer for DecentralisedResponse {
    fn verdict(&self) -> crate::laws::answer::Verdict {
        crate::laws::answer::Verdict::of_mode(
            self.mode,
            self.verification.as_ref().map(|v| v.passed),
            self.certified,
        )
    }
    fn reasons(&self) -> Vec<String> {
        self.reasons.clone()
    }
    fn gains_json(&self) -> Option<serde_json::Value> {
        serde_json::to_value(&self.gains).ok()
    }
    fn text(&self) -> String {
        text(self)
    }
}

impl crate::laws::answer::Solve for DecentralisedProblem {
    fn solve(
        &self,
        limit: &WorkLimit,
    ) -> Result<Box<dyn crate::laws::answer::Answer>, crate::error::InvalidInput> {
        Ok(Box::new(answer(self, limit)))
    }
}
