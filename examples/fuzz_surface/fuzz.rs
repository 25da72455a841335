//! The fuzzer's engine, shared by `examples/fuzz_surface/main.rs` and
//! `tests/fuzz_surface.rs`: generate cases from the registry, run them in a
//! child process with a time and memory limit each, classify the outcomes and
//! report them.
//!
//! A case is a small self-contained Rhai script (the [`PRELUDE`], receivers
//! bound with `let`, one call). Cases run in a child process because the
//! failures looked for — segfaults, stack overflows, allocation aborts —
//! kill the process they happen in; the parent sees the child die, records
//! the case, and starts a new child for the rest.

// The example and the test each use part of this module (the test has no
// command line, the example no coverage assertion).
#![allow(dead_code)]

#[path = "surface.rs"]
pub mod surface;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
pub use surface::{Form, Operand, Param, Shape, PRELUDE};

/// The name a case's source carries in its error messages (and the file a
/// developer saves it as to reproduce it with `modpol run case.rhai`).
pub const CASE_FILE: &str = "case.rhai";

/// What a round-trip case throws when `load` rejects or changes what `save` wrote.
const LOST: &str = "LOST: ";

/// Marks the child's result lines, so anything a script prints is ignored.
const MARK: &str = "\u{1}FUZZ ";

/// One generated case.
#[derive(Clone, Debug)]
pub struct Case {
    /// Index of the form it calls (into the forms list).
    pub form: usize,
    /// The documented name of the function it calls.
    pub name: String,
    /// The domain of that function.
    pub domain: String,
    /// The whole Rhai source.
    pub source: String,
}

/// How a case ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Class {
    /// The call returned a value.
    Ok,
    /// A `FILE:LINE:COL: message` error that is not an internal error.
    Clean,
    /// A clean "Function not found" error: the receiver or argument types do
    /// not match any overload (expected for the wrong candidate type).
    NotFound,
    /// A message reporting a panic inside modpol (or panic text leaking out).
    Internal,
    /// An error without a `FILE:LINE:COL:` position.
    NoPosition,
    /// The case ran past the wall-clock limit and the child was killed.
    Hang,
    /// The child died of a signal other than SIGABRT (segfault, bus error ...).
    Crash,
    /// The child aborted (SIGABRT: allocation failure, stack overflow, panic
    /// while panicking) or exited without answering.
    Abort,
    /// Data lost: `save` accepted a value whose file `load` rejects, or the
    /// loaded value differs from the saved one.
    Lost,
}

impl Class {
    /// Every class, in report order.
    pub const ALL: [Class; 9] = [
        Class::Ok,
        Class::Clean,
        Class::NotFound,
        Class::Internal,
        Class::NoPosition,
        Class::Hang,
        Class::Crash,
        Class::Abort,
        Class::Lost,
    ];

    /// Whether this class breaks the promise of issue 13.
    pub fn is_failure(self) -> bool {
        matches!(
            self,
            Class::Internal
                | Class::NoPosition
                | Class::Hang
                | Class::Crash
                | Class::Abort
                | Class::Lost
        )
    }

    /// The column label in reports.
    pub fn label(self) -> &'static str {
        match self {
            Class::Ok => "ok",
            Class::Clean => "clean",
            Class::NotFound => "notfound",
            Class::Internal => "internal",
            Class::NoPosition => "nopos",
            Class::Hang => "hang",
            Class::Crash => "crash",
            Class::Abort => "abort",
            Class::Lost => "lost",
        }
    }
}

/// A case's outcome.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The class.
    pub class: Class,
    /// The error message, the signal and the child's last stderr lines, or
    /// the returned value's type.
    pub detail: String,
    /// How long the case took (wall clock, in the parent).
    pub elapsed: Duration,
}

/// Limits per case.
#[derive(Clone, Debug)]
pub struct CaseLimits {
    /// Wall-clock limit in the parent: past it the child is killed (hang).
    pub wall: Duration,
    /// Address-space limit of the child (bytes), via `setrlimit(RLIMIT_AS)`.
    pub memory: u64,
    /// The runtime's own operation limit.
    pub max_operations: u64,
}

impl Default for CaseLimits {
    fn default() -> Self {
        CaseLimits {
            wall: Duration::from_secs(5),
            memory: 2 << 30,
            max_operations: 20_000_000,
        }
    }
}

// ---------------------------------------------------------------- generation

fn pick<'a>(rng: &mut ChaCha8Rng, xs: &[&'a str]) -> &'a str {
    xs[rng.random_range(0..xs.len())]
}

/// A value of a candidate type: mostly the typical valid one, sometimes a
/// variant (degenerate ones included).
fn value_of(rng: &mut ChaCha8Rng, ty: &str, canonical: bool) -> String {
    let s = surface::type_snippets(ty);
    if s.is_empty() {
        return pick(rng, surface::EDGE).to_string();
    }
    if canonical || rng.random_bool(0.6) {
        s[0].to_string()
    } else {
        pick(rng, s).to_string()
    }
}

