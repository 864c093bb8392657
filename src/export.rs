//! Gain exports (issues #13, #26): the gains of a gravity-compensated tune as the
//! parameters its controllers read, labelled with what the export itself checked.
//!
//! - **ros2_control**: a `gains` block per joint, by URDF joint name, with the keys
//!   `control_toolbox::PidROS` reads (control_toolbox 6.3, checked against its
//!   `pid_ros.cpp`): `p`, `i`, `d`, `i_clamp_max`, `i_clamp_min`, `u_clamp_max`,
//!   `u_clamp_min`, `saturation`, `antiwindup_strategy`, `tracking_time_constant`,
//!   `error_deadband` (the legacy `antiwindup` flag is gone).
//! - **MuJoCo**: an `<actuator>` element per joint: `<position kp kv>` for PD and the
//!   native `<pid kp ki kv imax>` for PID (checked with MuJoCo 4.1.0: `kp` and `kv`
//!   become `biasprm` [0, −kp, −kv], `ki` becomes `gainprm[0]` on the integral state,
//!   which `imax` clamps, in rad·s).
//!
//! The clamps, per joint i, with uᵢ = u_max,i and Gᵢ the largest gravity torque found
//! over the motion's box (`tuning.gravity_torque_max`: its corners and 64 interior
//! points; sampled, not a bound, and for this motion only: an overshoot leaves the
//! box, and another task needs its own export):
//! - the law is PID plus the model's gravity g(q), so the PID's own output may use
//!   what gravity leaves of the limit wherever the arm is in that box:
//!   `u_clamp = ±(uᵢ − Gᵢ)`; for gains this export certified, raised to Pᵢ (times
//!   1 + [`RAISE_SLACK`], 10⁻³: Pᵢ is read at instants, and control_toolbox's
//!   rectangular integral differs from the simulated one by O(K_I·h·e)) where
//!   Pᵢ > uᵢ − Gᵢ, Pᵢ the feedback part's peak |u − ĝ(q)| on the
//!   runs its tune verified (`verification.metrics.peak_feedback_torque`, each
//!   payload end's too; `sim::observers::PeakFeedback`, at the updates under a
//!   rate). Gravity can oppose the PID (on the tuned UR5's shoulder the PID part
//!   peaks at 99.9 N m where the total is 84.1 N m), so uᵢ − Gᵢ alone could cut the
//!   verified motion's command; raised, the clamp does not cut it as simulated (at
//!   the instants read, with the slack for what lies between), the total there being
//!   within u_max by the verification's torque check, and elsewhere, where |ĝᵢ(q)| ≤
//!   Gᵢ, the total may exceed u_max on that joint by at most the raise (the header
//!   names the joints; review of issue #31). Neither example tune needs it (the
//!   UR5's shoulder peak is within its 118.5 N m headroom);
//! - the integral term, for gains this export certified, is clamped at its bound
//!   on the certified set: `i_clamp = ±Iᵢ` with Iᵢ the larger of
//!   `stability.torque_on_set.integral` = √(2W₀·K_I,iβᵢ/(α·dᵢ)) (+ |dᵢ| under a
//!   bias; derivation in `laws::arimoto::region`, "The integral on the set"; only on
//!   the motion's box) and the sampled loop's bound
//!   `stability.sampled_data.integral_bound` (its set {W ≤ W̄} at the claim's α, plus
//!   K_I,i·h·ρᵢ for an integral updated before the command, + |dᵢ| under a bias or
//!   payload error; on the motion's box or over the full turn), whichever the
//!   answer has. Every state the certificate covers has |K_I,i ηᵢ| ≤ Iᵢ: the sampled
//!   claim's held loop by its proof (`laws::arimoto::sampled`, (d)), and the
//!   continuous loop too, since without the hold δ = w = 0 and V̇ ≤ −ζᵀQ₀ζ ≤
//!   −ζᵀQ(h)ζ (Q₀ − Q(h) = ½Σⱼ(pⱼrⱼᵀ + rⱼpⱼᵀ) and pⱼ, rⱼ, ζ ≥ 0 entrywise), so the
//!   same invariance holds. So the clamp never acts on a certified motion and the
//!   clamped loop is the certified one (issue #31, part 4; the max is a review's
//!   finding, the full turn's sampled bound another's). It is often above uᵢ − Gᵢ
//!   (the set lets W₀ go into the integral): it stops windup beyond the certified
//!   set, not within it. Without either bound (a saved response, or a certificate
//!   with neither, e.g. no sampled claim over the full turn) `i_clamp = ±(uᵢ − Gᵢ)`
//!   as before: at rest at the target the P and D terms vanish and the integral term
//!   is what the compensation misses, which needs no more than that headroom; that
//!   clamp is not proved inactive. control_toolbox clamps the integral *term*, in
//!   N m; MuJoCo clamps the
//!   integral *state*, so `imax = i_clamp/K_I,i`;
//! - back-calculation anti-windup with T_t = √(T_i·T_d) = √(K_D/K_I) (Åström and
//!   Hägglund's rule, control_toolbox's own default).
//!
//! The verification ran without these clamps: when one binds (the PID's output, or
//! its integral term alone, beyond uᵢ − Gᵢ) the loop differs from the verified one,
//! and the certificate's assumption that the commanded torque is delivered no longer
//! holds.
//!
//! What the controller must do to be the verified law (the exports' headers say it):
//! - ros2_control: damp the velocity, not the error's finite difference: the block
//!   asks for `reference_and_state_interfaces: [position, velocity]` with a velocity
//!   reference of 0, so that ė = −q̇ (with the position interface only,
//!   control_toolbox differentiates the error, and a step gives a derivative kick);
//!   and add g(q) outside the PID (`pid_controller`'s feed-forward is a gain on the
//!   reference, not a gravity torque).
//! - MuJoCo: a `<pid>` has two controls per joint, `ctrl[2k]` the position target and
//!   `ctrl[2k + 1]` the velocity target (keep it 0); its only anti-windup is the
//!   `imax` clamp (no back-calculation), so under saturation it differs from the
//!   ros2_control export. Gravity: the body's `gravcomp` or `qfrc_applied`.
//!
//! # What an export says it is (issue #26)
//!
//! An export states "certified" only for gains whose certificate it has itself
//! computed. It reads one of two inputs ([`classify`]: a request has `robot` or
//! `controller`, a response `certified` or `stability`; both, or neither, is refused
//! at the document):
//!
//! - **a `tune` request** of a gravity-compensated law on a model robot
//!   ([`export_request`]): run through the one dispatcher (`execute::parse_value` and
//!   `execute::run`, within the caller's work limit), and written from the outcome
//!   ([`Computed`]). Labelled `certified: this export ran the tune and its certificate
//!   holds` exactly when that response is certified; otherwise refused (there is no
//!   flag that writes uncertified gains). A `check` request (gains given) is refused:
//!   a check computes neither the gravity torque over the motion that the clamps need
//!   nor a verification.
//! - **a saved `tune` response** ([`export_response`]): never labelled certified.
//!   Every number it reads is validated, the law's conditions are re-evaluated from
//!   the document alone ([`recheck`]), and the export is labelled `as given:
//!   certificate not recomputed by this export; re-checked: ...`, with what was not
//!   re-checked (the bounds' soundness, the verification run, conditions the document
//!   does not let it recompute). A response whose re-check fails is refused at the
//!   pointer of what disagrees.
//!
//! The web form exports the [`Computed`] outcome of the tune it ran.
//!
//! Validation of what is written (both inputs): K_P, K_D and (PID) K_I finite, in
//! [[`GAIN_FLOOR`], [`MAX_VALUE`]] (a PD response's K_I all 0); u_max in (0,
//! [`MAX_VALUE`]], the gravity torque Gᵢ in [0, u_max,i), so that every clamp is finite,
//! positive and at most u_max,i (a certified export's raised output clamp 1.001 times
//! the verified peak, itself at most [`MAX_VALUE`]), imax = clamp/K_I ≤ 1e18 and T_t ≤ 1e9; joint names
//! 1–[`MAX_JOINT_NAME`] characters of `A–Z a–z 0–9 _ - . /`, unique; `input_sha256`
//! exactly 64 hex digits. Every string is escaped for its format all the same: YAML
//! double-quoted scalars with `\` and `"` escaped, XML attributes with `& < > " '`
//! escaped, comments of printable ASCII only and never `--` inside an XML comment.
//!
//! The export refuses a law these formats cannot express (Kasac's saturated PID: its
//! integral of a saturated error and its shaped K_P are not a control_toolbox PID;
//! Bestaoui's schedules; the task-space PID) and a tune through DC motors.

mod mjcf;

use serde_json::Value;

use crate::error::{FieldError, InvalidInput};
use crate::execute::{self, Kind, Outcome, Provenance};
use crate::laws::report::MAX_CONTROLLER_RATE;
use crate::work::WorkLimit;

/// Smallest K_P, K_D and (PID) K_I an export writes: with clamps ≤ [`MAX_VALUE`] it
/// keeps MuJoCo's imax = clamp/K_I ≤ 1e18 and T_t = √(K_D/K_I) ≤ 1e9 (K_I = 1e-300
/// made imax infinite). Far below any arm's gains (the task-space law's floor too).
pub const GAIN_FLOOR: f64 = 1e-6;
/// Largest gain, u_max and bound an export reads: the contract's cap on every number.
pub const MAX_VALUE: f64 = crate::bounds::MAX_MAGNITUDE;
/// Longest joint name written, characters.
pub const MAX_JOINT_NAME: usize = 128;
/// Relative tolerance of the re-check: a condition's side recomputed from the
/// document must equal the stated one to this (the same code on the same numbers
/// gives the same digits; the start's step is rebuilt with one rounding).
pub const RECHECK_TOLERANCE: f64 = 1e-9;

