//! The ProMP operators, each returning a new value:
//!
//! - conditioning on a via-point y* with accuracy Σ* at time t (any subset of
//!   DOFs, positions and/or velocities: the rows of Ψ_t):
//!   K = Σ_w Ψ_t (Σ* + Ψ_tᵀ Σ_w Ψ_t)⁻¹, μ' = μ_w + K (y* − Ψ_tᵀ μ_w),
//!   Σ' = Σ_w − K Ψ_tᵀ Σ_w;
//! - co-activation in weight space with constant activations α_i:
//!   Λ_w = Σ_i α_i Σ_{w,i}⁻¹ (keeps correlations across time);
//! - blending: the per-time-step product of the state marginals
//!   p*(y_t) ∝ Π_i p_i(y_t)^{α_i(t)}, i.e. Λ*_t = Σ_i α_i(t) Σ_{t,i}⁻¹ and
//!   μ*_t = Σ*_t Σ_i α_i(t) Σ_{t,i}⁻¹ μ_{t,i} — the factor in front is Σ*_t,
//!   not its inverse as one printed version has it.
//!
//! - stacking over disjoint groups of DOFs (a stroke of the arm co-activated
//!   with a step of the base): the weights of the groups side by side, a
//!   block-diagonal Σ_w — the product of the groups' ProMPs each embedded with
//!   zero precision on the other DOFs; or, given demonstrations of all the
//!   DOFs, the groups' cross-covariance learned from them while each group
//!   keeps its own ProMP as its marginal ([`ProMp::stack_correlated`]).
//!
//! A blend's marginals are not kinematically consistent (see `trajdist.rs`);
//! the process its controller follows is built to reproduce the blended
//! positions (see [`blend`]).

use super::promp::{Deriv, ProMp};
use super::trajdist::{regression, Process, TrajDist};
use crate::error::{Error, Result};
use crate::math::gaussian::Gaussian;
use crate::math::linalg::{cholesky_jitter, is_positive_definite, symmetrize};
use crate::math::{Matrix, Vector};

/// The accuracy Σ* of a via-point: a variance for every value, or a matrix.
#[derive(Clone, Debug)]
pub enum Accuracy {
    /// Σ* = σ I.
    Scalar(f64),
    /// A full positive-definite Σ*.
    Matrix(Matrix),
}

impl Accuracy {
    /// Σ* for `m` observed values, checked.
    pub fn matrix(&self, m: usize) -> Result<Matrix> {
        match self {
            Accuracy::Scalar(s) => {
                if s.is_finite() && *s > 0.0 {
                    Ok(Matrix::identity(m, m) * *s)
                } else {
                    Err(Error::invalid(format!(
                        "sigma must be a positive variance, got {s}"
                    )))
                }
            }
            Accuracy::Matrix(s) => {
                if s.shape() != (m, m) {
                    Err(Error::invalid(format!(
                        "sigma must be a {m}x{m} matrix for {m} observed values, got {}x{}",
                        s.nrows(),
                        s.ncols()
                    )))
                } else if !is_positive_definite(s) {
                    Err(Error::invalid(
                        "sigma must be a symmetric positive-definite matrix, but it is not",
                    ))
                } else {
                    Ok(s.clone())
                }
            }
        }
    }
}

/// A via-point: desired positions and/or velocities of some DOFs at one time.
#[derive(Clone, Debug)]
pub struct ViaPoint {
    /// The DOFs observed (None: all, in order).
    pub dofs: Option<Vec<usize>>,
    /// Desired positions of those DOFs.
    pub pos: Option<Vector>,
    /// Desired velocities of those DOFs.
    pub vel: Option<Vector>,
    /// The accuracy of all observed values (positions first, then velocities).
    pub sigma: Accuracy,
}

impl ProMp {
    /// Condition on all positions at time t: p(w | y_t = y*).
    pub fn condition(&self, t: f64, y: &Vector, sigma: &Accuracy) -> Result<ProMp> {
        if y.len() != self.dof() {
            return Err(Error::invalid(format!(
                "condition needs {} positions (one per DOF), got {}",
                self.dof(),
                y.len()
            )));
        }
        self.condition_on(
            t,
            &ViaPoint {
                dofs: None,
                pos: Some(y.clone()),
                vel: None,
                sigma: sigma.clone(),
            },
        )
    }

