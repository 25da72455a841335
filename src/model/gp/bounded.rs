//! L-BFGS inside a box lo ≤ x ≤ hi, by projection: the GP's
//! hyper-parameter optimiser.
//!
//! Each iteration splits the variables into an active set (at a bound, with
//! the gradient pushing outward: Bertsekas' ε-active set, ε shrinking with
//! the projected gradient) and the free rest. The two-loop recursion gives
//! the quasi-Newton direction on the free variables from the last m pairs
//! (s, y) restricted to them; the active ones stay put. Armijo backtracking
//! runs along the projected path P(x + αd), starting from α = 1 (after the
//! first iteration the quasi-Newton step is usually accepted as it is).
//!
//! Why hand-written: argmin's L-BFGS has no bounds. The marginal likelihood
//! of ARD length-scales often runs to the upper bound (an input the data do
//! not resolve), and the earlier way of keeping argmin inside the box (the
//! likelihood extended past the bounds with a quadratic wall) spent about
//! half of its evaluations on steps into the wall: 81 evaluations for 40
//! iterations on the 18-D, n = 500 benchmark. With the bounds handled by
//! projection a variable that reaches its bound leaves the search, and a
//! step costs about one evaluation: 57 for the same fit's 50 iterations.

use crate::error::{Error, Result};

/// How [`Search::iterate`] stops.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Settings {
    /// The most iterations (each one step, usually one evaluation).
    pub max_iterations: usize,
    /// Converged when every component of the projected gradient
    /// x − P(x − ∇f) is at most this.
    pub tol_grad: f64,
    /// Converged when a full (not shortened) step lowers f by less than this.
    pub tol_cost: f64,
    /// The largest change of any variable in the first step (which has no
    /// curvature information yet to scale it).
    pub first_step: f64,
}

/// The (s, y) pairs kept: 10 as in L-BFGS's usual m (Nocedal & Wright §7.2).
const MEMORY: usize = 10;
/// Armijo's sufficient-decrease constant c₁.
const ARMIJO: f64 = 1e-4;
/// Backtracking steps before the line search gives up (α then ≈ 10⁻²⁰).
const MAX_BACKTRACKS: usize = 20;
/// The largest ε of the ε-active set.
const EPS_ACTIVE: f64 = 1e-3;

/// A search in progress: the current point, f and its gradient there, the
/// curvature pairs, and how many times f was evaluated. A search can be
/// continued ([`Search::iterate`] again) with its memory, so that a run cut
/// into pieces (the GP's screening of starts, then the best one's
/// continuation) takes the same steps as one run.
#[derive(Clone, Debug)]
pub(crate) struct Search {
    pub x: Vec<f64>,
    pub value: f64,
    gradient: Vec<f64>,
    pairs: Vec<(Vec<f64>, Vec<f64>)>,
    pub evaluations: usize,
}

fn project(x: &mut [f64], lo: &[f64], hi: &[f64]) {
    for ((v, l), h) in x.iter_mut().zip(lo).zip(hi) {
        *v = v.clamp(*l, *h);
    }
}

fn dot_free(a: &[f64], b: &[f64], free: &[bool]) -> f64 {
    a.iter()
        .zip(b)
        .zip(free)
        .filter(|(_, f)| **f)
        .map(|((a, b), _)| a * b)
        .sum()
}

impl Search {
    /// Start at `x0` projected into the box (an error of `f` there is
    /// returned).
    pub(crate) fn start(
        mut f: impl FnMut(&[f64]) -> Result<(f64, Vec<f64>)>,
        x0: &[f64],
        lo: &[f64],
        hi: &[f64],
    ) -> Result<Search> {
        let mut x = x0.to_vec();
        project(&mut x, lo, hi);
        let (value, gradient) = f(&x)?;
        if !value.is_finite() || gradient.iter().any(|v| !v.is_finite()) {
            return Err(Error::numerical(
                "the objective is not finite at the optimiser's start",
            ));
        }
        Ok(Search {
            x,
            value,
            gradient,
            pairs: Vec::with_capacity(MEMORY),
            evaluations: 1,
        })
    }