/// The formats `export` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Ros2Control,
    /// The actuators, to `<include>` in the user's own MJCF.
    Mujoco,
    /// The complete MJCF of the tune's chain (issue #31; [`mjcf`]): written only from
    /// a tune request, whose robot it reads.
    MujocoModel,
}

/// One joint's exported parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct JointGains {
    pub joint: String,
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// uᵢ − Gᵢ, or the verified runs' peak PID output where that is larger, N m
    /// (module doc): the PID output's clamp.
    pub clamp: f64,
    /// Whether [`Self::clamp`] was raised above uᵢ − Gᵢ to the verified peak.
    pub clamp_raised: bool,
    /// The integral term's clamp, N m (module doc): the certified set's bound
    /// `torque_on_set.integral` for gains this export certified, else uᵢ − Gᵢ.
    pub integral_clamp: f64,
    /// Whether [`Self::integral_clamp`] is a proved bound on the certified set (not
    /// the headroom; never for a PD, which has no integral term).
    pub integral_bounded: bool,
    /// √(K_D/K_I), s (0 for PD).
    pub tracking_time_constant: f64,
}

/// What an export says its gains are.
#[derive(Debug, Clone, PartialEq)]
pub enum Label {
    /// The export ran the tune itself and its certificate holds.
    Certified,
    /// A saved response: its certificate is the response's word, except what was
    /// re-checked from the document.
    AsGiven {
        /// The conditions re-evaluated from the document's gains and bounds.
        rechecked: Vec<String>,
        /// The stated conditions the document does not let the export recompute.
        not_rechecked: Vec<String>,
    },
}

/// Validated gains, clamps and names, ready to write. Only the readers of this
/// module build one ([`read_computed`], [`read_response`]), so every number in it is
/// finite and within the module's limits and every name is in its safe set.
#[derive(Debug, Clone, PartialEq)]
pub struct Exported {
    law: String,
    pid: bool,
    input_sha256: String,
    label: Label,
    joints: Vec<JointGains>,
    /// `stability.sampled_data.max_period`, s: the longest update interval the
    /// certificate holds at with a zero-order hold (issue #31), when the response
    /// states one (a positive finite number; anything else reads as none).
    max_period: Option<f64>,
    /// `stability.sampled_data.controller_period`, s: the tune's own controller
    /// period, at which its verification ran, when it gave one.
    controller_period: Option<f64>,
}

impl Exported {
    /// `pid_gravity_compensation` or `pd_gravity_compensation`.
    pub fn law(&self) -> &str {
        &self.law
    }
    /// The request's hash (64 hex digits).
    pub fn input_sha256(&self) -> &str {
        &self.input_sha256
    }
    pub fn label(&self) -> &Label {
        &self.label
    }
    pub fn joints(&self) -> &[JointGains] {
        &self.joints
    }
}

/// The two inputs an export reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// A `tune` request (`robot`, `controller`): the export runs it.
    Request,
    /// A saved `tune` response (`certified`, `stability`): exported as given.
    Response,
}

/// Which input a document is: a request has `robot` or `controller`, a response
/// `certified` or `stability`; a document with keys of both, or of neither, is
/// refused at the document (pointer "").
pub fn classify(doc: &Value) -> Result<Input, InvalidInput> {
    let Some(o) = doc.as_object() else {
        return Err(InvalidInput::field(
            "",
            "an export reads a JSON object: a tune request (robot, controller) or a saved tune response (certified, stability, gains)",
        ));
    };
    let request: Vec<&str> = ["robot", "controller"]
        .into_iter()
        .filter(|k| o.contains_key(*k))
        .collect();
    let response: Vec<&str> = ["certified", "stability"]
        .into_iter()
        .filter(|k| o.contains_key(*k))
        .collect();
    match (request.is_empty(), response.is_empty()) {
        (false, true) => Ok(Input::Request),
        (true, false) => Ok(Input::Response),
        (false, false) => Err(InvalidInput::field(
            "",
            format!(
                "has request keys ({}) and response keys ({}): give a tune request (the export runs it) or a saved tune response (exported as given), not both",
                request.join(", "),
                response.join(", ")
            ),
        )),
        (true, true) => Err(InvalidInput::field(
            "",
            "is neither a tune request (it has no robot or controller) nor a saved tune response (it has no certified or stability)",
        )),
    }
}

/// A response this process computed: built only from the dispatcher's outcome and
/// its provenance, so that an export of it may say "certified" (when it is).
#[derive(Debug, Clone)]
pub struct Computed {
    doc: Value,
}

impl Computed {
    pub fn new(outcome: &Outcome, provenance: &Provenance) -> Self {
        Self {
            doc: outcome.to_json(provenance),
        }
    }
    /// The response document, as the API would send it.
    pub fn doc(&self) -> &Value {
        &self.doc
    }
}

const PID_LAW: &str = "pid_gravity_compensation";
const PD_LAW: &str = "pd_gravity_compensation";

/// Why a law is not exported, or None for the two gravity-compensated laws.
fn law_refusal(law: &str) -> Option<String> {
    match law {
        PID_LAW | PD_LAW => None,
        "decentralised_pd" | "decentralised_pid" => Some(format!(
            "{law}: Bestaoui's gains are schedules K(t) = p-scaled M(τ) of (22)/(25) beside a feedforward Γᵈ and coordination terms w recomputed every Δ; a control_toolbox PID and a MuJoCo pid hold constant gains and no feedforward, so they cannot express it (the schedule is in the response's gains.schedule)"
        )),
        "task_space_pid" => Some(format!(
            "{law}: its B and C act through Jᵀ on the tip's error, not per joint, which neither format can express"
        )),
        other => Some(format!(
            "{other}: export writes the gravity-compensated laws (pid_gravity_compensation, pd_gravity_compensation); Kasac's saturated PID (a saturated integral, a shaped K_P) is not a control_toolbox PID or a MuJoCo actuator"
        )),
    }
}

const MOTORS_REFUSAL: &str = "the gains were tuned behind DC motors (Arimoto–Miyazaki Sec. 3): they are torque gains sent as the voltage v = Γ⁻¹τ_c, and the certificate counts on the motors' back-EMF damping ζ (in the response's motors); a control_toolbox PID or a MuJoCo actuator driving the joint torque has no such damping, so it is a different loop and export refuses it";

/// Collects the refusals of one document, each at its pointer.
#[derive(Default)]
struct Errors(Vec<FieldError>);

impl Errors {
    fn push(&mut self, pointer: impl Into<String>, detail: impl Into<String>) {
        self.0.push(FieldError::new(pointer, detail));
    }
    fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    fn result<T>(self, ok: T) -> Result<T, InvalidInput> {
        if self.0.is_empty() {
            Ok(ok)
        } else {
            Err(InvalidInput::fields(self.0))
        }
    }
}

/// A number at `pointer` of `doc`, finite and within `range` (inclusive ends unless
/// `open_low`), or None with the refusal pushed.
fn number(
    doc: &Value,
    pointer: &str,
    range: (f64, f64),
    open_low: bool,
    what: &str,
    errors: &mut Errors,
) -> Option<f64> {
    let (lo, hi) = range;
    match doc.pointer(pointer) {
        None | Some(Value::Null) => {
            errors.push(pointer, format!("required: {what}"));
            None
        }
        Some(v) => match v.as_f64() {
            Some(x) if x.is_finite() && (if open_low { x > lo } else { x >= lo }) && x <= hi => {
                Some(x)
            }
            Some(x) => {
                let low = if open_low { "greater than" } else { "at least" };
                errors.push(
                    pointer,
                    format!(
                        "{what} must be finite, {low} {lo:e} and at most {hi:e}, got {}",
                        shown(x)
                    ),
                );
                None
            }
            None => {
                errors.push(pointer, format!("must be a number ({what}), got {v}"));
                None
            }
        },
    }
}

/// A value as an error message quotes it: its JSON, cut after 80 characters.
fn brief(v: &Value) -> String {
    let text = v.to_string();
    match text.char_indices().nth(80) {
        Some((cut, _)) => format!("{}... ({} characters)", &text[..cut], text.chars().count()),
        None => text,
    }
}

/// A number as an error message shows it: in exponent form when its decimal form
/// would be long (1e300 has 301 digits).
fn shown(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e15).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// The array at `pointer` (`len` entries when given), each entry through `number`.
fn numbers(
    doc: &Value,
    pointer: &str,
    len: Option<usize>,
    range: (f64, f64),
    open_low: bool,
    what: &str,
    errors: &mut Errors,
) -> Option<Vec<f64>> {
    let Some(list) = doc.pointer(pointer).and_then(Value::as_array) else {
        errors.push(pointer, format!("required: an array of numbers ({what})"));
        return None;
    };
    if let Some(n) = len
        && list.len() != n
    {
        errors.push(
            pointer,
            format!("has {} entries; the gains have {n}", list.len()),
        );
        return None;
    }
    let before = errors.0.len();
    let values: Vec<Option<f64>> = (0..list.len())
        .map(|i| {
            number(
                doc,
                &format!("{pointer}/{i}"),
                range,
                open_low,
                what,
                errors,
            )
        })
        .collect();
    (errors.0.len() == before).then(|| values.into_iter().flatten().collect())
}

