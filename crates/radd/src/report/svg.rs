//! `radd report`'s plots: one [`Plot`] of [`radd_core::judge::signals`] drawn as SVG text
//! with plotters, the phases as bands behind it, the alerts shaded, the rules' bounds as
//! dashed lines, and a legend naming every series by its signal's name.

use plotters::prelude::*;
use radd_core::judge::signals::{Plot, Signals};
use radd_core::telemetry::Phase;

/// Series colours, in series order; distinct for up to eight motors.
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];
const BOUND: RGBColor = RGBColor(200, 0, 0);
const ALERT: RGBColor = RGBColor(230, 60, 60);

fn phase_colour(p: Phase) -> RGBColor {
    match p {
        Phase::Initialisation => RGBColor(200, 200, 200),
        Phase::Takeoff => RGBColor(120, 200, 120),
        Phase::OnMission => RGBColor(120, 160, 230),
        Phase::ReturnToOrigin => RGBColor(230, 200, 100),
        Phase::Landing => RGBColor(200, 130, 220),
        Phase::Manual => RGBColor(160, 220, 220),
    }
}

/// The plot as an `<svg>` element of `width`×`height` pixels; `None` when it has no
/// value to draw or plotters could not lay it out.
pub fn plot_svg(signals: &Signals, plot: &Plot, width: u32, height: u32) -> Option<String> {
    let (lo, hi) = plot.y_range()?;
    // A flat signal still gets a visible band around it.
    let pad = ((hi - lo) * 0.08).max(hi.abs().max(1.0) * 0.02);
    let (y0, y1) = (lo - pad, hi + pad);
    let (x0, x1) = (signals.from, signals.to);
    if !(x0.is_finite() && x1.is_finite() && x1 > x0) {
        return None;
    }
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (width, height)).into_drawing_area();
        draw(&root, signals, plot, (x0, x1), (y0, y1)).ok()?;
        root.present().ok()?;
    }
    Some(out)
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

fn draw(
    root: &Area<'_>,
    signals: &Signals,
    plot: &Plot,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Result<(), Box<dyn std::error::Error>> {
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("{} ({})", plot.title, plot.unit),
            ("sans-serif", 16),
        )
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .x_label_formatter(&|t| radd_tui::format::fmt_t(*t))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    let band = (y1 - y0) * 0.05;
    for span in &signals.phases {
        let c = phase_colour(span.phase);
        chart.draw_series(std::iter::once(Rectangle::new(
            [(span.from, y0), (span.to, y1)],
            c.mix(0.12).filled(),
        )))?;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(span.from, y1 - band), (span.to, y1)],
            c.mix(0.6).filled(),
        )))?;
    }
    for &(a, b) in &signals.alerts {
        chart.draw_series(std::iter::once(Rectangle::new(
            [(a, y0), (b.max(a), y1 - band)],
            ALERT.mix(0.18).filled(),
        )))?;
    }
    for (k, s) in plot.series.iter().enumerate() {
        let colour = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied(),
                colour.stroke_width(2),
            ))?
            .label(s.signal.name())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2))
            });
    }
    for b in &plot.bounds {
        chart
            .draw_series(DashedLineSeries::new(
                [(x0, b.value), (x1, b.value)],
                6,
                4,
                BOUND.stroke_width(1),
            ))?
            .label(format!("bound {} of {}", b.rule, b.signal.name()))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BOUND.stroke_width(1)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .position(legend_corner(plot, (x0, x1), (y0, y1)))
        .draw()?;
    Ok(())
}

/// The corner where the legend hides the fewest of the plot's points, the upper right on a
/// tie: an alert still open at a log's end (a crash) is drawn at the right edge. The box is
/// taken as about a third of the plot wide and two fifths high, as a few series make it.
fn legend_corner(plot: &Plot, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> SeriesLabelPosition {
    const WIDE: f64 = 0.35;
    const HIGH: f64 = 0.4;
    let hidden = |right: bool, upper: bool| {
        plot.series
            .iter()
            .flat_map(|s| &s.points)
            .filter(|&&(x, y)| {
                let fx = (x - x0) / (x1 - x0);
                let fy = (y - y0) / (y1 - y0);
                (if right { fx > 1.0 - WIDE } else { fx < WIDE })
                    && (if upper { fy > 1.0 - HIGH } else { fy < HIGH })
            })
            .count()
    };
    [
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::LowerLeft, false, false),
    ]
    .into_iter()
    .min_by_key(|&(_, right, upper)| hidden(right, upper))
    .map_or(SeriesLabelPosition::UpperRight, |(corner, _, _)| corner)
}

#[cfg(test)]
mod tests {
    use super::*;
    use radd_core::judge::signals::{PlotId, Series, Signal, Why};
    use radd_core::telemetry::Field;

    fn plot_of(points: Vec<(f64, f64)>) -> Plot {
        Plot {
            id: PlotId::Field(Field::Roll),
            title: "roll".into(),
            unit: "deg",
            why: Why::Context,
            series: vec![Series {
                signal: Signal::Field(Field::Roll),
                points,
            }],
            bounds: Vec::new(),
        }
    }

    #[test]
    fn the_legend_goes_where_it_hides_the_fewest_points() {
        let range = ((0.0, 100.0), (0.0, 10.0));
        // Level at the bottom, then a climb to the top right (a flight's last seconds).
        let climb: Vec<(f64, f64)> = (0..100)
            .map(|t| {
                (
                    f64::from(t),
                    if t < 80 { 1.0 } else { f64::from(t - 80) / 2.0 },
                )
            })
            .collect();
        assert_eq!(
            legend_corner(&plot_of(climb), range.0, range.1),
            SeriesLabelPosition::UpperLeft
        );
        // Nothing in either upper corner: the upper right.
        let level: Vec<(f64, f64)> = (0..100).map(|t| (f64::from(t), 1.0)).collect();
        assert_eq!(
            legend_corner(&plot_of(level), range.0, range.1),
            SeriesLabelPosition::UpperRight
        );
    }
}
