// Adapting a movement primitive to a context (Kupcsik et al., Fig. 2): a
// linear-Gaussian upper-level policy π(w|s) = N(a + A s, Σ) over the 10
// forcing weights of a DMP learns, for a 1-D context s, the movement that
// passes through a via-point whose height depends on s. The DMP is fitted to
// one demonstration (a minimum-jerk reach from 0 to 1 in 1 s); the context
// s ~ U[-0.5, 0.5] asks the movement to be at height 0.5 + s at t = 0.5 s.
// The via-point height is linear in the weights (a DMP is linear in w), so
// a linear policy can be exact; REPS (ε = 1) learns it. The picture draws
// the policy's mean movement (no exploration noise) for 11 contexts,
// coloured by the context.
//
//   modpol run scripts/dmp_context_adaptation.rhai              60 iterations of 100 episodes
//   modpol run scripts/dmp_context_adaptation.rhai -- --quick   reduced mode (used by the tests)
//   ... -- --out=DIR                                            where the picture goes (default results/)

let quick = ARGS.contains("--quick");
let out = "results";
for a in ARGS {
    if a.starts_with("--out=") { out = a.sub_string(6); }
}
let iterations = if quick { 8 } else { 60 };

let ts = linspace(0.0, 1.0, 101).to_array();
let demo = trajectory(ts, ts.map(|t| [10.0 * t ** 3 - 15.0 * t ** 4 + 6.0 * t ** 5]));
let d = dmp_fit(demo, #{ basis: 10 });
let w0 = d.params(#{ select: "weights" });

// R(s, w) = −100 (y(0.5) − (0.5 + s))² − 1e-8 ‖w − w0‖²: hit the via-point,
// and among the weights that do, stay near the demonstration's.
let task = task(#{
    name: "dmp_via_point",
    context_dim: 1,
    param_dim: w0.len(),
    context: || [rand() - 0.5],
    reward: |s, w| {
        let y = d.with_params(w, #{ select: "weights" }).rollout().at(0.5)[0];
        -100.0 * (y - (0.5 + s[0])) ** 2 - 1e-8 * (w - w0).norm() ** 2
    }
});

let std = 0.2 * w0.norm() / sqrt(w0.len().to_float());
let p = linear_gaussian(#{ mean: w0, std: std, context_dim: 1, features: "linear" });
let run = learn(task, p, reps(#{ epsilon: 1.0 }),
                #{ iterations: iterations, episodes: 100, trials: 1, seed: 3, eval_episodes: 50 });
let learned = run.policy;

// The mean movement for 11 contexts, and how far each misses its via-point.
let contexts = linspace(-0.5, 0.5, 11).to_array();
let trajs = [];
let worst = 0.0;
for s in contexts {
    let tr = d.with_params(learned.mean([s]), #{ select: "weights" }).rollout();
    let miss = abs(tr.at(0.5)[0] - (0.5 + s));
    if miss > worst { worst = miss; }
    trajs.push(tr);
}
let r = run.curve.mean;
print(`mean return ${fmt(r[0], 4)} -> ${fmt(r[r.len() - 1], 4)} after ${run.curve.x[r.len() - 1]} episodes`);
print(`largest via-point miss over 11 contexts: ${fmt(worst, 3)}`);
plot_trajectories(trajs, `${out}/dmp_context_adaptation.png`,
                  #{ title: "A DMP adapted to the context: mean movements of the learned policy",
                     values: contexts, value_label: "context s (via-point height at t = 0.5 s: 0.5 + s)" });
print(`figure written to ${out}/dmp_context_adaptation.png`);