/// Whether a joint name can be written as a YAML key, a ROS parameter segment and
/// an XML attribute as it is: `A–Z a–z 0–9 _ - . /`, 1–[`MAX_JOINT_NAME`] characters.
fn safe_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= MAX_JOINT_NAME
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/'))
}

/// A condition id as gaintune writes them: `a–z 0–9 _ .`, 1–64 characters.
fn safe_id(id: &str) -> bool {
    !id.is_empty()
        && id.len() <= 64
        && id
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || matches!(c, '_' | '.'))
}

/// The fields both inputs share, validated: law, motors, verdict, hash, gains,
/// limits, gravity torques, joint names. Errors at the response's pointers.
fn read_fields(doc: &Value, label: Label) -> Result<Exported, InvalidInput> {
    let mut errors = Errors::default();
    let law = match doc.get("law") {
        Some(Value::String(law)) => law.clone(),
        Some(v) => {
            return Err(InvalidInput::field(
                "/law",
                format!("must be a law's name, got {v}"),
            ));
        }
        None => {
            return Err(InvalidInput::field(
                "/law",
                "required: the response's law (pid_gravity_compensation or pd_gravity_compensation)",
            ));
        }
    };
    if let Some(why) = law_refusal(&law) {
        return Err(InvalidInput::field("/law", why));
    }
    let pid = law == PID_LAW;
    if doc.get("motors").is_some_and(|m| !m.is_null()) {
        return Err(InvalidInput::field("/motors", MOTORS_REFUSAL));
    }
    if doc.get("certified") != Some(&Value::Bool(true)) {
        let reasons = doc.get("reasons").map(Value::to_string).unwrap_or_default();
        return Err(InvalidInput::field(
            "/certified",
            format!(
                "the response is not certified (reasons {reasons}): export writes certified gains only"
            ),
        ));
    }
    match doc.get("reasons").and_then(Value::as_array) {
        Some(r) if r.is_empty() => {}
        Some(_) => errors.push(
            "/reasons",
            "a certified response has no reasons (certified is true exactly when reasons is empty); this one has some",
        ),
        None => errors.push("/reasons", "required: an array (empty when certified)"),
    }
    let input_sha256 = match doc.get("input_sha256").and_then(Value::as_str) {
        Some(h) if h.len() == 64 && h.chars().all(|c| c.is_ascii_hexdigit()) => h.to_string(),
        Some(h) => {
            errors.push(
                "/input_sha256",
                format!(
                    "must be exactly 64 hex digits (the SHA-256 of the request), got {} characters{}",
                    h.chars().count(),
                    if h.chars().all(|c| c.is_ascii_hexdigit()) {
                        ""
                    } else {
                        " that are not all hex digits"
                    }
                ),
            );
            String::new()
        }
        None => {
            errors.push(
                "/input_sha256",
                "required: the SHA-256 (64 hex digits) of the request the response answers",
            );
            String::new()
        }
    };
    let gain_range = (GAIN_FLOOR, MAX_VALUE);
    let kp = numbers(
        doc,
        "/gains/kp",
        None,
        gain_range,
        false,
        "K_P",
        &mut errors,
    );
    let n = kp.as_ref().map(Vec::len);
    if n == Some(0) {
        errors.push(
            "/gains/kp",
            "has no entries: a robot has at least one joint",
        );
    }
    let kd = numbers(doc, "/gains/kd", n, gain_range, false, "K_D", &mut errors);
    let ki = if pid {
        numbers(doc, "/gains/ki", n, gain_range, false, "K_I", &mut errors)
    } else {
        // PD has no integral gain: a response that states one is not a PD tune.
        numbers(
            doc,
            "/gains/ki",
            n,
            (0.0, 0.0),
            false,
            "PD's K_I (it has no integral action, so 0)",
            &mut errors,
        )
    };
    let u_max = numbers(
        doc,
        "/tuning/u_max",
        n,
        (0.0, MAX_VALUE),
        true,
        "u_max, N m",
        &mut errors,
    );
    let gravity = match &u_max {
        Some(u_max) => {
            let g = numbers(
                doc,
                "/tuning/gravity_torque_max",
                n,
                (0.0, MAX_VALUE),
                false,
                "the gravity torque over the motion, N m",
                &mut errors,
            );
            g.filter(|g| {
                let mut ok = true;
                for (i, (g, u)) in g.iter().zip(u_max).enumerate() {
                    if g >= u {
                        errors.push(
                            format!("/tuning/gravity_torque_max/{i}"),
                            format!(
                                "is {g} N m, at least u_max {u} N m: no torque is left for the PID (a certified tune leaves some)"
                            ),
                        );
                        ok = false;
                    }
                }
                ok
            })
        }
        None => None,
    };
    let names = match doc
        .pointer("/bounds/detail/joints")
        .and_then(Value::as_array)
    {
        None => {
            errors.push("/bounds/detail/joints", "required: the joints' names");
            None
        }
        Some(list) if n.is_some_and(|n| list.len() != n) => {
            errors.push(
                "/bounds/detail/joints",
                format!(
                    "has {} entries; the gains have {}",
                    list.len(),
                    n.unwrap_or(0)
                ),
            );
            None
        }
        Some(list) => {
            let mut names = Vec::with_capacity(list.len());
            for (i, v) in list.iter().enumerate() {
                let pointer = format!("/bounds/detail/joints/{i}");
                match v.as_str() {
                    Some(s) if safe_name(s) => {
                        if names.iter().any(|m: &String| m == s) {
                            errors.push(
                                pointer,
                                format!("repeats the joint name {s:?}: each joint is one YAML key and one MuJoCo actuator"),
                            );
                        } else {
                            names.push(s.to_string());
                        }
                    }
                    _ => errors.push(
                        pointer,
                        format!(
                            "must be a joint name of 1 to {MAX_JOINT_NAME} characters from A-Z a-z 0-9 _ - . / (it becomes a YAML key, a ROS parameter name and an XML attribute), got {}",
                            brief(v)
                        ),
                    ),
                }
            }
            Some(names)
        }
    };
    let (Some(kp), Some(kd), Some(ki), Some(u_max), Some(gravity), Some(names), true) =
        (kp, kd, ki, u_max, gravity, names, errors.is_empty())
    else {
        return Err(InvalidInput::fields(errors.0));
    };
    // The integral's bound on the certified set (issue #31, part 4), for gains this
    // export certified: a clamp at it never acts on a certified motion.
    let bound_at = |pointer: &str| -> Option<Vec<f64>> {
        doc.pointer(pointer)
            .and_then(Value::as_array)
            .filter(|a| a.len() == kp.len())
            .and_then(|a| a.iter().map(Value::as_f64).collect::<Option<Vec<f64>>>())
            .filter(|v| {
                v.iter()
                    .all(|x| x.is_finite() && *x > 0.0 && *x <= MAX_VALUE)
            })
    };
    // With a certified controller period the exported controller is the sampled
    // loop, whose set is larger: the clamp is the larger of the two bounds (review
    // of issue #31, W2).
    // A full-turn certificate has no `torque_on_set`, but its sampled claim's bound
    // covers the continuous loop too (module doc): that bound alone then (review of
    // issue #31, M3).
    let integral_bound: Option<Vec<f64>> = match label {
        Label::Certified => {
            match (
                bound_at("/stability/torque_on_set/integral"),
                bound_at("/stability/sampled_data/integral_bound"),
            ) {
                (Some(c), Some(s)) => Some(c.iter().zip(&s).map(|(a, b)| a.max(*b)).collect()),
                (c, s) => c.or(s),
            }
        }
        Label::AsGiven { .. } => None,
    };
    // The PID output's peak on the runs the export's own tune verified (the plant
    // at each payload end): the output clamp is raised to it where u_max − G would
    // cut it, so that the clamped loop is the verified one (review of issue #31).
    let verified_peak: Option<Vec<f64>> = match label {
        Label::Certified => {
            let runs = std::iter::once(doc.pointer("/verification")).chain(
                doc.pointer("/payload_verifications")
                    .and_then(Value::as_array)
                    .into_iter()
                    .flatten()
                    .map(Some),
            );
            let mut peak: Option<Vec<f64>> = None;
            for run in runs.flatten() {
                let Some(p) = run
                    .pointer("/metrics/peak_feedback_torque")
                    .and_then(Value::as_array)
                    .filter(|a| a.len() == kp.len())
                    .and_then(|a| a.iter().map(Value::as_f64).collect::<Option<Vec<f64>>>())
                    .filter(|v| {
                        v.iter()
                            .all(|x| x.is_finite() && *x >= 0.0 && *x <= MAX_VALUE)
                    })
                else {
                    continue;
                };
                peak = Some(match peak {
                    Some(q) => q.iter().zip(&p).map(|(a, b)| a.max(*b)).collect(),
                    None => p,
                });
            }
            peak
        }
        Label::AsGiven { .. } => None,
    };
    let joints = (0..kp.len())
        .map(|i| {
            let headroom = u_max[i] - gravity[i];
            let verified = verified_peak.as_ref().map_or(0.0, |p| p[i]);
            // With a slack of 10⁻³ of it: the peak is read at instants (step ends
            // and every 1 ms of the dense output, or the updates at a rate), and a
            // controller's rectangular integral differs from the simulated one by
            // O(K_I·h·e) (a review's finding).
            let clamp = if verified > headroom {
                verified * (1.0 + RAISE_SLACK)
            } else {
                headroom
            };
            let integral_clamp = integral_bound.as_ref().map_or(headroom, |b| b[i]);
            let integral_bounded = pid && integral_bound.is_some();
            JointGains {
                joint: names[i].clone(),
                kp: kp[i],
                // A PD's K_I is 0 (validated; -0 written as 0).
                ki: if pid { ki[i] } else { 0.0 },
                kd: kd[i],
                clamp,
                clamp_raised: clamp > headroom,
                integral_clamp,
                integral_bounded,
                tracking_time_constant: if pid { (kd[i] / ki[i]).sqrt() } else { 0.0 },
            }
        })
        .collect();
    let positive_at = |pointer: &str| {
        doc.pointer(pointer)
            .and_then(Value::as_f64)
            .filter(|h| h.is_finite() && *h > 0.0 && *h <= MAX_VALUE)
    };
    let max_period = positive_at("/stability/sampled_data/max_period");
    let controller_period = positive_at("/stability/sampled_data/controller_period");
    Ok(Exported {
        law,
        pid,
        input_sha256,
        label,
        joints,
        max_period,
        controller_period,
    })
}

