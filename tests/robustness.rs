//! Bad input never crashes, hangs or aborts modpol: each case that once did
//! (issue 13) driven through the binary as a user would, with the clear
//! error it gives now.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn modpol() -> Command {
    Command::new(env!("CARGO_BIN_EXE_modpol"))
}

fn script(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p
}

fn run_script(dir: &Path, body: &str, flags: &[&str]) -> Output {
    let f = script(dir, "case.rhai", body);
    modpol()
        .arg("--quiet")
        .args(flags)
        .arg("run")
        .arg(&f)
        .output()
        .unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).to_string()
}

/// The process ended by itself with status 1 (a script error), not by a signal.
fn assert_script_error(o: &Output) -> String {
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "status {:?}: {err}", o.status);
    err
}

#[test]
fn a_module_that_imports_itself_is_an_error_naming_the_cycle() {
    let d = tempfile::tempdir().unwrap();
    script(
        d.path(),
        "selfish.rhai",
        "import \"selfish\" as s;\nfn f() { 1 }\n",
    );
    let o = run_script(d.path(), "import \"selfish\" as s;\nprint(s::f());\n", &[]);
    let err = assert_script_error(&o);
    assert!(
        err.contains("import cycle: selfish.rhai → selfish.rhai"),
        "{err}"
    );
    // Two modules that import each other: the ring is named in import order.
    script(d.path(), "ping.rhai", "import \"pong\" as p;\n");
    script(d.path(), "pong.rhai", "import \"ping\" as p;\n");
    let o = run_script(d.path(), "import \"ping\" as p;\n", &[]);
    let err = assert_script_error(&o);
    assert!(
        err.contains("import cycle: ping.rhai → pong.rhai → ping.rhai"),
        "{err}"
    );
    // A module imported twice without a cycle is fine.
    script(d.path(), "leaf.rhai", "fn one() { 1 }\n");
    script(
        d.path(),
        "mid.rhai",
        "import \"leaf\" as l;\nfn two() { l::one() + 1 }\n",
    );
    let o = run_script(
        d.path(),
        "import \"leaf\" as l;\nimport \"mid\" as m;\nprint(l::one() + m::two());\n",
        &[],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(text(&o.stdout).trim(), "3");
}

#[test]
fn the_repl_refuses_an_import_cycle_and_goes_on() {
    let d = tempfile::tempdir().unwrap();
    script(d.path(), "selfish.rhai", "import \"selfish\" as s;\n");
    let (out, err, ok) = common::repl_session(d.path(), b"import \"selfish\" as s;\n1 + 1\n");
    assert!(ok, "{err}");
    assert!(
        err.contains("import cycle: selfish.rhai → selfish.rhai"),
        "{err}"
    );
    assert!(out.contains("2 : int"), "{out}");
}

/// Printing a deeply nested value prints 32 levels and `[…]` below (it
/// overflowed the stack at about 10 000 levels); dropping it is fine too.
#[test]
fn deeply_nested_values_print_to_a_depth_limit() {
    let d = tempfile::tempdir().unwrap();
    let o = run_script(
        d.path(),
        "let a = [];\nfor i in 0..3000 { a = [a]; }\nprint(a);\nlet m = #{};\nfor i in 0..3000 { m = #{ x: m }; }\nprint(`${m}`);\n",
        &[],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], format!("{}[…]{}", "[".repeat(32), "]".repeat(32)));
    assert!(lines[1].starts_with("#{\"x\": #{\"x\": "), "{}", lines[1]);
    assert_eq!(lines[1].matches("#{").count(), 33, "{}", lines[1]);
    assert!(lines[1].contains("#{…}"));
}

