//! PNG heat maps: a grid of values coloured on the viridis scale, with a colour scale bar,
//! e.g. energy density along the track (columns) against jump step or frequency band (rows).

use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::ReportError;
use crate::raster::{self, format_tick, text};

/// Size of a heat map in pixels (width, height), scale bar included.
pub const HEAT_MAP_SIZE: (u32, u32) = (1000, 600);

/// Colour of cells without a finite value.
const NO_VALUE: RGBColor = RGBColor(210, 210, 210);

/// A heat map: `values[row][col]` is the value of the cell centred at `(x[col], y[row])`.
///
/// `x` and `y` are cell centres in the units of their labels and must each be strictly
/// increasing or strictly decreasing; a cell reaches halfway to its neighbours (the outer cells
/// as far again outwards; a lone row or column is 1 unit wide). Non-finite values are drawn
/// grey.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HeatMap {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Label of the colour scale, with the value's unit ("energy density (J/m³)").
    pub colour_label: String,
    /// Column centres.
    pub x: Vec<f64>,
    /// Row centres.
    pub y: Vec<f64>,
    /// `values[row][col]`: `y.len()` rows of `x.len()` values.
    pub values: Vec<Vec<f64>>,
    /// Values mapped to the ends of the colour scale (values outside take the end colours);
    /// `None`: the smallest and largest finite value. Fix it to compare several maps.
    pub colour_range: Option<(f64, f64)>,
}

/// Writes `map` to `path` as a [`HEAT_MAP_SIZE`] PNG with axes and a colour scale bar.
///
/// A map without rows, columns or any finite value is drawn as its title and a "no data"
/// message. Values whose shape disagrees with `x` and `y`, non-monotonic or non-finite
/// centres, or an empty or non-finite `colour_range` are [`ReportError::InvalidData`].
pub fn write_heat_map(path: &Path, map: &HeatMap) -> Result<(), ReportError> {
    if map.values.len() != map.y.len() {
        return Err(ReportError::invalid(
            path,
            format!(
                "{} rows of values for {} y values",
                map.values.len(),
                map.y.len()
            ),
        ));
    }
    if let Some(row) = map.values.iter().position(|row| row.len() != map.x.len()) {
        return Err(ReportError::invalid(
            path,
            format!(
                "row {row} has {} values for {} x values",
                map.values[row].len(),
                map.x.len()
            ),
        ));
    }
    let x_edges =
        cell_edges(&map.x).map_err(|reason| ReportError::invalid(path, format!("x: {reason}")))?;
    let y_edges =
        cell_edges(&map.y).map_err(|reason| ReportError::invalid(path, format!("y: {reason}")))?;
    if let Some((lo, hi)) = map.colour_range
        && !(lo.is_finite() && hi.is_finite() && lo < hi)
    {
        return Err(ReportError::invalid(
            path,
            format!("colour range {lo}..{hi} is empty or not finite"),
        ));
    }

    let finite = map
        .values
        .iter()
        .flatten()
        .copied()
        .filter(|v| v.is_finite());
    let data_range = finite
        .clone()
        .reduce(f64::min)
        .map(|lo| (lo, finite.fold(lo, f64::max)));

    raster::render_png(path, HEAT_MAP_SIZE, |root| {
        root.fill(&WHITE)?;
        let Some(data_range) = data_range else {
            let message = if map.x.is_empty() || map.y.is_empty() {
                "no data"
            } else {
                "no data: no finite value"
            };
            return raster::draw_message(root, &map.title, message);
        };
        let (v0, v1) = map
            .colour_range
            .unwrap_or_else(|| raster::linear_range(data_range.0, data_range.1, 0.0));
        let colour = |v: f64| {
            if v.is_finite() {
                ViridisRGB::get_color(((v - v0) / (v1 - v0)).clamp(0.0, 1.0))
            } else {
                NO_VALUE
            }
        };

        let body = if map.title.is_empty() {
            root.clone()
        } else {
            root.margin(10, 0, 0, 0).titled(&map.title, text(24))?
        };
        let (width, _) = body.dim_in_pixel();
        let (main_area, bar_area) = body.split_horizontally(width - 150);
        let (margin, x_label_area) = (15, 55);

        let (x_lo, x_hi) = min_max(&x_edges);
        let (y_lo, y_hi) = min_max(&y_edges);
        let mut chart = ChartBuilder::on(&main_area)
            .margin(margin)
            .x_label_area_size(x_label_area)
            .y_label_area_size(95)
            .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(map.x_label.as_str())
            .y_desc(map.y_label.as_str())
            .axis_desc_style(text(18))
            .label_style(text(14))
            .x_label_formatter(&|v| format_tick(*v))
            .y_label_formatter(&|v| format_tick(*v))
            .draw()?;
        chart.draw_series(map.values.iter().enumerate().flat_map(|(row, values)| {
            let (y_edges, x_edges) = (&y_edges, &x_edges);
            values.iter().enumerate().map(move |(col, &v)| {
                Rectangle::new(
                    [
                        (x_edges[col], y_edges[row]),
                        (x_edges[col + 1], y_edges[row + 1]),
                    ],
                    colour(v).filled(),
                )
            })
        }))?;

        // The scale bar: a vertical gradient over the colour range with its own value axis.
        let mut bar = ChartBuilder::on(&bar_area)
            .margin_top(margin)
            .margin_bottom(margin + x_label_area)
            .margin_left(10)
            .margin_right(10)
            .right_y_label_area_size(95)
            .build_cartesian_2d(0.0..1.0, v0..v1)?;
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(map.colour_label.as_str())
            .axis_desc_style(text(16))
            .label_style(text(14))
            .y_label_formatter(&|v| format_tick(*v))
            .draw()?;
        const STEPS: usize = 256;
        bar.draw_series((0..STEPS).map(|i| {
            let (a, b) = (i as f64 / STEPS as f64, (i + 1) as f64 / STEPS as f64);
            let (lo, hi) = (v0 + a * (v1 - v0), v0 + b * (v1 - v0));
            Rectangle::new(
                [(0.0, lo), (1.0, hi)],
                ViridisRGB::get_color(0.5 * (a + b)).filled(),
            )
        }))?;
        bar.draw_series(std::iter::once(Rectangle::new(
            [(0.0, v0), (1.0, v1)],
            BLACK.stroke_width(1),
        )))?;
        if map.values.iter().flatten().any(|v| !v.is_finite()) {
            let (bar_width, bar_height) = bar_area.dim_in_pixel();
            let style = text(12).pos(Pos::new(HPos::Center, VPos::Bottom));
            bar_area.draw(&Text::new(
                "grey: no value",
                (bar_width as i32 / 2, bar_height as i32 - 4),
                style,
            ))?;
        }
        Ok(())
    })
}

