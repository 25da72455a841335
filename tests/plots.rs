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
