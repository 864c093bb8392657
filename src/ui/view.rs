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

/// A titled table of facts.
pub struct FactSection {
    pub title: String,
    pub rows: Vec<(String, String)>,
}

pub struct ResultView {
    pub check: bool,
    /// Further sections (the decentralised laws' stability quantities).
    pub sections: Vec<FactSection>,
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

/// A per-joint array as "a, b, c" (a single value as itself).
fn list(x: &Value) -> String {
    x.as_array()
        .map(|a| a.iter().map(num).collect::<Vec<_>>().join(", "))
        .unwrap_or_else(|| num(x))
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
            let points = t.iter().zip(&u).map(|(t, u)| (*t, u[j])).collect();
            series.extend(torque_series(name, j, points, u_max.get(j).copied(), t_end));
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

/// Renders `plot` into `plots` as figure `id` (left out when it has nothing to draw).
fn push_plot(plots: &mut Vec<PlotView>, id: &str, plot: Plot) {
    if let Some(svg) = plots::svg(&plot) {
        plots.push(PlotView {
            id: id.into(),
            title: plot.title,
            svg,
        });
    }
}

/// Joint `j`'s torque u(t) (`points`) and, when known, its limits ±u_max as dashed
/// lines over [0, t_end], in the joint's colour.
fn torque_series(
    name: &str,
    j: usize,
    points: Vec<(f64, f64)>,
    limit: Option<f64>,
    t_end: f64,
) -> Vec<Series> {
    let mut out = vec![Series {
        label: format!("{name} u"),
        points,
        dashed: false,
        colour: j,
    }];
    if let Some(l) = limit {
        for (sign, label) in [(1.0, format!("{name} ±u_max")), (-1.0, String::new())] {
            out.push(Series {
                label,
                points: vec![(0.0, sign * l), (t_end, sign * l)],
                dashed: true,
                colour: j,
            });
        }
    }
    out
}

/// The result view of a decentralised law's response.
fn decentralised(doc: &Value, request: &Value, check: bool) -> ResultView {
    let g = &doc["gains"];
    let names = strings(&doc["joints"]);
    let n = names.len();
    let mut columns = Vec::new();
    let mut cols: Vec<(&str, usize)> = Vec::new();
    for (key, label) in [("kp", "K_p"), ("kv", "K_v"), ("ki", "K_I")] {
        for (k, at) in [(0usize, "τ = 0"), (2, "τ = 1")] {
            columns.push(format!("{label} ({at})"));
            cols.push((key, k));
        }
    }
    let rows = (0..n)
        .map(|i| GainRow {
            joint: names[i].clone(),
            values: cols.iter().map(|(key, k)| num(&g[*key][*k][i])).collect(),
        })
        .collect();
    let st = &doc["stability"];
    let conditions = vec![ConditionRow {
        holds: st["schedule_positive"].as_bool().unwrap_or(false),
        id: "bestaoui.schedule_positive".into(),
        statement: "αᵢτ + βᵢ > 0 on [0, t_f] (M ≻ 0)".into(),
        source: "Bestaoui, Sec. 5 and (17)–(19)".into(),
        lhs: num(&st["sigma_min"]),
        rhs: "0".into(),
        margin: num(&st["sigma_min"]),
    }];
    let mut stability_rows = vec![
        (
            "σᵐ (least entry of M) [kg m²]".to_string(),
            num(&st["sigma_min"]),
        ),
        (
            "σᴹ (greatest entry of M) [kg m²]".into(),
            num(&st["sigma_max"]),
        ),
        ("μ [1/s]".into(), num(&st["mu"])),
        (
            "k of (56), sampled: an estimate [kg m²/s]".into(),
            num(&st["inertia_rate"]),
        ),
        ("kΔ of (55) [kg m²]".into(), num(&st["hold_bound"])),
        (
            "largest change of Â within a hold [kg m²]".into(),
            num(&st["hold_change"]),
        ),
    ];
    for item in strings(&st["not_checked"]) {
        stability_rows.push(("not checked".into(), item));
    }
    let mut sections = vec![FactSection {
        title: "What Bestaoui's Sec. 5 lets us compute".into(),
        rows: stability_rows,
    }];
    if let Some(costs) = doc["delta_search"]["costs"].as_array() {
        let chosen = doc["delta_search"]["chosen"].as_f64();
        sections.push(FactSection {
            title: format!(
                "Δ search: the largest hold within {} of the shortest's cost",
                num(&doc["delta_search"]["tolerance"])
            ),
            rows: costs
                .iter()
                .map(|c| {
                    let d = c[0].as_f64();
                    let mark = if d.is_some() && d == chosen {
                        " (chosen)"
                    } else {
                        ""
                    };
                    (format!("Δ = {} s{mark}", num(&c[0])), num(&c[1]))
                })
                .collect(),
        });
    }
    let m = &doc["motion"];
    sections.push(FactSection {
        title: "Motion".into(),
        rows: vec![
            ("arrival t_f [s]".into(), num(&m["arrival"])),
            (
                "q̇_max".into(),
                floats(&m["v_max"])
                    .iter()
                    .map(|v| format!("{v}"))
                    .collect::<Vec<_>>()
                    .join(", "),
            ),
            (
                "q̈_max".into(),
                floats(&m["a_max"])
                    .iter()
                    .map(|v| format!("{v}"))
                    .collect::<Vec<_>>()
                    .join(", "),
            ),
        ],
    });
    let v = &doc["verification"];
    let mut verification = Vec::new();
    let mut plots = Vec::new();
    if v.is_object() {
        for (label, value) in [
            ("status", text(&v["status"])),
            ("passed", text(&v["passed"])),
            ("max joint error ‖q − q_d‖", num(&v["max_joint_error"])),
            ("max tip error [m]", num(&v["max_cartesian_error"])),
            ("final joint error", num(&v["final_joint_error"])),
            ("overshoot after t_f", list(&v["overshoot"])),
            ("peak torque [N m]", list(&v["peak_torque"])),
            ("simulated [s]", num(&v["t_final"])),
            ("RK4 step [s]", num(&v["dt"])),
        ] {
            verification.push((label.to_string(), value));
        }
        let tr = &v["trajectory"];
        let t = floats(&tr["t"]);
        let rows = |key: &str| -> Vec<Vec<f64>> {
            tr[key]
                .as_array()
                .map(|a| a.iter().map(floats).collect())
                .unwrap_or_default()
        };
        let (q, qd, u) = (rows("q"), rows("q_d"), rows("u"));
        let series = |data: &[Vec<f64>], j: usize| -> Vec<(f64, f64)> {
            t.iter()
                .zip(data)
                .filter_map(|(t, row)| row.get(j).map(|x| (*t, *x)))
                .collect()
        };
        let mut s_q = Vec::new();
        let mut s_u = Vec::new();
        let u_max = floats(&request["u_max"]);
        let t_end = t.last().copied().unwrap_or(0.0);
        for (j, name) in names.iter().enumerate() {
            s_q.push(Series {
                label: format!("{name} q"),
                points: series(&q, j),
                dashed: false,
                colour: j,
            });
            s_q.push(Series {
                label: format!("{name} q_d(t)"),
                points: series(&qd, j),
                dashed: true,
                colour: j,
            });
            s_u.extend(torque_series(
                name,
                j,
                series(&u, j),
                u_max.get(j).copied(),
                t_end,
            ));
        }
        let err: Vec<(f64, f64)> = t
            .iter()
            .zip(q.iter().zip(&qd))
            .map(|(t, (a, b))| {
                (
                    *t,
                    a.iter()
                        .zip(b)
                        .map(|(x, y)| (x - y) * (x - y))
                        .sum::<f64>()
                        .sqrt(),
                )
            })
            .collect();
        push_plot(
            &mut plots,
            "plot-q",
            Plot {
                title: "Joint positions q(t) against the moving target q_d(t)".into(),
                x_label: "t [s]".into(),
                y_label: "q [rad or m]".into(),
                series: s_q,
                markers: false,
            },
        );
        push_plot(
            &mut plots,
            "plot-u",
            Plot {
                title: "Torques u(t)".into(),
                x_label: "t [s]".into(),
                y_label: "u [N m or N]".into(),
                series: s_u,
                markers: false,
            },
        );
        push_plot(
            &mut plots,
            "plot-e",
            Plot {
                title: "Tracking error ‖q − q_d‖(t)".into(),
                x_label: "t [s]".into(),
                y_label: "‖e‖".into(),
                series: vec![Series {
                    label: "‖e‖".into(),
                    points: err,
                    dashed: false,
                    colour: 1,
                }],
                markers: false,
            },
        );
    }
    let curve: Vec<(f64, f64)> = doc["pole_tuning"]["curve"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|p| Some((p["pole"].as_f64()?, p["cost"].as_f64()?)))
                .filter(|(_, c)| c.is_finite())
                .collect()
        })
        .unwrap_or_default();
    if !curve.is_empty() {
        push_plot(
            &mut plots,
            "plot-front",
            Plot {
                title: "The pole's cost: RMS‖e‖ + w·oscillation".into(),
                x_label: "pole p [1/s]".into(),
                y_label: "cost".into(),
                series: vec![Series {
                    label: "J(p)".into(),
                    points: curve,
                    dashed: false,
                    colour: 2,
                }],
                markers: true,
            },
        );
    }
    let exports = if check {
        Vec::new()
    } else {
        let why = crate::export::export_response(doc, crate::export::Format::Ros2Control)
            .err()
            .map(|e| {
                e.errors
                    .iter()
                    .map(|f| f.detail.clone())
                    .collect::<Vec<_>>()
                    .join("; ")
            });
        vec![ExportView {
            id: "ros2".into(),
            title: "ros2_control YAML and MuJoCo XML".into(),
            text: None,
            unavailable: why,
        }]
    };
    ResultView {
        check,
        sections,
        certified: false,
        verdict: "Not certified".into(),
        reasons: strings(&doc["reasons"]),
        notes: strings(&doc["notes"]),
        law: text(&doc["law"]),
        gains_title: format!("Gain schedules (p = {}, Δ = {} s)", num(&g["pole"]), num(&g["delta"])),
        gains: Some(GainTable { columns, rows }),
        gains_json: serde_json::to_string_pretty(g).unwrap_or_default(),
        exports,
        domain: String::new(),
        guarantee: String::new(),
        assumptions: Vec::new(),
        conditions,
        bounds_method: String::new(),
        bounds_facts: Vec::new(),
        bounds: Vec::new(),
        verification_missing: (!v.is_object()).then(|| "check computes the schedule and Sec. 5's quantities; tune or simulate to see the tracking run".to_string()),
        verification,
        plots,
        nearest: None,
        nearest_facts: Vec::new(),
        input_sha256: text(&doc["input_sha256"]),
        version: text(&doc["gaintune_version"]),
    }
}