/// A value of a different, random type: a wrong-type argument.
fn wrong_type(rng: &mut ChaCha8Rng) -> String {
    let ty = pick(rng, surface::TYPES);
    value_of(rng, ty, true)
}

/// An edge or bad argument for any parameter.
fn edge_arg(rng: &mut ChaCha8Rng) -> String {
    if rng.random_bool(0.15) {
        wrong_type(rng)
    } else {
        pick(rng, surface::EDGE).to_string()
    }
}

/// A valid argument for `param` of `func`, or a guess when the table does not
/// know the parameter.
fn valid_arg(rng: &mut ChaCha8Rng, func: &str, param: &str, canonical: bool) -> String {
    let v = surface::valid_args(func, param);
    if !v.is_empty() {
        if canonical {
            v[0].to_string()
        } else {
            pick(rng, v).to_string()
        }
    } else if let Some(ty) = surface::TYPES
        .iter()
        .find(|t| t.eq_ignore_ascii_case(param))
    {
        value_of(rng, ty, canonical)
    } else if canonical {
        "1.0".to_string()
    } else {
        edge_arg(rng)
    }
}

/// An options map: a few of its keys with valid or edge values, or one of
/// the whole-map edge cases (empty, unknown key, not a map at all).
fn options_arg(
    rng: &mut ChaCha8Rng,
    func: &str,
    keys: &[(String, Option<String>)],
    bad: bool,
) -> String {
    if !bad {
        return surface::valid_options(func).unwrap_or("#{}").to_string();
    }
    match rng.random_range(0..10) {
        0 => return "#{}".to_string(),
        1 => return "#{ nonsense_key: 1 }".to_string(),
        2 => return edge_arg(rng),
        _ => {}
    }
    if keys.is_empty() {
        return "#{ nonsense_key: 1 }".to_string();
    }
    // A function that requires some keys gets its valid map with one key's
    // value made bad (else every bad map would stop at the missing key).
    if let Some(base) = surface::valid_options(func).filter(|_| rng.random_bool(0.6)) {
        let inner = base.trim_start_matches("#{").trim_end_matches('}');
        let mut parts = surface::split_top(inner, ',');
        let i = rng.random_range(0..parts.len());
        let key = parts[i].split(':').next().unwrap_or("").trim().to_string();
        parts[i] = format!("{key}: {}", pick(rng, &edge_option_values()));
        return format!("#{{ {} }}", parts.join(", "));
    }
    let n = rng.random_range(1..=keys.len().min(3));
    let mut parts = Vec::new();
    // One value is bad; the others are valid where the tables know how.
    let bad_one = rng.random_range(0..n);
    for i in 0..n {
        let (k, default) = &keys[rng.random_range(0..keys.len())];
        if parts
            .iter()
            .any(|p: &String| p.starts_with(&format!("{k}:")))
        {
            continue;
        }
        let v = if i == bad_one {
            pick(rng, &edge_option_values()).to_string()
        } else {
            let valid = surface::valid_option(k);
            match (default, valid.is_empty()) {
                (_, false) => pick(rng, valid).to_string(),
                (Some(d), true) => d.clone(),
                (None, true) => pick(rng, &edge_option_values()).to_string(),
            }
        };
        parts.push(format!("{k}: {v}"));
    }
    if rng.random_bool(0.1) {
        parts.push("nonsense_key: 1".to_string());
    }
    format!("#{{ {} }}", parts.join(", "))
}

fn edge_option_values() -> Vec<&'static str> {
    surface::edge_option_values().collect()
}

/// An array for a `[p, q, ...]` parameter: items of the first name's type.
/// (`[a1, a2, ...]` are activations: numbers; `[p, q, ...]` values of the
/// first candidate type of the first name.)
fn list_arg(rng: &mut ChaCha8Rng, items: &[String], bad: bool) -> String {
    let first = items.first().map(|s| s.as_str()).unwrap_or("x");
    let ty = if first.starts_with('a') {
        "float".to_string()
    } else {
        surface::candidate_types(first, None)[0].clone()
    };
    let n = if bad { rng.random_range(0..4) } else { 2 };
    let mut xs = Vec::new();
    for i in 0..n {
        if bad && i == n - 1 && rng.random_bool(0.5) {
            xs.push(edge_arg(rng));
        } else if ty == "float" {
            xs.push("1.0".to_string());
        } else {
            xs.push(value_of(rng, &ty, !bad));
        }
    }
    format!("[{}]", xs.join(", "))
}

