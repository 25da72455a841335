// Robot hockey, target shooting (Kupcsik et al.; tasks.md): the KUKA LWR strikes
// the control puck towards a target puck at b = [b_x, b_y]; the target puck must
// then travel d*. Here the initial policy (centred on the demonstrated strike) is
// rolled out over a spread of contexts; learning comes with the learning issue.
//
//   modpol run scripts/hockey_target.rhai                  9 contexts + 20 policy samples
//   modpol run scripts/hockey_target.rhai -- --quick       reduced mode (used by the tests)
//   ... -- --out=DIR                                       where the pictures go (default results/)

let quick = ARGS.contains("--quick");
let out = "results";
for a in ARGS {
    if a.starts_with("--out=") { out = a.sub_string(6); }
}

let task = hockey_target();
let policy = task.initial_policy(#{ std: 0.05 });
print(`hockey_target: context [b_x, b_y, d*], θ has ${task.param_dim()} entries`);

// The policy's mean over a grid of target positions (d* = 0.5).
let xs = if quick { [2.0] } else { [1.5, 2.0, 2.5] };
let ys = if quick { [0.75] } else { [0.5, 0.75, 1.0] };
let best = ();
for bx in xs {
    for by in ys {
        let s = [bx, by, 0.5];
        let o = task.rollout(s, policy.mean(s));
        print(`  b = (${bx}, ${by}): reward ${fmt(o.reward, 4)}  (min distance ${fmt(o.min_distance, 4)} m, displacement error ${fmt(o.displacement_error, 4)} m, stick hit ${o.stick_hit})`);
        if best == () || o.reward > best.reward { best = o; }
    }
}
task.render(best, `${out}/hockey_target_best.png`);

// Exploration: θ drawn from the initial policy in random contexts.
let n = if quick { 2 } else { 20 };
let total = 0.0;
let hits = 0;
let lifted = 0;      // strikes whose blade the ice held up (joint path corrected)
let deepest = 0.0;   // the deepest the blade would have gone below the ice (m)
let limited = 0;     // strikes slowed by the URDF joint velocity limits
seed(5);
for i in 0..n {
    let s = task.sample_context();
    let o = task.rollout(s, policy.sample(s));
    total += o.reward;
    if o.stick_hit == "yes" { hits += 1; }
    if o.ice_steps > 0 { lifted += 1; }
    if o.ice_depth > deepest { deepest = o.ice_depth; }
    if o.speed_limited_steps > 0 { limited += 1; }
    if i == 0 {
        task.render(o, `${out}/hockey_target_sample.png`);
        if !quick { task.animate(o, `${out}/hockey_target_sample.gif`); }
    }
}
print(`  ${n} sampled strikes: mean reward ${fmt(total / n, 4)}, ${hits} hit the puck`);
print(`    the ice held up the blade in ${lifted} (deepest correction ${fmt(deepest * 100.0, 3)} cm), joint velocity limits slowed ${limited}`);
