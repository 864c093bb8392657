//! The result page's content, read from the response document the API would send
//! (the same JSON: the page shows nothing the API does not), so that the page needs
//! no knowledge of a law's types and stays true to the contract.

use serde_json::Value;

use super::plots::{self, Dot, HLine, Key, Line, Plot, Stroke, Swatch, VLine};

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
    /// What the plot leaves out (the time window shown), or "".
    pub note: String,
    pub svg: String,
    /// The whole run of a plot whose window is cut (shown folded, below the others).
    pub full: bool,
}

/// A titled table of facts.
pub struct FactSection {
    pub title: String,
    pub rows: Vec<(String, String)>,
}

impl ResultView {
    /// Whether some plot's window is cut, so that the whole run is shown below.
    pub fn has_full_run(&self) -> bool {
        self.plots.iter().any(|p| p.full)
    }
}

/// The chain of a URDF the answer used (issue #27), from `bounds.detail`.
pub struct ChainView {
    pub source: String,
    pub tip: String,
    /// How the tip was chosen, in words.
    pub chosen_by: String,
    pub joints: Vec<String>,
    /// The other links a chain could end at, with their joints.
    pub other_tips: Vec<String>,
    /// The URDF reading's notes, then the bounds' (`bounds.detail.notes`).
    pub notes: Vec<String>,
}

/// The chain section of a URDF's answer; `rule_tip` is the chain rule's tip of the
/// URDF, to tell a select left at it from a tip chosen.
fn chain_of(detail: &Value, rule_tip: Option<&str>) -> Option<ChainView> {
    let by = detail["tip_chosen_by"].as_str()?;
    let tip = text(&detail["tip"]);
    let chosen_by = match by {
        "chain rule" => format!("by the chain rule: {}", super::CHAIN_RULE),
        "request" if rule_tip == Some(tip.as_str()) => format!(
            "the chain rule's tip ({}), as selected in the form",
            super::CHAIN_RULE
        ),
        "request" => "by you (the tip selected or typed in the form)".to_string(),
        other => other.to_string(),
    };
    let other_tips = detail["other_tips"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|t| format!("{} ({} joints)", text(&t["link"]), text(&t["joints"])))
                .collect()
        })
        .unwrap_or_default();
    Some(ChainView {
        source: text(&detail["source"]),
        tip,
        chosen_by,
        joints: strings(&detail["joints"]),
        other_tips,
        notes: strings(&detail["notes"]),
    })
}

