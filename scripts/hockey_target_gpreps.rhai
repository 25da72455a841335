// Robot hockey, target shooting, learned four ways (Kupcsik et al.; tasks.md
// "Robot hockey: target shooting"): GPREPS (GP models of the strike, the
// free slide and the puck contact, composed with the known geometry), GP
// direct (one GP from [s, θ] to the return), model-free REPS and CrKR, each
// from the demonstrated strike. One picture has every learner's curve
// against real interactions on a log axis; the script prints each learner's
// final mean displacement error |d_T − d*| and the interactions it used,
// draws the predicted against the simulated target-puck displacement of a
// task model fitted to 20 rollouts, and the scene of a learned strike for
// two contexts.
//
// Paper (AIJ 2017): GPREPS learned within ~120 interactions, with a
// displacement error of at most 5 cm after 100; REPS needed ~10 000; CrKR
// did worse than REPS; GP direct converged fast to a poor policy.
//
// Measured here (full mode, release build, 2 cores, 14 min 3 s for the
// whole script, commit 34d1fe9: heading-frame model, linear means, ε = 0.5,
// 30 inducing points): final mean displacement error over 20 fixed
// contexts, 3 trials — GPREPS 0.066 m after 119 interactions, GP direct
// 0.469 m after 119, REPS 0.23 m after 10 000, CrKR 0.469 m after 10 000
// (the demonstrated strike: 0.474 m). The ordering is the paper's;
// GPREPS's error is close to, not at, its 5 cm. At commit a7ebb06 (9 min
// 41 s) the same run gave GPREPS 0.105 m, GP direct 0.534 m and the same
// REPS and CrKR figures. The full-mode run before that (commit
// 4d95c4a, world-frame model, ε = 1, 80 inducing points, 27 min) gave
// GPREPS 0.129 m, GP direct 0.49 m and the same REPS and CrKR figures.
//
// With the heading-frame model (commit ded8236), GPREPS alone, one trial
// per seed with this script's settings, the same 20 contexts: seed 7 0.148 m,
// seed 8 0.514 m, seed 9 0.027 m. The trials differ more than the models
// do: the old model gave 0.12 m (seed 7) and 0.375 m (seed 8). The failed
// trial overshoots (d_T up to 1.95 m for d* = 0.96 m) while its model rates
// the policy 0.12 better than the simulator does (virtual return −0.47,
// real −0.595): the learner moved to where its model was wrong. With
// ε = 0.5 the same three seeds give 0.052, 0.107 and 0.059 m (mean 0.073 m
// against 0.230 m at ε = 1; the policy entropy ends at −70 instead of −100),
// so GPREPS runs here with ε = 0.5.
//
// The slide stage's GP is sparse (FITC with 30 inducing points) above 300
// points, and its hyper-parameters are fitted on 300 of the slide steps;
// every refit starts from the previous update's (gpreps's warm_start). The
// slide and contact stages have a linear prior mean (their physics is
// linear in the incoming speed; gpreps's `mean: "stages"`). 30 inducing
// points are plenty for the slide's one input (speed): a model fitted to
// 100 strikes of a learned policy predicted d_T on 20 greedy strikes to the
// same 5.4 cm with 15, 30 or 80, and one update costs 2.2 s instead of
// 8.0 s (criterion, benches/learn.rs). GPREPS alone, one trial per seed
// (seeds 7–12, ε = 0.5, this script's other settings), mean displacement
// error on the 20 contexts: linear mean and 30 inducing points 0.115,
// 0.211, 0.037, 0.080, 0.097, 0.028 m (mean 0.095 m, 96–202 s per trial);
// constant mean and 80 inducing points 0.052, 0.107, 0.059, 0.078, 0.211,
// 0.074 m (mean 0.097 m, 185–515 s per trial). The paired differences
// average −0.002 m and spread by ±0.08 m: the settings learn alike, and
// the first is 2–4 times faster. Seeds 13–16 with the first (commit
// a7ebb06): 0.155, 0.115, 0.180, 0.138 m; over all ten seeds the mean is
// 0.116 m and the median 0.115 m. ε = 1 with the same settings on seeds
// 7–11: 0.130, 0.427, 0.071, 0.150, 0.109 m (mean 0.177 m), worse than
// ε = 0.5 on all five. Seeds 8 and 15 overshoot the far targets (d_T
// 1.0–1.36 m for d* of 0.75–0.96 m) and their real return stops improving
// from about update 40 on, while the model agrees with the simulator there
// (seed 15: virtual −0.289, real −0.295): the learner stalls, the model is
// not misleading it. Seed 13 misses the target puck at 4 contexts at the
// edge of the context range.
//
// At commit 577826a the stall looked like the policy search's, not the
// model's (the perfect-model run below says otherwise). A model fitted to
// 120 strikes of seed 8's final policy (a common_noise run) predicts d_T
// at its 20 greedy strikes to 1.2 cm (mean |error|; bias
// −0.4 cm), while the policy overshoots: d_T ≈ 1.45 d* − 0.1. Scaling the
// policy's gain on d* by 0.7 (about d* = 0.3) improves the simulated return
// from −0.263 to −0.186 and the error from 0.198 to 0.092 m (seeds 10 and
// 11: 0.133 → 0.092, 0.205 → 0.106 m), a direction a linear policy has and
// REPS does not take. Neither removing the sampling noise of the virtual
// returns (gpreps's `common_noise`, seeds 7–16: 0.151, 0.198, 0.066,
// 0.133, 0.205, 0.028, 0.054, 0.068, 0.096, 0.084 m, mean 0.108 m; the
// default at this commit on seeds 7–12: 0.174, 0.244, 0.026, 0.027,
// 0.107, 0.018 m, and with seeds 13–16 above a mean of 0.118 m) nor
// richer value-function features (with common_noise: quadratic on seeds
// 8, 15, 7: 0.282, 0.059, 0.070 m; 27 RBFs on seed 8: 0.199 m) removed it.
// The policy's search distribution has collapsed: the mean shift of the
// 0.7 scaling at d* = 0.8 is 78 Mahalanobis units of seed 8's final Σ,
// and one update moves the mean by about one.
//
// With the GP fit's projected L-BFGS (commit 01de1b8: bounds kept by
// projection instead of a quadratic wall, about half the likelihood
// evaluations) the default settings on seeds 7–12 end at 0.073, 0.210,
// 0.022, 0.034, 0.187, 0.027 m (mean 0.092 m) against 0.174, 0.244, 0.026,
// 0.027, 0.107, 0.018 m (mean 0.099 m) at the commit before: paired
// −0.007 ± 0.060 m, no effect on the final error either way.
//
// With the GP's one-point prediction in SIMD lanes and its strided dense
// kernels (commits c611de9–2b38ecb: the same models, their numbers changed
// by rounding only; an update at L = 20 1.2–1.8 s instead of 2.8–3.2 s)
// seeds 7–12 end at 0.080, 0.281, 0.029, 0.057, 0.092, 0.024 m (mean
// 0.094 m; paired against the line above +0.002 ± 0.054 m), 83–247 s per
// trial of 100 updates.
//
// Bounding the policy's entropy loss per update (gpreps's `entropy_loss`,
// MORE's remedy for a collapsing search distribution; commit 74afec6)
// does not remove the stall. Seeds 7–12, this script's settings:
// γ = 0.3 nats (binding at every update; the entropy ends at −54 instead
// of −68 to −73) 0.027, 0.289, 0.027, 0.084, 0.209, 0.029 m (mean
// 0.111 m, paired +0.017 ± 0.056 m against the line above); γ = 0.15
// (entropy −40) 0.024, 0.230, 0.269, 0.062, 0.140, 0.127 m (mean 0.142 m,
// paired +0.048 ± 0.112 m). Seed 8 still stalls at 0.23–0.29 m with its
// search distribution kept wide, and its virtual return stays at −0.4 to
// −0.6 from update 20 on: the collapse is not what holds it. The default
// stays unbounded.
//
// GPREPS's update with a perfect model, that is, REPS (ε = 0.5) on 500
// simulated rollouts per update from the same start, 100 updates, 3 trials
// (seed 7; 20 min), ends at 0.015, 0.015 and 0.012 m on the same 20
// contexts, with the entropy at −70 as in GPREPS's trials. So the update
// and the entropy it ends at are not what costs GPREPS its centimetres; the
// virtual returns are. At update 25 the perfect model's samples average
// −0.13, seed 9's virtual ones −0.15, seed 8's −0.40. And from seed 8's
// final GPREPS policy the same perfect-model REPS moves the error only from
// 0.281 to 0.266 m in 10 updates: what decides a trial happens early, while
// the model is built from 20–45 rollouts.
//
//   modpol run scripts/hockey_target_gpreps.rhai              full mode: 3 trials, 100 updates each
//   modpol run scripts/hockey_target_gpreps.rhai -- --quick   reduced mode (used by the tests)
//   ... -- --out=DIR                                          where the pictures go (default results/)

