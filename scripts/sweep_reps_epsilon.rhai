// A parameter sweep: contextual REPS with KL bound ε ∈ {0.25, 0.5, 1, 2}, five
// repetitions each, on the contextual quadratic benchmark (3-D context, 10-D θ),
// plotted as mean ± std over the repetitions per ε.
//
//   modpol run scripts/sweep_reps_epsilon.rhai                    the full sweep (under a second: the benchmark is cheap)
//   modpol run scripts/sweep_reps_epsilon.rhai -- --quick         reduced mode (seconds; used by the tests)
//   ... -- --out=DIR                                              where the store and figure go (default results/)
//   modpol run scripts/sweep_reps_epsilon.rhai --shard 1/4        a quarter of the runs (the others by 0/4, 2/4, 3/4)
//   modpol submit scripts/sweep_reps_epsilon.rhai --array 4 -- --out=results   the same on SLURM
//
// Every run's result is stored in DIR/sweep_reps_epsilon/<config-hash>/<rep>.json;
// a rerun skips the runs that are there, so an interrupted sweep resumes.

let quick = ARGS.contains("--quick");
let out = "results";
for a in ARGS {
    if a.starts_with("--out=") { out = a.sub_string(6); }
}
// Quick mode is a different sweep (fewer iterations), so it has its own store.
let store = out + (if quick { "/sweep_reps_epsilon_quick" } else { "/sweep_reps_epsilon" });
let iterations = if quick { 4 } else { 30 };
let episodes = if quick { 40 } else { 200 };

let task = contextual_quadratic(#{ context_dim: 3, param_dim: 10, seed: 1 });
let policy = linear_gaussian(#{ mean: zeros(10), std: 1.0, context_dim: 3, features: "linear" });

let res = sweep(#{
    name: if quick { "sweep_reps_epsilon_quick" } else { "sweep_reps_epsilon" },
    grid: #{ epsilon: [0.25, 0.5, 1.0, 2.0] },
    repetitions: 5,
    seed: 18,
    out: store,
}, |cfg, seed| {
    // One learning trial per repetition: the repetitions are the trials.
    learn(task, policy, reps(#{ epsilon: cfg.epsilon }),
          #{ iterations: iterations, episodes: episodes, trials: 1, seed: seed,
             eval_episodes: 30, label: `ε = ${cfg.epsilon}` })
});

let curves = [];
for g in res.configs {
    let c = g.curve;
    print(`  ${g.label}: final return ${fmt(g.final_return, 4)} ± ${fmt(g.final_std, 3)} over ${g.reps} repetitions`);
    curves.push(curve(#{ label: `REPS ε = ${g.config.epsilon}`, x: c.x, mean: c.mean, std: c.std }));
}
plot_curves(curves, out + "/sweep_reps_epsilon.png",
            #{ title: "REPS on the contextual quadratic: ε sweep, mean ± std over 5 seeds",
               xlabel: "interactions", ylabel: "expected return" });
print(`${res.runs.len()} runs in ${store}; figure written to ${out}/sweep_reps_epsilon.png`);