/// The update rate the certificate needs, as the exports state it (issue #31): for
/// gains this export certified, the least whole rate whose period is below
/// max_period (`format::least_rate`; ros2_control's `update_rate` is an integer), or
/// that none is certified; for a saved response, its own statement, not re-checked.
fn rate_lines(e: &Exported) -> Vec<String> {
    let certified = matches!(e.label, Label::Certified);
    match (e.max_period, certified) {
        (Some(h), true) => vec![
            format!(
                "Rate: the certificate holds for a digital controller that holds the whole torque (gravity term included) between updates at intervals up to {} s (stability.sampled_data.max_period): an update rate of at least {} Hz; slower is not certified.",
                crate::format::period_down(h),
                crate::format::least_rate(h)
            ),
            "  The claim: laws::arimoto::sampled (the velocity measured, not differenced; no delay between measuring and applying; the plant's viscous friction exactly as the tune stated it, none if it stated none).".into(),
            match e.controller_period {
                Some(t) => {
                    let given = 1.0 / t;
                    let written = update_rate(e).unwrap_or(0);
                    if (written as f64 - given).abs() <= 1e-9 * given {
                        format!(
                            "  update_rate below is the tune's controller_rate, {written} Hz, at which its verification ran (the torque within u_max along the motion)."
                        )
                    } else {
                        // A review's L5: a rate that is not a whole hertz (or one
                        // outside the period) is not the verified one.
                        format!(
                            "  update_rate below, {written} Hz, is a whole rate within the certified period; the tune's verification ran at its controller_rate, {} Hz, not at it.",
                            crate::format::num(given)
                        )
                    }
                }
                None if crate::format::least_rate(h) as f64 > MAX_CONTROLLER_RATE => format!("  The tune's verification (the torque within u_max along the motion) ran in continuous time, not at this rate, which is above the {MAX_CONTROLLER_RATE:e} Hz a request's controller_rate may give: it cannot be verified at it here."),
                None => "  The tune's verification (the torque within u_max along the motion) ran in continuous time, not at this rate: give the tune your controller_rate to verify at it.".into(),
            },
        ]
        .into_iter()
        .chain((crate::format::least_rate(h) > FAST_RATE).then(|| {
            format!(
                "  That is faster than {FAST_RATE} Hz, beyond the 100-1000 Hz ros2_control loops usually run at: the proof is conservative (BENCHMARKS.md, Sampled-data periods), and at your loop's rate these gains are not certified."
            )
        }))
        .collect(),
        (None, true) => vec![
            "Rate: no update rate is certified for these gains (stability.sampled_data.reason): the certificate is for the continuous-time loop only.".into(),
        ],
        (Some(h), false) => vec![format!(
            "Rate: the response states max_period {} s (stability.sampled_data), not re-checked by this export.",
            crate::format::period_down(h)
        )],
        (None, false) => vec![
            "Rate: the response states no certified update rate (stability.sampled_data).".into(),
        ],
    }
}

/// The relative slack of a raised output clamp over the verified peak (module doc).
pub const RAISE_SLACK: f64 = 1e-3;

/// A least certified rate above this, Hz, gets a line saying no usual loop runs it.
const FAST_RATE: u64 = 10_000;

/// The `update_rate` a certified export writes: the tune's own controller rate when
/// it gave one (its verification ran there; it is within the certified period, or
/// the tune would not be certified), else the least certified rate.
fn update_rate(e: &Exported) -> Option<u64> {
    let h = e.max_period?;
    let least = crate::format::least_rate(h);
    Some(match e.controller_period {
        Some(t) => {
            let r = 1.0 / t;
            let whole = r.round();
            let rate = if (r - whole).abs() <= 1e-9 * r {
                whole
            } else {
                r.ceil()
            };
            if rate.is_finite() && rate >= 1.0 && 1.0 / rate < h {
                rate as u64
            } else {
                least
            }
        }
        None => least,
    })
}

/// The gains of a response this process computed, labelled certified; refused when
/// the response is not certified or cannot be written (pointers into the response).
pub fn read_computed(c: &Computed) -> Result<Exported, InvalidInput> {
    read_fields(&c.doc, Label::Certified)
}

/// The gains of a saved `tune` response, labelled as given, after every number was
/// validated and the certificate's conditions re-checked ([`recheck`]).
pub fn read_response(doc: &Value) -> Result<Exported, InvalidInput> {
    let mut e = read_fields(
        doc,
        Label::AsGiven {
            rechecked: Vec::new(),
            not_rechecked: Vec::new(),
        },
    )?;
    e.label = recheck(doc, &e)?;
    Ok(e)
}

/// The relative difference test of the re-check.
fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= RECHECK_TOLERANCE * a.abs().max(b.abs()).max(1.0)
}

/// A stated condition: (index, id, lhs, rhs).
struct Stated {
    index: usize,
    id: String,
    lhs: f64,
    rhs: f64,
}

