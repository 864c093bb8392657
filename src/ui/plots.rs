//! Line plots as SVG text, written here (no plotting crate, no font files: the
//! browser sets the `<text>`), for an engineer to read (issue #27):
//!
//! - the legend is a column to the right of the plot area, never over the data;
//! - a joint has one colour, the same in every plot ([`colour`]); a response is a
//!   solid line, a target a dashed one (`stroke-dasharray`, one element each);
//! - horizontal reference lines ([`HLine`], e.g. ±u_max) are thin and dashed, one
//!   per distinct value, labelled at their right end in a gutter outside the data,
//!   with labels pushed apart so that none hides another;
//! - the x range can be cut ([`Plot::x_range`]) to show a transient, and a vertical
//!   marker ([`VLine`]) can mark a time;
//! - points ([`Dot`]) can be joined, and one can be highlighted with a ring and a
//!   label (the chosen candidate of a Pareto front);
//! - the document has a `viewBox` and `width="100%"`, so it scales to the page.
//!
//! The elements carry classes and `data-` attributes (`plot-area`, `legend`,
//! `actual`, `target`, `limit`, `data-joint`, `data-x-range`, ...) that say what
//! they are, for the page's tests and for anyone reading the SVG.

use std::fmt::Write as _;

/// One colour per joint (index modulo the palette), each with a contrast ratio of at
/// least 4.5 against white (WCAG AA): blue, red, green, purple, brown, teal,
/// magenta, olive.
const PALETTE: [&str; 8] = [
    "#0b5cad", "#b8202f", "#137333", "#7b3fa6", "#9a5300", "#00737a", "#b0286b", "#5f6b00",
];

/// The colour of reference lines shared by several joints, and of the axes' text.
const NEUTRAL: &str = "#4d4d4d";

/// The colour of joint (or series) `j`.
pub fn colour(j: usize) -> &'static str {
    PALETTE[j % PALETTE.len()]
}

/// The colour of a series: joint `j`'s, or black for one that is no joint's.
fn ink(j: Option<usize>) -> &'static str {
    j.map_or("#1a1a1a", colour)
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
const WIDTH: f64 = 960.0;
/// The least canvas height; a long legend makes it taller.
const HEIGHT: f64 = 400.0;
const FONT: f64 = 13.0;
/// Left, top and bottom margins of the plot area (ticks and axis labels).
const LEFT: f64 = 78.0;
const TOP: f64 = 36.0;
const BOTTOM: f64 = 50.0;
/// The gutter right of the plot area for the reference lines' labels.
const GUTTER: f64 = 58.0;
/// A legend line's height, and the characters a legend line holds.
const KEY_LINE: f64 = 17.0;
const KEY_CHARS: usize = 30;
/// The legend column's width: the same in every plot, so that plots one above the
/// other share their time axis.
const LEGEND_WIDTH: f64 = 270.0;

