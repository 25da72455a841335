//! The newcomer path, as a test of the README itself: its getting-started
//! block holds the run and test commands, CI runs exactly those, and the two
//! commands share one build (one profile, and the same feature set for every
//! crate, so `cargo test` after `cargo run` compiles no dependency again).

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

const RUN: &str = "cargo run -- run scripts/quickstart.rhai";
const TEST: &str = "cargo test";

fn repo_file(name: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(name)).unwrap()
}

/// The commands of the README's first shell block.
fn getting_started() -> Vec<String> {
    let readme = repo_file("README.md");
    let start = readme
        .find("```sh\n")
        .expect("the README has a ```sh block")
        + 6;
    let end = start + readme[start..].find("```").unwrap();
    readme[start..end]
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(String::from)
        .collect()
}

#[test]
fn the_readme_gives_the_run_and_test_commands_in_one_block_and_ci_runs_them() {
    assert_eq!(getting_started(), [RUN, TEST]);
    let ci: Vec<String> = repo_file(".ci/run")
        .lines()
        .map(str::trim)
        .filter(|l| !l.starts_with('#') && !l.starts_with("echo"))
        .map(String::from)
        .collect();
    assert!(ci.iter().any(|l| l == TEST), "CI runs `{TEST}`");
    // CI runs the quickstart with the README's command (plus --quick).
    assert!(
        ci.iter().any(|l| l.starts_with(RUN)),
        "CI runs `{RUN}`: {ci:?}"
    );
    // Neither command names a profile: both are on `dev` (tests inherit it).
    for c in [RUN, TEST] {
        assert!(!c.contains("--release") && !c.contains("--profile"), "{c}");
    }
}

/// Every package's features as `cargo tree` resolves them for the given edges.
fn features(edges: &str) -> BTreeMap<String, String> {
    let out = Command::new(env!("CARGO"))
        .args([
            "tree",
            "--offline",
            "--prefix",
            "none",
            "-f",
            "{p} [{f}]",
            "-e",
            edges,
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .filter_map(|l| {
            let (name, rest) = l.split_once(" [")?;
            let feats = rest.rsplit_once(']')?.0;
            Some((name.replace(" (*)", ""), feats.to_string()))
        })
        .collect()
}

/// The crates `cargo run` builds get the same features as in `cargo test`
/// (which adds the dev-dependencies): a dev-dependency that turns on a
/// feature in a shared crate makes the run and test builds compile that crate
/// and everything above it twice (it was rhai, parry3d and rapier3d).
#[test]
fn the_run_and_test_builds_resolve_the_same_features() {
    let run = features("no-dev");
    let test = features("normal,build,dev");
    let differ: Vec<String> = run
        .iter()
        .filter(|(p, f)| test.get(*p).is_some_and(|g| g != *f))
        .map(|(p, f)| format!("{p}: run [{f}], test [{}]", test[p]))
        .collect();
    assert!(run.len() > 100, "{} packages", run.len());
    assert!(differ.is_empty(), "{differ:#?}");
}
