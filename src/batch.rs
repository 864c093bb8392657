//! Batch runs (issue #13): many request files, each a job through the one
//! dispatcher ([`crate::execute`]), run in parallel and isolated (a bad or failing
//! file is a failed job, never the end of the batch), reported in a deterministic
//! order whatever the parallelism; the report as JSON or JUnit XML; a stable shard
//! of a fleet; and a comparison with an earlier report for a pull request.
//!
//! No I/O here: the caller reads the files ([`JobInput`]) and writes the reports.
//! Jobs run on a rayon pool of the requested size (a job's own bounds search then
//! shares that pool).

use std::collections::BTreeMap;
use std::fmt::Write;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::error::FieldError;
use crate::execute::{self, Kind, Outcome, Verdict};
use crate::work::WorkLimit;

/// One job's input: a file's name as given, and its text (or why it could not be
/// read).
#[derive(Debug, Clone)]
pub struct JobInput {
    pub file: String,
    pub text: Result<String, String>,
}

/// A job's status in the report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobStatus {
    /// `tune`, `check`: certified.
    Certified,
    /// `tune`, `check`: valid, not certified.
    NotCertified,
    /// `simulate`: settled.
    Settled,
    /// `simulate`: not settled, diverged or out of budget.
    NotSettled,
    /// `bounds`: computed.
    Computed,
    /// The request is invalid (`errors` has each field's pointer and reason).
    Invalid,
    /// The file could not be read.
    Unreadable,
}

impl JobStatus {
    /// Whether the job passes (certified, settled, computed).
    pub fn passed(self) -> bool {
        matches!(
            self,
            JobStatus::Certified | JobStatus::Settled | JobStatus::Computed
        )
    }

    /// The report's name of the status (`certified`, `not_certified`, ...).
    pub fn name(self) -> &'static str {
        match self {
            JobStatus::Certified => "certified",
            JobStatus::NotCertified => "not_certified",
            JobStatus::Settled => "settled",
            JobStatus::NotSettled => "not_settled",
            JobStatus::Computed => "computed",
            JobStatus::Invalid => "invalid",
            JobStatus::Unreadable => "unreadable",
        }
    }
}

impl From<Verdict> for JobStatus {
    fn from(v: Verdict) -> Self {
        match v {
            Verdict::Certified => JobStatus::Certified,
            Verdict::NotCertified => JobStatus::NotCertified,
            Verdict::Settled => JobStatus::Settled,
            Verdict::NotSettled => JobStatus::NotSettled,
            Verdict::Computed => JobStatus::Computed,
        }
    }
}

/// What a batch file says its job should come to: its top-level `"expect"` (issue
/// #27), so that a fleet can keep a job that is meant to fail (a refused check, a
/// payload the law cannot carry) and still pass as a whole. In the file, either a
/// status name (`"expect": "not_certified"`) or an object with it and, optionally,
/// the reasons the job must give (`{"status": "not_certified", "reasons":
/// ["kasac.eq34"]}`, in any order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct Expectation {
    /// The status the job must have: `certified` or `not_certified` for `tune` and
    /// `check`, `settled` or `not_settled` for `simulate`, `computed` for `bounds`.
    pub status: JobStatus,
    /// The reasons the job must give, exactly (in any order); null: any reasons.
    #[serde(default)]
    pub reasons: Option<Vec<String>>,
}

impl Expectation {
    /// Whether a job of `status` with `reasons` is what this expects.
    pub fn met_by(&self, status: JobStatus, reasons: &[String]) -> bool {
        let same_reasons = self.reasons.as_ref().is_none_or(|want| {
            let mut want: Vec<&str> = want.iter().map(String::as_str).collect();
            let mut have: Vec<&str> = reasons.iter().map(String::as_str).collect();
            want.sort_unstable();
            want.dedup();
            have.sort_unstable();
            have.dedup();
            want == have
        });
        status == self.status && same_reasons
    }

