//! Line plots as SVG text, drawn on the server with plotters' SVG backend (no font
//! files: the backend writes `<text>` and the browser sets it). This is the only
//! module that uses plotters.

use plotters::prelude::*;

/// One line of a plot.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// Dashed: a target or a limit rather than a response.
    pub dashed: bool,
    /// Index into the palette; a response and its target share a colour.
    pub colour: usize,
}

/// A plot: title, axis labels (with units) and its lines.
pub struct Plot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Draw points as well as lines (a front of a few candidates).
    pub markers: bool,
}

/// Colours with a contrast ratio of at least 4.5 against white (WCAG AA).
const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 90, 181),
    RGBColor(178, 34, 34),
    RGBColor(0, 110, 60),
    RGBColor(120, 60, 160),
    RGBColor(150, 80, 0),
    RGBColor(60, 60, 60),
];

const SIZE: (u32, u32) = (640, 320);

fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return None;
    }
    // A flat line still gets a visible band.
    let pad = ((hi - lo) * 0.05)
        .max(hi.abs().max(lo.abs()) * 1e-3)
        .max(1e-9);
    Some((lo - pad, hi + pad))
}

/// The plot as an SVG document, or `None` when it has no finite point to draw.
pub fn svg(plot: &Plot) -> Option<String> {
    let xs = plot
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0));
    let ys = plot
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1));
    let (x_range, y_range) = (finite_range(xs)?, finite_range(ys)?);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, SIZE).into_drawing_area();
        root.fill(&WHITE).ok()?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&plot.title, ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
            .ok()?;
        chart
            .configure_mesh()
            .x_desc(plot.x_label.as_str())
            .y_desc(plot.y_label.as_str())
            .label_style(("sans-serif", 13))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .ok()?;
        for s in &plot.series {
            let colour = PALETTE[s.colour % PALETTE.len()];
            let points = s
                .points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite());
            let style = ShapeStyle::from(&colour).stroke_width(2);
            let drawn = if s.dashed {
                chart.draw_series(DashedLineSeries::new(points, 6, 4, style))
            } else {
                chart.draw_series(LineSeries::new(points, style))
            };
            let Ok(anno) = drawn else { return None };
            if !s.label.is_empty() {
                anno.label(s.label.as_str()).legend(move |(x, y)| {
                    PathElement::new(
                        vec![(x, y), (x + 18, y)],
                        ShapeStyle::from(&colour).stroke_width(2),
                    )
                });
            }
            if plot.markers {
                chart
                    .draw_series(
                        s.points
                            .iter()
                            .filter(|(x, y)| x.is_finite() && y.is_finite())
                            .map(|&p| Circle::new(p, 4, colour.filled())),
                    )
                    .ok()?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font(("sans-serif", 12))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .ok()?;
        root.present().ok()?;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plot_is_an_svg_document_with_its_title_and_labels() {
        let plot = Plot {
            title: "q(t)".into(),
            x_label: "t [s]".into(),
            y_label: "q [rad]".into(),
            series: vec![Series {
                label: "joint1".into(),
                points: (0..50)
                    .map(|i| (f64::from(i) * 0.1, (f64::from(i) * 0.1).sin()))
                    .collect(),
                dashed: false,
                colour: 0,
            }],
            markers: false,
        };
        let text = svg(&plot).expect("drawn");
        assert!(text.starts_with("<svg"), "{}", &text[..40.min(text.len())]);
        assert!(text.contains("q(t)") && text.contains("joint1") && text.contains("t [s]"));
    }

    #[test]
    fn a_plot_without_a_finite_point_is_not_drawn() {
        let plot = Plot {
            title: "V(t)".into(),
            x_label: "t".into(),
            y_label: "V".into(),
            series: vec![Series {
                label: "V".into(),
                points: vec![(f64::NAN, 1.0), (f64::INFINITY, f64::NAN)],
                dashed: false,
                colour: 0,
            }],
            markers: false,
        };
        assert!(svg(&plot).is_none());
    }
}
