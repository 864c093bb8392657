//! The result page's content, read from the response document the API would send
//! (the same JSON: the page shows nothing the API does not), so that the page needs
//! no knowledge of a law's types and stays true to the contract.

use serde_json::Value;

use super::plots::{self, Plot, Series};

/// One joint's gains.
pub struct GainRow {
    pub joint: String,
    pub values: Vec<String>,
}

/// A table of gains by joint name.
pub struct GainTable {
    pub columns: Vec<String>,
    pub rows: Vec<GainRow>,
}

/// One stability condition.
pub struct ConditionRow {
    pub holds: bool,
    pub id: String,
    pub statement: String,
    pub source: String,
    pub lhs: String,
    pub rhs: String,
    pub margin: String,
}

/// One bound used, with how it was found.
pub struct BoundRow {
    pub quantity: String,
    pub value: String,
    pub estimate: String,
    pub gap: String,
    pub status: String,
}

/// An export of the gains, or why there is none.
pub struct ExportView {
    pub id: String,
    pub title: String,
    pub text: Option<String>,
    pub unavailable: Option<String>,
}

/// A plot, drawn.
pub struct PlotView {
    pub id: String,
    pub title: String,
    pub svg: String,
}

pub struct ResultView {
    pub check: bool,
    pub certified: bool,
    pub verdict: String,
    pub reasons: Vec<String>,
    pub notes: Vec<String>,
    pub law: String,
    pub gains_title: String,
    pub gains: Option<GainTable>,
    pub gains_json: String,
    pub exports: Vec<ExportView>,
    pub domain: String,
    pub guarantee: String,
    pub assumptions: Vec<String>,
    pub conditions: Vec<ConditionRow>,
    pub bounds_method: String,
    pub bounds_facts: Vec<(String, String)>,
    pub bounds: Vec<BoundRow>,
    pub verification: Vec<(String, String)>,
    pub verification_missing: Option<String>,
    pub plots: Vec<PlotView>,
    pub nearest: Option<GainTable>,
    pub nearest_facts: Vec<(String, String)>,
    pub input_sha256: String,
    pub version: String,
}

fn num(v: &Value) -> String {
    match v.as_f64() {
        Some(0.0) => "0".into(),
        Some(x) if x.abs() >= 1e4 || x.abs() < 1e-3 => format!("{x:.4e}"),
        Some(x) => format!("{x:.4}"),
        None => match v {
            Value::Null => "–".into(),
            Value::String(s) => s.clone(),
            other => other.to_string(),
        },
    }
}

fn text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Null => String::new(),
        other => other.to_string(),
    }
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array()
        .map(|a| a.iter().map(text).collect())
        .unwrap_or_default()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .map(|a| a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect())
        .unwrap_or_default()
}

/// The joints' names: the verification's, the bounds', or joint1..n.
fn joint_names(doc: &Value, n: usize) -> Vec<String> {
    for names in [
        &doc["verification"]["joints"],
        &doc["bounds"]["detail"]["joints"],
    ] {
        let names = strings(names);
        if names.len() == n {
            return names;
        }
    }
    (1..=n).map(|i| format!("joint {i}")).collect()
}

const GAIN_KEYS: [(&str, &str); 5] = [
    ("kp", "K_P [N m/rad]"),
    ("kp_bar", "K̄_P [N m/rad]"),
    ("kd", "K_D [N m s/rad]"),
    ("ki", "K_I [N m/(rad s)]"),
    ("kv", "K_v"),
];

fn gain_table(gains: &Value, doc: &Value, dof: usize) -> Option<GainTable> {
    // A gain given as one number (the contract's per-joint scalar) is every joint's.
    let present: Vec<(&str, &str)> = GAIN_KEYS
        .iter()
        .copied()
        .filter(|(k, _)| gains[*k].is_array() || gains[*k].is_number())
        .collect();
    let n = present
        .iter()
        .filter_map(|(k, _)| gains[*k].as_array().map(Vec::len))
        .max()
        .unwrap_or(dof);
    if present.is_empty() || n == 0 {
        return None;
    }
    let names = joint_names(doc, n);
    let cell = |k: &str, i: usize| match &gains[k] {
        Value::Array(a) => a.get(i).map_or("–".to_string(), num),
        other => num(other),
    };
    let rows = (0..n)
        .map(|i| GainRow {
            joint: names.get(i).cloned().unwrap_or_default(),
            values: present.iter().map(|(k, _)| cell(k, i)).collect(),
        })
        .collect();
    Some(GainTable {
        columns: present.iter().map(|(_, c)| (*c).to_string()).collect(),
        rows,
    })
}