    /// "not_certified (kasac.eq34)", for the reports.
    pub fn describe(&self) -> String {
        match &self.reasons {
            Some(r) if !r.is_empty() => format!("{} ({})", self.status.name(), r.join(", ")),
            _ => self.status.name().to_string(),
        }
    }
}

/// The statuses a job of `kind` can come to (what `"expect"` may name).
fn statuses_of(kind: Kind) -> &'static [JobStatus] {
    match kind {
        Kind::Tune | Kind::Check => &[JobStatus::Certified, JobStatus::NotCertified],
        Kind::Simulate => &[JobStatus::Settled, JobStatus::NotSettled],
        Kind::Bounds => &[JobStatus::Computed],
    }
}

/// Reads a file's `"expect"` for a job of `kind`; every problem with its pointer.
fn read_expectation(value: &serde_json::Value, kind: Kind) -> Result<Expectation, Vec<FieldError>> {
    use serde_json::Value;
    let allowed = statuses_of(kind);
    let names = allowed
        .iter()
        .map(|s| format!("\"{}\"", s.name()))
        .collect::<Vec<_>>()
        .join(" or ");
    let status_at = |pointer: &str, v: Option<&Value>| -> Result<JobStatus, FieldError> {
        let why = |got: String| {
            FieldError::new(
                pointer,
                format!("must be {names} for a {} job, got {got}", kind.name()),
            )
        };
        match v {
            Some(Value::String(s)) => allowed
                .iter()
                .copied()
                .find(|st| st.name() == s)
                .ok_or_else(|| why(format!("{s:?}"))),
            Some(other) => Err(why(other.to_string())),
            None => Err(FieldError::new(
                pointer,
                format!("required: the status the job must have ({names})"),
            )),
        }
    };
    match value {
        Value::String(_) => status_at("/expect", Some(value))
            .map(|status| Expectation {
                status,
                reasons: None,
            })
            .map_err(|e| vec![e]),
        Value::Object(o) => {
            let mut errors = Vec::new();
            for key in o
                .keys()
                .filter(|k| !matches!(k.as_str(), "status" | "reasons"))
            {
                errors.push(FieldError::new(
                    format!("/expect/{}", key.replace('~', "~0").replace('/', "~1")),
                    "unknown field: expect has \"status\" and, optionally, \"reasons\"",
                ));
            }
            let status = status_at("/expect/status", o.get("status"));
            let reasons = match o.get("reasons") {
                None | Some(Value::Null) => None,
                Some(Value::Array(items)) => {
                    let mut reasons = Vec::new();
                    for (i, item) in items.iter().enumerate() {
                        match item {
                            Value::String(r) => reasons.push(r.clone()),
                            other => errors.push(FieldError::new(
                                format!("/expect/reasons/{i}"),
                                format!("must be a reason id (a string), got {other}"),
                            )),
                        }
                    }
                    Some(reasons)
                }
                Some(other) => {
                    errors.push(FieldError::new(
                        "/expect/reasons",
                        format!(
                            "must be an array of reason ids, e.g. [\"kasac.eq34\"], got {other}"
                        ),
                    ));
                    None
                }
            };
            match status {
                Ok(status) => {
                    if status.passed() && reasons.as_ref().is_some_and(|r| !r.is_empty()) {
                        errors.push(FieldError::new(
                            "/expect/reasons",
                            format!(
                                "a {} job has no reasons: give reasons with a status that fails",
                                status.name()
                            ),
                        ));
                    }
                    if errors.is_empty() {
                        return Ok(Expectation { status, reasons });
                    }
                }
                Err(e) => errors.push(e),
            }
            Err(errors)
        }
        other => Err(vec![FieldError::new(
            "/expect",
            format!(
                "must be a status name ({names}) or {{\"status\": .., \"reasons\": [..]}}, got {other}"
            ),
        )]),
    }
}

