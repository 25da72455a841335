// Robot hockey, the sequential game (Daniel et al. 2013; tasks.md): three strikes
// per game; after each strike the control puck returns to the robot and the
// target puck stays where it was pushed. Step reward: -(closest approach of the
// control puck to the target puck); final reward: the zone (1, 2, 3) the target
// puck ends in. This script plays games with the initial per-strike policy and
// rolls out the episodic view (the three strikes' θ stacked).
//
//   modpol run scripts/hockey_sequential.rhai               10 games
//   modpol run scripts/hockey_sequential.rhai -- --quick    reduced mode (used by the tests)
//   ... -- --out=DIR                                        where the pictures go (default results/)

let quick = ARGS.contains("--quick");
let out = "results";
for a in ARGS {
    if a.starts_with("--out=") { out = a.sub_string(6); }
}

let task = hockey_sequential();
let step_policy = task.initial_step_policy(#{ std: 0.03 });
print(`hockey_sequential: ${task.horizon()} strikes, ${task.param_dim()} stacked parameters`);
// Zone 3 lies beyond one strike's reach (a full strike carries the 0.34 kg
// target puck at most about 6.6 m from the base); three strikes can get there.
let z = task.zones();
print(`  zones from ${fmt(z.radii, 4)} m, ${fmt(z.depth, 4)} m deep, sector ${fmt(z.sector, 4)} rad; target puck ${fmt(z.target_mass, 4)} kg`);

let games = if quick { 1 } else { 10 };
let total = 0.0;
for g in 0..games {
    let game = task.play(step_policy, #{ seed: g });
    total += game.total;
    let last = game.contexts[game.contexts.len() - 1];
    print(`  game ${g}: step rewards ${fmt(game.rewards, 4)}, target puck ends at (${fmt(last[0], 4)}, ${fmt(last[1], 4)}), zone ${fmt(game.final_reward, 4)}`);
}
print(`  mean return over ${games} games: ${fmt(total / games, 4)}`);

// The episodic view: the demonstration repeated three times, from the start box's centre.
let o = task.rollout([1.75, 0.75], task.demo_theta());
print(`  episodic demo: reward ${fmt(o.reward, 4)} (zone ${o.zone})`);
task.render(o, `${out}/hockey_sequential.png`);
if !quick { task.animate(o, `${out}/hockey_sequential.gif`); }
