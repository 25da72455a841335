//! Pictures (plotters): learning curves, ProMP bands, trajectories, arm postures
//! and task scenes. PNG or SVG is chosen by the file extension; a shipped
//! DejaVu Sans font is registered once, so no system font is needed.
//!
//! A picture implements [`Figure`] (drawing onto any plotters backend) and is
//! written with [`save_figure`], which picks the backend from the extension and
//! writes atomically (a temporary file, then a rename).

pub mod arm;
pub mod curves;
pub mod font;
pub mod points;
pub mod promp;
pub mod scenes;
pub mod trajectories;

use crate::error::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Something that can draw itself onto a plotters drawing area.
pub trait Figure {
    /// Draw onto `root` (already filled white). Errors are plotters' drawing
    /// errors rendered as text.
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String>;
}

/// The output format chosen by a path's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// A PNG bitmap.
    Png,
    /// An SVG vector drawing.
    Svg,
}

/// The format of `path`: `.png` or `.svg` (case-insensitive); anything else is an error.
pub fn format_of(path: &Path) -> Result<Format> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("png") => Ok(Format::Png),
        Some("svg") => Ok(Format::Svg),
        other => Err(Error::invalid(format!(
            "{}: a picture's file name must end in .png or .svg, got {}",
            path.display(),
            other
                .map(|e| format!(".{e}"))
                .unwrap_or_else(|| "no extension".into())
        ))),
    }
}

/// Draw `fig` into `path` (PNG or SVG by extension) at `size` pixels, atomically.
pub fn save_figure(fig: &impl Figure, path: impl AsRef<Path>, size: (u32, u32)) -> Result<()> {
    let path = path.as_ref();
    let format = format_of(path)?;
    if format == Format::Png {
        // plotters draws a PNG into an RGB buffer of the whole picture.
        crate::memory::check(
            &format!("a {} × {} picture", size.0, size.1),
            &[size.0 as usize, size.1 as usize, 3],
            1,
        )?;
    }
    font::ensure_registered();
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    let stem = path
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let ext = if format == Format::Png { "png" } else { "svg" };
    let tmp = dir.join(format!(".{stem}.tmp{}.{ext}", std::process::id()));
    // A name left there (a crashed write, a symlink) is not written through.
    let _ = std::fs::remove_file(&tmp);
    let drawn = match format {
        Format::Png => {
            let root = BitMapBackend::new(&tmp, size).into_drawing_area();
            draw_on(fig, &root)
        }
        Format::Svg => {
            let root = SVGBackend::new(&tmp, size).into_drawing_area();
            draw_on(fig, &root)
        }
    };
    if let Err(e) = drawn {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, format!("drawing failed: {e}")));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

fn draw_on<DB: DrawingBackend>(
    fig: &impl Figure,
    root: &DrawingArea<DB, Shift>,
) -> std::result::Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    fig.draw(root)?;
    root.present().map_err(|e| e.to_string())
}

/// The i-th colour of a palette of distinct, print-friendly colours (Tableau 10).
pub fn palette(i: usize) -> RGBColor {
    const C: [(u8, u8, u8); 10] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ];
    let (r, g, b) = C[i % C.len()];
    RGBColor(r, g, b)
}

/// Convert a plotters error into text (for [`Figure::draw`]).
pub fn draw_err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// The bounds [lo, hi] of some values, widened a little (and made non-empty)
/// so that lines do not sit on the frame.
pub fn padded_range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        let d = if lo.abs() > 0.0 { 0.1 * lo.abs() } else { 1.0 };
        return (lo - d, hi + d);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// A tick label people read: a whole number as an integer (interaction
/// counts print `500`, not `500.0`), anything else with 4 significant digits
/// (no `0.30000000000000004`).
pub fn tick_label(v: &f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", *v as i64)
    } else {
        crate::math::format::significant(*v, 4)
    }
}

/// Tick labels for an axis spanning `span`: as [`tick_label`], with a tick
/// within 1e-9 span of zero printed `0` (plotters computes the tick at zero
/// of a range like −3e-9..0 as −4.1e-25).
pub fn axis_label(span: f64) -> impl Fn(&f64) -> String {
    move |v: &f64| {
        if v.abs() <= 1e-9 * span.abs() {
            "0".into()
        } else {
            tick_label(v)
        }
    }
}

/// A tick label on an axis of counts: whole numbers as integers, no label
/// between them (a short run's axis would otherwise read 0, 0.5, 1, …).
pub fn count_tick_label(v: &f64) -> String {
    let r = v.round();
    if (v - r).abs() <= 1e-9 * v.abs().max(1.0) {
        format!("{}", r as i64)
    } else {
        String::new()
    }
}

/// The size in pixels of a legend with `labels` in `font`, as plotters lays
/// it out (`configure_series_labels` with its default 30-pixel legend mark
/// area and 10-pixel margin).
pub fn legend_size(labels: &[String], font: &TextStyle) -> (i32, i32) {
    let mut text = MultiLineText::<_, &str>::new((0, 0), font);
    for l in labels {
        text.push_line(l.as_str());
    }
    let (w, h) = text.estimate_dimension().unwrap_or((8 * 20, 16));
    (w + 30 + 2 * 10, h + 2 * 10)
}

