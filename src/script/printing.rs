//! Printing arrays and maps with a depth limit: Rhai's own `to_string` of an
//! array recurses once per level of nesting, so printing a value nested
//! 10 000 deep (`for i in 0..10000 { a = [a]; }`) overflowed the stack and
//! aborted the process. These overrides print as Rhai does (`[1, "x"]`,
//! `#{"k": 2}`, each leaf through its own `to_debug`) down to
//! [`MAX_PRINT_DEPTH`] levels and write `[…]` / `#{…}` below.

use super::core::Registrar;
use rhai::{Array, Dynamic, ImmutableString, Map, NativeCallContext};
use std::fmt::Write;

/// How many levels of nested arrays and maps are printed.
pub const MAX_PRINT_DEPTH: usize = 32;

fn leaf(ctx: &NativeCallContext, x: &Dynamic) -> String {
    ctx.call_native_fn::<ImmutableString>("to_debug", (x.clone(),))
        .map(|s| s.to_string())
        .unwrap_or_else(|_| format!("{x:?}"))
}

fn write_value(ctx: &NativeCallContext, x: &Dynamic, depth: usize, out: &mut String) {
    if let Some(a) = x.read_lock::<Array>() {
        write_array(ctx, &a, depth, out);
    } else if let Some(m) = x.read_lock::<Map>() {
        write_map(ctx, &m, depth, out);
    } else {
        out.push_str(&leaf(ctx, x));
    }
}

fn write_array(ctx: &NativeCallContext, a: &Array, depth: usize, out: &mut String) {
    if depth >= MAX_PRINT_DEPTH {
        out.push_str("[…]");
        return;
    }
    out.push('[');
    for (i, x) in a.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        write_value(ctx, x, depth + 1, out);
    }
    out.push(']');
}

fn write_map(ctx: &NativeCallContext, m: &Map, depth: usize, out: &mut String) {
    if depth >= MAX_PRINT_DEPTH {
        out.push_str("#{…}");
        return;
    }
    out.push_str("#{");
    for (i, (k, x)) in m.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        let _ = write!(out, "{k:?}: ");
        write_value(ctx, x, depth + 1, out);
    }
    out.push('}');
}

/// Register the depth-limited `print`, `to_string`, `debug` and `to_debug`
/// of arrays and maps (they take precedence over Rhai's package functions).
pub fn register(r: &mut Registrar) {
    r.domain("printing");
    for name in ["print", "to_string", "debug", "to_debug"] {
        r.overload(name, |ctx: NativeCallContext, a: &mut Array| {
            let mut s = String::new();
            write_array(&ctx, a, 0, &mut s);
            s
        });
        r.overload(name, |ctx: NativeCallContext, m: &mut Map| {
            let mut s = String::new();
            write_map(&ctx, m, 0, &mut s);
            s
        });
    }
    let help = format!(
        "as Rhai prints them, {MAX_PRINT_DEPTH} levels of nesting deep and […] / #{{…}} below"
    );
    r.doc(
        "print debug",
        "print(x), debug(x)",
        "print a value (debug: its debug form, with the position)",
    );
    r.doc(
        "to_string to_debug",
        "array: a.to_string(), a.to_debug()",
        &format!("arrays {help}"),
    );
    r.doc(
        "to_string to_debug",
        "map: m.to_string(), m.to_debug()",
        &format!("maps {help}"),
    );
}