#[test]
fn timeout_and_operation_limits_stop_a_runaway_script() {
    let d = tempfile::tempdir().unwrap();
    let start = Instant::now();
    let o = run_script(
        d.path(),
        "let i = 0;\nloop { i += 1; }\n",
        &["--timeout", "0.5"],
    );
    let err = assert_script_error(&o);
    assert!(
        err.contains("deadline") && err.contains("case.rhai:"),
        "{err}"
    );
    assert!(start.elapsed() < Duration::from_secs(20));
    let o = run_script(
        d.path(),
        "let i = 0;\nloop { i += 1; }\n",
        &["--max-ops", "10000"],
    );
    let err = assert_script_error(&o);
    assert!(err.contains("limit on the number of operations"), "{err}");
    // Deep recursion stops at --max-depth with a script error.
    let o = run_script(
        d.path(),
        "fn f(n) { f(n + 1) }\nf(0);\n",
        &["--max-depth", "50"],
    );
    let err = assert_script_error(&o);
    assert!(err.contains("case.rhai:"), "{err}");
    // Bad flag values are usage errors.
    let o = run_script(d.path(), "1", &["--timeout=0"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("--timeout must be a positive number"));
}

/// Ctrl-C stops `learn` between iterations: the process ends by itself with
/// a message saying how far it got, and the checkpoint written so far is
/// complete and resumes.
#[cfg(unix)]
#[test]
fn ctrl_c_stops_a_run_cleanly_and_keeps_its_checkpoint() {
    let d = tempfile::tempdir().unwrap();
    let body = "let t = sphere(#{ dim: 5, seed: 1 });\n\
                let p = linear_gaussian(#{ mean: zeros(5), std: 0.5 });\n\
                print(\"started\");\n\
                let run = learn(t, p, reps(), #{ iterations: 1000000, episodes: 50, seed: 3, checkpoint: \"cp.json\" });\n";
    let f = script(d.path(), "long.rhai", body);
    let child = modpol()
        .args(["--quiet", "run"])
        .arg(&f)
        .current_dir(d.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until the checkpoint has some iterations in it.
    let cp = d.path().join("cp.json");
    let start = Instant::now();
    while !cp.exists() && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(500));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let o = child.wait_with_output().unwrap();
    let err = assert_script_error(&o);
    assert!(
        err.contains("interrupted after") && err.contains("of 1000000 iterations"),
        "{err}"
    );
    assert!(err.contains("long.rhai:4:"), "{err}");
    // The checkpoint is whole JSON that names how many iterations it holds.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cp).unwrap()).unwrap();
    let done = json.to_string();
    assert!(done.contains("iterations_done"), "{done:.200}");
}

/// Run `src` in a fresh runtime; it must fail with a positioned error that
/// contains `want`.
fn refused(src: &str, want: &str) {
    let mut rt = modpol::Runtime::new();
    let e = rt
        .eval(src)
        .err()
        .unwrap_or_else(|| panic!("`{src}` was accepted"));
    assert!(
        e.message.starts_with("<eval>:1:") && e.message.contains(want),
        "`{src}`: {}",
        e.message
    );
    assert!(
        !e.message.contains("internal error"),
        "`{src}`: {}",
        e.message
    );
}

/// Sizes whose product wraps around or that exceed memory are refused up
/// front with the size they would need (they segfaulted, aborted with
/// "memory allocation failed" or panicked with "capacity overflow").
#[test]
fn sizes_beyond_memory_are_refused_with_the_size_they_need() {
    refused(
        "eye(4294967296)",
        "eye(n) would need 147.6 EB (4294967296 × 4294967296 items",
    );
    refused(
        "zeros(4294967296, 4294967296)",
        "zeros(rows, cols) would need 147.6 EB",
    );
    refused("zeros(1e12)", "zeros(n) would need 8.0 TB");
    refused("ones(1e12)", "ones(n) would need 8.0 TB");
    refused("diag(zeros(10000000))", "diag(v) would need 800.0 TB");
    refused(
        "linspace(0.0, 1.0, 9007199254740992)",
        "linspace(a, b, n) would need",
    );
    refused(
        "zeros(1e308)",
        "must be a whole number of at most 2^53 in size, got 1e308",
    );
    refused("zeros(3, 1e308)", "at most 2^53");
    refused(
        "contextual_quadratic(#{ context_dim: 4294967296 })",
        "contextual_quadratic(param_dim 10, context_dim 4294967296) would need",
    );
    refused(
        "sphere(#{ dim: 4294967296 })",
        "sphere(4294967296 dimensions) would need",
    );
    refused(
        "features(\"quadratic\").dim(4294967296)",
        "does not fit an integer",
    );
    let demo = "let d = trajectory([0.0, 0.5, 1.0], [[0.0], [1.0], [0.5]]);";
    refused(
        &format!("{demo} dmp_fit(d, #{{ basis: 4294967296 }})"),
        "dmp_fit(#{ basis }) would need",
    );
    let p = format!("{demo} let p = promp_fit([d], #{{ basis: 3 }});");
    refused(
        &format!("{p} promp_fit([d], #{{ basis: 4294967296 }})"),
        "promp_fit(#{ basis }) would need",
    );
    refused(
        &format!("{p} p.sample(1e12).len()"),
        "sample(1000000000000) would need 2.4 PB",
    );
    refused(
        &format!("{p} p.controller().simulate(1e12, #{{}})"),
        "simulate(1000000000000) would need",
    );
    refused(
        &format!("{p} blend([p, p], [1.0, 1.0], #{{ steps: 1e15 }})"),
        "blend(..., #{ steps }) would need",
    );
    // Found by the surface fuzzer: quadratic features of a 100000-D context
    // (5·10⁹ of them), a policy whose Σ alone is 8 TB, and a via-point noise
    // narrower than a time step (1e7 bumps per joint).
    refused(
        "features(\"quadratic\").phi(zeros(100000))",
        "features: φ(s) would need 40.0 GB",
    );
    refused(
        "linear_gaussian(#{ mean: zeros(1000000) })",
        "linear_gaussian(mean) would need",
    );
    refused(
        "via_point_demos(robot(\"planar7\"), #{ dt: 0.01, noise_width: 1e-9 })",
        "noise_width must be at least the time step",
    );
}

/// NaN and ∞ are refused before a factorisation (a 2 × 2 panicked in the
/// SVD, a 3 × 3 never returned); empty inputs have their natural answer.
#[test]
fn non_finite_and_empty_inputs_to_linear_algebra() {
    refused(
        "mat([[0.0 / 0.0, 1.0], [1.0, 2.0]]).inv()",
        "non-finite entry NaN at (0, 0)",
    );
    refused(
        "mat([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0 / 0.0]]).inv()",
        "non-finite entry inf at (2, 2)",
    );
    refused(
        "mat([[1.0, 0.0, 0.0], [0.0, 0.0 / 0.0, 0.0], [0.0, 0.0, 1.0]]).solve([1, 2, 3])",
        "non-finite entry NaN at (1, 1)",
    );
    refused(
        "eye(2).solve([1.0, 0.0 / 0.0])",
        "right-hand side has a NaN",
    );
    let mut rt = modpol::Runtime::new();
    let v = rt.eval("zeros(0, 0).solve([]).len()").unwrap();
    assert_eq!(v.as_int().unwrap(), 0);
    let v = rt
        .eval("let d = trajectory([0.0, 0.5, 1.0], [[0.0], [1.0], [0.5]]); promp_fit([d], #{ basis: 3 }).std_traj([]).rows()")
        .unwrap();
    assert_eq!(v.as_int().unwrap(), 0);
    // Sampling times that decrease would make trajectories whose times do.
    refused(
        "let d = trajectory([0.0, 0.5, 1.0], [[0.0], [1.0], [0.5]]); promp_fit([d], #{ basis: 3 }).sample(2, #{ times: [1, 0] })",
        "sampling times must increase",
    );
}

/// `save` refuses what `load` could not read back (JSON has no NaN), and
/// does not replace a read-only file; Vectors and Matrices save and load.
#[test]
fn save_writes_only_what_loads_back() {
    let d = tempfile::tempdir().unwrap();
    let path = |n: &str| d.path().join(n).display().to_string();
    refused(
        &format!(
            "save(curve(#{{ label: \"n\", x: [1, 2], mean: [0.0 / 0.0, 1.0], std: [0.1, 1.0] }}), \"{}\")",
            path("c.json")
        ),
        "this Curve would not load back",
    );
    assert!(!d.path().join("c.json").exists());
    let mut rt = modpol::Runtime::new();
    let v = rt
        .eval(&format!(
            "save(vec([1.5, -2.0]), \"{0}\"); save(mat([[1, 2], [3, 4.5]]), \"{1}\"); [load(\"{0}\"), load(\"{1}\")]",
            path("v.json"),
            path("m.json")
        ))
        .unwrap();
    assert_eq!(
        rt.display(&v),
        "[Vector[1.5, -2.0], Matrix 2x2\n[[1.0, 2.0],\n [3.0, 4.5]]]"
    );
    refused(
        "save(#{ a: 1 }, \"x.json\")",
        "cannot save a value of type map",
    );
    // A Matrix saves like any saveable; a path that cannot be written is an
    // error naming it.
    refused("save(vec([1]).t(), \"/dev/null/x\")", "/dev/null");
    // A read-only file is kept as it is.
    let ro = d.path().join("ro.json");
    std::fs::write(&ro, "keep").unwrap();
    let mut perms = std::fs::metadata(&ro).unwrap().permissions();
    perms.set_readonly(true);
    std::fs::set_permissions(&ro, perms).unwrap();
    refused(
        &format!("save(vec([1]), \"{}\")", ro.display()),
        "read-only",
    );
    assert_eq!(std::fs::read_to_string(&ro).unwrap(), "keep");
}

/// `load` refuses a file whose parts disagree, with what disagrees (it built
/// the value, which failed later: a DMP of period 0 hung in `rollout`, a
/// controller without gains panicked in `gains`).
#[test]
fn load_refuses_files_whose_parts_disagree() {
    let d = tempfile::tempdir().unwrap();
    let mut rt = modpol::Runtime::new();
    let (dmp, ctrl) = (d.path().join("d.json"), d.path().join("c.json"));
    let _ = rt
        .eval(&format!(
            "let t = linspace(0, 1, 51).to_array();\n\
         let tr = trajectory(t, t.map(|x| [x * x]));\n\
         save(dmp_fit(tr), \"{}\");\n\
         save(promp_fit([tr], #{{ basis: 4 }}).controller(), \"{}\");",
            dmp.display(),
            ctrl.display()
        ))
        .unwrap();
    let edit = |path: &std::path::Path, f: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        f(&mut v["data"]);
        std::fs::write(path, v.to_string()).unwrap();
    };
    edit(&dmp, &|v| v["period"] = serde_json::json!(0.0));
    edit(&ctrl, &|v| v["gains"] = serde_json::json!([]));
    refused(
        &format!("load(\"{}\")", dmp.display()),
        "a DMP's period must be positive, got 0",
    );
    refused(
        &format!("load(\"{}\")", ctrl.display()),
        "needs one gain per step: 101 times, 0 gains",
    );
}