/// One job of the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct JobReport {
    pub file: String,
    /// The file's `kind`; null when it is missing or not one.
    pub kind: Option<String>,
    pub status: JobStatus,
    /// `tune`, `check`: the verdict; null for the other kinds and failed jobs.
    pub certified: Option<bool>,
    /// What stands in the way (the response's `reasons`; `simulation.<status>` for a
    /// simulation that did not settle).
    pub reasons: Vec<String>,
    /// `tune`: the gains returned (`kp`, `kd`, `ki`, ...); null otherwise.
    #[schema(value_type = Option<Object>)]
    pub gains: Option<serde_json::Value>,
    /// `tune`, `check`: each condition's margin (lhs − rhs) by id.
    pub margins: BTreeMap<String, f64>,
    /// An invalid or unreadable job: each field's pointer and reason.
    pub errors: Vec<FieldError>,
    /// The answer's `input_sha256` (null when the file is not a valid JSON object).
    pub input_sha256: Option<String>,
    /// Wall time of the job, s.
    pub elapsed_s: f64,
    /// The batch's work limit (or a cancellation) cut this job short (`POST
    /// /v1/batch`, whose jobs share one limit; never for `gaintune batch`): its
    /// answer is what the work got to (a looser bound, a run `budget_exhausted`).
    #[serde(default)]
    pub cut: bool,
    /// The answer's top-level `clock_cut`: null when no time limit ended one of its
    /// bounds searches; otherwise the sentence naming which (the job's answer then
    /// depends on the machine, so a `--compare` change may be the clock's). A
    /// simulation the batch's work limit cut is `cut` instead.
    #[serde(default)]
    pub clock_cut: Option<String>,
    /// The file's `"expect"`; null: the job is expected to pass (certified, settled,
    /// computed).
    #[serde(default)]
    pub expect: Option<Expectation>,
    /// Whether the job passed: it has the status (and reasons) its `expect` names, or
    /// without one it is certified, settled or computed. An invalid or unreadable job
    /// never passes.
    #[serde(default)]
    pub passed: bool,
}

impl JobReport {
    /// An invalid job of `file` with `errors` (the starting point of every job).
    fn failed(file: &str, errors: Vec<FieldError>) -> Self {
        Self {
            file: file.to_string(),
            kind: None,
            status: JobStatus::Invalid,
            certified: None,
            reasons: Vec::new(),
            gains: None,
            margins: BTreeMap::new(),
            errors,
            input_sha256: None,
            elapsed_s: 0.0,
            cut: false,
            clock_cut: None,
            expect: None,
            passed: false,
        }
    }

    /// Whether the job passed without its `expect` turning it: it failed, as its
    /// file said it would.
    pub fn expected_failure(&self) -> bool {
        self.passed && !self.status.passed()
    }

    /// How a job that did not pass missed its `expect` ("expected not_certified"),
    /// or `None` (no `expect`, or it passed).
    pub fn missed_expectation(&self) -> Option<String> {
        match &self.expect {
            Some(e) if !self.passed => Some(format!("expected {}", e.describe())),
            _ => None,
        }
    }
}

/// The counts of a report.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct Totals {
    pub jobs: usize,
    pub passed: usize,
    pub failed: usize,
    /// Of the jobs that passed, those that failed as their file's `"expect"` said
    /// they would.
    #[serde(default)]
    pub expected_failures: usize,
    /// By status name.
    pub by_status: BTreeMap<String, usize>,
    /// The batch stopped before its end (`POST /v1/batch`: its work limit ran out,
    /// or the server shut down): a job was cut, or jobs were not run.
    #[serde(default)]
    pub cut: bool,
    /// Jobs of the batch that were not run because it was cut (not in `jobs`).
    #[serde(default)]
    pub not_run: usize,
    /// Why the batch was cut; null when it was not.
    #[serde(default)]
    pub cut_reason: Option<String>,
}

/// A batch report: every job, in the order of the inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct BatchReport {
    pub gaintune_version: String,
    pub jobs: Vec<JobReport>,
    pub totals: Totals,
}

