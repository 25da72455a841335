//! Phase variables and normalised basis functions.
//!
//! Stroke movements use Gaussian bases φ_i(z) = exp(−(z − c_i)² / (2h)),
//! rhythmic ones von Mises bases φ_i(z) = exp(h cos(2π(z − c_i))); both are
//! normalised, ψ_i = φ_i / Σ_j φ_j. Bases depend on the phase z, never on t:
//! time derivatives go through the chain rule ψ̇ = ψ'(z) ż, and for a phase that
//! runs over a movement of duration T at speed τ⁻¹ the factor ż = 1/(τT) is kept.

use crate::error::{Error, Result};
use crate::math::Vector;
use serde::{Deserialize, Serialize};

/// The shape of the basis functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum BasisKind {
    /// Gaussian bumps over a stroke phase z ∈ [0, 1].
    Gaussian,
    /// Periodic von Mises bumps over a rhythmic phase (period 1 in z).
    VonMises,
}

/// A set of normalised basis functions over the phase z.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BasisSet {
    kind: BasisKind,
    centres: Vec<f64>,
    /// Gaussian: the variance h of each bump (in phase units²).
    /// von Mises: the concentration h.
    width: f64,
}

impl BasisSet {
    /// `n` Gaussian bases with centres evenly spread over [0, 1].
    ///
    /// `width` is the variance h; `None` picks h = (spacing)²/2, which overlaps
    /// neighbours enough for smooth normalised bases.
    pub fn gaussian(n: usize, width: Option<f64>) -> Result<Self> {
        if n == 0 {
            return Err(Error::invalid("a basis needs at least 1 function, got 0"));
        }
        let centres: Vec<f64> = if n == 1 {
            vec![0.5]
        } else {
            (0..n).map(|i| i as f64 / (n - 1) as f64).collect()
        };
        let spacing = if n == 1 { 1.0 } else { 1.0 / (n - 1) as f64 };
        let width = width.unwrap_or(0.5 * spacing * spacing);
        Self::checked(BasisKind::Gaussian, centres, width)
    }

    /// Gaussian bases at the given centres with variance `width`.
    pub fn gaussian_at(centres: Vec<f64>, width: f64) -> Result<Self> {
        if centres.is_empty() {
            return Err(Error::invalid("a basis needs at least 1 function, got 0"));
        }
        Self::checked(BasisKind::Gaussian, centres, width)
    }

    /// `n` von Mises bases with centres i/n over one period; `width` is the
    /// concentration h (`None` picks h = n, bumps about one spacing wide).
    pub fn von_mises(n: usize, width: Option<f64>) -> Result<Self> {
        if n == 0 {
            return Err(Error::invalid("a basis needs at least 1 function, got 0"));
        }
        let centres = (0..n).map(|i| i as f64 / n as f64).collect();
        Self::checked(BasisKind::VonMises, centres, width.unwrap_or(n as f64))
    }

    /// Check what the constructors check, on a value read from a file.
    pub fn validate(&self) -> Result<()> {
        if self.centres.is_empty() {
            return Err(Error::invalid("a basis needs at least 1 function, got 0"));
        }
        if let Some(c) = self.centres.iter().find(|c| !c.is_finite()) {
            return Err(Error::invalid(format!(
                "basis centres must be finite, got {c}"
            )));
        }
        Self::checked(self.kind, self.centres.clone(), self.width).map(|_| ())
    }

    fn checked(kind: BasisKind, centres: Vec<f64>, width: f64) -> Result<Self> {
        if !(width.is_finite() && width > 0.0) {
            return Err(Error::invalid(format!(
                "basis width must be a positive number, got {width}"
            )));
        }
        Ok(BasisSet {
            kind,
            centres,
            width,
        })
    }

    /// Number of basis functions.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// Always false: a basis set has at least one function.
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// The kind of bases.
    pub fn kind(&self) -> BasisKind {
        self.kind
    }

    /// The centres c_i in phase units.
    pub fn centres(&self) -> &[f64] {
        &self.centres
    }

    /// The width h (variance for Gaussians, concentration for von Mises).
    pub fn width(&self) -> f64 {
        self.width
    }

    /// φ_i(z) / max_j φ_j(z) into `psi`, from log φ_i (any kind, any centres).
    fn raw_by_logs(&self, z: f64, psi: &mut [f64]) {
        let mut m = f64::NEG_INFINITY;
        for (i, l) in psi.iter_mut().enumerate() {
            *l = self.log_raw(z, i).0;
            m = m.max(*l);
        }
        for l in psi.iter_mut() {
            *l = (*l - m).exp();
        }
    }

