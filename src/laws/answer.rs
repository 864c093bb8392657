//! What every answer and every validated problem offers the edges (issue #29): the
//! [`Answer`] trait, through which `execute::Outcome`, `batch`, `export` and the
//! service read an answer without naming its type, and the [`Solve`] trait, through
//! which `execute::run` answers a validated problem without naming its law.
//!
//! Each answer type implements [`Answer`] beside its text rendering: the
//! decentralised laws' in `bestaoui::answer`, the task-space PID's in
//! `task_space::answer`, the certified laws' `tune`/`check` answers, the simulation
//! report and the bounds report in the text module (which renders them). Each
//! problem type implements [`Solve`] where the code that answers it lives: the
//! decentralised and task-space problems in their law's folder, the certified laws'
//! in the commands module (which adds the law-neutral parts of every certificate).
//! The JSON and the downcast come from [`AnswerData`], implemented for every
//! serialisable type, so an answer type writes only what is its own.

use std::any::Any;

use serde::Serialize;

use crate::error::InvalidInput;
use crate::laws::report::Condition;
use crate::robot::BoundsDetail;
use crate::work::WorkLimit;

/// What an answer means for an edge: the CLI's exit status 0 or 1, a batch job's
/// status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// `tune`, `check`: certified.
    Certified,
    /// `tune`, `check`: valid, but not certified (or no certified gains exist).
    NotCertified,
    /// `simulate`: every joint settled.
    Settled,
    /// `simulate`: not settled, diverged or out of budget.
    NotSettled,
    /// `bounds`: computed.
    Computed,
}

impl Verdict {
    /// Whether an edge counts it as a success (CLI exit 0, a passing batch job).
    pub fn ok(self) -> bool {
        matches!(
            self,
            Verdict::Certified | Verdict::Settled | Verdict::Computed
        )
    }

    /// `Certified` when `certified`, else `NotCertified`.
    pub fn of_certificate(certified: bool) -> Self {
        if certified {
            Verdict::Certified
        } else {
            Verdict::NotCertified
        }
    }

    /// `Settled` when `settled`, else `NotSettled`.
    pub fn of_run(settled: bool) -> Self {
        if settled {
            Verdict::Settled
        } else {
            Verdict::NotSettled
        }
    }

    /// The verdict of a law answered in every mode by one response (the
    /// decentralised and task-space laws): a `simulate` by its run (`passed`, None
    /// without one), a `tune` or `check` by its certificate.
    pub fn of_mode(mode: crate::laws::CommandKind, passed: Option<bool>, certified: bool) -> Self {
        match mode {
            crate::laws::CommandKind::Simulate => Verdict::of_run(passed == Some(true)),
            _ => Verdict::of_certificate(certified),
        }
    }
}

/// The response document of an answer and the answer as `Any`: implemented for every
/// serialisable type, so that an [`Answer`] needs no code for either.
pub trait AnswerData {
    /// The response as a JSON tree (the provenance keys are added by the caller).
    fn to_value(&self) -> serde_json::Result<serde_json::Value>;
    /// The response as compact JSON bytes.
    fn to_vec(&self) -> serde_json::Result<Vec<u8>>;
    /// The answer, for a caller that knows its type (tests, `Outcome::downcast_ref`).
    fn as_any(&self) -> &dyn Any;
}

impl<T: Serialize + Any> AnswerData for T {
    fn to_value(&self) -> serde_json::Result<serde_json::Value> {
        serde_json::to_value(self)
    }
    fn to_vec(&self) -> serde_json::Result<Vec<u8>> {
        serde_json::to_vec(self)
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// The answer to a valid request, whatever its law and kind: what an edge reads of
/// it. Invariant: nothing outside the answer's own module reads its fields through
/// its type but tests.
pub trait Answer: AnswerData + std::fmt::Debug + Send + Sync {
    /// What the answer means for an edge.
    fn verdict(&self) -> Verdict;
    /// The reasons of the verdict (`tune`, `check`: the ids in the way; a simulation
    /// that did not settle: `simulation.<status>`), empty for a success.
    fn reasons(&self) -> Vec<String>;
    /// The certificate's conditions (none for an answer without a certificate).
    fn conditions(&self) -> &[Condition] {
        &[]
    }
    /// The gains a `tune` returns, as the response writes them (None: no gains).
    fn gains_json(&self) -> Option<serde_json::Value> {
        None
    }
    /// The bounds search's detail the answer rests on, if it has one: its
    /// `clock_cut` is the answer's top-level `clock_cut`.
    fn bounds_detail(&self) -> Option<&BoundsDetail> {
        None
    }
    /// The `--format text` rendering (the verdict's line first).
    fn text(&self) -> String;
}

/// A validated problem of any law and kind: `execute::run`'s one path is
/// `contract::problem(..)?.solve(limit)`.
pub trait Solve: Send + Sync {
    /// The answer within `limit`. An `Err` is an input the validator could not see
    /// before running (the simulator's step size against the plant's stiffness), at
    /// its pointer; "not certified" and "not settled" are answers.
    fn solve(&self, limit: &WorkLimit) -> Result<Box<dyn Answer>, InvalidInput>;
}
