//! Sandboxed scripts (issue 19): the file gate every file-touching function
//! passes, error text that never shows a file the script may not read, the
//! memory budget, and the `--sandbox` / `--max-memory` flags as a user
//! drives them. Unix only: the tests make symlinks, and the peak memory is
//! read with `wait4`.
#![cfg(unix)]

use modpol::{FileAccess, Limits, Runtime};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A fresh folder under the system's temporary folder, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(what: &str) -> TempDir {
        static N: AtomicUsize = AtomicUsize::new(0);
        let p = std::env::temp_dir().join(format!(
            "modpol-sandbox-{what}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        ));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }
    fn path(&self) -> &Path {
        &self.0
    }
    fn join(&self, p: &str) -> PathBuf {
        self.0.join(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn runtime(files: FileAccess) -> Runtime {
    Runtime::with_limits(Limits {
        files,
        ..Default::default()
    })
}

/// Every file under `dir` with its bytes (symlinks as their target), to see
/// that nothing was created, removed or changed.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let meta = std::fs::symlink_metadata(&p).unwrap();
            if meta.file_type().is_symlink() {
                let target = std::fs::read_link(&p).unwrap();
                out.insert(p, target.to_string_lossy().as_bytes().to_vec());
            } else if meta.is_dir() {
                out.insert(p.clone(), Vec::new());
                todo.push(p);
            } else {
                out.insert(p.clone(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// Values the calls below use (none of them touches a file).
const PRELUDE: &str = r#"
let tr = trajectory([0.0, 0.5, 1.0], [[0.0], [0.5], [1.0]]);
let tr7 = trajectory([0.0, 1.0], [[0, 0, 0, 0, 0, 0, 0], [0.1, 0, 0, 0, 0, 0, 0]]);
let c = curve(#{ label: "c", x: [0, 1], mean: [0.0, 1.0], std: [0.0, 0.1] });
let p = promp_fit([tr, tr]);
let arm = robot("planar7");
let hockey = hockey_target();
let tk = task(#{ context_dim: 1, param_dim: 2, context: || [0.5], reward: |s, th| -th[0] * th[0] });
let pol = linear_gaussian(#{ mean: [0, 0], std: 1, context_dim: 1, features: "linear" });
"#;

/// One call per file-touching function (and per overload): (function, call
/// with `PATH` for the file, what the file is). `EXT` is replaced by the
/// extension the function expects.
const FILE_CALLS: &[(&str, &str, &str)] = &[
    ("save", "save(tr, PATH)", "json"),
    ("load", "load(PATH)", "json"),
    ("load_demos", "load_demos(PATH)", "csv"),
    ("save_demos", "save_demos([tr], PATH)", "csv"),
    ("to_csv", "c.to_csv(PATH)", "csv"),
    ("plot_curves", "plot_curves([c], PATH)", "png"),
    (
        "plot_curves",
        "plot_curves([c], PATH, #{ title: \"t\" })",
        "png",
    ),
    ("plot_points", "plot_points([[[0.0, 1.0]]], PATH)", "png"),
    (
        "plot_points",
        "plot_points([[[0.0, 1.0]]], PATH, #{ size: 200 })",
        "png",
    ),
    ("plot_trajectories", "plot_trajectories([tr], PATH)", "png"),
    (
        "plot_trajectories",
        "plot_trajectories([tr], PATH, #{ title: \"t\" })",
        "png",
    ),
    ("plot_arm", "plot_arm(arm, [tr7], PATH)", "png"),
    (
        "plot_arm",
        "plot_arm(arm, [tr7], PATH, #{ every: 1 })",
        "png",
    ),
    ("plot_promp", "plot_promp(p, PATH)", "png"),
    ("plot_promp", "plot_promp(p, PATH, #{ samples: 2 })", "png"),
    ("robot", "robot(PATH)", "urdf"),
    ("robot", "robot(PATH, #{ tip: \"link7\" })", "urdf"),
    ("render", "hockey.render(#{}, PATH)", "png"),
    ("animate", "hockey.animate(#{}, PATH)", "gif"),
    (
        "animate",
        "hockey.animate(#{}, PATH, #{ frames: 2 })",
        "gif",
    ),
    (
        "learn",
        "learn(tk, pol, reps(), #{ iterations: 1, episodes: 10, checkpoint: PATH })",
        "json",
    ),
    ("import", "import PATH as m; m::f()", "rhai"),
    (
        "sweep",
        "sweep(#{ grid: #{ a: [1] }, out: PATH }, |cfg, seed| 1.0)",
        "store",
    ),
    ("results", "results(PATH)", "store"),
];

/// `call` with `path` for the file (an import names its file without `.rhai`).
fn call(call: &str, ext: &str, path: &Path) -> String {
    let p = path.display().to_string();
    let p = if ext == "rhai" {
        p.trim_end_matches(".rhai").to_string()
    } else {
        p
    };
    format!("{PRELUDE}\n{};", call.replace("PATH", &format!("{p:?}")))
}

/// Files of every kind the calls read: a saved trajectory, demonstrations,
/// a URDF and a module, all valid, so a read that is let through succeeds.
fn fill(dir: &Path, stem: &str) {
    let mut rt = Runtime::new();
    let _ = rt
        .eval(&format!(
            "save(trajectory([0.0, 1.0], [[0.0], [1.0]]), {:?})",
            dir.join(format!("{stem}.json")).display().to_string()
        ))
        .unwrap();
    std::fs::write(dir.join(format!("{stem}.csv")), "t,q1\n0,0\n1,1\n").unwrap();
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/planar7.urdf"),
        dir.join(format!("{stem}.urdf")),
    )
    .unwrap();
    std::fs::write(dir.join(format!("{stem}.rhai")), "fn f() { 42 }").unwrap();
    let _ = rt
        .eval(&format!(
            "sweep(#{{ grid: #{{ a: [1] }}, out: {:?} }}, |cfg, seed| 1.0)",
            dir.join(format!("{stem}.store")).display().to_string()
        ))
        .unwrap();
}

#[test]
fn a_read_write_root_allows_its_files_and_refuses_every_way_out() {
    let base = TempDir::new("roots");
    let r = base.join("r");
    let out = base.join("out");
    std::fs::create_dir_all(&r).unwrap();
    std::fs::create_dir_all(&out).unwrap();
    fill(&out, "victim");
    fill(&r, "own");
    std::os::unix::fs::symlink(&out, r.join("link")).unwrap();
    let sandbox = FileAccess::roots(&[] as &[&Path], &[&r]).unwrap();

    // Inside R: every call works (render and animate need a real rollout and
    // get past the gate to the outcome check).
    for (func, c, ext) in FILE_CALLS {
        let target = match *func {
            "load" | "load_demos" | "robot" | "import" | "results" => r.join(format!("own.{ext}")),
            _ => r.join(format!("sub/new-{func}.{ext}")),
        };
        let res = runtime(sandbox.clone()).eval(&call(c, ext, &target));
        match *func {
            "render" | "animate" => {
                let e = res.unwrap_err().message;
                assert!(
                    e.contains("expected an outcome map"),
                    "{func} inside R: {e}"
                );
            }
            _ => assert!(res.is_ok(), "{func} inside R: {}", res.unwrap_err()),
        }
    }
    assert!(r.join("sub/new-save.json").is_file());
    assert!(r.join("sub/new-learn.json").is_file());

    // A file symlink inside R to a file outside, and one to a file that does
    // not exist yet outside (writing through it would create that file).
    std::os::unix::fs::symlink(out.join("victim.json"), r.join("file-link.json")).unwrap();
    std::os::unix::fs::symlink(out.join("made.json"), r.join("dangling.json")).unwrap();
    let before = snapshot(&out);
    let ways_out = |stem: &str, ext: &str| -> Vec<PathBuf> {
        vec![
            out.join(format!("{stem}.{ext}")),
            r.join(format!("../out/{stem}.{ext}")),
            r.join(format!("link/{stem}.{ext}")),
            r.join(format!("link/deeper/../{stem}.{ext}")),
        ]
    };
    let mut refused = 0;
    for (func, c, ext) in FILE_CALLS {
        let mut targets = ways_out("victim", ext);
        targets.extend(ways_out("made", ext));
        if *ext == "json" {
            targets.push(r.join("file-link.json"));
            targets.push(r.join("dangling.json"));
        }
        for target in targets {
            let e = runtime(sandbox.clone())
                .eval(&call(c, ext, &target))
                .expect_err(&format!("{func} on {} was let through", target.display()))
                .message;
            assert!(
                e.contains(&format!("{func}: refused to")),
                "{func} on {}: {e}",
                target.display()
            );
            assert!(e.contains(&target.display().to_string()), "{e}");
            // The script position is there, as in every script error.
            assert!(e.starts_with("<eval>:"), "{e}");
            refused += 1;
        }
    }
    assert!(refused > 150, "{refused}");
    // Patterns: a folder outside is not listed; matches outside (through a
    // symlink or `..`) are left out, so nothing is learnt about them.
    let glob = |pattern: String| {
        runtime(sandbox.clone())
            .eval(&format!("load_demos({pattern:?}).len()"))
            .map(|v| v.as_int().unwrap())
            .map_err(|e| e.message)
    };
    assert_eq!(glob(format!("{}/*.csv", r.display())), Ok(1));
    let e = glob(format!("{}/link/*.csv", r.display())).unwrap_err();
    assert!(e.contains("load_demos: refused to read"), "{e}");
    for pattern in [
        format!("{}/*/victim.csv", r.display()),
        format!("{}/*/../../out/*.csv", r.display()),
    ] {
        let e = glob(pattern).unwrap_err();
        assert!(e.contains("no demonstration files match"), "{e}");
    }
    assert_eq!(snapshot(&out), before, "a file outside R changed");
    let beside: Vec<_> = std::fs::read_dir(base.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(beside.len(), 2, "files were made beside R: {beside:?}");

    // The same calls without a sandbox do reach the files outside (so the
    // refusals above were the gate's, not a failing call's).
    for (func, c, ext) in FILE_CALLS {
        let target = match *func {
            "load" | "load_demos" | "robot" | "import" | "results" => {
                out.join(format!("victim.{ext}"))
            }
            _ => out.join(format!("made-{func}.{ext}")),
        };
        let res = Runtime::new().eval(&call(c, ext, &target));
        if !matches!(*func, "render" | "animate") {
            assert!(res.is_ok(), "{func} unrestricted: {}", res.unwrap_err());
        }
    }
    assert!(out.join("made-save.json").is_file());
}

#[test]
fn without_file_access_every_file_function_is_refused_and_computing_works() {
    let base = TempDir::new("none");
    fill(base.path(), "f");
    let before = snapshot(base.path());
    for (func, c, ext) in FILE_CALLS {
        for target in [
            base.join(&format!("f.{ext}")),
            base.join(&format!("new.{ext}")),
        ] {
            let e = runtime(FileAccess::NoFiles)
                .eval(&call(c, ext, &target))
                .expect_err(&format!("{func} was let through"))
                .message;
            assert!(
                e.contains(&format!("{func}: refused to"))
                    && e.contains("this script has no file access"),
                "{func}: {e}"
            );
        }
    }
    // A pattern is refused before its folder is listed.
    let e = runtime(FileAccess::NoFiles)
        .eval(&format!(
            "load_demos({:?})",
            format!("{}/*.csv", base.path().display())
        ))
        .unwrap_err()
        .message;
    assert!(e.contains("load_demos: refused to read"), "{e}");
    assert_eq!(snapshot(base.path()), before);

    // Every documented function that takes a path is in the table above.
    let rt = runtime(FileAccess::NoFiles);
    for d in rt.docs().entries() {
        if d.signature.contains("path") {
            assert!(
                FILE_CALLS.iter().any(|(f, ..)| *f == d.name),
                "{} takes a path and is not tested",
                d.signature
            );
        }
    }

    // Computing, built-in robots and the stdlib modules need no file.
    let mut rt = runtime(FileAccess::NoFiles);
    let v = rt
        .eval(
            r#"import "stats" as s;
            let r = robot("planar7");
            let d = promp_fit([trajectory([0.0, 0.5, 1.0], [[0.0], [0.5], [1.0]]), trajectory([0.0, 0.5, 1.0], [[0.0], [0.6], [1.0]])]);
            vec([3, 4]).norm() + r.dof() + d.dof()"#,
        )
        .unwrap();
    assert_eq!(v.as_float().unwrap(), 5.0 + 7.0 + 1.0);
}

#[test]
fn a_refused_read_shows_nothing_of_the_file_and_allowed_errors_are_bounded() {
    let base = TempDir::new("quote");
    let inside = base.join("inside");
    let outside = base.join("outside");
    std::fs::create_dir_all(&inside).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    let marker = "SECRET_4f1c9e";
    // A file each reader would quote from in its error (a header without
    // `t`, a JSON value of the wrong type, XML that is not URDF, Rhai that
    // does not parse).
    let secrets = [
        ("s.csv", format!("{marker},q\n0,1\n")),
        (
            "s.json",
            format!("{{\"type\": \"{marker}\", \"version\": 1, \"data\": 0}}"),
        ),
        (
            "s.urdf",
            format!(
                "<robot name=\"r\"><link name=\"a\"/><joint name=\"j\" type=\"revolute\">\
                 <parent link=\"a\"/><child link=\"{marker}\"/>\
                 <limit lower=\"0\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint></robot>"
            ),
        ),
        ("s.rhai", format!("{marker}();")),
    ];
    for (name, text) in &secrets {
        std::fs::write(outside.join(name), text).unwrap();
    }
    let reads = [
        ("load_demos", "load_demos(PATH)", "s.csv"),
        ("load", "load(PATH)", "s.json"),
        ("robot", "robot(PATH)", "s.urdf"),
        ("import", "import PATH as m;", "s"),
    ];
    let sandbox = FileAccess::roots(&[&inside], &[] as &[&Path]).unwrap();
    for (func, c, file) in reads {
        let src = c.replace(
            "PATH",
            &format!("{:?}", outside.join(file).display().to_string()),
        );
        // Allowed, the reader's error does quote the file: the test can fail.
        let open = Runtime::new().eval(&src).unwrap_err().message;
        assert!(open.contains(marker), "{func} without a sandbox: {open}");
        let e = runtime(sandbox.clone()).eval(&src).unwrap_err().message;
        assert!(e.contains(&format!("{func}: refused to read")), "{e}");
        assert!(!e.contains(marker), "{func} quoted the refused file: {e}");
    }
    // Inside the roots, errors keep the line and a bounded excerpt.
    let long = "x".repeat(5000);
    std::fs::write(inside.join("long.csv"), format!("{long},q\n0,1\n")).unwrap();
    std::fs::write(inside.join("field.csv"), format!("t,q\n0,1\n1,{long}\n")).unwrap();
    let e = runtime(sandbox.clone())
        .eval(&format!(
            "load_demos({:?})",
            inside.join("long.csv").display().to_string()
        ))
        .unwrap_err()
        .message;
    assert!(
        e.contains("long.csv:1: the header has no `t` column"),
        "{e}"
    );
    assert!(e.len() < 400, "{} characters: {e}", e.len());
    let e = runtime(sandbox.clone())
        .eval(&format!(
            "load_demos({:?})",
            inside.join("field.csv").display().to_string()
        ))
        .unwrap_err()
        .message;
    assert!(
        e.contains("field.csv:3: column `q` must be a finite number"),
        "{e}"
    );
    assert!(e.len() < 400, "{} characters: {e}", e.len());
    std::fs::write(
        inside.join("long.json"),
        format!("{{\"type\": \"Vector\", \"version\": 1, \"data\": \"{long}\"}}"),
    )
    .unwrap();
    let e = runtime(sandbox)
        .eval(&format!(
            "load({:?})",
            inside.join("long.json").display().to_string()
        ))
        .unwrap_err()
        .message;
    assert!(e.contains("load:"), "{e}");
    assert!(e.len() < 500, "{} characters: {e}", e.len());
}

/// Run the `modpol` binary and return (exit code, stderr, peak RSS in bytes),
/// the peak from `wait4` on this child alone (other tests' children running
/// at the same time do not count).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
// The child is reaped by `wait4` (which std cannot do: it would not report
// the child's resource usage), so clippy's zombie warning does not apply.
#[allow(clippy::zombie_processes)]
fn run_measured(args: &[&str]) -> (i32, String, u64) {
    use std::io::Read;
    let mut child = Command::new(env!("CARGO_BIN_EXE_modpol"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let mut status = 0;
    // SAFETY: an all-zero rusage is valid; wait4 fills it for this child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = child.id() as libc::pid_t;
    // SAFETY: `status` and `usage` outlive the call; the child is ours and
    // not yet reaped (std never waited for it).
    let got = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(got, pid, "wait4 failed");
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        -1
    };
    // ru_maxrss is in kilobytes on Linux.
    (code, err, usage.ru_maxrss as u64 * 1024)
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[test]
fn zeros_beyond_the_budget_is_refused_before_it_allocates() {
    let d = TempDir::new("budget");
    let big = d.join("big.rhai");
    std::fs::write(&big, "let v = zeros(100000000);\nprint(v.len());\n").unwrap();
    let small = d.join("small.rhai");
    std::fs::write(&small, "let v = zeros(1000);\nprint(v.len());\n").unwrap();
    let (big, small) = (big.to_str().unwrap(), small.to_str().unwrap());

    let (code, _, baseline) = run_measured(&["--max-memory", "256M", "run", small]);
    assert_eq!(code, 0);
    let (code, err, refused) = run_measured(&["--max-memory", "256M", "run", big]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("big.rhai:1:9: zeros(n) would need 800.0 MB"),
        "{err}"
    );
    assert!(
        err.contains("memory budget of 268.4 MB (268435456 bytes)"),
        "{err}"
    );
    let budget = 256u64 << 20;
    assert!(
        refused < budget + baseline,
        "peak {refused} bytes, baseline {baseline}"
    );
    // Nothing of the 800 MB was touched: the peak is the baseline's.
    assert!(
        refused < baseline + (16 << 20),
        "peak {refused}, baseline {baseline}"
    );
    eprintln!("peak RSS: baseline {baseline} B, refused {refused} B");

    let (code, err, allowed) = run_measured(&["run", big]);
    assert_eq!(code, 0, "{err}");
    assert!(allowed > 800_000_000, "peak {allowed}");
    eprintln!("peak RSS without a budget: {allowed} B");
}

#[test]
fn the_budget_names_request_and_budget_and_holds_on_worker_threads() {
    let mut rt = Runtime::with_limits(Limits {
        max_memory: Some(64 << 20),
        ..Default::default()
    });
    let e = rt.eval("eye(5000)").unwrap_err().message;
    assert!(
        e.contains("eye(n) would need 200.0 MB") && e.contains("memory budget of 67.1 MB"),
        "{e}"
    );
    assert!(rt.eval("zeros(1000).len()").is_ok());
    // Rhai's own values are bounded by the same budget.
    let e = rt
        .eval("let s = \"xxxxxxxx\"; loop { s += s; }")
        .unwrap_err()
        .message;
    assert!(
        e.contains("Length of string too large (the memory budget of 67.1 MB allows strings of 67108864 bytes"),
        "{e}"
    );
    let e = rt
        .eval("let a = [1]; loop { a += a; }")
        .unwrap_err()
        .message;
    assert!(
        e.contains("Size of array/BLOB too large") && e.contains("arrays of 4194304 values"),
        "{e}"
    );
    // A picture's pixel buffer is a request too, refused before any file.
    let d = TempDir::new("picture");
    let png = d.join("big.png");
    let e = rt
        .eval(&format!(
            "plot_curves([curve(#{{ x: [0, 1], mean: [0.0, 1.0] }})], {:?}, #{{ width: 16384, height: 16384 }})",
            png.display().to_string()
        ))
        .unwrap_err()
        .message;
    assert!(
        e.contains("a 16384 × 16384 picture would need 805.3 MB") && e.contains("memory budget"),
        "{e}"
    );
    assert!(std::fs::read_dir(d.path()).unwrap().next().is_none());
    // A reward closure runs on rayon's threads: the budget holds there too.
    let e = rt
        .eval(
            r#"let tk = task(#{ context_dim: 0, param_dim: 1,
                                reward: |s, th| { let z = zeros(20000000); -th[0] * th[0] } });
            let pol = linear_gaussian(#{ mean: [0], std: 1, context_dim: 0 });
            learn(tk, pol, reps(), #{ iterations: 1, episodes: 16 })"#,
        )
        .unwrap_err()
        .message;
    assert!(
        e.contains("zeros(n) would need 160.0 MB") && e.contains("memory budget"),
        "{e}"
    );
    // Without a budget the same requests are granted.
    let mut free = Runtime::new();
    assert!(free.eval("eye(5000).rows()").is_ok());
}

fn modpol(args: &[&str], cwd: &Path) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_modpol"))
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn the_sandbox_and_max_memory_flags_as_a_user_gives_them() {
    let base = TempDir::new("cli");
    let scripts = base.join("scripts");
    let out = base.join("out");
    std::fs::create_dir_all(&scripts).unwrap();
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(scripts.join("helpers.rhai"), "fn twice(x) { 2 * x }").unwrap();
    std::fs::write(
        scripts.join("ok.rhai"),
        "import \"helpers\" as h;\nsave(vec([h::twice(1)]), \"out/v.json\");\nprint(load(\"out/v.json\")[0]);\n",
    )
    .unwrap();
    std::fs::write(
        scripts.join("escape.rhai"),
        "save(vec([1]), \"scripts/copy.json\");\n",
    )
    .unwrap();
    std::fs::write(
        scripts.join("etc.rhai"),
        "print(load_demos(\"/etc/hostname\"));\n",
    )
    .unwrap();

    // Relative paths are relative to the working folder, as without a sandbox.
    let (code, stdout, err) = modpol(&["--sandbox", "out", "run", "scripts/ok.rhai"], base.path());
    assert_eq!(code, 0, "{err}");
    assert_eq!(stdout.trim(), "2.0");
    assert!(out.join("v.json").is_file());

    // The script's own folder is readable (its imports), not writable.
    let (code, _, err) = modpol(
        &["--sandbox", "out", "run", "scripts/escape.rhai"],
        base.path(),
    );
    assert_eq!(code, 1);
    assert!(
        err.contains("scripts/escape.rhai:1:1: save: refused to write \"scripts/copy.json\""),
        "{err}"
    );
    assert!(!scripts.join("copy.json").exists());

    let (code, _, err) = modpol(
        &["--sandbox", "out", "run", "scripts/etc.rhai"],
        base.path(),
    );
    assert_eq!(code, 1);
    assert!(
        err.contains("load_demos: refused to read \"/etc/hostname\""),
        "{err}"
    );
    let host = std::fs::read_to_string("/etc/hostname").unwrap_or_default();
    if !host.trim().is_empty() {
        assert!(!err.contains(host.trim()), "{err}");
    }

    // Usage errors: exit status 2 and a message saying what was expected.
    let (code, _, err) = modpol(
        &["--sandbox", "missing", "run", "scripts/ok.rhai"],
        base.path(),
    );
    assert_eq!(code, 2);
    assert!(
        err.contains("--sandbox: missing: cannot be a sandbox folder"),
        "{err}"
    );
    for bad in ["12Q", "lots", "0"] {
        let (code, _, err) = modpol(
            &["--max-memory", bad, "run", "scripts/ok.rhai"],
            base.path(),
        );
        assert_eq!(code, 2, "{bad}");
        assert!(err.contains("--max-memory") && err.contains(bad), "{err}");
    }
    let (code, _, err) = modpol(
        &["--max-memory", "1G", "run", "scripts/ok.rhai"],
        base.path(),
    );
    assert_eq!(code, 0, "{err}");
    std::fs::write(scripts.join("big.rhai"), "let m = zeros(20000, 20000);\n").unwrap();
    let (code, _, err) = modpol(
        &["--max-memory", "1G", "run", "scripts/big.rhai"],
        base.path(),
    );
    assert_eq!(code, 1);
    assert!(
        err.contains("zeros(rows, cols) would need 3.2 GB") && err.contains("budget of 1.1 GB"),
        "{err}"
    );
}

#[path = "../examples/sandbox.rs"]
#[allow(dead_code)] // its main is the example's, not the test's
mod example;

#[test]
fn the_example_host_reports_each_refusal_to_the_author() {
    for (name, src) in example::SAMPLES {
        let res = example::run_untrusted(src, name);
        match *name {
            "fits-a-promp.rhai" => assert!(res.is_ok(), "{res:?}"),
            "reads-a-file.rhai" => {
                let e = res.unwrap_err();
                assert!(e.starts_with("reads-a-file.rhai:1:9: load_demos: refused to read \"/etc/passwd\": this script has no file access"), "{e}");
                assert!(!e.contains("root:"), "{e}");
            }
            "takes-800-mb.rhai" => {
                let e = res.unwrap_err();
                assert!(
                    e.contains("takes-800-mb.rhai:1:9: zeros(n) would need 800.0 MB")
                        && e.contains("budget of 268.4 MB"),
                    "{e}"
                );
            }
            "never-ends.rhai" => {
                let e = res.unwrap_err();
                assert!(
                    e.contains("never-ends.rhai:2:") && e.contains("past its wall-clock deadline"),
                    "{e}"
                );
            }
            other => panic!("a sample without a check: {other}"),
        }
    }
}

/// A task whose rollouts ask for 8 MB and count the grants, and note the
/// threads they ran on.
struct Probe {
    granted: AtomicUsize,
    threads: std::sync::Mutex<std::collections::HashSet<std::thread::ThreadId>>,
}

impl modpol::task::Task for Probe {
    fn name(&self) -> String {
        "probe".into()
    }
    fn context_dim(&self) -> usize {
        0
    }
    fn param_dim(&self) -> usize {
        1
    }
    fn sample_context(&self, _: &mut modpol::rng::Rng) -> modpol::math::Vector {
        modpol::math::Vector::zeros(0)
    }
    fn rollout(
        &self,
        _: &modpol::math::Vector,
        _: &modpol::math::Vector,
        _: &mut modpol::rng::Rng,
    ) -> modpol::Result<modpol::task::Outcome> {
        if modpol::memory::check("probe", &[1 << 20], 8).is_ok() {
            self.granted.fetch_add(1, Ordering::SeqCst);
        }
        self.threads
            .lock()
            .unwrap()
            .insert(std::thread::current().id());
        // Long enough that rayon's workers take episodes from the caller.
        std::thread::sleep(std::time::Duration::from_millis(1));
        Ok(modpol::task::Outcome::default())
    }
}

#[test]
fn the_budget_is_handed_to_the_rayon_workers_of_the_learning_loop() {
    use modpol::math::features::Features;
    use modpol::math::{Matrix, Vector};
    let policy = modpol::policy::linear_gaussian::LinearGaussian::from_mean(
        Vector::zeros(1),
        Matrix::identity(1, 1),
        0,
        Features::Constant,
    )
    .unwrap();
    let probe = Probe {
        granted: AtomicUsize::new(0),
        threads: Default::default(),
    };
    let episodes = 256;
    modpol::memory::with_budget(Some(1 << 20), || {
        modpol::experiment::runner::evaluate(&probe, &policy, episodes, 0).unwrap()
    });
    let threads = probe.threads.lock().unwrap().len();
    if rayon::current_num_threads() > 1 {
        assert!(threads > 1, "every episode ran on one thread");
    }
    assert_eq!(probe.granted.load(Ordering::SeqCst), 0, "{threads} threads");
    // Without the budget every episode's request is granted.
    modpol::experiment::runner::evaluate(&probe, &policy, episodes, 0).unwrap();
    assert_eq!(probe.granted.load(Ordering::SeqCst), episodes);
}

#[test]
fn the_readme_says_what_a_sandboxed_script_may_do_with_every_file_function() {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let start = readme
        .find("## Running untrusted scripts")
        .expect("the README has the section");
    let section = &readme[start..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |i| i + 3)];
    for (func, ..) in FILE_CALLS {
        assert!(section.contains(func), "the section does not name {func}");
    }
    for flag in ["--sandbox DIR", "--max-memory SIZE"] {
        assert!(readme.contains(flag), "the README does not list {flag}");
    }
    // The flags the README lists are the ones the binary takes.
    let help = Command::new(env!("CARGO_BIN_EXE_modpol"))
        .arg("--help")
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    for flag in ["--sandbox <DIR>", "--max-memory <SIZE>"] {
        assert!(help.contains(flag), "{help}");
    }
}

/// A sweep's store is read and written file by file: a symlink planted
/// inside a store in R, pointing out of it, makes `results` and `sweep`
/// refuse the store instead of following it.
#[test]
fn a_symlink_inside_a_store_is_refused() {
    let base = TempDir::new("store");
    let r = base.join("r");
    let out = base.join("out");
    std::fs::create_dir_all(&r).unwrap();
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("secret.json"), "{\"marker\": \"S3CR3T\"}").unwrap();
    let store = r.join("s");
    let sweep = format!(
        "sweep(#{{ grid: #{{ a: [1] }}, out: {:?} }}, |cfg, seed| 1.0)",
        store.display().to_string()
    );
    let sandbox = FileAccess::roots(&[] as &[&Path], &[&r]).unwrap();
    let _ = runtime(sandbox.clone()).eval(&sweep).unwrap();
    let config = std::fs::read_dir(&store)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.is_dir())
        .unwrap();
    std::os::unix::fs::symlink(out.join("secret.json"), config.join("7.json")).unwrap();
    let read = format!("results({:?})", store.display().to_string());
    for (func, src) in [("results", read.as_str()), ("sweep", sweep.as_str())] {
        let e = runtime(sandbox.clone()).eval(src).unwrap_err().message;
        assert!(e.contains(&format!("{func}: refused to")), "{func}: {e}");
        assert!(e.contains("7.json") && !e.contains("S3CR3T"), "{func}: {e}");
    }
    // Without a sandbox the store is read as it is (the link is no run file).
    assert!(Runtime::new().eval(&read).is_ok());
}