/// Text as XML character data or an attribute value.
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c if (c as u32) < 0x20 && c != '\t' && c != '\n' => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// An id fragment of `s` (letters, digits, `-`), for the clip path's id.
fn id_part(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect()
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

/// A "nice" step (1, 2 or 5 × 10^k) for about `target` intervals over `span`.
fn nice_step(span: f64, target: f64) -> f64 {
    let raw = (span / target).max(f64::MIN_POSITIVE);
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let nice = if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

/// The ticks within `(lo, hi)` and the decimals that print them.
fn ticks((lo, hi): (f64, f64), target: f64) -> (Vec<f64>, usize) {
    let step = nice_step(hi - lo, target);
    let decimals = (-step.log10().floor()).clamp(0.0, 12.0) as usize;
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    let ticks = (first..=last.min(first + 40))
        .map(|i| {
            let v = i as f64 * step;
            if v.abs() < step * 1e-9 { 0.0 } else { v }
        })
        .collect();
    (ticks, decimals)
}

/// A number for a tick label.
fn tick_label(v: f64, decimals: usize) -> String {
    if v != 0.0 && (v.abs() >= 1e5 || v.abs() < 1e-4) {
        format!("{v:.1e}")
    } else {
        format!("{v:.decimals$}").replace('-', "−")
    }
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

/// The plot as an SVG document whose ids start with `id`, or `None` when it has no
/// finite point to draw.
pub fn svg(id: &str, plot: &Plot) -> Option<String> {
    let line_x = plot.lines.iter().flat_map(|l| l.points.iter().map(|p| p.0));
    let dot_x = plot.dots.iter().map(|d| d.x);
    let data_x = finite_range(line_x.chain(dot_x))?;
    let x_range = match plot.x_range {
        Some((a, b)) if a.is_finite() && b.is_finite() && b > a => (a, b),
        _ if plot.lines.is_empty() => padded(data_x),
        _ => data_x,
    };
    let x_range = if x_range.1 > x_range.0 {
        x_range
    } else {
        padded(x_range)
    };
    let in_x = |x: f64| x >= x_range.0 - 1e-12 && x <= x_range.1 + 1e-12;
    let line_y = plot
        .lines
        .iter()
        .flat_map(|l| l.points.iter().filter(move |p| in_x(p.0)).map(|p| p.1));
    let y_range = padded(finite_range(
        line_y
            .chain(plot.hlines.iter().map(|h| h.y))
            .chain(plot.dots.iter().map(|d| d.y)),
    )?);

    // Layout: the plot area, the gutter for reference labels, the legend column.
    let keys: Vec<(Swatch, Vec<String>)> = plot
        .legend
        .iter()
        .map(|k| (k.swatch, wrap(&k.label)))
        .collect();
    let legend_width = if keys.is_empty() { 0.0 } else { LEGEND_WIDTH };
    let gutter = GUTTER;
    let key_lines: usize = keys.iter().map(|(_, l)| l.len()).sum();
    let legend_height = key_lines as f64 * KEY_LINE + keys.len() as f64 * 4.0;
    let height = HEIGHT.max(TOP + legend_height + 12.0);
    let (x0, y0) = (LEFT, TOP);
    let x1 = WIDTH - legend_width - gutter - 8.0;
    let y1 = height - BOTTOM;
    let sx = |x: f64| x0 + (x - x_range.0) / (x_range.1 - x_range.0) * (x1 - x0);
    let sy = |y: f64| y1 - (y - y_range.0) / (y_range.1 - y_range.0) * (y1 - y0);

    let mut s = String::with_capacity(16 * 1024);
    let clip = format!("{}-clip", id_part(id));
    let _ = write!(
        s,
        r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {WIDTH} {height}" width="100%" preserveAspectRatio="xMinYMin meet" class="plot" font-family="sans-serif" font-size="{FONT}" data-x-range="{} {}" data-y-range="{} {}" role="img" aria-label="{}">"##,
        x_range.0,
        x_range.1,
        y_range.0,
        y_range.1,
        esc(&plot.title)
    );
    let _ = write!(
        s,
        r##"<title>{}</title><defs><clipPath id="{clip}"><rect x="{x0}" y="{y0}" width="{}" height="{}"/></clipPath></defs>"##,
        esc(&plot.title),
        x1 - x0,
        y1 - y0
    );
    let _ = write!(
        s,
        r##"<rect x="0" y="0" width="{WIDTH}" height="{height}" fill="#ffffff"/><text x="{x0}" y="22" font-size="16" font-weight="600" fill="#1a1a1a" class="title">{}</text>"##,
        esc(&plot.title)
    );
    // Grid and ticks.
    let (xt, xd) = ticks(x_range, 8.0);
    let (yt, yd) = ticks(y_range, 6.0);
    s.push_str(r##"<g class="grid" stroke="#e6e6e6" stroke-width="1">"##);
    for &t in &xt {
        let _ = write!(
            s,
            r##"<line x1="{0:.1}" y1="{y0}" x2="{0:.1}" y2="{y1}"/>"##,
            sx(t)
        );
    }
    for &t in &yt {
        let _ = write!(
            s,
            r##"<line x1="{x0}" y1="{0:.1}" x2="{x1:.1}" y2="{0:.1}"/>"##,
            sy(t)
        );
    }
    s.push_str("</g>");
    let _ = write!(
        s,
        r##"<rect class="plot-area" x="{x0}" y="{y0}" width="{:.1}" height="{:.1}" fill="none" stroke="#8c8c8c" stroke-width="1"/>"##,
        x1 - x0,
        y1 - y0
    );
    let _ = write!(s, r##"<g class="axes" fill="{NEUTRAL}">"##);
    for &t in &xt {
        let _ = write!(
            s,
            r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
            sx(t),
            y1 + 17.0,
            tick_label(t, xd)
        );
    }
    for &t in &yt {
        let _ = write!(
            s,
            r##"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
            x0 - 6.0,
            sy(t) + 4.0,
            tick_label(t, yd)
        );
    }
    let _ = write!(
        s,
        r##"<text x="{:.1}" y="{:.1}" text-anchor="middle" class="x-label">{}</text>"##,
        (x0 + x1) / 2.0,
        y1 + 38.0,
        esc(&plot.x_label)
    );
    let _ = write!(
        s,
        r##"<text x="16" y="{0:.1}" text-anchor="middle" transform="rotate(-90 16 {0:.1})" class="y-label">{1}</text>"##,
        (y0 + y1) / 2.0,
        esc(&plot.y_label)
    );
    s.push_str("</g>");

    // The data, clipped to the plot area.
    let _ = write!(s, r##"<g clip-path="url(#{clip})">"##);
    for h in &plot.hlines {
        let c = h.colour.map_or(NEUTRAL, colour);
        let _ = write!(
            s,
            r##"<line class="limit" x1="{x0}" y1="{0:.2}" x2="{x1:.1}" y2="{0:.2}" stroke="{c}" stroke-width="1.2" stroke-dasharray="3 3" data-value="{1}" data-joints="{2}"/>"##,
            sy(h.y),
            h.y,
            esc(&h.joints.join(" "))
        );
    }
    for v in &plot.vlines {
        if in_x(v.x) {
            let _ = write!(
                s,
                r##"<line class="settled" x1="{0:.1}" y1="{y0}" x2="{0:.1}" y2="{y1}" stroke="{NEUTRAL}" stroke-width="1" stroke-dasharray="1 3" data-x="{1}"/>"##,
                sx(v.x),
                v.x
            );
        }
    }
    for l in &plot.lines {
        // Points in the range, and the first one past each end (the line reaches the
        // edge; the clip path cuts it there).
        let mut pts = String::new();
        let n = l.points.len();
        for (i, &(x, y)) in l.points.iter().enumerate() {
            if !(x.is_finite() && y.is_finite()) {
                continue;
            }
            let keep = in_x(x)
                || (x < x_range.0 && l.points.get(i + 1).is_some_and(|p| p.0 >= x_range.0))
                || (x > x_range.1 && i > 0 && l.points[i - 1].0 <= x_range.1);
            if keep || n <= 2 {
                let _ = write!(pts, "{:.1},{:.1} ", sx(x), sy(y));
            }
        }
        let dash = match l.stroke {
            Stroke::Solid => "",
            Stroke::Dashed => r##" stroke-dasharray="8 5""##,
        };
        let _ = write!(
            s,
            r##"<polyline class="{}" data-joint="{}" points="{}" fill="none" stroke="{}" stroke-width="2" stroke-linejoin="round"{dash}/>"##,
            l.class,
            esc(&l.joint),
            pts.trim_end(),
            ink(l.colour)
        );
    }
    if plot.join_dots && plot.dots.len() > 1 {
        let mut sorted: Vec<&Dot> = plot.dots.iter().collect();
        sorted.sort_by(|a, b| a.x.total_cmp(&b.x));
        let pts: Vec<String> = sorted
            .iter()
            .map(|d| format!("{:.1},{:.1}", sx(d.x), sy(d.y)))
            .collect();
        let _ = write!(
            s,
            r##"<polyline class="front-line" points="{}" fill="none" stroke="{}" stroke-width="1.2"/>"##,
            pts.join(" "),
            ink(sorted[0].colour)
        );
    }
    for d in &plot.dots {
        let _ = write!(
            s,
            r##"<circle class="front" cx="{:.1}" cy="{:.1}" r="4" fill="{}" data-x="{}" data-y="{}"/>"##,
            sx(d.x),
            sy(d.y),
            ink(d.colour),
            d.x,
            d.y
        );
    }
    s.push_str("</g>");
    // Highlights and labels, unclipped (a label may reach past the area's edge).
    for d in plot.dots.iter().filter(|d| d.highlight.is_some()) {
        let (cx, cy) = (sx(d.x), sy(d.y));
        let label = d.highlight.as_deref().unwrap_or_default();
        // Beside the ring, on the side with room, inside the plot area.
        let width = label.chars().count() as f64 * FONT * 0.62;
        let (tx, anchor) = if cx + 14.0 + width <= x1 - 4.0 {
            (cx + 14.0, "start")
        } else {
            (cx - 14.0, "end")
        };
        let ty = (cy + 4.5).clamp(y0 + 14.0, y1 - 6.0);
        let _ = write!(
            s,
            r##"<g class="chosen"><circle cx="{cx:.1}" cy="{cy:.1}" r="9" fill="none" stroke="#1a1a1a" stroke-width="2.5"/><text x="{tx:.1}" y="{ty:.1}" text-anchor="{anchor}" font-weight="600" fill="#1a1a1a" paint-order="stroke" stroke="#ffffff" stroke-width="4">{}</text>"##,
            esc(label)
        );
        s.push_str("</g>");
    }
    for v in plot.vlines.iter().filter(|v| in_x(v.x)) {
        let x = sx(v.x);
        let (tx, anchor) = if x > x1 - 140.0 {
            (x - 4.0, "end")
        } else {
            (x + 4.0, "start")
        };
        let _ = write!(
            s,
            r##"<text class="settled-label" x="{tx:.1}" y="{:.1}" text-anchor="{anchor}" font-size="12" fill="{NEUTRAL}">{}</text>"##,
            y0 + 14.0,
            esc(&v.label)
        );
    }
    // The reference lines' labels in the gutter, pushed apart to 12 units at least.
    let mut labels: Vec<(f64, &HLine)> = plot.hlines.iter().map(|h| (sy(h.y), h)).collect();
    labels.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut placed: Vec<f64> = Vec::with_capacity(labels.len());
    for (y, _) in &labels {
        let y = (*y + 4.0).clamp(y0 + 8.0, y1 + 4.0);
        let y = match placed.last() {
            Some(&prev) if y < prev + 12.0 => prev + 12.0,
            _ => y,
        };
        placed.push(y);
    }
    for ((_, h), y) in labels.iter().zip(&placed) {
        let _ = write!(
            s,
            r##"<text class="limit-label" x="{:.1}" y="{y:.1}" font-size="12" fill="{}">{}</text>"##,
            x1 + 5.0,
            h.colour.map_or(NEUTRAL, colour),
            esc(&h.label)
        );
    }
    // The legend column.
    if !keys.is_empty() {
        let lx = x1 + gutter;
        let _ = write!(s, r##"<g class="legend" fill="#1a1a1a">"##);
        let mut y = y0 + 6.0;
        for (swatch, lines) in &keys {
            let my = y + 5.0;
            s.push_str(r##"<g class="key">"##);
            match *swatch {
                Swatch::Line { colour: c, stroke } => {
                    let dash = if stroke == Stroke::Dashed {
                        r##" stroke-dasharray="8 5""##
                    } else {
                        ""
                    };
                    let _ = write!(
                        s,
                        r##"<line x1="{lx:.1}" y1="{my:.1}" x2="{:.1}" y2="{my:.1}" stroke="{}" stroke-width="2.5"{dash}/>"##,
                        lx + 26.0,
                        ink(c)
                    );
                }
                Swatch::Reference { colour: c } => {
                    let _ = write!(
                        s,
                        r##"<line x1="{lx:.1}" y1="{my:.1}" x2="{:.1}" y2="{my:.1}" stroke="{}" stroke-width="1.2" stroke-dasharray="3 3"/>"##,
                        lx + 26.0,
                        c.map_or(NEUTRAL, colour)
                    );
                }
                Swatch::Dot { colour: c } => {
                    let _ = write!(
                        s,
                        r##"<circle cx="{:.1}" cy="{my:.1}" r="4" fill="{}"/>"##,
                        lx + 13.0,
                        ink(c)
                    );
                }
                Swatch::Highlight => {
                    let _ = write!(
                        s,
                        r##"<circle cx="{:.1}" cy="{my:.1}" r="7" fill="none" stroke="#1a1a1a" stroke-width="2.5"/>"##,
                        lx + 13.0
                    );
                }
            }
            for (i, text) in lines.iter().enumerate() {
                let _ = write!(
                    s,
                    r##"<text x="{:.1}" y="{:.1}">{}</text>"##,
                    lx + 34.0,
                    my + 4.5 + i as f64 * KEY_LINE,
                    esc(text)
                );
            }
            s.push_str("</g>");
            y += lines.len() as f64 * KEY_LINE + 4.0;
        }
        s.push_str("</g>");
    }
    s.push_str("</svg>");
    Some(s)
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

    #[test]
    fn a_plot_is_an_svg_document_with_its_title_and_labels() {
        let text = svg("p", &sine()).expect("drawn");
        assert!(text.starts_with("<svg"), "{}", &text[..40.min(text.len())]);
        assert!(text.contains("joint1") && text.contains("t [s]"));
        assert!(
            text.contains("q(t) &lt;of&gt; &quot;joint&quot;"),
            "escaped"
        );
        assert!(text.contains(r##"viewBox="0 0 960 400" width="100%""##));
    }

    #[test]
    fn a_plot_without_a_finite_point_is_not_drawn() {
        let mut plot = sine();
        plot.lines[0].points = vec![(f64::NAN, 1.0), (f64::INFINITY, f64::NAN)];
        assert!(svg("p", &plot).is_none());
    }

    #[test]
    fn a_cut_x_range_keeps_only_the_points_it_shows() {
        let mut plot = sine();
        let full = svg("p", &plot).expect("drawn");
        plot.x_range = Some((0.0, 1.0));
        let cut = svg("p", &plot).expect("drawn");
        assert!(cut.contains(r##"data-x-range="0 1""##), "{cut}");
        let count = |s: &str| {
            let at = s.find("points=\"").expect("points") + 8;
            s[at..at + s[at..].find('"').expect("ends")]
                .split(' ')
                .count()
        };
        // 0, 0.1, ..., 1.0 and the first point past it.
        assert_eq!(count(&cut), 12);
        assert_eq!(count(&full), 50);
    }

    #[test]
    fn nice_ticks_cover_the_range() {
        let (t, d) = ticks((0.0, 1.0), 8.0);
        assert_eq!(t.first().copied(), Some(0.0));
        assert_eq!(t.last().copied(), Some(1.0));
        assert_eq!(d, 1);
        assert_eq!(tick_label(-0.5, 1), "−0.5");
        let (t, _) = ticks((-87.0, 87.0), 6.0);
        assert_eq!(t, [-50.0, 0.0, 50.0]);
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
        let text = svg("p", &plot).expect("drawn");
        let ys: Vec<f64> = text
            .match_indices(r##"class="limit-label" x=""##)
            .map(|(i, _)| {
                let rest = &text[i..];
                let at = rest.find(" y=\"").expect("y") + 4;
                rest[at..at + rest[at..].find('"').expect("ends")]
                    .parse()
                    .expect("number")
            })
            .collect();
        assert_eq!(ys.len(), 3);
        assert!((ys[1] - ys[0]).abs() >= 12.0 - 1e-9, "{ys:?}");
    }
}
