//! The JSON reader of the contract: serde_json's parser with a tree builder that
//! refuses repeated keys, the shape limits ([`MAX_JSON_DEPTH`], [`MAX_JSON_ARRAY`]),
//! and the raw request types read from the tree with the offending pointer named.

use serde::Deserializer;
use serde::de::{self, SeqAccess, Visitor};

use super::RawRequest;
use crate::error::{FieldError, InvalidInput};

/// Deepest JSON nesting accepted (a request needs 4).
pub const MAX_JSON_DEPTH: usize = 16;
/// Longest JSON array accepted (per-joint arrays have at most 64 entries).
pub const MAX_JSON_ARRAY: usize = 1024;

/// Parses JSON text and enforces [`MAX_JSON_DEPTH`] and [`MAX_JSON_ARRAY`], naming the
/// first offending pointer. serde_json's own recursion limit (128) guards the parse.
///
/// A duplicate key in an object is refused (`invalid`, the pointer of the repeated
/// key): serde_json would keep the last one silently, so `{"kp": 1, "kp": 1e6}` would
/// mean something other than what a reader of the first line sees. The parser is
/// serde_json's; only the tree is built by `ValueSeed`, which notices repeats.
pub fn parse_json(text: &str) -> Result<serde_json::Value, InvalidInput> {
    let duplicate = std::cell::RefCell::new(None);
    let seed = ValueSeed {
        parent: None,
        step: Step::Root,
        duplicate: &duplicate,
    };
    let mut de = serde_json::Deserializer::from_str(text);
    let parsed = de::DeserializeSeed::deserialize(seed, &mut de).and_then(|v| de.end().map(|()| v));
    let value = match parsed {
        Ok(v) => v,
        Err(e) => {
            return Err(match duplicate.into_inner() {
                Some(field) => InvalidInput::fields(vec![field]),
                None => InvalidInput::not_json(format!("not valid JSON: {e}")),
            });
        }
    };
    check_shape(&value, &mut Vec::new())?;
    Ok(value)
}

/// RFC 6901 escaping of one pointer segment.
fn escape_pointer_segment(key: &str) -> String {
    key.replace('~', "~0").replace('/', "~1")
}

/// Where a value sits in its parent.
#[derive(Clone, Copy)]
enum Step<'a> {
    Root,
    Key(&'a str),
    Index(usize),
}

/// Builds a [`serde_json::Value`] like serde_json does, but refuses a repeated key
/// in an object: it records the key's pointer in `duplicate` and stops the parse.
/// The chain of `parent`s (borrowed, no allocation) gives the pointer on demand.
struct ValueSeed<'a> {
    parent: Option<&'a ValueSeed<'a>>,
    step: Step<'a>,
    duplicate: &'a std::cell::RefCell<Option<FieldError>>,
}

impl ValueSeed<'_> {
    fn pointer(&self) -> String {
        let mut segments = Vec::new();
        let mut at = Some(self);
        while let Some(s) = at {
            match s.step {
                Step::Root => {}
                Step::Key(k) => segments.push(escape_pointer_segment(k)),
                Step::Index(i) => segments.push(i.to_string()),
            }
            at = s.parent;
        }
        segments.iter().rev().map(|s| format!("/{s}")).collect()
    }
    fn child<'b>(&'b self, step: Step<'b>) -> ValueSeed<'b> {
        ValueSeed {
            parent: Some(self),
            step,
            duplicate: self.duplicate,
        }
    }
}

