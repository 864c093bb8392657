//! Bestaoui's simulation study (Sec. 6), runnable on any model: the motion
//! (0, 0, 0) → (1, 1, 0.5) of the paper, shifted here by 0.5 m on joint 3, i.e.
//! (0, 0, 0.5) → (1, 1, 1.0) (the same 0.5 m stroke: the Stanford preset's prismatic
//! joint travels 0.3048–1.27 m, so q₃ = 0 is outside it), with q̇_max = 5, q̈_max = 7.5, RK4 at δ = 0.0025 s, p = −30,
//! Δ ∈ {0.0025, 0.01, 0.025, 2} s, the nominal third-axis-and-load mass 4 kg against
//! a simulated 2 or 6 kg, PD and PID. `examples/bestaoui_study.rs` prints the table;
//! `tests/bestaoui.rs` checks the paper's claims that hold for the data we have.

use super::{DecentralisedRegulator, Variant};
use crate::model::dynamics::mass_matrix;
use crate::model::{Model, ModelError};
use crate::sim::observers::ErrorNorms;
use crate::sim::reference::{PointToPoint, Reference};
use crate::sim::tracking::{TrackingSettings, TrackingStatus, simulate_tracking};
use crate::work::WorkLimit;

/// One case of the study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    pub variant: Variant,
    /// Δ, s.
    pub delta: f64,
    /// The simulated mass of the third body (axis and load), kg.
    pub plant_mass: f64,
}

/// What one case measured.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CaseResult {
    pub variant: Variant,
    pub delta: f64,
    pub plant_mass: f64,
    pub status: TrackingStatus,
    /// max ‖q − q_d‖ over the run, rad (joint 3 in m: the norm mixes them, as the
    /// paper's "joint error norm" does).
    pub max_joint_error: f64,
    /// max ‖p(q) − p(q_d)‖ of the tip over the run, m.
    pub max_cartesian_error: f64,
    /// ‖q − q_d‖ at the end of the run.
    pub final_joint_error: f64,
    /// ∫‖e‖²dt over the run, rad² s.
    pub integral_squared_error: f64,
    /// The largest overshoot of a joint past its target after t_f.
    pub overshoot: f64,
}

/// The study's settings (Sec. 6).
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    pub q0: Vec<f64>,
    pub qf: Vec<f64>,
    pub v_max: f64,
    pub a_max: f64,
    pub pole: f64,
    /// RK4 step δ, s.
    pub dt: f64,
    /// The nominal mass of the third body, kg.
    pub nominal_mass: f64,
    /// Which body's mass is varied (0-based joint index).
    pub varied_body: usize,
    /// Simulated time after t_f, s.
    pub settle: f64,
}

impl Default for Study {
    fn default() -> Self {
        Self {
            q0: vec![0.0, 0.0, 0.5],
            qf: vec![1.0, 1.0, 1.0],
            v_max: 5.0,
            a_max: 7.5,
            pole: -30.0,
            dt: 0.0025,
            nominal_mass: 4.0,
            varied_body: 2,
            settle: 0.5,
        }
    }
}

/// The paper's cases: PD and PID, Δ ∈ {0.0025, 0.01, 0.025, 2} s, simulated mass 2
/// and 6 kg.
pub fn paper_cases() -> Vec<Case> {
    let mut cases = Vec::new();
    for plant_mass in [2.0, 6.0] {
        for delta in [0.0025, 0.01, 0.025, 2.0] {
            for variant in [Variant::Pd, Variant::Pid] {
                cases.push(Case {
                    variant,
                    delta,
                    plant_mass,
                });
            }
        }
    }
    cases
}

impl Study {
    /// RK4 steps of one case: (t_f + settle)/δ, rounded up.
    pub fn steps(&self) -> usize {
        self.motion()
            .map(|m| ((m.arrival() + self.settle) / self.dt).ceil() as usize)
            .unwrap_or(0)
    }

