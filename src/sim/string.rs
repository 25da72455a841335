//! An inextensible string of point masses, solved directly: position-based
//! dynamics (Müller et al. 2007) whose distance constraints along the chain
//! are solved together, as one tridiagonal system per Newton iteration
//! (Deul et al. 2018 do this for any tree; a chain is its simplest case),
//! instead of one constraint at a time.
//!
//! Why by hand: rapier's iterative solver, on a 44-link chain carrying a ball
//! 100 times heavier than a link, left the string 3–6 % stretched at
//! 12 substeps (2.4 % at 4 sweeps per substep, 1.5× the cost), its soft-body
//! rope 1.5–4 %, and its reduced-coordinate multibody held it (0.06 %) at
//! 300× the cost. A direct solve of the chain is exact at O(n).
//!
//! The string hangs from a fixed anchor (particle 0) and ends at a body (the
//! ball) given each step as one more particle with its own mass, whose
//! position the solve corrects: that correction is the string's pull on it.
//! Every segment keeps its length — a chain of short rigid links with free
//! joints, as a string of 2.5 cm links on a 19 cm pole is: it folds and
//! wraps, it never stretches. (Tension-only segments, which may also bunch
//! up, made the active set change between Newton iterations and the solve
//! converge only linearly: 1.2 % stretch in a falling chain at 4
//! iterations, 0.1 % at 20.) The
//! particles collide with a vertical pole (a cylinder about the z axis), a
//! floor and a ceiling, with Coulomb friction on the pole.

use nalgebra::Vector3;

/// What the string's particles collide with.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacles {
    /// Radius of the pole about the z axis (m).
    pub pole_radius: f64,
    /// Height of the pole's top (m).
    pub pole_height: f64,
    /// Height of the floor (m).
    pub floor: f64,
    /// Height of the ceiling (m).
    pub ceiling: f64,
    /// Coulomb friction between string and pole.
    pub friction: f64,
}

/// A string of point masses (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct StringChain {
    /// Particle positions; particle 0 is the fixed anchor.
    pub x: Vec<Vector3<f64>>,
    /// Particle velocities.
    pub v: Vec<Vector3<f64>>,
    /// Rest length of segment i (particle i to i + 1; the last one ends at
    /// the end body).
    rest: Vec<f64>,
    /// The shortest rest length (the solve's tolerances are fractions of it).
    shortest: f64,
    /// Inverse mass of each particle (0 for the anchor), then of the end body
    /// (set by each step).
    w: Vec<f64>,
    /// The string's radius (its contact skin).
    radius: f64,
    /// The end body's radius: its correction, too, keeps it out of the
    /// obstacles (the ball's own contacts are its simulation's).
    end_radius: f64,
    /// Linear damping (1/s).
    damping: f64,
    /// The solve's working vectors, kept between steps (a rollout takes
    /// hundreds of steps of several Newton iterations each).
    scratch: Scratch,
}

/// Working vectors of a step: the predicted positions, and for the
/// tridiagonal solve the segments' directions, the off-diagonal and the
/// Thomas algorithm's modified coefficients.
#[derive(Clone, Debug, Default, PartialEq)]
struct Scratch {
    /// The predicted positions (the particles, then the end body).
    p: Vec<Vector3<f64>>,
    dir: Vec<Vector3<f64>>,
    upper: Vec<f64>,
    cp: Vec<f64>,
    dp: Vec<f64>,
}

/// The chain solve (alternating with the collisions) stops once no segment's
/// length is off by more than this fraction of the shortest link (25 nm for
/// tetherball's 2.5 cm links): usually
/// after 2–3 Newton iterations; a chain whipping straight at its end (a
/// near-singular step) takes more, up to `MAX_ITERATIONS`.
const TOLERANCE: f64 = 1e-6;

/// The error (fraction of the shortest link) below which a solve that has
/// stopped converging is left as it is.
const STALLED: f64 = 1e-3;

/// The most Newton iterations per step.
const MAX_ITERATIONS: usize = 50;

impl StringChain {
    /// A string through `points` (the first is the anchor), each segment at
    /// its rest length, ending at a body at `end` (its own particle, not in
    /// `points`, a ball of `end_radius`), with the string's `mass` spread over
    /// the free particles.
    pub fn new(
        points: &[Vector3<f64>],
        end: (Vector3<f64>, f64),
        mass: f64,
        radius: f64,
        damping: f64,
    ) -> StringChain {
        let (end, end_radius) = end;
        let n = points.len();
        let mut rest: Vec<f64> = points.windows(2).map(|p| (p[1] - p[0]).norm()).collect();
        rest.push((end - points[n - 1]).norm());
        let m = mass / (n - 1).max(1) as f64;
        // One more slot for the end body, whose inverse mass comes with each step.
        let mut w = vec![1.0 / m; n + 1];
        w[0] = 0.0;
        let shortest = rest.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        StringChain {
            x: points.to_vec(),
            v: vec![Vector3::zeros(); n],
            rest,
            shortest,
            w,
            radius,
            end_radius,
            damping,
            scratch: Scratch::default(),
        }
    }

