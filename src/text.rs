//! The readable summaries behind `--format text`: condition tables with ✓/✗ and
//! margins. Strings only; the binary prints them.

use std::fmt::Write;

use crate::format::{num, row};
use crate::laws::report::StabilityReport;
use crate::outcome::TuneResponse;
use crate::problem::KpSource;

/// The verdict, said once: CERTIFIED, or NOT CERTIFIED with the ids in the way.
fn verdict(out: &mut String, certified: bool, reasons: &[String]) {
    if certified {
        out.push_str("CERTIFIED\n");
    } else {
        let _ = writeln!(out, "NOT CERTIFIED: {}", reasons.join(", "));
    }
}

/// The `check` response: the verdict, the bounds used, then the certificate.
pub fn check(response: &crate::outcome::CheckResponse) -> String {
    let mut out = String::new();
    verdict(&mut out, response.certified, &response.reasons);
    out.push_str(&bounds_line(&response.bounds));
    out.push_str(&stability(&response.stability));
    if let Some(v) = &response.verification {
        out.push_str("\ntorque along the motion (closed loop on the model, clipped at u_max):\n");
        out.push_str(&simulation(v));
    }
    for v in &response.payload_verifications {
        out.push_str("\ntorque along the motion at an end of the payload range:\n");
        out.push_str(&simulation(v));
    }
    out
}

/// One line: the bounds a certificate was evaluated with.
fn bounds_line(b: &crate::outcome::BoundsReport) -> String {
    format!(
        "bounds ({}{}): λ_max{{M}} {}, λ_min{{M}} {}, k_c {}, k_g {}, k_m {}\n",
        b.method.name(),
        b.detail.as_ref().map_or(String::new(), |d| format!(
            ", domain {}{}",
            d.domain_kind.name(),
            if d.from_cache { ", from the cache" } else { "" }
        )),
        num(b.lambda_max),
        b.lambda_min.map_or("-".to_string(), num),
        num(b.k_c),
        num(b.k_g),
        b.k_m.map_or("-".to_string(), num),
    )
}

/// The certificate as a table (no verdict: the caller states it once).
pub fn stability(report: &StabilityReport) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "certificate: {} — bounds: {}",
        report.law.name(),
        report.bounds_method.name()
    );
    let _ = writeln!(out, "  guarantee: {}", report.guarantee);
    let _ = writeln!(out, "  domain:    {}", report.domain);
    for a in &report.assumptions {
        let _ = writeln!(out, "  assumes:   {a}");
    }
    out.push_str("\nconditions (holds when margin = lhs − rhs > 0)\n");
    let width = report
        .conditions
        .iter()
        .map(|c| c.id.len())
        .max()
        .unwrap_or(0);
    let _ = writeln!(
        out,
        "     {:<width$} {:>12} {:>12} {:>12}  source",
        "id", "lhs", "rhs", "margin"
    );
    for c in &report.conditions {
        let mark = if c.holds { '✓' } else { '✗' };
        let _ = writeln!(
            out,
            "  {mark}  {:<width$} {:>12} {:>12} {:>12}  {}",
            c.id,
            num(c.lhs),
            num(c.rhs),
            num(c.margin),
            c.source
        );
    }
    match report.alpha_interval {
        // One α proved (the motion's region certifies at the α it found).
        Some([lo, hi]) if lo == hi => {
            let _ = writeln!(
                out,
                "\nLyapunov parameter α = {} (the one the certificate uses)",
                num(lo)
            );
        }
        Some([lo, hi]) => {
            let _ = writeln!(
                out,
                "\nfree Lyapunov parameter α ∈ ({}, {})",
                num(lo),
                num(hi)
            );
        }
        None => out.push_str("\nfree Lyapunov parameter α: no admissible value\n"),
    }
    if let Some(fields) = &report.kasac {
        fields.write_text(&mut out);
    }
    if let Some(s) = &report.sampled_data {
        let _ = match (s.max_period, &s.reason) {
            (Some(h), _) => writeln!(
                out,
                "controller period: certified up to {} s with the torque held between updates (at least {} Hz; sampled_data)",
                crate::format::period_down(h),
                crate::format::least_rate(h)
            ),
            (None, Some(why)) => writeln!(out, "controller period: none certified ({why})"),
            (None, None) => writeln!(out, "controller period: none certified"),
        };
    }
    for note in &report.notes {
        let _ = writeln!(out, "note: {note}");
    }
    out
}

