//! PNG line plots: several labelled series on common axes, optionally with a logarithmic x
//! axis (load cycles), point markers and a dashed horizontal limit line.

use std::path::Path;

use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;

use crate::ReportError;
use crate::raster::{self, Area, DrawResult, format_tick, text};

/// Size of a line plot in pixels (width, height).
pub const LINE_PLOT_SIZE: (u32, u32) = (1000, 600);

/// One curve: `y[i]` against `x[i]`, in the units of the plot's axis labels.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    /// Legend entry; an empty label leaves the series out of the legend.
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

impl Series {
    pub fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            label: label.into(),
            x,
            y,
        }
    }
}

/// A line plot. The axis labels are printed as given, so they should carry the units
/// ("load cycles N (-)", "settlement (mm)"); the values are plotted as given, unscaled.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LinePlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Logarithmic x axis (base 10), for cycle counts; points with x ≤ 0 are left out.
    pub log_x: bool,
    /// Draw a marker at every point as well as the line.
    pub markers: bool,
    /// A dashed horizontal line at this y value with this legend label, e.g. a design limit.
    pub y_limit: Option<(f64, String)>,
}

impl LinePlot {
    /// A plot with these labels, no series, linear axes, no markers and no limit line.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Self::default()
        }
    }
}

/// Colour of the limit line.
const LIMIT_COLOUR: RGBColor = RGBColor(200, 0, 0);

/// Writes `plot` to `path` as a [`LINE_PLOT_SIZE`] PNG with axes, grid and legend.
///
/// Points with a non-finite coordinate (or x ≤ 0 on a logarithmic axis) are left out, the line
/// is broken there and a note under the plot counts them. A plot with no point left is drawn
/// as its title and a "no data" message. A series whose `x` and `y` differ in length, or a
/// non-finite limit, is [`ReportError::InvalidData`].
pub fn write_line_plot(path: &Path, plot: &LinePlot) -> Result<(), ReportError> {
    for (i, s) in plot.series.iter().enumerate() {
        if s.x.len() != s.y.len() {
            return Err(ReportError::invalid(
                path,
                format!(
                    "series {i} ({:?}) has {} x values but {} y values",
                    s.label,
                    s.x.len(),
                    s.y.len()
                ),
            ));
        }
    }
    if let Some((value, label)) = &plot.y_limit
        && !value.is_finite()
    {
        return Err(ReportError::invalid(
            path,
            format!("the limit line {label:?} is at {value}"),
        ));
    }

    let prepared = Prepared::new(plot);
    raster::render_png(path, LINE_PLOT_SIZE, |root| {
        root.fill(&WHITE)?;
        let Some(((x0, x1), (y0, y1))) = prepared.ranges(plot) else {
            let message = if plot.series.iter().all(|s| s.x.is_empty()) {
                "no data".to_string()
            } else if plot.log_x {
                "no data: no point has finite values and x > 0 (logarithmic x axis)".to_string()
            } else {
                "no data: no point has finite values".to_string()
            };
            return raster::draw_message(root, &plot.title, &message);
        };
        let chart_area = if prepared.left_out > 0 {
            let (_, height) = root.dim_in_pixel();
            let (chart_area, note_area) = root.split_vertically(height - 24);
            let note = format!(
                "{} point(s) not shown: non-finite{}",
                prepared.left_out,
                if plot.log_x {
                    ", or x ≤ 0 on the logarithmic axis"
                } else {
                    ""
                }
            );
            note_area.draw(&Text::new(note, (12, 2), text(14)))?;
            chart_area
        } else {
            root.clone()
        };
        if plot.log_x {
            draw_chart(
                &chart_area,
                plot,
                &prepared,
                (x0..x1).log_scale(),
                (x0, x1),
                y0..y1,
            )
        } else {
            draw_chart(&chart_area, plot, &prepared, x0..x1, (x0, x1), y0..y1)
        }
    })
}

/// The plottable part of each series: runs of consecutive valid points.
struct Prepared {
    runs: Vec<Vec<Vec<(f64, f64)>>>,
    left_out: usize,
}

impl Prepared {
    fn new(plot: &LinePlot) -> Self {
        let mut left_out = 0;
        let runs = plot
            .series
            .iter()
            .map(|s| {
                let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
                for (&x, &y) in s.x.iter().zip(&s.y) {
                    if x.is_finite() && y.is_finite() && (!plot.log_x || x > 0.0) {
                        runs.last_mut().expect("never empty").push((x, y));
                    } else {
                        left_out += 1;
                        if !runs.last().expect("never empty").is_empty() {
                            runs.push(Vec::new());
                        }
                    }
                }
                runs.retain(|run| !run.is_empty());
                runs
            })
            .collect();
        Self { runs, left_out }
    }

    /// The x and y ranges of the axes, or `None` if there is no point to plot.
    fn ranges(&self, plot: &LinePlot) -> Option<((f64, f64), (f64, f64))> {
        let points = || self.runs.iter().flatten().flatten();
        let x_min = points().map(|p| p.0).reduce(f64::min)?;
        let x_max = points().map(|p| p.0).fold(x_min, f64::max);
        let mut y_min = points().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let mut y_max = points().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        if let Some((limit, _)) = &plot.y_limit {
            y_min = y_min.min(*limit);
            y_max = y_max.max(*limit);
        }
        let x = if plot.log_x {
            raster::log_range(x_min, x_max)
        } else {
            raster::linear_range(x_min, x_max, 0.0)
        };
        Some((x, raster::linear_range(y_min, y_max, 0.05)))
    }
}

