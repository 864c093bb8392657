//! Input errors: every one names the offending field by JSON pointer (RFC 6901) and
//! says why, with the value it got.
//!
//! These are the only errors gaintune returns. "Not certified", "infeasible" and
//! "did not converge" are answers (see `report`), never errors.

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

/// Most characters of a pointer or a detail an error echoes; past it the text is
/// cut, and says how much was left out.
pub const MAX_ECHO_CHARS: usize = 1000;

/// Most characters of one quoted string (an echoed input value) inside a detail.
pub const MAX_QUOTED_CHARS: usize = 80;

/// Numbers longer than this many characters are written in scientific notation.
const MAX_NUMBER_CHARS: usize = 24;

impl FieldError {
    /// An error at `pointer`; both texts are bounded ([`bounded`]): whatever a
    /// request sends, an error never echoes more than [`MAX_ECHO_CHARS`] of it.
    pub fn new(pointer: impl Into<String>, detail: impl Into<String>) -> Self {
        Self {
            pointer: cut(pointer.into(), MAX_ECHO_CHARS),
            detail: bounded(&detail.into()),
        }
    }
}

/// A detail as an error shows it: every number longer than 24 characters in
/// scientific notation (f64's `Display` writes 1e308 with 309 digits), every quoted
/// string (an echoed input, `"…"` with Rust's escapes) cut after
/// [`MAX_QUOTED_CHARS`] characters, and the whole after [`MAX_ECHO_CHARS`].
pub fn bounded(detail: &str) -> String {
    let chars: Vec<char> = detail.chars().collect();
    let mut out = String::with_capacity(detail.len().min(4 * MAX_ECHO_CHARS));
    let mut i = 0;
    let number_char = |c: char| c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '+' | '-');
    while i < chars.len() {
        let c = chars[i];
        if c == '"' {
            // A quoted string up to its closing quote (a backslash escapes one char).
            let mut j = i + 1;
            while j < chars.len() && chars[j] != '"' {
                j += if chars[j] == '\\' { 2 } else { 1 };
            }
            let closed = j < chars.len();
            let inner = &chars[i + 1..j.min(chars.len())];
            out.push('"');
            if inner.len() > MAX_QUOTED_CHARS {
                out.extend(&inner[..MAX_QUOTED_CHARS]);
                out.push_str(&format!("…\" ({} characters)", inner.len()));
            } else {
                out.extend(inner);
                if closed {
                    out.push('"');
                }
            }
            i = j + 1;
        } else if c.is_ascii_digit() && (i == 0 || !chars[i - 1].is_alphanumeric()) {
            let mut j = i;
            while j < chars.len() && number_char(chars[j]) {
                j += 1;
            }
            let token: String = chars[i..j].iter().collect();
            match token.parse::<f64>() {
                Ok(v) if token.len() > MAX_NUMBER_CHARS => out.push_str(&format!("{v:e}")),
                _ => out.push_str(&token),
            }
            i = j;
        } else {
            out.push(c);
            i += 1;
        }
    }
    cut(out, MAX_ECHO_CHARS)
}

/// `text` cut after `max` characters, saying how many there were.
fn cut(text: String, max: usize) -> String {
    let count = text.chars().count();
    if count <= max {
        return text;
    }
    let mut kept: String = text.chars().take(max).collect();
    kept.push_str(&format!("… (cut: {count} characters)"));
    kept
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression (issue #26): a message printed 1e308 as 309 digits and echoed a
    /// bad string in full.
    #[test]
    fn errors_write_long_numbers_short_and_cap_what_they_echo() {
        let e = FieldError::new("/q_d", format!("must be at most 1e12, got {}", 1e308));
        assert_eq!(e.detail, "must be at most 1e12, got 1e308");
        let e = FieldError::new("/tau", format!("got {}", -1e-300));
        assert_eq!(e.detail, "got -1e-300");
        // Short numbers and names with digits are left as they are.
        let e = FieldError::new("/x", "joint 2 (joint2): 0.5 rad is outside [-0.3, 0.3]");
        assert_eq!(e.detail, "joint 2 (joint2): 0.5 rad is outside [-0.3, 0.3]");
        let long = "x".repeat(10_000);
        let e = FieldError::new("/controller/law", format!("must be \"pid\", got {long:?}"));
        assert!(e.detail.chars().count() < 200, "{}", e.detail);
        assert!(e.detail.contains("(10000 characters)"), "{}", e.detail);
        assert!(e.detail.starts_with("must be \"pid\", got \"xxx"));
        let e = FieldError::new("/".repeat(5000), "y".repeat(5000));
        assert!(e.pointer.chars().count() <= MAX_ECHO_CHARS + 40);
        assert!(e.detail.chars().count() <= MAX_ECHO_CHARS + 40);
        assert!(e.detail.ends_with("(cut: 5000 characters)"));
        // A quote left open is kept as it is.
        assert_eq!(FieldError::new("", "a \"b").detail, "a \"b");
    }
}