/// Re-checks a saved response from the document alone, with the law's own code
/// through the dispatcher: the conditions of a `check` of the response's gains on
/// its stated bounds (given bounds, so microseconds), and, for the PID, its stated
/// start step ‖q0 − q_d‖. Every condition that check evaluates must be in the
/// response's `stability` with the same sides and must hold; the stated conditions
/// it does not evaluate (a disturbance's, and then the start's, whose form depends
/// on the disturbance the response does not state) are reported as not re-checked.
/// Also: the stability section is present and of this law and bounds, every stated
/// condition holds with margin = lhs − rhs > 0, the gains are the tuner's chosen
/// candidate, and the verification passed (as given: it is not re-run).
pub fn recheck(doc: &Value, e: &Exported) -> Result<Label, InvalidInput> {
    let mut errors = Errors::default();
    let n = e.joints.len();
    // Bounds proved on the motion's box (issue #28): the region's conditions need the
    // box's model, q0 and q_d, which a saved response does not carry whole.
    if doc
        .pointer("/bounds/detail/domain_kind")
        .and_then(Value::as_str)
        == Some("motion")
    {
        return Err(InvalidInput::field(
            "/bounds/detail/domain_kind",
            "is \"motion\": a certificate on the motion's box is re-checked from the robot's model over that box, which a saved response does not carry; export from the tune request instead (its certificate is then computed by the export), or tune with bounds_options.domain \"full_turn\"",
        ));
    }
    // The bounds the certificate was computed on.
    let method = doc.pointer("/bounds/method").and_then(Value::as_str);
    if method != Some("sound") {
        errors.push(
            "/bounds/method",
            format!(
                "must be \"sound\": a certified tune of this law runs on a model's proved bounds (sampled bounds never certify), got {}",
                doc.pointer("/bounds/method").map_or("nothing".into(), Value::to_string)
            ),
        );
    }
    match doc.pointer("/bounds/dof").and_then(Value::as_u64) {
        Some(d) if usize::try_from(d).is_ok_and(|d| d == n) => {}
        _ => errors.push("/bounds/dof", format!("must be {n}, the number of gains")),
    }
    let bound = |name: &str, open_low: bool, errors: &mut Errors| {
        number(
            doc,
            &format!("/bounds/{name}"),
            (0.0, MAX_VALUE),
            open_low,
            name,
            errors,
        )
    };
    let lambda_max = bound("lambda_max", true, &mut errors);
    let lambda_min = bound("lambda_min", true, &mut errors);
    let k_c = bound("k_c", false, &mut errors);
    let k_g = bound("k_g", false, &mut errors);
    let k_m = bound("k_m", false, &mut errors);
    // The stability section.
    let stability = match doc.get("stability") {
        Some(s @ Value::Object(_)) => Some(s),
        _ => {
            errors.push(
                "/stability",
                "required: the certificate (its conditions are re-checked against the gains)",
            );
            None
        }
    };
    let mut stated: Vec<Stated> = Vec::new();
    if let Some(s) = stability {
        if s.get("law").and_then(Value::as_str) != Some(e.law.as_str()) {
            errors.push(
                "/stability/law",
                format!("must be {}, the response's law", e.law),
            );
        }
        if s.get("bounds_method").and_then(Value::as_str) != method {
            errors.push(
                "/stability/bounds_method",
                "must be the bounds' method (/bounds/method)",
            );
        }
        if s.get("conditions_hold") != Some(&Value::Bool(true)) {
            errors.push(
                "/stability/conditions_hold",
                "must be true in a certified response",
            );
        }
        match s.get("conditions").and_then(Value::as_array) {
            None => errors.push(
                "/stability/conditions",
                "required: the certificate's conditions",
            ),
            Some(list) => {
                for (j, c) in list.iter().enumerate() {
                    let at = format!("/stability/conditions/{j}");
                    let id = c.get("id").and_then(Value::as_str).filter(|id| safe_id(id));
                    let Some(id) = id else {
                        errors.push(
                            format!("{at}/id"),
                            "must be a condition id (a-z 0-9 _ ., at most 64 characters)",
                        );
                        continue;
                    };
                    if stated.iter().any(|s| s.id == id) {
                        errors.push(format!("{at}/id"), format!("repeats {id}"));
                        continue;
                    }
                    let side = |key: &str, errors: &mut Errors| {
                        number(
                            c,
                            &format!("/{key}"),
                            (-MAX_VALUE, MAX_VALUE),
                            false,
                            key,
                            errors,
                        )
                    };
                    let mut own = Errors::default();
                    let (lhs, rhs, margin) = (
                        side("lhs", &mut own),
                        side("rhs", &mut own),
                        side("margin", &mut own),
                    );
                    for f in own.0 {
                        errors.push(format!("{at}{}", f.pointer), f.detail);
                    }
                    let (Some(lhs), Some(rhs), Some(margin)) = (lhs, rhs, margin) else {
                        continue;
                    };
                    if c.get("holds") != Some(&Value::Bool(true)) || margin <= 0.0 {
                        errors.push(
                            at.clone(),
                            format!(
                                "{id} must hold (holds true, margin > 0) in a certified response"
                            ),
                        );
                    } else if !same(margin, lhs - rhs) {
                        errors.push(
                            format!("{at}/margin"),
                            format!("is {margin}, but lhs − rhs is {}", lhs - rhs),
                        );
                    }
                    stated.push(Stated {
                        index: j,
                        id: id.to_string(),
                        lhs,
                        rhs,
                    });
                }
            }
        }
    }
    // The gains are the tuner's chosen (admissible, certified) candidate.
    let chosen = doc
        .pointer("/tuning/chosen")
        .and_then(Value::as_u64)
        .and_then(|c| usize::try_from(c).ok());
    match chosen.and_then(|c| doc.pointer("/tuning/candidates")?.get(c).map(|v| (c, v))) {
        None => errors.push(
            "/tuning/chosen",
            "required: the index of the tuner's chosen candidate in /tuning/candidates (a certified tune has one)",
        ),
        Some((c, candidate)) => {
            if candidate.get("admissible") != Some(&Value::Bool(true)) {
                errors.push(
                    format!("/tuning/candidates/{c}/admissible"),
                    "the chosen candidate must be admissible (certified and meeting the aims)",
                );
            }
            for key in ["kp", "kd", "ki"] {
                for (i, j) in e.joints.iter().enumerate() {
                    let ours = match key {
                        "kp" => j.kp,
                        "kd" => j.kd,
                        _ => j.ki,
                    };
                    let theirs = candidate.pointer(&format!("/gains/{key}/{i}")).and_then(Value::as_f64);
                    if theirs != Some(ours) {
                        errors.push(
                            format!("/gains/{key}/{i}"),
                            format!(
                                "is {ours}, but the tuner's chosen candidate /tuning/candidates/{c}/gains/{key}/{i} is {}: these are not the gains the tune chose, certified and verified",
                                theirs.map_or("missing".into(), |t| t.to_string())
                            ),
                        );
                    }
                }
            }
        }
    }
    // The verification (as given: not re-run).
    if doc.pointer("/verification/passed") != Some(&Value::Bool(true)) {
        errors.push(
            "/verification/passed",
            "must be true: a certified tune of this law passed its verification",
        );
    }
    // Its parts must say what `passed` says (review of issue #26: `passed: true`
    // went through beside a diverged run or a torque over the limit).
    if doc.pointer("/verification/status").and_then(Value::as_str) != Some("settled") {
        errors.push(
            "/verification/status",
            "must be \"settled\": a verification that passed settled",
        );
    }
    if doc.pointer("/verification/metrics/torque_limit_exceeded") != Some(&Value::Bool(false)) {
        errors.push(
            "/verification/metrics/torque_limit_exceeded",
            "must be false: a verification that passed stayed within u_max",
        );
    }
    let names: Vec<&str> = e.joints.iter().map(|j| j.joint.as_str()).collect();
    if let Some(v) = doc.pointer("/verification/joints")
        && v.as_array().is_none_or(|list| {
            list.len() != names.len() || list.iter().zip(&names).any(|(a, b)| a.as_str() != Some(b))
        })
    {
        errors.push(
            "/verification/joints",
            "must name the joints of /bounds/detail/joints, in their order",
        );
    }
    let (Some(lambda_max), Some(lambda_min), Some(k_c), Some(k_g), Some(k_m), true) =
        (lambda_max, lambda_min, k_c, k_g, k_m, errors.is_empty())
    else {
        return Err(InvalidInput::fields(errors.0));
    };
    // The law's own conditions on the stated gains and bounds.
    let disturbed = stated
        .iter()
        .any(|s| s.id.starts_with("arimoto.disturbance_"));
    let start = stated
        .iter()
        .find(|s| s.id == "arimoto.initial_state_in_domain");
    let mut controller = serde_json::json!({
        "law": e.law,
        "kp": e.joints.iter().map(|j| j.kp).collect::<Vec<_>>(),
        "kd": e.joints.iter().map(|j| j.kd).collect::<Vec<_>>(),
    });
    if e.pid {
        controller["ki"] = e.joints.iter().map(|j| j.ki).collect::<Vec<_>>().into();
    }
    let mut request = serde_json::json!({
        "robot": {"bounds": {"dof": n, "lambda_max": lambda_max, "lambda_min": lambda_min,
                             "k_c": k_c, "k_g": k_g, "k_m": k_m}},
        "controller": controller,
    });
    if e.pid {
        let Some(start) = start else {
            return Err(InvalidInput::field(
                "/stability/conditions",
                "lacks arimoto.initial_state_in_domain: the PID theorem is local, and a certified PID tune states its start's distance ‖q0 − q_d‖ to the target",
            ));
        };
        // Without a disturbance the start condition's rhs is the step ‖q0 − q_d‖;
        // with one it is W(x(0)), whose terms the response does not state, so the
        // start condition is left as given and any step serves the others.
        let step = if disturbed { 0.0 } else { start.rhs };
        if !(0.0..std::f64::consts::PI).contains(&step) {
            return Err(InvalidInput::field(
                format!("/stability/conditions/{}/rhs", start.index),
                format!(
                    "is the start's distance ‖q0 − q_d‖ = {step}: it must be in [0, π) (the certified region lies inside ‖θ − θ₀‖ < π)"
                ),
            ));
        }
        // A target at that distance from q0 = 0: the condition's rhs is the step.
        let each = step / (n as f64).sqrt();
        request["q_d"] = vec![each; n].into();
        request["q0"] = vec![0.0; n].into();
    }
    let outcome = execute::parse_value(Kind::Check, &request)
        .and_then(|parsed| execute::run(&parsed, &WorkLimit::none()))
        .map_err(|err| {
            InvalidInput::fields(
                err.errors
                    .into_iter()
                    .map(|f| recheck_pointer(f, start.map(|s| s.index)))
                    .collect(),
            )
        })?;
    let recomputed = outcome.conditions();
    let mut rechecked: Vec<String> = Vec::new();
    for c in recomputed {
        if disturbed && c.id == "arimoto.initial_state_in_domain" {
            continue;
        }
        let Some(s) = stated.iter().find(|s| s.id == c.id) else {
            errors.push(
                "/stability/conditions",
                format!(
                    "lacks {}, which {} requires: re-evaluated from the response's gains and bounds it is lhs {} against rhs {}",
                    c.id, e.law, c.lhs, c.rhs
                ),
            );
            continue;
        };
        let at = format!("/stability/conditions/{}", s.index);
        if !c.holds {
            errors.push(
                at.clone(),
                format!(
                    "{} does not hold when re-evaluated from the response's gains and bounds: lhs {} against rhs {}",
                    c.id, c.lhs, c.rhs
                ),
            );
        }
        for (side, stated_value, value) in [("lhs", s.lhs, c.lhs), ("rhs", s.rhs, c.rhs)] {
            if !same(stated_value, value) {
                errors.push(
                    format!("{at}/{side}"),
                    format!(
                        "is {stated_value}; {} re-evaluated from the response's gains and bounds gives {value}: the stability section was not computed for these gains and bounds",
                        c.id
                    ),
                );
            }
        }
        rechecked.push(c.id.to_string());
    }
    if errors.is_empty() && !outcome.reasons().is_empty() {
        errors.push(
            "/stability",
            format!(
                "re-evaluated from the response's gains and bounds, the certificate does not hold: {}",
                outcome.reasons().join(", ")
            ),
        );
    }
    // The re-check runs on the stated bounds without the model's gravity, so it
    // cannot evaluate the torque conditions; a tune within u_max (every exported one:
    // the clamps need u_max) states them, and a response without them is not one.
    // Review of issue #26: deleting them left no word of torque in the header.
    for id in [
        "torque.holding_at_target",
        "arimoto.start_torque_within_limit",
    ] {
        if !stated.iter().any(|s| s.id == id) {
            errors.push(
                "/stability/conditions",
                format!(
                    "lacks {id}, which a tune within tuning.u_max states (the torque the law commands against u_max)"
                ),
            );
        }
    }
    let not_rechecked = stated
        .iter()
        .filter(|s| !rechecked.contains(&s.id))
        .map(|s| s.id.clone())
        .collect();
    errors.result(Label::AsGiven {
        rechecked,
        not_rechecked,
    })
}

