//! The cost of calling a native function from a Rhai loop: the baseline that
//! every binding must stay close to. Compares an empty script loop, a loop that
//! calls a cheap native function (`v.norm()` on a 3-vector), and a loop that
//! builds a Vector from an array each iteration. Also the sandbox's costs:
//! the file gate (`FileAccess::gate`, one per file operation) and a sized
//! allocation (`zeros(3)`, which passes `memory::check`) with and without a
//! memory budget.

use criterion::{criterion_group, criterion_main, Criterion};
use modpol::sandbox::Access;
use modpol::{FileAccess, Limits, Runtime};
use std::path::Path;

fn bench_native_calls(c: &mut Criterion) {
    // The allocator settings of the `modpol` binary, so that the figures are
    // what `modpol run` gets.
    modpol::host::keep_freed_memory();
    let rt = Runtime::new();
    let empty = rt
        .compile("let s = 0.0; for i in 0..1000 { s += 1.0; } s", "empty")
        .unwrap();
    let norm = rt
        .compile(
            "let v = vec([1, 2, 3]); let s = 0.0; for i in 0..1000 { s += v.norm(); } s",
            "norm",
        )
        .unwrap();
    let build = rt
        .compile(
            "let s = 0.0; for i in 0..1000 { s += vec([1, 2, 3])[0]; } s",
            "build",
        )
        .unwrap();
    let mut g = c.benchmark_group("rhai_loop_1000");
    g.bench_function("empty_loop", |b| {
        b.iter(|| rt.engine().eval_ast::<f64>(&empty).unwrap())
    });
    g.bench_function("native_norm", |b| {
        b.iter(|| rt.engine().eval_ast::<f64>(&norm).unwrap())
    });
    g.bench_function("vec_from_array", |b| {
        b.iter(|| rt.engine().eval_ast::<f64>(&build).unwrap())
    });
    g.finish();
    c.bench_function("runtime_new", |b| b.iter(Runtime::new));
}

fn bench_sandbox(c: &mut Criterion) {
    modpol::host::keep_freed_memory();
    let dir = std::env::temp_dir().join(format!("modpol-bench-gate-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("runs/a")).unwrap();
    std::fs::write(dir.join("runs/a/demo.csv"), "t,q\n0,0\n1,1\n").unwrap();
    let files = FileAccess::roots(&[] as &[&Path], &[&dir]).unwrap();
    let existing = dir.join("runs/a/demo.csv");
    let new = dir.join("runs/a/new/curve.png");
    let outside = dir.join("runs/../../elsewhere.json");
    let mut g = c.benchmark_group("file_gate");
    g.bench_function("read_existing", |b| {
        b.iter(|| files.gate("load_demos", &existing, Access::Read).unwrap())
    });
    g.bench_function("write_new", |b| {
        b.iter(|| files.gate("plot_curves", &new, Access::Write).unwrap())
    });
    g.bench_function("refused", |b| {
        b.iter(|| files.gate("save", &outside, Access::Write).unwrap_err())
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);

    // zeros(3) passes memory::check: without a budget, with the budget check
    // alone, and with the budget and the Rhai size limits it also sets.
    let src = "let s = 0; for i in 0..1000 { s += zeros(3).len(); } s";
    let mut g = c.benchmark_group("rhai_loop_1000");
    let budget = Some(256 << 20);
    for (name, check, rhai_limits) in [
        ("zeros3_no_budget", None, None),
        ("zeros3_budget_check", budget, None),
        ("zeros3_budget_and_rhai_limits", budget, budget),
    ] {
        let rt = Runtime::with_limits(Limits {
            max_memory: rhai_limits,
            ..Default::default()
        });
        let ast = rt.compile(src, name).unwrap();
        g.bench_function(name, |b| {
            b.iter(|| {
                modpol::memory::with_budget(check, || rt.engine().eval_ast::<i64>(&ast).unwrap())
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench_native_calls, bench_sandbox);
criterion_main!(benches);