/// Runs one job within `limit`: its text is read by [`crate::contract::parse_json`],
/// its top-level `kind` selects the command, its `expect` (optional) says what the
/// job should come to; both are removed, and the rest goes through
/// [`execute::parse_value`] and [`execute::run`].
pub fn run_job(input: &JobInput, limit: &WorkLimit) -> JobReport {
    let start = Instant::now();
    let mut report = JobReport::failed(&input.file, Vec::new());
    let finish = |mut r: JobReport| {
        r.elapsed_s = start.elapsed().as_secs_f64();
        r.passed = match &r.expect {
            _ if matches!(r.status, JobStatus::Invalid | JobStatus::Unreadable) => false,
            Some(e) => e.met_by(r.status, &r.reasons),
            None => r.status.passed(),
        };
        r
    };
    let text = match &input.text {
        Ok(t) => t,
        Err(e) => {
            report.status = JobStatus::Unreadable;
            report.errors.push(FieldError::new("", e.clone()));
            return finish(report);
        }
    };
    let mut value = match crate::contract::parse_json(text) {
        Ok(v) => v,
        Err(e) => {
            report.errors = e.errors;
            return finish(report);
        }
    };
    let kind = match value.as_object_mut().map(|o| o.remove("kind")) {
        Some(Some(serde_json::Value::String(k))) => {
            report.kind = Some(k.clone());
            Kind::from_name(&k).ok_or_else(|| {
                format!("must be \"tune\", \"check\", \"simulate\" or \"bounds\", got {k:?}")
            })
        }
        Some(Some(other)) => Err(format!(
            "must be \"tune\", \"check\", \"simulate\" or \"bounds\", got {other}"
        )),
        Some(None) => Err(
            "required in a batch file: \"tune\", \"check\", \"simulate\" or \"bounds\" (what the file is)"
                .to_string(),
        ),
        None => Err("the request must be a JSON object".to_string()),
    };
    let kind = match kind {
        Ok(k) => k,
        Err(why) => {
            let pointer = if value.is_object() { "/kind" } else { "" };
            report.errors.push(FieldError::new(pointer, why));
            return finish(report);
        }
    };
    // `expect` is the batch's, no part of the request (nor of its hash).
    let expect = match value.as_object_mut().and_then(|o| o.remove("expect")) {
        None => Ok(None),
        Some(e) => read_expectation(&e, kind).map(Some),
    };
    let parsed = execute::parse_value(kind, &value);
    let (parsed, expect) = match (parsed, expect) {
        (Ok(p), Ok(expect)) => (p, expect),
        (parsed, expect) => {
            report.input_sha256 = Some(execute::input_sha256(kind, &value));
            if let Err(e) = expect {
                report.errors.extend(e);
            }
            if let Err(e) = parsed {
                report.errors.extend(e.errors);
            }
            return finish(report);
        }
    };
    report.expect = expect;
    report.input_sha256 = Some(parsed.provenance.input_sha256.clone());
    match execute::run(&parsed, limit) {
        Ok(outcome) => {
            summarise(&outcome, &mut report);
        }
        Err(e) => report.errors = e.errors,
    }
    finish(report)
}

/// [`run_job`], and a job that panics (a bug) is a failed job of its own, never the
/// end of the batch.
pub fn run_job_isolated(input: &JobInput, limit: &WorkLimit) -> JobReport {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_job(input, limit))).unwrap_or_else(
        |_| {
            JobReport::failed(
                &input.file,
                vec![FieldError::new(
                    "",
                    "gaintune failed on this request (a bug: please report it with the file)",
                )],
            )
        },
    )
}

/// Fills a job's report from its outcome.
fn summarise(outcome: &Outcome, report: &mut JobReport) {
    let verdict = outcome.verdict();
    report.status = verdict.into();
    report.reasons = outcome.reasons();
    if matches!(outcome.kind(), Kind::Tune | Kind::Check) {
        report.certified = Some(verdict == Verdict::Certified);
    }
    report.gains = outcome.gains_json();
    report.clock_cut = outcome.clock_cut();
    // A non-finite margin (a condition that cannot hold) has no JSON number.
    report.margins = outcome
        .conditions()
        .iter()
        .filter(|c| c.margin.is_finite())
        .map(|c| (c.id.to_string(), c.margin))
        .collect();
}