/// A refusal of the re-check's own request, at the response's pointer it came from.
fn recheck_pointer(f: FieldError, start: Option<usize>) -> FieldError {
    let pointer = if let Some(rest) = f.pointer.strip_prefix("/robot/bounds/") {
        format!("/bounds/{rest}")
    } else if let Some(rest) = f.pointer.strip_prefix("/controller/") {
        format!("/gains/{rest}")
    } else if f.pointer.starts_with("/q_d") || f.pointer.starts_with("/q0") {
        start.map_or("/stability".into(), |j| {
            format!("/stability/conditions/{j}/rhs")
        })
    } else {
        "/stability".into()
    };
    FieldError::new(
        pointer,
        format!("re-checking the certificate: {}", f.detail),
    )
}

/// Runs a `tune` request for an export: checks first what an export cannot write
/// (a `check` request, another law, motors), then the one dispatcher within `limit`.
pub fn run_request(request: &Value, limit: &WorkLimit) -> Result<Computed, InvalidInput> {
    let mut request = request.clone();
    let Some(o) = request.as_object_mut() else {
        return Err(InvalidInput::field("", "a request is a JSON object"));
    };
    // A batch file's kind: only a tune is exported.
    match o.remove("kind") {
        None => {}
        Some(Value::String(k)) if k == "tune" => {}
        Some(k) => {
            return Err(InvalidInput::field(
                "/kind",
                format!("export runs a tune request (kind \"tune\" or no kind), got {k}"),
            ));
        }
    }
    let controller = o.get("controller");
    for key in ["kp", "kd", "ki"] {
        if controller
            .and_then(|c| c.get(key))
            .is_some_and(|v| !v.is_null())
        {
            return Err(InvalidInput::field(
                format!("/controller/{key}"),
                "export runs the request as a tune, which computes the gains: remove them (a check request is not exported: a check computes neither the gravity torque over the motion that the clamps need nor a verification; export its tune instead)",
            ));
        }
    }
    let law = match controller.and_then(|c| c.get("law")) {
        None | Some(Value::Null) => "saturated_pid".to_string(),
        Some(Value::String(l)) => l.clone(),
        Some(v) => v.to_string(),
    };
    if let Some(why) = law_refusal(&law) {
        return Err(InvalidInput::field("/controller/law", why));
    }
    if o.get("motors").is_some_and(|m| !m.is_null()) {
        return Err(InvalidInput::field("/motors", MOTORS_REFUSAL));
    }
    let parsed = execute::parse_value(Kind::Tune, &request)?;
    let outcome = execute::run(&parsed, limit)?;
    Ok(Computed::new(&outcome, &parsed.provenance))
}

/// Writes a computed response (certified, else refused). Refusals point into the
/// response, whose fields the caller's input may not have: `export_request` puts
/// them at the request's document with the response's pointer in the detail.
pub fn export_computed(c: &Computed, format: Format) -> Result<String, InvalidInput> {
    read_computed(c).and_then(|e| write(&e, format))
}

/// [`export_computed`] of the response `c` computed for `request` (the web form's
/// tune): the complete model reads the request's robot, without running the tune
/// again.
pub fn export_computed_for(
    c: &Computed,
    request: &Value,
    format: Format,
) -> Result<String, InvalidInput> {
    export_computed_for_with(c, request, format, ModelOptions::default())
}

/// What the complete MuJoCo model (format mujoco-model) takes beyond the tune.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ModelOptions<'a> {
    /// The directory MuJoCo is to read the URDF's mesh files from (`<compiler
    /// meshdir>`; `package://PKG/PATH` is PKG/PATH there): without it no mesh is
    /// written, so the file loads wherever it is (`export::mjcf`).
    pub mesh_dir: Option<&'a str>,
}

/// The longest `mesh_dir` accepted, bytes.
pub const MAX_MESH_DIR_BYTES: usize = 4096;

impl ModelOptions<'_> {
    /// Refuses options `format` does not take, and a `mesh_dir` that is empty, too
    /// long or has a control character.
    pub fn check(&self, format: Format) -> Result<(), InvalidInput> {
        let Some(dir) = self.mesh_dir else {
            return Ok(());
        };
        if format != Format::MujocoModel {
            return Err(InvalidInput::field(
                "",
                "mesh_dir is for the complete MuJoCo model (format mujoco-model): the other formats draw nothing",
            ));
        }
        let why = if dir.trim().is_empty() {
            Some("is empty".to_string())
        } else if dir.len() > MAX_MESH_DIR_BYTES {
            Some(format!(
                "is {} bytes; at most {MAX_MESH_DIR_BYTES} are accepted",
                dir.len()
            ))
        } else if dir
            .chars()
            .any(|c| c.is_control() || matches!(c, '\u{FFFE}' | '\u{FFFF}'))
        {
            Some("has a control character or a non-character (U+FFFE, U+FFFF), which XML cannot hold".to_string())
        } else {
            None
        };
        match why {
            Some(why) => Err(InvalidInput::field(
                "",
                format!(
                    "mesh_dir {why}: give the directory MuJoCo is to read the URDF's meshes from"
                ),
            )),
            None => Ok(()),
        }
    }
}

/// [`export_computed_for`] with the complete model's options.
pub fn export_computed_for_with(
    c: &Computed,
    request: &Value,
    format: Format,
    options: ModelOptions<'_>,
) -> Result<String, InvalidInput> {
    options.check(format)?;
    match format {
        Format::MujocoModel => {
            read_computed(c).and_then(|e| model_of_request(request, &e, &c.doc, options))
        }
        _ => export_computed(c, format),
    }
}

/// A tune request run and exported: labelled certified, or refused (not certified,
/// or not writable), within `limit`.
pub fn export_request(
    request: &Value,
    format: Format,
    limit: &WorkLimit,
) -> Result<String, InvalidInput> {
    export_request_with(request, format, ModelOptions::default(), limit)
}

/// [`export_request`] with the complete model's options (checked before the tune
/// runs).
pub fn export_request_with(
    request: &Value,
    format: Format,
    options: ModelOptions<'_>,
    limit: &WorkLimit,
) -> Result<String, InvalidInput> {
    options.check(format)?;
    let c = run_request(request, limit)?;
    let written = export_computed_for_with(&c, request, format, options);
    written.map_err(|e| {
        InvalidInput::fields(
            e.errors
                .into_iter()
                .map(|f| {
                    if f.pointer == "/certified" {
                        // Not certified at the request's rate: the rate is a field
                        // to change (review of issue #31, L5).
                        let at_rate = c
                            .doc
                            .get("reasons")
                            .and_then(Value::as_array)
                            .is_some_and(|r| {
                                r.iter().any(|x| {
                                    x.as_str() == Some("sampled.period_within_certified")
                                })
                            });
                        FieldError::new(
                            if at_rate { "/controller_rate" } else { "" },
                            format!(
                                "the tune of this request is not certified (reasons {}): export writes certified gains only (the tune's response says why)",
                                c.doc.get("reasons").map(Value::to_string).unwrap_or_default()
                            ),
                        )
                    } else {
                        FieldError::new(
                            "",
                            format!("the tune's response at {}: {}", f.pointer, f.detail),
                        )
                    }
                })
                .collect(),
        )
    })
}

/// A saved tune response exported as given (validated and re-checked), or refused.
pub fn export_response(doc: &Value, format: Format) -> Result<String, InvalidInput> {
    read_response(doc).and_then(|e| write(&e, format))
}

/// Either input ([`classify`]): a request is run within `limit`, a response exported
/// as given.
pub fn export_within(
    doc: &Value,
    format: Format,
    limit: &WorkLimit,
) -> Result<String, InvalidInput> {
    match classify(doc)? {
        Input::Request => export_request(doc, format, limit),
        Input::Response => export_response(doc, format),
    }
}

/// [`export_within`] without a work limit (the CLI's and the library's default).
pub fn export(doc: &Value, format: Format) -> Result<String, InvalidInput> {
    export_within(doc, format, &WorkLimit::none())
}

/// Writes validated gains in `format`; the complete model needs the robot, which
/// only a tune request has ([`export_request`]).
pub fn write(e: &Exported, format: Format) -> Result<String, InvalidInput> {
    match format {
        Format::Ros2Control => Ok(ros2_control(e)),
        Format::Mujoco => Ok(mujoco(e)),
        Format::MujocoModel => Err(InvalidInput::field("", MODEL_NEEDS_REQUEST)),
    }
}

const MODEL_NEEDS_REQUEST: &str = "the complete MuJoCo model (format mujoco-model) is written from a tune request, whose robot it reads; a saved response has no robot model: export the request, or use format mujoco for the actuators alone";