/// Build a case's source: the prelude, the receivers bound as `R0`, `R1`, and
/// the call as the last expression.
fn render(rng: &mut ChaCha8Rng, form: &Form, ty_choice: Option<usize>, canonical: bool) -> String {
    let mut lets = Vec::new();
    // The first receiver's type, for arguments that depend on it.
    let mut recv_ty: Option<String> = None;
    let mut bind = |rng: &mut ChaCha8Rng, op: &Operand, lets: &mut Vec<String>| -> String {
        match op {
            Operand::Literal(l) => l.clone(),
            Operand::Named { types, .. } => {
                let ty = match ty_choice {
                    Some(i) => &types[i % types.len()],
                    None => &types[rng.random_range(0..types.len())],
                };
                if recv_ty.is_none() {
                    recv_ty = Some(ty.clone());
                }
                let v = value_of(rng, ty, canonical);
                let name = format!("R{}", lets.len());
                lets.push(format!("let {name} = {v};"));
                name
            }
        }
    };
    let call = match &form.shape {
        Shape::Call { recv, name, params } => {
            let r = recv.as_ref().map(|o| bind(rng, o, &mut lets));
            let recv_ty = recv_ty.clone();
            // In a bad case at least one argument is bad; each other one is
            // bad with probability one half.
            let forced = if canonical || params.is_empty() {
                usize::MAX
            } else {
                rng.random_range(0..params.len())
            };
            let args: Vec<String> = params
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let bad = !canonical && (i == forced || rng.random_bool(0.3));
                    match p {
                        Param::Plain(n) => {
                            let by_recv = recv_ty
                                .as_deref()
                                .filter(|_| r.is_some())
                                .and_then(|t| surface::valid_for_receiver(name, t, n));
                            match (bad, by_recv) {
                                (true, _) => edge_arg(rng),
                                (false, Some(v)) => v.to_string(),
                                (false, None) => valid_arg(rng, name, n, canonical),
                            }
                        }
                        Param::Options(keys) => options_arg(rng, name, keys, bad),
                        Param::List(items) => list_arg(rng, items, bad),
                    }
                })
                .collect();
            match r {
                Some(r) => format!("{r}.{name}({})", args.join(", ")),
                None => format!("{name}({})", args.join(", ")),
            }
        }
        Shape::Prop { recv, name } => {
            let r = bind(rng, recv, &mut lets);
            format!("{r}.{name}")
        }
        Shape::Binary { lhs, op, rhs } => {
            let l = bind(rng, lhs, &mut lets);
            let r = if !canonical && rng.random_bool(0.4) {
                edge_arg(rng)
            } else {
                bind(rng, rhs, &mut lets)
            };
            format!("{l} {op} {r}")
        }
        Shape::Neg(x) => {
            let x = bind(rng, x, &mut lets);
            format!("-{x}")
        }
        Shape::Index { recv, set } => {
            let r = bind(rng, recv, &mut lets);
            let i = if canonical {
                "0".to_string()
            } else {
                edge_arg(rng)
            };
            if *set {
                let x = if canonical {
                    "1.0".to_string()
                } else {
                    edge_arg(rng)
                };
                format!("{r}[{i}] = {x}; {r}")
            } else {
                format!("{r}[{i}]")
            }
        }
    };
    format!("{PRELUDE}\n{}\n{call}\n", lets.join("\n"))
}

fn candidates(form: &Form) -> usize {
    let n = |o: &Operand| match o {
        Operand::Named { types, .. } => types.len(),
        Operand::Literal(_) => 1,
    };
    match &form.shape {
        Shape::Call { recv: Some(r), .. } => n(r),
        Shape::Call { recv: None, .. } => 1,
        Shape::Prop { recv, .. } | Shape::Neg(recv) | Shape::Index { recv, .. } => n(recv),
        Shape::Binary { lhs, rhs, .. } => n(lhs).max(n(rhs)),
    }
}

/// The deterministic coverage pass: every form once per candidate receiver
/// type, with the typical valid arguments.
pub fn coverage_cases(forms: &[Form]) -> Vec<Case> {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut out = Vec::new();
    for (i, f) in forms.iter().enumerate() {
        for t in 0..candidates(f) {
            out.push(Case {
                form: i,
                name: f.name.clone(),
                domain: f.domain.clone(),
                source: render(&mut rng, f, Some(t), true),
            });
        }
    }
    out
}

/// `n` bad and edge-case calls, spread evenly over the forms (form `i % len`
/// in a seeded shuffle, so a sample of any size reaches every form once it is
/// at least as large as the number of forms). Same seed, same cases.
pub fn random_cases(forms: &[Form], n: usize, seed: u64) -> Vec<Case> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut order: Vec<usize> = (0..forms.len()).collect();
    for i in (1..order.len()).rev() {
        let j = rng.random_range(0..=i);
        order.swap(i, j);
    }
    (0..n)
        .map(|k| {
            let i = order[k % order.len()];
            let f = &forms[i];
            Case {
                form: i,
                name: f.name.clone(),
                domain: f.domain.clone(),
                source: render(&mut rng, f, None, false),
            }
        })
        .collect()
}

