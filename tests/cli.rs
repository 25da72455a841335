//! The `modpol` binary driven as a user drives it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn modpol() -> Command {
    Command::new(env!("CARGO_BIN_EXE_modpol"))
}

fn script(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p
}

fn run(args: &[&str]) -> Output {
    modpol().args(args).output().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).to_string()
}

#[test]
fn prints_a_computed_value() {
    let d = tempfile::tempdir().unwrap();
    let f = script(
        d.path(),
        "a.rhai",
        "let v = vec([3, 4]);\nprint(v.norm() * 2);\n",
    );
    let o = run(&["run", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(text(&o.stdout).trim(), "10.0");
}

#[test]
fn args_reach_the_script() {
    let d = tempfile::tempdir().unwrap();
    let f = script(
        d.path(),
        "a.rhai",
        "print(ARGS.len()); print(ARGS[0]); print(ARGS[1]);\n",
    );
    let o = run(&["run", f.to_str().unwrap(), "--quick", "x y"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(text(&o.stdout), "2\n--quick\nx y\n");
}

#[test]
fn runtime_error_on_line_3_exits_1_and_names_the_line() {
    let d = tempfile::tempdir().unwrap();
    let f = script(
        d.path(),
        "err.rhai",
        "let a = 1;\nlet b = 2;\nlet c = a + undefined_variable;\n",
    );
    let o = run(&["run", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(err.contains("err.rhai:3:"), "{err}");
    assert!(err.contains("undefined_variable"), "{err}");
}

#[test]
fn error_inside_a_function_shows_the_call_chain() {
    let d = tempfile::tempdir().unwrap();
    let f = script(
        d.path(),
        "chain.rhai",
        "fn inner(m) {\n  m.inv()\n}\nfn outer() { inner(mat([[1, 2], [2, 4]])) }\nouter();\n",
    );
    let o = run(&["run", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(err.starts_with(&format!("{}:2:", f.display())), "{err}");
    assert!(err.contains("singular"), "{err}");
    assert!(
        err.contains("in inner(), called at") && err.contains("in outer(), called at"),
        "{err}"
    );
}

#[test]
fn dimension_mismatch_is_a_clean_error() {
    let d = tempfile::tempdir().unwrap();
    let f = script(
        d.path(),
        "dim.rhai",
        "let v = vec([1, 2, 3]) + vec([1, 2]);\n",
    );
    let o = run(&["run", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(err.contains("dim.rhai:1:"), "{err}");
    assert!(
        err.contains("length 3") && err.contains("length 2"),
        "{err}"
    );
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "{err}"
    );
}

#[test]
fn unknown_option_key_names_the_accepted_keys() {
    let d = tempfile::tempdir().unwrap();
    let f = script(
        d.path(),
        "opt.rhai",
        "let c = curve(#{ x: [1], mean: [2], colour: 3 });\n",
    );
    let o = run(&["run", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(err.contains("unknown option colour"), "{err}");
    assert!(err.contains("label, x, mean, std, trials"), "{err}");
}

#[test]
fn check_reports_a_syntax_error_on_line_2() {
    let d = tempfile::tempdir().unwrap();
    let f = script(
        d.path(),
        "syn.rhai",
        "let a = 1;\nlet b = (2 + ;\nlet c = 3;\n",
    );
    let o = run(&["check", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(err.contains("syn.rhai:2:"), "{err}");
    // A correct file checks clean and is not run.
    let ok = script(d.path(), "ok.rhai", "print(\"ran\");\n");
    let o = run(&["check", ok.to_str().unwrap()]);
    assert!(o.status.success());
    assert!(!text(&o.stdout).contains("ran"));
}

#[test]
fn check_reports_several_errors() {
    let d = tempfile::tempdir().unwrap();
    let f = script(
        d.path(),
        "two.rhai",
        "let a = ;\nlet b = 1;\nlet c = 2 +;\n",
    );
    let o = run(&["check", f.to_str().unwrap()]);
    let err = text(&o.stderr);
    assert!(
        err.contains("two.rhai:1:") && err.contains("two.rhai:3:"),
        "{err}"
    );
    assert!(err.contains("2 errors"), "{err}");
}

#[test]
fn check_reports_calls_to_functions_that_do_not_exist() {
    let d = tempfile::tempdir().unwrap();
    let f = script(
        d.path(),
        "typo.rhai",
        concat!(
            "let p = promp_fit(load_demos(\"demos.csv\"));\n",
            "let q = p.conditon(0.5, [0.1], 1e-4);\n",
            "let s = sqrtt(2.0);\n",
            "let g = |t| t * 2.0;\n",
            "print(g(2.0));\n",
            "let r = quux_frobnicate(1);\n",
        ),
    );
    let o = run(&["check", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    // Each at its line and column, with the likely intended name...
    assert!(
        err.contains("typo.rhai:2:11: unknown method `conditon`")
            && err.contains("did you mean `condition`?"),
        "{err}"
    );
    assert!(
        err.contains("typo.rhai:3:9: unknown function `sqrtt`")
            && err.contains("did you mean `sqrt`?"),
        "{err}"
    );
    // ...how Rhai calls a closure held in a variable...
    assert!(
        err.contains("typo.rhai:5:7: unknown function `g`") && err.contains("`g.call(…)`"),
        "{err}"
    );
    // ...and no guess when nothing is close.
    let last = err.lines().find(|l| l.contains("quux_frobnicate")).unwrap();
    assert!(last.starts_with(&format!("{}:6:9:", f.display())), "{err}");
    assert!(!last.contains("did you mean"), "{err}");
    assert!(err.contains("4 errors"), "{err}");
    // The script was not run (no demos.csv to load).
    assert!(!err.contains("demos.csv"), "{err}");
}

#[test]
fn check_passes_every_call_that_resolves_when_run() {
    let d = tempfile::tempdir().unwrap();
    // Script functions (also called as methods), closures called with
    // `call`, function pointers stored in a map (a literal, and by index),
    // stdlib modules, Rhai's packages and keywords, and `ARGS`.
    let f = script(
        d.path(),
        "calls.rhai",
        concat!(
            "import \"stats\" as stats;\n",
            "fn helper(f, x) { f.call(x) }\n",
            "fn twice() { this * 2.0 }\n",
            "let g = |t| t * 2.0;\n",
            "let y = 3.0;\n",
            "let h = |t| t + y;\n",
            "let total = helper(g, 1.0) + g.call(2.0) + h.call(1.0) + 2.0.twice();\n",
            "let obj = #{ act: |x| x + 1 };\n",
            "obj[\"other\"] = |x| x * 10;\n",
            "let a = [3, 1, 2];\n",
            "a.sort();\n",
            "a.push(obj.act(3) + obj.other(1));\n",
            "let b = a.map(|x| x * 2).filter(|x| x > 2).reduce(|s, x| s + x, 0);\n",
            "let c = Fn(\"helper\").call(g, 1.0) + stats::mean([1.0, 2.0]);\n",
            "print(`${total} ${b} ${c} ${type_of(b)} ${is_def_var(\"b\")} ${ARGS.len()}`);\n",
        ),
    );
    let o = run(&["check", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let o = run(&["run", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(text(&o.stdout).trim(), "14.0 38 3.5 i64 true 0");
}

#[test]
fn every_shipped_script_checks_clean() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for dir in ["scripts", "stdlib"] {
        for entry in std::fs::read_dir(root.join(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "rhai") {
                let o = run(&["check", path.to_str().unwrap()]);
                assert!(o.status.success(), "{}", text(&o.stderr));
            }
        }
    }
}

#[test]
fn doc_lists_functions_grouped_by_domain() {
    let o = run(&["doc"]);
    assert!(o.status.success());
    let out = text(&o.stdout);
    for needle in [
        "## linear algebra",
        "vec(array) -> Vector",
        "## curves and plots",
        "plot_curves(",
        "save(value, path)",
    ] {
        assert!(out.contains(needle), "missing {needle}");
    }
    let o = run(&["doc", "inv"]);
    let out = text(&o.stdout);
    assert!(
        out.contains("m.inv()") && !out.contains("plot_curves"),
        "{out}"
    );
}

/// `modpol doc` lists a task's scene options under its constructor, one line
/// per key with its default; the keys listed are exactly the keys the
/// constructor accepts (read from its unknown-option error).
#[test]
fn doc_lists_each_scene_option_the_constructor_accepts() {
    let d = tempfile::tempdir().unwrap();
    for ctor in ["hockey_target", "hockey_sequential", "tetherball"] {
        let o = run(&["doc", ctor]);
        assert!(o.status.success());
        let out = text(&o.stdout);
        let entry = out
            .split("\n  ")
            .position(|l| l.starts_with(&format!("{ctor}(#{{ options }})")))
            .unwrap_or_else(|| panic!("no {ctor} entry in\n{out}"));
        let listed: Vec<String> = out
            .split("\n  ")
            .skip(entry + 1)
            .map_while(|l| l.strip_prefix("    ").filter(|l| !l.starts_with(' ')))
            .map(|l| l.split(':').next().unwrap().trim().to_string())
            .collect();
        let f = script(
            d.path(),
            "bad.rhai",
            &format!("{ctor}(#{{ no_such_key: 1 }});\n"),
        );
        let o = run(&["run", f.to_str().unwrap()]);
        let err = text(&o.stderr);
        let accepted: Vec<String> = err
            .split("accepted options are: ")
            .nth(1)
            .unwrap_or_else(|| panic!("{err}"))
            .lines()
            .next()
            .unwrap()
            .split(", ")
            .map(|k| k.trim().to_string())
            .collect();
        assert!(listed.len() >= 15, "{ctor}: {listed:?}");
        assert_eq!(listed, accepted, "{ctor}");
    }
}

#[test]
fn wrong_subcommand_exits_2() {
    assert_eq!(run(&["frobnicate"]).status.code(), Some(2));
    assert_eq!(run(&[]).status.code(), Some(2));
    assert_eq!(run(&["run"]).status.code(), Some(2));
}

#[test]
fn seed_flag_and_seed_function() {
    let d = tempfile::tempdir().unwrap();
    let f = script(d.path(), "r.rhai", "print(randn());\n");
    let a = text(&run(&["--seed", "3", "run", f.to_str().unwrap()]).stdout);
    let b = text(&run(&["--seed", "3", "run", f.to_str().unwrap()]).stdout);
    let c = text(&run(&["--seed", "4", "run", f.to_str().unwrap()]).stdout);
    assert_eq!(a, b);
    assert_ne!(a, c);
    let g = script(d.path(), "s.rhai", "seed(7); print(randn());\n");
    let x = text(&run(&["--seed", "1", "run", g.to_str().unwrap()]).stdout);
    let y = text(&run(&["--seed", "2", "run", g.to_str().unwrap()]).stdout);
    assert_eq!(x, y, "seed(n) in the script overrides --seed");
    assert!(x.trim().parse::<f64>().is_ok());
}

#[test]
fn imports_stdlib_and_relative_files() {
    let d = tempfile::tempdir().unwrap();
    script(d.path(), "helpers.rhai", "fn twice(x) { 2 * x }\n");
    let f = script(
        d.path(),
        "main.rhai",
        "import \"stats\" as s;\nimport \"helpers\" as h;\nprint(s::mean([1, 2, 3, 6]));\nprint(h::twice(21));\n",
    );
    // Run from another folder: the import resolves next to the script.
    let o = modpol()
        .args(["run", f.to_str().unwrap()])
        .current_dir("/")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(text(&o.stdout), "3.0\n42\n");
}

#[test]
fn error_in_an_imported_module_names_the_module() {
    let d = tempfile::tempdir().unwrap();
    script(
        d.path(),
        "bad.rhai",
        "fn f() {\n  vec([1]) + vec([1, 2])\n}\n",
    );
    let f = script(d.path(), "m.rhai", "import \"bad\" as b;\nb::f();\n");
    let o = run(&["run", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(err.contains(":2:"), "{err}");
    assert!(err.contains("m.rhai:2:"), "{err}");
}

/// Every script in `scripts/` keeps the output convention (`--quick`,
/// `--out=DIR`, nothing written elsewhere, numbers people read): each one is
/// run through `common::run_script`, which checks it, by some test.
#[test]
fn every_shipped_script_is_run_by_a_test_that_checks_its_outputs() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut tests = String::new();
    for entry in std::fs::read_dir(root.join("tests")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "rs") {
            tests += &std::fs::read_to_string(&path).unwrap();
        }
    }
    let mut scripts = 0;
    for entry in std::fs::read_dir(root.join("scripts")).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        if name.ends_with(".rhai") {
            scripts += 1;
            assert!(
                tests.contains(&format!("run_script(\"{name}\")")),
                "no test runs scripts/{name} through common::run_script"
            );
        }
    }
    assert!(scripts >= 6, "{scripts} scripts");
}
