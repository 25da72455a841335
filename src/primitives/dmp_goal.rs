//! The attractor's goal path g(t) of a DMP: fixed at g for the discrete and
//! rhythmic kinds; for the final-velocity (hitting) kind the fifth-order
//! polynomial of Mülling et al. 2013 (Eq. 6), which starts at the rollout's
//! start y₀ at rest with the demonstration's start acceleration and ends at
//! t = τₑ in the goal g with the final velocity ġ and the demonstration's end
//! acceleration g̈_T. The transformation system then tracks g(t) with its
//! feed-forward g̈ (τₑ²ÿ = α(β(g − y) + τₑ(ġ − ẏ)) + F + τₑ²g̈), so the path
//! carries the boundary conditions and F only the demonstration's residual,
//! which vanishes at both ends.
//!
//! Why not the linearly moving goal g − ġ(τₑ − t) of Kober et al. 2010: its
//! goal has no acceleration, so the demonstration's end acceleration must come
//! from F, which the phase has decayed to x(T) = e^{−αₓ} ≈ 2.4e−4 of its
//! start by then; ten bases cannot produce it, and the rollout missed ġ by
//! 0.06 (cos πt, τ = 1) — the more the faster it is played.
//!
//! Beyond τₑ the goal keeps moving with ġ (no acceleration), so a hitting
//! movement played longer does not stop dead.

/// g(t), ġ(t), g̈(t) of one degree of freedom.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct GoalPath {
    /// Polynomial coefficients c₀ … c₅ of g(t) on [0, τₑ].
    c: [f64; 6],
    /// τₑ, where the polynomial hands over to the straight continuation.
    te: f64,
}

/// One end of a goal path: position, velocity, acceleration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct End {
    pub pos: f64,
    pub vel: f64,
    pub acc: f64,
}

impl GoalPath {
    /// The fixed goal g.
    pub fn fixed(goal: f64) -> Self {
        GoalPath {
            c: [goal, 0.0, 0.0, 0.0, 0.0, 0.0],
            te: f64::INFINITY,
        }
    }

    /// The quintic from `start` at t = 0 to `end` at t = τₑ (> 0).
    pub fn quintic(te: f64, start: End, end: End) -> Self {
        let (p0, v0, a0) = (start.pos, start.vel, start.acc);
        let (p1, v1, a1) = (end.pos, end.vel, end.acc);
        let dp = p1 - p0;
        let (t2, t3) = (te * te, te * te * te);
        let c3 = (20.0 * dp - (8.0 * v1 + 12.0 * v0) * te - (3.0 * a0 - a1) * t2) / (2.0 * t3);
        let c4 = (-30.0 * dp + (14.0 * v1 + 16.0 * v0) * te + (3.0 * a0 - 2.0 * a1) * t2)
            / (2.0 * t3 * te);
        let c5 = (12.0 * dp - 6.0 * (v1 + v0) * te - (a0 - a1) * t2) / (2.0 * t3 * t2);
        GoalPath {
            c: [p0, v0, 0.5 * a0, c3, c4, c5],
            te,
        }
    }

    /// (g, ġ, g̈) at time t ≥ 0; beyond τₑ, g(τₑ) + ġ(τₑ)(t − τₑ).
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        if t > self.te {
            let (g, gd, _) = self.poly(self.te);
            return (g + gd * (t - self.te), gd, 0.0);
        }
        self.poly(t)
    }

    fn poly(&self, t: f64) -> (f64, f64, f64) {
        let c = &self.c;
        let g = c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))));
        let gd = c[1] + t * (2.0 * c[2] + t * (3.0 * c[3] + t * (4.0 * c[4] + t * 5.0 * c[5])));
        let gdd = 2.0 * c[2] + t * (6.0 * c[3] + t * (12.0 * c[4] + t * 20.0 * c[5]));
        (g, gd, gdd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_quintic_meets_both_ends_exactly() {
        let s = End {
            pos: 0.3,
            vel: -0.2,
            acc: 4.0,
        };
        let e = End {
            pos: -1.1,
            vel: 2.5,
            acc: -9.0,
        };
        for te in [0.4, 1.0, 3.0] {
            let p = GoalPath::quintic(te, s, e);
            let (g0, v0, a0) = p.at(0.0);
            let (g1, v1, a1) = p.poly(te);
            for (got, want) in [
                (g0, s.pos),
                (v0, s.vel),
                (a0, s.acc),
                (g1, e.pos),
                (v1, e.vel),
                (a1, e.acc),
            ] {
                assert!(
                    (got - want).abs() < 1e-11 * (1.0 + want.abs()),
                    "te {te}: {got} vs {want}"
                );
            }
            // ġ and g̈ are the derivatives of g (central differences).
            let h = 1e-5;
            for t in [0.1 * te, 0.5 * te, 0.9 * te] {
                let (gm, vm, _) = p.at(t - h);
                let (gp, vp, _) = p.at(t + h);
                let (_, v, a) = p.at(t);
                assert!(((gp - gm) / (2.0 * h) - v).abs() < 1e-6);
                assert!(((vp - vm) / (2.0 * h) - a).abs() < 1e-5);
            }
            // Beyond τₑ: straight on with the final velocity.
            let (g2, v2, a2) = p.at(te + 0.5);
            assert!((g2 - (e.pos + 0.5 * e.vel)).abs() < 1e-10 && v2 == v1 && a2 == 0.0);
        }
    }

    #[test]
    fn a_fixed_goal_does_not_move() {
        let p = GoalPath::fixed(0.7);
        assert_eq!(p.at(0.0), (0.7, 0.0, 0.0));
        assert_eq!(p.at(5.0), (0.7, 0.0, 0.0));
    }
}
