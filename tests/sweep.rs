//! Parameter sweeps as a user runs them: `sweep(...)` in scripts, sharding
//! with `--shard`, resuming after kill -9, failed runs, `modpol sweep
//! status|collect`, `results(DIR)`, `modpol submit --dry-run`, and the
//! shipped sweep script.

mod common;

use common::store_files;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn modpol() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_modpol"));
    c.env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_ARRAY_TASK_COUNT")
        .env_remove("SLURM_ARRAY_TASK_MIN");
    c
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn write(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p
}

fn run(script: &Path, extra: &[&str]) -> Output {
    modpol()
        .arg("--quiet")
        .arg("run")
        .arg(script)
        .args(extra)
        .output()
        .unwrap()
}

/// A sweep of real learning runs: a 2-value grid times a 2-entry list, 3
/// repetitions (12 runs), into ARGS[0].
const LEARN_SWEEP: &str = r#"
let task = contextual_quadratic(#{ context_dim: 2, param_dim: 3, seed: 1 });
let policy = linear_gaussian(#{ mean: zeros(3), std: 1.0, context_dim: 2, features: "linear" });
let res = sweep(#{
    name: "t", grid: #{ epsilon: [0.5, 1.0] }, list: #{ episodes: [10, 14], tag: ["a", "b"] },
    repetitions: 3, seed: 5, out: ARGS[0],
}, |cfg, seed| {
    learn(task, policy, reps(#{ epsilon: cfg.epsilon }),
          #{ iterations: 2, episodes: cfg.episodes, seed: seed, eval_episodes: 5 })
});
print(res.runs.len());
"#;

fn run_files(dir: &Path) -> Vec<PathBuf> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            for f in std::fs::read_dir(&p).unwrap() {
                let f = f.unwrap().path();
                let n = f.file_name().unwrap().to_string_lossy().into_owned();
                if !n.starts_with('.')
                    && n.ends_with(".json")
                    && !n.contains(".meta")
                    && !n.contains(".failed")
                {
                    v.push(f);
                }
            }
        }
    }
    v.sort();
    v
}