/// The tune response: gains, bound, optimiser, then the stability table.
pub fn tune(response: &TuneResponse) -> String {
    let mut out = String::new();
    verdict(&mut out, response.certified, &response.reasons);
    out.push('\n');
    let g = &response.gains;
    let _ = write!(out, "gains  {:<6}", "");
    for i in 0..g.kp.len() {
        let _ = write!(out, " {:>12}", format!("joint {}", i + 1));
    }
    out.push('\n');
    row(&mut out, "K_P", &g.kp);
    row(&mut out, "K̄_P ", &g.kp_bar);
    match (&g.kd, &g.ki) {
        (Some(kd), Some(ki)) => {
            row(&mut out, "K_D", kd);
            row(&mut out, "K_I", ki);
        }
        _ => out.push_str("  K_D, K_I: none (infeasible)\n"),
    }
    let source = match g.kp_source {
        KpSource::Given => "given",
        KpSource::TorqueLimitEq57 => "from u_max by Kasac (57)",
    };
    let _ = writeln!(
        out,
        "  σ_P = {}, s_max = {}, μ_D = {}, μ_I = {}, K_P {source}",
        num(g.sigma_p),
        num(g.s_max),
        num(g.mu_d),
        num(g.mu_i)
    );
    match response.performance_bound {
        Some(i) => {
            let _ = writeln!(out, "\nperformance bound (proved, I ≤): {}", num(i));
        }
        None => out.push_str("\nperformance bound (proved): none (see the notes)\n"),
    }
    if let Some(i) = response.performance_estimate {
        let _ = writeln!(out, "performance estimate Î (Kasac (49)): {}", num(i));
    }
    let o = &response.optimizer;
    let _ = writeln!(
        out,
        "optimizer: {} — {:?} after {} iterations, residual {}, relative gradient {}",
        o.method,
        o.status,
        o.iterations,
        num(o.residual),
        o.relative_gradient.map_or("-".to_string(), num)
    );
    if let Some(x) = &o.cross_check {
        let _ = writeln!(
            out,
            "cross-check: {} — Î = {}, relative difference {} ({} iterations, {})",
            x.method,
            num(x.performance_bound),
            num(x.relative_difference),
            x.iterations,
            x.termination
        );
    }
    out.push('\n');
    out.push_str(&bounds_line(&response.bounds));
    out.push_str(&stability(&response.stability));
    if let Some(v) = &response.verification {
        out.push_str("\nverification (closed loop on the model):\n");
        out.push_str(&simulation(v));
    }
    for note in &response.notes {
        let _ = writeln!(out, "note: {note}");
    }
    out
}

/// The gravity-compensated tune response: gains, the search's candidates (the
/// Pareto front starred, the chosen one marked), then certificate and verification.
pub fn gravity_tune(response: &crate::outcome::GravityTuneResponse) -> String {
    let mut out = String::new();
    verdict(&mut out, response.certified, &response.reasons);
    let _ = writeln!(out, "\nlaw: {}", response.law.name());
    let names = response
        .bounds
        .detail
        .as_ref()
        .map(|d| d.joints.clone())
        .unwrap_or_default();
    if let Some(d) = &response.bounds.detail {
        let _ = writeln!(
            out,
            "robot: {}{}, payload {} kg",
            d.source,
            d.tip
                .as_ref()
                .map_or(String::new(), |t| format!(", tip {t}")),
            num(d.payload_mass)
        );
    }
    if let Some(g) = &response.gains {
        let width = names
            .iter()
            .map(|n| n.chars().count())
            .max()
            .unwrap_or(0)
            .max(8);
        let _ = writeln!(
            out,
            "gains  {:<width$} {:>12} {:>12} {:>12}",
            "joint", "K_P", "K_D", "K_I"
        );
        for i in 0..g.kp.len() {
            let name = names
                .get(i)
                .cloned()
                .unwrap_or_else(|| format!("joint {}", i + 1));
            let _ = writeln!(
                out,
                "       {name:<width$} {:>12} {:>12} {:>12}",
                num(g.kp[i]),
                num(g.kd[i]),
                num(g.ki[i])
            );
        }
    } else {
        out.push_str("gains: none admissible (see the notes)\n");
    }
    let t = &response.tuning;
    let _ = writeln!(
        out,
        "\nsearch: {} candidates (settle within {} s, overshoot ≤ {} %, headroom {})",
        t.candidates.len(),
        num(t.settle_within),
        num(100.0 * t.max_overshoot),
        num(t.torque_headroom)
    );
    out.push_str("      ω       ζ  cert   margin       index  settle  overshoot  torque\n");
    let opt = |v: Option<f64>| v.map_or("-".to_string(), num);
    // The front by index (at most 12 rows), and the chosen candidate.
    let mut shown: Vec<usize> = (0..t.candidates.len())
        .filter(|&i| t.candidates[i].pareto)
        .collect();
    shown.sort_by(|&a, &b| {
        let key = |i: usize| t.candidates[i].index.unwrap_or(f64::INFINITY);
        key(a).total_cmp(&key(b))
    });
    shown.truncate(12);
    if let Some(i) = t.chosen
        && !shown.contains(&i)
    {
        shown.insert(0, i);
    }
    for i in shown {
        let c = &t.candidates[i];
        let _ = writeln!(
            out,
            "  {:>6} {:>6} {:>5} {:>8} {:>11} {:>7} {:>10} {:>7}{}{}",
            num(c.bandwidth),
            num(c.damping_ratio),
            c.certified,
            opt(c.margin),
            opt(c.index),
            opt(c.settling_time),
            opt(c.overshoot_ratio),
            opt(c.torque_ratio),
            if c.pareto { " *" } else { "" },
            if t.chosen == Some(i) { " chosen" } else { "" }
        );
    }
    out.push_str("  (the Pareto front (*) by index, at most 12 rows, and the chosen candidate; the JSON lists all)\n\n");
    out.push_str(&bounds_line(&response.bounds));
    if let Some(s) = &response.stability {
        out.push_str(&stability(s));
    }
    if let Some(v) = &response.verification {
        out.push_str("\nverification (closed loop on the model):\n");
        out.push_str(&simulation(v));
    }
    for v in &response.payload_verifications {
        out.push_str("\nverification at an end of the payload range:\n");
        out.push_str(&simulation(v));
    }
    for note in &response.notes {
        let _ = writeln!(out, "note: {note}");
    }
    out
}

