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
