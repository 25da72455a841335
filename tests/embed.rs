//! Embedding: a host runs scripts under limits, reads values back, and never
//! sees a panic.

use modpol::script::core::{guard, RResult};
use modpol::{Limits, Runtime};
use std::time::Duration;

#[test]
fn infinite_loop_stops_at_the_operation_limit() {
    let mut rt = Runtime::with_limits(Limits {
        max_operations: Some(100_000),
        ..Default::default()
    });
    let e = rt.eval("let i = 0;\nloop { i += 1; }").unwrap_err();
    assert!(
        e.message.contains("limit on the number of operations"),
        "{}",
        e.message
    );
    assert!(e.message.starts_with("<eval>:2:"), "{}", e.message);
    // The runtime is still usable afterwards.
    assert_eq!(rt.eval("40 + 2").unwrap().as_int().unwrap(), 42);
}

#[test]
fn deadline_stops_a_long_run() {
    let mut rt = Runtime::with_limits(Limits {
        deadline: Some(Duration::from_millis(50)),
        ..Default::default()
    });
    let e = rt.eval("loop { }").unwrap_err();
    assert!(e.message.contains("deadline"), "{}", e.message);
}

#[test]
fn call_depth_limit() {
    let mut rt = Runtime::with_limits(Limits {
        max_call_depth: Some(20),
        ..Default::default()
    });
    let e = rt.eval("fn f(n) { f(n + 1) }\nf(0)").unwrap_err();
    assert!(
        e.message.to_lowercase().contains("stack") || e.message.contains("call"),
        "{}",
        e.message
    );
}

#[test]
fn host_reads_values_back_through_the_scope() {
    let mut rt = Runtime::new();
    let _ = rt
        .eval("let v = vec([1, 2, 3]) * 2; let n = v.norm();")
        .unwrap();
    let v: modpol::math::Vector = rt.scope().get_value("v").unwrap();
    assert_eq!(v.as_slice(), &[2.0, 4.0, 6.0]);
    let n: f64 = rt.scope().get_value("n").unwrap();
    assert!((n - 56f64.sqrt()).abs() < 1e-12);
    // Variables and functions persist between calls.
    let _ = rt.eval("fn add(a, b) { a + b }").unwrap();
    assert_eq!(rt.eval("add(n, 1.0) > 8.0").unwrap().as_bool(), Ok(true));
}

#[test]
fn a_panic_in_a_native_function_becomes_a_script_error() {
    let mut rt = Runtime::new();
    rt.engine_mut().register_fn("explode", || -> RResult<i64> {
        guard(|| {
            let v: Vec<i64> = Vec::new();
            #[allow(clippy::indexing_slicing)]
            Ok(v[3])
        })
    });
    let e = rt.eval("let a = 1;\nexplode()").unwrap_err();
    assert!(
        e.message.contains("internal error in modpol"),
        "{}",
        e.message
    );
    assert!(e.message.contains("this is a bug"), "{}", e.message);
    assert!(e.message.starts_with("<eval>:2:"), "{}", e.message);
    // An unguarded panic is still caught at the runtime boundary.
    rt.engine_mut()
        .register_fn("explode_raw", || -> i64 { panic!("raw") });
    let e = rt.eval("explode_raw()").unwrap_err();
    assert!(
        e.message.contains("internal error in modpol"),
        "{}",
        e.message
    );
}

/// The deadline also stops the long native loops, which run no script
/// operation for seconds: `learn` between iterations, a controller's
/// `simulate` between rollouts; each says how far it got.
#[test]
fn deadline_stops_long_native_loops() {
    let mut rt = Runtime::with_limits(Limits {
        deadline: Some(Duration::from_millis(300)),
        ..Default::default()
    });
    let e = rt
        .eval(
            "let t = sphere(#{ dim: 5, seed: 1 });\n\
             let p = linear_gaussian(#{ mean: zeros(5), std: 0.5 });\n\
             learn(t, p, reps(), #{ iterations: 1000000, episodes: 50, seed: 3 })",
        )
        .unwrap_err();
    assert!(
        e.message.contains("deadline after") && e.message.contains("of 1000000 iterations"),
        "{}",
        e.message
    );
    assert!(e.message.starts_with("<eval>:3:"), "{}", e.message);
    let e = rt
        .eval(
            "let d = [];\n\
             for i in 0..20 { d.push(trajectory([0.0, 0.5, 1.0], [[0.0], [0.1 * i], [1.0]])); }\n\
             promp_fit(d, #{ basis: 3 }).controller(#{ dt: 0.01 }).simulate(1000000)",
        )
        .unwrap_err();
    assert!(
        e.message.contains("deadline after") && e.message.contains("of 1000000 rollouts"),
        "{}",
        e.message
    );
    // A runtime without a deadline is not stopped by an earlier one's.
    let mut free = Runtime::new();
    assert!(free
        .eval("let t = sphere(#{ dim: 2, seed: 1 }); learn(t, linear_gaussian(#{ mean: zeros(2), std: 0.5 }), reps(), #{ iterations: 2, episodes: 10 }); 1")
        .is_ok());
}