    /// The total rest length (m).
    pub fn length(&self) -> f64 {
        self.rest.iter().sum()
    }

    /// Σ over segments of the stretch beyond the rest length (m), the end
    /// body at `end`.
    pub fn stretch(&self, end: &Vector3<f64>) -> f64 {
        let n = self.x.len();
        (0..n)
            .map(|i| {
                let b = if i + 1 < n { self.x[i + 1] } else { *end };
                ((b - self.x[i]).norm() - self.rest[i]).max(0.0)
            })
            .sum()
    }

    /// Advance by `h` under `gravity`. The end body is at `end` (already
    /// advanced by its own simulation over this step) with inverse mass
    /// `end_w`; the correction the string makes to it is returned (add it to
    /// its position, and it / h to its velocity).
    pub fn step(
        &mut self,
        h: f64,
        gravity: &Vector3<f64>,
        end: &Vector3<f64>,
        end_w: f64,
        obstacles: &Obstacles,
    ) -> Vector3<f64> {
        let n = self.x.len();
        let keep = (1.0 - self.damping * h).max(0.0);
        // Predicted positions: particles 0..n, then the end body at n.
        let mut k = std::mem::take(&mut self.scratch);
        let mut p = std::mem::take(&mut k.p);
        p.clear();
        for i in 0..n {
            if self.w[i] == 0.0 {
                p.push(self.x[i]);
            } else {
                self.v[i] = (self.v[i] + gravity * h) * keep;
                p.push(self.x[i] + self.v[i] * h);
            }
        }
        p.push(*end);
        self.w[n] = end_w;
        let w = &self.w;
        let (tol, stalled) = (TOLERANCE * self.shortest, STALLED * self.shortest);
        let mut last = self.residual(&p);
        for _ in 0..MAX_ITERATIONS {
            self.solve_chain(&mut p, w, &mut k);
            self.collide(&mut p, obstacles);
            let mut r = self.residual(&p);
            if r > 0.5 * last {
                // Newton stalls where the chain folds back on itself (its
                // linearisation is nearly singular there): project the
                // segments one by one, which always shortens the error.
                self.sweep(&mut p, w);
                r = self.residual(&p);
            }
            // Done, or within STALLED of the links and no longer getting
            // anywhere: where the string is wrapped, the pole's push-out and
            // the chain's pull settle into a fixed point a few µm off.
            if r < tol || (r < stalled && r > 0.95 * last) {
                break;
            }
            last = r;
        }
        for ((x, v), q) in self.x.iter_mut().zip(self.v.iter_mut()).zip(&p).skip(1) {
            *v = (q - *x) / h;
            *x = *q;
        }
        let correction = p[n] - end;
        k.p = p;
        self.scratch = k;
        correction
    }

    /// One Gauss–Seidel sweep over the segments, from the anchor to the end
    /// and back: each segment set to its length along its current direction,
    /// its two particles moved in proportion to their inverse masses.
    fn sweep(&self, p: &mut [Vector3<f64>], w: &[f64]) {
        let m = p.len() - 1;
        for j in (0..m).chain((0..m).rev()) {
            let d = p[j + 1] - p[j];
            let len = d.norm();
            let wsum = w[j] + w[j + 1];
            if len <= 0.0 || wsum <= 0.0 {
                continue;
            }
            let corr = d * ((len - self.rest[j]) / (len * wsum));
            p[j] += corr * w[j];
            p[j + 1] -= corr * w[j + 1];
        }
    }

    /// The largest |C_j| = | |p_{j+1} − p_j| − L_j | over the segments (m).
    fn residual(&self, p: &[Vector3<f64>]) -> f64 {
        p.windows(2)
            .zip(&self.rest)
            .map(|(q, l)| ((q[1] - q[0]).norm() - l).abs())
            .fold(0.0, f64::max)
    }

    /// One Newton step of the segments' constraints C_j = |p_{j+1} − p_j| − L_j
    /// = 0, solved together: with unit directions n_j, the Schur complement
    /// J W Jᵀ is tridiagonal, diagonal w_j + w_{j+1}, off-diagonal
    /// −w_{j+1} n_j·n_{j+1}; Δp = W Jᵀ λ.
    fn solve_chain(&self, p: &mut [Vector3<f64>], w: &[f64], k: &mut Scratch) {
        let m = p.len() - 1; // segments
        k.dir.clear();
        k.upper.clear();
        k.cp.clear();
        k.dp.clear();
        for j in 0..m {
            let d = p[j + 1] - p[j];
            let len = d.norm();
            k.dir.push(if len > 0.0 { d / len } else { Vector3::z() });
        }
        // Thomas algorithm; the matrix is symmetric: lower[j] = upper[j − 1].
        for j in 0..m {
            let upper = if j + 1 < m {
                -w[j + 1] * k.dir[j].dot(&k.dir[j + 1])
            } else {
                0.0
            };
            k.upper.push(upper);
            let rhs = self.rest[j] - (p[j + 1] - p[j]).norm();
            let (cp, dp, lower) = match j {
                0 => (0.0, 0.0, 0.0),
                _ => (k.cp[j - 1], k.dp[j - 1], k.upper[j - 1]),
            };
            let denom = w[j] + w[j + 1] - lower * cp;
            if denom.abs() < 1e-300 {
                return;
            }
            k.cp.push(upper / denom);
            k.dp.push((rhs - lower * dp) / denom);
        }
        // Back substitution, λ stored over dp.
        for j in (0..m.saturating_sub(1)).rev() {
            k.dp[j] -= k.cp[j] * k.dp[j + 1];
        }
        let lambda = &k.dp;
        // Δp_i = w_i (λ_{i−1} n_{i−1} − λ_i n_i): ∂C_j/∂p_{j+1} = n_j, ∂C_j/∂p_j = −n_j.
        for i in 0..=m {
            if w[i] == 0.0 {
                continue;
            }
            let mut dpi = Vector3::zeros();
            if i > 0 {
                dpi += k.dir[i - 1] * lambda[i - 1];
            }
            if i < m {
                dpi -= k.dir[i] * lambda[i];
            }
            p[i] += dpi * w[i];
        }
    }

