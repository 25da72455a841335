//! Numbers people read: [`significant`] prints a number with a given count
//! of significant digits, `%g`-style, and [`round_to`] rounds to decimal
//! places. Rhai's own float printing carries every digit of the shortest
//! round-trip form (`-0.000000001706322135435988`); the script functions
//! `fmt` and `round_to`, and the pictures' tick labels, use these instead.

/// The most significant digits `fmt` prints: an f64 carries 15–17.
pub const MAX_DIGITS: i64 = 17;

/// `x` with `digits` significant digits (1–17). Fixed notation for
/// 1e-4 ≤ |x| < 1e7, scientific (`-1.706e-9`) outside, so a printed number
/// never has more than `digits` significant digits nor a run of padding
/// zeros; trailing zeros after the decimal point are dropped (`4000`, `0.5`),
/// zero prints as `0`, and NaN and ±∞ as `NaN`, `inf` and `-inf`.
pub fn significant(x: f64, digits: usize) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".into();
    }
    let digits = digits.clamp(1, MAX_DIGITS as usize);
    // The decimal exponent after rounding to `digits` (9.9996 → 1.000e1).
    let sci = format!("{:.*e}", digits - 1, x);
    let (mantissa, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    if !(-4..7).contains(&exp) {
        format!("{}e{exp}", trim_zeros(mantissa))
    } else if exp < digits as i32 {
        let decimals = (digits as i32 - 1 - exp) as usize;
        trim_zeros(&format!("{x:.decimals$}")).to_string()
    } else {
        // Fewer digits than the integer part has (12345.678 to 3 → 12300):
        // the rounded mantissa's digits, then zeros.
        let figures: String = mantissa.chars().filter(char::is_ascii_digit).collect();
        let zeros = "0".repeat((exp + 1) as usize - figures.len());
        let sign = if x < 0.0 { "-" } else { "" };
        format!("{sign}{figures}{zeros}")
    }
}

/// Drop trailing zeros after a decimal point, and the point if nothing follows.
fn trim_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

/// `x` rounded to `decimals` places (0–15), through its exact decimal
/// expansion: `2.675.round_to(2)` is 2.67, as the double nearest 2.675 is
/// 2.67499999…, where scaling by 100 and rounding would give 2.68.
pub fn round_to(x: f64, decimals: usize) -> f64 {
    if !x.is_finite() {
        return x;
    }
    format!("{x:.decimals$}").parse().unwrap_or(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits_in_fixed_and_scientific_notation() {
        let cases = [
            (-0.000000001706322135435988, 4, "-1.706e-9"),
            (-17.267339774998277, 7, "-17.26734"),
            (0.5000001342810746, 7, "0.5000001"),
            (4000.0, 7, "4000"),
            (4000.0, 2, "4000"),
            (12345.678, 3, "12300"),
            (2.0 / 3.0, 4, "0.6667"),
            (0.00012345, 3, "0.000123"),
            (0.000012345, 3, "1.23e-5"),
            (9.9996, 4, "10"),
            (9_999_999.6, 7, "1e7"),
            (1.5e300, 3, "1.5e300"),
            (-2.5, 1, "-2"), // ties to even, as the decimal expansion of 2.5 is exact
            (0.0, 5, "0"),
            (-0.0, 5, "0"),
            (1.0, 17, "1"),
            (0.1, 17, "0.10000000000000001"),
        ];
        for (x, d, want) in cases {
            assert_eq!(significant(x, d), want, "significant({x}, {d})");
        }
        assert_eq!(significant(f64::NAN, 3), "NaN");
        assert_eq!(significant(f64::NEG_INFINITY, 3), "-inf");
    }

    /// Every printed form reads back within half a unit in the last digit,
    /// and has at most `digits` significant digits.
    #[test]
    fn a_printed_number_reads_back_to_its_precision() {
        let mut x = 1.234567890123e-12;
        while x < 1e15 {
            for s in [x, -x * 7.77] {
                for d in 1..=9 {
                    let p = significant(s, d);
                    let back: f64 = p.parse().unwrap();
                    let ulp = 10f64.powi(s.abs().log10().floor() as i32 - d as i32 + 1);
                    assert!((back - s).abs() <= 0.5 * ulp * (1.0 + 1e-9), "{s} {d} {p}");
                    let mantissa = p.split('e').next().unwrap();
                    let figures = mantissa
                        .chars()
                        .filter(char::is_ascii_digit)
                        .skip_while(|c| *c == '0')
                        .count();
                    assert!(figures <= d.max(7), "{s} {d} {p}");
                }
            }
            x *= 3.7;
        }
    }

    #[test]
    fn rounding_to_decimal_places_uses_the_exact_value() {
        assert_eq!(round_to(2.675, 2), 2.67);
        assert_eq!(round_to(2.0 / 3.0, 3), 0.667);
        assert_eq!(round_to(-1.25, 1), -1.2);
        assert_eq!(round_to(1234.5678, 0), 1235.0);
        assert!(round_to(f64::NAN, 2).is_nan());
    }
}