/// The `bounds` report as a table: value, estimate, gap and status per quantity.
pub fn bounds(report: &crate::outcome::BoundsReport) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "bounds ({}) of a {}-joint model",
        report.method.name(),
        report.dof
    );
    match &report.detail {
        Some(d) => {
            let _ = writeln!(
                out,
                "source: {}; {:.3} s{}",
                d.source,
                d.elapsed_s,
                if d.from_cache {
                    " (from the cache)"
                } else {
                    ""
                }
            );
            let _ = writeln!(out, "model hash: {}", d.model_hash);
            let _ = writeln!(
                out,
                "{:12} {:>14} {:>14} {:>9}  status",
                "quantity", "value", "estimate", "gap"
            );
            for (name, q) in [
                ("lambda_max", &d.lambda_max),
                ("lambda_min", &d.lambda_min),
                ("k_c", &d.k_c),
                ("k_g", &d.k_g),
                ("k_m", &d.k_m),
            ] {
                let _ = writeln!(
                    out,
                    "{name:12} {:>14.6} {:>14.6} {:>8.2}%  {}",
                    q.value,
                    q.estimate,
                    100.0 * q.relative_gap,
                    q.status.name()
                );
            }
            let _ = writeln!(out, "{}", d.guarantee);
        }
        None => {
            let _ = writeln!(
                out,
                "lambda_max {} k_c {} k_g {}",
                report.lambda_max, report.k_c, report.k_g
            );
        }
    }
    out
}

/// The preset list: name, joints, description.
pub fn presets(list: &[crate::robot::PresetInfo]) -> String {
    let mut out = String::new();
    for p in list {
        let _ = writeln!(out, "{} ({} joints): {}", p.name, p.dof, p.description);
        let _ = writeln!(out, "    angles: {}", p.angle_convention);
        let _ = writeln!(out, "    source: {}", p.source);
        if !p.params.is_empty() {
            let names: Vec<String> = p
                .params
                .iter()
                .map(|q| match &q.default {
                    Some(d) => format!("{}={d}", q.name),
                    None => q.name.to_string(),
                })
                .collect();
            let _ = writeln!(out, "    params: {}", names.join(", "));
        }
    }
    out
}