/// The tune request's robot, q0 and q_d, read after its tune ran (so every field
/// was validated), for the complete model; u_max is the response's.
fn model_of_request(
    request: &Value,
    e: &Exported,
    doc: &Value,
    options: ModelOptions<'_>,
) -> Result<String, InvalidInput> {
    let parsed = execute::parse_value(Kind::Tune, request)?;
    let execute::Body::Request(raw) = &parsed.body else {
        return Err(InvalidInput::field("", "a tune request"));
    };
    let Some(robot) = raw.robot.as_ref() else {
        return Err(InvalidInput::field("/robot", MODEL_NEEDS_REQUEST));
    };
    let robot = crate::robot::model_robot(&robot.model_fields()).map_err(InvalidInput::fields)?;
    let model = robot.nominal();
    let n = model.dof();
    let per_joint = |v: Option<&crate::validate::PerJoint>, default: f64| -> Vec<f64> {
        match v {
            None => vec![default; n],
            Some(crate::validate::PerJoint::Scalar(x)) => vec![*x; n],
            Some(crate::validate::PerJoint::Array(a)) => a.clone(),
        }
    };
    let q0 = per_joint(raw.q0.as_ref(), 0.0);
    let q_d = per_joint(raw.q_d.as_ref(), 0.0);
    let u_max: Vec<f64> = doc["tuning"]["u_max"]
        .as_array()
        .map(|a| a.iter().filter_map(Value::as_f64).collect())
        .unwrap_or_default();
    if q0.len() != n || q_d.len() != n || u_max.len() != n || e.joints.len() != n {
        return Err(InvalidInput::field(
            "",
            format!(
                "the tune's model has {n} joints, its q0 {}, q_d {}, u_max {} and gains {}",
                q0.len(),
                q_d.len(),
                u_max.len(),
                e.joints.len()
            ),
        ));
    }
    // The plant's friction, as the tune's validation resolves it
    // (`contract::validation::robot::friction_of`): each part the request's, else
    // the URDF's `<dynamics>`, else none.
    let file = robot
        .urdf
        .as_ref()
        .and_then(crate::robot::UrdfFacts::friction);
    let requested = raw.friction.clone().unwrap_or_default();
    let part = |given: Option<&crate::validate::PerJoint>, file: Option<Vec<f64>>| match given {
        Some(_) => per_joint(given, 0.0),
        None => file
            .filter(|f| f.len() == n)
            .unwrap_or_else(|| vec![0.0; n]),
    };
    let (file_viscous, file_coulomb) = file.unzip();
    let viscous = part(requested.viscous.as_ref(), file_viscous);
    let coulomb = part(requested.coulomb.as_ref(), file_coulomb);
    Ok(mjcf::write(
        e,
        &mjcf::Robot {
            model: &model,
            q0: &q0,
            q_d: &q_d,
            u_max: &u_max,
            source: &robot.source,
            geometry: robot.urdf.as_ref().map(|u| &u.geometry),
            mesh_dir: options.mesh_dir,
            viscous: &viscous,
            coulomb: &coulomb,
        },
    ))
}

/// `{}` of a finite f64 (every number here was checked finite): the shortest decimal
/// that reads back to the same number, never in exponent form, with a `.0` added to
/// a whole number so that YAML reads a float.
fn num(x: f64) -> String {
    debug_assert!(x.is_finite());
    let s = format!("{x}");
    if s.contains('.') { s } else { format!("{s}.0") }
}

/// A YAML double-quoted scalar: `\` and `"` escaped, and every character outside
/// printable ASCII written as an escape (so no line break or BOM can enter).
pub fn yaml_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '"' => out.push_str("\\\""),
            ' '..='~' => out.push(c),
            c if (c as u32) <= 0xff => out.push_str(&format!("\\x{:02x}", c as u32)),
            c if (c as u32) <= 0xffff => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push_str(&format!("\\U{:08x}", c as u32)),
        }
    }
    out.push('"');
    out
}

/// An XML attribute value's text: `& < > " '` escaped, and any character XML 1.0
/// cannot hold (controls other than tab) written as `?`.
pub fn xml_attribute(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // Not XML 1.0 characters (a control character, U+FFFE, U+FFFF).
            c if c.is_control() || matches!(c, '\u{FFFE}' | '\u{FFFF}') => out.push('?'),
            c => out.push(c),
        }
    }
    out
}

/// One comment line's text: printable ASCII only (anything else is `?`), and, in
/// XML, no `--` and no trailing `-` (either would end or break the comment).
fn comment_text(s: &str, xml: bool) -> String {
    let mut out: String = s
        .chars()
        .map(|c| if matches!(c, ' '..='~') { c } else { '?' })
        .collect();
    if xml {
        while out.contains("--") {
            out = out.replace("--", "- -");
        }
        if out.ends_with('-') {
            out.push(' ');
        }
    }
    out
}

/// The header's lines (without comment markers).
fn header_lines(e: &Exported) -> Vec<String> {
    let mut lines = vec![format!(
        "gaintune {} export of {} gains",
        env!("CARGO_PKG_VERSION"),
        e.law
    )];
    match &e.label {
        Label::Certified => {
            lines.push(format!(
                "certified: this export ran the tune and its certificate holds for these gains (request input_sha256 {})",
                e.input_sha256
            ));
            lines.push("  (its conditions, the model's sound bounds and the verification run, all computed by this export)".into());
        }
        Label::AsGiven {
            rechecked,
            not_rechecked,
        } => {
            lines.push(
                "as given: certificate not recomputed by this export; re-checked: every number"
                    .into(),
            );
            lines.push(
                "  validated, the gains are the tuner's chosen candidate, and these conditions"
                    .into(),
            );
            lines.push(format!(
                "  re-evaluated from the gains and the response's bounds: {}",
                rechecked.join(", ")
            ));
            let mut unchecked = vec![
                "the bounds are true (sound) bounds of the robot".to_string(),
                "the verification run".to_string(),
            ];
            if e.pid {
                unchecked.push("the start's stated distance to the target".into());
            }
            if !not_rechecked.is_empty() {
                unchecked.push(format!("conditions {}", not_rechecked.join(", ")));
            }
            lines.push(format!(
                "  not re-checked (the response's word): {}",
                unchecked.join("; ")
            ));
            lines.push(format!(
                "  (the response answers the request with input_sha256 {})",
                e.input_sha256
            ));
        }
    }
    lines.push(
        "The law is this PID plus the model's gravity torque g(q): add g(q) to the effort".into(),
    );
    lines.push("command outside the PID; these gains alone do not compensate gravity.".into());
    let raised: Vec<&str> = e
        .joints
        .iter()
        .filter(|j| j.clamp_raised)
        .map(|j| j.joint.as_str())
        .collect();
    if raised.is_empty() {
        lines.push(
            "Clamps: the output at u_max minus the gravity torque sampled over this motion; the integral term"
                .into(),
        );
    } else {
        lines.push(format!(
            "Clamps: the output at u_max minus the gravity torque sampled over this motion, raised on {} to 1.001 times the PID output's peak found on the verified runs (metrics.peak_feedback_torque of verification and payload_verifications, read at the simulation's step ends and every 1 ms, or at each update at a rate), which that would cut, so that the clamp does not cut the motion as verified; where |g(q)| is within the sampled gravity torque the total then exceeds u_max there by at most the raise, which the drive's own limit must take; the integral term",
            raised.join(", ")
        ));
    }
    // From the flag, not from the clamps' values: a raised output clamp differs
    // from the headroom too (a review's finding).
    lines.push(
        if !e.pid {
            "  none (a PD has no integral term)."
        } else if e.joints.iter().all(|j| j.integral_bounded) {
            "  at its bound on the certified set (stability.torque_on_set.integral or sampled_data.integral_bound, the larger: never acts on a certified motion)."
        } else {
            "  at the headroom u_max minus that gravity torque (not proved inactive: no bound of it on a certified set here)."
        }
        .into(),
    );
    lines
}

/// The ros2_control parameters: a `pid_controller`-style `ros__parameters` block
/// with `dof_names` and one `gains.<joint>` entry per joint (control_toolbox
/// `PidROS` keys).
fn ros2_control(e: &Exported) -> String {
    let mut out = String::new();
    for line in header_lines(e) {
        out.push_str(&format!("# {}\n", comment_text(&line, false)));
    }
    out.push_str("# D damps the velocity (the verified law): keep the velocity reference 0, so that\n# the error's derivative is -q_dot, not a finite difference of a step.\n");
    for line in rate_lines(e) {
        out.push_str(&format!("# {}\n", comment_text(&line, false)));
    }
    if let (Some(rate), Label::Certified) = (update_rate(e), &e.label) {
        out.push_str(&format!(
            "controller_manager:\n  ros__parameters:\n    update_rate: {rate}  # Hz, within the certified controller period (header: Rate)\n"
        ));
    }
    out.push_str("gaintune_pid_controller:\n  ros__parameters:\n    dof_names:\n");
    for j in &e.joints {
        out.push_str(&format!("      - {}\n", yaml_string(&j.joint)));
    }
    out.push_str("    command_interface: effort\n    reference_and_state_interfaces: [\"position\", \"velocity\"]\n    gains:\n");
    for j in &e.joints {
        let strategy = if e.pid { "back_calculation" } else { "none" };
        let i_clamp = if e.pid { j.integral_clamp } else { 0.0 };
        out.push_str(&format!(
            "      {}:\n        p: {}\n        i: {}\n        d: {}\n        i_clamp_max: {}\n        i_clamp_min: {}\n        u_clamp_max: {}\n        u_clamp_min: {}\n        saturation: true\n        antiwindup_strategy: {strategy}\n        tracking_time_constant: {}\n        error_deadband: 0.0\n",
            yaml_string(&j.joint),
            num(j.kp),
            num(j.ki),
            num(j.kd),
            num(i_clamp),
            num(-i_clamp),
            num(j.clamp),
            num(-j.clamp),
            num(j.tracking_time_constant),
        ));
    }
    out
}