/// The legend corners in the order they are tried.
const CORNERS: [SeriesLabelPosition; 4] = [
    SeriesLabelPosition::UpperRight,
    SeriesLabelPosition::UpperLeft,
    SeriesLabelPosition::LowerRight,
    SeriesLabelPosition::LowerLeft,
];

/// The first corner of a plotting area of `area` pixels (width, height) in
/// which a legend of `size` pixels covers none of `spans`: vertical pixel
/// spans (x, y_top, y_bottom), relative to the area's top-left corner, that
/// sample what is drawn (a band from its upper to its lower edge at each
/// time, a line as a span of its own). Plotters puts a legend 5 pixels in
/// from the corner; a further 4 pixels are kept clear. None when every
/// corner covers something.
pub fn free_corner(
    area: (i32, i32),
    size: (i32, i32),
    spans: &[(i32, i32, i32)],
) -> Option<SeriesLabelPosition> {
    let (w, h) = (size.0 + 8, size.1 + 8);
    CORNERS.into_iter().find(|corner| {
        let x0 = match corner {
            SeriesLabelPosition::UpperLeft | SeriesLabelPosition::LowerLeft => 1,
            _ => area.0 - w - 1,
        };
        let y0 = match corner {
            SeriesLabelPosition::UpperLeft | SeriesLabelPosition::UpperRight => 1,
            _ => area.1 - h - 1,
        };
        !spans
            .iter()
            .any(|&(x, top, bottom)| x >= x0 && x <= x0 + w && bottom >= y0 && top <= y0 + h)
    })
}

/// A vertical span in pixels: (x, y_top, y_bottom).
pub type PixelSpan = (i32, i32, i32);

/// The spans of [`free_corner`] for a chart: each (x, y_low, y_high) in data
/// coordinates mapped through the chart to pixels of its plotting area.
pub fn chart_spans<DB: DrawingBackend, CT: plotters::coord::CoordTranslate<From = (f64, f64)>>(
    chart: &ChartContext<DB, CT>,
    spans: &[(f64, f64, f64)],
) -> ((i32, i32), Vec<PixelSpan>) {
    let area = chart.plotting_area();
    let (xr, yr) = area.get_pixel_range();
    let px = spans
        .iter()
        .map(|&(x, lo, hi)| {
            let (sx, top) = area.map_coordinate(&(x, hi));
            let (_, bottom) = area.map_coordinate(&(x, lo));
            (
                sx - xr.start,
                top.min(bottom) - yr.start,
                top.max(bottom) - yr.start,
            )
        })
        .collect();
    ((xr.end - xr.start, yr.end - yr.start), px)
}

/// The top of a y range `lo..hi` raised so that a strip of `legend_h` pixels
/// (plus 10) above the data is free, in a plotting area `area_h` pixels high:
/// the data keep their span and move down by the legend's height.
pub fn headroom(lo: f64, hi: f64, area_h: i32, legend_h: i32) -> f64 {
    let free = (area_h - legend_h - 10).max(area_h / 3) as f64;
    lo + (hi - lo) * area_h as f64 / free
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_read_as_integers_and_short_floats() {
        assert_eq!(tick_label(&500.0), "500");
        assert_eq!(tick_label(&-2.0), "-2");
        assert_eq!(tick_label(&(0.1 + 0.2)), "0.3");
        assert_eq!(tick_label(&0.000012345), "1.234e-5");
        assert_eq!(count_tick_label(&4000.0), "4000");
        assert_eq!(count_tick_label(&2.5), "");
        assert_eq!(axis_label(3e-9)(&-4.136e-25), "0");
        assert_eq!(axis_label(3e-9)(&-5e-10), "-5e-10");
        // The hockey model's predicted-d_T axis (−0.35..0.45) put its zero
        // tick at −5.551e-17 when points plots used tick_label.
        assert_eq!(axis_label(0.8)(&-5.551e-17), "0");
    }

    /// A legend goes to the first corner none of the drawn spans reach.
    #[test]
    fn the_legend_avoids_what_is_drawn() {
        let area = (800, 400);
        let size = (100, 50);
        // Nothing drawn: upper right.
        assert!(matches!(
            free_corner(area, size, &[]),
            Some(SeriesLabelPosition::UpperRight)
        ));
        // A band filling the upper right (its edges far above and below the
        // legend, none of its points inside): still covered.
        let band: Vec<_> = (600..800).step_by(5).map(|x| (x, 0, 300)).collect();
        assert!(matches!(
            free_corner(area, size, &band),
            Some(SeriesLabelPosition::UpperLeft)
        ));
        // A line across the whole top and a band across the bottom: no corner.
        let mut all: Vec<_> = (0..800).step_by(5).map(|x| (x, 20, 20)).collect();
        all.extend((0..800).step_by(5).map(|x| (x, 300, 390)));
        assert!(free_corner(area, size, &all).is_none());
        // The raised top leaves the legend's strip above the data free.
        let hi = headroom(0.0, 1.0, 400, 50);
        let data_top_px = 400.0 * (1.0 - 1.0 / hi);
        assert!(data_top_px >= 60.0 - 1e-9, "{data_top_px}");
    }
}
