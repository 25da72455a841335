//! The README's demo, run as a newcomer would (reduced mode): it must print
//! what it learned and write its pictures.

use std::process::Command;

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
    assert!(out.status.success(), "{}\n{}", stdout, String::from_utf8_lossy(&out.stderr));
    // REPS improves on the initial policy and its KL sits at the bound.
    let line = stdout.lines().find(|l| l.starts_with("REPS ε = 0.5")).unwrap();
    let nums: Vec<f64> = line
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
        .filter_map(|w| w.parse().ok())
        .collect();
    let (first, last) = (nums[1], nums[2]);
    assert!(last > first + 5.0 && last < 0.0, "{line}");
    assert!(stdout.contains("KL = 0.5"), "{stdout}");
    for f in ["quickstart.png", "quickstart_promp.png"] {
        let img = image::open(d.path().join(f)).unwrap();
        assert!(img.width() > 100 && img.height() > 100);
    }
}
