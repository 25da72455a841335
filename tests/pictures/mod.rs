//! Checks that a written picture is a drawing, not just a file: a PNG or GIF is
//! decoded and must have the expected size, several distinct colours and ink
//! (pixels other than the background) inside its plot area; an SVG must have
//! a size and drawn elements in several colours.
#![allow(dead_code)] // each test file uses the checks it needs

use std::collections::{BTreeSet, HashMap};
use std::path::Path;

/// What a decoded raster picture holds.
pub struct Drawn {
    /// Width and height in pixels.
    pub size: (u32, u32),
    /// Distinct RGB colours.
    pub colours: usize,
    /// Share of the pixels inside the central 80 % × 80 % that differ from the
    /// background (the most frequent colour).
    pub ink: f64,
}

/// Decode the PNG or GIF at `path` (the first frame of a GIF) and measure it.
pub fn measure(path: &Path) -> Drawn {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{} does not decode: {e}", path.display()))
        .to_rgb8();
    let (w, h) = img.dimensions();
    let mut counts: HashMap<[u8; 3], usize> = HashMap::new();
    for p in img.pixels() {
        *counts.entry(p.0).or_default() += 1;
    }
    let background = counts
        .iter()
        .max_by_key(|(c, n)| (**n, **c))
        .map(|(c, _)| *c)
        .unwrap_or([255, 255, 255]);
    let (x0, x1, y0, y1) = (w / 10, w - w / 10, h / 10, h - h / 10);
    let mut inside = 0usize;
    let mut inked = 0usize;
    for y in y0..y1 {
        for x in x0..x1 {
            inside += 1;
            if img.get_pixel(x, y).0 != background {
                inked += 1;
            }
        }
    }
    Drawn {
        size: (w, h),
        colours: counts.len(),
        ink: inked as f64 / inside.max(1) as f64,
    }
}

/// Assert that the raster picture at `path` is a drawing: `size` if given
/// (else at least 200 × 150), at least four colours, and at least 1 % of the
/// plot area inked. Returns the measurement for further checks.
pub fn assert_drawn(path: &Path, size: Option<(u32, u32)>) -> Drawn {
    let d = measure(path);
    match size {
        Some(s) => assert_eq!(d.size, s, "{}: size", path.display()),
        None => assert!(
            d.size.0 >= 200 && d.size.1 >= 150,
            "{}: only {:?} pixels",
            path.display(),
            d.size
        ),
    }
    assert!(
        d.colours >= 4,
        "{}: only {} colours: blank or nearly so",
        path.display(),
        d.colours
    );
    assert!(
        d.ink >= 0.01,
        "{}: only {:.3} % of the plot area is drawn",
        path.display(),
        100.0 * d.ink
    );
    d
}

/// Assert that the SVG at `path` has a width and height of at least 200 × 150,
/// at least `min_elements` drawn elements (paths, lines, polylines, polygons,
/// rectangles, circles) and at least three distinct stroke or fill colours.
/// Returns its text.
pub fn assert_svg(path: &Path, min_elements: usize) -> String {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{} cannot be read: {e}", path.display()));
    assert!(text.starts_with("<svg"), "{}: not an SVG", path.display());
    let attr = |name: &str| -> f64 {
        let key = format!(" {name}=\"");
        let head = &text[..text.find('>').unwrap_or(text.len())];
        let i = head
            .find(&key)
            .unwrap_or_else(|| panic!("{}: no {name}", path.display()))
            + key.len();
        let j = head[i..].find('"').unwrap() + i;
        head[i..j].trim_end_matches("px").parse().unwrap()
    };
    let (w, h) = (attr("width"), attr("height"));
    assert!(w >= 200.0 && h >= 150.0, "{}: {w} × {h}", path.display());
    let elements: usize = [
        "<path",
        "<line",
        "<polyline",
        "<polygon",
        "<rect",
        "<circle",
    ]
    .iter()
    .map(|tag| text.matches(tag).count())
    .sum();
    assert!(
        elements >= min_elements,
        "{}: only {elements} drawn elements",
        path.display()
    );
    let mut colours = BTreeSet::new();
    for key in ["stroke=\"", "fill=\""] {
        for (i, _) in text.match_indices(key) {
            let rest = &text[i + key.len()..];
            if let Some(j) = rest.find('"') {
                let c = rest[..j].to_ascii_lowercase();
                if c != "none" {
                    colours.insert(c);
                }
            }
        }
    }
    assert!(
        colours.len() >= 3,
        "{}: only the colours {colours:?}",
        path.display()
    );
    text
}
