// Policy search on the benchmark tasks: contextual REPS against the baselines
// CrKR, reward-weighted regression and CMA-ES, with learning curves (mean ± std
// of the mean action's expected return over trials, against real interactions).
//
//   modpol run scripts/reps_benchmark.rhai                 full comparison (a few minutes)
//   modpol run scripts/reps_benchmark.rhai -- --quick      reduced mode (seconds; used by the tests)
//   ... -- --out=DIR                                       where the figures go (default results/)
//
// Every task has a known optimum of 0, so the curves show how close each learner gets.

let quick = ARGS.contains("--quick");
let out = "results";
for a in ARGS {
    if a.starts_with("--out=") { out = a.sub_string(6); }
}
let trials = if quick { 1 } else { 5 };
let scale = if quick { 0.05 } else { 1.0 };

// Runs one learner with a budget of real interactions and returns its curve.
fn run(task, policy, learner, episodes, budget, trials, label) {
    let iterations = (budget / episodes).to_int();
    if iterations < 1 { iterations = 1; }
    let r = learn(task, policy, learner, #{ iterations: iterations, episodes: episodes,
                                          trials: trials, seed: 7, eval_episodes: 30, label: label });
    let c = r.curve;
    print(`  ${label}: ${fmt(c.mean[0], 4)} -> ${fmt(c.mean[c.len() - 1], 4)} after ${c.x[c.len() - 1].to_int()} interactions`);
    c
}

// 1. Contextual quadratic: 3-D context, 10-D θ, optimal θ linear in s.
let t = contextual_quadratic(#{ context_dim: 3, param_dim: 10, seed: 1 });
let lin = linear_gaussian(#{ mean: zeros(10), std: 1.0, context_dim: 3, features: "linear" });
let flat = linear_gaussian(#{ mean: zeros(10), std: 1.0, context_dim: 3, features: "constant" });
let budget = 6000.0 * scale;
print("contextual quadratic (3-D context, 10-D θ):");
let curves = [
    run(t, lin, reps(#{ epsilon: 0.5 }), 200, budget, trials, "REPS ε = 0.5"),
    run(t, lin, rwr(#{ temperature: 0.5 }), 200, budget, trials, "RWR"),
    run(t, lin, crkr(#{ lambda: 1.0, bandwidth: 1.0 }), 20, budget / 5.0, trials, "CrKR"),
    run(t, flat, cmaes(#{ sigma: 1.0 }), 10, budget, trials, "CMA-ES (constant θ)"),
];
plot_curves(curves, out + "/reps_benchmark_quadratic.png",
            #{ title: "Contextual quadratic", xlabel: "interactions", ylabel: "expected return" });

// 2. Non-linear optimum θ*(s) with a sine term: no linear-Gaussian policy reaches 0
//    (neither linear nor quadratic features capture it; the gap to 0 is the price).
if !quick {
    let t = contextual_nonlinear(#{ context_dim: 2, param_dim: 5, seed: 2 });
    let lin = linear_gaussian(#{ mean: zeros(5), std: 1.0, context_dim: 2, features: "linear" });
    let quad = linear_gaussian(#{ mean: zeros(5), std: 1.0, context_dim: 2, features: "quadratic" });
    print("contextual non-linear (2-D context, 5-D θ):");
    let curves = [
        run(t, lin, reps(#{ epsilon: 0.5 }), 200, 6000.0, trials, "REPS linear φ"),
        run(t, quad, reps(#{ epsilon: 0.5 }), 200, 6000.0, trials, "REPS quadratic φ"),
        run(t, lin, crkr(), 20, 1200.0, trials, "CrKR"),
        run(t, lin, rwr(), 200, 6000.0, trials, "RWR"),
    ];
    plot_curves(curves, out + "/reps_benchmark_nonlinear.png",
                #{ title: "Contextual non-linear", xlabel: "interactions", ylabel: "expected return" });
}

// 3. Non-contextual 20-D sphere.
let s = sphere(#{ dim: 20, seed: 4 });
let p = linear_gaussian(#{ mean: zeros(20), std: 0.5 });
let budget = 9000.0 * scale;
print("sphere (20-D):");
let curves = [
    run(s, p, reps(#{ epsilon: 1.0, shrink: 0.5 }), 150, budget, trials, "REPS ε = 1"),
    run(s, p, rwr(#{ shrink: 0.5 }), 150, budget, trials, "RWR"),
    run(s, p, cmaes(#{ sigma: 0.5 }), 12, budget, trials, "CMA-ES"),
    run(s, p, crkr(), 20, budget / 5.0, trials, "CrKR"),
];
plot_curves(curves, out + "/reps_benchmark_sphere.png",
            #{ title: "Sphere, 20-D", xlabel: "interactions", ylabel: "expected return" });
print(`figures written to ${out}/`);