/// The result view of the task-space PID's response (Arimoto–Miyazaki Sec. 4).
fn task_space(doc: &Value, request: &Value, check: bool) -> ResultView {
    let g = &doc["gains"];
    let names = strings(&doc["joints"]);
    let axes = strings(&doc["axes"]);
    let mut rows: Vec<GainRow> = names
        .iter()
        .enumerate()
        .map(|(i, name)| GainRow {
            joint: name.clone(),
            values: vec![num(&g["kd"][i]), "–".into(), "–".into()],
        })
        .collect();
    rows.extend(axes.iter().enumerate().map(|(i, a)| GainRow {
        joint: format!("task axis {a}"),
        values: vec!["–".into(), num(&g["kp"][i]), num(&g["ki"][i])],
    }));
    let columns = vec![
        "A (kd) [N m s/rad]".to_string(),
        "B (kp) [N/m]".into(),
        "C (ki) [N/(m s)]".into(),
    ];
    let conds = conditions(&doc["conditions"]);
    let mut facts = vec![
        ("task axes".to_string(), axes.join(", ")),
        ("target y₀ [m]".into(), list(&doc["y_d"])),
        ("tip at q0 [m]".into(), list(&doc["y0"])),
        (
            "α interval (α_lo, α_hi)".into(),
            list(&doc["alpha_interval"]),
        ),
    ];
    for item in strings(&doc["not_checked"]) {
        facts.push(("not checked".into(), item));
    }
    let mut sections = vec![FactSection {
        title: "What Arimoto–Miyazaki's Sec. 4 lets us compute".into(),
        rows: facts,
    }];
    if let Some(c) = doc["tuning"]["candidates"].as_array() {
        sections.push(FactSection {
            title: format!(
                "Bandwidths tried (chosen ω = {} rad/s, admissible: {})",
                num(&doc["tuning"]["omega"]),
                text(&doc["tuning"]["admissible"])
            ),
            rows: c
                .iter()
                .map(|c| {
                    (
                        format!("ω = {} rad/s", num(&c["omega"])),
                        format!(
                            "{}, settled at {} s, peak |u|/u_max {}, admissible {}",
                            text(&c["status"]),
                            num(&c["settling_time"]),
                            num(&c["peak_torque_fraction"]),
                            text(&c["admissible"])
                        ),
                    )
                })
                .collect(),
        });
    }
    let v = &doc["verification"];
    let mut verification = Vec::new();
    let mut plots = Vec::new();
    if v.is_object() {
        let sing = &v["singularity"];
        let lyap = &v["lyapunov"];
        for (label, value) in [
            ("status", text(&v["status"])),
            ("passed", text(&v["passed"])),
            (
                "settling time (‖e‖ in its band) [s]",
                num(&v["settling_time"]),
            ),
            (
                "‖y − y₀‖ at start, max, end [m]",
                format!(
                    "{}, {}, {}",
                    num(&v["initial_error"]),
                    num(&v["max_error"]),
                    num(&v["final_error"])
                ),
            ),
            (
                "σ_min(J) at start, least (observed), end [m]",
                format!(
                    "{}, {}, {}",
                    num(&sing["at_start"]),
                    num(&sing["least"]),
                    num(&sing["at_end"])
                ),
            ),
            (
                "JJᵀ nonsingular along the run (observed)",
                text(&sing["nonsingular"]),
            ),
            (
                "W (56) nonincreasing, at α",
                format!(
                    "{} at α = {}",
                    text(&lyap["nonincreasing"]),
                    num(&lyap["alpha"])
                ),
            ),
            ("end posture q [rad]", list(&v["final_q"])),
            ("peak torque [N m]", list(&v["peak_torque"])),
            ("simulated [s]", num(&v["t_final"])),
        ] {
            verification.push((label.to_string(), value));
        }
        for n in strings(&v["notes"]) {
            verification.push(("note".into(), n));
        }
        let tr = &v["trajectory"];
        let t = floats(&tr["t"]);
        let rows = |key: &str| -> Vec<Vec<f64>> {
            tr[key]
                .as_array()
                .map(|a| a.iter().map(floats).collect())
                .unwrap_or_default()
        };
        let (y, u) = (rows("y"), rows("u"));
        let y_d = floats(&doc["y_d"]);
        let t_end = t.last().copied().unwrap_or(0.0);
        let column = |data: &[Vec<f64>], j: usize| -> Vec<(f64, f64)> {
            t.iter()
                .zip(data)
                .filter_map(|(t, row)| row.get(j).map(|x| (*t, *x)))
                .collect()
        };
        let mut s_y = Vec::new();
        for (j, a) in axes.iter().enumerate() {
            s_y.push(Series {
                label: format!("tip {a}"),
                points: column(&y, j),
                dashed: false,
                colour: j,
            });
            if let Some(d) = y_d.get(j) {
                s_y.push(Series {
                    label: format!("y₀ {a}"),
                    points: vec![(0.0, *d), (t_end, *d)],
                    dashed: true,
                    colour: j,
                });
            }
        }
        push_plot(
            &mut plots,
            "plot-q",
            Plot {
                title: "The tip y(t) on the task axes against y₀".into(),
                x_label: "t [s]".into(),
                y_label: "y [m]".into(),
                series: s_y,
                markers: false,
            },
        );
        let u_max = floats(&request["u_max"]);
        let mut s_u = Vec::new();
        for (j, name) in names.iter().enumerate() {
            let limit = u_max.get(j).or(if u_max.len() == 1 {
                u_max.first()
            } else {
                None
            });
            s_u.extend(torque_series(name, j, column(&u, j), limit.copied(), t_end));
        }
        push_plot(
            &mut plots,
            "plot-u",
            Plot {
                title: "Torques u(t)".into(),
                x_label: "t [s]".into(),
                y_label: "u [N m or N]".into(),
                series: s_u,
                markers: false,
            },
        );
        let err: Vec<(f64, f64)> = t.iter().copied().zip(floats(&tr["error"])).collect();
        push_plot(
            &mut plots,
            "plot-e",
            Plot {
                title: "Task error ‖y − y₀‖(t)".into(),
                x_label: "t [s]".into(),
                y_label: "‖e‖ [m]".into(),
                series: vec![Series {
                    label: "‖e‖".into(),
                    points: err,
                    dashed: false,
                    colour: 1,
                }],
                markers: false,
            },
        );
        let w: Vec<(f64, f64)> = floats(&lyap["t"])
            .into_iter()
            .zip(floats(&lyap["values"]))
            .collect();
        push_plot(
            &mut plots,
            "plot-v",
            Plot {
                title: "W (56) along the run".into(),
                x_label: "t [s]".into(),
                y_label: "W [J]".into(),
                series: vec![Series {
                    label: "W".into(),
                    points: w,
                    dashed: false,
                    colour: 2,
                }],
                markers: false,
            },
        );
    }
    ResultView {
        check,
        sections,
        certified: false,
        verdict: "Not certified".into(),
        reasons: strings(&doc["reasons"])
            .into_iter()
            .map(|id| match statement_of(&conds, &id) {
                Some(s) => format!("{id}: {s} does not hold"),
                None => id,
            })
            .collect(),
        notes: strings(&doc["notes"]),
        law: text(&doc["law"]),
        gains_title: "Gains: A per joint, B and C per task axis".into(),
        gains: g.is_object().then_some(GainTable { columns, rows }),
        gains_json: serde_json::to_string_pretty(g).unwrap_or_default(),
        exports: vec![ExportView {
            id: "ros2".into(),
            title: "ros2_control YAML and MuJoCo XML".into(),
            text: None,
            unavailable: Some(
                "the task-space PID is not a per-joint PID: its B and C act through Jᵀ, which neither format can express".into(),
            ),
        }],
        domain: String::new(),
        guarantee: String::new(),
        assumptions: Vec::new(),
        conditions: conds,
        bounds_method: text(&doc["bounds"]["method"]),
        bounds_facts: vec![("λ_max{M} [kg m²]".into(), num(&doc["bounds"]["lambda_max"]))],
        bounds: Vec::new(),
        verification_missing: (!v.is_object()).then(|| {
            "check evaluates the conditions; tune to see a run".to_string()
        }),
        verification,
        plots,
        nearest: None,
        nearest_facts: Vec::new(),
        input_sha256: text(&doc["input_sha256"]),
        version: text(&doc["gaintune_version"]),
    }
}

/// The result view of the response document the form's request computed (`to_json`
/// of its outcome, provenance included; its exports may say "certified").
pub fn result(computed: &crate::export::Computed, request: &Value, check: bool) -> ResultView {
    let doc = computed.doc();
    if doc["law"]
        .as_str()
        .is_some_and(|l| l.starts_with("decentralised_"))
    {
        return decentralised(doc, request, check);
    }
    if doc["law"].as_str() == Some("task_space_pid") {
        return task_space(doc, request, check);
    }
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
            let (text, unavailable) = match crate::export::export_computed(computed, format) {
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
        sections: Vec::new(),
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