    /// Up to `settings.max_iterations` more iterations; returns whether the
    /// search converged (rather than ran out of iterations). An error of
    /// `f` at a trial point counts as a failed trial (the step is
    /// shortened), so that a step into a region where `f` cannot be
    /// evaluated (a singular kernel matrix) is not fatal.
    pub(crate) fn iterate(
        &mut self,
        mut f: impl FnMut(&[f64]) -> Result<(f64, Vec<f64>)>,
        lo: &[f64],
        hi: &[f64],
        settings: Settings,
    ) -> bool {
        let n = self.x.len();
        for _ in 0..settings.max_iterations {
            let (x, g) = (&self.x, &self.gradient);
            // The projected gradient x − P(x − g): zero exactly at a KKT point.
            let pg_norm = (0..n)
                .map(|i| (x[i] - (x[i] - g[i]).clamp(lo[i], hi[i])).abs())
                .fold(0.0f64, f64::max);
            if pg_norm <= settings.tol_grad {
                return true;
            }
            let eps = EPS_ACTIVE.min(pg_norm);
            let free: Vec<bool> = (0..n)
                .map(|i| {
                    !((x[i] <= lo[i] + eps && g[i] > 0.0) || (x[i] >= hi[i] - eps && g[i] < 0.0))
                })
                .collect();
            let mut d = direction(g, &self.pairs, &free, settings.first_step);
            if dot_free(g, &d, &free) >= 0.0 {
                // Not a descent direction (curvature pairs from another
                // active set): forget them and take the scaled gradient.
                self.pairs.clear();
                d = direction(g, &self.pairs, &free, settings.first_step);
            }
            let mut alpha = 1.0;
            let mut accepted = None;
            for _ in 0..MAX_BACKTRACKS {
                let mut trial: Vec<f64> = (0..n).map(|i| x[i] + alpha * d[i]).collect();
                project(&mut trial, lo, hi);
                let step: Vec<f64> = (0..n).map(|i| trial[i] - x[i]).collect();
                if step.iter().all(|s| *s == 0.0) {
                    break;
                }
                self.evaluations += 1;
                match f(&trial) {
                    Ok((ft, gt)) if ft.is_finite() && gt.iter().all(|v| v.is_finite()) => {
                        let predicted: f64 = g.iter().zip(&step).map(|(a, b)| a * b).sum();
                        if ft <= self.value + ARMIJO * predicted {
                            accepted = Some((trial, ft, gt, step));
                            break;
                        }
                        // The minimiser of the quadratic through f(x), its
                        // slope and f(trial), kept within [0.1α, 0.5α].
                        let curvature = ft - self.value - predicted;
                        alpha *= if curvature > 0.0 {
                            (-predicted / (2.0 * curvature)).clamp(0.1, 0.5)
                        } else {
                            0.5
                        };
                    }
                    _ => alpha *= 0.1,
                }
            }
            let full_step = alpha == 1.0;
            let Some((trial, ft, gt, step)) = accepted else {
                // No decrease along the projected path: as close to a
                // minimum as f's round-off lets the search get.
                return true;
            };
            let y: Vec<f64> = (0..n).map(|i| gt[i] - g[i]).collect();
            let sy: f64 = step.iter().zip(&y).map(|(a, b)| a * b).sum();
            let norm = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
            // Keep a pair only with positive curvature, so that the implied
            // inverse Hessian stays positive definite.
            if sy > 1e-10 * norm(&y) * norm(&step) {
                if self.pairs.len() == MEMORY {
                    self.pairs.remove(0);
                }
                self.pairs.push((step, y));
            }
            let decrease = self.value - ft;
            self.x = trial;
            self.value = ft;
            self.gradient = gt;
            // A full quasi-Newton step that gains less than the tolerance:
            // its quadratic model says the rest to gain is of that size.
            // (After a shortened step the model was wrong, and a small gain
            // says nothing about what is left.)
            if full_step && decrease < settings.tol_cost {
                return true;
            }
        }
        false
    }
}