/// Runs every job on a pool of `jobs` threads (at least 1), each within its own
/// `limit()` and isolated from the others; `done` is called after each job with
/// (jobs finished, jobs in all). The report keeps the order of `inputs`.
pub fn run_batch(
    inputs: &[JobInput],
    jobs: usize,
    limit: impl Fn() -> WorkLimit + Sync,
    done: impl Fn(usize, usize) + Sync,
) -> BatchReport {
    use rayon::prelude::*;
    let finished = std::sync::atomic::AtomicUsize::new(0);
    let total = inputs.len();
    let run = || {
        inputs
            .par_iter()
            .with_max_len(1)
            .map(|input| {
                let r = run_job_isolated(input, &limit());
                let n = finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                done(n, total);
                r
            })
            .collect::<Vec<_>>()
    };
    let reports = match rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
    {
        Ok(pool) => pool.install(run),
        // A pool that cannot start (no threads left): the jobs run on this thread.
        Err(_) => inputs
            .iter()
            .map(|input| {
                let r = run_job_isolated(input, &limit());
                done(0, total);
                r
            })
            .collect(),
    };
    report_of(reports)
}

/// The report of finished jobs, with its totals.
pub fn report_of(jobs: Vec<JobReport>) -> BatchReport {
    let mut totals = Totals {
        jobs: jobs.len(),
        ..Totals::default()
    };
    for j in &jobs {
        if j.passed {
            totals.passed += 1;
        } else {
            totals.failed += 1;
        }
        if j.expected_failure() {
            totals.expected_failures += 1;
        }
        *totals
            .by_status
            .entry(j.status.name().to_string())
            .or_default() += 1;
    }
    BatchReport {
        gaintune_version: env!("CARGO_PKG_VERSION").to_string(),
        jobs,
        totals,
    }
}

/// Whether `file` is in shard `index` of `count` (1 ≤ index ≤ count): the first 8
/// bytes of the SHA-256 of the path, as given, modulo `count`. Stable across
/// machines and runs, and independent of the other files.
pub fn in_shard(file: &str, index: usize, count: usize) -> bool {
    use sha2::Digest;
    let digest = sha2::Sha256::digest(file.as_bytes());
    let mut head = [0u8; 8];
    head.copy_from_slice(&digest[..8]);
    let bucket = u64::from_be_bytes(head) % count.max(1) as u64;
    bucket as usize + 1 == index
}

/// One job's change against an earlier report.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct JobChange {
    pub file: String,
    /// The earlier status (null: a new job).
    pub before: Option<JobStatus>,
    /// The status now (null: the job is gone).
    pub after: Option<JobStatus>,
    /// Conditions whose margin shrank by more than the threshold (relative):
    /// (id, before, after).
    pub shrunk_margins: Vec<(String, f64, f64)>,
    /// The gains returned differ (any number by more than 1e-9 relative).
    pub gains_changed: bool,
}

