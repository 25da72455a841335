//! The REPL fed through stdin, as a user (or a pipe) would.

mod common;

/// The session's stdout (values) and whether it ended with status 0.
fn repl(input: &str) -> (String, bool) {
    let (out, _, ok) = repl_full(input.as_bytes());
    (out, ok)
}

/// The session's stdout (values), stderr (errors) and exit status, run in a
/// fresh folder.
fn repl_full(input: &[u8]) -> (String, String, bool) {
    let d = tempfile::tempdir().unwrap();
    common::repl_session(d.path(), input)
}

#[test]
fn multi_line_function_error_then_more_evaluation() {
    let (out, err, ok) = repl_full(
        b"fn poly(x) {\n  let y = x * x;\n  y + 1\n}\nlet v = vec([1, 2]);\npoly(3)\nv + vec([1, 2, 3])\npoly(4) + v.len()\n",
    );
    assert!(ok);
    // Values on stdout, the error on stderr.
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines, ["10 : int", "19 : int"], "{out}");
    assert!(
        err.contains("<repl:4>:1:3: cannot add a Vector of length 2 and a Vector of length 3"),
        "{err}"
    );
}

#[test]
fn values_print_with_their_type_and_commands_work() {
    let (out, err, ok) = repl_full(b"vec([1, 2.5])\n1.5\n:help inv\n:nonsense\n:quit\n99\n");
    assert!(ok);
    assert!(out.contains("[1.0, 2.5] : Vector"), "{out}");
    assert!(out.contains("1.5 : float"), "{out}");
    assert!(out.contains("m.inv() -> Matrix"), "{out}");
    assert!(err.contains("unknown command :nonsense"), "{err}");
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

/// `:help` alone lists the domains and a first example per area; each
/// example runs as it stands, and prints its value, not an error.
#[test]
fn help_lists_the_domains_and_examples_that_run() {
    let (out, ok) = repl(":help\n");
    assert!(ok);
    for domain in ["linear algebra", "DMP", "ProMP", "policy search", "tasks"] {
        assert!(out.contains(&format!("  {domain} (")), "{domain}: {out}");
    }
    // Short: the domains and the examples, not every function.
    assert!(out.lines().count() < 60, "{out}");
    assert!(!out.contains("m.inv() -> Matrix"), "{out}");
    assert_eq!(modpol::repl::GUIDE.len(), 4);
    for (area, code) in modpol::repl::GUIDE {
        assert_eq!(code.lines().count(), 3, "{area}");
        assert!(out.contains(&format!("First steps with {area}:")), "{out}");
        let (ran, errors, ok) = repl_full(format!("{code}\n").as_bytes());
        assert!(ok && errors.is_empty(), "{area}: {errors}");
        let lines: Vec<&str> = ran.lines().collect();
        assert_eq!(lines.len(), 1, "{area}: one value printed, got\n{ran}");
        assert!(
            lines[0].ends_with(" : string") || lines[0].ends_with(" : Vector"),
            "{area}: {ran}"
        );
    }
}

/// `:help DOMAIN` lists that domain's functions, `:help all` every one.
#[test]
fn help_with_a_domain_or_all() {
    let (promp, _) = repl(":help ProMP\n");
    assert!(
        promp.contains("## ProMP") && promp.contains("promp_fit("),
        "{promp}"
    );
    assert!(!promp.contains("## DMP"), "{promp}");
    let (all, _) = repl(":help all\n");
    for head in ["## numbers", "## DMP", "## ProMP", "## tasks"] {
        assert!(all.contains(head), "{head}");
    }
}

/// The greeting is one line that names :help and :load.
#[test]
fn the_greeting_points_to_help_and_load() {
    let g = modpol::repl::greeting();
    assert_eq!(g.lines().count(), 1);
    assert!(g.contains(":help") && g.contains(":load"), "{g}");
}

/// A line of invalid UTF-8 is an error for that line; the session goes on.
#[test]
fn invalid_utf8_skips_one_line_and_the_session_goes_on() {
    let (out, err, ok) = repl_full(b"1 + 1\n\xff\xfe bad\n2 + 2\n");
    assert!(ok);
    assert_eq!(
        out.lines().collect::<Vec<_>>(),
        ["2 : int", "4 : int"],
        "{out}"
    );
    assert!(err.contains("input line 2 is not valid UTF-8"), "{err}");
}

/// An `import` in one entry is there in the next ones (stdlib and files).
#[test]
fn imports_persist_between_entries() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("helpers.rhai"), "fn twice(x) { 2 * x }\n").unwrap();
    let (out, err, ok) = common::repl_session(
        d.path(),
        b"import \"stats\" as s;\nimport \"helpers\" as h;\ns::mean([1.0, 2.0, 6.0])\nh::twice(21)\n",
    );
    assert!(ok && err.is_empty(), "{err}");
    assert_eq!(
        out.lines().collect::<Vec<_>>(),
        ["3.0 : float", "42 : int"],
        "{out}"
    );
}
