//! The cost of calling a native function from a Rhai loop: the baseline that
//! every binding must stay close to. Compares an empty script loop, a loop that
//! calls a cheap native function (`v.norm()` on a 3-vector), and a loop that
//! builds a Vector from an array each iteration.

use criterion::{criterion_group, criterion_main, Criterion};
use modpol::Runtime;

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

criterion_group!(benches, bench_native_calls);
criterion_main!(benches);