/// The conditions' statements by id, to explain a reason.
fn statement_of<'a>(conditions: &'a [ConditionRow], id: &str) -> Option<&'a str> {
    conditions
        .iter()
        .find(|c| c.id == id)
        .map(|c| c.statement.as_str())
}

fn conditions(list: &Value) -> Vec<ConditionRow> {
    list.as_array()
        .map(|a| {
            a.iter()
                .map(|c| ConditionRow {
                    holds: c["holds"].as_bool().unwrap_or(false),
                    id: text(&c["id"]),
                    statement: text(&c["statement"]),
                    source: text(&c["source"]),
                    lhs: num(&c["lhs"]),
                    rhs: num(&c["rhs"]),
                    margin: num(&c["margin"]),
                })
                .collect()
        })
        .unwrap_or_default()
}

fn plots_of(doc: &Value, request: &Value, u_max: &[f64]) -> Vec<PlotView> {
    let v = &doc["verification"];
    let traj = &v["trajectory"];
    let t = floats(&traj["t"]);
    let q: Vec<Vec<f64>> = traj["q"]
        .as_array()
        .map(|a| a.iter().map(floats).collect())
        .unwrap_or_default();
    let u: Vec<Vec<f64>> = traj["u"]
        .as_array()
        .map(|a| a.iter().map(floats).collect())
        .unwrap_or_default();
    let n = q.first().map_or(0, Vec::len);
    let names = joint_names(doc, n);
    let q_d = match &request["q_d"] {
        Value::Number(x) => vec![x.as_f64().unwrap_or(f64::NAN); n],
        other => floats(other),
    };
    let t_end = t.last().copied().unwrap_or(0.0);
    let mut out = Vec::new();
    let mut push = |id: &str, plot: Plot| {
        if let Some(svg) = plots::svg(&plot) {
            out.push(PlotView {
                id: id.into(),
                title: plot.title,
                svg,
            });
        }
    };
    if n > 0 {
        let mut series = Vec::new();
        for (j, name) in names.iter().enumerate() {
            series.push(Series {
                label: format!("{name} q"),
                points: t.iter().zip(&q).map(|(t, q)| (*t, q[j])).collect(),
                dashed: false,
                colour: j,
            });
            if let Some(target) = q_d.get(j) {
                series.push(Series {
                    label: format!("{name} q_d"),
                    points: vec![(0.0, *target), (t_end, *target)],
                    dashed: true,
                    colour: j,
                });
            }
        }
        push(
            "plot-q",
            Plot {
                title: "Joint angles q(t) against the target q_d".into(),
                x_label: "t [s]".into(),
                y_label: "q [rad]".into(),
                series,
                markers: false,
            },
        );
        let mut series = Vec::new();
        for (j, name) in names.iter().enumerate() {
            series.push(Series {
                label: format!("{name} u"),
                points: t.iter().zip(&u).map(|(t, u)| (*t, u[j])).collect(),
                dashed: false,
                colour: j,
            });
            if let Some(limit) = u_max.get(j) {
                for (sign, label) in [(1.0, format!("{name} ±u_max")), (-1.0, String::new())] {
                    series.push(Series {
                        label,
                        points: vec![(0.0, sign * limit), (t_end, sign * limit)],
                        dashed: true,
                        colour: j,
                    });
                }
            }
        }
        push(
            "plot-u",
            Plot {
                title: "Torques u(t) against the limits ±u_max".into(),
                x_label: "t [s]".into(),
                y_label: "u [N m]".into(),
                series,
                markers: false,
            },
        );
    }
    let lyap = &v["lyapunov"];
    let (lt, lv) = (floats(&lyap["t"]), floats(&lyap["values"]));
    if !lt.is_empty() && lt.len() == lv.len() {
        push(
            "plot-v",
            Plot {
                title: format!("Lyapunov function V(t): {}", text(&lyap["function"])),
                x_label: "t [s]".into(),
                y_label: "V [J]".into(),
                series: vec![Series {
                    label: "V".into(),
                    points: lt.into_iter().zip(lv).collect(),
                    dashed: false,
                    colour: 0,
                }],
                markers: false,
            },
        );
    }
    let mut front: Vec<(f64, f64)> = doc["tuning"]["candidates"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter(|c| c["pareto"].as_bool() == Some(true))
                .filter_map(|c| Some((c["margin"].as_f64()?, c["index"].as_f64()?)))
                .collect()
        })
        .unwrap_or_default();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    if !front.is_empty() {
        push(
            "plot-front",
            Plot {
                title: "Margin against performance: the certified candidates' front".into(),
                x_label: "relative stability margin".into(),
                y_label: "simulated index I₁ + τ²I₂".into(),
                series: vec![Series {
                    label: "Pareto front".into(),
                    points: front,
                    dashed: false,
                    colour: 2,
                }],
                markers: true,
            },
        );
    }
    out
}