/// Cases that are not calls of one function but shapes of scripts that broke
/// the runtime before (issue 13): deep nesting, printed.
pub fn structural_cases() -> Vec<Case> {
    let srcs = [
        // `take` moves the value into the new level, so building stays linear.
        "let a = []; for i in 0..10000 { a = [take(a)]; } print(a); 0",
        "let a = []; for i in 0..10000 { a = [take(a)]; } a",
        "let m = #{}; for i in 0..10000 { m = #{ x: take(m) }; } print(m); 0",
        "let a = []; for i in 0..10000 { a = [take(a)]; } save(a, \"deep.json\")",
    ];
    srcs.iter()
        .map(|s| Case {
            form: usize::MAX,
            name: "(structure)".into(),
            domain: "structure".into(),
            source: format!("{s}\n"),
        })
        .collect()
}

/// Save → load round trips of every value the snippets build (valid and
/// degenerate variants): `save` may refuse a value with a clear error, but a
/// file it writes must load back as the same value.
pub fn roundtrip_cases() -> Vec<Case> {
    let mut out = Vec::new();
    for ty in surface::TYPES {
        for (i, snippet) in surface::type_snippets(ty).iter().enumerate() {
            let file = format!("rt_{}_{i}.json", ty.to_lowercase());
            let src = format!(
                "{PRELUDE}\nlet a = {snippet};\nsave(a, \"{file}\");\nlet b = ();\ntry {{ b = load(\"{file}\"); }} catch (e) {{ throw \"{LOST}save wrote a file that load rejects: \" + e; }}\nif b.to_string() != a.to_string() {{ throw \"{LOST}save then load changed \" + a.to_string() + \" into \" + b.to_string(); }}\nb\n"
            );
            out.push(Case {
                form: usize::MAX,
                name: "save/load".into(),
                domain: "files".into(),
                source: src,
            });
        }
    }
    out
}

/// A file the cases read, written into their folder before they run.
#[derive(Clone, Debug)]
pub struct Fixture {
    /// File name (relative to the cases' folder).
    pub name: String,
    /// Its content.
    pub content: String,
    /// What was changed, for a corrupted saved file (`data.period = 0`).
    pub what: String,
}

/// Scripts that import themselves or each other (the import cycles of issue
/// 13), and for every saveable type a set of files that are valid JSON in
/// the saved format but inconsistent: each field of a saved value emptied,
/// truncated, reversed, or with a number replaced by an edge value. The
/// saved originals are made here, in the parent, from the canonical snippets.
pub fn fixtures() -> Vec<Fixture> {
    let mut out = vec![
        Fixture {
            name: "self_import.rhai".into(),
            content: "import \"self_import\" as s;\n1\n".into(),
            what: "imports itself".into(),
        },
        Fixture {
            name: "cycle_a.rhai".into(),
            content: "import \"cycle_b\" as b;\n1\n".into(),
            what: "imports cycle_b".into(),
        },
        Fixture {
            name: "cycle_b.rhai".into(),
            content: "import \"cycle_a\" as a;\n1\n".into(),
            what: "imports cycle_a".into(),
        },
    ];
    let dir = tempfile::tempdir().expect("a temporary folder");
    for ty in surface::TYPES {
        let path = dir.path().join(format!("{ty}.json"));
        let mut rt = modpol::Runtime::new();
        let src = format!(
            "{PRELUDE}\nsave({}, {:?});",
            surface::type_snippets(ty)[0],
            path.display().to_string()
        );
        if rt.run_source(&src, "fixture.rhai").is_err() {
            continue; // not a saveable type
        }
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        let Ok(json) = serde_json::from_str::<serde_json::Value>(&text) else {
            continue;
        };
        for (k, (what, m)) in mutants(&json).into_iter().enumerate() {
            out.push(Fixture {
                name: format!("mut_{}_{k}.json", ty.to_lowercase()),
                content: serde_json::to_string(&m).unwrap(),
                what: format!("a saved {ty} with {what}"),
            });
        }
    }
    out
}

/// Every single-field corruption of a saved file's `data`.
fn mutants(json: &serde_json::Value) -> Vec<(String, serde_json::Value)> {
    use serde_json::{json, Value};
    let mut paths = Vec::new();
    fn walk(v: &Value, path: &mut Vec<String>, out: &mut Vec<(Vec<String>, Value)>) {
        out.push((path.clone(), v.clone()));
        match v {
            Value::Object(m) => {
                for (k, x) in m {
                    path.push(k.clone());
                    walk(x, path, out);
                    path.pop();
                }
            }
            // nalgebra's [data, rows, cols]: the sizes are worth changing
            // on their own; the numbers inside the data only as a whole.
            Value::Array(a) if a.len() == 3 && a[1].is_number() => {
                for (i, x) in a.iter().enumerate().skip(1) {
                    path.push(i.to_string());
                    walk(x, path, out);
                    path.pop();
                }
            }
            _ => {}
        }
    }
    if let Some(data) = json.get("data") {
        walk(data, &mut vec!["data".to_string()], &mut paths);
    }
    let mut out = Vec::new();
    for (path, v) in paths.iter().skip(1) {
        let variants: Vec<Value> = match v {
            Value::Array(a) => {
                let mut r = a.clone();
                r.reverse();
                vec![
                    json!([]),
                    Value::Array(a[..a.len() / 2].to_vec()),
                    Value::Array(r),
                ]
            }
            Value::Number(_) => vec![json!(-1), json!(0), json!(1e300), json!(4294967296u64)],
            Value::String(_) => vec![json!("nonsense")],
            Value::Bool(b) => vec![json!(!b)],
            Value::Null => vec![json!(0)],
            Value::Object(_) => vec![json!({})],
        };
        for x in variants {
            let short = match &x {
                Value::Array(a) if !a.is_empty() => format!("{} entries", a.len()),
                x => x.to_string(),
            };
            let what = format!("{} = {short}", path.join("."));
            let mut m = json.clone();
            let mut cur = &mut m;
            for p in path {
                cur = match cur {
                    Value::Object(o) => o.get_mut(p).unwrap(),
                    Value::Array(a) => &mut a[p.parse::<usize>().unwrap()],
                    _ => unreachable!(),
                };
            }
            *cur = x;
            out.push((what, m));
        }
    }
    out
}

