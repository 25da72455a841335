// Via-points with a 7-link planar arm (Paraschos et al. 2013): ProMP
// conditioning and co-activation.
//
// Demonstration set A passes a task-space via-point at t = 0.25 s, set B one at
// t = 0.75 s; both reach the same target at T = 1 s. A ProMP with 10 bases per
// joint (one 70-D weight Gaussian, so the coupling between joints is learned)
// is fitted to each set; A is conditioned on a new target, and A and B are
// co-activated (product in weight space) so that one movement passes both.
//
//   modpol run scripts/promp_via_points.rhai              full run
//   modpol run scripts/promp_via_points.rhai --quick      reduced (the test suite)
//   ... --out=DIR                                         where the pictures go (default results/)

let quick = ARGS.contains("--quick");
let n_demos = if quick { 20 } else { 40 };
let n_samples = if quick { 50 } else { 300 };
let out = "results";
for a in ARGS { if a.starts_with("--out=") { out = a.sub_string(6); } }

let arm = robot("planar7");
let T = 1.0;
let target = [0.2, 1.2];
let t_a = 0.25;
// The via-points lie 7 cm off the path the arm takes without via-points
// (through (1.063, 0.939) at 0.25 s and (0.364, 1.203) at 0.75 s), so each set
// must deviate from where the other one goes.
let via_a = [1.11, 0.89];
let t_b = 0.75;
let via_b = [0.31, 1.15];

fn demos(arm, n, t, p, target, T, seed) {
    via_point_demos(arm, #{ n: n, via_time: t, via_point: p, target: target,
                            duration: T, dt: 0.01, noise: 1.0, seed: seed })
}

// End-effector distance (x–y) from `p` of the posture `q`.
fn ee_error(arm, q, p) {
    let x = arm.fk(q);
    sqrt((x[0] - p[0]) ** 2 + (x[1] - p[1]) ** 2)
}

// Std of the end effector (mean over x, y) and of the joints (mean over joints) at t.
fn spreads(arm, promp, t, n) {
    let s = promp.sample(n, #{ seed: 11, times: [t] });
    let xs = [];
    let ys = [];
    for tr in s {
        let x = arm.fk(tr.positions().row(0));
        xs.push(x[0]);
        ys.push(x[1]);
    }
    #{ ee: 0.5 * (std_of(xs) + std_of(ys)), joints: promp.std(t).mean() }
}

fn std_of(xs) {
    let m = 0.0;
    for x in xs { m += x; }
    m /= xs.len();
    let s = 0.0;
    for x in xs { s += (x - m) ** 2; }
    sqrt(s / (xs.len() - 1))
}

print(`generating ${n_demos} demonstrations per set ...`);
let demos_a = demos(arm, n_demos, t_a, via_a, target, T, 7);
let demos_b = demos(arm, n_demos, t_b, via_b, target, T, 8);

// Least squares with a small ridge keeps each set's precision along the
// directions its demonstrations agree on (EM's isotropic inverse-Wishart
// prior, meant for very few demonstrations, would blur it).
let pa = promp_fit(demos_a, #{ basis: 10 });
let pb = promp_fit(demos_b, #{ basis: 10 });
print(`ProMP A: ${pa.dof()} joints x ${pa.n_basis()} bases = ${pa.weights_mean().len()}-D weights`);

// Condition A on a new target: the posture of B's mean at T (another way to
// reach the same point) shifted by 0.1 rad at the first joint.
let q_new = pb.mean(T);
q_new[0] += 0.1;
let pa_new = pa.condition(T, q_new, 1e-6);

// Co-activation: the product of the two weight Gaussians.
let both = pa * pb;

let err_a = ee_error(arm, both.mean(t_a), via_a);
let err_b = ee_error(arm, both.mean(t_b), via_b);
let err_t = ee_error(arm, both.mean(T), target);
print(`co-activated ProMP: end-effector error ${fmt(err_a * 1000.0, 3)} mm at via-point A (t = ${t_a}), `
      + `${fmt(err_b * 1000.0, 3)} mm at via-point B (t = ${t_b}), ${fmt(err_t * 1000.0, 3)} mm at the target`);
print(`conditioned A: final posture error ${fmt((pa_new.mean(T) - q_new).norm(), 3)} rad`);

let sa = spreads(arm, pa, t_a, n_samples);
let sb = spreads(arm, pb, t_b, n_samples);
print(`at via-point A: end-effector std ${fmt(sa.ee * 1000.0, 3)} mm, joint std ${fmt(sa.joints, 3)} rad`);
print(`at via-point B: end-effector std ${fmt(sb.ee * 1000.0, 3)} mm, joint std ${fmt(sb.joints, 3)} rad`);

let times = linspace(0.0, T, 101).to_array();
plot_promp([pa, pb, both], `${out}/promp_via_points.png`, #{
    times: times, samples: 3, labels: ["A", "B", "A x B"] });
plot_arm(arm, [both.sample(1, #{ seed: 5, times: times })[0]], `${out}/promp_via_points_arm.png`,
         #{ every: 10, points: [via_a, via_b, target], title: "A x B" });
print(`wrote ${out}/promp_via_points.png and ${out}/promp_via_points_arm.png`);

#{ err_a: err_a, err_b: err_b, err_target: err_t,
   ee_std_a: sa.ee, joint_std_a: sa.joints, ee_std_b: sb.ee, joint_std_b: sb.joints }
