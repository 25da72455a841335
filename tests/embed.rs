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
