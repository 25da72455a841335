//! The solver of the dual: damped projected Newton steps on (η, ξ, v), and the
//! quantities read off a solution (the achieved KL, the least reachable
//! cross-entropy, the cross-entropy of the weights).

use super::*;

impl Dual {
    /// Minimise g over η > 0, ξ ≥ 0 and v by damped Newton steps, starting at
    /// η = std(r), ξ = 0, v = 0.
    ///
    /// The problem is solved for returns scaled to zero mean and unit standard
    /// deviation (g is shift- and scale-equivariant: η, ξ and v scale with
    /// std(r), the log-terms do not), so η can neither overflow nor underflow
    /// for any scale of rewards. Steps are truncated so that η shrinks by at
    /// most a factor ten per step and stays above `min_eta`·std(r), and ξ
    /// stops at 0; a bound coordinate whose gradient pushes outwards is held
    /// there (projected Newton). When the KL bound cannot be active
    /// (ε ≥ log N with one best sample) η rests at that floor. All r_i equal
    /// gives the weights of the log-terms alone (`degenerate`).
    pub fn solve(&self, opts: &DualOptions) -> Result<DualSolution> {
        let n = self.r.len() as f64;
        let k = self.d.ncols();
        let ny = self.ny();
        let xi_at = usize::from(self.has_xi());
        // Moments of r / max|r| so that squares cannot overflow.
        let scale = self.r.amax().max(1e-300);
        let rn = &self.r / scale;
        let mean_n = rn.mean();
        let sd_n = (rn.map(|x| (x - mean_n) * (x - mean_n)).sum() / n).sqrt();
        let mean = mean_n * scale;
        let sd = sd_n * scale;
        if sd_n <= 1e-12 {
            let w = match &self.log_terms {
                None => Vector::from_element(self.r.len(), 1.0 / n),
                Some(c) => lse_weights(c, 1.0).weights,
            };
            let p = self.sample_weights(&w);
            let fe = if k > 0 {
                (self.d.transpose() * &w).norm()
            } else {
                0.0
            };
            return Ok(DualSolution {
                eta: 0.0,
                xi: 0.0,
                v: Vector::zeros(k),
                value: mean,
                kl: self.kl(&w),
                feature_error: fe,
                ess: ess(&p),
                cross_entropy: self.cross_entropy(&w),
                weights: w,
                iterations: 0,
                converged: true,
                degenerate: true,
            });
        }
        let scaled = Dual {
            r: rn.map(|x| (x - mean_n) / sd_n),
            ..self.clone()
        };
        let min_eta = opts.min_eta;
        let mut eta = 1.0;
        let mut y = Vector::zeros(ny);
        let mut converged = false;
        let mut iterations = 0;
        let mut ev = scaled.eval_at(&join(eta, &y));
        for it in 0..opts.max_iter {
            iterations = it + 1;
            // Coordinates held at their bound: η at its floor, ξ at 0, each
            // while the gradient pushes outwards.
            let mut fixed = vec![false; 1 + ny];
            fixed[0] = eta <= min_eta * 1.000001 && ev.grad[0] > 0.0;
            if xi_at == 1 {
                fixed[1] = y[0] <= 0.0 && ev.grad[1] > 0.0;
            }
            let gmax = ev
                .grad
                .iter()
                .zip(&fixed)
                .filter(|(_, f)| !**f)
                .map(|(g, _)| g.abs())
                .fold(0.0, f64::max);
            if gmax <= opts.tol {
                converged = true;
                break;
            }
            let mut step = newton_step(&ev, &fixed, 0.0)?;
            if step[0] < 0.0 && ev.grad[0] < 0.0 && eta + step[0] < 0.1 * eta {
                // The Newton step would take η through zero although g falls
                // as η grows (the weights are too concentrated, KL > ε): the
                // quadratic model is wrong here (near one-hot weights leave
                // the Hessian in v ill-conditioned), and the truncated step
                // would walk η towards 0 along a direction that lowers g only
                // through v. Damp it (Levenberg–Marquardt) until it keeps η
                // within a factor ten: it turns towards steepest descent,
                // which raises η.
                let scale = ev.hess.diagonal().amax().max(1e-300);
                let mut mu = 1e-6 * scale;
                for _ in 0..40 {
                    step = newton_step(&ev, &fixed, mu)?;
                    if step[0] >= 0.0 || eta + step[0] >= 0.1 * eta {
                        break;
                    }
                    mu *= 10.0;
                }
            }
            // Keep η > 0: at most a factor ten smaller per step, never below the floor.
            let mut t: f64 = 1.0;
            if step[0] < 0.0 {
                t = t.min(0.9 * eta / -step[0]);
            }
            if xi_at == 1 && step[1] < 0.0 && y[0] > 0.0 {
                t = t.min(y[0] / -step[1]);
            }
            let slope = ev.grad.dot(&step);
            if slope >= 0.0 {
                // Not a descent direction: round-off dominates, we are at the optimum.
                converged = gmax <= opts.tol.sqrt();
                break;
            }
            if -slope <= 1e-13 {
                // Newton decrement below the round-off of g (≈ 1 in these units).
                converged = true;
                break;
            }
            // Backtracking (Armijo). The first, usually accepted, trial is a full
            // evaluation so that an accepted step costs one pass over the samples.
            let mut accepted = false;
            for trial in 0..60 {
                let e2 = (eta + t * step[0]).max(min_eta);
                let mut y2 = &y + step.rows(1, ny) * t;
                if xi_at == 1 {
                    y2[0] = y2[0].max(0.0);
                }
                let x2 = join(e2, &y2);
                let (g2, full) = if trial == 0 {
                    let e = scaled.eval_at(&x2);
                    (e.value, Some(e))
                } else {
                    (scaled.value_at(&x2), None)
                };
                if g2.is_finite() && g2 <= ev.value + 1e-4 * t * slope {
                    eta = e2;
                    y = y2;
                    ev = match full {
                        Some(e) => e,
                        None => scaled.eval_at(&x2),
                    };
                    accepted = true;
                    break;
                }
                t *= 0.5;
            }
            if !accepted {
                converged = gmax <= opts.tol.sqrt();
                break;
            }
        }
        // With unit-variance returns η stays below ~1/√(2ε) when the bounds
        // can be met; a HiREPS dual whose entropy bound cannot be met is
        // unbounded below along growing (η, ξ).
        if self.has_xi() && !converged && eta > 1e8 {
            return Err(Error::numerical(format!(
                "the entropy bound κ = {} cannot be met within the KL bound ε = {} (the dual is unbounded)",
                self.entropy.as_ref().map_or(0.0, |h| h.kappa),
                self.epsilon
            )));
        }
        if !converged && !self.has_xi() && self.kl(&ev.weights) > self.epsilon {
            // The last resort of a solve that stopped early with the weights
            // beyond the bound: raise η alone (v kept) until KL = ε. KL falls
            // monotonically as η grows (the weights flatten towards those of
            // v's advantages at η → ∞, which are uniform for v = 0), so
            // bisection on log η finds it; the update then keeps its trust
            // region even though the features are matched only as well as
            // v matches them.
            let kl_at = |e: f64| self.kl(&scaled.eval_at(&join(e, &y)).weights);
            let (mut lo, mut hi) = (eta.ln(), eta.ln());
            let mut expand = 0;
            while kl_at(hi.exp()) > self.epsilon && expand < 60 {
                lo = hi;
                hi += std::f64::consts::LN_2 * 4.0;
                expand += 1;
            }
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if kl_at(mid.exp()) > self.epsilon {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            eta = hi.exp();
            ev = scaled.eval_at(&join(eta, &y));
        }
        let w = ev.weights.clone();
        if w.iter().any(|x| !x.is_finite()) {
            return Err(Error::numerical(
                "the REPS dual produced non-finite weights",
            ));
        }
        let fe = if k > 0 {
            (self.d.transpose() * &w).norm()
        } else {
            0.0
        };
        let p = self.sample_weights(&w);
        let v = y.rows(xi_at, k).into_owned();
        Ok(DualSolution {
            eta: eta * sd,
            xi: if xi_at == 1 { y[0] * sd } else { 0.0 },
            v: &v * sd,
            value: ev.value * sd + mean,
            kl: self.kl(&w),
            feature_error: fe,
            ess: ess(&p),
            cross_entropy: self.cross_entropy(&w),
            weights: w,
            iterations,
            converged,
            degenerate: false,
        })
    }

    /// Σ_j w_j log(N w_j / e^{c_j}) (kl_uniform for REPS).
    fn kl(&self, w: &Vector) -> f64 {
        match &self.log_terms {
            None => kl_uniform(w),
            Some(c) => {
                let ln_n = (self.samples as f64).ln();
                w.iter()
                    .zip(c.iter())
                    .filter(|(x, _)| **x > 0.0)
                    .map(|(x, cj)| x * (x.ln() + ln_n - cj))
                    .sum::<f64>()
                    .max(0.0)
            }
        }
    }

    /// The least cross-entropy −Σ_j w_j ℓ_j that row weights within the KL
    /// bound ε can reach (0 without an entropy bound): the REPS problem that
    /// maximises E_w[ℓ] over the same rows and log-terms. An entropy bound
    /// κ at or below it cannot be met (the dual is then unbounded below).
    pub fn least_cross_entropy(&self, opts: &DualOptions) -> Result<f64> {
        let Some(h) = &self.entropy else {
            return Ok(0.0);
        };
        let mut aux = Dual::new(h.ell.clone(), Matrix::zeros(h.ell.len(), 0), self.epsilon)?;
        aux.samples = self.samples;
        aux.log_terms = self.log_terms.clone();
        let s = aux.solve(opts)?;
        Ok(-s.weights.dot(&h.ell))
    }

    /// −Σ_j w_j ℓ_j (0 without an entropy bound).
    fn cross_entropy(&self, w: &Vector) -> f64 {
        self.entropy.as_ref().map_or(0.0, |h| -w.dot(&h.ell))
    }
}

/// (η, y) as one vector.
fn join(eta: f64, y: &Vector) -> Vector {
    let mut x = Vector::zeros(1 + y.len());
    x[0] = eta;
    x.rows_mut(1, y.len()).copy_from(y);
    x
}

/// The Newton direction −H⁻¹∇g over the free coordinates (through a
/// Cholesky solve with jitter; a Levenberg shift if H is not positive
/// definite), with H + `damping`·I for a damped step; `fixed` coordinates
/// do not move.
fn newton_step(ev: &DualEval, fixed: &[bool], damping: f64) -> Result<Vector> {
    let m = ev.grad.len();
    let free: Vec<usize> = (0..m).filter(|&i| !fixed[i]).collect();
    let (h, g) = if free.len() == m {
        (ev.hess.clone(), ev.grad.clone())
    } else {
        (
            ev.hess.select_rows(&free).select_columns(&free),
            ev.grad.select_rows(&free),
        )
    };
    let mut step = Vector::zeros(m);
    if h.nrows() == 0 {
        return Ok(step);
    }
    let put = |step: &mut Vector, s: &Vector| {
        for (j, &i) in free.iter().enumerate() {
            step[i] = s[j];
        }
    };
    let scale = h.diagonal().amax().max(1e-300);
    let mut mu = damping;
    for _ in 0..12 {
        let hm = &h + Matrix::identity(h.nrows(), h.nrows()) * mu;
        if let Some(c) = nalgebra::Cholesky::new(hm) {
            let s = c.solve(&(-&g));
            if s.iter().all(|x| x.is_finite()) {
                put(&mut step, &s);
                return Ok(step);
            }
        }
        mu = if mu == 0.0 { 1e-10 * scale } else { mu * 100.0 };
    }
    // Fall back to steepest descent, scaled by the curvature.
    put(&mut step, &(-&g / scale));
    Ok(step)
}
