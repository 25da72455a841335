//! The `numbers` domain: `fmt(x, digits)` prints a number (or each entry of a
//! vector or array) with a given count of significant digits, `%g`-style, and
//! `x.round_to(decimals)` rounds a float to a count of decimal places (both
//! from [`crate::math::format`]). Rhai prints a float with every digit of its
//! shortest round-trip form; results are read by people, so the shipped
//! scripts print through `fmt`.

use super::core::{err, guard, int, num, type_name, vector, RResult, Registrar};
use crate::math::format::{round_to, significant, MAX_DIGITS};
use rhai::Dynamic;

fn digits_arg(d: &Dynamic, what: &str) -> RResult<usize> {
    let n = int(d, what)?;
    if !(1..=MAX_DIGITS).contains(&n) {
        return Err(err(format!(
            "{what} must be from 1 to {MAX_DIGITS} significant digits, got {n}"
        )));
    }
    Ok(n as usize)
}

/// Register `fmt` and `round_to`.
pub fn register(r: &mut Registrar) {
    r.domain("numbers");
    r.func(
        "fmt",
        "fmt(x, digits) -> string",
        "x with `digits` significant digits (1-17): fmt(-0.0000000017063, 3) is \
         \"-1.71e-9\", fmt(4000.0, 7) is \"4000\", fmt(2.0 / 3.0, 4) is \"0.6667\"; \
         scientific notation below 1e-4 and from 1e7; a Vector or array prints as \
         [a, b, ...] with each entry so",
        |x: Dynamic, digits: Dynamic| -> RResult<String> {
            guard(|| {
                let digits = digits_arg(&digits, "fmt's digits")?;
                if x.is_float() || x.is_int() {
                    return Ok(significant(num(&x, "fmt's x")?, digits));
                }
                if !(x.is_array() || x.is::<crate::math::Vector>()) {
                    return Err(err(format!(
                        "fmt takes a number, a Vector or an array of numbers, got {}",
                        type_name(&x)
                    )));
                }
                let v = vector(&x, "fmt's x")?;
                let items: Vec<String> = v.iter().map(|&e| significant(e, digits)).collect();
                Ok(format!("[{}]", items.join(", ")))
            })
        },
    );
    r.func(
        "round_to",
        "x.round_to(decimals) -> float",
        "x rounded to `decimals` places (0-15), from its exact decimal value: \
         (2.0 / 3.0).round_to(3) is 0.667; an integer x is returned as a float",
        |x: Dynamic, decimals: Dynamic| -> RResult<f64> {
            guard(|| {
                let x = num(&x, "round_to's x")?;
                let d = int(&decimals, "round_to's decimals")?;
                if !(0..=15).contains(&d) {
                    return Err(err(format!(
                        "round_to's decimals must be from 0 to 15, got {d}"
                    )));
                }
                Ok(round_to(x, d as usize))
            })
        },
    );
}