impl<'de> de::DeserializeSeed<'de> for ValueSeed<'_> {
    type Value = serde_json::Value;
    fn deserialize<D: Deserializer<'de>>(self, deserializer: D) -> Result<Self::Value, D::Error> {
        deserializer.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for ValueSeed<'_> {
    type Value = serde_json::Value;
    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("any JSON value")
    }
    fn visit_bool<E: de::Error>(self, v: bool) -> Result<Self::Value, E> {
        Ok(serde_json::Value::Bool(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Self::Value, E> {
        Ok(serde_json::Value::Number(v.into()))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Self::Value, E> {
        Ok(serde_json::Value::Number(v.into()))
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Self::Value, E> {
        // JSON text has no NaN or ∞ (1e400 is a parse error), as in serde_json.
        Ok(serde_json::Number::from_f64(v)
            .map_or(serde_json::Value::Null, serde_json::Value::Number))
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Self::Value, E> {
        Ok(serde_json::Value::String(v.to_owned()))
    }
    fn visit_string<E: de::Error>(self, v: String) -> Result<Self::Value, E> {
        Ok(serde_json::Value::String(v))
    }
    fn visit_unit<E: de::Error>(self) -> Result<Self::Value, E> {
        Ok(serde_json::Value::Null)
    }
    fn visit_none<E: de::Error>(self) -> Result<Self::Value, E> {
        Ok(serde_json::Value::Null)
    }
    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        de::DeserializeSeed::deserialize(self, d)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut items = Vec::new();
        while let Some(v) = seq.next_element_seed(self.child(Step::Index(items.len())))? {
            items.push(v);
        }
        Ok(serde_json::Value::Array(items))
    }
    fn visit_map<A: de::MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        let mut out = serde_json::Map::new();
        while let Some(key) = map.next_key::<String>()? {
            if out.contains_key(&key) {
                let field = FieldError::new(
                    self.child(Step::Key(&key)).pointer(),
                    format!("duplicate key {key:?} (a JSON object's keys must be unique)"),
                );
                *self.duplicate.borrow_mut() = Some(field);
                return Err(de::Error::custom("duplicate key"));
            }
            let value = map.next_value_seed(self.child(Step::Key(&key)))?;
            out.insert(key, value);
        }
        Ok(serde_json::Value::Object(out))
    }
}

/// Checks the depth and array limits. The path to the value is kept as borrowed
/// segments and rendered as a pointer only for an error: a valid document costs no
/// allocation here.
fn check_shape<'a>(v: &'a serde_json::Value, path: &mut Vec<Step<'a>>) -> Result<(), InvalidInput> {
    let pointer = |path: &[Step]| -> String {
        path.iter()
            .map(|s| match s {
                Step::Root => String::new(),
                Step::Key(k) => format!("/{}", escape_pointer_segment(k)),
                Step::Index(i) => format!("/{i}"),
            })
            .collect()
    };
    if path.len() > MAX_JSON_DEPTH {
        return Err(InvalidInput::field(
            pointer(path),
            format!("nested deeper than {MAX_JSON_DEPTH} levels"),
        ));
    }
    match v {
        serde_json::Value::Array(items) => {
            if items.len() > MAX_JSON_ARRAY {
                return Err(InvalidInput::field(
                    pointer(path),
                    format!(
                        "has {} entries; at most {MAX_JSON_ARRAY} are accepted",
                        items.len()
                    ),
                ));
            }
            for (i, item) in items.iter().enumerate() {
                path.push(Step::Index(i));
                check_shape(item, path)?;
                path.pop();
            }
        }
        serde_json::Value::Object(map) => {
            for (k, item) in map {
                path.push(Step::Key(k));
                check_shape(item, path)?;
                path.pop();
            }
        }
        _ => {}
    }
    Ok(())
}

/// Parses a request document. A body that is not JSON is `not_json`; a structural
/// error (wrong type, unknown field) names its pointer.
pub fn parse_request(text: &str) -> Result<RawRequest, InvalidInput> {
    raw_request_from_value(&parse_json(text)?)
}

/// Deserialises an already-parsed JSON value into a [`RawRequest`].
pub fn raw_request_from_value(value: &serde_json::Value) -> Result<RawRequest, InvalidInput> {
    typed_from_value(value)
}

/// Reads a request object of type `T` from a parsed document: not an object is an
/// error at the root, a structural error names its pointer.
pub(super) fn typed_from_value<T: serde::de::DeserializeOwned>(
    value: &serde_json::Value,
) -> Result<T, InvalidInput> {
    if !value.is_object() {
        return Err(InvalidInput::field(
            "",
            format!(
                "the request must be a JSON object, got {}",
                json_kind(value)
            ),
        ));
    }
    serde_path_to_error::deserialize(value)
        .map_err(|e| InvalidInput::field(path_to_pointer(e.path()), e.inner().to_string()))
}

fn json_kind(value: &serde_json::Value) -> &'static str {
    match value {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "an array",
        serde_json::Value::Object(_) => "an object",
    }
}

fn path_to_pointer(path: &serde_path_to_error::Path) -> String {
    use serde_path_to_error::Segment;
    let mut pointer = String::new();
    for segment in path.iter() {
        match segment {
            Segment::Seq { index } => pointer.push_str(&format!("/{index}")),
            Segment::Map { key } => {
                pointer.push('/');
                pointer.push_str(&key.replace('~', "~0").replace('/', "~1"));
            }
            Segment::Enum { .. } | Segment::Unknown => {}
        }
    }
    pointer
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::parse_bounds_request;
    use crate::error::InvalidKind;

    /// The one error of a document with a repeated key.
    fn duplicate_error(text: &str) -> FieldError {
        let e = parse_json(text).expect_err("a repeated key is refused");
        assert_eq!(e.kind, InvalidKind::Invalid, "{e}");
        assert_eq!(e.errors.len(), 1, "{e}");
        e.errors[0].clone()
    }

    #[test]
    fn a_duplicate_top_level_key_is_refused_naming_its_pointer() {
        let e = duplicate_error(r#"{"tau": 0.01, "q_d": 1, "tau": 0.5}"#);
        assert_eq!(e.pointer, "/tau");
        assert_eq!(
            e.detail,
            r#"duplicate key "tau" (a JSON object's keys must be unique)"#
        );
    }

    #[test]
    fn a_duplicate_nested_key_names_its_full_pointer() {
        let e = duplicate_error(r#"{"controller": {"kp": 500, "kd": 1, "kp": 5e6}}"#);
        assert_eq!(e.pointer, "/controller/kp");
        let e = duplicate_error(r#"{"robot": {"bounds": {"dof": 2, "dof": 3}}}"#);
        assert_eq!(e.pointer, "/robot/bounds/dof");
    }

    #[test]
    fn a_duplicate_key_in_an_object_inside_an_array_names_the_element() {
        let e = duplicate_error(r#"{"list": [{"a": 1}, {"a": 1}, {"b": [0, {"c": 1, "c": 2}]}]}"#);
        assert_eq!(e.pointer, "/list/2/b/1/c");
    }

    #[test]
    fn a_duplicate_key_needing_escapes_is_named_by_rfc_6901() {
        let e = duplicate_error(r#"{"a/b": {"x~y": 1, "x~y": 2}}"#);
        assert_eq!(e.pointer, "/a~1b/x~0y");
        assert!(e.detail.contains(r#""x~y""#), "{}", e.detail);
        // Escapes in the JSON string itself: both spell the same key.
        let e = duplicate_error(r#"{"k\u0070": 1, "kp": 2}"#);
        assert_eq!(e.pointer, "/kp");
    }

    #[test]
    fn equal_keys_in_different_objects_are_not_duplicates() {
        let text = r#"{"a": {"k": 1, "n": {"k": 2}}, "b": {"k": 1}, "k": [{"k": 1}, {"k": 1}]}"#;
        let ours = parse_json(text).expect("valid");
        let theirs: serde_json::Value = serde_json::from_str(text).expect("valid");
        assert_eq!(ours, theirs);
    }

    #[test]
    fn parse_json_builds_the_tree_serde_json_builds() {
        let text = r#"{"n": null, "t": true, "f": false, "i": -3, "u": 18446744073709551615,
            "x": -0.0, "e": 1.5e-300, "s": "é\n\"", "a": [[], {}, [1, [2]]]}"#;
        let ours = parse_json(text).expect("valid");
        let theirs: serde_json::Value = serde_json::from_str(text).expect("valid");
        assert_eq!(ours, theirs);
        assert_eq!(
            ours["x"].as_f64().map(f64::is_sign_negative),
            Some(true),
            "negative zero kept"
        );
    }

    #[test]
    fn text_that_is_not_json_keeps_the_parsers_message_and_position() {
        for (text, expected) in [
            ("{\"a\": }", "expected value at line 1 column 7"),
            ("{} x", "trailing characters at line 1 column 4"),
            ("", "EOF while parsing a value at line 1 column 0"),
            ("[1e400]", "number out of range at line 1 column 6"),
        ] {
            let e = parse_json(text).expect_err("not JSON");
            assert_eq!(e.kind, InvalidKind::NotJson, "{text}: {e}");
            assert_eq!(e.errors[0].pointer, "");
            assert_eq!(
                e.errors[0].detail,
                format!("not valid JSON: {expected}"),
                "{text}"
            );
        }
    }

    #[test]
    fn a_duplicate_key_reaches_the_request_parsers_as_invalid() {
        let e = parse_request(r#"{"robot": {"bounds": {"dof": 2}}, "q_d": 1, "q_d": 2}"#)
            .expect_err("duplicate");
        assert_eq!(e.kind, InvalidKind::Invalid);
        assert_eq!(e.errors[0].pointer, "/q_d");
        let e = parse_bounds_request(r#"{"robot": {"preset": "pelican", "preset": "kasac_2r"}}"#)
            .expect_err("duplicate");
        assert_eq!(e.errors[0].pointer, "/robot/preset");
    }

    #[test]
    fn depth_and_array_limits_still_name_their_pointer() {
        let deep = format!("{}{}", "[".repeat(20), "]".repeat(20));
        let e = parse_json(&deep).expect_err("too deep");
        assert_eq!(e.kind, InvalidKind::Invalid);
        assert!(e.errors[0].detail.contains("nested deeper than 16"), "{e}");
        let long = format!("{{\"a\": [{}0]}}", "0,".repeat(MAX_JSON_ARRAY));
        let e = parse_json(&long).expect_err("too long");
        assert_eq!(e.errors[0].pointer, "/a");
        // serde_json's own recursion limit still guards the parse.
        let very_deep = "[".repeat(100_000);
        let e = parse_json(&very_deep).expect_err("recursion limit");
        assert_eq!(e.kind, InvalidKind::NotJson, "{e}");
    }
}