let quick = ARGS.contains("--quick");
let out = "results";
for a in ARGS {
    if a.starts_with("--out=") { out = a.sub_string(6); }
}
let trials = if quick { 1 } else { 3 };
let updates = if quick { 2 } else { 100 };
let virtual_samples = if quick { 20 } else { 500 };
let model_rollouts = if quick { 2 } else { 15 };
let reps_episodes = if quick { 5 } else { 100 };
let initial = if quick { 10 } else { 20 };
let eval_episodes = if quick { 3 } else { 20 };

let task = hockey_target();
let start = task.initial_policy(#{ std: 0.05 });
let gp = #{ sparse_above: 300, inducing: 30, hyper_subset: 300 };

let learners = [
    ["GPREPS", gpreps(#{ epsilon: 0.5, initial_rollouts: initial, virtual_samples: virtual_samples, model_rollouts: model_rollouts,
                          sparse_above: gp.sparse_above, inducing: gp.inducing, hyper_subset: gp.hyper_subset }), 0],
    ["GP direct", gp_direct(#{ initial_rollouts: initial, virtual_samples: virtual_samples,
                                sparse_above: gp.sparse_above, inducing: gp.inducing }), 0],
    ["REPS", reps(#{ epsilon: 1.0 }), reps_episodes],
    ["CrKR", crkr(), reps_episodes],
];
let curves = [];
let finals = [];
for l in learners {
    let o = #{ iterations: updates, trials: trials, seed: 7, eval_episodes: eval_episodes, label: l[0] };
    if l[2] > 0 { o.episodes = l[2]; }
    let run = learn(task, start, l[1], o);
    curves.push(run.curve);
    // The final greedy strikes' mean displacement error over fixed contexts.
    let err = 0.0;
    let n = 0;
    for p in run.policies {
        for k in 0..eval_episodes {
            let s = task.sample_context(#{ seed: 100 + k });
            err += task.rollout(s, p.mean(s)).displacement_error;
            n += 1;
        }
    }
    let x = run.curve.x;
    print(`${l[0]}: ${x[x.len() - 1].to_int()} real interactions, final return ${fmt(run.curve.mean[x.len() - 1], 4)}, mean displacement error ${fmt(err / n, 3)} m`);
    finals.push([l[0], run.policy]);
}
plot_curves(curves, `${out}/hockey_target_gpreps_curves.png`,
            #{ title: "Hockey target shooting", xlabel: "real interactions", ylabel: "return", log_x: true });

// The task model against the simulator: fitted to 20 rollouts of the
// initial policy, then asked for 20 new (s, θ).
let ss = []; let ths = [];
for i in 0..20 { let s = task.sample_context(#{ seed: 200 + i }); ss.push(s); ths.push(start.sample(s)); }
let m = task.model(#{ contexts: ss, params: ths, seed: 1, sparse_above: gp.sparse_above, inducing: gp.inducing });
let pts = [];
let gap = 0.0;
let checks = if quick { 4 } else { 20 };
for j in 0..checks {
    let s = task.sample_context(#{ seed: 300 + j });
    let th = start.sample(s);
    let pr = m.predict(s, th, #{ samples: 10, seed: j });
    let o = task.rollout(s, th);
    pts.push([o.target_displacement, pr.terms.target_displacement]);
    gap += abs(pr.reward - o.reward);
}
print(`task model from ${m.rollouts()} rollouts (${m.stages().map(|x| x.name + " " + x.points)}): mean |predicted − simulated| return ${fmt(gap / checks, 3)} over ${checks} new strikes`);
plot_points([pts], `${out}/hockey_target_model.png`,
            #{ labels: ["20-rollout model"], xlabel: "simulated target displacement d_T (m)", ylabel: "predicted d_T (m)" });

// The scene of GPREPS's learned strike for two contexts.
let p = finals[0][1];
for s in [[1.8, 0.6, 0.3], [2.3, 0.9, 0.8]] {
    task.render(task.rollout(s, p.mean(s)), `${out}/hockey_target_gpreps_b${s[0]}_${s[1]}.png`);
}
print(`figures written to ${out}/`);
