//! gaintune: PID gains for robot manipulators, with a stability certificate.
//!
//! From a robot's dynamic bounds (λ_max{M}, k_c, k_g, optionally k_m) and the
//! controller's constraints, gaintune
//! - evaluates the Lyapunov stability conditions of Kasac et al. (saturated PID,
//!   [`laws::kasac`]) and Arimoto–Miyazaki (PID/PD with gravity compensation, [`laws::arimoto`]),
//!   condition by condition, with margins ([`report`]);
//! - minimises Kasac's performance-index bound Î (49) over K_D, K_I
//!   ([`laws::kasac::PerformanceBound::minimise`], cross-checked through [`optim`]);
//! - finds the nearest certified gains for a failing gain set ([`nearest`]).
//!
//! Each law lives in its folder under [`laws`], reached through one registry.
//! Requests and responses follow the JSON contract ([`contract`]); [`commands`] runs
//! them. The library does no I/O.
//!
//! ```
//! // Kasac Sec. 5, with the paper's printed constants to reproduce its table.
//! let request = r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}},
//!                   "controller": {"kp": 500}, "q_d": [0.7853981633974483, 1.0471975511965976],
//!                   "optimizer": {"formulas": "as_printed"}}"#;
//! let raw = gaintune::contract::parse_request(request).unwrap();
//! let problem = gaintune::contract::tune_problem(&raw).unwrap();
//! let response = gaintune::commands::tune(&problem);
//! // Certified with the sufficient forms, which gaintune always checks.
//! assert!(response.certified, "{:?}", response.reasons);
//! let kd = response.gains.kd.unwrap()[0];
//! assert!((kd - 37.4).abs() / 37.4 < 0.015); // Kasac Sec. 5: K_D = 37.4
//! ```

pub mod batch;
pub mod bounds;
pub mod commands;
pub mod contract;
pub mod error;
pub mod execute;
pub mod export;
pub mod format;
pub mod gains;
pub mod http;
pub mod laws;
pub mod model;
pub mod nearest;
pub mod optim;
pub mod outcome;
pub mod problem;
/// The certificate's report ([`laws::report`]), at the path users know.
pub use laws::report;
pub mod robot;
pub mod service;
pub mod sim;
pub mod text;
pub mod ui;
pub mod validate;
pub mod work;

pub use error::{FieldError, InvalidInput};