    /// Condition on a via-point of any subset of DOFs, positions and/or velocities.
    pub fn condition_on(&self, t: f64, via: &ViaPoint) -> Result<ProMp> {
        let dofs: Vec<usize> = via
            .dofs
            .clone()
            .unwrap_or_else(|| (0..self.dof()).collect());
        if dofs.is_empty() {
            return Err(Error::invalid("condition needs at least one DOF"));
        }
        if let Some(&d) = dofs.iter().find(|&&d| d >= self.dof()) {
            return Err(Error::invalid(format!(
                "condition: DOF index {d} is out of range for a ProMP with {} DOFs",
                self.dof()
            )));
        }
        if via.pos.is_none() && via.vel.is_none() {
            return Err(Error::invalid(
                "condition needs desired positions (pos) and/or velocities (vel)",
            ));
        }
        let mut items = Vec::new();
        let mut y = Vec::new();
        for (what, vals, kind) in [("pos", &via.pos, Deriv::Pos), ("vel", &via.vel, Deriv::Vel)] {
            if let Some(v) = vals {
                if v.len() != dofs.len() {
                    return Err(Error::invalid(format!(
                        "condition: {what} needs {} values (one per conditioned DOF), got {}",
                        dofs.len(),
                        v.len()
                    )));
                }
                items.extend(dofs.iter().map(|&d| (d, kind)));
                y.extend(v.iter().copied());
            }
        }
        let y = Vector::from_vec(y);
        let r = via.sigma.matrix(y.len())?;
        let rows = self.rows(t, &items)?;
        let (hmu, sh, hsh) = self.project(&rows);
        let w = self
            .weights()
            .condition_projected(&sh, &hsh, &hmu, &y, &r)?;
        self.with_weights(w, self.noise().clone())
    }

    /// The weight-space product p · q (both activations 1).
    pub fn product(&self, other: &ProMp) -> Result<ProMp> {
        ProMp::coactivate(&[self.clone(), other.clone()], &[1.0, 1.0])
    }

    /// Co-activation in weight space: Π_i p_i(w)^{α_i} with constant α_i ≥ 0.
    /// The ProMPs must share bases, DOFs and duration. The observation noise
    /// combines in information form too.
    pub fn coactivate(ps: &[ProMp], acts: &[f64]) -> Result<ProMp> {
        check_compatible(ps, acts.len(), true)?;
        let factors: Vec<(&Gaussian, f64)> = ps
            .iter()
            .map(|p| p.weights())
            .zip(acts.iter().copied())
            .collect();
        let w = Gaussian::product(&factors)?;
        let mut info = Vector::zeros(ps[0].dof());
        for (p, &a) in ps.iter().zip(acts) {
            info += p.noise().map(|v| a / v.max(1e-300));
        }
        let noise = info.map(|l| 1.0 / l);
        ps[0].with_weights(w, noise)
    }
}

impl ProMp {
    /// Stack ProMPs over disjoint groups of DOFs into one: `dofs[i]` lists
    /// where ProMP i's DOFs go in the result (default: one after another).
    /// The groups must cover 0..n−1 exactly once (n = the DOFs in total), and
    /// the ProMPs share bases and duration, so that the result's weights are
    /// the groups' weights side by side with a block-diagonal covariance (the
    /// groups independent) and every operator works on it.
    pub fn stack(parts: &[ProMp], dofs: Option<&[Vec<usize>]>) -> Result<ProMp> {
        let p0 = parts
            .first()
            .ok_or_else(|| Error::invalid("stack needs at least one ProMP, got none"))?;
        for (i, p) in parts.iter().enumerate().skip(1) {
            if p.basis() != p0.basis() {
                return Err(Error::invalid(format!(
                    "stack needs ProMPs with the same bases: ProMP {i}'s bases differ from ProMP 0's"
                )));
            }
            if (p.duration() - p0.duration()).abs() > 1e-9 * p0.duration() {
                return Err(Error::invalid(format!(
                    "stack needs ProMPs of equal duration: ProMP 0 lasts {} s, ProMP {i} {} s",
                    p0.duration(),
                    p.duration()
                )));
            }
        }
        let n: usize = parts.iter().map(|p| p.dof()).sum();
        let groups: Vec<Vec<usize>> = match dofs {
            None => consecutive_groups(parts),
            Some(d) => {
                if d.len() != parts.len() {
                    return Err(Error::invalid(format!(
                        "stack: `dofs` needs one group per ProMP: {} ProMPs but {} groups",
                        parts.len(),
                        d.len()
                    )));
                }
                d.to_vec()
            }
        };
        let mut owner: Vec<Option<usize>> = vec![None; n];
        for (i, (p, g)) in parts.iter().zip(&groups).enumerate() {
            if g.len() != p.dof() {
                return Err(Error::invalid(format!(
                    "stack: ProMP {i} has {} DOFs but its group in `dofs` lists {}",
                    p.dof(),
                    g.len()
                )));
            }
            for &d in g {
                let slot = owner.get_mut(d).ok_or_else(|| {
                    Error::invalid(format!(
                        "stack: DOF {d} of ProMP {i}'s group lies outside 0..{} (the {n} DOFs in total)",
                        n.saturating_sub(1)
                    ))
                })?;
                if let Some(j) = *slot {
                    return Err(Error::invalid(format!(
                        "stack: the groups must not overlap: DOF {d} is in the groups of ProMP {j} and ProMP {i}"
                    )));
                }
                *slot = Some(i);
            }
        }
        // Every slot is filled: n slots, n entries in total, none twice.
        let nb = p0.basis().len();
        crate::memory::check("stack", &[n.saturating_mul(nb), n.saturating_mul(nb)], 8)?;
        let mut mean = Vector::zeros(n * nb);
        let mut cov = Matrix::zeros(n * nb, n * nb);
        let mut noise = Vector::zeros(n);
        for (p, g) in parts.iter().zip(&groups) {
            let (mu, sigma) = (p.weights().mean(), p.weights().cov());
            for (a, &ga) in g.iter().enumerate() {
                noise[ga] = p.noise()[a];
                mean.rows_mut(ga * nb, nb).copy_from(&mu.rows(a * nb, nb));
                for (c, &gc) in g.iter().enumerate() {
                    cov.view_mut((ga * nb, gc * nb), (nb, nb))
                        .copy_from(&sigma.view((a * nb, c * nb), (nb, nb)));
                }
            }
        }
        ProMp::new(
            p0.basis().clone(),
            n,
            p0.duration(),
            Gaussian::new(mean, cov)?,
            noise,
        )
    }

