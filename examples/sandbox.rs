//! A host that runs scripts it does not trust (a course's autograder, a lab's
//! web service): no file access, a 256 MB memory budget and a 5 s deadline,
//! and the script's error handed back to the person who submitted it.
//!
//! Run with `cargo run --example sandbox` (four sample submissions) or
//! `cargo run --example sandbox -- FILE.rhai` (the host reads the file; the
//! script itself still cannot open any).

use modpol::{FileAccess, Limits, Runtime};
use std::time::Duration;

/// The limits this host gives every submission.
pub fn untrusted_limits() -> Limits {
    Limits {
        files: FileAccess::NoFiles,
        max_memory: Some(256 << 20),
        deadline: Some(Duration::from_secs(5)),
        max_call_depth: Some(64),
        ..Default::default()
    }
}

/// Run one submission in a fresh runtime: the value it returned, as `print`
/// shows it, or the error text for its author (with the line and column).
pub fn run_untrusted(source: &str, name: &str) -> Result<String, String> {
    let mut rt = Runtime::with_limits(untrusted_limits());
    rt.set_seed(1);
    match rt.run_source(source, name) {
        Ok(v) => Ok(rt.display(&v)),
        Err(e) => Err(e.message),
    }
}

pub const SAMPLES: &[(&str, &str)] = &[
    (
        "fits-a-promp.rhai",
        "let demos = [];\n\
         for k in 0..5 {\n\
             let t = []; let q = [];\n\
             for i in 0..50 { let x = i / 49.0; t.push(x); q.push([x * x + 0.01 * k]); }\n\
             demos.push(trajectory(t, q));\n\
         }\n\
         let p = promp_fit(demos);\n\
         p.mean(0.5)\n",
    ),
    (
        "reads-a-file.rhai",
        "let d = load_demos(\"/etc/passwd\");\nd.len()\n",
    ),
    ("takes-800-mb.rhai", "let v = zeros(100000000);\nv.len()\n"),
    ("never-ends.rhai", "let i = 0;\nloop { i += 1; }\n"),
];

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let submissions: Vec<(String, String)> = match args.first() {
        Some(file) => match std::fs::read_to_string(file) {
            Ok(src) => vec![(file.clone(), src)],
            Err(e) => {
                eprintln!("cannot read {file}: {e}");
                std::process::exit(2);
            }
        },
        None => SAMPLES
            .iter()
            .map(|(n, s)| (n.to_string(), s.to_string()))
            .collect(),
    };
    let mut failed = false;
    for (name, source) in &submissions {
        match run_untrusted(source, name) {
            Ok(v) => println!("{name}: ok, returned {v}"),
            Err(e) => {
                failed = true;
                println!("{name}: refused or failed:\n  {}", e.replace('\n', "\n  "));
            }
        }
    }
    if failed && !args.is_empty() {
        std::process::exit(1);
    }
}