/// −H g on the free variables (zero on the active ones) by the two-loop
/// recursion over `pairs` restricted to the free variables, with
/// H₀ = (sᵀy / yᵀy) I from the newest pair. Without pairs, the gradient
/// scaled so that its largest free component moves by `first_step`.
fn direction(
    g: &[f64],
    pairs: &[(Vec<f64>, Vec<f64>)],
    free: &[bool],
    first_step: f64,
) -> Vec<f64> {
    let n = g.len();
    let mut q: Vec<f64> = (0..n).map(|i| if free[i] { g[i] } else { 0.0 }).collect();
    let usable: Vec<(&Vec<f64>, &Vec<f64>, f64)> = pairs
        .iter()
        .filter_map(|(s, y)| {
            let sy = dot_free(s, y, free);
            (sy > 0.0).then_some((s, y, 1.0 / sy))
        })
        .collect();
    if usable.is_empty() {
        let gmax = q.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let scale = if gmax > 0.0 { first_step / gmax } else { 0.0 };
        return q.iter().map(|v| -scale * v).collect();
    }
    let mut alphas = vec![0.0; usable.len()];
    for (k, (s, y, rho)) in usable.iter().enumerate().rev() {
        let a = rho * dot_free(s, &q, free);
        alphas[k] = a;
        for i in 0..n {
            if free[i] {
                q[i] -= a * y[i];
            }
        }
    }
    let (s, y, _) = usable[usable.len() - 1];
    let gamma = dot_free(s, y, free) / dot_free(y, y, free);
    for v in q.iter_mut() {
        *v *= gamma;
    }
    for (k, (s, y, rho)) in usable.iter().enumerate() {
        let b = rho * dot_free(y, &q, free);
        for i in 0..n {
            if free[i] {
                q[i] += (alphas[k] - b) * s[i];
            }
        }
    }
    q.iter().map(|v| -v).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Start at x0 and iterate: the search's point and value.
    fn minimise(
        mut f: impl FnMut(&[f64]) -> Result<(f64, Vec<f64>)>,
        x0: &[f64],
        lo: &[f64],
        hi: &[f64],
        s: Settings,
    ) -> Result<Search> {
        let mut search = Search::start(&mut f, x0, lo, hi)?;
        search.iterate(&mut f, lo, hi, s);
        Ok(search)
    }

    fn settings(max_iterations: usize) -> Settings {
        Settings {
            max_iterations,
            tol_grad: 1e-10,
            tol_cost: 0.0,
            first_step: 1.0,
        }
    }

    /// Rosenbrock's valley inside a box that contains its minimum (1, 1):
    /// L-BFGS reaches it to 1e-8 and the bounds never bind.
    #[test]
    fn an_interior_minimum_is_found() {
        let f = |x: &[f64]| {
            let (a, b) = (x[0], x[1]);
            Ok((
                (1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2),
                vec![
                    -2.0 * (1.0 - a) - 400.0 * a * (b - a * a),
                    200.0 * (b - a * a),
                ],
            ))
        };
        let lo = [-5.0, -5.0];
        let hi = [5.0, 5.0];
        let m = minimise(f, &[-1.2, 1.0], &lo, &hi, settings(200)).unwrap();
        assert!(
            (m.x[0] - 1.0).abs() < 1e-8 && (m.x[1] - 1.0).abs() < 1e-8,
            "{:?}",
            m.x
        );
        assert!(m.value < 1e-15);
        // Cut into pieces of 7 iterations, the search takes the same steps
        // as in one run: the memory goes on with it.
        let mut pieces = Search::start(f, &[-1.2, 1.0], &lo, &hi).unwrap();
        let mut converged = false;
        while !converged {
            converged = pieces.iterate(f, &lo, &hi, settings(7));
        }
        assert_eq!(
            (pieces.x.clone(), pieces.evaluations),
            (m.x.clone(), m.evaluations)
        );
    }

    /// A convex quadratic whose unconstrained minimum (3, −2, 0.5) lies
    /// outside the box [−1, 1]³ in two coordinates: the bound-constrained
    /// minimum is the KKT point (1, −1, x₂*) where x₂* solves the free
    /// coordinate's equation with the other two at their bounds. Checked
    /// to 1e-9 against that closed form, and every iterate stays feasible.
    #[test]
    fn a_minimum_on_the_bounds_is_the_kkt_point() {
        // f = ½ (x − c)ᵀ A (x − c), A positive definite with couplings.
        let a = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let c = [3.0, -2.0, 0.5];
        let lo = [-1.0; 3];
        let hi = [1.0; 3];
        let mut feasible = true;
        let f = |x: &[f64]| {
            feasible &= x.iter().all(|v| (-1.0..=1.0).contains(v));
            let r: Vec<f64> = (0..3).map(|i| x[i] - c[i]).collect();
            let ar: Vec<f64> = (0..3)
                .map(|i| (0..3).map(|j| a[i][j] * r[j]).sum())
                .collect();
            Ok((0.5 * (0..3).map(|i| r[i] * ar[i]).sum::<f64>(), ar))
        };
        let m = minimise(f, &[0.0, 0.0, 0.0], &lo, &hi, settings(100)).unwrap();
        // With x₀ = 1, x₁ = −1: ∂f/∂x₂ = 0.5(1 − 3) + 0.2(−1 + 2) + 2(x₂ − 0.5) = 0.
        let x2 = 0.5 - (0.5 * (1.0 - 3.0) + 0.2 * (-1.0 + 2.0)) / 2.0;
        assert!(feasible);
        assert_eq!((m.x[0], m.x[1]), (1.0, -1.0));
        assert!((m.x[2] - x2).abs() < 1e-9, "{} vs {x2}", m.x[2]);
        // And the multipliers of the two active bounds have the right sign.
        let r = [1.0 - c[0], -1.0 - c[1], x2 - c[2]];
        let g0: f64 = (0..3).map(|j| a[0][j] * r[j]).sum();
        let g1: f64 = (0..3).map(|j| a[1][j] * r[j]).sum();
        assert!(g0 < 0.0 && g1 > 0.0);
    }

    /// A trial point where f fails (as a singular kernel matrix does) only
    /// shortens the step: f = (x − 2)² on [0, 10], undefined above 3.
    #[test]
    fn a_failing_trial_point_shortens_the_step() {
        let f = |x: &[f64]| {
            if x[0] > 3.0 {
                Err(crate::error::Error::numerical("undefined"))
            } else {
                Ok(((x[0] - 2.0).powi(2), vec![2.0 * (x[0] - 2.0)]))
            }
        };
        let s = Settings {
            first_step: 5.0,
            ..settings(50)
        };
        let m = minimise(f, &[0.0], &[0.0], &[10.0], s).unwrap();
        assert!((m.x[0] - 2.0).abs() < 1e-8, "{:?}", m.x);
    }
}
