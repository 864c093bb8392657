//! Line plots as SVG text, drawn on the server with plotters' SVG backend (no font
//! files: the backend writes `<text>` and the browser sets it). This is the only
//! module that uses plotters. What an engineer reads them for (issue #27):
//!
//! - the root drawing area is split into the plot and a legend column right of it,
//!   and the legend is drawn in its column (never over the data);
//! - a joint has one colour, the same in every plot ([`colour`]); a response is a
//!   solid `LineSeries`, a target a `DashedLineSeries`;
//! - horizontal reference lines ([`HLine`], e.g. ±u_max) are thin dashed lines, one
//!   per distinct value, labelled at their right end in a gutter between the plot
//!   and the legend, the labels pushed apart so that none hides another;
//! - the x range can be cut ([`Plot::x_range`]) to show a transient (the lines are
//!   cut at its edges here: plotters does not clip), and a vertical marker
//!   ([`VLine`]) can mark a time;
//! - points ([`Dot`]) can be joined, and one can be highlighted with a ring and a
//!   label (the chosen candidate of a Pareto front);
//! - the root `<svg>` tag plotters writes (fixed width and height) is rewritten to
//!   `viewBox` and `width="100%"`, so that the plot scales to the page.
//!
//! Each part is drawn by plotters on its own canvas of the plot's size, with the
//! same layout (the same chart built again), and the parts' elements are put in one
//! document, each part in a `<g>` whose class and `data-` attributes say what it is
//! (`frame`, `plot-area`, `actual`, `target`, `limit`, `settled`, `front`, `chosen`,
//! `legend`; `data-joint`, `data-value`, ...), for the page's tests and for anyone
//! reading the SVG.

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::fmt::Write as _;

/// One colour per joint (index modulo the palette), each with a contrast ratio of at
/// least 4.5 against white (WCAG AA): blue, red, green, purple, brown, teal,
/// magenta, olive.
const PALETTE: [RGBColor; 8] = [
    RGBColor(0x0b, 0x5c, 0xad),
    RGBColor(0xb8, 0x20, 0x2f),
    RGBColor(0x13, 0x73, 0x33),
    RGBColor(0x7b, 0x3f, 0xa6),
    RGBColor(0x9a, 0x53, 0x00),
    RGBColor(0x00, 0x73, 0x7a),
    RGBColor(0xb0, 0x28, 0x6b),
    RGBColor(0x5f, 0x6b, 0x00),
];

/// The colour of reference lines shared by several joints, and of the axes' text.
const NEUTRAL: RGBColor = RGBColor(0x4d, 0x4d, 0x4d);
/// The colour of a series that is no joint's, and of the titles.
const INK: RGBColor = RGBColor(0x1a, 0x1a, 0x1a);

/// The colour of joint (or series) `j`.
pub fn colour(j: usize) -> RGBColor {
    PALETTE[j % PALETTE.len()]
}

/// The colour of a series: joint `j`'s, or black for one that is no joint's.
fn ink(j: Option<usize>) -> RGBColor {
    j.map_or(INK, colour)
}

/// How a line is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stroke {
    /// A response: solid, 2 units wide.
    Solid,
    /// A target: dashed, 2 units wide.
    Dashed,
}

/// A line through points, in a joint's colour (`None`: black, for a series that is
/// no joint's).
pub struct Line {
    pub points: Vec<(f64, f64)>,
    pub colour: Option<usize>,
    pub stroke: Stroke,
    /// What the line is (`actual`, `target`, ...), its class in the SVG.
    pub class: &'static str,
    /// The joint (or axis) it belongs to, `data-joint`.
    pub joint: String,
}

/// A horizontal reference line across the plot (a torque limit).
pub struct HLine {
    pub y: f64,
    /// A joint's colour, or `None` for the neutral grey (a line shared by joints).
    pub colour: Option<usize>,
    /// The short label at its right end ("+87").
    pub label: String,
    /// The joints it is for, `data-joints`.
    pub joints: Vec<String>,
}

/// A vertical marker line (a settling time), labelled at its top.
pub struct VLine {
    pub x: f64,
    pub label: String,
}

