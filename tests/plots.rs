//! Pictures and saved objects: plot_curves writes a PNG of the expected size
//! and an SVG; save/load round-trips a curve; seeded randomness repeats.

use modpol::Runtime;

mod pictures;

#[test]
fn plot_curves_png_and_svg() {
    let d = tempfile::tempdir().unwrap();
    let png = d.path().join("c.png");
    let svg = d.path().join("c.svg");
    let mut rt = Runtime::new();
    let _ = rt.eval(&format!(
        r#"
        let a = curve(#{{ label: "REPS", x: [10, 100, 1000], mean: [-3, -2, -1], std: [0.5, 0.4, 0.1] }});
        let b = curve(#{{ label: "CrKR", x: [10, 100, 1000], trials: [[-4, -3, -2], [-3, -3, -2.5]] }});
        plot_curves([a, b], "{}", #{{ title: "t", log_x: true, width: 640, height: 480 }});
        plot_curves([a, b], "{}");
        "#,
        png.display(),
        svg.display()
    ))
    .unwrap();
    // Decoded at the asked size, with bands and lines drawn in the plot area.
    let drawn = pictures::assert_drawn(&png, Some((640, 480)));
    assert!(drawn.ink > 0.02, "only {:.3} % inked", 100.0 * drawn.ink);
    let text = pictures::assert_svg(&svg, 10);
    assert!(text.contains("REPS") && text.contains("CrKR"));
    // No temporary files are left behind.
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 2);
}

#[test]
fn plot_errors_are_clear() {
    let mut rt = Runtime::new();
    let e = rt.eval(r#"plot_curves([], "x.png")"#).unwrap_err();
    assert!(e.message.contains("at least one curve"), "{}", e.message);
    let e = rt
        .eval(r#"plot_curves([curve(#{ x: [1], mean: [1] })], "x.jpg")"#)
        .unwrap_err();
    assert!(e.message.contains(".png or .svg"), "{}", e.message);
    let e = rt.eval(r#"curve(#{ x: [1, 2], mean: [1] })"#).unwrap_err();
    assert!(e.message.contains("equal length"), "{}", e.message);
    // A size that does not fit in 32 bits was truncated (2^32 + 640 drew 640
    // pixels wide); now it is refused, and so is one with no room for axes.
    for (w, shown) in [("4294967936", "4294967936"), ("0", "0")] {
        let e = rt
            .eval(&format!(
                r#"plot_curves([curve(#{{ x: [1], mean: [1] }})], "x.png", #{{ width: {w} }})"#
            ))
            .unwrap_err();
        assert!(
            e.message.contains(&format!(
                "plot_curves: option `width` must be between 16 and 16384 pixels, got {shown}"
            )),
            "{}",
            e.message
        );
    }
}

#[test]
fn save_load_round_trips_a_curve_and_csv() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("curve.json");
    let csv = d.path().join("curve.csv");
    let mut rt = Runtime::new();
    let v = rt
        .eval(&format!(
            r#"
            let c = curve(#{{ label: "x", x: [1, 2], trials: [[1.5, 2.5], [0.5, 3.5]] }});
            save(c, "{p}");
            c.to_csv("{csv}");
            let back = load("{p}");
            back.label == c.label && back.mean == c.mean && back.std == c.std && back.trials == c.trials
            "#,
            p = p.display(),
            csv = csv.display()
        ))
        .unwrap();
    assert!(v.as_bool().unwrap());
    let json = std::fs::read_to_string(&p).unwrap();
    assert!(json.contains("\"type\": \"Curve\"") && json.contains("\"version\": 1"));
    assert_eq!(
        std::fs::read_to_string(&csv).unwrap(),
        "x,mean,std,trial_0,trial_1\n1,1,0.7071067811865476,1.5,0.5\n2,3,0.7071067811865476,2.5,3.5\n"
    );
    let e = rt
        .eval(&format!(r#"save(42, "{}")"#, p.display()))
        .unwrap_err();
    assert!(
        e.message.contains("cannot save a value of type"),
        "{}",
        e.message
    );
    std::fs::write(&p, "{ not json").unwrap();
    let e = rt.eval(&format!(r#"load("{}")"#, p.display())).unwrap_err();
    assert!(
        e.message.contains("not a modpol object file"),
        "{}",
        e.message
    );
}

#[test]
fn seeded_randn_repeats_across_runtimes() {
    let a = Runtime::new()
        .eval("seed(7); randn()")
        .unwrap()
        .as_float()
        .unwrap();
    let b = Runtime::new()
        .eval("seed(7); randn()")
        .unwrap()
        .as_float()
        .unwrap();
    let c = Runtime::new()
        .eval("seed(8); randn()")
        .unwrap()
        .as_float()
        .unwrap();
    assert_eq!(a.to_bits(), b.to_bits());
    assert_ne!(a, c);
    let u = Runtime::new()
        .eval("seed(7); rand()")
        .unwrap()
        .as_float()
        .unwrap();
    assert!((0.0..1.0).contains(&u));
}

#[test]
fn the_picture_check_rejects_a_blank_or_nearly_blank_image() {
    // The check must be able to fail: a white canvas and one with a single
    // short line are measured as such.
    let d = tempfile::tempdir().unwrap();
    let blank = d.path().join("blank.png");
    image::RgbImage::from_pixel(640, 480, image::Rgb([255, 255, 255]))
        .save(&blank)
        .unwrap();
    let m = pictures::measure(&blank);
    assert_eq!((m.size, m.colours, m.ink), ((640, 480), 1, 0.0));
    let line = d.path().join("line.png");
    let mut img = image::RgbImage::from_pixel(640, 480, image::Rgb([255, 255, 255]));
    for x in 100..140 {
        img.put_pixel(x, 240, image::Rgb([0, 0, 255]));
    }
    img.save(&line).unwrap();
    let m = pictures::measure(&line);
    assert_eq!(m.colours, 2);
    assert!(m.ink > 0.0 && m.ink < 0.01, "ink {}", m.ink);
}

/// The numbers written as `<text>` in an SVG picture.
fn svg_numbers(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let body = t.split_once('>')?.1.split("</text>").next()?.trim();
            body.parse::<f64>().ok().map(|_| body.to_string())
        })
        .collect()
}

/// Interaction counts tick as integers (`500`, not `500.0`), other ticks
/// have at most 4 significant digits, and the tick at zero of a range of
/// 1e-9 is `0` (plotters computes it as −4e-25).
#[test]
fn curve_ticks_are_integers_and_short_numbers() {
    let d = tempfile::tempdir().unwrap();
    let svg = d.path().join("c.svg");
    let mut rt = Runtime::new();
    let _ = rt.eval(&format!(
        r#"plot_curves([curve(#{{ label: "REPS", x: [0, 250, 500, 750, 1000],
                mean: [-3e-9, -2e-9, -1e-9, -5e-10, -2e-10], std: [1e-10, 1e-10, 1e-10, 1e-10, 1e-10] }})], "{}");"#,
        svg.display()
    ))
    .unwrap();
    let nums = svg_numbers(&std::fs::read_to_string(&svg).unwrap());
    assert!(nums.len() >= 10, "{nums:?}");
    for n in &nums {
        let mantissa = n.split('e').next().unwrap();
        let figures = mantissa
            .chars()
            .filter(char::is_ascii_digit)
            .skip_while(|c| *c == '0')
            .count();
        assert!(figures <= 4 && !n.ends_with(".0"), "tick `{n}` in {nums:?}");
    }
    for want in ["0", "500", "1000", "-1e-9"] {
        assert!(nums.iter().any(|n| n == want), "no tick {want}: {nums:?}");
    }
}

/// A drawn band: per x, the pixel interval from its upper to its lower edge.
struct Band(Vec<(f64, f64, f64)>);

/// The bands (filled polygons at opacity 0.2) and the legend frames (black
/// unfilled rectangles) of an SVG picture by plotters.
fn bands_and_legends(svg: &str) -> (Vec<Band>, Vec<[f64; 4]>) {
    let attr = |tag: &str, key: &str| -> Option<String> {
        let i = tag.find(&format!(" {key}=\""))? + key.len() + 3;
        Some(tag[i..].split('"').next()?.to_string())
    };
    let mut bands = Vec::new();
    for tag in svg.split("<polygon").skip(1) {
        let tag = tag.split('>').next().unwrap();
        if attr(tag, "opacity").as_deref() != Some("0.2") {
            continue;
        }
        let pts: Vec<(f64, f64)> = attr(tag, "points")
            .unwrap()
            .split_whitespace()
            .map(|p| {
                let (x, y) = p.split_once(',').unwrap();
                (x.parse().unwrap(), y.parse().unwrap())
            })
            .collect();
        // Upper edge left to right, then the lower edge back.
        let n = pts.len() / 2;
        let spans = (0..n)
            .map(|i| {
                let (x, a) = pts[i];
                let b = pts[pts.len() - 1 - i].1;
                (x, a.min(b), a.max(b))
            })
            .collect();
        bands.push(Band(spans));
    }
    let mut legends = Vec::new();
    for tag in svg.split("<rect").skip(1) {
        let tag = tag.split('>').next().unwrap();
        if attr(tag, "fill").as_deref() == Some("none")
            && attr(tag, "stroke").as_deref() == Some("#000000")
        {
            let v = |k: &str| attr(tag, k).unwrap().parse::<f64>().unwrap();
            let r = [v("x"), v("y"), v("width"), v("height")];
            legends.push(r);
        }
    }
    (bands, legends)
}

/// ProMP legends sit where they cover no band: for a rising and a falling
/// DOF in the corner the band leaves free, and for bands that fill every
/// corner in a strip the y range opens above the data.
#[test]
fn promp_legends_cover_no_band() {
    let d = tempfile::tempdir().unwrap();
    let mut rt = Runtime::new();
    let (diagonal, wide) = (d.path().join("diagonal.svg"), d.path().join("wide.svg"));
    let _ = rt.eval(&format!(
        r#"
        seed(2);
        let rising = [];
        let flat = [];
        for k in 0..10 {{
            let times = []; let a = []; let b = [];
            let amp = 1.0 + 0.2 * randn();
            let c = randn();
            for i in 0..=50 {{
                let t = i / 50.0; times.push(t);
                a.push([amp * t, amp * (1.0 - t)]);
                b.push([c + 0.01 * t, c]);
            }}
            rising.push(trajectory(times, a));
            flat.push(trajectory(times, b));
        }}
        plot_promp([promp_fit(rising, #{{ basis: 8 }})], "{}", #{{ labels: ["a label long enough to matter"] }});
        plot_promp([promp_fit(flat, #{{ basis: 8 }})], "{}", #{{ labels: ["a label long enough to matter"] }});
        "#,
        diagonal.display(),
        wide.display()
    ))
    .unwrap();
    for path in [&diagonal, &wide] {
        let (bands, legends) = bands_and_legends(&std::fs::read_to_string(path).unwrap());
        assert_eq!((bands.len(), legends.len()), (2, 2), "{}", path.display());
        for (band, [x, y, w, h]) in bands.iter().zip(&legends) {
            for &(bx, top, bottom) in &band.0 {
                assert!(
                    bx < *x || bx > x + w || bottom < *y || top > y + h,
                    "{}: the legend {:?} covers the band at x = {bx} ({top}..{bottom})",
                    path.display(),
                    [x, y, w, h]
                );
            }
        }
    }
}

/// Coloured (not grey) pixels in the rectangle [x0, x1) × [y0, y1) of a PNG:
/// the points of a cloud, not the axes, grid or text.
fn coloured_pixels(path: &std::path::Path, x0: u32, x1: u32, y0: u32, y1: u32) -> usize {
    let img = image::open(path).unwrap().to_rgb8();
    let mut n = 0;
    for y in y0..y1 {
        for x in x0..x1 {
            let p = img.get_pixel(x, y).0;
            let (hi, lo) = (p.iter().max().unwrap(), p.iter().min().unwrap());
            if hi - lo > 60 {
                n += 1;
            }
        }
    }
    n
}

/// plot_points draws each cloud in its own square panel (two per row), on
/// common axes: a panel holds coloured points only where its cloud has some.
#[test]
fn plot_points_draws_one_panel_per_cloud() {
    let d = tempfile::tempdir().unwrap();
    let png = d.path().join("p.png");
    let mut rt = Runtime::new();
    let _ = rt
        .eval(&format!(
            r#"
        let a = [];
        let b = [];
        for i in 0..30 {{ a.push([i * 0.1, 0.0]); b.push([0.0, i * 0.1]); }}
        plot_points([a, b, mat([[1.0, 1.0], [2.0, 2.0]])], "{}", #{{
            labels: ["a", "b", "c"], marks: #{{ start: [0.0, 0.0] }}, size: 300 }});
        "#,
            png.display()
        ))
        .unwrap();
    // Three clouds: two rows of two 300-pixel panels, the fourth left empty.
    pictures::assert_drawn(&png, Some((600, 600)));
    let panel =
        |c: u32, r: u32| coloured_pixels(&png, c * 300, c * 300 + 300, r * 300, r * 300 + 300);
    let (a, b, c, empty) = (panel(0, 0), panel(1, 0), panel(0, 1), panel(1, 1));
    assert!(a > 300 && b > 300, "{a} {b}");
    assert!(c > 20 && c < a, "{c} (two points) vs {a} (thirty)");
    assert_eq!(empty, 0);
    let mut e = |src: &str| rt.eval(src).unwrap_err().message;
    assert!(e(r#"plot_points([], "x.png")"#).contains("1 to 12"));
    assert!(e(r#"plot_points([[[1.0, 2.0, 3.0]]], "x.png")"#).contains("point [x, y]"));
    assert!(e(r#"plot_points([mat([[1.0, 2.0, 3.0]])], "x.png")"#).contains("two columns"));
    assert!(e(r#"plot_points([[[1.0, 2.0]]], "x.png", #{ colour: 1 })"#).contains("colour"));
    assert!(e(r#"plot_points([[[1.0, 1.0 / 0.0]]], "x.png")"#).contains("finite"));
    assert!(e(r#"plot_points([[]], "x.png")"#).contains("no point"));
}