/// The result view of a response document (`to_json` of an outcome, provenance
/// included) for the request the form sent.
pub fn result(doc: &Value, request: &Value, check: bool) -> ResultView {
    let stability = if check { doc } else { &doc["stability"] };
    let conds = conditions(&stability["conditions"]);
    let certified = doc["certified"].as_bool().unwrap_or(false);
    let reasons: Vec<String> = strings(&doc["reasons"])
        .into_iter()
        .map(|id| match statement_of(&conds, &id) {
            Some(s) => format!("{id}: {s} does not hold"),
            None => id,
        })
        .collect();
    let mut notes = strings(&doc["notes"]);
    notes.extend(strings(&stability["notes"]));
    // Chosen gains, else the tuner's uncertified proposal.
    let proposed = doc["tuning"]["proposed"]
        .as_u64()
        .and_then(|i| doc["tuning"]["candidates"].get(usize::try_from(i).ok()?));
    let checked = {
        let mut c = request["controller"].clone();
        if let Some(o) = c.as_object_mut() {
            o.remove("law");
        }
        c
    };
    let (gains_value, gains_title) = match (&doc["gains"], proposed, check) {
        (_, _, true) => (&checked, "Gains checked".to_string()),
        (g, _, false) if g.is_object() => (
            g,
            if certified {
                "Certified gains".to_string()
            } else {
                "Gains (not certified)".to_string()
            },
        ),
        (_, Some(p), false) => (
            &p["gains"],
            "Proposed gains (meet the simulated aims, not certified)".to_string(),
        ),
        _ => (&Value::Null, "No gains".to_string()),
    };
    let dof = match &request["q_d"] {
        Value::Array(a) => a.len(),
        _ => doc["bounds"]["dof"].as_u64().map_or(1, |d| d as usize),
    };
    let gains = gain_table(gains_value, doc, dof);
    let gains_json = serde_json::to_string_pretty(gains_value).unwrap_or_default();
    let mut exports = Vec::new();
    if !check {
        for (id, title, format) in [
            (
                "ros2",
                "ros2_control YAML",
                crate::export::Format::Ros2Control,
            ),
            ("mujoco", "MuJoCo XML", crate::export::Format::Mujoco),
        ] {
            let (text, unavailable) = match crate::export::export(doc, format) {
                Ok(t) => (Some(t), None),
                Err(e) => (
                    None,
                    Some(
                        e.errors
                            .iter()
                            .map(|f| f.detail.clone())
                            .collect::<Vec<_>>()
                            .join("; "),
                    ),
                ),
            };
            exports.push(ExportView {
                id: id.into(),
                title: title.into(),
                text,
                unavailable,
            });
        }
    }
    let b = &doc["bounds"];
    let mut bounds_facts = Vec::new();
    let detail = &b["detail"];
    for (label, v) in [
        ("source", &detail["source"]),
        ("domain", &detail["domain_kind"]),
        ("tip", &detail["tip"]),
        ("payload mass [kg]", &detail["payload_mass"]),
        ("tolerance", &detail["tolerance"]),
        ("guarantee", &detail["guarantee"]),
        ("from cache", &detail["from_cache"]),
    ] {
        if !v.is_null() {
            bounds_facts.push((label.to_string(), text(v)));
        }
    }
    let mut bounds = Vec::new();
    for (q, unit) in [
        ("lambda_max", "λ_max{M} [kg m²]"),
        ("lambda_min", "λ_min{M} [kg m²]"),
        ("k_c", "k_c [kg m²]"),
        ("k_g", "k_g [N m/rad]"),
        ("k_m", "k_m [kg m²/rad]"),
    ] {
        if b[q].is_null() {
            continue;
        }
        let d = &detail[q];
        bounds.push(BoundRow {
            quantity: unit.into(),
            value: num(&b[q]),
            estimate: num(&d["estimate"]),
            gap: num(&d["relative_gap"]),
            status: text(&d["status"]),
        });
    }
    let v = &doc["verification"];
    let mut verification = Vec::new();
    let verification_missing = if v.is_object() {
        let m = &v["metrics"];
        let list = |x: &Value| {
            x.as_array()
                .map(|a| a.iter().map(num).collect::<Vec<_>>().join(", "))
                .unwrap_or_else(|| num(x))
        };
        for (label, value) in [
            ("status", text(&v["status"])),
            ("passed", text(&v["passed"])),
            ("settling time [s]", list(&m["settling_time"])),
            ("overshoot (fraction of the step)", list(&m["overshoot"])),
            ("peak torque [N m]", list(&m["peak_torque"])),
            ("final error [rad]", list(&m["final_error"])),
            ("V nonincreasing", text(&v["lyapunov_nonincreasing"])),
            ("simulated [s]", num(&v["t_final"])),
            ("integrator", text(&v["integrator"]["method"])),
        ] {
            verification.push((label.to_string(), value));
        }
        None
    } else if check {
        Some(
            "check evaluates the conditions only; simulate the gains with the API's /v1/simulate"
                .into(),
        )
    } else {
        Some("no model (typed bounds): nothing to simulate. Choose a preset or a URDF to verify the gains".into())
    };
    let u_max = match floats(&doc["tuning"]["u_max"]) {
        u if !u.is_empty() => u,
        _ => match &request["u_max"] {
            Value::Number(x) => vec![x.as_f64().unwrap_or(f64::NAN); 64],
            other => floats(other),
        },
    };
    let plots = plots_of(doc, request, &u_max);
    let nearest_value = &stability["nearest_certified"];
    let nearest = nearest_value
        .is_object()
        .then(|| gain_table(nearest_value, doc, dof))
        .flatten();
    let mut nearest_facts = Vec::new();
    if check && !certified && !nearest_value.is_object() {
        notes.push("nearest certified gains are computed for the saturated PID (Kasac's (34) as a QP); for the gravity-compensated laws, tune instead".into());
    }
    for (label, key) in [
        ("achieved margin", "achieved_margin"),
        ("relative distance", "relative_distance"),
        ("solver", "solver"),
        ("solver status", "solver_status"),
    ] {
        if !nearest_value[key].is_null() {
            nearest_facts.push((label.to_string(), num(&nearest_value[key])));
        }
    }
    ResultView {
        check,
        certified,
        verdict: if certified {
            "Certified".into()
        } else {
            "Not certified".into()
        },
        reasons,
        notes,
        law: text(&stability["law"]),
        gains_title,
        gains,
        gains_json,
        exports,
        domain: text(&stability["domain"]),
        guarantee: text(&stability["guarantee"]),
        assumptions: strings(&stability["assumptions"]),
        conditions: conds,
        bounds_method: text(&b["method"]),
        bounds_facts,
        bounds,
        verification,
        verification_missing,
        plots,
        nearest,
        nearest_facts,
        input_sha256: text(&doc["input_sha256"]),
        version: text(&doc["gaintune_version"]),
    }
}
