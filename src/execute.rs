//! The one dispatcher: a request of a kind (`tune`, `check`, `simulate`, `bounds`)
//! as text in, an [`Outcome`] or an [`InvalidInput`] out. The CLI, the HTTP routes
//! and `batch` all call it; each edge maps the result to its own form (an exit
//! status, an HTTP status, a batch entry) and nothing else.
//!
//! It is split in two: [`parse`] (JSON, shape limits, the kind's raw type) and
//! [`run`] (validation into the core's problem types, then the command), so that an
//! edge can build a request another way (the web form, a batch job) and still run
//! it here. [`execute`] is both.
//!
//! Every outcome carries its provenance ([`Provenance`]): the SHA-256 of the
//! canonical request and gaintune's version, so that a certificate can be traced to
//! exactly what was asked and a CI run compared with the last.

use serde::Serialize;

use crate::contract;
use crate::error::InvalidInput;
use crate::work::WorkLimit;

/// The commands a request can be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    Tune,
    Check,
    Simulate,
    Bounds,
}

impl Kind {
    /// Every kind, in the contract's order.
    pub const ALL: [Kind; 4] = [Kind::Tune, Kind::Check, Kind::Simulate, Kind::Bounds];

    /// The contract's name (`tune`, `check`, `simulate`, `bounds`).
    pub fn name(self) -> &'static str {
        match self {
            Kind::Tune => "tune",
            Kind::Check => "check",
            Kind::Simulate => "simulate",
            Kind::Bounds => "bounds",
        }
    }

    /// The kind of a name, if it is one.
    pub fn from_name(name: &str) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// What an answer says of where it came from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, utoipa::ToSchema)]
pub struct Provenance {
    /// SHA-256 (hex) of the canonical request: the request as JSON with `"kind"`
    /// set to its command, object keys sorted, no whitespace, numbers in serde_json's
    /// shortest round-trip form. The same request gives the same hash from the CLI,
    /// the service or a batch file (whose `kind` is part of the request).
    pub input_sha256: String,
    /// gaintune's version (Cargo's), which together with the hash fixes the answer
    /// (up to the time budgets of bounds searches that end on time).
    pub gaintune_version: &'static str,
}

/// A parsed request: its kind, its raw fields, and its provenance.
#[derive(Debug, Clone)]
pub struct Parsed {
    pub kind: Kind,
    pub body: Body,
    pub provenance: Provenance,
}

impl Parsed {
    /// Whether the request names a `kind` (allowed only in a batch: a single route
    /// refuses it when it runs, and its `input_sha256` does not tell it from the
    /// same request without it, whose `kind` the route sets).
    pub fn names_kind(&self) -> bool {
        matches!(&self.body, Body::Request(r) if r.kind.is_some())
    }
}

/// The raw fields of a request, by the type its kind reads.
#[derive(Debug, Clone)]
pub enum Body {
    /// `tune`, `check`, `simulate`.
    Request(Box<contract::RawRequest>),
    /// `bounds`.
    Bounds(Box<contract::RawBoundsRequest>),
}

/// The answer to a valid request, of any law and kind: read through
/// [`Answer`] (its verdict, reasons, conditions, gains, JSON and text), so that no
/// edge names an answer's type. A test that knows the type reads it with
/// [`Outcome::downcast_ref`].
#[derive(Debug, Clone)]
pub struct Outcome {
    kind: Kind,
    answer: std::sync::Arc<dyn Answer>,
}

pub use crate::laws::answer::{Answer, Verdict};

impl Outcome {
    /// The answer to a request of `kind`.
    pub fn new(kind: Kind, answer: Box<dyn Answer>) -> Self {
        Self {
            kind,
            answer: answer.into(),
        }
    }

    pub fn kind(&self) -> Kind {
        self.kind
    }

    /// The answer, as every edge reads it.
    pub fn answer(&self) -> &dyn Answer {
        &*self.answer
    }

