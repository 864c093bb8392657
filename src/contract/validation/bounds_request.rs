//! `bounds` requests: `{"robot": <a preset or URDF model>}`.

#[allow(unused_imports)]
use super::*;

/// A `bounds` request: `{"robot": <a preset or URDF model>}`.
#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawBoundsRequest {
    pub robot: Option<RawRobot>,
}

/// Parses a `bounds` request document (shape limits and unknown fields checked).
pub fn parse_bounds_request(text: &str) -> Result<RawBoundsRequest, InvalidInput> {
    bounds_request_from_value(&parse_json(text)?)
}

/// Deserialises an already-parsed JSON value into a [`RawBoundsRequest`].
pub fn bounds_request_from_value(
    value: &serde_json::Value,
) -> Result<RawBoundsRequest, InvalidInput> {
    super::json::typed_from_value(value)
}

/// Validates a `bounds` request document into the model robot to bound.
pub fn bounds_request(text: &str) -> Result<crate::robot::ModelRobot, InvalidInput> {
    bounds_request_from_raw(&parse_bounds_request(text)?)
}

/// Validates a parsed `bounds` request.
pub fn bounds_request_from_raw(
    raw: &RawBoundsRequest,
) -> Result<crate::robot::ModelRobot, InvalidInput> {
    let Some(robot) = &raw.robot else {
        return Err(InvalidInput::field(
            "/robot",
            "required: {\"preset\": ..} or {\"urdf\": ..}",
        ));
    };
    if robot.bounds.is_some() {
        return Err(InvalidInput::field(
            "/robot/bounds",
            "bounds computes bounds from a model: give \"preset\" or \"urdf\"",
        ));
    }
    let model = crate::robot::model_robot(&robot.model_fields()).map_err(InvalidInput::fields)?;
    if model.settings.domain == crate::model::bounds::BoundsDomain::Motion {
        return Err(InvalidInput::field(
            "/robot/bounds_options/domain",
            "\"motion\" is chosen from a check's gains (the box its sublevel set needs); bounds takes \"full_turn\" or \"joint_limits\"",
        ));
    }
    Ok(model)
}

/// [`bounds_request_from_raw`] as the problem that answers it.
pub fn bounds_problem(
    raw: &RawBoundsRequest,
) -> Result<Box<dyn crate::laws::answer::Solve>, InvalidInput> {
    let robot = bounds_request_from_raw(raw)?;
    Ok(Box::new(crate::problem::BoundsProblem { robot }))
}