/// What changed between an earlier report and this one: jobs whose status changed,
/// appeared or disappeared, whose margins shrank by more than `threshold`
/// (relative to the earlier margin's magnitude), or whose gains changed. Jobs are
/// matched by file.
pub fn compare(before: &BatchReport, after: &BatchReport, threshold: f64) -> Vec<JobChange> {
    let old: BTreeMap<&str, &JobReport> =
        before.jobs.iter().map(|j| (j.file.as_str(), j)).collect();
    let new: BTreeMap<&str, &JobReport> = after.jobs.iter().map(|j| (j.file.as_str(), j)).collect();
    let mut files: Vec<&str> = old.keys().chain(new.keys()).copied().collect();
    files.sort_unstable();
    files.dedup();
    files
        .into_iter()
        .filter_map(|file| {
            let (b, a) = (old.get(file), new.get(file));
            let mut shrunk = Vec::new();
            let mut gains_changed = false;
            if let (Some(b), Some(a)) = (b, a) {
                for (id, &m0) in &b.margins {
                    if let Some(&m1) = a.margins.get(id)
                        && m1 < m0
                        && (m0 - m1) > threshold * m0.abs().max(1e-12)
                    {
                        shrunk.push((id.clone(), m0, m1));
                    }
                }
                gains_changed = !same_numbers(b.gains.as_ref(), a.gains.as_ref());
            }
            let status_changed = b.map(|j| j.status) != a.map(|j| j.status);
            (status_changed || !shrunk.is_empty() || gains_changed).then(|| JobChange {
                file: file.to_string(),
                before: b.map(|j| j.status),
                after: a.map(|j| j.status),
                shrunk_margins: shrunk,
                gains_changed,
            })
        })
        .collect()
}

/// Whether two JSON values hold the same numbers (to 1e-9 relative) in the same
/// shape.
fn same_numbers(a: Option<&serde_json::Value>, b: Option<&serde_json::Value>) -> bool {
    use serde_json::Value;
    match (a, b) {
        (None, None) => true,
        (Some(Value::Number(x)), Some(Value::Number(y))) => match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) => (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1e-300),
            _ => x == y,
        },
        (Some(Value::Array(x)), Some(Value::Array(y))) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| same_numbers(Some(x), Some(y)))
        }
        (Some(Value::Object(x)), Some(Value::Object(y))) => {
            x.len() == y.len() && x.iter().all(|(k, v)| same_numbers(Some(v), y.get(k)))
        }
        (Some(x), Some(y)) => x == y,
        _ => false,
    }
}

fn status_cell(s: Option<JobStatus>) -> &'static str {
    s.map_or("—", JobStatus::name)
}

fn change_detail(c: &JobChange) -> String {
    let mut parts = Vec::new();
    for (id, b, a) in &c.shrunk_margins {
        parts.push(format!("{id} margin {b:.6} → {a:.6}"));
    }
    if c.gains_changed {
        parts.push("gains changed".to_string());
    }
    match (c.before, c.after) {
        (None, Some(_)) => parts.push("new job".to_string()),
        (Some(_), None) => parts.push("not in this batch".to_string()),
        _ => {}
    }
    parts.join("; ")
}

/// The comparison as a Markdown table, for a pull-request comment.
pub fn comparison_markdown(changes: &[JobChange], after: &BatchReport) -> String {
    let mut out = format!(
        "### gaintune batch: {} jobs, {} passed, {} failed\n\n",
        after.totals.jobs, after.totals.passed, after.totals.failed
    );
    if changes.is_empty() {
        out.push_str("No job changed status, gains or margins.\n");
        return out;
    }
    out.push_str("| file | before | after | what changed |\n|---|---|---|---|\n");
    for c in changes {
        out.push_str(&format!(
            "| `{}` | {} | {} | {} |\n",
            c.file.replace('|', "\\|"),
            status_cell(c.before),
            status_cell(c.after),
            change_detail(c).replace('|', "\\|")
        ));
    }
    out
}