fn draw_chart<X>(
    area: &Area<'_>,
    plot: &LinePlot,
    prepared: &Prepared,
    x_spec: X,
    (x0, x1): (f64, f64),
    y: std::ops::Range<f64>,
) -> DrawResult
where
    X: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
{
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(15)
        .margin_right(30)
        .x_label_area_size(55)
        .y_label_area_size(95);
    if !plot.title.is_empty() {
        builder.caption(&plot.title, text(24));
    }
    let mut chart = builder.build_cartesian_2d(x_spec, y.clone())?;
    chart
        .configure_mesh()
        .x_desc(plot.x_label.as_str())
        .y_desc(plot.y_label.as_str())
        .axis_desc_style(text(18))
        .label_style(text(14))
        .x_label_formatter(&|v| format_tick(*v))
        .y_label_formatter(&|v| format_tick(*v))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()?;

    let mut any_label = false;
    for (i, (series, runs)) in plot.series.iter().zip(&prepared.runs).enumerate() {
        let colour = raster::palette(i);
        let style = colour.stroke_width(2);
        let mut labelled = series.label.is_empty();
        for run in runs {
            let annotation = chart.draw_series(LineSeries::new(run.iter().copied(), style))?;
            if !labelled {
                annotation
                    .label(series.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
                labelled = true;
                any_label = true;
            }
            // A run of one point (or of coinciding points) has no line, so it gets markers.
            if plot.markers || run.iter().all(|p| *p == run[0]) {
                chart.draw_series(run.iter().map(|&p| Circle::new(p, 3, colour.filled())))?;
            }
        }
    }

    if let Some((limit, label)) = &plot.y_limit {
        let style = LIMIT_COLOUR.stroke_width(2);
        let annotation = chart.draw_series(DashedLineSeries::new(
            vec![(x0, *limit), (x1, *limit)],
            10,
            6,
            style,
        ))?;
        if !label.is_empty() {
            annotation.label(label.as_str()).legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (9, 0)], style)
                    + PathElement::new(vec![(15, 0), (24, 0)], style)
            });
            any_label = true;
        }
    }

    if any_label {
        chart
            .configure_series_labels()
            .position(legend_position(plot, prepared, (x0, x1), (y.start, y.end)))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(text(14))
            .draw()?;
    }
    Ok(())
}

/// The plot corner where the legend hides the fewest curve samples (upper right on a tie,
/// then upper left, lower right, lower left). The legend's size is estimated from its entries.
fn legend_position(
    plot: &LinePlot,
    prepared: &Prepared,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> SeriesLabelPosition {
    let to_unit_x = |x: f64| {
        if plot.log_x {
            (x.ln() - x0.ln()) / (x1.ln() - x0.ln())
        } else {
            (x - x0) / (x1 - x0)
        }
    };
    let to_unit = |(x, y): (f64, f64)| (to_unit_x(x), (y - y0) / (y1 - y0));
    // Samples along every segment in unit coordinates, and along the limit line.
    const PER_SEGMENT: usize = 8;
    let mut samples = Vec::new();
    for run in prepared.runs.iter().flatten() {
        let unit: Vec<(f64, f64)> = run.iter().map(|&p| to_unit(p)).collect();
        samples.push(unit[0]);
        for w in unit.windows(2) {
            samples.extend((1..=PER_SEGMENT).map(|k| {
                let t = k as f64 / PER_SEGMENT as f64;
                (
                    w[0].0 + t * (w[1].0 - w[0].0),
                    w[0].1 + t * (w[1].1 - w[0].1),
                )
            }));
        }
    }
    if let Some((limit, _)) = &plot.y_limit {
        let y = (limit - y0) / (y1 - y0);
        samples.extend((0..=40).map(|k| (k as f64 / 40.0, y)));
    }

    let labels: Vec<&str> = plot
        .series
        .iter()
        .map(|s| s.label.as_str())
        .chain(plot.y_limit.as_ref().map(|(_, label)| label.as_str()))
        .filter(|label| !label.is_empty())
        .collect();
    let longest = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    // Plot area of about 860 x 460 px; 7.5 px a character at 14 px, 20 px a line.
    let width = ((longest as f64 * 7.5 + 60.0) / 860.0).min(1.0);
    let height = ((labels.len() as f64 * 20.0 + 20.0) / 460.0).min(1.0);

    let corners = [
        (
            SeriesLabelPosition::UpperRight,
            1.0 - width..=1.0,
            1.0 - height..=1.0,
        ),
        (
            SeriesLabelPosition::UpperLeft,
            0.0..=width,
            1.0 - height..=1.0,
        ),
        (
            SeriesLabelPosition::LowerRight,
            1.0 - width..=1.0,
            0.0..=height,
        ),
        (SeriesLabelPosition::LowerLeft, 0.0..=width, 0.0..=height),
    ];
    let hidden = |(xs, ys): (
        &std::ops::RangeInclusive<f64>,
        &std::ops::RangeInclusive<f64>,
    )| {
        samples
            .iter()
            .filter(|(x, y)| xs.contains(x) && ys.contains(y))
            .count()
    };
    corners
        .into_iter()
        .min_by_key(|(_, xs, ys)| hidden((xs, ys)))
        .map(|(position, _, _)| position)
        .unwrap_or(SeriesLabelPosition::UpperRight)
}