    /// [`ProMp::stack`] with the groups' cross-covariance learned from
    /// `demos`, demonstrations of all the DOFs (in the stacked order): each
    /// group keeps its own ProMP (its marginal is the original), and the
    /// groups covary as they did in the demonstrations. With S the weight
    /// covariance fitted to the demos (least squares, the parts' bases),
    /// L_i the Cholesky factor of its block of group i and M_i that of group
    /// i's own Σ_i, the result is Σ = M C Mᵀ, M = blockdiag(M_i), with the
    /// block correlation C = L⁻¹ S L⁻ᵀ (identity blocks on its diagonal):
    /// positive definite because S is, and Σ's diagonal blocks are the Σ_i.
    pub fn stack_correlated(
        parts: &[ProMp],
        dofs: Option<&[Vec<usize>]>,
        demos: &[super::trajectory::Trajectory],
    ) -> Result<ProMp> {
        let stacked = ProMp::stack(parts, dofs)?;
        let (n, p0) = (stacked.dof(), &parts[0]);
        let nb = p0.basis().len();
        if let Some((i, d)) = demos.iter().enumerate().find(|(_, d)| d.dof() != n) {
            return Err(Error::invalid(format!(
                "stack: option `demos` needs demonstrations of all {n} stacked DOFs, demo {i} has {}",
                d.dof()
            )));
        }
        if demos.len() < 2 {
            return Err(Error::invalid(format!(
                "stack: option `demos` needs at least two demonstrations to learn how the groups covary, got {}",
                demos.len()
            )));
        }
        let joint = super::promp_fit::fit(
            demos,
            &super::promp_fit::FitOptions {
                basis: nb,
                width: Some(p0.basis().width()),
                ..Default::default()
            },
        )?;
        if joint.basis() != p0.basis() {
            return Err(Error::invalid(
                "stack: with `demos` the ProMPs' bases must be evenly spaced Gaussian bases, as promp_fit makes them",
            ));
        }
        // The weight indices of each group, in the order of its own DOFs.
        let groups: Vec<Vec<usize>> = match dofs {
            Some(d) => d.to_vec(),
            None => consecutive_groups(parts),
        };
        let idx: Vec<Vec<usize>> = groups
            .iter()
            .map(|g| g.iter().flat_map(|&d| d * nb..(d + 1) * nb).collect())
            .collect();
        let s = joint.weights().cov();
        let block = |m: &Matrix, a: &[usize], b: &[usize]| {
            Matrix::from_fn(a.len(), b.len(), |i, j| m[(a[i], b[j])])
        };
        let mut l = Vec::with_capacity(parts.len());
        let mut mf = Vec::with_capacity(parts.len());
        for (i, p) in parts.iter().enumerate() {
            l.push(
                cholesky_jitter(
                    &block(s, &idx[i], &idx[i]),
                    "stack: the demos' weight covariance",
                )?
                .l(),
            );
            mf.push(
                cholesky_jitter(
                    p.weights().cov(),
                    &format!("stack: ProMP {i}'s weight covariance"),
                )?
                .l(),
            );
        }
        let mut cov = stacked.weights().cov().clone();
        for i in 0..parts.len() {
            for j in (i + 1)..parts.len() {
                // C_ij = L_i⁻¹ S_ij L_j⁻ᵀ, then Σ_ij = M_i C_ij M_jᵀ.
                let sij = block(s, &idx[i], &idx[j]);
                let left = l[i].solve_lower_triangular(&sij).ok_or_else(|| {
                    Error::numerical("stack: the demos' weight covariance is singular")
                })?;
                let c = l[j]
                    .solve_lower_triangular(&left.transpose())
                    .ok_or_else(|| {
                        Error::numerical("stack: the demos' weight covariance is singular")
                    })?
                    .transpose();
                let sigma = &mf[i] * c * mf[j].transpose();
                for (a, &ga) in idx[i].iter().enumerate() {
                    for (b, &gb) in idx[j].iter().enumerate() {
                        cov[(ga, gb)] = sigma[(a, b)];
                        cov[(gb, ga)] = sigma[(a, b)];
                    }
                }
            }
        }
        stacked.with_weights(
            Gaussian::new(stacked.weights().mean().clone(), symmetrize(&cov))?,
            stacked.noise().clone(),
        )
    }
}

