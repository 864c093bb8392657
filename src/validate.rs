//! The field checker every validator uses: it collects one error per offending field
//! (a JSON pointer and the reason), so that a request with several mistakes is
//! answered with all of them, and it never stops at the first.

use serde::Deserialize;
use serde::de::{self, Deserializer, SeqAccess, Visitor};

use crate::bounds::{MAX_DOF, Sign, check_number};
use crate::error::{FieldError, InvalidInput};

/// A per-joint value: one number for every joint, or an array of length `dof`.
#[derive(Debug, Clone, PartialEq)]
pub enum PerJoint {
    Scalar(f64),
    Array(Vec<f64>),
}

impl utoipa::PartialSchema for PerJoint {
    fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
        use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, OneOfBuilder, Type};
        OneOfBuilder::new()
            .item(ObjectBuilder::new().schema_type(Type::Number))
            .item(
                ArrayBuilder::new()
                    .items(ObjectBuilder::new().schema_type(Type::Number))
                    .max_items(Some(MAX_DOF)),
            )
            .description(Some(
                "per joint: one number for every joint, or an array of length dof",
            ))
            .into()
    }
}

impl utoipa::ToSchema for PerJoint {}

impl<'de> Deserialize<'de> for PerJoint {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct PerJointVisitor;
        impl<'de> Visitor<'de> for PerJointVisitor {
            type Value = PerJoint;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or an array of numbers (one per joint)")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<PerJoint, E> {
                Ok(PerJoint::Scalar(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<PerJoint, E> {
                Ok(PerJoint::Scalar(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<PerJoint, E> {
                Ok(PerJoint::Scalar(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<PerJoint, A::Error> {
                let mut values = Vec::new();
                while let Some(v) = seq.next_element::<f64>()? {
                    if values.len() >= MAX_DOF {
                        return Err(de::Error::custom(format!(
                            "more than {MAX_DOF} entries (gaintune's joint limit)"
                        )));
                    }
                    values.push(v);
                }
                Ok(PerJoint::Array(values))
            }
        }
        deserializer.deserialize_any(PerJointVisitor)
    }
}

/// Collects field errors while validating.
#[derive(Debug, Default)]
pub struct Checker {
    errors: Vec<FieldError>,
}

impl Checker {
    pub fn new() -> Self {
        Self { errors: Vec::new() }
    }

    pub fn push(&mut self, pointer: impl Into<String>, detail: impl Into<String>) {
        self.errors.push(FieldError::new(pointer, detail));
    }

    pub fn value(&mut self, pointer: &str, v: f64, sign: Sign) -> Option<f64> {
        match check_number("", v, sign) {
            Ok(()) => Some(v),
            Err(e) => {
                self.push(pointer, e.detail());
                None
            }
        }
    }

    pub fn optional(
        &mut self,
        pointer: &str,
        v: Option<f64>,
        sign: Sign,
        default: f64,
    ) -> Option<f64> {
        match v {
            None => Some(default),
            Some(v) => self.value(pointer, v, sign),
        }
    }

    pub fn per_joint(
        &mut self,
        pointer: &str,
        v: &PerJoint,
        dof: Option<usize>,
        sign: Sign,
    ) -> Option<Vec<f64>> {
        match v {
            PerJoint::Scalar(x) => {
                let x = self.value(pointer, *x, sign)?;
                dof.map(|n| vec![x; n])
            }
            PerJoint::Array(xs) => {
                let mut ok = true;
                for (i, x) in xs.iter().enumerate() {
                    ok &= self.value(&format!("{pointer}/{i}"), *x, sign).is_some();
                }
                let n = dof?;
                if xs.len() != n {
                    self.push(
                        pointer,
                        format!(
                            "has {} entries; the robot has dof {n} (give one number or {n})",
                            xs.len()
                        ),
                    );
                    return None;
                }
                ok.then(|| xs.clone())
            }
        }
    }

    pub fn per_joint_or(
        &mut self,
        pointer: &str,
        v: Option<&PerJoint>,
        dof: Option<usize>,
        sign: Sign,
        default: f64,
    ) -> Option<Vec<f64>> {
        match v {
            None => dof.map(|n| vec![default; n]),
            Some(v) => self.per_joint(pointer, v, dof, sign),
        }
    }

    /// `v` (already checked) within [lo, hi], in `unit`.
    pub fn within(
        &mut self,
        pointer: &str,
        v: Option<f64>,
        lo: f64,
        hi: f64,
        unit: &str,
    ) -> Option<f64> {
        let v = v?;
        if (lo..=hi).contains(&v) {
            Some(v)
        } else {
            self.push(
                pointer,
                format!("must be from {lo:e} to {hi:e} {unit}, got {v}"),
            );
            None
        }
    }

    pub fn forbid<T>(&mut self, pointer: &str, v: &Option<T>, why: &str) {
        if v.is_some() {
            self.push(pointer, why);
        }
    }

    /// Appends `extra` to every error whose detail contains `marker` (e.g. the
    /// chain a URDF robot took, to an error about the number of entries).
    pub fn annotate(&mut self, marker: &str, extra: &str) {
        for e in &mut self.errors {
            if e.detail.contains(marker) {
                *e = FieldError::new(e.pointer.clone(), format!("{}; {extra}", e.detail));
            }
        }
    }

    /// No error so far.
    pub fn is_clean(&self) -> bool {
        self.errors.is_empty()
    }

    /// Adds the errors of a nested validation.
    pub fn absorb(&mut self, errors: impl IntoIterator<Item = FieldError>) {
        self.errors.extend(errors);
    }

    pub fn finish<T>(self, value: Option<T>) -> Result<T, InvalidInput> {
        match value {
            Some(v) if self.errors.is_empty() => Ok(v),
            _ if self.errors.is_empty() => Err(InvalidInput::field("", "invalid request")),
            _ => Err(InvalidInput::fields(self.errors)),
        }
    }
}
