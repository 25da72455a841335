//! Fuzz the script surface: call every documented function with generated bad
//! and edge-case arguments and classify what happens (issue 13, item 4).
//!
//! ```text
//! cargo run --example fuzz_surface -- N [--seed S] [--only NAME] [--wall SECS]
//!                                       [--findings FILE] [--no-coverage] [--show CLASS]
//! ```
//!
//! The functions and their signatures come from the runtime's registry, so a
//! new function is fuzzed without touching this program. First a coverage pass
//! calls every form once per candidate receiver type with typical valid
//! arguments; then (without `--only`) deep nesting, import cycles, save/load
//! round trips of every buildable value and loads of corrupted saved files;
//! then `N` seeded random cases (same seed, same cases). Each case runs in a
//! child process (this program re-executed with `--child`), with a
//! wall-clock limit (default 5 s; a case that times out is retried once in a
//! fresh child before it counts as a hang), a 2 GiB address-space limit and
//! the runtime's own limits; a child that dies or hangs is recorded and
//! replaced. `--findings FILE` writes the failures grouped by class,
//! function and message as Markdown; `--show CLASS` lists the cases of a
//! non-failing class too (`--show clean` to check the tables' valid values). The summary counts every class per domain; every
//! failing case is printed with its source, which reproduces it with
//! `modpol run case.rhai`. The exit code is 1 if any case failed.

mod fuzz;

use fuzz::CaseLimits;
use std::process::Command;
use std::time::{Duration, Instant};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut limits = CaseLimits::default();
    let flag = |name: &str| -> Option<String> {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    if let Some(w) = flag("--wall") {
        limits.wall = Duration::from_secs_f64(w.parse().expect("--wall SECS"));
    }
    if args.iter().any(|a| a == "--child") {
        fuzz::child_main(&limits);
        return;
    }
    let n: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(1000);
    let seed: u64 = flag("--seed")
        .map(|s| s.parse().expect("--seed S"))
        .unwrap_or(0);
    let only = flag("--only");
    let findings = flag("--findings");
    let coverage = !args.iter().any(|a| a == "--no-coverage");

    let rt = modpol::Runtime::new();
    let (mut forms, unparsed) = fuzz::surface::forms(&rt);
    for u in &unparsed {
        eprintln!("warning: signature not understood, not fuzzed: {u}");
    }
    if let Some(name) = &only {
        forms.retain(|f| &f.name == name);
        if forms.is_empty() {
            eprintln!("no documented function is named {name}");
            std::process::exit(2);
        }
    }
    let mut cases = Vec::new();
    if coverage {
        cases.extend(fuzz::coverage_cases(&forms));
    }
    let n_cov = cases.len();
    let fixtures = fuzz::fixtures();
    if only.is_none() {
        cases.extend(fuzz::structural_cases());
        cases.extend(fuzz::roundtrip_cases());
        cases.extend(fuzz::fixture_cases(&forms, &fixtures, seed));
    }
    cases.extend(fuzz::random_cases(&forms, n, seed));
    eprintln!(
        "{} documented entries, {} forms; {} coverage cases + {} others, seed {seed}",
        rt.docs().entries().len(),
        forms.len(),
        n_cov,
        cases.len() - n_cov
    );

    // The tree the cases write files into (save, plots): a fresh temporary folder.
    let dir = tempfile::tempdir().expect("a temporary folder");
    fuzz::write_fixtures(dir.path(), &fixtures);
    let exe = std::env::current_exe().expect("the path of this program");
    let wall = limits.wall.as_secs_f64().to_string();
    let make = || {
        let mut c = Command::new(&exe);
        c.arg("--child")
            .arg("--wall")
            .arg(&wall)
            .current_dir(dir.path())
            .env("RUST_BACKTRACE", "0");
        c
    };
    let start = Instant::now();
    let mut progress = |k: usize, case: &fuzz::Case, o: &fuzz::Outcome| {
        if o.class.is_failure() {
            eprintln!(
                "[{k}] {} {}: {}",
                o.class.label(),
                case.name,
                o.detail.lines().next().unwrap_or("")
            );
        } else if (k + 1).is_multiple_of(200) {
            eprintln!("[{}] {:.0} s", k + 1, start.elapsed().as_secs_f64());
        }
    };
    let outcomes = fuzz::run_cases(&cases, &make, &limits, &mut progress);
    let secs = start.elapsed().as_secs_f64();

    println!("{}", fuzz::failures(&cases, &outcomes, &fixtures));
    // `--show clean` (or any class label) lists those cases too, to check
    // that the generator's valid values really are valid.
    if let Some(show) = flag("--show") {
        for (c, o) in cases.iter().zip(&outcomes) {
            if o.class.label() == show {
                println!(
                    "--- {} {}: {}\n{}",
                    show,
                    c.name,
                    o.detail.lines().next().unwrap_or(""),
                    c.source.trim()
                );
            }
        }
    }
    println!("{}", fuzz::summary(&cases, &outcomes));
    let fails = outcomes.iter().filter(|o| o.class.is_failure()).count();
    println!(
        "{} cases in {secs:.1} s ({:.1} ms per case), {fails} failing",
        cases.len(),
        1000.0 * secs / cases.len().max(1) as f64
    );
    println!(
        "slowest cases that did not hang:\n{}",
        fuzz::slowest(&cases, &outcomes, 5)
    );
    let unreached = fuzz::unreached(&forms, &cases, &outcomes, rt.docs().entries().len());
    let unreached: Vec<_> = unreached
        .iter()
        .filter(|i| forms.iter().any(|f| f.entry == **i))
        .map(|i| rt.docs().entries()[*i].signature.clone())
        .collect();
    if !unreached.is_empty() {
        println!("never reached (every call was 'function not found'):");
        for u in &unreached {
            println!("  {u}");
        }
    }
    if let Some(path) = findings {
        let body = fuzz::grouped_failures(&cases, &outcomes, &fixtures);
        let text = format!(
            "# Fuzz findings\n\n`cargo run --example fuzz_surface -- {n} --seed {seed}`: {} cases in {secs:.0} s.\n\n```text\n{}```\n\n{body}",
            cases.len(),
            fuzz::summary(&cases, &outcomes)
        );
        std::fs::write(&path, text).expect("cannot write the findings file");
    }
    if fails > 0 {
        std::process::exit(1);
    }
}