/// Input that used to give a quiet wrong answer is refused, positioned:
/// a NaN context (a NaN θ already was), a final zone of a context of the
/// wrong length (it was 0), a CSV header naming `t` twice (the second `t`
/// became a joint), and URDF errors (reported at line 0).
#[test]
fn silent_nonsense_is_refused() {
    refused(
        "let t = contextual_quadratic(#{ context_dim: 2 }); t.reward([0.0 / 0.0, 0.0], zeros(10))",
        "context entry 0 is NaN",
    );
    refused(
        "hockey_sequential().final_reward([1.0, 2.0, 3.0])",
        "final_reward: s must be the target puck's finite position [x, y], got 3 entries",
    );
    let d = tempfile::tempdir().unwrap();
    let csv = d.path().join("d.csv");
    std::fs::write(&csv, "t,t,q1\n0,0,1\n1,1,2\n").unwrap();
    refused(
        &format!("load_demos(\"{}\")", csv.display()),
        "d.csv:1: the header names column `t` twice",
    );
    let urdf = d.path().join("r.urdf");
    std::fs::write(
        &urdf,
        "<robot name=\"r\">\n  <link name=\"base\"/>\n  <link name=\"l1\"/>\n  <joint name=\"j1\" type=\"revolute\">\n    <parent link=\"base\"/>\n    <child link=\"nowhere\"/>\n    <axis xyz=\"0 0 1\"/>\n    <limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/>\n  </joint>\n</robot>\n",
    )
    .unwrap();
    refused(
        &format!("robot(\"{}\")", urdf.display()),
        "r.urdf:4: joint \"j1\" names child link \"nowhere\", which is not defined",
    );
}