/// Cases that load each corrupted fixture and use it: `load` must refuse
/// it, or the loaded value must behave like any other (each gets a call of
/// a seeded method of its type with valid arguments), plus the import cycles.
pub fn fixture_cases(forms: &[Form], fixtures: &[Fixture], seed: u64) -> Vec<Case> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x10ad);
    let mut out = Vec::new();
    for (src, name) in [
        ("import \"self_import\" as s;\n0\n", "import"),
        ("import \"cycle_a\" as a;\n0\n", "import"),
    ] {
        out.push(Case {
            form: usize::MAX,
            name: name.into(),
            domain: "structure".into(),
            source: src.into(),
        });
    }
    for f in fixtures.iter().filter(|f| f.name.starts_with("mut_")) {
        let ty_lower = f
            .name
            .trim_start_matches("mut_")
            .rsplit_once('_')
            .unwrap()
            .0;
        let Some(ty) = surface::TYPES.iter().find(|t| t.to_lowercase() == ty_lower) else {
            continue;
        };
        // The methods whose receiver may be this type.
        let methods: Vec<(usize, usize)> = forms
            .iter()
            .enumerate()
            .filter_map(|(i, fm)| {
                let recv = match &fm.shape {
                    Shape::Call { recv: Some(r), .. } | Shape::Prop { recv: r, .. } => r,
                    _ => return None,
                };
                match recv {
                    Operand::Named { types, .. } => {
                        types.iter().position(|t| t == ty).map(|k| (i, k))
                    }
                    Operand::Literal(_) => None,
                }
            })
            .collect();
        let canonical = format!("let R0 = {};", surface::type_snippets(ty)[0]);
        let loaded = format!("let R0 = load(\"{}\");", f.name);
        let source = if methods.is_empty() {
            format!("{loaded}\nR0\n")
        } else {
            let (i, k) = methods[rng.random_range(0..methods.len())];
            let src = render(&mut rng, &forms[i], Some(k), true);
            src.replacen(&canonical, &loaded, 1)
        };
        out.push(Case {
            form: usize::MAX,
            name: format!("load {ty}"),
            domain: "files".into(),
            source,
        });
    }
    out
}

/// Write the fixtures into the cases' folder.
pub fn write_fixtures(dir: &std::path::Path, fixtures: &[Fixture]) {
    for f in fixtures {
        std::fs::write(dir.join(&f.name), &f.content).expect("cannot write a fixture");
    }
}

// ---------------------------------------------------------------- child side

/// The child's loop: read one case per line (a JSON string) from stdin, run
/// it in a fresh runtime, print one marked result line, flush. Returns at the
/// end of the input.
pub fn child_main(limits: &CaseLimits) {
    limit_memory(limits.memory);
    // The cases run on a thread with the stack of a usual main thread (8 MiB),
    // so a child started from a test (whose threads have 2 MiB) finds the
    // same stack overflows as `modpol run` and the example.
    let limits = limits.clone();
    std::thread::Builder::new()
        .name("fuzz-case".into())
        .stack_size(8 << 20)
        .spawn(move || child_loop(&limits))
        .expect("cannot start the case thread")
        .join()
        .ok();
}

fn child_loop(limits: &CaseLimits) {
    let stdin = std::io::stdin();
    let mut out = std::io::stdout();
    for line in stdin.lock().lines() {
        let Ok(line) = line else { break };
        let Ok(source) = serde_json::from_str::<String>(&line) else {
            continue;
        };
        // Every case gets a fresh runtime (seeded 0) so that a case's outcome
        // does not depend on the ones before it: the reproduction with
        // `modpol run case.rhai` is exact.
        let mut rt = modpol::Runtime::with_limits(modpol::Limits {
            max_operations: Some(limits.max_operations),
            max_call_depth: Some(64),
            deadline: Some(limits.wall.mul_f64(0.8)),
            ..Default::default()
        });
        let res = rt.run_source(&source, CASE_FILE);
        let msg = match &res {
            // The value is also shown as the REPL shows a result (its
            // to_string), which must not break either.
            Ok(v) => {
                let shown: String = rt.display(v).chars().take(200).collect();
                serde_json::json!({ "ok": true, "msg": format!("{}: {shown}", rt.type_name(v)) })
            }
            Err(e) => serde_json::json!({ "ok": false, "msg": e.message }),
        };
        drop(res);
        drop(rt);
        // A leading newline: a script's print without one cannot glue to the mark.
        let _ = write!(out, "\n{MARK}{msg}\n");
        let _ = out.flush();
    }
}

