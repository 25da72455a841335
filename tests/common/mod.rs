//! Helpers shared by the integration tests.
#![allow(dead_code)] // each test file uses its own part of these

use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};

/// A shipped script's run: the folder it wrote its outputs to, and what it printed.
pub struct ScriptRun {
    /// The `--out=DIR` folder (removed when this value drops).
    pub out: tempfile::TempDir,
    /// Everything the script printed.
    pub stdout: String,
}

impl ScriptRun {
    /// The output folder.
    pub fn path(&self) -> &Path {
        self.out.path()
    }
}

/// Run `scripts/<name>` as a user does, `modpol run scripts/<name> --quick
/// --out=DIR`, from an empty working folder, and check the output convention
/// every shipped script keeps: it succeeds, it writes into DIR and nowhere
/// else (the working folder stays empty), and every number it prints has at
/// most 7 significant digits.
pub fn run_script(name: &str) -> ScriptRun {
    let out = tempfile::tempdir().unwrap();
    let cwd = tempfile::tempdir().unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scripts")
        .join(name);
    let o = Command::new(env!("CARGO_BIN_EXE_modpol"))
        .args(["--quiet", "run"])
        .arg(&script)
        .arg("--quick")
        .arg(format!("--out={}", out.path().display()))
        .current_dir(cwd.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{name} failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let stray: Vec<_> = std::fs::read_dir(cwd.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert!(stray.is_empty(), "{name} wrote outside --out: {stray:?}");
    assert!(
        std::fs::read_dir(out.path()).unwrap().next().is_some(),
        "{name} wrote nothing into --out"
    );
    // The output folder's name is random; the numbers are the script's.
    let printed = stdout.replace(&out.path().display().to_string(), "DIR");
    assert_readable_numbers(name, &printed);
    ScriptRun { out, stdout }
}

/// Every number in `text` (a run of digits with an optional point, sign and
/// exponent) has at most 7 significant digits.
pub fn assert_readable_numbers(name: &str, text: &str) {
    for (i, line) in text.lines().enumerate() {
        for token in number_tokens(line) {
            let mantissa = token.split(['e', 'E']).next().unwrap();
            let figures = mantissa
                .chars()
                .filter(char::is_ascii_digit)
                .skip_while(|c| *c == '0')
                .count();
            assert!(
                figures <= 7,
                "{name}, line {}: `{token}` has {figures} significant digits (at most 7): {line}",
                i + 1
            );
        }
    }
}

/// The numbers in a line, as written: digits, at most one point, and an
/// exponent (`1.5e-9`) when one follows.
pub fn number_tokens(line: &str) -> Vec<&str> {
    let b = line.as_bytes();
    let mut tokens = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if !b[i].is_ascii_digit() {
            i += 1;
            continue;
        }
        let start = i;
        while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
            i += 1;
        }
        if i + 1 < b.len() && (b[i] == b'e' || b[i] == b'E') {
            let mut j = i + 1;
            if j < b.len() && (b[j] == b'-' || b[j] == b'+') {
                j += 1;
            }
            if j < b.len() && b[j].is_ascii_digit() {
                while j < b.len() && b[j].is_ascii_digit() {
                    j += 1;
                }
                i = j;
            }
        }
        tokens.push(line[start..i].trim_end_matches('.'));
    }
    tokens
}

/// A REPL session fed `input` on stdin, run in `dir` (imports resolve there;
/// the history file goes there too): stdout (values), stderr (errors), and
/// whether it ended with status 0.
pub fn repl_session(dir: &Path, input: &[u8]) -> (String, String, bool) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_modpol"))
        .arg("repl")
        .current_dir(dir)
        .env("HOME", dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(input).unwrap();
    let o = child.wait_with_output().unwrap();
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
        o.status.success(),
    )
}

/// The store's files that must agree bit for bit: everything except the
/// sidecars (wall time, host), hidden temporary files and the logs.
pub fn store_files(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    fn walk(root: &Path, d: &Path, out: &mut std::collections::BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if name.starts_with('.') || name.ends_with(".meta.json") || name == "logs" {
                continue;
            }
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).unwrap().display().to_string();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    walk(dir, dir, &mut out);
    out
}