    /// The motion.
    pub fn motion(&self) -> Result<PointToPoint, crate::sim::reference::MotionError> {
        let n = self.q0.len();
        PointToPoint::new(
            &self.q0,
            &self.qf,
            &vec![self.v_max; n],
            &vec![self.a_max; n],
        )
    }

    /// Runs one case on `model` (its varied body set to the nominal mass for the
    /// controller and to the case's mass for the plant).
    pub fn run(&self, model: &Model, case: Case) -> Result<CaseResult, ModelError> {
        let nominal = model.with_body_mass(self.varied_body, self.nominal_mass)?;
        let plant = model.with_body_mass(self.varied_body, case.plant_mass)?;
        let motion = self
            .motion()
            .map_err(|_| ModelError::NoJoint(self.q0.len()))?;
        let mut controller =
            DecentralisedRegulator::new(case.variant, self.pole, case.delta, &nominal, &motion);
        let mut norms = ErrorNorms::new(Some(&plant), &self.q0, &self.qf, motion.arrival());
        let settings = TrackingSettings {
            t_final: motion.arrival() + self.settle,
            dt: self.dt,
            max_steps: 10_000_000,
            limit: WorkLimit::none(),
            viscous: Vec::new(),
            coulomb: Vec::new(),
        };
        let run = simulate_tracking(
            &plant,
            &mut controller,
            &self.q0,
            &settings,
            &mut [&mut norms],
        );
        Ok(CaseResult {
            variant: case.variant,
            delta: case.delta,
            plant_mass: case.plant_mass,
            status: run.status,
            max_joint_error: norms.max_joint(),
            max_cartesian_error: norms.max_cartesian(),
            final_joint_error: norms.final_joint(),
            integral_squared_error: norms.integral_squared_joint(),
            overshoot: norms.overshoot.iter().copied().fold(0.0, f64::max),
        })
    }

    /// Tunes the pole for `case` (its Δ, law and plant mass) over [lo, hi] with
    /// `grid` points ([`super::tune`]), oscillation weight 1.
    pub fn tune_pole(
        &self,
        model: &Model,
        case: Case,
        lo: f64,
        hi: f64,
        grid: usize,
    ) -> Result<Option<super::tune::PoleTuning>, ModelError> {
        let nominal = model.with_body_mass(self.varied_body, self.nominal_mass)?;
        let plant = model.with_body_mass(self.varied_body, case.plant_mass)?;
        let motion = self
            .motion()
            .map_err(|_| ModelError::NoJoint(self.q0.len()))?;
        let problem = super::tune::PoleProblem {
            plant: &plant,
            nominal: &nominal,
            reference: &motion,
            q0: &self.q0,
            variant: case.variant,
            delta: case.delta,
            dt: self.dt,
            settle: self.settle,
            oscillation_weight: 1.0,
            u_max: None,
            limit: WorkLimit::none(),
            viscous: &[],
            coulomb: &[],
        };
        Ok(problem.tune(lo, hi, grid))
    }

    /// The largest relative error of the linear law (17)–(19) against the nominal
    /// diagonal Aᵢᵢ(q_d(t)) over the motion, per joint, sampled at `samples` instants.
    pub fn interpolation_error(
        &self,
        model: &Model,
        samples: usize,
    ) -> Result<Vec<f64>, ModelError> {
        let nominal = model.with_body_mass(self.varied_body, self.nominal_mass)?;
        let motion = self
            .motion()
            .map_err(|_| ModelError::NoJoint(self.q0.len()))?;
        let schedule = super::InertiaSchedule::new(&nominal, &motion);
        let n = nominal.dof();
        let mut worst = vec![0.0f64; n];
        for k in 0..=samples {
            let t = motion.arrival() * k as f64 / samples.max(1) as f64;
            let a = mass_matrix(&nominal, &motion.at(t).0);
            let m = schedule.at(t);
            for i in 0..n {
                worst[i] = worst[i].max((m[i] - a[(i, i)]).abs() / a[(i, i)].abs());
            }
        }
        Ok(worst)
    }
}