/// Cap the child's address space, so a request for more memory than the
/// machine has fails (and aborts the child) instead of swapping the machine.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn limit_memory(bytes: u64) {
    let lim = libc::rlimit {
        rlim_cur: bytes,
        rlim_max: bytes,
    };
    // SAFETY: setrlimit only reads the struct passed by reference.
    unsafe {
        libc::setrlimit(libc::RLIMIT_AS, &lim);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn limit_memory(_bytes: u64) {}

// ---------------------------------------------------------------- parent side

/// A running child with its output channels.
struct Worker {
    child: Child,
    stdin: ChildStdin,
    results: Receiver<String>,
    stderr: Arc<Mutex<Vec<String>>>,
    stderr_done: Receiver<()>,
}

fn spawn(cmd: &mut Command) -> Worker {
    let mut child = cmd
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("cannot start the fuzz child process");
    let stdin = child.stdin.take().unwrap();
    let stdout = child.stdout.take().unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, results) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if let Some(r) = line.strip_prefix(MARK) {
                if tx.send(r.to_string()).is_err() {
                    break;
                }
            }
        }
    });
    let lines = Arc::new(Mutex::new(Vec::new()));
    let l2 = lines.clone();
    let (done_tx, stderr_done) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            let mut v = l2.lock().unwrap();
            // A runaway writer must not fill memory: the first lines (where
            // the cause is) are what matters.
            if v.len() < 400 {
                v.push(line);
            }
        }
        let _ = done_tx.send(());
    });
    Worker {
        child,
        stdin,
        results,
        stderr: lines,
        stderr_done,
    }
}

/// How a dead child ended: its signal or exit code, and the last lines it
/// wrote to stderr.
fn death(w: &mut Worker) -> (Class, String) {
    let status = w.child.wait().ok();
    let _ = w.stderr_done.recv_timeout(Duration::from_secs(2));
    // What the runtime said as it died: the lines naming the cause (an
    // allocation failure, a stack overflow, a panic), else the last lines.
    let tail: Vec<String> = {
        let v = w.stderr.lock().unwrap();
        let causes = [
            "memory allocation",
            "overflowed its stack",
            "panicked",
            "fatal runtime error",
            "error",
        ];
        let named: Vec<&String> = v
            .iter()
            .filter(|l| causes.iter().any(|c| l.contains(c)))
            .take(3)
            .collect();
        let lines: Vec<&String> = if named.is_empty() {
            v.iter().rev().take(3).rev().collect()
        } else {
            named
        };
        lines
            .iter()
            .map(|l| l.trim().chars().take(300).collect())
            .collect()
    };
    let (class, what) = match status {
        #[cfg(unix)]
        Some(s) if std::os::unix::process::ExitStatusExt::signal(&s).is_some() => {
            let sig = std::os::unix::process::ExitStatusExt::signal(&s).unwrap();
            let name = match sig {
                6 => "SIGABRT",
                11 => "SIGSEGV",
                7 => "SIGBUS",
                4 => "SIGILL",
                8 => "SIGFPE",
                9 => "SIGKILL",
                _ => "signal",
            };
            let class = if sig == 6 { Class::Abort } else { Class::Crash };
            (class, format!("killed by {name} ({sig})"))
        }
        Some(s) => (Class::Abort, format!("exited with {s} without answering")),
        None => (Class::Abort, "vanished".to_string()),
    };
    (class, format!("{what}; stderr: {}", tail.join(" | ")))
}

/// Whether `msg` starts with a `FILE:LINE:COL: ` position.
pub fn has_position(msg: &str) -> bool {
    let first = msg.lines().next().unwrap_or("");
    let mut parts = first.splitn(4, ':');
    let (Some(file), Some(line), Some(col), Some(_)) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return false;
    };
    !file.is_empty()
        && line.parse::<usize>().is_ok_and(|l| l > 0)
        && col.parse::<usize>().is_ok_and(|c| c > 0)
}

/// Classify a child's answer.
pub fn classify(ok: bool, msg: &str) -> Class {
    if ok {
        return Class::Ok;
    }
    let lower = msg.to_lowercase();
    let internal = [
        "internal error in modpol",
        "capacity overflow",
        "panicked at",
        "attempt to add with overflow",
        "attempt to multiply with overflow",
        "attempt to subtract with overflow",
        "index out of bounds",
        "called `option::unwrap()`",
        "called `result::unwrap()`",
    ];
    if internal.iter().any(|p| lower.contains(p)) {
        Class::Internal
    } else if msg.contains(LOST) {
        Class::Lost
    } else if !has_position(msg) {
        Class::NoPosition
    } else if msg.contains("Function not found: ") || msg.contains("Unknown property '") {
        Class::NotFound
    } else {
        Class::Clean
    }
}

