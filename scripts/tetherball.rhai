// Tetherball (Daniel et al. 2012; tasks.md): the Barrett WAM swings in and hits a
// ball on a string (anchored to the ceiling beside the pole) so that it winds
// around the pole. θ = swing-in joint goals, hitting joint goals and the hit's
// temporal scaling; reward = mean winding speed over the window after the hit
// (rad/s). Two solutions: hitting from either side. This script rolls out the
// demonstration, its mirror image and samples of the initial policy around each,
// and prints how the string wound (free length left), how high the ball rose
// (the ceiling is at 2 m) and how much the string stretched.
//
//   modpol run scripts/tetherball.rhai                     demo, mirror + 10 samples each
//   modpol run scripts/tetherball.rhai -- --quick          reduced mode (used by the tests)
//   ... -- --out=DIR                                       where the pictures go (default results/)

let quick = ARGS.contains("--quick");
let out = "results";
for a in ARGS {
    if a.starts_with("--out=") { out = a.sub_string(6); }
}

let task = tetherball();
print(`tetherball: θ has ${task.param_dim()} entries, no context`);
let sides = [["demo", task.demo_theta()], ["mirrored", task.mirrored_theta()]];
for side in sides {
    let o = task.rollout([], side[1]);
    print(`  ${side[0]}: reward ${fmt(o.reward, 4)} rad/s, wound ${o.direction} (${fmt(o.winding, 4)} rad), first hit at ${fmt(o.hit_time, 3)} s`);
    print(`    free string ${fmt(o.free_length, 3)} m of 1.1 m, ball top at most ${fmt(o.max_height, 4)} m, string stretch ${fmt(o.max_stretch * 100.0, 3)} %`);
    task.render(o, `${out}/tetherball_${side[0]}.png`);
    if !quick && side[0] == "demo" { task.animate(o, `${out}/tetherball_demo.gif`); }
}

let n = if quick { 1 } else { 10 };
seed(3);
for side in sides {
    let policy = linear_gaussian(#{ mean: side[1], std: 0.03, context_dim: 0, features: "constant" });
    let total = 0.0;
    let squares = 0.0;
    let top = 0.0;
    let dirs = #{};
    for i in 0..n {
        let o = task.rollout([], policy.sample());
        total += o.reward;
        squares += o.reward * o.reward;
        if o.max_height > top { top = o.max_height; }
        dirs[o.direction] = (dirs[o.direction] ?? 0) + 1;
    }
    let mean = total / n;
    let variance = if n > 1 { (squares - n * mean * mean) / (n - 1) } else { 0.0 };
    let sd = if variance > 0.0 { variance.sqrt() } else { 0.0 };
    print(`  ${n} samples around the ${side[0]} θ: reward ${fmt(mean, 4)} ± ${fmt(sd, 3)} rad/s, highest ball top ${fmt(top, 4)} m, directions ${dirs}`);
}
