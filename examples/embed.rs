//! Embedding modpol in another Rust program: build a sandboxed runtime, hand
//! the script an input, run it, and read typed values back.
//!
//! Run with `cargo run --example embed`.

use modpol::math::Vector;
use modpol::{Limits, Runtime};
use std::time::Duration;

fn main() {
    // Limits let a host run untrusted scripts safely.
    let mut rt = Runtime::with_limits(Limits {
        max_operations: Some(10_000_000),
        max_call_depth: Some(64),
        deadline: Some(Duration::from_secs(5)),
        ..Default::default()
    });
    rt.set_seed(42);
    // Give the script an input value through the scope.
    rt.scope_mut().push("gain", 2.5_f64);
    let script = r#"
        let noise = [];
        for i in 0..5 { noise.push(randn()); }
        let v = vec(noise) * gain;
        let summary = v.norm();
        v
    "#;
    match rt.eval(script) {
        Ok(value) => {
            let v: Vector = value.cast();
            let norm: f64 = rt.scope().get_value("summary").unwrap_or(f64::NAN);
            println!(
                "the script returned a Vector of length {} with norm {norm:.4}",
                v.len()
            );
        }
        Err(e) => {
            eprintln!("script failed: {e}");
            std::process::exit(1);
        }
    }
    // Errors come back as values with the script position; nothing panics.
    if let Err(e) = rt.eval("let x = vec([1, 2]) + vec([1]);") {
        println!("a bad script reports: {e}");
    }
}