/// A point of a scatter; `highlight` rings it and writes the label next to it.
pub struct Dot {
    pub x: f64,
    pub y: f64,
    pub colour: Option<usize>,
    pub highlight: Option<String>,
}

/// The swatch of a legend entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Swatch {
    /// A line in joint `colour` (None: black, for a key of styles).
    Line {
        colour: Option<usize>,
        stroke: Stroke,
    },
    /// A thin dashed reference line (`None`: the neutral grey).
    Reference { colour: Option<usize> },
    /// A dot in `colour` (`None`: black).
    Dot { colour: Option<usize> },
    /// The highlight ring.
    Highlight,
}

/// One entry of the legend.
pub struct Key {
    pub label: String,
    pub swatch: Swatch,
}

/// A plot: title, axis labels (with units), what it draws and its legend.
#[derive(Default)]
pub struct Plot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub lines: Vec<Line>,
    pub hlines: Vec<HLine>,
    pub vlines: Vec<VLine>,
    pub dots: Vec<Dot>,
    /// Join the dots (sorted by x) with a thin line.
    pub join_dots: bool,
    pub legend: Vec<Key>,
    /// The x range shown; `None`: the data's.
    pub x_range: Option<(f64, f64)>,
}

/// The canvas width (viewBox units; the SVG scales to the page).
const WIDTH: u32 = 960;
/// The least canvas height; a long legend makes it taller.
const HEIGHT: u32 = 400;
/// The legend column's width: the same in every plot, so that plots one above the
/// other share their time axis.
const LEGEND_WIDTH: u32 = 270;
/// The plot's margins: above (the title), and right of the plot area (the gutter
/// for the reference lines' labels).
const TOP: u32 = 36;
const GUTTER: u32 = 58;
/// Font sizes as plotters takes them (the SVG backend writes size / 1.24 px).
const FONT: f64 = 16.0;
const SMALL: f64 = 15.0;
/// A legend line's height, and the characters a legend line holds.
const KEY_LINE: i32 = 17;
const KEY_CHARS: usize = 30;

type Area<'b> = DrawingArea<SVGBackend<'b>, Shift>;
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Text as XML character data or an attribute value (for what is written here, not
/// by plotters).
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c if (c as u32) < 0x20 => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    lo.is_finite().then_some((lo, hi))
}

/// The range padded by 5 % (a flat line still gets a visible band).
fn padded((lo, hi): (f64, f64)) -> (f64, f64) {
    let pad = ((hi - lo) * 0.05)
        .max(hi.abs().max(lo.abs()) * 1e-3)
        .max(1e-9);
    (lo - pad, hi + pad)
}

/// A tick's number: up to 4 significant digits, no trailing zeros, a real minus.
fn tick_label(v: f64) -> String {
    if v.abs() < 1e-12 {
        return "0".into();
    }
    if v.abs() >= 1e5 || v.abs() < 1e-3 {
        return format!("{v:.1e}").replace('-', "−");
    }
    let decimals = (3.0 - v.abs().log10().floor()).max(0.0) as usize;
    let t = format!("{v:.decimals$}");
    let t = if t.contains('.') {
        t.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        t
    };
    t.replace('-', "−")
}

/// A legend label cut into lines of at most [`KEY_CHARS`] characters, at spaces.
fn wrap(label: &str) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut current = String::new();
    for word in label.split(' ') {
        let len = current.chars().count();
        if len > 0 && len + 1 + word.chars().count() > KEY_CHARS {
            lines.push(std::mem::take(&mut current));
        }
        if !current.is_empty() {
            current.push(' ');
        }
        current.push_str(word);
    }
    if !current.is_empty() || lines.is_empty() {
        lines.push(current);
    }
    lines
}

