//! What the PNG writers share: in-memory rendering and PNG encoding, the palette, tick labels,
//! axis ranges and the "no data" image.

use std::error::Error;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::ReportError;
use crate::font::{self, FAMILY};

/// The drawing area every PNG writer draws on.
pub(crate) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Errors inside a drawing closure; turned into [`ReportError::Draw`] with the file name.
pub(crate) type DrawResult = Result<(), Box<dyn Error>>;

/// Renders `width` x `height` RGB pixels on a white background with `draw`, then writes them
/// to `path` as an 8-bit RGB PNG.
pub(crate) fn render_png(
    path: &Path,
    (width, height): (u32, u32),
    draw: impl for<'a> FnOnce(&Area<'a>) -> DrawResult,
) -> Result<(), ReportError> {
    if !font::ensure_registered() {
        return Err(ReportError::draw(
            path,
            "the embedded DejaVu Sans font could not be loaded",
        ));
    }
    let mut pixels = vec![255u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        draw(&root).map_err(|e| ReportError::draw(path, e))?;
        root.present().map_err(|e| ReportError::draw(path, e))?;
    }
    let file = File::create(path).map_err(|e| ReportError::io(path, e))?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let to_error = |e: png::EncodingError| match e {
        png::EncodingError::IoError(io) => ReportError::io(path, io),
        other => ReportError::Png {
            path: path.to_path_buf(),
            source: other,
        },
    };
    let mut writer = encoder.write_header().map_err(to_error)?;
    writer.write_image_data(&pixels).map_err(to_error)?;
    writer.finish().map_err(to_error)
}

/// Text style of the given pixel size in the embedded font.
pub(crate) fn text(size: u32) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&BLACK)
}

/// Line colours, one per series in turn (the Tableau 10 palette, distinguishable in print).
pub(crate) fn palette(index: usize) -> RGBColor {
    const COLOURS: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    COLOURS[index % COLOURS.len()]
}

/// A tick label: up to 6 significant digits without trailing zeros; very large or small
/// magnitudes (from 10⁴, below 10⁻³) as `m×10ⁿ` (`10ⁿ` when the mantissa is 1, as on a logarithmic cycle axis).
pub(crate) fn format_tick(value: f64) -> String {
    if !value.is_finite() {
        return format!("{value}");
    }
    let magnitude = value.abs();
    if magnitude == 0.0 {
        return "0".to_string();
    }
    if !(1e-3..1e4).contains(&magnitude) {
        let formatted = format!("{value:.3e}");
        let (mantissa, exponent) = formatted.split_once('e').unwrap_or((&formatted, "0"));
        let mantissa = trim_zeros(mantissa);
        let exponent = superscript(exponent);
        return match mantissa.as_str() {
            "1" => format!("10{exponent}"),
            "-1" => format!("-10{exponent}"),
            m => format!("{m}×10{exponent}"),
        };
    }
    let decimals = (5 - magnitude.log10().floor() as i32).clamp(0, 8) as usize;
    trim_zeros(&format!("{value:.decimals$}"))
}

fn trim_zeros(number: &str) -> String {
    if number.contains('.') {
        number
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    } else {
        number.to_string()
    }
}

fn superscript(exponent: &str) -> String {
    exponent
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            '9' => '⁹',
            other => other,
        })
        .collect()
}

/// A linear axis range over `[min, max]` widened by `pad` of its span on each side; a single
/// value gets a span of 10 % of its magnitude (or ±1 around zero).
pub(crate) fn linear_range(min: f64, max: f64, pad: f64) -> (f64, f64) {
    let span = max - min;
    if span > 1e-12 * max.abs().max(min.abs()) && span.is_finite() {
        (min - pad * span, max + pad * span)
    } else {
        let centre = 0.5 * (min + max);
        let half = if centre == 0.0 {
            1.0
        } else {
            0.05 * centre.abs()
        };
        (centre - half, centre + half)
    }
}

/// A logarithmic axis range over positive `[min, max]`; a single value gets half a decade on
/// each side.
pub(crate) fn log_range(min: f64, max: f64) -> (f64, f64) {
    if max > min * (1.0 + 1e-9) {
        (min, max)
    } else {
        (min / 10f64.sqrt(), max * 10f64.sqrt())
    }
}

/// Draws `title` at the top and `message` in the middle: the image for data with nothing to
/// plot, so a report always has its file.
pub(crate) fn draw_message(area: &Area<'_>, title: &str, message: &str) -> DrawResult {
    let (width, height) = area.dim_in_pixel();
    let centre = |style: TextStyle<'static>| {
        style.pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Center,
        ))
    };
    if !title.is_empty() {
        area.draw(&Text::new(
            title.to_string(),
            (width as i32 / 2, 30),
            centre(text(24)),
        ))?;
    }
    area.draw(&Text::new(
        message.to_string(),
        (width as i32 / 2, height as i32 / 2),
        centre(text(20)),
    ))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(format_tick(0.0), "0");
        assert_eq!(format_tick(0.30000000000000004), "0.3");
        assert_eq!(format_tick(-2.5), "-2.5");
        assert_eq!(format_tick(1200.0), "1200");
        assert_eq!(format_tick(1e4), "10⁴");
        assert_eq!(format_tick(-9999.5), "-9999.5");
        assert_eq!(format_tick(1e6), "10⁶");
        assert_eq!(format_tick(2.5e5), "2.5×10⁵");
        assert_eq!(format_tick(-1e-4), "-10⁻⁴");
        assert_eq!(format_tick(0.0125), "0.0125");
    }

    #[test]
    fn degenerate_ranges_are_widened() {
        assert_eq!(linear_range(0.0, 0.0, 0.05), (-1.0, 1.0));
        let (lo, hi) = linear_range(2.0, 2.0, 0.05);
        assert!(lo < 2.0 && hi > 2.0);
        assert_eq!(linear_range(0.0, 10.0, 0.1), (-1.0, 11.0));
        let (lo, hi) = log_range(100.0, 100.0);
        assert!(lo < 100.0 && hi > 100.0 && lo > 0.0);
    }
}