/// Start a child and wait until it has answered a trivial case, so that the
/// start-up (exec, a fresh runtime, the test harness) is not counted against
/// the first real case's wall-clock limit.
fn start_worker(make: &dyn Fn() -> Command) -> Worker {
    let mut w = spawn(&mut make());
    let line = serde_json::to_string("0").unwrap();
    if writeln!(w.stdin, "{line}")
        .and_then(|_| w.stdin.flush())
        .is_ok()
    {
        let _ = w.results.recv_timeout(Duration::from_secs(120));
    }
    w.stderr.lock().unwrap().clear();
    w
}

/// Run one case in the current child (started if there is none), replacing
/// the child if it dies or does not answer within the limit.
fn run_one(
    worker: &mut Option<Worker>,
    make: &dyn Fn() -> Command,
    source: &str,
    wall: Duration,
) -> Outcome {
    let w = worker.get_or_insert_with(|| start_worker(make));
    let line = serde_json::to_string(source).unwrap();
    let start = Instant::now();
    let sent = writeln!(w.stdin, "{line}").and_then(|_| w.stdin.flush());
    let answer = if sent.is_err() {
        Err(RecvTimeoutError::Disconnected)
    } else {
        w.results.recv_timeout(wall)
    };
    let elapsed = start.elapsed();
    let outcome = match answer {
        Ok(r) => {
            let v: serde_json::Value = serde_json::from_str(&r).unwrap_or_default();
            let ok = v["ok"].as_bool().unwrap_or(false);
            let msg = v["msg"].as_str().unwrap_or("").to_string();
            Outcome {
                class: classify(ok, &msg),
                detail: msg,
                elapsed,
            }
        }
        Err(RecvTimeoutError::Timeout) => {
            let mut w = worker.take().unwrap();
            let _ = w.child.kill();
            let _ = w.child.wait();
            Outcome {
                class: Class::Hang,
                detail: format!("no answer within {wall:?}, twice; the child was killed"),
                elapsed,
            }
        }
        Err(RecvTimeoutError::Disconnected) => {
            let mut w = worker.take().unwrap();
            let (class, detail) = death(&mut w);
            Outcome {
                class,
                detail,
                elapsed,
            }
        }
    };
    // Drop this case's stderr so that a later death reports its own.
    if let Some(w) = worker.as_mut() {
        w.stderr.lock().unwrap().clear();
    }
    outcome
}

/// Run `cases` through children made by `make`, one at a time, with the
/// limits. `progress` is called after each case.
///
/// A case that times out is run once more in a fresh child before it counts
/// as a hang: on a machine shared with builds a child can be starved for
/// seconds, and a hang must not depend on the load (a real one hangs twice).
pub fn run_cases(
    cases: &[Case],
    make: &dyn Fn() -> Command,
    limits: &CaseLimits,
    progress: &mut dyn FnMut(usize, &Case, &Outcome),
) -> Vec<Outcome> {
    let mut out = Vec::with_capacity(cases.len());
    let mut worker: Option<Worker> = None;
    for (k, case) in cases.iter().enumerate() {
        let mut outcome = run_one(&mut worker, make, &case.source, limits.wall);
        if outcome.class == Class::Hang {
            outcome = run_one(&mut worker, make, &case.source, limits.wall);
        }
        progress(k, case, &outcome);
        out.push(outcome);
    }
    if let Some(mut w) = worker {
        drop(w.stdin);
        let _ = w.child.wait();
    }
    out
}

// ---------------------------------------------------------------- reporting

/// Counts per class, per domain and overall.
pub fn summary(cases: &[Case], outcomes: &[Outcome]) -> String {
    let mut by_domain: BTreeMap<String, [usize; 9]> = BTreeMap::new();
    let mut total = [0usize; 9];
    for (c, o) in cases.iter().zip(outcomes) {
        let i = Class::ALL.iter().position(|x| *x == o.class).unwrap();
        by_domain.entry(c.domain.clone()).or_default()[i] += 1;
        total[i] += 1;
    }
    let mut s = format!("{:<20}", "domain");
    for c in Class::ALL {
        s += &format!("{:>9}", c.label());
    }
    s += &format!("{:>9}\n", "cases");
    let mut row = |name: &str, counts: &[usize; 9]| {
        s += &format!("{name:<20}");
        for n in counts {
            s += &format!("{n:>9}");
        }
        s += &format!("{:>9}\n", counts.iter().sum::<usize>());
    };
    for (d, counts) in &by_domain {
        row(d, counts);
    }
    row("TOTAL", &total);
    s
}