#[test]
fn sharded_runs_in_any_order_give_the_unsharded_store_bit_for_bit() {
    let d = tempfile::tempdir().unwrap();
    let s = write(d.path(), "s.rhai", LEARN_SWEEP);
    let whole = d.path().join("whole");
    let o = run(&s, &[whole.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(text(&o.stdout).trim(), "12");
    let reference = store_files(&whole);
    assert_eq!(run_files(&whole).len(), 12);
    // Every configuration has its own folder and one file per repetition,
    // plus sweep.json.
    assert_eq!(reference.len(), 13, "{:?}", reference.keys());

    for n in 1..=3usize {
        let out = d.path().join(format!("shards{n}"));
        // The shards in reverse order, each a separate process.
        for i in (0..n).rev() {
            let o = run(&s, &["--shard", &format!("{i}/{n}"), out.to_str().unwrap()]);
            assert!(o.status.success(), "{i}/{n}: {}", text(&o.stderr));
            if i == n - 1 {
                // The first shard run alone holds its share of the runs.
                assert_eq!(run_files(&out).len(), (12 + n - 1 - i) / n, "shard {i}/{n}");
            }
        }
        assert_eq!(store_files(&out), reference, "{n} shards");
    }

    // --shard auto reads SLURM's array variables (an array starting at 3).
    let auto = d.path().join("auto");
    let o = modpol()
        .args(["--quiet", "run"])
        .arg(&s)
        .args(["--shard", "auto", "--"])
        .arg(&auto)
        .env("SLURM_ARRAY_TASK_ID", "4")
        .env("SLURM_ARRAY_TASK_COUNT", "4")
        .env("SLURM_ARRAY_TASK_MIN", "3")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let mine = store_files(&auto);
    // Shard 1/4 of 12 runs: indices 1, 5, 9, each identical to the reference.
    assert_eq!(mine.len(), 4);
    for (k, v) in &mine {
        assert_eq!(reference.get(k), Some(v), "{k}");
    }

    // Two stores of the same sweep collect to identical tables.
    for dir in [&whole, &d.path().join("shards3")] {
        let o = modpol()
            .args(["sweep", "collect"])
            .arg(dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o.stderr));
        assert!(
            text(&o.stdout).starts_with("12 runs written"),
            "{}",
            text(&o.stdout)
        );
    }
    for f in ["results.csv", "results.json"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(d.path().join("shards3").join(f)).unwrap(),
            "{f}"
        );
    }
    let csv = std::fs::read_to_string(whole.join("results.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "epsilon,episodes,tag,rep,seed,final_return,curve_x,curve_mean,curve_std"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 12);
    // Sorted by configuration, then repetition.
    assert_eq!(
        rows.iter()
            .map(|r| format!("{}/{}/{}", r[0], r[1], r[3]))
            .take(4)
            .collect::<Vec<_>>(),
        ["0.5/10/0", "0.5/10/1", "0.5/10/2", "0.5/14/0"]
    );
    // A learn run's curve has iterations + 1 points (x = 0, 10, 20 for episodes 10).
    assert_eq!(rows[0][6], "0.0 10.0 20.0");
    // The seeds are those the runs were given (all different).
    let mut seeds: Vec<&str> = rows.iter().map(|r| r[4]).collect();
    seeds.sort();
    seeds.dedup();
    assert_eq!(seeds.len(), 12);
}

/// A slow sweep (each run a few tenths of a second) to kill in the middle.
const SLOW_SWEEP: &str = r#"
let task = contextual_quadratic(#{ context_dim: 2, param_dim: 4, seed: 1 });
let policy = linear_gaussian(#{ mean: zeros(4), std: 1.0, context_dim: 2, features: "linear" });
sweep(#{ name: "slow", grid: #{ epsilon: [0.5, 1.0, 2.0] }, repetitions: 4, seed: 9, out: ARGS[0] },
      |cfg, seed| {
    let r = learn(task, policy, reps(#{ epsilon: cfg.epsilon }),
                  #{ iterations: 6, episodes: 60, seed: seed, eval_episodes: 20 });
    // Busy work in the script itself, so that each run takes a while.
    let s = 0.0;
    for i in 0..200000 { s += i; }
    r
});
"#;

#[test]
fn kill_9_mid_sweep_then_rerun_computes_only_what_was_missing() {
    let d = tempfile::tempdir().unwrap();
    let s = write(d.path(), "slow.rhai", SLOW_SWEEP);
    let killed = d.path().join("killed");
    let mut child = modpol()
        .args(["--quiet", "run"])
        .arg(&s)
        .arg(&killed)
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    let complete = |d: &Path| if d.exists() { run_files(d).len() } else { 0 };
    while complete(&killed) < 3 {
        assert!(
            t0.elapsed().as_secs() < 120,
            "the sweep wrote nothing in 2 minutes"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the sweep ended before it was killed"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let before: BTreeMap<PathBuf, (std::time::SystemTime, Vec<u8>)> = run_files(&killed)
        .into_iter()
        .map(|p| {
            let m = std::fs::metadata(&p).unwrap().modified().unwrap();
            let b = std::fs::read(&p).unwrap();
            (p, (m, b))
        })
        .collect();
    let done = before.len();
    assert!(
        (3..12).contains(&done),
        "{done} runs were complete when killed"
    );

    // A half-written result (a file cut short, as a writer without the
    // atomic rename would leave) and a stray temporary file: neither counts.
    let some_dir = before
        .keys()
        .next()
        .unwrap()
        .parent()
        .unwrap()
        .to_path_buf();
    let missing_rep = (0..4).find(|r| !some_dir.join(format!("{r}.json")).exists());
    let cut = missing_rep.map(|r| some_dir.join(format!("{r}.json")));
    if let Some(cut) = &cut {
        let whole = std::fs::read(before.keys().next().unwrap()).unwrap();
        std::fs::write(cut, &whole[..whole.len() / 2]).unwrap();
    }
    std::fs::write(some_dir.join(".3.json.tmp99999"), b"{\"type\": \"SweepR").unwrap();
    let st = modpol()
        .args(["sweep", "status"])
        .arg(&killed)
        .output()
        .unwrap();
    assert_eq!(
        st.status.code(),
        Some(1),
        "an incomplete store is not a success"
    );
    let st = text(&st.stdout);
    assert!(
        st.contains(&format!(
            "12 runs: {done} done, {} missing, 0 failed",
            12 - done
        )),
        "{st}"
    );

    // Rerun: only the missing runs are computed.
    let o = modpol()
        .args(["run"])
        .arg(&s)
        .arg(&killed)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let summary = text(&o.stderr);
    assert!(
        summary.contains(&format!("{done} already done, {} run, 0 failed", 12 - done)),
        "{summary}"
    );
    for (p, (m, b)) in &before {
        assert_eq!(
            std::fs::metadata(p).unwrap().modified().unwrap(),
            *m,
            "{} was rewritten",
            p.display()
        );
        assert_eq!(&std::fs::read(p).unwrap(), b);
    }

    let whole = d.path().join("whole");
    let o = run(&s, &[whole.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(store_files(&killed), store_files(&whole));
    let st = modpol()
        .args(["sweep", "status"])
        .arg(&killed)
        .output()
        .unwrap();
    assert!(st.status.success());
    assert!(text(&st.stdout).contains("12 runs: 12 done, 0 missing, 0 failed"));
}

#[test]
fn ctrl_c_stops_the_sweep_without_failing_the_remaining_runs() {
    let d = tempfile::tempdir().unwrap();
    // The time goes into `learn`, which reports Ctrl-C as an ordinary error
    // between two iterations.
    let s = write(
        d.path(),
        "learn.rhai",
        r#"
let task = contextual_quadratic(#{ context_dim: 2, param_dim: 4, seed: 1 });
let policy = linear_gaussian(#{ mean: zeros(4), std: 1.0, context_dim: 2, features: "linear" });
sweep(#{ name: "long", grid: #{ epsilon: [0.5, 1.0, 2.0] }, repetitions: 4, seed: 9, out: ARGS[0] },
      |cfg, seed| learn(task, policy, reps(#{ epsilon: cfg.epsilon }),
                        #{ iterations: 200, episodes: 200, seed: seed, eval_episodes: 20 }));
"#,
    );
    let out = d.path().join("store");
    let child = modpol()
        .arg("run")
        .arg(&s)
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !out.exists() || run_files(&out).is_empty() {
        assert!(
            t0.elapsed().as_secs() < 120,
            "the sweep wrote nothing in 2 minutes"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let ok = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let st = modpol()
        .args(["sweep", "status"])
        .arg(&out)
        .output()
        .unwrap();
    let st = text(&st.stdout);
    let total = st.lines().find(|l| l.starts_with("12 runs: ")).unwrap();
    assert!(
        total.ends_with(" missing, 0 failed"),
        "an interrupted run is missing, not failed:\n{st}"
    );
    assert!(!st.contains("12 runs: 12 done"), "{st}");
}

#[test]
fn a_failing_configuration_is_recorded_and_the_others_still_run() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("store");
    let s = write(
        d.path(),
        "fail.rhai",
        r#"let res = sweep(#{ name: "f", grid: #{ a: [1, 2, 3] }, repetitions: 2, seed: 1, out: ARGS[0] },
    |cfg, seed| {
        if cfg.a == 2 {
            throw `a = ${cfg.a} is not allowed`;
        }
        #{ final_return: cfg.a * 10 + cfg.rep }
    });
print(res.runs.len());
for f in res.failed { print(`${f.label} ${f.rep}: ${f.error}`); }
"#,
    );
    let o = run(&s, &[out.to_str().unwrap()]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "a failed run makes the exit status non-zero"
    );
    let printed = text(&o.stdout);
    let mut lines = printed.lines();
    assert_eq!(lines.next(), Some("4"), "the other configurations ran");
    // The script sees the failures too, with their errors (and call chains).
    let failed: Vec<&str> = lines.filter(|l| l.starts_with("a = ")).collect();
    assert_eq!(failed.len(), 2, "{printed}");
    for (rep, l) in failed.iter().enumerate() {
        assert!(l.starts_with(&format!("a = 2 {rep}: ")), "{printed}");
        assert!(
            l.contains("fail.rhai:4:") && l.contains("a = 2 is not allowed"),
            "{printed}"
        );
    }
    assert!(
        text(&o.stderr).contains("2 sweep runs failed"),
        "{}",
        text(&o.stderr)
    );
    let st = modpol()
        .args(["sweep", "status"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(1));
    let st = text(&st.stdout);
    assert!(st.contains("a = 2: 0 done, 0 missing, 2 failed"), "{st}");
    assert!(st.contains("a = 1: 2 done, 0 missing, 0 failed"), "{st}");
    // The error carries the script's place.
    assert!(
        st.contains("rep 0 failed: ") && st.contains("fail.rhai:4:"),
        "{st}"
    );
    assert!(st.contains("a = 2 is not allowed"), "{st}");
    assert!(st.contains("6 runs: 4 done, 0 missing, 2 failed"), "{st}");
    // The failure file holds the whole call chain, the closure named as such.
    let failed: Vec<PathBuf> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path().join("0.failed.json"))
        .filter(|p| p.exists())
        .collect();
    assert_eq!(failed.len(), 1);
    let f = std::fs::read_to_string(&failed[0]).unwrap();
    assert!(
        f.contains("in the closure, called at") && !f.contains("anon$"),
        "{f}"
    );
    // A rerun tries the failed runs again (and only those).
    let o = modpol().arg("run").arg(&s).arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("4 already done, 0 run, 2 failed"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn results_in_a_script_give_mean_and_std_per_configuration() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("store");
    let s = write(
        d.path(),
        "r.rhai",
        r#"sweep(#{ name: "r", grid: #{ a: [10, 2] }, repetitions: 3, seed: 1, out: ARGS[0] },
    |cfg, seed| {
        #{ curve: curve(#{ x: [0, 1], mean: [cfg.a, cfg.a + cfg.rep] }), seed_ok: seed >= 0 }
    });
let r = results(ARGS[0]);
for g in r.configs {
    print(`${g.label} ${g.reps} ${g.final_return} ${g.final_std} ${g.curve.mean[1]} ${g.curve.std[1]}`);
}
for row in r.runs {
    print(`${row.config.a} ${row.rep} ${row.final_return} ${row.result.seed_ok}`);
}
"#,
    );
    let o = run(&s, &[out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let lines: Vec<String> = text(&o.stdout).lines().map(str::to_string).collect();
    // Sorted by value (2 before 10); the final return is the curve's last
    // mean, a + rep: mean a + 1, std 1 over reps 0, 1, 2.
    assert_eq!(lines[0], "a = 2 3 3.0 1.0 3.0 1.0");
    assert_eq!(lines[1], "a = 10 3 11.0 1.0 11.0 1.0");
    assert_eq!(
        lines[2..5],
        ["2 0 2.0 true", "2 1 3.0 true", "2 2 4.0 true"]
    );
    assert_eq!(lines.len(), 8);
}

#[test]
fn bad_sweeps_and_shards_are_refused_with_what_was_expected() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("store");
    let case = |body: &str| -> String {
        let s = write(d.path(), "bad.rhai", body);
        let o = run(&s, &[out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(1), "{body}");
        text(&o.stderr)
    };
    let e = case("sweep(#{ grid: #{}, out: ARGS[0] }, |c, s| 1);");
    assert!(
        e.contains("bad.rhai:1:") && e.contains("no configurations"),
        "{e}"
    );
    let e = case("sweep(#{ grid: #{ a: [] }, out: ARGS[0] }, |c, s| 1);");
    assert!(e.contains("grid key `a` has no values"), "{e}");
    let e = case("sweep(#{ list: #{ a: [1, 2], b: [1, 2, 3] }, out: ARGS[0] }, |c, s| 1);");
    assert!(e.contains("`a` has 2 values and `b` has 3"), "{e}");
    let e = case("sweep(#{ grid: #{ a: [1] } }, |c, s| 1);");
    assert!(e.contains("option `out`"), "{e}");
    let e = case("sweep(#{ grid: #{ a: [1] }, outt: 1 }, |c, s| 1);");
    assert!(e.contains("outt"), "{e}");
    // A result no file can hold fails that run (recorded), not the script.
    let e = case("sweep(#{ grid: #{ a: [1] }, out: ARGS[0] }, |c, s| || 1);");
    assert!(e.contains("1 sweep run failed"), "{e}");
    let st = modpol()
        .args(["sweep", "status"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        text(&st.stdout).contains("cannot hold"),
        "{}",
        text(&st.stdout)
    );
    // The failed run above left a store of that sweep: a different one is refused.
    let e = case("sweep(#{ grid: #{ a: [1, 2] }, out: ARGS[0] }, |c, s| 1);");
    assert!(
        e.contains("different sweep") && e.contains("`grid.a` is [1] there but [1,2] here"),
        "{e}"
    );
    let e = case("sweep(#{ grid: #{ a: [1] }, seed: 3, out: ARGS[0] }, |c, s| 1);");
    assert!(e.contains("different sweep") && e.contains("`seed`"), "{e}");

    let s = write(d.path(), "ok.rhai", "print(1);");
    for bad in ["3/2", "0/0", "1", "x/2"] {
        let o = run(&s, &["--shard", bad]);
        assert_eq!(o.status.code(), Some(2), "{bad}");
        assert!(
            text(&o.stderr).contains("--shard must be I/N"),
            "{bad}: {}",
            text(&o.stderr)
        );
    }
    let o = run(&s, &["--shard", "auto"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("SLURM_ARRAY_TASK_ID"),
        "{}",
        text(&o.stderr)
    );
    let o = modpol()
        .args(["sweep", "status"])
        .arg(d.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("not a sweep store"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn submit_dry_run_prints_a_job_array_of_the_script() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "s.rhai", LEARN_SWEEP);
    let o = modpol()
        .current_dir(d.path())
        .args([
            "--seed",
            "7",
            "--timeout",
            "60",
            "submit",
            "s.rhai",
            "--array",
            "4",
            "--cpus",
            "2",
            "--mem",
            "1G",
            "--time",
            "0:10:00",
            "--partition",
            "debug",
            "--dry-run",
            "--",
            "store dir",
            "--out=res",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let script = text(&o.stdout);
    let dir = d.path().canonicalize().unwrap();
    let bin = Path::new(env!("CARGO_BIN_EXE_modpol"));
    assert!(bin.is_absolute());
    let expected = format!(
        "#!/bin/bash\n\
         #SBATCH --job-name=modpol-s\n\
         #SBATCH --array=0-3\n\
         #SBATCH --cpus-per-task=2\n\
         #SBATCH --mem=1G\n\
         #SBATCH --time=0:10:00\n\
         #SBATCH --partition=debug\n\
         #SBATCH --output={d}/res/logs/%A_%a.out\n\
         #SBATCH --error={d}/res/logs/%A_%a.err\n\
         set -eu\n\
         cd {d}\n\
         exec {bin} --quiet --seed=7 --timeout=60 run {d}/s.rhai --shard auto -- 'store dir' --out=res\n",
        d = dir.display(),
        bin = bin.display()
    );
    assert_eq!(script, expected);
    assert!(!dir.join("res").exists(), "a dry run writes nothing");

    // Without SLURM the submission says so.
    let o = modpol()
        .current_dir(d.path())
        .env("PATH", d.path())
        .args(["submit", "s.rhai", "--array", "2", "--logs", "logs"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("cannot run sbatch"),
        "{}",
        text(&o.stderr)
    );
    let o = modpol()
        .current_dir(d.path())
        .args(["submit", "s.rhai", "--array", "0", "--dry-run"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("--array must be between 1"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn the_epsilon_sweep_script_stores_twenty_runs_and_plots_them() {
    let run = common::run_script("sweep_reps_epsilon.rhai");
    let store = run.path().join("sweep_reps_epsilon_quick");
    assert_eq!(run_files(&store).len(), 20);
    assert!(run.path().join("sweep_reps_epsilon.png").is_file());
    let lines: Vec<&str> = run
        .stdout
        .lines()
        .filter(|l| l.contains("epsilon = "))
        .collect();
    assert_eq!(lines.len(), 4, "{}", run.stdout);
    assert!(
        lines[0].contains("epsilon = 0.25") && lines[3].contains("epsilon = 2.0"),
        "{}",
        run.stdout
    );
    assert!(run.stdout.contains("over 5 repetitions"));
    let o = modpol()
        .arg("check")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/sweep_reps_epsilon.rhai"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
}