    /// The spacing Δ of Gaussian bases whose centres are evenly spaced (as
    /// `gaussian(n, …)` makes them), else None.
    pub(crate) fn uniform_spacing(&self) -> Option<f64> {
        let c = &self.centres;
        let n = c.len();
        if self.kind != BasisKind::Gaussian || n < 2 {
            return None;
        }
        let step = (c[n - 1] - c[0]) / (n - 1) as f64;
        let even = step > 0.0
            && c.iter()
                .enumerate()
                .all(|(i, &ci)| (ci - (c[0] + i as f64 * step)).abs() <= 1e-12 * step);
        even.then_some(step)
    }

    /// Evenly spaced Gaussian bases relative to the one nearest z, with three
    /// exponentials instead of one per basis. With u = z − c_* (|u| ≤ Δ/2 inside
    /// the centres), neighbouring ratios are φ_{i+1}/φ_i = exp(u_iΔ/h − Δ²/(2h))
    /// and shrink by q = exp(−Δ²/h) per step outwards (likewise downwards), so
    /// φ_* = 1 and every ratio is at most 1: nothing overflows, far bases
    /// underflow to 0 as they do in the log domain, and the sum is at least 1.
    /// Each step adds a rounding, so ψ agrees with the log-domain values to a
    /// few ulps per basis of distance.
    fn raw_by_recurrence(&self, z: f64, step: f64, psi: &mut [f64]) {
        let n = psi.len();
        let h = self.width;
        let c0 = self.centres[0];
        let nearest = ((z - c0) / step).round().clamp(0.0, (n - 1) as f64) as usize;
        let u = z - self.centres[nearest];
        let q = (-step * step / h).exp();
        let half = step * step / (2.0 * h);
        psi[nearest] = 1.0;
        let (mut value, mut ratio) = (1.0, (u * step / h - half).exp());
        for p in psi.iter_mut().skip(nearest + 1) {
            value *= ratio;
            *p = value;
            ratio *= q;
        }
        let (mut value, mut ratio) = (1.0, (-u * step / h - half).exp());
        for p in psi[..nearest].iter_mut().rev() {
            value *= ratio;
            *p = value;
            ratio *= q;
        }
    }

    /// log φ_i(z) and d log φ_i / dz for every basis.
    fn log_raw(&self, z: f64, i: usize) -> (f64, f64) {
        let c = self.centres[i];
        match self.kind {
            BasisKind::Gaussian => {
                let d = z - c;
                (-d * d / (2.0 * self.width), -d / self.width)
            }
            BasisKind::VonMises => {
                let a = 2.0 * std::f64::consts::PI * (z - c);
                (
                    self.width * a.cos(),
                    -2.0 * std::f64::consts::PI * self.width * a.sin(),
                )
            }
        }
    }

    /// The normalised bases ψ(z).
    pub fn eval(&self, z: f64) -> Vector {
        let mut psi = Vector::zeros(self.len());
        self.eval_into(z, psi.as_mut_slice(), None);
        psi
    }

    /// ψ(z) and dψ/dz.
    ///
    /// Computed in the log domain (a softmax over log φ_i) so that bases far
    /// from z do not underflow to 0/0. With ψ_i = φ_i/S:
    /// dψ_i/dz = ψ_i (d log φ_i/dz − Σ_j ψ_j d log φ_j/dz).
    pub fn eval_with_derivative(&self, z: f64) -> (Vector, Vector) {
        let mut psi = Vector::zeros(self.len());
        let mut dpsi = Vector::zeros(self.len());
        self.eval_into(z, psi.as_mut_slice(), Some(dpsi.as_mut_slice()));
        (psi, dpsi)
    }

    /// ψ(z) (and dψ/dz when `dpsi` is given) written into caller-owned slices
    /// of length `len()`, without allocating: design matrices over a time grid
    /// call this once per time step.
    pub fn eval_into(&self, z: f64, psi: &mut [f64], dpsi: Option<&mut [f64]>) {
        self.eval_into_spaced(z, psi, dpsi, self.uniform_spacing());
    }

    /// [`BasisSet::eval_into`] with the spacing check done once by the caller
    /// (`spacing` must be [`BasisSet::uniform_spacing`]), for many phases.
    pub(crate) fn eval_into_spaced(
        &self,
        z: f64,
        psi: &mut [f64],
        dpsi: Option<&mut [f64]>,
        spacing: Option<f64>,
    ) {
        let n = self.len();
        debug_assert!(psi.len() == n && dpsi.as_ref().is_none_or(|d| d.len() == n));
        debug_assert_eq!(spacing, self.uniform_spacing());
        match spacing {
            Some(step) => self.raw_by_recurrence(z, step, psi),
            None => self.raw_by_logs(z, psi),
        }
        let s: f64 = psi.iter().sum();
        let inv = 1.0 / s;
        psi.iter_mut().for_each(|p| *p *= inv);
        if let Some(dpsi) = dpsi {
            for (i, d) in dpsi.iter_mut().enumerate() {
                *d = self.log_raw(z, i).1;
            }
            let mean_d: f64 = psi.iter().zip(dpsi.iter()).map(|(p, d)| p * d).sum();
            for (d, p) in dpsi.iter_mut().zip(psi.iter()) {
                *d = p * (*d - mean_d);
            }
        }
    }
}

