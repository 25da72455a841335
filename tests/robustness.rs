//! Bad input never crashes, hangs or aborts modpol: each case that once did
//! (issue 13) driven through the binary as a user would, with the clear
//! error it gives now.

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
    let mut child = modpol()
        .arg("repl")
        .current_dir(d.path())
        .env("HOME", d.path())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"import \"selfish\" as s;\n1 + 1\n")
        .unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{o:?}");
    let all = text(&o.stdout) + &text(&o.stderr);
    assert!(all.contains("import cycle"), "{all}");
    assert!(text(&o.stdout).contains("2 : int"), "{all}");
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
