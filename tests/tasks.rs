//! The task bindings as a script drives them: hockey (target and sequential)
//! and tetherball rolled out, rendered and animated from one script, and their
//! bad input rejected with clear errors. Each task's own tests are in
//! tests/hockey.rs and tests/tetherball.rs.

use modpol::Runtime;

#[test]
fn script_bindings_roll_out_render_and_reject_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("h.png");
    let gif = dir.path().join("h.gif");
    let svg = dir.path().join("t.svg");
    let mut rt = Runtime::new();
    let src = format!(
        r#"
        let t = hockey_target(#{{ friction: 0.05 }});
        let s = t.sample_context(#{{ seed: 1 }});
        let o = t.rollout([2, 0.75, 0.5], t.demo_theta());
        t.render(o, "{png}");
        t.animate(o, "{gif}", #{{ frames: 5 }});
        let b = tetherball();
        let ob = b.rollout([], b.mirrored_theta());
        b.render(ob, "{svg}");
        let q = hockey_sequential();
        let g = q.play(q.initial_step_policy(#{{ std: 0.01 }}), #{{ seed: 2 }});
        [t.param_dim(), t.context_dim(), s.len(), o.reward, o.min_distance, ob.direction,
         q.horizon(), g.rewards.len(), t.param_names()[14], b.context_dim()]
    "#,
        png = png.display(),
        gif = gif.display(),
        svg = svg.display()
    );
    let v = rt.eval(&src).unwrap_or_else(|e| panic!("{e}"));
    let a = v.cast::<rhai::Array>();
    assert_eq!(a[0].as_int().unwrap(), 15);
    assert_eq!(a[1].as_int().unwrap(), 3);
    assert_eq!(a[2].as_int().unwrap(), 3);
    assert!(a[3].as_float().unwrap() < 0.0 && a[3].as_float().unwrap() > -0.5);
    assert!(a[4].as_float().unwrap() < 0.1);
    assert_eq!(a[5].clone().into_string().unwrap(), "clockwise");
    assert_eq!(a[6].as_int().unwrap(), 3);
    assert_eq!(a[7].as_int().unwrap(), 3);
    assert_eq!(a[8].clone().into_string().unwrap(), "tau");
    assert_eq!(a[9].as_int().unwrap(), 0);
    for p in [&png, &gif, &svg] {
        assert!(
            std::fs::metadata(p).unwrap().len() > 1000,
            "{}",
            p.display()
        );
    }
    let frames = image::codecs::gif::GifDecoder::new(std::fs::File::open(&gif).unwrap()).unwrap();
    use image::AnimationDecoder;
    assert_eq!(frames.into_frames().count(), 5);
    for (code, want) in [
        ("hockey_target().rollout([2, 0.75, 0.5], [1, 2])", "15 entries"),
        ("hockey_target().rollout([9, 0.75, 0.5], hockey_target().demo_theta())", "outside"),
        ("hockey_target(#{ frction: 0.1 })", "accepted options"),
        ("hockey_target(#{ friction: -1 })", "positive"),
        ("let t = hockey_target(); let th = t.demo_theta(); th[0] = 0.0 / 0.0; t.rollout([2, 0.75, 0.5], th)", "finite"),
        ("tetherball().initial_policy(#{ std: -1 })", "positive"),
        ("hockey_target().render(#{ reward: 1 }, \"x.png\")", "outcome map"),
        ("let q = hockey_sequential(); q.play(q.initial_policy(), #{ seed: 1 })", "per-step policy"),
    ] {
        let e = rt.eval(code).unwrap_err();
        assert!(e.message.contains(want), "{code}: {}", e.message);
        assert!(!e.message.contains("internal error"), "{code}: {}", e.message);
    }
}