pub struct ResultView {
    pub check: bool,
    /// A URDF's chain: its tip, joints, how the tip was chosen, the reading's notes.
    pub chain: Option<ChainView>,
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

/// The certified controller period of a gravity law's answer (issue #31), as a
/// section of facts; None when the answer has none (the other laws).
fn sampled_data_section(s: &Value) -> Option<FactSection> {
    if !s.is_object() {
        return None;
    }
    let mut rows = Vec::new();
    match s["max_period"].as_f64() {
        Some(h) => {
            rows.push((
                "longest controller period".to_string(),
                format!("{} s", crate::format::period_down(h)),
            ));
            rows.push((
                "least update rate".to_string(),
                format!("{} Hz", crate::format::least_rate(h)),
            ));
        }
        None => rows.push((
            "longest controller period".to_string(),
            format!("none certified: {}", text(&s["reason"])),
        )),
    }
    if let Some(t) = s["controller_period"].as_f64() {
        rows.push((
            "the request's controller period".to_string(),
            format!("{} s", crate::format::num(t)),
        ));
    }
    rows.push(("covers".to_string(), text(&s["covers"])));
    Some(FactSection {
        title: "Controller rate (sampled-data certificate)".to_string(),
        rows,
    })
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

/// A per-joint limit as the contract states it (one number for every joint, or one
/// per joint), for `n` joints; `None` where there is none.
fn limits_per_joint(v: &Value, n: usize) -> Vec<Option<f64>> {
    match v {
        Value::Number(x) => vec![x.as_f64(); n],
        Value::Array(a) => a.iter().map(Value::as_f64).collect(),
        _ => Vec::new(),
    }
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

/// The x range of plots that show a transient: from 0 to three times the slowest
/// settling time, rounded up to a round number, when that is well inside the run
/// (`None`: show the whole run: a joint did not settle, or it settles late).
fn transient_window(settling: &[Option<f64>], t_end: f64) -> Option<(f64, f64)> {
    let slowest = settling
        .iter()
        .map(|s| s.filter(|t| t.is_finite() && *t >= 0.0))
        .collect::<Option<Vec<f64>>>()?
        .into_iter()
        .fold(0.0f64, f64::max);
    let window = round_up((3.0 * slowest).max(0.05));
    (t_end.is_finite() && window < 0.8 * t_end).then_some((0.0, window))
}

/// `x` rounded up to 1, 1.5, 2, 2.5, 3, 4, 5, 6 or 8 × 10^k.
fn round_up(x: f64) -> f64 {
    let mag = 10f64.powf(x.log10().floor());
    [1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|v| *v >= x * (1.0 - 1e-12))
        .unwrap_or(10.0 * mag)
}

/// A legend entry per joint (a solid line in its colour), then the key of the
/// styles: what the solid and the dashed lines are.
fn joint_keys(names: &[String], solid: &str, dashed: Option<&str>) -> Vec<Key> {
    let mut keys: Vec<Key> = names
        .iter()
        .enumerate()
        .map(|(j, n)| Key {
            label: n.clone(),
            swatch: Swatch::Line {
                colour: Some(j),
                stroke: Stroke::Solid,
            },
        })
        .collect();
    keys.push(Key {
        label: solid.to_string(),
        swatch: Swatch::Line {
            colour: None,
            stroke: Stroke::Solid,
        },
    });
    if let Some(d) = dashed {
        keys.push(Key {
            label: d.to_string(),
            swatch: Swatch::Line {
                colour: None,
                stroke: Stroke::Dashed,
            },
        });
    }
    keys
}

/// A number as a person writes it: up to 4 significant digits, no trailing zeros.
fn short(x: f64) -> String {
    let t = format!(
        "{:.*}",
        4usize.saturating_sub(x.abs().log10().floor().max(0.0) as usize + 1),
        x
    );
    let t = if t.contains('.') {
        t.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        t
    };
    t.replace('-', "−")
}

/// The torque limits ±u_max as reference lines, one per distinct value (joints
/// with the same limit share it; issue #27), each in its joint's colour when it is
/// one joint's, and their legend entries naming the joints.
fn torque_limits(names: &[String], u_max: &[Option<f64>], unit: &str) -> (Vec<HLine>, Vec<Key>) {
    let mut groups: Vec<(f64, Vec<usize>)> = Vec::new();
    for (j, l) in u_max.iter().enumerate().take(names.len()) {
        let Some(l) = l.filter(|l| l.is_finite() && *l > 0.0) else {
            continue;
        };
        match groups
            .iter_mut()
            .find(|(v, _)| (v - l).abs() <= 1e-9 * v.abs().max(l.abs()))
        {
            Some((_, js)) => js.push(j),
            None => groups.push((l, vec![j])),
        }
    }
    let mut lines = Vec::new();
    let mut keys = Vec::new();
    for (v, js) in groups {
        let colour = (js.len() == 1).then(|| js[0]);
        let joints: Vec<String> = js.iter().filter_map(|&j| names.get(j).cloned()).collect();
        for sign in [1.0, -1.0] {
            lines.push(HLine {
                y: sign * v,
                colour,
                label: format!("{}{}", if sign > 0.0 { "+" } else { "−" }, short(v)),
                joints: joints.clone(),
            });
        }
        keys.push(Key {
            label: format!("±{} {unit}: {}", short(v), joints.join(", ")),
            swatch: Swatch::Reference { colour },
        });
    }
    (lines, keys)
}

/// Per-joint series of a trajectory: column `j` of `rows` against `t`.
fn column(t: &[f64], rows: &[Vec<f64>], j: usize) -> Vec<(f64, f64)> {
    t.iter()
        .zip(rows)
        .filter_map(|(t, row)| row.get(j).map(|x| (*t, *x)))
        .collect()
}

/// Joint (or axis) `j`'s response: a solid line in its colour, of column `j` of
/// `rows` against `t`.
fn response_line(t: &[f64], rows: &[Vec<f64>], j: usize, name: &str) -> Line {
    Line {
        points: column(t, rows, j),
        colour: Some(j),
        stroke: Stroke::Solid,
        class: "actual",
        joint: name.to_string(),
    }
}

/// A black line of a series that is no joint's.
fn plain(points: Vec<(f64, f64)>, class: &'static str) -> Line {
    Line {
        points,
        colour: None,
        stroke: Stroke::Solid,
        class,
        joint: String::new(),
    }
}

/// Draws `plot` as figure `id` into `out` (left out when it has nothing to draw);
/// with `window`, twice: cut to the window, and the whole run as `{id}-full`.
fn push_plot(out: &mut Vec<PlotView>, id: &str, mut plot: Plot, window: Option<&Window>) {
    if let Some(w) = window {
        let mut cut = Plot {
            x_range: Some(w.range),
            ..std::mem::take(&mut plot)
        };
        if let Some(svg) = plots::svg(&cut) {
            out.push(PlotView {
                id: id.into(),
                title: cut.title.clone(),
                note: w.note.clone(),
                svg,
                full: false,
            });
        }
        cut.x_range = None;
        cut.title = format!("{} — the whole run", cut.title);
        if let Some(svg) = plots::svg(&cut) {
            out.push(PlotView {
                id: format!("{id}-full"),
                title: cut.title.clone(),
                note: String::new(),
                svg,
                full: true,
            });
        }
    } else if let Some(svg) = plots::svg(&plot) {
        out.push(PlotView {
            id: id.into(),
            title: plot.title,
            note: String::new(),
            svg,
            full: false,
        });
    }
}

/// The time window the transient plots show, and what to say of it.
struct Window {
    range: (f64, f64),
    note: String,
}

fn window_of(settling: &[Option<f64>], t_end: f64, what: &str) -> Option<Window> {
    let range = transient_window(settling, t_end)?;
    let slowest = settling.iter().flatten().fold(0.0f64, |a, b| a.max(*b));
    Some(Window {
        range,
        note: format!(
            "0 to {} s of the {} s run: {what} by {} s (the dotted line); the whole run is below",
            short(range.1),
            short(t_end),
            short(slowest)
        ),
    })
}

fn plots_of(doc: &Value, request: &Value, u_max: &[Option<f64>]) -> Vec<PlotView> {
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
    let settling: Vec<Option<f64>> = v["metrics"]["settling_time"]
        .as_array()
        .map(|a| a.iter().map(Value::as_f64).collect())
        .unwrap_or_default();
    let window = (settling.len() == n && n > 0)
        .then(|| window_of(&settling, t_end, "every joint is within its 2 % band"))
        .flatten();
    let settled_at: Vec<VLine> = window
        .as_ref()
        .map(|_| {
            let slowest = settling.iter().flatten().fold(0.0f64, |a, b| a.max(*b));
            vec![VLine {
                x: slowest,
                label: format!("all settled: {} s", short(slowest)),
            }]
        })
        .unwrap_or_default();
    let mut out = Vec::new();
    if n > 0 {
        let mut lines = Vec::new();
        for (j, name) in names.iter().enumerate() {
            lines.push(response_line(&t, &q, j, name));
            if let Some(target) = q_d.get(j) {
                lines.push(Line {
                    points: vec![(0.0, *target), (t_end, *target)],
                    colour: Some(j),
                    stroke: Stroke::Dashed,
                    class: "target",
                    joint: name.clone(),
                });
            }
        }
        push_plot(
            &mut out,
            "plot-q",
            Plot {
                title: "Joint angles q(t) against the target q_d".into(),
                x_label: "t [s]".into(),
                y_label: "q [rad]".into(),
                lines,
                vlines: settled_at
                    .iter()
                    .map(|l| VLine {
                        x: l.x,
                        label: l.label.clone(),
                    })
                    .collect(),
                legend: joint_keys(&names, "q(t)", Some("target q_d")),
                ..Plot::default()
            },
            window.as_ref(),
        );
        let lines = names
            .iter()
            .enumerate()
            .map(|(j, name)| response_line(&t, &u, j, name))
            .collect();
        let (hlines, limit_keys) = torque_limits(&names, u_max, "N m");
        let mut legend = joint_keys(&names, "u(t)", None);
        legend.extend(limit_keys);
        push_plot(
            &mut out,
            "plot-u",
            Plot {
                title: "Torques u(t) against the limits ±u_max".into(),
                x_label: "t [s]".into(),
                y_label: "u [N m]".into(),
                lines,
                hlines,
                vlines: settled_at
                    .iter()
                    .map(|l| VLine {
                        x: l.x,
                        label: l.label.clone(),
                    })
                    .collect(),
                legend,
                ..Plot::default()
            },
            window.as_ref(),
        );
    }
    let lyap = &v["lyapunov"];
    let (lt, lv) = (floats(&lyap["t"]), floats(&lyap["values"]));
    if !lt.is_empty() && lt.len() == lv.len() {
        push_plot(
            &mut out,
            "plot-v",
            Plot {
                title: format!("Lyapunov function V(t): {}", text(&lyap["function"])),
                x_label: "t [s]".into(),
                y_label: "V [J]".into(),
                lines: vec![plain(lt.into_iter().zip(lv).collect(), "actual")],
                vlines: settled_at
                    .iter()
                    .map(|l| VLine {
                        x: l.x,
                        label: l.label.clone(),
                    })
                    .collect(),
                legend: vec![Key {
                    label: "V(t) along the run".into(),
                    swatch: Swatch::Line {
                        colour: None,
                        stroke: Stroke::Solid,
                    },
                }],
                ..Plot::default()
            },
            window.as_ref(),
        );
    }
    if let Some(front) = pareto_plot(doc) {
        push_plot(&mut out, "plot-front", front, None);
    }
    out
}

/// The gravity tuner's Pareto front of margin against index, with the chosen
/// candidate (or, when none is admissible, the proposed one) marked and labelled.
fn pareto_plot(doc: &Value) -> Option<Plot> {
    let tuning = &doc["tuning"];
    let candidates = tuning["candidates"].as_array()?;
    let pick = |key: &str| {
        tuning[key]
            .as_u64()
            .and_then(|i| usize::try_from(i).ok())
            .filter(|i| *i < candidates.len())
    };
    let (marked, mark_label) = match (pick("chosen"), pick("proposed")) {
        (Some(i), _) => (Some(i), "chosen"),
        (None, Some(i)) => (Some(i), "proposed (not certified)"),
        _ => (None, ""),
    };
    let point = |c: &Value| Some((c["margin"].as_f64()?, c["index"].as_f64()?));
    let mut dots: Vec<Dot> = Vec::new();
    let mut marked_facts = String::new();
    for (i, c) in candidates.iter().enumerate() {
        let on_front = c["pareto"].as_bool() == Some(true);
        if !on_front && Some(i) != marked {
            continue;
        }
        let Some((x, y)) = point(c) else { continue };
        let highlight = (Some(i) == marked).then(|| mark_label.to_string());
        if highlight.is_some() {
            marked_facts = format!(
                ": ω = {} rad/s, margin {}, index {}",
                num(&c["bandwidth"]),
                num(&c["margin"]),
                num(&c["index"])
            );
        }
        dots.push(Dot {
            x,
            y,
            colour: None,
            highlight,
        });
    }
    if dots.is_empty() {
        return None;
    }
    let mut legend = Vec::new();
    if dots.iter().any(|d| d.highlight.is_none()) || marked.is_none() {
        legend.push(Key {
            label: "the Pareto front of the certified candidates".into(),
            swatch: Swatch::Dot { colour: None },
        });
    }
    if dots.iter().any(|d| d.highlight.is_some()) {
        legend.push(Key {
            label: format!("the {mark_label} candidate{marked_facts}"),
            swatch: Swatch::Highlight,
        });
    }
    Some(Plot {
        title: "Margin against performance: the candidates' Pareto front".into(),
        x_label: "relative stability margin".into(),
        y_label: "simulated index I₁ + τ²I₂".into(),
        dots,
        join_dots: true,
        legend,
        ..Plot::default()
    })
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
        let u_max = limits_per_joint(&request["u_max"], names.len());
        let mut q_lines = Vec::new();
        let mut u_lines = Vec::new();
        for (j, name) in names.iter().enumerate() {
            q_lines.push(response_line(&t, &q, j, name));
            q_lines.push(Line {
                points: column(&t, &qd, j),
                colour: Some(j),
                stroke: Stroke::Dashed,
                class: "target",
                joint: name.clone(),
            });
            u_lines.push(response_line(&t, &u, j, name));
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
        // A tracking run is the motion and what follows it: the whole run is shown.
        push_plot(
            &mut plots,
            "plot-q",
            Plot {
                title: "Joint positions q(t) against the moving target q_d(t)".into(),
                x_label: "t [s]".into(),
                y_label: "q [rad or m]".into(),
                lines: q_lines,
                legend: joint_keys(&names, "q(t)", Some("the motion q_d(t)")),
                ..Plot::default()
            },
            None,
        );
        let (hlines, limit_keys) = torque_limits(&names, &u_max, "N m (N)");
        let mut legend = joint_keys(&names, "u(t)", None);
        legend.extend(limit_keys);
        push_plot(
            &mut plots,
            "plot-u",
            Plot {
                title: "Torques u(t)".into(),
                x_label: "t [s]".into(),
                y_label: "u [N m or N]".into(),
                lines: u_lines,
                hlines,
                legend,
                ..Plot::default()
            },
            None,
        );
        push_plot(
            &mut plots,
            "plot-e",
            Plot {
                title: "Tracking error ‖q − q_d‖(t)".into(),
                x_label: "t [s]".into(),
                y_label: "‖e‖".into(),
                lines: vec![plain(err, "actual")],
                legend: vec![Key {
                    label: "‖q − q_d‖".into(),
                    swatch: Swatch::Line {
                        colour: None,
                        stroke: Stroke::Solid,
                    },
                }],
                ..Plot::default()
            },
            None,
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
        let chosen = g["pole"].as_f64();
        let dots = curve
            .into_iter()
            .map(|(x, y)| Dot {
                x,
                y,
                colour: None,
                highlight: (Some(x) == chosen).then(|| format!("chosen: p = {}", short(x))),
            })
            .collect::<Vec<_>>();
        let mut legend = vec![Key {
            label: "J(p) at the poles tried".into(),
            swatch: Swatch::Dot { colour: None },
        }];
        if dots.iter().any(|d| d.highlight.is_some()) {
            legend.push(Key {
                label: "the chosen pole".into(),
                swatch: Swatch::Highlight,
            });
        }
        push_plot(
            &mut plots,
            "plot-front",
            Plot {
                title: "The pole's cost: RMS‖e‖ + w·oscillation".into(),
                x_label: "pole p [1/s]".into(),
                y_label: "cost".into(),
                dots,
                join_dots: true,
                legend,
                ..Plot::default()
            },
            None,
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
        chain: None,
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
        let window = window_of(
            &[v["settling_time"].as_f64()],
            t_end,
            "the tip is within its band",
        );
        let settled: Vec<VLine> = match (&window, v["settling_time"].as_f64()) {
            (Some(_), Some(ts)) => vec![VLine {
                x: ts,
                label: format!("settled: {} s", short(ts)),
            }],
            _ => Vec::new(),
        };
        let vlines = || {
            settled
                .iter()
                .map(|l| VLine {
                    x: l.x,
                    label: l.label.clone(),
                })
                .collect::<Vec<_>>()
        };
        let mut y_lines = Vec::new();
        for (j, a) in axes.iter().enumerate() {
            y_lines.push(response_line(&t, &y, j, a));
            if let Some(d) = y_d.get(j) {
                y_lines.push(Line {
                    points: vec![(0.0, *d), (t_end, *d)],
                    colour: Some(j),
                    stroke: Stroke::Dashed,
                    class: "target",
                    joint: a.clone(),
                });
            }
        }
        let axis_names: Vec<String> = axes.iter().map(|a| format!("tip {a}")).collect();
        push_plot(
            &mut plots,
            "plot-q",
            Plot {
                title: "The tip y(t) on the task axes against y₀".into(),
                x_label: "t [s]".into(),
                y_label: "y [m]".into(),
                lines: y_lines,
                vlines: vlines(),
                legend: joint_keys(&axis_names, "y(t)", Some("target y₀")),
                ..Plot::default()
            },
            window.as_ref(),
        );
        let u_max = limits_per_joint(&request["u_max"], names.len());
        let u_lines = names
            .iter()
            .enumerate()
            .map(|(j, name)| response_line(&t, &u, j, name))
            .collect();
        let (hlines, limit_keys) = torque_limits(&names, &u_max, "N m (N)");
        let mut legend = joint_keys(&names, "u(t)", None);
        legend.extend(limit_keys);
        push_plot(
            &mut plots,
            "plot-u",
            Plot {
                title: "Torques u(t)".into(),
                x_label: "t [s]".into(),
                y_label: "u [N m or N]".into(),
                lines: u_lines,
                hlines,
                vlines: vlines(),
                legend,
                ..Plot::default()
            },
            window.as_ref(),
        );
        let err: Vec<(f64, f64)> = t.iter().copied().zip(floats(&tr["error"])).collect();
        push_plot(
            &mut plots,
            "plot-e",
            Plot {
                title: "Task error ‖y − y₀‖(t)".into(),
                x_label: "t [s]".into(),
                y_label: "‖e‖ [m]".into(),
                lines: vec![plain(err, "actual")],
                vlines: vlines(),
                legend: vec![Key {
                    label: "‖y − y₀‖".into(),
                    swatch: Swatch::Line {
                        colour: None,
                        stroke: Stroke::Solid,
                    },
                }],
                ..Plot::default()
            },
            window.as_ref(),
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
                lines: vec![plain(w, "actual")],
                vlines: vlines(),
                legend: vec![Key {
                    label: "W(t)".into(),
                    swatch: Swatch::Line {
                        colour: None,
                        stroke: Stroke::Solid,
                    },
                }],
                ..Plot::default()
            },
            window.as_ref(),
        );
    }
    ResultView {
        check,
        chain: None,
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
pub fn result(
    computed: &crate::export::Computed,
    request: &Value,
    check: bool,
    rule_tip: Option<&str>,
    mesh_dir: Option<&str>,
) -> ResultView {
    let doc = computed.doc();
    // The page by the answer's law's route (`laws::LawName::route`), as the form's
    // fields and `execute::run` read it; a document without a law (a simulation
    // report) is a regulation law's.
    let route = serde_json::from_value::<crate::laws::LawName>(doc["law"].clone())
        .ok()
        .map(crate::laws::LawName::route);
    let mut view = match route {
        Some(crate::laws::Route::Decentralised(_)) => decentralised(doc, request, check),
        Some(crate::laws::Route::TaskSpace) => task_space(doc, request, check),
        Some(crate::laws::Route::Certified(_)) | None => {
            regulation(computed, request, check, mesh_dir)
        }
    };
    view.chain = chain_of(&doc["bounds"]["detail"], rule_tip);
    view
}

/// The result view of a regulation law's answer (Kasac's, Arimoto–Miyazaki's).
fn regulation(
    computed: &crate::export::Computed,
    request: &Value,
    check: bool,
    mesh_dir: Option<&str>,
) -> ResultView {
    let doc = computed.doc();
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
            (
                "mujoco-model",
                "MuJoCo model (MJCF)",
                crate::export::Format::MujocoModel,
            ),
        ] {
            let options = crate::export::ModelOptions {
                mesh_dir: mesh_dir.filter(|_| format == crate::export::Format::MujocoModel),
            };
            let (text, unavailable) =
                match crate::export::export_computed_for_with(computed, request, format, options) {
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
    let joints = doc["verification"]["joints"]
        .as_array()
        .map_or(dof, Vec::len);
    let u_max = match &doc["tuning"]["u_max"] {
        Value::Array(a) if !a.is_empty() => limits_per_joint(&doc["tuning"]["u_max"], joints),
        _ => limits_per_joint(&request["u_max"], joints),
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
    let sections = sampled_data_section(&stability["sampled_data"])
        .into_iter()
        .collect();
    ResultView {
        check,
        chain: None,
        sections,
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