    /// The answer as its type, when it is a `T` (tests; no edge reads an answer by
    /// its type).
    pub fn downcast_ref<T: 'static>(&self) -> Option<&T> {
        self.answer.as_any().downcast_ref()
    }

    pub fn verdict(&self) -> Verdict {
        self.answer.verdict()
    }

    /// The reasons of a `tune` or `check` verdict, or of a simulation that did not
    /// settle (empty for the others).
    pub fn reasons(&self) -> Vec<String> {
        self.answer.reasons()
    }

    /// The certificate's conditions of a `tune` or `check` answer (none for the
    /// others, or for a gravity tune with no gains).
    pub fn conditions(&self) -> &[crate::laws::report::Condition] {
        self.answer.conditions()
    }

    /// The gains a `tune` returns, as the response writes them (null: none).
    pub fn gains_json(&self) -> Option<serde_json::Value> {
        self.answer.gains_json()
    }

    /// Null when nothing in the answer depended on a wall clock; otherwise the
    /// sentence of the bounds search a clock ended ([`crate::robot::BoundsDetail`]'s
    /// `clock_cut`): the answer's top-level `clock_cut` (issue #28: the same request
    /// gives the same answer on every machine, or says why not).
    /// A simulation's own time budget ending its run counts too (a review of issue
    /// #31: a check's verification at a 242 kHz controller rate ran out of its 10 s
    /// on a 2-core machine, and nothing said the clock had decided).
    pub fn clock_cut(&self) -> Option<String> {
        let value = self.answer.to_value().unwrap_or(serde_json::Value::Null);
        self.clock_cut_of(&value)
    }

    /// [`Self::clock_cut`] read off the answer's own document `value` (so that
    /// `to_json` serialises the answer once): the bounds search's sentence, then each
    /// run's (`budget_cut` of the report itself, its verification and payload
    /// verifications) and the tuning report's, which speaks for its candidates.
    fn clock_cut_of(&self, value: &serde_json::Value) -> Option<String> {
        use serde_json::Value;
        let mut cuts: Vec<String> = self
            .answer
            .bounds_detail()
            .and_then(|d| d.clock_cut.clone())
            .into_iter()
            .collect();
        let runs = [Some(value), value.get("verification")]
            .into_iter()
            .flatten()
            .chain(
                value
                    .get("payload_verifications")
                    .and_then(Value::as_array)
                    .into_iter()
                    .flatten(),
            )
            .filter_map(|run| run.get("budget_cut").and_then(Value::as_str))
            .map(|cut| format!("a simulation: {cut}"));
        let tuning = value
            .get("tuning")
            .and_then(|t| t.get("clock_cut"))
            .and_then(Value::as_str)
            .map(str::to_string);
        for cut in runs.chain(tuning) {
            if !cuts.contains(&cut) {
                cuts.push(cut);
            }
        }
        (!cuts.is_empty()).then(|| cuts.join("; "))
    }

    /// The response document: the command's response with the provenance's keys
    /// (`input_sha256`, `gaintune_version`) and `clock_cut` added at its top level.
    pub fn to_json(&self, provenance: &Provenance) -> serde_json::Value {
        let mut value = self.answer.to_value().unwrap_or(serde_json::Value::Null);
        let clock_cut = self.clock_cut_of(&value);
        if let Some(o) = value.as_object_mut() {
            o.insert(
                "input_sha256".into(),
                serde_json::Value::String(provenance.input_sha256.clone()),
            );
            o.insert(
                "gaintune_version".into(),
                serde_json::Value::String(provenance.gaintune_version.into()),
            );
            o.insert(
                "clock_cut".into(),
                clock_cut.map_or(serde_json::Value::Null, serde_json::Value::String),
            );
        }
        value
    }

    /// [`Self::to_json`] as compact bytes, without the intermediate tree: the
    /// response serialised, then the provenance's keys spliced in before its closing
    /// brace (every response is a JSON object). What the service sends.
    pub fn to_json_bytes(&self, provenance: &Provenance) -> Vec<u8> {
        match self.answer.to_vec() {
            Ok(mut bytes) if bytes.last() == Some(&b'}') => {
                bytes.pop();
                let keys = serde_json::json!({
                    "input_sha256": provenance.input_sha256,
                    "gaintune_version": provenance.gaintune_version,
                    "clock_cut": self.clock_cut(),
                })
                .to_string();
                if bytes.len() > 1 {
                    bytes.push(b',');
                }
                bytes.extend_from_slice(&keys.as_bytes()[1..]);
                bytes
            }
            _ => serde_json::to_vec(&self.to_json(provenance)).unwrap_or_default(),
        }
    }

    /// The `--format text` rendering.
    pub fn text(&self) -> String {
        let body = self.answer.text();
        // After the verdict's line, so that it is read with the verdict.
        match (self.clock_cut(), body.split_once('\n')) {
            (Some(c), Some((first, rest))) => format!("{first}\n{c}\n{rest}"),
            (Some(c), None) => format!("{body}\n{c}"),
            (None, _) => body,
        }
    }
}