/// The line through `points` (in the order given, x mostly increasing: a time
/// series) within `lo..=hi` in x, cut where it crosses an edge: plotters draws what
/// it is given, inside the plot area or not.
fn cut(points: &[(f64, f64)], (lo, hi): (f64, f64)) -> Vec<(f64, f64)> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    let inside = |p: &(f64, f64)| p.0 >= lo && p.0 <= hi;
    if pts.len() == 1 {
        return pts.into_iter().filter(inside).collect();
    }
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(pts.len());
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let dx = b.0 - a.0;
        let (s0, s1) = if dx == 0.0 {
            if inside(&a) { (0.0, 1.0) } else { continue }
        } else {
            let (sa, sb) = ((lo - a.0) / dx, (hi - a.0) / dx);
            (sa.min(sb).max(0.0), sa.max(sb).min(1.0))
        };
        if s0 > s1 {
            continue;
        }
        let at = |s: f64| match s {
            0.0 => a,
            1.0 => b,
            s => (a.0 + s * dx, a.1 + s * (b.1 - a.1)),
        };
        for p in [at(s0), at(s1)] {
            if out.last() != Some(&p) {
                out.push(p);
            }
        }
    }
    out
}

/// What every part of a plot shares: the canvas, the ranges, the axes' words.
struct Frame<'p> {
    size: (u32, u32),
    x: (f64, f64),
    y: (f64, f64),
    plot: &'p Plot,
    legend: bool,
}

impl Frame<'_> {
    /// The plot's side and the legend's column of `root`.
    fn split<'b>(&self, root: &Area<'b>) -> (Area<'b>, Area<'b>) {
        if self.legend {
            root.split_horizontally(self.size.0 - LEGEND_WIDTH)
        } else {
            root.split_horizontally(self.size.0)
        }
    }

    /// The chart on the plot's side, built the same way for every part.
    fn chart<'a, 'b>(&self, side: &'a Area<'b>) -> Option<Chart<'a, 'b>> {
        ChartBuilder::on(side)
            .margin_top(TOP)
            .margin_left(8)
            .margin_bottom(6)
            .margin_right(GUTTER)
            .x_label_area_size(46)
            .y_label_area_size(78)
            .build_cartesian_2d(self.x.0..self.x.1, self.y.0..self.y.1)
            .ok()
    }

    /// One part: `draw` on a canvas of its own (the root, the plot's side, the
    /// legend's column), and the elements plotters wrote for it in a `<g>` with
    /// `attrs`; with `head`, plotters' root tag too.
    fn part(
        &self,
        out: &mut String,
        head: Option<&mut String>,
        attrs: &str,
        draw: impl for<'b> FnOnce(&Area<'b>, &Area<'b>, &Area<'b>) -> Option<()>,
    ) -> Option<()> {
        let mut buf = String::new();
        {
            let root = SVGBackend::with_string(&mut buf, self.size).into_drawing_area();
            let (side, legend) = self.split(&root);
            draw(&root, &side, &legend)?;
            root.present().ok()?;
        }
        let (tag, body) = buf.split_once(">\n")?;
        let body = body.trim_end().strip_suffix("</svg>")?;
        if let Some(head) = head {
            *head = format!("{tag}>");
        }
        let _ = writeln!(out, "<g {attrs}>{body}</g>");
        Some(())
    }
}

fn style(c: RGBColor, width: u32) -> ShapeStyle {
    ShapeStyle {
        color: c.to_rgba(),
        filled: false,
        stroke_width: width,
    }
}

fn text_style(size: f64, c: RGBColor, h: HPos, v: VPos) -> TextStyle<'static> {
    ("sans-serif", size)
        .into_font()
        .color(&c)
        .pos(Pos::new(h, v))
}

fn bold(size: f64, c: RGBColor, h: HPos, v: VPos) -> TextStyle<'static> {
    ("sans-serif", size)
        .into_font()
        .style(FontStyle::Bold)
        .color(&c)
        .pos(Pos::new(h, v))
}