/// The default groups of a stack: each ProMP's DOFs after the previous one's.
fn consecutive_groups(parts: &[ProMp]) -> Vec<Vec<usize>> {
    let mut next = 0;
    parts
        .iter()
        .map(|p| {
            next += p.dof();
            (next - p.dof()..next).collect()
        })
        .collect()
}

fn check_compatible(ps: &[ProMp], n_acts: usize, same_basis: bool) -> Result<()> {
    if ps.is_empty() {
        return Err(Error::invalid(
            "a product needs at least one ProMP, got none",
        ));
    }
    if n_acts != ps.len() {
        return Err(Error::invalid(format!(
            "one activation per ProMP is needed: {} ProMPs but {n_acts} activations",
            ps.len()
        )));
    }
    let p0 = &ps[0];
    for (i, p) in ps.iter().enumerate().skip(1) {
        if p.dof() != p0.dof() {
            return Err(Error::invalid(format!(
                "all ProMPs must have the same DOFs: ProMP 0 has {}, ProMP {i} has {}",
                p0.dof(),
                p.dof()
            )));
        }
        if same_basis && p.basis() != p0.basis() {
            return Err(Error::invalid(format!(
                "a weight-space product needs the same bases: ProMP {i}'s bases differ from ProMP 0's (use blend for different bases)"
            )));
        }
        if same_basis && (p.duration() - p0.duration()).abs() > 1e-9 * p0.duration() {
            return Err(Error::invalid(format!(
                "a weight-space product needs equal durations: ProMP 0 lasts {} s, ProMP {i} {} s (use blend)",
                p0.duration(),
                p.duration()
            )));
        }
    }
    Ok(())
}

/// Blend ProMPs with time-varying activations: `acts[i][k]` is α_i(times[k]).
///
/// Returns the per-step product of the state marginals on the grid, with a
/// process that reproduces the blended positions, so that the result can be
/// followed by a feedback controller.
pub fn blend(ps: &[ProMp], acts: &[Vec<f64>], times: &[f64]) -> Result<TrajDist> {
    check_compatible(ps, acts.len(), false)?;
    if times.len() < 2 {
        return Err(Error::invalid("blend needs at least two times"));
    }
    if let Some((i, a)) = acts
        .iter()
        .enumerate()
        .find(|(_, a)| a.len() != times.len())
    {
        return Err(Error::invalid(format!(
            "activation {i} has {} values but there are {} times",
            a.len(),
            times.len()
        )));
    }
    let dof = ps[0].dof();
    let mut means = Vec::with_capacity(times.len());
    let mut covs = Vec::with_capacity(times.len());
    for (k, &t) in times.iter().enumerate() {
        let at = |e: Error| Error::invalid(format!("blend at t = {t}: {e}"));
        let states = ps
            .iter()
            .map(|p| p.state(t).and_then(|(m, c)| Gaussian::unchecked(m, c)))
            .collect::<Result<Vec<_>>>()
            .map_err(at)?;
        let f: Vec<(&Gaussian, f64)> = states.iter().zip(acts.iter().map(|a| a[k])).collect();
        let prod = Gaussian::product(&f).map_err(at)?;
        means.push(prod.mean().clone());
        covs.push(prod.cov().clone());
    }
    let process = follow_process(ps, acts, times, &means, &covs)?;
    TrajDist::new(dof, times.to_vec(), means, covs, Some(process))
}

