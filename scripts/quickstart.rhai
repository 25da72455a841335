// Quickstart: the two halves of modpol in one page.
//
//   modpol run scripts/quickstart.rhai            (under a second)
//   modpol run scripts/quickstart.rhai --quick    (seconds; what the tests run)
//
// 1. Policy search: contextual REPS learns θ(s) = a + A s on a benchmark task
//    whose optimum is known, and we draw its learning curve.
// 2. Movement primitives: a ProMP is fitted to noisy demonstrations and
//    conditioned to pass through a via-point; we draw the distribution.
// Pictures go to out/ (or --out=DIR).

let quick = ARGS.contains("--quick");
let out = "out";
for a in ARGS { if a.starts_with("--out=") { out = a.sub_string(6); } }
seed(1);

// ---- 1. Contextual REPS on a quadratic task (2-D context, 5-D θ) ----------
let task = contextual_quadratic(#{ context_dim: 2, param_dim: 5, seed: 3 });
let policy = linear_gaussian(#{ mean: zeros(5), std: 1.0, context_dim: 2, features: "linear" });
let curves = [];
for eps in [0.5, 1.0] {
    let run = learn(task, policy, reps(#{ epsilon: eps }), #{
        iterations: if quick { 8 } else { 40 },
        episodes: 100,
        trials: if quick { 1 } else { 3 },
        seed: 11,
        label: `REPS ε = ${eps}`,
    });
    let c = run.curve;
    let last = c.len() - 1;
    // fmt(x, n): x with n significant digits; counts print as integers.
    print(`REPS ε = ${eps}: expected return ${fmt(c.mean[0], 4)} -> ${fmt(c.mean[last], 4)} after ${c.x[last].to_int()} episodes (optimum ${fmt(task.optimal_return(), 4)})`);
    let s = run.stats[run.stats.len() - 1];
    print(`    last update: η = ${fmt(s.eta, 4)}, KL = ${fmt(s.kl, 7)} (bound ${fmt(eps, 7)})`);
    curves.push(c);
}
plot_curves(curves, out + "/quickstart.png",
            #{ title: "Contextual REPS on a quadratic task", xlabel: "episodes", ylabel: "expected return" });
print(`wrote ${out}/quickstart.png`);

// ---- 2. A ProMP through a via-point --------------------------------------
// Ten noisy demonstrations of a 2-DOF reaching movement.
let demos = [];
for k in 0..10 {
    let times = [];
    let rows = [];
    let amp = 1.0 + 0.2 * randn();
    let shift = 0.1 * randn();
    for i in 0..=100 {
        let t = i / 100.0;
        times.push(t);
        rows.push([amp * (3.0 * t).sin() + shift, 0.5 * amp * t * t - shift]);
    }
    demos.push(trajectory(times, rows));
}
let p = promp_fit(demos, #{ basis: 10 });
let q = p.condition(0.6, [1.5, 0.0], 1e-4);
print(`ProMP: std at t = 0.6 before ${fmt(p.std(0.6), 4)}, after conditioning ${fmt(q.std(0.6), 4)}`);
print(`       mean at t = 0.6 after conditioning ${fmt(q.mean(0.6), 4)} (asked for [1.5, 0.0])`);
plot_promp([p, q], out + "/quickstart_promp.png",
           #{ labels: ["demonstrations", "through a via-point"], via_points: [#{ t: 0.6, pos: [1.5, 0.0] }] });
print(`wrote ${out}/quickstart_promp.png`);
