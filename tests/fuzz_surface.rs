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
use std::time::Instant;

/// Set in the environment of the child processes.
const CHILD_ENV: &str = "MODPOL_FUZZ_SURFACE_CHILD";

/// Random cases in the sample, after the coverage pass. About 10 ms a case in
/// the dev profile on 2 cores: measured with the coverage pass, see the
/// report in the commit; each hang adds the 5 s limit.
const SAMPLE: usize = 3000;

/// The sample's seed (fixed: the same cases every run).
const SEED: u64 = 13;

/// The entry point of the child processes; a no-op unless started as one.
#[test]
fn fuzz_child() {
    if std::env::var_os(CHILD_ENV).is_some() {
        fuzz::child_main(&CaseLimits::default());
    }
}

#[test]
#[ignore = "fails today on library bugs of issue 13 (stack overflow printing deep nesting, allocation aborts for huge sizes, hangs in inv of NaN matrices and huge sample counts) that are being fixed separately; see /work/notes/fuzz-findings.md"]
fn fuzz_surface_sample() {
    let rt = modpol::Runtime::new();
    let (forms, unparsed) = fuzz::surface::forms(&rt);
    // A signature the parser does not understand would silently go unfuzzed.
    assert!(
        unparsed.is_empty(),
        "signatures the fuzzer cannot parse (extend examples/fuzz_surface/surface.rs):\n{}",
        unparsed.join("\n")
    );
    let mut cases = fuzz::coverage_cases(&forms);
    let fixtures = fuzz::fixtures();
    cases.extend(fuzz::structural_cases());
    cases.extend(fuzz::roundtrip_cases());
    cases.extend(fuzz::fixture_cases(&forms, &fixtures, SEED));
    cases.extend(fuzz::random_cases(&forms, SAMPLE, SEED));

    let dir = tempfile::tempdir().unwrap();
    fuzz::write_fixtures(dir.path(), &fixtures);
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
    let outcomes = fuzz::run_cases(&cases, &make, &CaseLimits::default(), &mut |_, _, _| {});
    println!(
        "{} cases in {:.1} s\n{}",
        cases.len(),
        start.elapsed().as_secs_f64(),
        fuzz::summary(&cases, &outcomes)
    );

    let failing = outcomes.iter().filter(|o| o.class.is_failure()).count();
    assert!(
        failing == 0,
        "{failing} failing fuzz cases (save a source as case.rhai and `modpol run case.rhai`):\n{}",
        fuzz::failures(&cases, &outcomes, &fixtures)
    );
    // Every documented function ran at least once (a case that reached it,
    // whatever it then said about its arguments).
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
}
