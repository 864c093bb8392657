//! HTTP plumbing that the JSON API (`service`) and the web form (`ui`) share, so
//! that neither imports the other for it (issue #29): the body limit, why a body
//! could not be read, the bearer token of an `Authorization` header, and a response
//! that ends its connection. Nothing here holds state or does work.

use std::time::Duration;

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::Response;

/// Room in a body for everything but its URDF, bytes (64 KiB).
pub const BODY_HEADROOM_BYTES: usize = 64 << 10;

/// Largest request body accepted, bytes, on the API and the form (and the most the
/// CLI reads of a file): the largest URDF ([`crate::model::urdf::MAX_URDF_BYTES`])
/// with every byte written as three, which is the most any valid URDF text takes
/// (a JSON encoder that escapes non-ASCII as `\uXXXX`, like Python's default, or a
/// form's percent-encoding), plus [`BODY_HEADROOM_BYTES`] for the rest of the
/// request. One constant, so that the contract's URDF limit and the body limit
/// cannot disagree.
pub const MAX_BODY_BYTES: usize = 3 * crate::model::urdf::MAX_URDF_BYTES + BODY_HEADROOM_BYTES;

/// The token of an `Authorization` header of the bearer scheme, whose name is
/// case-insensitive (RFC 7235: `Bearer`, `bearer`, `BEARER`), separated from the
/// token by one or more spaces.
pub fn bearer_token(value: &HeaderValue) -> Option<&str> {
    let (scheme, token) = value.to_str().ok()?.split_once(' ')?;
    let token = token.trim_start_matches(' ');
    (scheme.eq_ignore_ascii_case("bearer") && !token.is_empty()).then_some(token)
}

/// Why a request body could not be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BodyError {
    /// Longer than [`MAX_BODY_BYTES`] (by its Content-Length, before any byte is
    /// read, or as it arrived).
    TooLarge,
    /// Still arriving after the body timeout.
    Timeout(Duration),
    /// Not UTF-8 text.
    NotUtf8,
    /// The connection failed while it was read (the status and why).
    Unreadable(StatusCode, String),
}

impl BodyError {
    pub fn status(&self) -> StatusCode {
        match self {
            BodyError::TooLarge => StatusCode::PAYLOAD_TOO_LARGE,
            BodyError::Timeout(_) => StatusCode::REQUEST_TIMEOUT,
            BodyError::NotUtf8 => StatusCode::BAD_REQUEST,
            BodyError::Unreadable(status, _) => *status,
        }
    }

    /// What went wrong, as a sentence about "the body".
    pub fn detail(&self) -> String {
        match self {
            BodyError::TooLarge => format!(
                "the body exceeds {MAX_BODY_BYTES} bytes, the server's limit (room for a URDF of {} bytes however it is escaped)",
                crate::model::urdf::MAX_URDF_BYTES
            ),
            BodyError::Timeout(t) => {
                format!("the body did not arrive within {} s", t.as_secs_f64())
            }
            BodyError::NotUtf8 => "the body is not UTF-8 text".to_string(),
            BodyError::Unreadable(_, why) => why.clone(),
        }
    }

    /// The body was not read to its end: the connection cannot carry another request.
    pub fn closes_connection(&self) -> bool {
        matches!(self, BodyError::TooLarge | BodyError::Timeout(_))
    }
}

/// Marks a response as the last on its connection.
pub fn close_connection(mut response: Response) -> Response {
    response
        .headers_mut()
        .insert(header::CONNECTION, HeaderValue::from_static("close"));
    response
}
