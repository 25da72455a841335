//! The README's demo, run as a newcomer would (reduced mode): it must print
//! what it learned and write its pictures.

mod common;
mod pictures;

#[test]
fn quickstart_runs_learns_and_draws() {
    // Run as the README says (reduced mode, pictures into a fresh folder);
    // run_script also checks that nothing is written elsewhere and that every
    // printed number has at most 7 significant digits.
    let run = common::run_script("quickstart.rhai");
    let stdout = &run.stdout;
    // REPS improves on the initial policy and its KL sits at the bound.
    let line = stdout
        .lines()
        .find(|l| l.starts_with("REPS ε = 0.5"))
        .unwrap();
    let nums: Vec<f64> = line
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
        .filter_map(|w| w.parse().ok())
        .collect();
    let (first, last) = (nums[1], nums[2]);
    assert!(last > first + 5.0 && last < 0.0, "{line}");
    // Each run's last update reports its KL next to its bound, printed to 7
    // significant digits (a step of 1e-7 at the bound).
    let bounds: Vec<(f64, f64)> = stdout
        .lines()
        .filter(|l| l.contains("last update:"))
        .map(|l| (number_after(l, "KL = "), number_after(l, "(bound ")))
        .collect();
    assert_eq!(bounds.len(), 2, "{stdout}");
    for ((kl, eps), want) in bounds.iter().zip([0.5, 1.0]) {
        assert_eq!(*eps, want, "{stdout}");
        assert!((kl - eps).abs() < 1e-6, "KL {kl} for the bound {eps}");
    }
    for f in ["quickstart.png", "quickstart_promp.png"] {
        pictures::assert_drawn(&run.path().join(f), None);
    }
}

/// The number that follows `key` in `line` (up to the next space, comma or parenthesis).
fn number_after(line: &str, key: &str) -> f64 {
    let i = line
        .find(key)
        .unwrap_or_else(|| panic!("no `{key}` in {line}"))
        + key.len();
    let rest = &line[i..];
    let end = rest.find([' ', ',', ')']).unwrap_or(rest.len());
    rest[..end]
        .parse()
        .unwrap_or_else(|e| panic!("`{}` after `{key}`: {e}", &rest[..end]))
}

/// The check on printed numbers fails on what the quickstart printed before
/// `fmt` (a float with every digit) and passes on counts, vectors, exponents.
#[test]
fn long_floats_fail_the_readable_numbers_check() {
    let before =
        "expected return -17.267339774998277 -> -0.000000001706322135435988 after 4000.0 episodes";
    assert!(
        std::panic::catch_unwind(|| common::assert_readable_numbers("before", before)).is_err()
    );
    assert_eq!(
        common::number_tokens(before),
        ["17.267339774998277", "0.000000001706322135435988", "4000.0"]
    );
    common::assert_readable_numbers(
        "after",
        "return -17.27 -> -1.706e-9 after 4000 episodes, [0.2818, 0.1128] at t = 0.6.",
    );
    assert_eq!(
        common::number_tokens("a 1.5e-9, [2, 3.25] at t = 0.6."),
        ["1.5e-9", "2", "3.25", "0.6"]
    );
}