/// The slowest cases that did not hang, to judge how far the wall-clock
/// limit is from what valid work takes.
pub fn slowest(cases: &[Case], outcomes: &[Outcome], n: usize) -> String {
    let mut idx: Vec<usize> = (0..cases.len())
        .filter(|i| outcomes[*i].class != Class::Hang)
        .collect();
    idx.sort_by(|a, b| outcomes[*b].elapsed.cmp(&outcomes[*a].elapsed));
    idx.iter()
        .take(n)
        .map(|i| {
            format!(
                "{:.2} s {} {}: {}\n",
                outcomes[*i].elapsed.as_secs_f64(),
                outcomes[*i].class.label(),
                cases[*i].name,
                cases[*i].source.lines().last().unwrap_or("")
            )
        })
        .collect()
}

/// Every failing case with its function, class, detail and source.
pub fn failures(cases: &[Case], outcomes: &[Outcome], fixtures: &[Fixture]) -> String {
    let mut s = String::new();
    for (c, o) in cases.iter().zip(outcomes) {
        if o.class.is_failure() {
            s += &format!(
                "--- {} [{}] {} ({:.1} s)\n{}\n{}{}",
                o.class.label(),
                c.domain,
                c.name,
                o.elapsed.as_secs_f64(),
                o.detail.lines().next().unwrap_or(""),
                c.source,
                files_used(&c.source, fixtures)
            );
        }
    }
    s
}

/// The fixture files a case reads, shown with it so that it can be reproduced.
fn files_used(source: &str, fixtures: &[Fixture]) -> String {
    fixtures
        .iter()
        .filter(|f| source.contains(&format!("\"{}\"", f.name.trim_end_matches(".rhai"))))
        .map(|f| format!("with {} ({}):\n{}\n", f.name, f.what, f.content.trim_end()))
        .collect()
}

/// A failure's detail with numbers and positions blurred, to group cases
/// that share a cause.
pub fn signature_of(o: &Outcome) -> String {
    let first = o.detail.lines().next().unwrap_or("");
    // Drop the `case.rhai:L:C: ` prefix and digits.
    let body = match has_position(first) {
        true => first.splitn(4, ':').nth(3).unwrap_or("").trim().to_string(),
        false => first.to_string(),
    };
    let mut out = String::new();
    let mut last_digit = false;
    for ch in body.chars() {
        if ch.is_ascii_digit() {
            if !last_digit {
                out.push('N');
            }
            last_digit = true;
        } else {
            out.push(ch);
            last_digit = false;
        }
    }
    out.chars().take(160).collect()
}

/// The failures grouped by (class, function, blurred message), each group
/// with its count and its shortest source: the findings file's body.
pub fn grouped_failures(cases: &[Case], outcomes: &[Outcome], fixtures: &[Fixture]) -> String {
    let mut groups: BTreeMap<(Class, String, String), Vec<usize>> = BTreeMap::new();
    for (i, o) in outcomes.iter().enumerate() {
        if o.class.is_failure() {
            groups
                .entry((o.class, cases[i].name.clone(), signature_of(o)))
                .or_default()
                .push(i);
        }
    }
    let mut s = String::new();
    for ((class, name, sig), idx) in &groups {
        let best = *idx.iter().min_by_key(|i| cases[**i].source.len()).unwrap();
        s += &format!(
            "### {} · `{}` · {} case(s)\n\n{}\n\n```rhai\n{}```\n{}\n",
            class.label(),
            name,
            idx.len(),
            if sig.is_empty() {
                "(no message)".to_string()
            } else {
                format!("`{}`", outcomes[best].detail.lines().next().unwrap_or(""))
            },
            cases[best].source,
            match files_used(&cases[best].source, fixtures) {
                f if f.is_empty() => String::new(),
                f => format!("\n```text\n{f}```\n"),
            }
        );
    }
    s
}

/// The functions never reached: every case calling them ended in "function
/// not found" for that name (or they had no case at all). A reached call may
/// still have failed on its arguments; what matters here is that it ran.
pub fn unreached(
    forms: &[Form],
    cases: &[Case],
    outcomes: &[Outcome],
    entries: usize,
) -> Vec<usize> {
    let mut reached = vec![false; entries];
    for (c, o) in cases.iter().zip(outcomes) {
        if c.form == usize::MAX {
            continue;
        }
        let f = &forms[c.form];
        // Reached: the call returned or broke, or its error arose on the
        // call's own line (the last one: the function itself or one of its
        // arguments' expressions). An error while building a receiver, or
        // "function not found", does not count.
        let call_line = c.source.trim_end().lines().count();
        let on_call_line = error_line(&o.detail) == Some(call_line);
        let ran = match o.class {
            Class::Ok => true,
            Class::Clean => on_call_line,
            Class::NotFound => false,
            _ => true,
        };
        if ran {
            reached[f.entry] = true;
        }
    }
    (0..entries).filter(|i| !reached[*i]).collect()
}

/// The line of an error's `FILE:LINE:COL:` position.
fn error_line(msg: &str) -> Option<usize> {
    if !has_position(msg) {
        return None;
    }
    msg.split(':').nth(1)?.parse().ok()
}