/// A linear phase z(t) = t / (τ T) over a movement of nominal duration T.
///
/// τ > 1 slows the movement down (it takes τT seconds), τ < 1 speeds it up.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Phase {
    /// Nominal duration T in seconds.
    pub duration: f64,
    /// Temporal scaling τ.
    pub tau: f64,
}

impl Phase {
    /// A phase over `duration` seconds with temporal scaling `tau`.
    pub fn new(duration: f64, tau: f64) -> Result<Self> {
        if !(duration.is_finite() && duration > 0.0) {
            return Err(Error::invalid(format!(
                "a movement's duration must be positive, got {duration}"
            )));
        }
        if !(tau.is_finite() && tau > 0.0) {
            return Err(Error::invalid(format!(
                "temporal scaling tau must be positive, got {tau}"
            )));
        }
        Ok(Phase { duration, tau })
    }

    /// z(t).
    pub fn z(&self, t: f64) -> f64 {
        t / (self.tau * self.duration)
    }

    /// ż = dz/dt = 1/(τT): the chain-rule factor for time derivatives.
    pub fn z_dot(&self) -> f64 {
        1.0 / (self.tau * self.duration)
    }

    /// The real duration τT.
    pub fn scaled_duration(&self) -> f64 {
        self.tau * self.duration
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recurrence_agrees_with_the_log_domain() {
        // Evenly spaced Gaussians take the three-exponential recurrence (and
        // uneven centres do not); it agrees with the log-domain values within
        // the conditioning of ψ (see below), also for very narrow and very
        // wide bases and for phases outside the centres.
        for n in [2, 3, 10, 50] {
            for width in [None, Some(1e-6), Some(1e-3), Some(0.5)] {
                let fast = BasisSet::gaussian(n, width).unwrap();
                let step = fast.uniform_spacing().expect("evenly spaced");
                if n > 2 {
                    let mut c = fast.centres().to_vec();
                    c[n / 2] += 1e-9;
                    let uneven = BasisSet::gaussian_at(c, fast.width()).unwrap();
                    assert!(uneven.uniform_spacing().is_none());
                }
                for k in 0..=40 {
                    let z = -0.1 + 1.2 * k as f64 / 40.0;
                    let (a, da) = fast.eval_with_derivative(z);
                    let mut direct = vec![0.0; n];
                    fast.raw_by_logs(z, &mut direct);
                    let s: f64 = direct.iter().sum();
                    for i in 0..n {
                        let want = direct[i] / s;
                        // Both are exp of rounded exponents: relative errors
                        // of order ε·(|log ψ| + Δ²/h), the conditioning of ψ
                        // itself (narrow bases make ψ steep in z).
                        let spread = step * step / fast.width();
                        let cond = 1.0 + want.ln().abs().min(800.0) + spread;
                        let tol = 1e-14 * cond * want + 1e-300;
                        assert!(
                            (a[i] - want).abs() <= tol,
                            "n={n} w={width:?} z={z} i={i}: {} vs {want}",
                            a[i]
                        );
                        assert!(da[i].is_finite());
                    }
                    assert!((a.sum() - 1.0).abs() < 1e-14);
                }
            }
        }
    }

    #[test]
    fn normalised_and_smooth() {
        for b in [
            BasisSet::gaussian(10, None).unwrap(),
            BasisSet::von_mises(8, None).unwrap(),
        ] {
            for k in 0..=20 {
                let z = k as f64 / 20.0;
                let (psi, dpsi) = b.eval_with_derivative(z);
                assert!((psi.sum() - 1.0).abs() < 1e-12);
                assert!(dpsi.sum().abs() < 1e-10);
                // Derivative against central finite differences.
                let h = 1e-6;
                let fd = (b.eval(z + h) - b.eval(z - h)) / (2.0 * h);
                assert!((fd - dpsi).amax() < 1e-5, "z={z}");
            }
        }
    }

    #[test]
    fn far_from_centres_no_nan() {
        let b = BasisSet::gaussian(5, Some(1e-4)).unwrap();
        let psi = b.eval(50.0);
        assert!(psi.iter().all(|x| x.is_finite()));
        assert!((psi[4] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn von_mises_is_periodic() {
        let b = BasisSet::von_mises(6, Some(3.0)).unwrap();
        assert!((b.eval(0.3) - b.eval(1.3)).amax() < 1e-12);
    }

    #[test]
    fn phase_chain_rule_factor() {
        let p = Phase::new(2.0, 1.5).unwrap();
        assert!((p.z(3.0) - 1.0).abs() < 1e-12);
        assert!((p.z_dot() - 1.0 / 3.0).abs() < 1e-12);
        assert!(Phase::new(0.0, 1.0).is_err());
        assert!(BasisSet::gaussian(0, None).is_err());
    }
}