/// SHA-256 (hex) of the canonical form of a request of `kind` ([`Provenance`]).
pub fn input_sha256(kind: Kind, request: &serde_json::Value) -> String {
    // serde_json's Map is ordered by key (no `preserve_order`), so this is sorted;
    // `kind` is added in its place without copying the tree.
    let text = match request.as_object() {
        Some(o) => {
            let kind_value = serde_json::Value::String(kind.name().into());
            let entries: std::collections::BTreeMap<&str, &serde_json::Value> = o
                .iter()
                .map(|(k, v)| (k.as_str(), v))
                .chain(std::iter::once(("kind", &kind_value)))
                .collect();
            serde_json::to_string(&entries)
        }
        None => serde_json::to_string(request),
    }
    .unwrap_or_default();
    sha256_hex(text.as_bytes())
}

/// SHA-256 of `bytes`, as 64 lowercase hex digits (`input_sha256`, and the service's
/// key for a repeat of the same bytes).
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    use std::fmt::Write as _;
    let mut hex = String::with_capacity(64);
    for b in sha2::Sha256::digest(bytes) {
        let _ = write!(hex, "{b:02x}");
    }
    hex
}

/// Parses a request of `kind`: JSON with the contract's shape limits and repeated
/// keys refused, then the kind's raw type (unknown fields refused).
pub fn parse(kind: Kind, text: &str) -> Result<Parsed, InvalidInput> {
    let value = contract::parse_json(text)?;
    parse_value(kind, &value)
}

/// [`parse`] of a document already read by [`contract::parse_json`].
pub fn parse_value(kind: Kind, value: &serde_json::Value) -> Result<Parsed, InvalidInput> {
    let provenance = Provenance {
        input_sha256: input_sha256(kind, value),
        gaintune_version: env!("CARGO_PKG_VERSION"),
    };
    let body = match kind {
        Kind::Bounds => Body::Bounds(Box::new(contract::bounds_request_from_value(value)?)),
        _ => Body::Request(Box::new(contract::raw_request_from_value(value)?)),
    };
    Ok(Parsed {
        kind,
        body,
        provenance,
    })
}

use crate::problem::CommandKind;

impl CommandKind {
    /// The command of a request kind (`bounds` has none; it maps to `simulate`).
    fn of(kind: Kind) -> Self {
        match kind {
            Kind::Tune => Self::Tune,
            Kind::Check => Self::Check,
            _ => Self::Simulate,
        }
    }
}

/// Validates and runs a parsed request within `limit`: the contract's validator
/// (chosen by the request's law, [`contract::problem`]) into a problem, then the
/// problem's [`Solve`](crate::laws::answer::Solve). Invalid fields are an `Err`;
/// "not certified", "not settled" are outcomes.
pub fn run(parsed: &Parsed, limit: &WorkLimit) -> Result<Outcome, InvalidInput> {
    let problem = match (&parsed.body, parsed.kind) {
        (Body::Bounds(raw), _) => contract::bounds_problem(raw)?,
        (Body::Request(_), Kind::Bounds) => {
            return Err(InvalidInput::field(
                "",
                "a bounds request is read as {\"robot\": ..}",
            ));
        }
        (Body::Request(raw), kind) => contract::problem(raw, CommandKind::of(kind), limit)?,
    };
    problem
        .solve(limit)
        .map(|answer| Outcome::new(parsed.kind, answer))
}

/// [`parse`] then [`run`]: the answer to a request of `kind`, with its provenance.
pub fn execute(
    kind: Kind,
    text: &str,
    limit: &WorkLimit,
) -> Result<(Outcome, Provenance), InvalidInput> {
    let parsed = parse(kind, text)?;
    run(&parsed, limit).map(|o| (o, parsed.provenance))
}