/// Counts near the integer limit in learn, evaluate and the controller are
/// refused with the size they imply ("capacity overflow" before).
#[test]
fn huge_counts_in_learning_and_control_are_refused() {
    let t = "let t = sphere(#{ dim: 3 }); let p = linear_gaussian(#{ mean: zeros(3), std: 0.5 });";
    refused(
        &format!("{t} learn(t, p, reps(), #{{ iterations: 2, trials: 9007199254740991 }})"),
        "learn(trials) would need",
    );
    refused(
        &format!("{t} learn(t, p, reps(), #{{ iterations: 2, episodes: 9007199254740991 }})"),
        "learn(episodes) would need",
    );
    refused(
        &format!("{t} evaluate(t, p, #{{ episodes: 9007199254740991 }})"),
        "evaluate(episodes) would need",
    );
    refused(
        "let d = trajectory([0.0, 0.5, 1.0], [[0.0], [1.0], [0.5]]); promp_fit([d], #{ basis: 3 }).controller(#{ dt: 1e-300 })",
        "a controller with dt = 1e-300 would need",
    );
    // A rhythmic DMP fitted with a tiny period integrated for ever.
    refused(
        "let t = linspace(0, 1, 101).to_array(); let tr = trajectory(t, t.map(|x| [sin(6.283 * x)])); dmp_fit(tr, #{ basis: 10, kind: \"rhythmic\", period: 1e-9 }).rollout()",
        "at most 100 million are allowed",
    );
    // 2³² copies of a step policy (found by the surface fuzzer: 893 GB).
    refused(
        "per_step(linear_gaussian(#{ mean: [0.0], context_dim: 1 }), 4294967296)",
        "per_step(4294967296 steps) would need",
    );
}
