// Sequencing movements: a sequence of two DMPs and a hand-over between two ProMPs.
//
// One demonstration over [0, 2] s is cut at t = 1 s into two strokes; a
// final-velocity DMP ("reach", it ends moving) imitates the first and a
// discrete DMP ("hit") the second. `sequence` starts hit from the position
// and velocity at which reach ended, so the joined movement is continuous in
// both; its θ runs over the two parts (reach.goal[0], ..., hit.tau), as a
// learner adapts it. Then two ProMPs, p and q, are handed over at 0.5 s
// (`handover`: blend with the sigmoid activations 1 − σ and σ), and a
// stochastic feedback controller follows the hand-over.
//
//   modpol run scripts/sequencing.rhai              full run
//   modpol run scripts/sequencing.rhai --quick      reduced (the test suite)
//   ... --out=DIR                                   where the pictures go (default results/)

let quick = ARGS.contains("--quick");
let n_demos = if quick { 15 } else { 40 };
let n_rollouts = if quick { 20 } else { 200 };
let out = "results";
for a in ARGS { if a.starts_with("--out=") { out = a.sub_string(6); } }
seed(3);

// ---- a sequence of two DMPs ----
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
print(`parameters: ${s.param_names()}`);

let dt = 0.002;
let tr = s.rollout(#{ dt: dt });
let joint = (s.part_duration(0) / dt).round().to_int();
fn larger(a, b) { if a > b { a } else { b } }
// The largest change of any DOF over step k (row k to k + 1) of a matrix.
fn step(m, k) {
    let worst = 0.0;
    for j in 0..m.cols() { worst = larger(worst, (m.get(k + 1, j) - m.get(k, j)).abs()); }
    worst
}
let pos = tr.positions();
let vel = tr.velocities();
let jy = 0.0; let jv = 0.0; let ey = 0.0; let ev = 0.0;
for k in 0..(tr.len() - 1) {
    if k == joint - 1 || k == joint {
        jy = larger(jy, step(pos, k)); jv = larger(jv, step(vel, k));
    } else {
        ey = larger(ey, step(pos, k)); ev = larger(ev, step(vel, k));
    }
}
print(`joint at ${fmt(tr.times()[joint], 4)} s, moving at ${fmt(vel.get(joint, 0), 4)} and ${fmt(vel.get(joint, 1), 4)}`);
print(`joint: |dy| ${fmt(jy, 3)} (largest step elsewhere ${fmt(ey, 3)}), |dv| ${fmt(jv, 3)} (elsewhere ${fmt(ev, 3)}), continuous: ${jy <= ey && jv <= ev}`);

// A learner's change of the second goal moves only the second stroke.
let th = s.params();
th[5] += 0.3;
let later = s.with_params(th).rollout(#{ dt: dt });
print(`hit.goal[0] + 0.3: the end moves by ${fmt(later.positions().get(tr.len() - 1, 0) - pos.get(tr.len() - 1, 0), 3)}, the joint by ${fmt(later.positions().get(joint, 0) - pos.get(joint, 0), 3)}`);
plot_trajectories([tr, later], `${out}/sequencing_rollout.png`, #{ title: "reach then hit (and hit with goal[0] + 0.3)" });

// ---- a hand-over between two ProMPs ----
fn demos(n, base, spread) {
    let all = [];
    for j in 0..n {
        let a = randn() * spread; let b = randn() * spread; let c = randn() * spread;
        let ts = []; let ys = [];
        for i in 0..101 {
            let t = i / 100.0;
            ts.push(t);
            ys.push([base.call(t) + a + b * t + c * sin(PI() * t)]);
        }
        all.push(trajectory(ts, ys));
    }
    all
}
let p = promp_fit(demos(n_demos, |t| 0.5 * sin(PI() * t), 0.05), #{ basis: 8 });
let q = promp_fit(demos(n_demos, |t| 1.5 - t, 0.15), #{ basis: 8 });
let h = handover([p, q], #{ at: 0.5, width: 0.02, steps: 200 });
// Well before `at` (6 widths: σ = 2.5e-3) the hand-over is p, well after it q.
let before = 0.0; let after = 0.0;
for t in h.times() {
    if t <= 0.38 { before = larger(before, (h.mean(t)[0] - p.mean(t)[0]).abs()); }
    if t >= 0.62 { after = larger(after, (h.mean(t)[0] - q.mean(t)[0]).abs()); }
}
print(`handover: before 0.38 s it is p within ${fmt(before, 3)}, after 0.62 s q within ${fmt(after, 3)}`);
// At `at` both weigh 1/2 in the product of the state (position, velocity)
// marginals: their velocities differ, so the position can leave [p, q].
print(`handover: at 0.5 s the mean is ${fmt(h.mean(0.5)[0], 4)}, p's ${fmt(p.mean(0.5)[0], 4)}, q's ${fmt(q.mean(0.5)[0], 4)}`);
let rollouts = h.controller().simulate(n_rollouts, #{ seed: 1 });
let ends = 0.0;
for r in rollouts { ends += r.at(1.0)[0]; }
print(`controller: ${n_rollouts} rollouts end at ${fmt(ends / n_rollouts, 3)} on average (q's mean ${fmt(q.mean(1.0)[0], 3)})`);
plot_promp([p, q, h], `${out}/sequencing_handover.png`, #{ labels: ["p", "q", "handover at 0.5 s"] });
print(`wrote ${out}/sequencing_rollout.png and ${out}/sequencing_handover.png`);
