//! Helpers shared by the integration tests.

use modpol::Runtime;

/// Run `scripts/<name>` in its reduced mode (`--quick`), writing its pictures
/// and files into a fresh temporary folder, which is returned.
pub fn run_script(name: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let mut rt = Runtime::new();
    rt.set_args(&[
        "--quick".to_string(),
        format!("--out={}", dir.path().display()),
    ]);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let _ = rt
        .run_file(&root.join("scripts").join(name))
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    dir
}