/// The `<pid>` (PID) or `<position>` (PD) element of every joint, one per line at
/// the `<actuator>` block's indent: the fragment's and the complete model's.
fn actuator_elements(e: &Exported) -> String {
    let mut out = String::new();
    for j in &e.joints {
        let name = xml_attribute(&format!("gaintune_{}", j.joint));
        let joint = xml_attribute(&j.joint);
        let force = format!(
            "forcelimited=\"true\" forcerange=\"{} {}\"",
            num(-j.clamp),
            num(j.clamp)
        );
        if e.pid {
            out.push_str(&format!(
                "    <pid name=\"{name}\" joint=\"{joint}\" kp=\"{}\" ki=\"{}\" kv=\"{}\" imax=\"{}\" {force}/>\n",
                num(j.kp),
                num(j.ki),
                num(j.kd),
                num(j.integral_clamp / j.ki)
            ));
        } else {
            out.push_str(&format!(
                "    <position name=\"{name}\" joint=\"{joint}\" kp=\"{}\" kv=\"{}\" {force}/>\n",
                num(j.kp),
                num(j.kd)
            ));
        }
    }
    out
}

/// The actuator fragment's lines on the timestep (review of issue #31, M4): MuJoCo
/// updates an actuator once per step, holding its force over the step, so the
/// user's `<option timestep>` is the controller period the certificate is about.
fn fragment_timestep_lines(e: &Exported) -> Vec<String> {
    let certified = matches!(e.label, Label::Certified);
    match (e.max_period, certified) {
        (Some(h), true) => vec![format!(
            "Timestep: MuJoCo computes these actuators' forces once per step and holds them over it, so the certificate covers your model's <option timestep> up to {} s (stability.sampled_data.max_period; its claim: laws::arimoto::sampled); a longer timestep is not certified (MuJoCo's step is an integrator's in any case, not the claim's held torque on the continuous plant).",
            crate::format::period_down(h)
        )],
        (None, true) => vec![
            "Timestep: no update interval is certified for these gains (stability.sampled_data.reason): the certificate is for the continuous-time loop, which no MuJoCo timestep is.".into(),
        ],
        (Some(h), false) => vec![format!(
            "Timestep: the response states max_period {} s (stability.sampled_data), not re-checked by this export; MuJoCo holds each actuator's force over a step, so that is the longest timestep it speaks for.",
            crate::format::period_down(h)
        )],
        (None, false) => vec![
            "Timestep: the response states no certified update interval (stability.sampled_data).".into(),
        ],
    }
}

/// The MuJoCo actuators, as a document to `<include>` in the robot's MJCF (its
/// joints named as in the URDF): `<position>` for PD, `<pid>` for PID.
fn mujoco(e: &Exported) -> String {
    let mut out = String::from("<!--\n");
    for line in header_lines(e) {
        out.push_str(&format!("  {}\n", comment_text(&line, true)));
    }
    for line in fragment_timestep_lines(e) {
        out.push_str(&format!("  {}\n", comment_text(&line, true)));
    }
    out.push_str("  MuJoCo 4.1 (checked): position kp/kv; pid kp/ki/kv with imax clamping the\n  integral state (rad s), imax = i_clamp/K_I (the header's Clamps). A pid has two controls per\n  joint: ctrl[2k] the position target, ctrl[2k+1] the velocity target (keep 0).\n  Its only anti-windup is imax.\n  Gravity: give every body gravcomp=\"1\" and every joint actuatorgravcomp=\"true\" with\n  actuatorfrcrange=\"-u_max u_max\", so that the compensation goes through the actuators\n  and the total (compensation plus PID) is clamped at u_max, as gaintune simulated\n  (qfrc_applied or gravcomp alone bypass the limit); the format mujoco-model writes it so.\n-->\n<mujoco model=\"gaintune-actuators\">\n  <actuator>\n");
    out.push_str(&actuator_elements(e));
    out.push_str("  </actuator>\n</mujoco>\n");
    out
}

#[cfg(test)]
mod period_text_tests {
    use super::{Exported, Label, update_rate};
    use crate::format::period_down as period_text;

    fn exported(max_period: Option<f64>, controller_period: Option<f64>) -> Exported {
        Exported {
            law: "pid_gravity_compensation".into(),
            pid: true,
            input_sha256: "0".repeat(64),
            label: Label::Certified,
            joints: Vec::new(),
            max_period,
            controller_period,
        }
    }

    /// Review of issue #31, G1: the YAML's update_rate is the tune's own rate when
    /// it verified at one, else the least certified rate; never a rate whose period
    /// is above max_period.
    #[test]
    fn update_rate_is_the_verified_rate_or_the_least_certified_one() {
        assert_eq!(
            update_rate(&exported(Some(2e-3), Some(1.0 / 800.0))),
            Some(800)
        );
        // Strictly within (the condition is max_period > 1/controller_rate): a
        // whole 1/h is one hertz too slow (review of issue #31, L5).
        assert_eq!(update_rate(&exported(Some(1e-3), None)), Some(1001));
        assert_eq!(update_rate(&exported(Some(1e-3), Some(1e-3))), Some(1001));
        assert_eq!(
            update_rate(&exported(Some(3.3776570946838597e-4), None)),
            Some(2961)
        );
        // A stated period longer than the certified one is not written.
        assert_eq!(update_rate(&exported(Some(1e-3), Some(2e-3))), Some(1001));
        assert_eq!(update_rate(&exported(None, Some(1e-3))), None);
        for h in [1e-7, 3.1e-6, 0.0007, 0.013] {
            let r = update_rate(&exported(Some(h), None)).expect("a rate");
            assert!(1.0 / (r as f64) < h, "{h}: {r}");
        }
    }

    #[test]
    fn a_period_is_written_rounded_down_never_up() {
        for h in [
            5.368702917378128e-7,
            1e-3,
            0.00031177215209917986,
            9.99999e-5,
            1.0,
            123.456,
        ] {
            let t = crate::format::period_down(h);
            let v: f64 = t.parse().expect("a number");
            assert!(v <= h && v >= h * (1.0 - 2e-4), "{h} → {t}");
        }
        assert_eq!(period_text(5.368702917378128e-7), "5.3687e-7");
    }
}

#[cfg(test)]
mod clamp_tests {
    use super::{Label, header_lines, read_fields};
    use crate::execute::{Kind, execute};
    use crate::work::WorkLimit;

    /// Review of issue #31: where the PID output's verified peak exceeds u_max − G
    /// (gravity opposing the PID), a certified export raises the output clamp to it,
    /// so that the clamp never cuts the verified motion's command, and says on which
    /// joints; elsewhere the clamp stays u_max − G. (The Pelican's example tune peaks
    /// below its headroom on both joints: its response is edited here to a peak of
    /// 14.9 N m on joint 2, above 15 − 0.36.)
    #[test]
    fn a_verified_pid_output_above_the_headroom_raises_the_output_clamp_to_it() {
        let text = include_str!("../examples/tune_pelican_gravity_pid.json");
        let (outcome, provenance) =
            execute(Kind::Tune, text, &WorkLimit::none()).expect("a valid request");
        let mut doc = outcome.to_json(&provenance);
        let headroom = |doc: &serde_json::Value, i: usize| {
            doc["tuning"]["u_max"][i].as_f64().expect("u_max")
                - doc["tuning"]["gravity_torque_max"][i].as_f64().expect("G")
        };
        let e = read_fields(&doc, Label::Certified).expect("exports");
        for (i, j) in e.joints.iter().enumerate() {
            assert_eq!(j.clamp, headroom(&doc, i), "{j:?}");
            assert!(!j.clamp_raised);
        }
        assert!(!header_lines(&e).iter().any(|l| l.contains("raised on")));
        let peak = 14.9;
        doc["verification"]["metrics"]["peak_feedback_torque"][1] = serde_json::json!(peak);
        let e = read_fields(&doc, Label::Certified).expect("exports");
        assert_eq!(e.joints[0].clamp, headroom(&doc, 0));
        assert!(peak > headroom(&doc, 1));
        assert_eq!(e.joints[1].clamp, peak * (1.0 + super::RAISE_SLACK));
        assert!(e.joints[1].clamp_raised);
        let name = &e.joints[1].joint;
        assert!(
            header_lines(&e).iter().any(|l| l.contains(&format!(
                "raised on {name} to 1.001 times the PID output's peak"
            ))),
            "{:?}",
            header_lines(&e)
        );
        assert!(
            header_lines(&e)
                .iter()
                .any(|l| l.contains("never acts on a certified motion")),
            "{:?}",
            header_lines(&e)
        );
        // The cold review's C1: without an integral bound on the set, a raised
        // output clamp must not make the header call the headroom a proved bound.
        let mut unbounded = doc.clone();
        unbounded["stability"]["sampled_data"]["integral_bound"] = serde_json::Value::Null;
        unbounded["stability"]["torque_on_set"] = serde_json::Value::Null;
        let e = read_fields(&unbounded, Label::Certified).expect("exports");
        assert!(e.joints[1].clamp_raised && !e.joints[1].integral_bounded);
        assert_eq!(e.joints[1].integral_clamp, headroom(&doc, 1));
        let lines = header_lines(&e);
        assert!(
            !lines
                .iter()
                .any(|l| l.contains("never acts on a certified motion"))
                && lines.iter().any(|l| l.contains("not proved inactive")),
            "{lines:?}"
        );
        // A saved response's stated peak is its word: not read.
        let e = read_fields(
            &doc,
            Label::AsGiven {
                rechecked: Vec::new(),
                not_rechecked: Vec::new(),
            },
        )
        .expect("exports");
        assert_eq!(e.joints[1].clamp, headroom(&doc, 1));
    }
}
