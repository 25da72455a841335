// Co-activation of simultaneous objectives with ProMPs (Paraschos et al. 2013;
// tasks.md "Hockey with ProMPs", the paper's Fig. 9 B–E). Two sets of 10
// demonstrated strikes on the hockey rig: straight shots of varying distance
// (the first joint's goal: the blade meets the puck at the same angle, faster
// or slower) and shots of varying angle at about the same distance (the sixth
// joint's goal: the blade's tilt turns the launch direction). ProMP A learns the
// first set, B the second, one ProMP the union, and A·B co-activates the two.
// 50 shots drawn from each are simulated; the script draws where the control
// puck comes to rest and prints the spread of each cloud in distance and angle
// (measured from the puck's start). The target puck stands out of the way.
//
//   modpol run scripts/hockey_promp_product.rhai                 50 shots per ProMP
//   modpol run scripts/hockey_promp_product.rhai -- --quick      reduced mode (used by the tests)
//   ... -- --out=DIR                                             where the picture goes (default results/)

let quick = ARGS.contains("--quick");
let out = "results";
for a in ARGS {
    if a.starts_with("--out=") { out = a.sub_string(6); }
}

let h = hockey_target();
// The target puck in the context box's far corner, where no shot goes.
let s = [2.5, 0.5, 0.0];
let demo = h.demo_theta();
let names = h.param_names();
let a1 = names.index_of("goal[a1]");
let a6 = names.index_of("goal[a6]");

// The demonstrations: θ of the demonstration with one goal moved over ±0.15 rad.
let n_demo = 10;
let set_a = [];
let set_b = [];
for i in 0..n_demo {
    let u = -0.15 + 0.3 * i / (n_demo - 1);
    let t = demo;
    t[a1] += u;
    set_a.push(t);
    let t = demo;
    t[a6] += u;
    set_b.push(t);
}
let demos_a = h.demonstrate(set_a);
let demos_b = h.demonstrate(set_b);
let basis = 15;
let pa = promp_fit(demos_a, #{ basis: basis });
let pb = promp_fit(demos_b, #{ basis: basis });
let pu = promp_fit(demos_a + demos_b, #{ basis: basis });
let pab = pa * pb;

// Where the control puck starts (the same for every shot).
let first = h.rollout(s, demo).paths.control_puck;
let start = [first.get(0, 1), first.get(0, 2)];

// Shoot n samples of p; the control puck's resting places.
fn shots(h, s, p, n, seed, times) {
    let ends = [];
    for traj in p.sample(n, #{ seed: seed, times: times }) {
        let o = h.rollout_trajectory(s, traj);
        if o.target_displacement > 0.0 {
            throw `a shot moved the target puck (it should stand out of the way)`;
        }
        ends.push(o.control_final);
    }
    ends
}

// Mean and standard deviation of the distance and of the direction (rad) of
// the points as seen from `from`.
fn spread(points, from) {
    let n = points.len();
    let d = [];
    let a = [];
    for p in points {
        let dx = p[0] - from[0];
        let dy = p[1] - from[1];
        d.push((dx * dx + dy * dy).sqrt());
        a.push(dy.atan(dx));
    }
    let stats = |xs| {
        let m = 0.0;
        for x in xs { m += x; }
        m /= xs.len();
        let v = 0.0;
        for x in xs { v += (x - m) * (x - m); }
        [m, (v / (xs.len() - 1)).sqrt()]
    };
    let sd = stats.call(d);
    let sa = stats.call(a);
    #{ distance: sd[0], distance_std: sd[1], angle: sa[0], angle_std: sa[1] }
}

let n = if quick { 20 } else { 50 };
let times = demos_a[0].times();
let clouds = [];
let labels = ["A: distance demos", "B: angle demos", "one ProMP on both sets", "product A·B"];
let ps = [pa, pb, pu, pab];
print(`hockey ProMPs: ${n_demo} + ${n_demo} demonstrated strikes, ${basis} bases per joint, ${n} shots per ProMP`);
for i in 0..4 {
    let c = shots(h, s, ps[i], n, 10 + i, times);
    clouds.push(c);
    let st = spread(c, start);
    print(`  ${labels[i]}: distance ${fmt(st.distance, 4)} ± ${fmt(st.distance_std, 3)} m, angle ${fmt(st.angle, 4)} ± ${fmt(st.angle_std, 3)} rad`);
}
plot_points(clouds, `${out}/hockey_promp_product.png`, #{
    labels: labels,
    marks: #{ start: start },
    xlabel: "x [m] (robot base at 0)",
    ylabel: "y [m]",
});
