//! Input errors: every one names the offending field by JSON pointer (RFC 6901) and
//! says why, with the value it got.
//!
//! These are the only errors gaintune returns. "Not certified", "infeasible" and
//! "did not converge" are answers (see [`crate::report`]), never errors.

use serde::Serialize;

/// One offending field.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct FieldError {
    /// JSON pointer of the field in the request, e.g. `/robot/bounds/lambda_max`
    /// (the empty string for the document itself).
    pub pointer: String,
    /// Why it is rejected, with the value received, e.g. `must be > 0, got -1`.
    pub detail: String,
}

impl FieldError {
    pub fn new(pointer: impl Into<String>, detail: impl Into<String>) -> Self {
        Self {
            pointer: pointer.into(),
            detail: detail.into(),
        }
    }
}

/// `<pointer>: <detail>`, the pointer `(document)` for the document itself.
impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let at = if self.pointer.is_empty() {
            "(document)"
        } else {
            &self.pointer
        };
        write!(f, "{at}: {}", self.detail)
    }
}

/// A rejected request: one entry per offending field, in document order where known.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", render(.errors))]
pub struct InvalidInput {
    /// What kind of failure: `not_json` when the body does not parse at all,
    /// `invalid` when it parses but a field is wrong.
    pub kind: InvalidKind,
    pub errors: Vec<FieldError>,
}

/// Whether the request could not be read as JSON at all (HTTP 400) or had bad fields (422).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum InvalidKind {
    NotJson,
    Invalid,
}

impl InvalidInput {
    pub fn fields(errors: Vec<FieldError>) -> Self {
        Self {
            kind: InvalidKind::Invalid,
            errors,
        }
    }
    pub fn field(pointer: impl Into<String>, detail: impl Into<String>) -> Self {
        Self::fields(vec![FieldError::new(pointer, detail)])
    }
    pub fn not_json(detail: impl Into<String>) -> Self {
        Self {
            kind: InvalidKind::NotJson,
            errors: vec![FieldError::new("", detail)],
        }
    }
}

fn render(errors: &[FieldError]) -> String {
    let lines: Vec<String> = errors.iter().map(FieldError::to_string).collect();
    lines.join("\n")
}
