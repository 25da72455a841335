//! Draws from the posterior over the latent function: per point (each
//! point's marginal, independent across points) or joint (the full
//! covariance over the query points, as a trajectory through a learned
//! model needs when points interact).

use super::exact::factor_with_jitter;
use super::Gp;
use crate::error::Result;
use crate::math::{Matrix, Vector};
use crate::rng::Rng;
use rand_distr::{Distribution, StandardNormal};

impl Gp {
    /// Latent-function samples f(x*) at the rows of `xs` (n* × d), one draw
    /// per point and output (n* × p, data units, without the observation
    /// noise). `joint`: the points are drawn together from their joint
    /// posterior (an n* × n* Cholesky factor per output, with the jitter
    /// ladder 1e-10 … 1e-4 of its mean diagonal, then an error); otherwise
    /// each point from its own marginal. Standard normals are drawn from
    /// `rng` output by output, point by point.
    pub fn sample(&self, xs: &Matrix, joint: bool, rng: &mut Rng) -> Result<Matrix> {
        let q = self.queries(xs, "sample")?;
        let (nq, p) = (q.nrows(), self.output_dim());
        let mut out = Matrix::zeros(nq, p);
        if !joint {
            let (mean, var) = self.predict(xs)?;
            for o in 0..p {
                for i in 0..nq {
                    let z: f64 = StandardNormal.sample(rng);
                    out[(i, o)] = mean[(i, o)] + var[(i, o)].sqrt() * z;
                }
            }
            return Ok(out);
        }
        crate::memory::check(
            "a joint GP sample (the n* × n* covariance, twice)",
            &[nq, nq, 2],
            8,
        )?;
        let line = self.linear.as_ref().map(|b| super::mean::at_rows(b, &q));
        for (o, output) in self.outputs.iter().enumerate() {
            let (mut mean, cov) = output.post.joint(&self.basis, &q, &output.theta);
            if let Some(l) = &line {
                mean += l.column(o);
            }
            let (l, _) = factor_with_jitter(
                &cov,
                output.theta.sf2(),
                "GP sample (joint covariance of the points)",
            )?;
            let z = Vector::from_fn(nq, |_, _| StandardNormal.sample(rng));
            let f = mean + l * z;
            let (mu, s) = (self.y_mean[o], self.y_scale[o]);
            out.set_column(o, &f.map(|v| mu + s * v));
        }
        Ok(out)
    }
}