/// The `simulate` report: status, metrics per joint, integrator statistics.
pub fn simulation(r: &crate::sim::SimulationReport) -> String {
    let mut out = String::new();
    let m = &r.metrics;
    let _ = writeln!(
        out,
        "status: {:?} (t_final {} s{})",
        r.status,
        num(r.t_final),
        r.plant_payload
            .map_or(String::new(), |m| format!(", plant payload {} kg", num(m)))
    );
    let _ = writeln!(
        out,
        "I1 = {:.6}, I2 = {:.6}, index I1 + tau^2 I2 = {:.6}",
        m.i1, m.i2, m.index
    );
    for i in 0..m.final_error.len() {
        let settle = m.settling_time[i].map_or("—".to_string(), |t| format!("{t:.4} s"));
        let name = r
            .joints
            .get(i)
            .cloned()
            .unwrap_or_else(|| format!("joint {}", i + 1));
        let _ = writeln!(
            out,
            "  {name}: overshoot {:.5} rad, settling {settle}, final error {:.3e} rad, peak torque {:.3} N m",
            m.overshoot[i], m.final_error[i], m.peak_torque[i]
        );
    }
    let _ = writeln!(out, "torque limit exceeded: {}", m.torque_limit_exceeded);
    let show = |b: Option<bool>| b.map_or("n/a".to_string(), |b| b.to_string());
    let _ = writeln!(out, "index ≤ performance bound: {}", show(r.bound_holds));
    let _ = writeln!(
        out,
        "Lyapunov function nonincreasing: {}",
        show(r.lyapunov_nonincreasing)
    );
    let g = &r.integrator;
    let _ = writeln!(
        out,
        "integrator {}: {} steps ({} rejected), {} evaluations, fastest pole ≈ −{:.1} 1/s, {:.3} s wall",
        g.method, g.steps, g.rejected_steps, g.evaluations, g.fastest_pole, g.wall_time_s
    );
    for n in &r.notes {
        let _ = writeln!(out, "note: {n}");
    }
    out
}

// The answers this module renders: the certified laws' `tune` and `check`, a
// simulation, a bounds search (`laws::answer::Answer`).
use crate::laws::answer::{Answer, Verdict};

impl Answer for TuneResponse {
    fn verdict(&self) -> Verdict {
        Verdict::of_certificate(self.certified)
    }
    fn reasons(&self) -> Vec<String> {
        self.reasons.clone()
    }
    fn conditions(&self) -> &[crate::laws::report::Condition] {
        &self.stability.conditions
    }
    fn gains_json(&self) -> Option<serde_json::Value> {
        serde_json::to_value(&self.gains).ok()
    }
    fn bounds_detail(&self) -> Option<&crate::robot::BoundsDetail> {
        self.bounds.detail.as_ref()
    }
    fn text(&self) -> String {
        tune(self)
    }
}

impl Answer for crate::outcome::GravityTuneResponse {
    fn verdict(&self) -> Verdict {
        Verdict::of_certificate(self.certified)
    }
    fn reasons(&self) -> Vec<String> {
        self.reasons.clone()
    }
    fn conditions(&self) -> &[crate::laws::report::Condition] {
        self.stability.as_ref().map_or(&[], |s| &s.conditions)
    }
    fn gains_json(&self) -> Option<serde_json::Value> {
        self.gains
            .as_ref()
            .and_then(|g| serde_json::to_value(g).ok())
    }
    fn bounds_detail(&self) -> Option<&crate::robot::BoundsDetail> {
        self.bounds.detail.as_ref()
    }
    fn text(&self) -> String {
        gravity_tune(self)
    }
}

impl Answer for crate::outcome::CheckResponse {
    fn verdict(&self) -> Verdict {
        Verdict::of_certificate(self.certified)
    }
    fn reasons(&self) -> Vec<String> {
        self.reasons.clone()
    }
    fn conditions(&self) -> &[crate::laws::report::Condition] {
        &self.stability.conditions
    }
    fn bounds_detail(&self) -> Option<&crate::robot::BoundsDetail> {
        self.bounds.detail.as_ref()
    }
    fn text(&self) -> String {
        check(self)
    }
}

impl Answer for crate::sim::SimulationReport {
    fn verdict(&self) -> Verdict {
        Verdict::of_run(self.status == crate::sim::Status::Settled)
    }
    fn reasons(&self) -> Vec<String> {
        if self.status == crate::sim::Status::Settled {
            Vec::new()
        } else {
            vec![format!("simulation.{}", self.status.name())]
        }
    }
    fn text(&self) -> String {
        simulation(self)
    }
}

impl Answer for crate::outcome::BoundsReport {
    fn verdict(&self) -> Verdict {
        Verdict::Computed
    }
    fn reasons(&self) -> Vec<String> {
        Vec::new()
    }
    fn bounds_detail(&self) -> Option<&crate::robot::BoundsDetail> {
        self.detail.as_ref()
    }
    fn text(&self) -> String {
        bounds(self)
    }
}
