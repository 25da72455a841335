//! The REPL fed through stdin, as a user (or a pipe) would.

use std::io::Write;
use std::process::{Command, Stdio};

fn repl(input: &str) -> (String, bool) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_modpol"))
        .arg("repl")
        .env("HOME", std::env::temp_dir())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    (
        String::from_utf8_lossy(&out.stdout).to_string(),
        out.status.success(),
    )
}

#[test]
fn multi_line_function_error_then_more_evaluation() {
    let (out, ok) = repl(
        "fn poly(x) {\n  let y = x * x;\n  y + 1\n}\nlet v = vec([1, 2]);\npoly(3)\nv + vec([1, 2, 3])\npoly(4) + v.len()\n",
    );
    assert!(ok);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], "10 : int", "{out}");
    assert!(
        lines[1].contains("cannot add a Vector of length 2 and a Vector of length 3"),
        "{out}"
    );
    assert_eq!(lines[2], "19 : int", "{out}");
}

#[test]
fn values_print_with_their_type_and_commands_work() {
    let (out, ok) = repl("vec([1, 2.5])\n1.5\n:help inv\n:nonsense\n:quit\n99\n");
    assert!(ok);
    assert!(out.contains("[1.0, 2.5] : Vector"), "{out}");
    assert!(out.contains("1.5 : float"), "{out}");
    assert!(out.contains("m.inv() -> Matrix"), "{out}");
    assert!(out.contains("unknown command :nonsense"), "{out}");
    assert!(!out.contains("99"), ":quit ends the session: {out}");
}

#[test]
fn load_runs_a_file_into_the_session() {
    let d = tempfile::tempdir().unwrap();
    let f = d.path().join("defs.rhai");
    std::fs::write(&f, "fn triple(x) { 3 * x }\nlet loaded = 5;\n").unwrap();
    let (out, _) = repl(&format!(":load {}\ntriple(loaded)\n", f.display()));
    assert!(out.contains("15 : int"), "{out}");
}
