//! A seeded sample of the script-surface fuzzer (issue 13, item 4): every
//! documented function is called with typical valid arguments once per
//! candidate receiver type, then with a seeded sample of bad and edge-case
//! arguments, each case in a child process with a wall-clock and memory
//! limit. The test fails on any crash, abort, hang, internal error or error
//! without a `FILE:LINE:COL:` position, and on any documented function that
//! no case reached. The full run is `cargo run --example fuzz_surface -- N`.
//!
//! The child processes are this test binary itself, started on the
//! `fuzz_child` test with an environment variable set; that test does nothing
//! in a normal run.

#[path = "../examples/fuzz_surface/fuzz.rs"]
mod fuzz;

use fuzz::CaseLimits;
use std::process::Command;
use std::time::{Duration, Instant};

/// Set in the environment of the child processes.
const CHILD_ENV: &str = "MODPOL_FUZZ_SURFACE_CHILD";

/// Random cases in the sample, after the other passes. Measured in the dev
/// profile on 2 cores shared with other builds: with 6000 random cases
/// (6934 in all) the sample took 52 s at a moderate load, 30 s of it the
/// 10 s limits of its 3 hangs, and 596 s while the machine was reclaiming
/// memory at a load average of 9. 3000 keeps a wide margin under the two
/// minutes the suite allows (each hang costs twice the limit: it is retried).
const SAMPLE: usize = 3000;

/// The sample's seed (fixed: the same cases every run).
const SEED: u64 = 13;

/// The entry point of the child processes; a no-op unless started as one.
#[test]
fn fuzz_child() {
    if std::env::var_os(CHILD_ENV).is_some() {
        fuzz::child_main(&CaseLimits {
            wall: Duration::from_secs(10),
            ..CaseLimits::default()
        });
    }
}

/// Run `cases` in child processes (this binary, on `fuzz_child`), with the
/// fixtures written into their folder; print the summary.
fn run(cases: &[fuzz::Case], fixtures: &[fuzz::Fixture]) -> Vec<fuzz::Outcome> {
    let dir = tempfile::tempdir().unwrap();
    fuzz::write_fixtures(dir.path(), fixtures);
    let exe = std::env::current_exe().unwrap();
    let make = || {
        let mut c = Command::new(&exe);
        c.args([
            "fuzz_child",
            "--exact",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env(CHILD_ENV, "1")
        .env("RUST_BACKTRACE", "0")
        .current_dir(dir.path());
        c
    };
    let start = Instant::now();
    // 10 s rather than the example's 5: valid edge work such as
    // `controller.simulate(100000)` takes almost 5 s on an idle machine, and
    // the suite shares the machine with builds.
    let limits = CaseLimits {
        wall: Duration::from_secs(10),
        ..CaseLimits::default()
    };
    let outcomes = fuzz::run_cases(cases, &make, &limits, &mut |_, _, _| {});
    println!(
        "{} cases in {:.1} s\n{}",
        cases.len(),
        start.elapsed().as_secs_f64(),
        fuzz::summary(cases, &outcomes)
    );
    outcomes
}

/// Every documented form parsed, and the forms with their candidate types.
fn forms(rt: &modpol::Runtime) -> Vec<fuzz::Form> {
    let (forms, unparsed) = fuzz::surface::forms(rt);
    // A signature the parser does not understand would silently go unfuzzed.
    assert!(
        unparsed.is_empty(),
        "signatures the fuzzer cannot parse (extend examples/fuzz_surface/surface.rs):\n{}",
        unparsed.join("\n")
    );
    forms
}

/// Panic listing the failing cases, if any.
fn assert_no_failures(
    cases: &[fuzz::Case],
    outcomes: &[fuzz::Outcome],
    fixtures: &[fuzz::Fixture],
) {
    let failing = outcomes.iter().filter(|o| o.class.is_failure()).count();
    assert!(
        failing == 0,
        "{failing} failing fuzz cases (save a source as case.rhai and `modpol run case.rhai`):\n{}",
        fuzz::failures(cases, outcomes, fixtures)
    );
}

/// The deterministic pass alone (every documented form once per candidate
/// receiver type, typical valid arguments; a few seconds): every documented
/// function is reached by some case — whatever it then says about its
/// arguments — so a new function whose receiver or arguments the tables
/// cannot build is noticed, and valid calls neither crash nor hang.
#[test]
fn every_documented_function_is_reached() {
    let rt = modpol::Runtime::new();
    let forms = forms(&rt);
    let cases = fuzz::coverage_cases(&forms);
    let outcomes = run(&cases, &[]);
    let unreached = fuzz::unreached(&forms, &cases, &outcomes, rt.docs().entries().len());
    let names: Vec<String> = unreached
        .iter()
        .map(|i| rt.docs().entries()[*i].signature.clone())
        .collect();
    assert!(
        names.is_empty(),
        "documented functions no fuzz case reached (teach examples/fuzz_surface/surface.rs to build their receivers or arguments):\n{}",
        names.join("\n")
    );
    assert_no_failures(&cases, &outcomes, &[]);
}

/// The seeded sample: the deterministic pass, deep nesting, import cycles,
/// save/load round trips, corrupted saved files, and `SAMPLE` random cases of
/// bad and edge-case arguments. Zero crashes, aborts, hangs, internal errors,
/// errors without a position and lost data.
#[test]
fn fuzz_surface_sample() {
    let rt = modpol::Runtime::new();
    let forms = forms(&rt);
    let fixtures = fuzz::fixtures();
    let mut cases = fuzz::coverage_cases(&forms);
    cases.extend(fuzz::structural_cases());
    cases.extend(fuzz::roundtrip_cases());
    cases.extend(fuzz::fixture_cases(&forms, &fixtures, SEED));
    cases.extend(fuzz::random_cases(&forms, SAMPLE, SEED));
    let outcomes = run(&cases, &fixtures);
    assert_no_failures(&cases, &outcomes, &fixtures);
    let unreached = fuzz::unreached(&forms, &cases, &outcomes, rt.docs().entries().len());
    assert!(
        unreached.is_empty(),
        "unreached documented entries: {unreached:?}"
    );
}

/// Same seed, same cases (and a different seed, different ones): a failing
/// case found by a run can be found again.
#[test]
fn cases_are_deterministic() {
    let rt = modpol::Runtime::new();
    let forms = forms(&rt);
    let sources = |seed| -> Vec<String> {
        let mut c = fuzz::random_cases(&forms, 300, seed);
        c.extend(fuzz::fixture_cases(&forms, &fuzz::fixtures(), seed));
        c.into_iter().map(|c| c.source).collect()
    };
    assert_eq!(sources(5), sources(5));
    assert_ne!(sources(5), sources(6));
}