/// The process a controller follows for a blend: a consistent process with
/// exactly the blended position marginals N(m_t, P_t).
///
/// Take the most active ProMP as the reference x_t (state N(μ⁰_t, Σ⁰_t), exact
/// transitions) and map it through q_t = m_t + T_t (x_t − μ⁰_t), T_t = L_P L₀⁻¹
/// (Cholesky factors of P_t and of Σ⁰_t's position block), so that
/// Cov(q_t) = T Σ⁰_qq Tᵀ = P_t. Then q̇_t = ṁ_t + Ṫ_t (x_t − μ⁰_t) + T_t (ẋ_t − μ̇⁰_t):
/// the state is y_t = a_t + G_t (x_t − μ⁰_t) with a_t = [m_t; ṁ_t] and
/// G_t = [[T, 0], [Ṫ, T]], hence Σ_t = G_t Σ⁰_t G_tᵀ and C_t = G_t C⁰_t G_{t+dt}ᵀ.
/// ṁ and Ṫ are central differences on the grid. Because q̇ is the derivative of
/// q, the positions of the controlled rollouts follow the blended positions;
/// their velocities are d/dt of the blended positions, not the blended
/// velocity marginal (which is not the velocity of any movement).
fn follow_process(
    ps: &[ProMp],
    acts: &[Vec<f64>],
    times: &[f64],
    means: &[Vector],
    covs: &[Matrix],
) -> Result<Process> {
    let dof = ps[0].dof();
    let n = 2 * dof;
    let total = |a: &Vec<f64>| a.iter().sum::<f64>();
    let r = (0..ps.len())
        .max_by(|&i, &j| total(&acts[i]).total_cmp(&total(&acts[j])))
        .unwrap_or(0);
    let reference = &ps[r];
    let last = times.len() - 1;
    // Reference state covariances, cross-covariances and the maps T_t.
    let mut s0 = Vec::with_capacity(times.len());
    let mut c0 = Vec::with_capacity(last);
    let mut ts = Vec::with_capacity(times.len());
    for k in 0..times.len() {
        if k < last {
            let (_, c) = reference.state_pair(times[k], times[k + 1])?;
            s0.push(c.view((0, 0), (n, n)).into_owned());
            c0.push(c.view((0, n), (n, n)).into_owned());
        } else {
            s0.push(reference.state(times[k])?.1);
        }
        let l0 = cholesky_jitter(
            &s0[k].view((0, 0), (dof, dof)).into_owned(),
            "the reference position covariance",
        )?
        .l();
        let lp = cholesky_jitter(
            &covs[k].view((0, 0), (dof, dof)).into_owned(),
            "the blended position covariance",
        )?
        .l();
        // T = L_P L₀⁻¹  ⇔  L₀ᵀ Tᵀ = L_Pᵀ.
        let tt = l0
            .tr_solve_lower_triangular(&lp.transpose())
            .ok_or_else(|| Error::numerical("the reference position covariance is singular"))?;
        ts.push(tt.transpose());
    }
    let diff = |k: usize| -> (usize, usize) {
        match k {
            0 => (0, 1),
            k if k == last => (last - 1, last),
            k => (k - 1, k + 1),
        }
    };
    let mut g = Vec::with_capacity(times.len());
    let mut pm = Vec::with_capacity(times.len());
    for k in 0..times.len() {
        let (a, b) = diff(k);
        let h = times[b] - times[a];
        let tdot = (&ts[b] - &ts[a]) / h;
        let mdot = (means[b].rows(0, dof) - means[a].rows(0, dof)) / h;
        let mut gk = Matrix::zeros(n, n);
        gk.view_mut((0, 0), (dof, dof)).copy_from(&ts[k]);
        gk.view_mut((dof, dof), (dof, dof)).copy_from(&ts[k]);
        gk.view_mut((dof, 0), (dof, dof)).copy_from(&tdot);
        let mut mk = Vector::zeros(n);
        mk.rows_mut(0, dof).copy_from(&means[k].rows(0, dof));
        mk.rows_mut(dof, dof).copy_from(&mdot);
        g.push(gk);
        pm.push(mk);
    }
    let pc: Vec<Matrix> = (0..times.len())
        .map(|k| symmetrize(&(&g[k] * &s0[k] * g[k].transpose())))
        .collect();
    let transitions = (0..last)
        .map(|k| regression(&pc[k], &(&g[k] * &c0[k] * g[k + 1].transpose())))
        .collect::<Result<Vec<_>>>()?;
    Ok(Process {
        means: pm,
        covs: pc,
        transitions,
    })
}
