// Robot hockey, the sequential game (Daniel et al. 2013; tasks.md): sequential
// REPS learns one strike policy per decision step (its context: where the
// target puck lies), against episodic REPS on the three strikes' joint goals
// stacked into one 21-D θ. Both start from the demonstrated strike with the
// same exploration. Zone 3 lies beyond one strike's reach (t.zones()).
//
//   modpol run scripts/hockey_sequential_reps.rhai               3 trials each
//   modpol run scripts/hockey_sequential_reps.rhai -- --quick    reduced mode (used by the tests)
//   ... -- --out=DIR                                             where the pictures go (default results/)

let quick = ARGS.contains("--quick");
let out = "results";
for a in ARGS {
    if a.starts_with("--out=") { out = a.sub_string(6); }
}

let task = hockey_sequential();
let z = task.zones();
print(`hockey_sequential: ${task.horizon()} strikes; zones from ${fmt(z.radii, 4)} m (${fmt(z.depth, 4)} m deep)`);

let trials = if quick { 1 } else { 3 };
let iterations = if quick { 2 } else { 30 };
let episodes = if quick { 8 } else { 60 };
let evals = if quick { 2 } else { 10 };
let std = 0.15;
let opts = #{ iterations: iterations, episodes: episodes, trials: trials, seed: 1, eval_episodes: evals };

// Sequential REPS: one linear-Gaussian per strike, copied from the initial one.
let step_policy = task.initial_step_policy(#{ std: std });
opts.label = "sequential REPS";
let seq = learn(task, step_policy, seq_reps(#{ epsilon: 1.0 }), opts);

// Episodic REPS: the three strikes' goals stacked, one θ per game.
opts.label = "episodic REPS (3 strikes stacked)";
let epi = learn(task, task.initial_policy(#{ std: std }), reps(#{ epsilon: 1.0 }), opts);

plot_curves([seq.curve, epi.curve], `${out}/hockey_sequential_reps.png`,
    #{ title: "hockey, three strikes", xlabel: "episodes (3 strikes each)", ylabel: "return of the mean policy" });

// The learned policies over the same games: final zone and return.
let games = if quick { 2 } else { 20 };
let summary = |name, zone_sum, zone3, ret| {
    print(`  ${name}: mean final reward (zone) ${fmt(zone_sum / games, 4)}, ${zone3} of ${games} games end in zone 3, mean return ${fmt(ret / games, 4)}`);
};
let zs = 0.0; let z3 = 0; let rs = 0.0;
let shown = ();
for g in 0..games {
    let game = play(task, seq.policy, #{ seed: 100 + g, greedy: true });
    zs += game.final_reward;
    if game.final_reward == 3.0 { z3 += 1; }
    rs += game.total;
    if shown == () || game.total > shown.total { shown = game; }
}
summary.call("sequential REPS", zs, z3, rs);
let zs = 0.0; let z3 = 0; let rs = 0.0;
for g in 0..games {
    let s = play(task, seq.policy, #{ seed: 100 + g, greedy: true }).contexts[0];
    let o = task.rollout(s, epi.policy.mean(s));
    zs += o.terms.zone;
    if o.terms.zone == 3.0 { z3 += 1; }
    rs += o.reward;
}
summary.call("episodic REPS", zs, z3, rs);

// The best learned game as one picture: the three strikes' θ stacked and
// rolled out from its start (the same physics, so the same game).
let stacked = [];
for th in shown.thetas { for i in 0..th.len() { stacked.push(th[i]); } }
let o = task.rollout(shown.contexts[0], stacked);
print(`  shown game: return ${fmt(o.reward, 4)}, zone ${o.zone}, the target puck ends at (${fmt(shown.contexts[3][0], 4)}, ${fmt(shown.contexts[3][1], 4)})`);
task.render(o, `${out}/hockey_sequential_reps_game.png`);
if !quick { task.animate(o, `${out}/hockey_sequential_reps_game.gif`); }
