//! The README's demo, run as a newcomer would (reduced mode): it must print
//! what it learned and write its pictures.

use std::process::Command;

mod pictures;

#[test]
fn quickstart_runs_learns_and_draws() {
    let d = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_modpol"))
        .args(["--quiet", "run", "scripts/quickstart.rhai", "--quick"])
        .arg(format!("--out={}", d.path().display()))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}\n{}",
        stdout,
        String::from_utf8_lossy(&out.stderr)
    );
    // REPS improves on the initial policy and its KL sits at the bound.
    let line = stdout
        .lines()
        .find(|l| l.starts_with("REPS ε = 0.5"))
        .unwrap();
    let nums: Vec<f64> = line
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
        .filter_map(|w| w.parse().ok())
        .collect();
    let (first, last) = (nums[1], nums[2]);
    assert!(last > first + 5.0 && last < 0.0, "{line}");
    // Each run's last update reports its KL next to its bound; the dual is
    // solved to |ε − KL| ≤ 1e-9, and the printed KL carries every digit.
    let bounds: Vec<(f64, f64)> = stdout
        .lines()
        .filter(|l| l.contains("last update:"))
        .map(|l| (number_after(l, "KL = "), number_after(l, "(bound ")))
        .collect();
    assert_eq!(bounds.len(), 2, "{stdout}");
    for ((kl, eps), want) in bounds.iter().zip([0.5, 1.0]) {
        assert_eq!(*eps, want, "{stdout}");
        assert!((kl - eps).abs() < 1e-6, "KL {kl} for the bound {eps}");
    }
    for f in ["quickstart.png", "quickstart_promp.png"] {
        pictures::assert_drawn(&d.path().join(f), None);
    }
}

/// The number that follows `key` in `line` (up to the next space, comma or parenthesis).
fn number_after(line: &str, key: &str) -> f64 {
    let i = line
        .find(key)
        .unwrap_or_else(|| panic!("no `{key}` in {line}"))
        + key.len();
    let rest = &line[i..];
    let end = rest.find([' ', ',', ')']).unwrap_or(rest.len());
    rest[..end]
        .parse()
        .unwrap_or_else(|e| panic!("`{}` after `{key}`: {e}", &rest[..end]))
}
