//! Sequencing in scripts (issue 16, part 5): `sequence` of DMPs continuous in
//! position and velocity at the joint, its θ over the parts, and `handover`
//! from one ProMP to another, checked against what `blend`'s product of the
//! marginals guarantees; the shipped script as a user runs it.

use modpol::math::{Matrix, Vector};
use modpol::primitives::dmp::Dmp;
use modpol::primitives::movement::{Movement, State, TimeGrid};
use modpol::primitives::promp::ProMp;
use modpol::primitives::trajdist::TrajDist;
use modpol::primitives::trajectory::Trajectory;
use modpol::Runtime;
use std::path::Path;
use std::process::Command;

mod common;

/// One demonstration over [0, 2] s cut at t = 1 into two strokes: y₀ = 1 −
/// cos(πt/2), y₁ = t²(3 − t)/4, at rest at both ends and moving at the cut
/// (ẏ(1) = [π/2, 3/4]). `reach` (final velocity: it ends moving) imitates the
/// first stroke, `hit` (discrete) the second, which starts at reach's end
/// state, so the sequence is smooth when hit starts from that state.
const TWO_STROKES: &str = r#"
    fn stroke(from) {
        let ts = []; let ys = [];
        for i in 0..201 {
            let t = from + i / 200.0;
            ts.push(t - from);
            ys.push([1.0 - cos(PI() * t / 2.0), t * t * (3.0 - t) / 4.0]);
        }
        trajectory(ts, ys)
    }
    let reach = dmp_fit(stroke(0.0), #{ kind: "final_velocity", basis: 20 });
    let hit = dmp_fit(stroke(1.0), #{ kind: "discrete", basis: 20 });
    let s = sequence([reach, hit], #{ names: ["reach", "hit"] });
"#;

const H: f64 = 0.002;

fn script_err(rt: &mut Runtime, src: &str) -> String {
    match rt.eval(src) {
        Ok(v) => panic!("expected an error from `{src}`, got {v:?}"),
        Err(e) => e.message,
    }
}

/// max_j |a_j|.
fn amax(v: &Vector) -> f64 {
    v.amax()
}

/// The largest per-step change of `x` (rows = times) over the steps for
/// which `keep(k)` holds, step k going from row k to row k + 1.
fn largest_step(x: &Matrix, keep: impl Fn(usize) -> bool) -> f64 {
    (0..x.nrows() - 1)
        .filter(|&k| keep(k))
        .map(|k| amax(&(x.row(k + 1) - x.row(k)).transpose()))
        .fold(0.0, f64::max)
}

/// The continuity criterion at the joint row k: the two steps next to the
/// joint change position and velocity by no more than the largest step
/// elsewhere does. (The joint state is shared by both parts, so a
/// discontinuity shows up as the first step of the second part.)
/// Returns (joint step, largest elsewhere) for positions, then velocities.
fn joint_steps(tr: &Trajectory, k: usize) -> [(f64, f64); 2] {
    let (p, v) = (tr.positions().clone(), tr.velocities());
    let near = |k2: usize| k2 + 1 == k || k2 == k;
    [
        (largest_step(&p, near), largest_step(&p, |i| !near(i))),
        (largest_step(&v, near), largest_step(&v, |i| !near(i))),
    ]
}

#[test]
fn a_sequence_of_two_dmps_is_continuous_at_the_joint_and_hit_starts_where_reach_ended() {
    let mut rt = Runtime::new();
    let _ = rt.eval(TWO_STROKES).unwrap();
    let tr: Trajectory = rt.eval("s.rollout(#{ dt: 0.002 })").unwrap().cast();
    let reach: Dmp = rt.eval("reach").unwrap().cast();
    let hit: Dmp = rt.eval("hit").unwrap().cast();
    assert_eq!(rt.eval("s.dof()").unwrap().as_int().unwrap(), 2);
    assert!((rt.eval("s.duration()").unwrap().as_float().unwrap() - 2.0).abs() < 1e-12);
    // 1 s of each part at 2 ms, the joint sample kept once.
    assert_eq!(tr.len(), 1001);
    let k = 500;
    assert!((tr.times()[k] - 1.0).abs() < 1e-12);

    // Part 1 is reach from its start at rest; part 2 is hit started from the
    // state (position and velocity) in which part 1 ended, exactly.
    let start = State::rest(reach.start().clone());
    let first = Movement::rollout(&reach, &start, &TimeGrid::step(H)).unwrap();
    let (p, v) = (tr.positions(), tr.velocities());
    let end = first.len() - 1;
    let joint = State {
        position: first.positions().row(end).transpose(),
        velocity: first.velocities().row(end).transpose(),
    };
    let mut worst: f64 = 0.0;
    for i in 0..=k {
        worst = worst
            .max(amax(&(p.row(i) - first.positions().row(i)).transpose()))
            .max(amax(&(v.row(i) - first.velocities().row(i)).transpose()));
    }
    let second = Movement::rollout(&hit, &joint, &TimeGrid::step(H)).unwrap();
    assert_eq!(second.len(), 501);
    for i in 0..second.len() {
        worst = worst
            .max(amax(
                &(p.row(k + i) - second.positions().row(i)).transpose(),
            ))
            .max(amax(
                &(v.row(k + i) - second.velocities().row(i)).transpose(),
            ));
    }
    assert!(
        worst < 1e-12,
        "the parts deviate from reach, then hit from reach's end state, by {worst:e}"
    );
    let vk = v.row(k).transpose();
    assert!(amax(&vk) > 1.0, "reach should end moving, v = {vk}");

    // Continuity on the integration grid: the steps next to the joint change
    // position and velocity no more than the largest step elsewhere.
    let [(dy, dy_else), (dv, dv_else)] = joint_steps(&tr, k);
    println!(
        "joint: |Δy| {dy:.3e} (largest elsewhere {dy_else:.3e}), |Δv| {dv:.3e} (largest elsewhere {dv_else:.3e})"
    );
    assert!(
        dy <= dy_else,
        "position step at the joint {dy:e} > {dy_else:e}"
    );
    assert!(
        dv <= dv_else,
        "velocity step at the joint {dv:e} > {dv_else:e}"
    );
    // The criterion can fail: hit restarted at rest at the joint (what a
    // sequence that passed on only the position would do) jumps in velocity
    // by |v_k| at once, far more than any step.
    let at_rest = Movement::rollout(
        &hit,
        &State::rest(joint.position.clone()),
        &TimeGrid::step(H),
    )
    .unwrap();
    let jump = amax(&(at_rest.velocities().row(1) - v.row(k)).transpose());
    assert!(
        jump > 20.0 * dv_else,
        "a restart at rest changes v by {jump:e} in one step, the sequence at most {dv_else:e}"
    );
}

#[test]
fn sequence_theta_round_trips_and_the_second_goal_moves_only_the_second_part() {
    let mut rt = Runtime::new();
    let _ = rt.eval(TWO_STROKES).unwrap();
    let names: Vec<String> = rt
        .eval("s.param_names()")
        .unwrap()
        .into_typed_array::<String>()
        .unwrap();
    let want = [
        "reach.goal[0]",
        "reach.goal[1]",
        "reach.goal_vel[0]",
        "reach.goal_vel[1]",
        "reach.tau",
        "hit.goal[0]",
        "hit.goal[1]",
        "hit.tau",
    ];
    assert_eq!(names, want);
    let th: Vector = rt.eval("s.params()").unwrap().cast();
    let reach: Dmp = rt.eval("reach").unwrap().cast();
    let hit: Dmp = rt.eval("hit").unwrap().cast();
    // θ is the parts' own θ one after the other.
    let mut joined = rt_params(&reach).as_slice().to_vec();
    joined.extend(rt_params(&hit).iter());
    assert_eq!(th.as_slice(), joined.as_slice());
    // with_params(params()) gives the same θ and the same rollout, bit for bit.
    let same = rt
        .eval("let t = s.with_params(s.params()); [t.params() == s.params(), t.rollout(#{ dt: 0.002 }).positions() == s.rollout(#{ dt: 0.002 }).positions()]")
        .unwrap()
        .into_typed_array::<bool>()
        .unwrap();
    assert_eq!(same, [true, true]);

    // hit.goal moved by [0.3, -0.2]: rows up to the joint unchanged bit for
    // bit, the rest is hit with that goal started from the joint state.
    let base: Trajectory = rt.eval("s.rollout(#{ dt: 0.002 })").unwrap().cast();
    let moved: Trajectory = rt
        .eval("let th = s.params(); th[5] += 0.3; th[6] -= 0.2; s.with_params(th).rollout(#{ dt: 0.002 })")
        .unwrap()
        .cast();
    let k = 500;
    assert_eq!(
        moved.positions().rows(0, k + 1),
        base.positions().rows(0, k + 1)
    );
    assert_eq!(
        moved.velocities().rows(0, k + 1),
        base.velocities().rows(0, k + 1)
    );
    let goal = hit.goal() + Vector::from_vec(vec![0.3, -0.2]);
    // The goal enters through θ, as a learner sets it.
    let sel = modpol::script::dmp::DEFAULT_SELECT.to_vec();
    let hit2 = hit
        .with_params(&Vector::from_vec(vec![goal[0], goal[1], hit.tau()]), &sel)
        .unwrap();
    let joint = State {
        position: base.positions().row(k).transpose(),
        velocity: base.velocities().row(k).transpose(),
    };
    let second = Movement::rollout(&hit2, &joint, &TimeGrid::step(H)).unwrap();
    let dev = (moved.positions().rows(k, 501) - second.positions()).amax();
    assert!(dev < 1e-12, "the second part deviates by {dev:e}");
    let end = moved.positions().row(1000).transpose();
    let before = base.positions().row(1000).transpose();
    assert!(
        (&end - &before - Vector::from_vec(vec![0.3, -0.2])).amax() < 0.05,
        "the end moved by {} for a goal moved by [0.3, -0.2]",
        &end - &before
    );
    // A θ of the wrong length says the layout.
    let e = script_err(&mut rt, "s.with_params([1.0, 2.0])");
    assert!(
        e.contains("8 entries") && e.contains("reach: 5, hit: 3"),
        "{e}"
    );
    // DOF names replace the indices; a nested sequence prefixes once more.
    let n: Vec<String> = rt
        .eval(r#"sequence([s, hit], #{ names: ["both", "again"], dof_names: ["j1", "j2"] }).param_names()"#)
        .unwrap()
        .into_typed_array::<String>()
        .unwrap();
    assert_eq!(n[0], "both.reach.goal[j1]");
    assert_eq!(n[8], "again.goal[j1]");
    assert_eq!(n.len(), 11);
}

/// A DMP's default θ (goal, goal_vel for final_velocity, tau), as scripts see it.
fn rt_params(d: &Dmp) -> Vector {
    d.params(&modpol::script::dmp::DEFAULT_SELECT)
}

#[test]
fn sequence_errors_say_what_was_expected() {
    let mut rt = Runtime::new();
    let _ = rt.eval(TWO_STROKES).unwrap();
    let _ = rt
        .eval("let one = dmp_fit(trajectory([0.0, 0.5, 1.0], [[0.0], [0.5], [1.0]]));")
        .unwrap();
    let cases = [
        ("sequence([])", "at least one movement"),
        ("sequence(reach)", "must be an array of movements"),
        (
            "sequence([reach, one])",
            "needs 2 DOFs, but part `part1` has 1",
        ),
        (
            r#"sequence([reach, hit], #{ names: ["a", "a"] })"#,
            "distinct names, `a` appears twice",
        ),
        (
            r#"sequence([reach, hit], #{ names: ["a"] })"#,
            "one name per part: 2 parts but 1 names",
        ),
        (
            r#"sequence([reach, hit], #{ names: ["a.b", "c"] })"#,
            "without `.`",
        ),
        (
            "sequence([reach, hit], #{ nmes: 1 })",
            "accepted options are: names",
        ),
        (
            "sequence([reach, 3])",
            "parts[1] must be a movement (a DMP, a ProMP or a sequence), got i64",
        ),
        (r#"sequence([reach, hit], #{ select: ["speed"] })"#, "speed"),
        (
            r#"sequence([reach], #{ dof_names: ["a"] })"#,
            "2 DOF names, got 1",
        ),
        ("s.rollout(#{ dt: 0 })", "`dt` must be a positive"),
        ("s.rollout(#{ dt: 1e-300 })", "at most 10 million"),
        (
            "s.rollout(#{ start: [1.0] })",
            "one entry per degree of freedom (2)",
        ),
        (
            "s.rollout(#{ horizon: -1 })",
            "`horizon` must be a positive",
        ),
        ("s.part_duration(2)", "below the number of parts (2)"),
    ];
    for (src, want) in cases {
        let e = script_err(&mut rt, src);
        assert!(e.contains(want), "`{src}`: {e}");
        assert!(!e.contains("internal error"), "`{src}`: {e}");
    }
    // The horizon cuts the whole sequence; a start velocity enters part 1.
    let n = rt
        .eval("s.rollout(#{ dt: 0.01, horizon: 1.5 }).len()")
        .unwrap()
        .as_int()
        .unwrap();
    assert_eq!(n, 151);
    let printed = rt.eval("s.to_string()").unwrap().into_string().unwrap();
    assert!(printed.contains("2 parts [reach, hit]"), "{printed}");
}

// ---------------------------------------------------------------- handover ----

/// Two 1-DOF ProMPs over [0, 1] s with different means and spreads (random
/// offsets, slopes and bumps), and their hand-over at 0.5 s over 20 ms.
const TWO_PROMPS: &str = r#"
    seed(7);
    fn demos(base, spread) {
        let out = [];
        for j in 0..30 {
            let a = randn() * spread; let b = randn() * spread; let c = randn() * spread;
            let ts = []; let ys = [];
            for i in 0..101 {
                let t = i / 100.0;
                ts.push(t);
                ys.push([base.call(t) + a + b * t + c * sin(PI() * t)]);
            }
            out.push(trajectory(ts, ys));
        }
        out
    }
    let p = promp_fit(demos(|t| 0.5 * sin(PI() * t), 0.05), #{ basis: 8 });
    let q = promp_fit(demos(|t| 1.5 - t, 0.15), #{ basis: 8 });
    let h = handover([p, q], #{ at: 0.5, width: 0.02, steps: 200 });
"#;

/// Spectral norm of a small symmetric matrix.
fn norm2(m: &Matrix) -> f64 {
    m.clone().symmetric_eigen().eigenvalues.amax()
}

/// Well before `at` the hand-over is p, well after it q, within the bound that
/// σ's tail gives; at `at` it is the product of the two marginals with
/// activations 1/2 each.
///
/// With activations α_p + α_q = 1, blend's product of the state marginals
/// has Λ = α_p Λ_p + α_q Λ_q (Λ = Σ⁻¹) and Λ μ = α_p Λ_p μ_p + α_q Λ_q μ_q, so
/// μ − μ_p = α_q Λ⁻¹ Λ_q (μ_q − μ_p) and Σ − Σ_p = α_q Σ (Λ_p − Λ_q) Σ_p;
/// Λ ⪰ α_p Λ_p gives ‖Λ⁻¹‖ ≤ ‖Σ_p‖/α_p. For t ≤ at − 6 width, α_q ≤ σ(−6) =
/// 1/(1 + e⁶) = 2.47e-3 =: ε, hence
/// |μ − μ_p| ≤ ε/(1−ε) ‖Σ_p‖ ‖Λ_q‖ |μ_q − μ_p| and
/// ‖Σ − Σ_p‖ ≤ ε/(1−ε) ‖Σ_p‖² ‖Λ_p − Λ_q‖; after at + 6 width likewise with p
/// and q swapped.
#[test]
fn handover_is_p_before_at_q_after_it_and_the_half_product_at_it() {
    let mut rt = Runtime::new();
    let _ = rt.eval(TWO_PROMPS).unwrap();
    let p: ProMp = rt.eval("p").unwrap().cast();
    let q: ProMp = rt.eval("q").unwrap().cast();
    let h: TrajDist = rt.eval("h").unwrap().cast();
    let (at, width) = (0.5, 0.02);
    let eps = 1.0 / (1.0 + 6f64.exp());
    let factor = eps / (1.0 - eps);
    let times = h.times().to_vec();
    assert_eq!(times.len(), 201);
    // (max deviation / its bound) of the mean and the covariance, before and after.
    let mut ratio: [f64; 4] = [0.0; 4];
    let mut largest = [0.0f64; 4];
    let mut checked = [0usize; 2];
    for (k, &t) in times.iter().enumerate() {
        let (mp, sp) = p.state(t).unwrap();
        let (mq, sq) = q.state(t).unwrap();
        let (m, s) = (h.mean_at(k), h.cov_at(k));
        let (lp, lq) = (
            sp.clone().try_inverse().unwrap(),
            sq.clone().try_inverse().unwrap(),
        );
        let side = if t <= at - 6.0 * width {
            Some((0, &mp, &sp, &lq, &mq))
        } else if t >= at + 6.0 * width {
            Some((1, &mq, &sq, &lp, &mp))
        } else {
            None
        };
        let Some((i, m_own, s_own, l_other, m_other)) = side else {
            continue;
        };
        checked[i] += 1;
        let dm = (m - m_own).norm();
        let bound_m = factor * norm2(s_own) * norm2(l_other) * (m_other - m_own).norm();
        let ds = norm2(&(s - s_own));
        let bound_s = factor * norm2(s_own).powi(2) * norm2(&(&lp - &lq));
        // Rounding: the product's solves lose a few digits of the scale.
        let slack_m = 1e-12 * m_own.norm().max(1.0);
        let slack_s = 1e-12 * norm2(s_own);
        assert!(
            dm <= bound_m + slack_m,
            "t = {t}: |Δμ| {dm:e} > bound {bound_m:e}"
        );
        assert!(
            ds <= bound_s + slack_s,
            "t = {t}: ‖ΔΣ‖ {ds:e} > bound {bound_s:e}"
        );
        ratio[2 * i] = ratio[2 * i].max(dm / bound_m);
        ratio[2 * i + 1] = ratio[2 * i + 1].max(ds / bound_s);
        largest[2 * i] = largest[2 * i].max(dm);
        largest[2 * i + 1] = largest[2 * i + 1].max(ds / norm2(s_own));
    }
    assert_eq!(checked, [77, 77]);
    println!(
        "handover: before at, max |Δμ| {:.3e} (≤ {:.2} of its bound), max ‖ΔΣ‖/‖Σ_p‖ {:.3e} ({:.2} of its bound); after, {:.3e} ({:.2}), {:.3e} ({:.2})",
        largest[0], ratio[0], largest[1], ratio[1], largest[2], ratio[2], largest[3], ratio[3]
    );

    // At `at` (grid point 100): σ(0) = 1/2 for both, the closed form of the
    // product N(μ_p, 2Σ_p)·N(μ_q, 2Σ_q): Σ = 2 (Λ_p + Λ_q)⁻¹,
    // μ = (Λ_p + Λ_q)⁻¹ (Λ_p μ_p + Λ_q μ_q).
    assert_eq!(times[100], at);
    let (mp, sp) = p.state(at).unwrap();
    let (mq, sq) = q.state(at).unwrap();
    let (lp, lq) = (sp.try_inverse().unwrap(), sq.try_inverse().unwrap());
    let sum_inv = (&lp + &lq).try_inverse().unwrap();
    let m_want = &sum_inv * (&lp * &mp + &lq * &mq);
    let s_want = &sum_inv * 2.0;
    let (m, s) = (h.mean_at(100), h.cov_at(100));
    let (em, es) = (
        (m - &m_want).amax() / m_want.amax(),
        (s - &s_want).amax() / s_want.amax(),
    );
    println!("handover at `at`: relative deviation from the closed form: mean {em:.1e}, covariance {es:.1e}");
    assert!(em < 1e-10 && es < 1e-10, "mean {em:e}, covariance {es:e}");
    let (lo, hi) = (mp[0].min(mq[0]), mp[0].max(mq[0]));
    assert!(
        m[0] > lo && m[0] < hi && hi - lo > 0.1,
        "the position mean {} should lie strictly between p's {} and q's {}",
        m[0],
        mp[0],
        mq[0]
    );
    // The script's queries read the same distribution, and a controller follows it.
    let y: Vector = rt.eval("h.mean(0.5)").unwrap().cast();
    assert_eq!(y[0], m[0]);
    let n = rt
        .eval("h.controller().simulate(3, #{ seed: 1 }).len()")
        .unwrap()
        .as_int()
        .unwrap();
    assert_eq!(n, 3);
}

#[test]
fn handover_errors_say_what_was_expected() {
    let mut rt = Runtime::new();
    let _ = rt.eval(TWO_PROMPS).unwrap();
    let _ = rt.eval(
        "let two = promp_fit([trajectory([0.0, 0.5, 1.0], [[0.0, 1.0], [0.5, 0.5], [1.0, 0.0]]), trajectory([0.0, 0.5, 1.0], [[0.1, 1.0], [0.4, 0.6], [1.1, 0.1]])], #{ basis: 3 });",
    )
    .unwrap();
    let cases = [
        (
            "handover([p, q], #{ at: 1.5, width: 0.1 })",
            "within the movement [0, 1], got 1.5",
        ),
        (
            "handover([p, q], #{ at: -0.1, width: 0.1 })",
            "within the movement",
        ),
        (
            "handover([p, q], #{ at: 0.5, width: 0 })",
            "`width` must be a positive",
        ),
        (
            "handover([p, q], #{ at: 0.5, width: -1 })",
            "`width` must be a positive",
        ),
        ("handover([p, q], #{ width: 0.1 })", "`at`"),
        ("handover([p, q], #{ at: 0.5 })", "`width`"),
        (
            "handover([p], #{ at: 0.5, width: 0.1 })",
            "exactly two ProMPs [from, to], got 1",
        ),
        (
            "handover([p, q, p], #{ at: 0.5, width: 0.1 })",
            "exactly two ProMPs [from, to], got 3",
        ),
        (
            "handover([p, two], #{ at: 0.5, width: 0.1 })",
            "same DOFs: the first has 1, the second 2",
        ),
        (
            "handover([p, 3], #{ at: 0.5, width: 0.1 })",
            "handover: ProMPs[1] must be a ProMP",
        ),
        (
            "handover([p, q], #{ at: 0.5, width: 0.1, wdth: 1 })",
            "accepted options are: at, width",
        ),
        (
            "handover([p, q], #{ at: 0.5, width: 0.1, times: [0.0, 1.0], steps: 3 })",
            "handover: give either `times`",
        ),
        (
            "handover([p, q], #{ at: 0.05, width: 0.1, times: [0.1, 0.5] })",
            "within the movement [0.1, 0.5]",
        ),
    ];
    for (src, want) in cases {
        let e = script_err(&mut rt, src);
        assert!(e.contains(want), "`{src}`: {e}");
        assert!(!e.contains("internal error"), "`{src}`: {e}");
    }
}

// ------------------------------------------------------------------ the CLI ----

/// The shipped script as a user runs it (`modpol run … --quick --out=DIR`) and
/// checks it (`modpol check`): both succeed, the pictures are written, and the
/// joint and hand-over numbers it prints agree with the tests above.
#[test]
fn sequencing_script_runs_and_checks_clean() {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/sequencing.rhai");
    let o = Command::new(env!("CARGO_BIN_EXE_modpol"))
        .arg("check")
        .arg(&script)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "modpol check: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let run = common::run_script("sequencing.rhai");
    let out = &run.stdout;
    for f in ["sequencing_rollout.png", "sequencing_handover.png"] {
        let path = run.path().join(f);
        assert!(
            std::fs::metadata(&path)
                .map(|m| m.len() > 1000)
                .unwrap_or(false),
            "{f} missing or empty; printed:\n{out}"
        );
    }
    let line = |start: &str| {
        out.lines()
            .find(|l| l.starts_with(start))
            .unwrap_or_else(|| panic!("no line `{start}…` in\n{out}"))
            .to_string()
    };
    assert!(line("parameters:").contains("hit.goal[1]"), "{out}");
    let joint = line("joint:");
    assert!(joint.contains("continuous: true"), "{joint}");
    // The tight bounds are the test above's; here the printed deviations
    // only show that the script hands over (|μ_q − μ_p| is 0.3 to 1 there).
    let hand = line("handover: before");
    let within = |key: &str| -> f64 {
        let rest = &hand[hand.find(key).unwrap() + key.len()..];
        rest.split([' ', ',']).next().unwrap().parse().unwrap()
    };
    let (before, after) = (within("p within "), within("q within "));
    assert!(before < 0.02 && after < 0.02, "{hand}");
}