/// Cell boundaries for cell centres: `centres.len() + 1` values, halfway between neighbours,
/// the outer ones as far out as the neighbouring half cell (±0.5 for a single centre).
fn cell_edges(centres: &[f64]) -> Result<Vec<f64>, String> {
    if let Some(i) = centres.iter().position(|c| !c.is_finite()) {
        return Err(format!("centre {i} is {}", centres[i]));
    }
    match centres {
        [] => Ok(Vec::new()),
        [c] => Ok(vec![c - 0.5, c + 0.5]),
        _ => {
            let increasing = centres[1] > centres[0];
            if let Some(i) = centres.windows(2).position(|w| {
                if increasing {
                    w[1] <= w[0]
                } else {
                    w[1] >= w[0]
                }
            }) {
                return Err(format!(
                    "centres must be strictly increasing or decreasing, but {} is followed by {}",
                    centres[i],
                    centres[i + 1]
                ));
            }
            let n = centres.len();
            let mut edges = Vec::with_capacity(n + 1);
            edges.push(centres[0] - 0.5 * (centres[1] - centres[0]));
            edges.extend(centres.windows(2).map(|w| 0.5 * (w[0] + w[1])));
            edges.push(centres[n - 1] + 0.5 * (centres[n - 1] - centres[n - 2]));
            Ok(edges)
        }
    }
}

fn min_max(values: &[f64]) -> (f64, f64) {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::cell_edges;

    #[test]
    fn cell_edges_are_halfway_between_centres() {
        assert_eq!(
            cell_edges(&[0.0, 1.0, 3.0]).unwrap(),
            vec![-0.5, 0.5, 2.0, 4.0]
        );
        assert_eq!(cell_edges(&[2.0, 1.0]).unwrap(), vec![2.5, 1.5, 0.5]);
        assert_eq!(cell_edges(&[7.0]).unwrap(), vec![6.5, 7.5]);
        assert!(cell_edges(&[]).unwrap().is_empty());
        assert!(cell_edges(&[0.0, 1.0, 1.0]).is_err());
        assert!(cell_edges(&[0.0, f64::NAN]).is_err());
    }
}