    /// Push the string's particles (and the end body) out of the pole, floor
    /// and ceiling; on the pole, Coulomb friction for the particles: the
    /// tangential move since the last step is cancelled if it is within μ
    /// times the push-out, else shortened by it.
    fn collide(&self, p: &mut [Vector3<f64>], o: &Obstacles) {
        let n = self.x.len();
        for (i, q) in p.iter_mut().enumerate().skip(1) {
            let (r, before) = if i < n {
                (self.radius, self.x[i])
            } else {
                (self.end_radius, *q)
            };
            q.z = q.z.clamp(o.floor + r, o.ceiling - r);
            let rho = (q.x * q.x + q.y * q.y).sqrt();
            let reach = o.pole_radius + r;
            if rho < reach && q.z - r <= o.pole_height {
                let normal = if rho > 1e-12 {
                    Vector3::new(q.x / rho, q.y / rho, 0.0)
                } else {
                    Vector3::x()
                };
                let depth = reach - rho;
                *q += normal * depth;
                let moved = *q - before;
                let tangential = moved - normal * moved.dot(&normal);
                let t = tangential.norm();
                if t > 0.0 {
                    let cut = (o.friction * depth).min(t);
                    *q -= tangential * (cut / t);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open() -> Obstacles {
        Obstacles {
            pole_radius: 0.0,
            pole_height: -1.0,
            floor: -100.0,
            ceiling: 100.0,
            friction: 0.0,
        }
    }

    /// A string holding a heavy end body (100 times a particle) hardly
    /// stretches as it swings down from the horizontal: the chain is solved
    /// together, whatever the mass ratio.
    #[test]
    fn a_heavy_end_swinging_fast_leaves_the_string_unstretched() {
        let n = 45;
        let pts: Vec<Vector3<f64>> = (0..n)
            .map(|i| Vector3::new(0.025 * i as f64, 0.0, 0.0))
            .collect();
        let mut end = Vector3::new(0.025 * n as f64, 0.0, 0.0);
        let mut s = StringChain::new(&pts, (end, 0.07), 0.1, 0.006, 0.0);
        let len = s.length();
        // The end swings down from horizontal: at the bottom it moves at √(2gL).
        let (mut v, w_end, h) = (Vector3::zeros(), 1.0 / 0.25, 0.00125);
        let g = Vector3::new(0.0, 0.0, -9.81);
        let mut worst: f64 = 0.0;
        for _ in 0..800 {
            v += g * h;
            end += v * h;
            let dx = s.step(h, &g, &end, w_end, &open());
            end += dx;
            v += dx / h;
            worst = worst.max(s.stretch(&end) / len);
        }
        // Measured: 4.1e-4 at worst, in the few steps where the end whips
        // past the bottom and the solve stops at its iteration limit.
        assert!(worst < 1e-3, "stretch {worst}");
        // Energy is not gained (position-based steps only lose some).
        assert!(v.norm() < (2.0 * 9.81 * len).sqrt() * 1.01, "{}", v.norm());
    }

    /// Folding, the links keep their length and the light string gives way
    /// to the heavy end: moved back towards the anchor, the end is corrected
    /// by a small part of the move.
    #[test]
    fn a_folding_string_keeps_its_links_and_hardly_holds_the_end() {
        let pts: Vec<Vector3<f64>> = (0..11)
            .map(|i| Vector3::new(0.1 * i as f64, 0.0, 0.0))
            .collect();
        let end = Vector3::new(1.1, 0.0, 0.0);
        let mut s = StringChain::new(&pts, (end, 0.07), 0.01, 0.006, 0.0);
        let closer = Vector3::new(1.05, 0.02, 0.0);
        let dx = s.step(0.01, &Vector3::zeros(), &closer, 4.0, &open());
        assert!(s.stretch(&(closer + dx)) < 1e-9);
        let mut x = s.x.clone();
        x.push(closer + dx);
        for (k, p) in x.windows(2).enumerate() {
            assert!(((p[1] - p[0]).norm() - 0.1).abs() < 1e-9, "link {k}");
        }
        assert!(dx.norm() < 0.1 * 0.05, "the end was corrected by {dx:?}");
    }
}