/// The plot as an SVG document, or `None` when it has no finite point to draw.
pub fn svg(plot: &Plot) -> Option<String> {
    // The dots that can be drawn (a non-finite one is left out, as a line's points).
    let dots: Vec<&Dot> = plot
        .dots
        .iter()
        .filter(|d| d.x.is_finite() && d.y.is_finite())
        .collect();
    let line_x = plot.lines.iter().flat_map(|l| l.points.iter().map(|p| p.0));
    let dot_x = dots.iter().map(|d| d.x);
    let data_x = finite_range(line_x.chain(dot_x))?;
    let x = match plot.x_range {
        Some((a, b)) if a.is_finite() && b.is_finite() && b > a => (a, b),
        _ if plot.lines.is_empty() => padded(data_x),
        _ => data_x,
    };
    let x = if x.1 > x.0 { x } else { padded(x) };
    let in_x = |v: f64| v >= x.0 - 1e-12 && v <= x.1 + 1e-12;
    let lines: Vec<Vec<(f64, f64)>> = plot.lines.iter().map(|l| cut(&l.points, x)).collect();
    let y = padded(finite_range(
        lines
            .iter()
            .flatten()
            .map(|p| p.1)
            .chain(plot.hlines.iter().map(|h| h.y))
            .chain(dots.iter().map(|d| d.y)),
    )?);

    let keys: Vec<(Swatch, Vec<String>)> = plot
        .legend
        .iter()
        .map(|k| (k.swatch, wrap(&k.label)))
        .collect();
    let key_lines: usize = keys.iter().map(|(_, l)| l.len()).sum();
    let legend_height = key_lines as u32 * KEY_LINE as u32 + keys.len() as u32 * 4;
    let frame = Frame {
        size: (WIDTH, HEIGHT.max(TOP + legend_height + 12)),
        x,
        y,
        plot,
        legend: !keys.is_empty(),
    };

    let mut head = String::new();
    let mut body = String::new();
    // The frame: background, title, grid, ticks and the axes' words.
    frame.part(
        &mut body,
        Some(&mut head),
        r#"class="frame""#,
        |root, side, _| {
            root.fill(&WHITE).ok()?;
            side.draw_text(
                &frame.plot.title,
                &bold(20.0, INK, HPos::Left, VPos::Bottom),
                (86, 26),
            )
            .ok()?;
            let mut chart = frame.chart(side)?;
            let fmt = |v: &f64| tick_label(*v);
            chart
                .configure_mesh()
                .x_desc(frame.plot.x_label.as_str())
                .y_desc(frame.plot.y_label.as_str())
                .x_labels(10)
                .y_labels(7)
                .x_label_formatter(&fmt)
                .y_label_formatter(&fmt)
                .label_style(("sans-serif", FONT).into_font().color(&NEUTRAL))
                .axis_desc_style(("sans-serif", FONT).into_font().color(&INK))
                .bold_line_style(RGBColor(0xe0, 0xe0, 0xe0))
                .light_line_style(RGBColor(0xf3, 0xf3, 0xf3))
                .max_light_lines(1)
                .axis_style(RGBColor(0x8c, 0x8c, 0x8c))
                .draw()
                .ok()
        },
    )?;
    // The plot area's border (the rectangle the data is drawn in), and where the
    // reference lines are.
    let mut area = (0, 0, 0, 0);
    let mut at: Vec<(usize, i32)> = Vec::new();
    frame.part(&mut body, None, r#"class="plot-area""#, |root, side, _| {
        let chart = frame.chart(side)?;
        let (xs, ys) = chart.plotting_area().get_pixel_range();
        area = (xs.start, ys.start, xs.end, ys.end);
        at = plot
            .hlines
            .iter()
            .enumerate()
            .map(|(i, h)| (i, chart.backend_coord(&(x.0, h.y)).1))
            .collect();
        root.draw(&Rectangle::new(
            [(xs.start, ys.start), (xs.end, ys.end)],
            style(RGBColor(0x8c, 0x8c, 0x8c), 1),
        ))
        .ok()
    })?;
    let (_, top, right, bottom) = area;

    // The reference lines, each with its label in the gutter, the labels pushed
    // apart to 13 units at least.
    at.sort_by_key(|a| a.1);
    let mut label_y = vec![0; plot.hlines.len()];
    let mut prev: Option<i32> = None;
    for &(i, py) in &at {
        let ly = py.clamp(top + 6, bottom + 6);
        let ly = match prev {
            Some(p) if ly < p + 13 => p + 13,
            _ => ly,
        };
        label_y[i] = ly;
        prev = Some(ly);
    }
    for (h, ly) in plot.hlines.iter().zip(&label_y) {
        let c = h.colour.map_or(NEUTRAL, colour);
        let attrs = format!(
            r#"class="limit" data-value="{}" data-joints="{}""#,
            h.y,
            esc(&h.joints.join(" "))
        );
        frame.part(&mut body, None, &attrs, |root, side, _| {
            let mut chart = frame.chart(side)?;
            chart
                .draw_series(DashedLineSeries::new(
                    [(x.0, h.y), (x.1, h.y)],
                    4,
                    4,
                    style(c, 1),
                ))
                .ok()?;
            root.draw_text(
                &h.label,
                &text_style(SMALL, c, HPos::Left, VPos::Center),
                (right + 5, *ly),
            )
            .ok()
        })?;
    }
    // The vertical markers, labelled at their top.
    for v in plot.vlines.iter().filter(|v| in_x(v.x)) {
        let attrs = format!(r#"class="settled" data-x="{}""#, v.x);
        frame.part(&mut body, None, &attrs, |root, side, _| {
            let mut chart = frame.chart(side)?;
            chart
                .draw_series(DashedLineSeries::new(
                    [(v.x, y.0), (v.x, y.1)],
                    2,
                    4,
                    style(NEUTRAL, 1),
                ))
                .ok()?;
            let px = chart.backend_coord(&(v.x, y.1)).0;
            let (tx, h) = if px > right - 160 {
                (px - 5, HPos::Right)
            } else {
                (px + 5, HPos::Left)
            };
            root.draw_text(
                &v.label,
                &text_style(SMALL, NEUTRAL, h, VPos::Top),
                (tx, top + 5),
            )
            .ok()
        })?;
    }
    // The lines: a response solid, a target dashed.
    for (l, points) in plot.lines.iter().zip(lines) {
        if points.is_empty() {
            continue;
        }
        let attrs = format!(r#"class="{}" data-joint="{}""#, l.class, esc(&l.joint));
        frame.part(&mut body, None, &attrs, |_, side, _| {
            let mut chart = frame.chart(side)?;
            let s = style(ink(l.colour), 2);
            match l.stroke {
                Stroke::Solid => chart.draw_series(LineSeries::new(points, s)).map(|_| ()),
                Stroke::Dashed => chart
                    .draw_series(DashedLineSeries::new(points, 9, 6, s))
                    .map(|_| ()),
            }
            .ok()
        })?;
    }
    // The dots, joined in the order of x, and the highlighted ones.
    if plot.join_dots && dots.len() > 1 {
        let mut sorted = dots.clone();
        sorted.sort_by(|a, b| a.x.total_cmp(&b.x));
        frame.part(&mut body, None, r#"class="front-line""#, |_, side, _| {
            let mut chart = frame.chart(side)?;
            chart
                .draw_series(LineSeries::new(
                    sorted.iter().map(|d| (d.x, d.y)),
                    style(ink(sorted[0].colour), 1),
                ))
                .ok()
                .map(|_| ())
        })?;
    }
    if !dots.is_empty() {
        frame.part(&mut body, None, r#"class="front""#, |_, side, _| {
            let mut chart = frame.chart(side)?;
            chart
                .draw_series(
                    dots.iter()
                        .map(|d| Circle::new((d.x, d.y), 4, ink(d.colour).filled())),
                )
                .ok()
                .map(|_| ())
        })?;
    }
    for d in dots.iter().filter(|d| d.highlight.is_some()) {
        let label = d.highlight.as_deref().unwrap_or_default();
        frame.part(&mut body, None, r#"class="chosen""#, |root, side, _| {
            let mut chart = frame.chart(side)?;
            chart
                .draw_series(std::iter::once(Circle::new((d.x, d.y), 9, style(INK, 3))))
                .ok()?;
            // Beside the ring, on the side with room, inside the plot area.
            let (cx, cy) = chart.backend_coord(&(d.x, d.y));
            let width = (label.chars().count() as f64 * FONT * 0.5) as i32;
            let (tx, h) = if cx + 14 + width <= right - 4 {
                (cx + 14, HPos::Left)
            } else {
                (cx - 14, HPos::Right)
            };
            let ty = cy.clamp(top + 10, bottom - 10);
            root.draw_text(label, &bold(FONT, INK, h, VPos::Center), (tx, ty))
                .ok()
        })?;
    }
    // The legend, in its column.
    if frame.legend {
        frame.part(&mut body, None, r#"class="legend""#, |_, _, legend| {
            let lx = GUTTER as i32 / 4;
            let mut ly = top + 6;
            for (swatch, lines) in &keys {
                let my = ly + 5;
                let ends = [(lx, my), (lx + 26, my)];
                match *swatch {
                    Swatch::Line {
                        colour: c,
                        stroke: Stroke::Solid,
                    } => legend.draw(&PathElement::new(ends, style(ink(c), 3))),
                    Swatch::Line {
                        colour: c,
                        stroke: Stroke::Dashed,
                    } => legend.draw(&DashedPathElement::new(ends, 7, 4, style(ink(c), 3))),
                    Swatch::Reference { colour: c } => legend.draw(&DashedPathElement::new(
                        ends,
                        4,
                        4,
                        style(c.map_or(NEUTRAL, colour), 1),
                    )),
                    Swatch::Dot { colour: c } => {
                        legend.draw(&Circle::new((lx + 13, my), 4, ink(c).filled()))
                    }
                    Swatch::Highlight => legend.draw(&Circle::new((lx + 13, my), 7, style(INK, 3))),
                }
                .ok()?;
                for (i, text) in lines.iter().enumerate() {
                    legend
                        .draw_text(
                            text,
                            &text_style(FONT, INK, HPos::Left, VPos::Center),
                            (lx + 34, my + i as i32 * KEY_LINE),
                        )
                        .ok()?;
                }
                ly += lines.len() as i32 * KEY_LINE + 4;
            }
            Some(())
        })?;
    }
    // Plotters' root tag has a fixed width and height: the plot scales to the page
    // instead (its viewBox kept).
    let size = format!(r#"width="{}" height="{}" "#, frame.size.0, frame.size.1);
    if !head.contains(&size) {
        return None;
    }
    let head = head.replacen(
        &size,
        &format!(
            r#"width="100%" preserveAspectRatio="xMinYMin meet" class="plot" data-x-range="{} {}" data-y-range="{} {}" role="img" aria-label="{}" "#,
            x.0,
            x.1,
            y.0,
            y.1,
            esc(&plot.title)
        ),
        1,
    );
    Some(format!(
        "{head}\n<title>{}</title>\n{body}</svg>\n",
        esc(&plot.title)
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine() -> Plot {
        Plot {
            title: "q(t) <of> \"joint\"".into(),
            x_label: "t [s]".into(),
            y_label: "q [rad]".into(),
            lines: vec![Line {
                points: (0..50)
                    .map(|i| (f64::from(i) * 0.1, (f64::from(i) * 0.1).sin()))
                    .collect(),
                colour: Some(0),
                stroke: Stroke::Solid,
                class: "actual",
                joint: "joint1".into(),
            }],
            legend: vec![Key {
                label: "joint1".into(),
                swatch: Swatch::Line {
                    colour: Some(0),
                    stroke: Stroke::Solid,
                },
            }],
            ..Plot::default()
        }
    }

    /// The groups `<g class="{class}" ...>...</g>` of a document (plotters writes
    /// no `<g>` itself).
    fn groups<'a>(svg: &'a str, class: &str) -> Vec<&'a str> {
        let open = format!("<g class=\"{class}\"");
        svg.match_indices(&open)
            .map(|(i, _)| {
                let rest = &svg[i..];
                &rest[..rest.find("</g>").expect("closed")]
            })
            .collect()
    }

    /// Attribute `name` of every element `<{tag} ` in `text`.
    fn attrs(text: &str, tag: &str, name: &str) -> Vec<String> {
        text.match_indices(&format!("<{tag} "))
            .filter_map(|(i, _)| {
                let el = &text[i..i + text[i..].find('>')?];
                let at = el.find(&format!(" {name}=\""))? + name.len() + 3;
                Some(el[at..at + el[at..].find('"')?].to_string())
            })
            .collect()
    }

    #[test]
    fn a_plot_is_an_svg_document_with_its_title_and_labels() {
        let text = svg(&sine()).expect("drawn");
        assert!(text.starts_with("<svg "), "{}", &text[..40.min(text.len())]);
        assert!(text.contains("joint1") && text.contains("t [s]"));
        assert!(
            text.contains("<title>q(t) &lt;of&gt; &quot;joint&quot;</title>"),
            "escaped"
        );
        let head = &text[..text.find('>').expect("tag")];
        assert!(head.contains(r#"viewBox="0 0 960 400""#), "{head}");
        assert!(head.contains(r#"width="100%""#), "{head}");
        assert!(!head.contains("height="), "{head}");
        // One document: plotters' root tags of the parts are gone.
        assert_eq!(text.matches("<svg").count(), 1);
        assert!(text.trim_end().ends_with("</svg>"));
    }

    #[test]
    fn a_plot_without_a_finite_point_is_not_drawn() {
        let mut plot = sine();
        plot.lines[0].points = vec![(f64::NAN, 1.0), (f64::INFINITY, f64::NAN)];
        assert!(svg(&plot).is_none());
    }

    #[test]
    fn a_cut_x_range_keeps_the_points_it_shows_and_its_edges() {
        let sine = sine();
        let points = &sine.lines[0].points;
        let kept = cut(points, (0.0, 1.0));
        assert_eq!(kept.len(), 11, "{kept:?}");
        assert_eq!(kept.last(), Some(&(1.0, 1f64.sin())));
        let kept = cut(&[(0.0, 0.0), (2.0, 2.0)], (0.5, 1.5));
        assert_eq!(kept, [(0.5, 0.5), (1.5, 1.5)]);
        assert!(cut(&[(2.0, 0.0), (3.0, 1.0)], (0.0, 1.0)).is_empty());
        // The drawn line stays in the plot area: no point right of its border.
        let mut plot = sine;
        plot.x_range = Some((0.0, 1.0));
        let text = svg(&plot).expect("drawn");
        assert!(text.contains(r#"data-x-range="0 1""#));
        let area = groups(&text, "plot-area")[0];
        let right: i32 = attrs(area, "rect", "x")[0].parse::<i32>().expect("x")
            + attrs(area, "rect", "width")[0]
                .parse::<i32>()
                .expect("width");
        let line = groups(&text, "actual")[0];
        let points = &attrs(line, "polyline", "points")[0];
        for p in points.split_whitespace() {
            let x: i32 = p.split(',').next().expect("x").parse().expect("x");
            assert!(x <= right, "{x} right of {right}");
        }
    }

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(tick_label(-0.5), "−0.5");
        assert_eq!(tick_label(0.1 + 0.2), "0.3");
        assert_eq!(tick_label(87.5), "87.5");
        assert_eq!(tick_label(1e-15), "0");
        assert_eq!(tick_label(2e-5), "2.0e−5");
    }

    #[test]
    fn close_reference_labels_are_pushed_apart() {
        let mut plot = sine();
        plot.hlines = [1.0, 1.0001, -1.0]
            .iter()
            .map(|&y| HLine {
                y,
                colour: None,
                label: format!("{y}"),
                joints: vec!["joint1".into()],
            })
            .collect();
        let text = svg(&plot).expect("drawn");
        let mut ys: Vec<i32> = groups(&text, "limit")
            .iter()
            .flat_map(|g| attrs(g, "text", "y"))
            .map(|y| y.parse().expect("y"))
            .collect();
        assert_eq!(ys.len(), 3);
        ys.sort_unstable();
        assert!(ys[1] - ys[0] >= 13, "{ys:?}");
        assert!(ys[2] - ys[1] >= 13, "{ys:?}");
    }

    #[test]
    fn a_non_finite_dot_is_left_out_and_the_others_drawn() {
        let dot = |x: f64, y: f64, highlight: Option<&str>| Dot {
            x,
            y,
            colour: None,
            highlight: highlight.map(str::to_string),
        };
        let plot = Plot {
            title: "front".into(),
            dots: vec![
                dot(0.1, 1.0, None),
                dot(f64::NAN, 2.0, Some("chosen")),
                dot(0.3, 0.5, Some("chosen")),
            ],
            join_dots: true,
            ..Plot::default()
        };
        let text = svg(&plot).expect("drawn");
        assert!(!text.contains("NaN"), "{text}");
        assert_eq!(attrs(groups(&text, "front")[0], "circle", "cx").len(), 2);
        assert_eq!(groups(&text, "chosen").len(), 1);
    }
}