/// The comparison as a plain table, for a terminal (after the jobs' table,
/// `batch::text`).
pub fn comparison_text(changes: &[JobChange]) -> String {
    if changes.is_empty() {
        return "compared with the earlier report: no job changed status, gains or margins\n"
            .to_string();
    }
    let width = changes
        .iter()
        .map(|c| c.file.chars().count())
        .max()
        .unwrap_or(4)
        .max(4);
    let mut out = format!(
        "compared with the earlier report: {} job{} changed\n{:<width$}  {:<13} {:<13} what changed\n",
        changes.len(),
        if changes.len() == 1 { "" } else { "s" },
        "file",
        "before",
        "after"
    );
    for c in changes {
        let line = format!(
            "{:<width$}  {:<13} {:<13} {}",
            c.file,
            status_cell(c.before),
            status_cell(c.after),
            change_detail(c)
        );
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

/// The report as JUnit XML: a test suite per folder (named after it), a test case
/// per file; a job that does not pass is a failure whose message names its status
/// and reasons (or its errors with their pointers).
pub fn junit(report: &BatchReport) -> Result<String, String> {
    use quick_junit::{NonSuccessKind, Report, TestCase, TestCaseStatus, TestSuite};
    let mut suites: BTreeMap<String, TestSuite> = BTreeMap::new();
    for j in &report.jobs {
        let (folder, name) = match j.file.rfind('/') {
            Some(i) => (&j.file[..i], &j.file[i + 1..]),
            None => (".", j.file.as_str()),
        };
        let what: Vec<String> = if j.errors.is_empty() {
            j.reasons.clone()
        } else {
            j.errors.iter().map(FieldError::to_string).collect()
        };
        let outcome = if what.is_empty() {
            j.status.name().to_string()
        } else {
            format!("{}: {}", j.status.name(), what.join("; "))
        };
        let status = if j.passed {
            TestCaseStatus::success()
        } else {
            let mut s = TestCaseStatus::non_success(NonSuccessKind::Failure);
            s.set_message(match j.missed_expectation() {
                Some(missed) => format!("{outcome}, {missed}"),
                None => outcome.clone(),
            });
            s.set_type(j.status.name());
            s
        };
        let mut case = TestCase::new(name, status);
        if j.expected_failure() {
            case.set_system_out(format!("{outcome} (as expected)"));
        }
        case.set_classname(folder)
            .set_time(std::time::Duration::from_secs_f64(j.elapsed_s.max(0.0)));
        suites
            .entry(folder.to_string())
            .or_insert_with(|| TestSuite::new(folder))
            .add_test_case(case);
    }
    let mut junit = Report::new("gaintune batch");
    junit.add_test_suites(suites.into_values());
    junit.to_string().map_err(|e| e.to_string())
}

/// A batch report as one line per job and the totals.
pub fn text(report: &BatchReport) -> String {
    let mut out = String::new();
    let width = report
        .jobs
        .iter()
        .map(|j| j.file.chars().count())
        .max()
        .unwrap_or(4)
        .max(4);
    for j in &report.jobs {
        let status = j.status.name();
        let mut why = if j.errors.is_empty() {
            j.reasons.join(", ")
        } else {
            j.errors
                .iter()
                .map(crate::error::FieldError::to_string)
                .collect::<Vec<_>>()
                .join("; ")
        };
        // A job's `expect` (issue #27): met by a failure, or missed.
        let expectation = match j.missed_expectation() {
            Some(missed) => Some(format!("({missed})")),
            None => j.expected_failure().then(|| "(expected)".to_string()),
        };
        if let Some(e) = expectation {
            if !why.is_empty() {
                why.push(' ');
            }
            why.push_str(&e);
        }
        // A clock shaped the answer (issue #28): say so on the job's line.
        if j.clock_cut.is_some() || j.cut {
            if !why.is_empty() {
                why.push(' ');
            }
            why.push_str(if j.cut {
                "(cut by the batch's limit)"
            } else {
                "(a time limit ended its bounds search: not reproducible)"
            });
        }
        let line = format!(
            "{} {:<width$}  {:<8} {:<13} {why}",
            if j.passed { "✓" } else { "✗" },
            j.file,
            j.kind.as_deref().unwrap_or("?"),
            status
        );
        let _ = writeln!(out, "{}", line.trim_end());
    }
    let t = &report.totals;
    let expected = if t.expected_failures > 0 {
        format!(" ({} failed as expected)", t.expected_failures)
    } else {
        String::new()
    };
    let _ = writeln!(
        out,
        "{} jobs: {} passed{expected}, {} failed",
        t.jobs, t.passed, t.failed
    );
    out
}
