//! Script binding of `plot_promp`: ProMPs and trajectory distributions as
//! mean ± 2 std bands with samples and via-points.

use super::dof_indices;
use crate::plot::promp::{plot_promp, Dist, PlotOptions, Via};
use crate::primitives::promp::ProMp;
use crate::primitives::trajdist::TrajDist;
use crate::sandbox::Access;
use crate::script::core::{err, guard, type_name, Opts, RResult, Registrar, ScriptEnv};
use rhai::{Array, Dynamic, ImmutableString, Map};

/// Register `plot_promp(ps, path, #{ times, samples, dofs, via_points, labels, seed })`.
pub fn register(r: &mut Registrar) {
    fn dists(d: &Dynamic) -> RResult<Vec<Dist>> {
        let items: Array = match d.clone().try_cast::<Array>() {
            Some(a) => a,
            None => vec![d.clone()],
        };
        items
            .into_iter()
            .enumerate()
            .map(|(i, x)| {
                if let Some(p) = x.clone().try_cast::<ProMp>() {
                    Ok(Dist::ProMp(p))
                } else if let Some(t) = x.clone().try_cast::<TrajDist>() {
                    Ok(Dist::Traj(t))
                } else {
                    Err(err(format!(
                        "plot_promp: item {i} must be a ProMP or a TrajDist, got {}",
                        type_name(&x)
                    )))
                }
            })
            .collect()
    }
    fn vias(d: &Dynamic) -> RResult<Vec<Via>> {
        let a = d
            .clone()
            .try_cast::<Array>()
            .ok_or_else(|| err("plot_promp: via_points must be an array of #{ t, pos, dofs }"))?;
        a.iter()
            .enumerate()
            .map(|(i, v)| {
                let m = v.clone().try_cast::<Map>().ok_or_else(|| {
                    err(format!(
                        "plot_promp: via_points[{i}] must be a map #{{ t, pos, dofs }}"
                    ))
                })?;
                let o = Opts::new(&m, "plot_promp via point", &["t", "pos", "dofs"])?;
                let t = o
                    .f64_opt("t")?
                    .ok_or_else(|| err(format!("plot_promp: via_points[{i}] needs t")))?;
                let pos = o
                    .vector_opt("pos")?
                    .ok_or_else(|| err(format!("plot_promp: via_points[{i}] needs pos")))?;
                let dofs = o
                    .get("dofs")
                    .map(|d| dof_indices(d, &format!("plot_promp: via_points[{i}].dofs")))
                    .transpose()?;
                Ok(Via { t, pos, dofs })
            })
            .collect()
    }
    let env = r.env();
    r.func(
        "plot_promp",
        "plot_promp(ps, path, #{ times, samples, dofs, via_points, labels, seed })",
        "mean ± 2 std bands per DOF (one panel each), a few samples, via-points marked; PNG or SVG",
        move |ps: Dynamic, path: ImmutableString, opts: Map| -> RResult<()> {
            guard(|| {
                let file = gated(&env, &path)?;
                let o = Opts::new(
                    &opts,
                    "plot_promp",
                    &["times", "samples", "dofs", "via_points", "labels", "seed"],
                )?;
                let ds = dists(&ps)?;
                let po = PlotOptions {
                    times: o.floats_opt("times")?,
                    samples: o.usize("samples", 0)?,
                    dofs: o
                        .get("dofs")
                        .map(|d| dof_indices(d, "plot_promp: option `dofs`"))
                        .transpose()?,
                    via_points: match o.get("via_points") {
                        Some(d) => vias(d)?,
                        None => Vec::new(),
                    },
                    labels: o.strings_opt("labels")?,
                    seed: env.seed_from(&o, "seed")?,
                };
                Ok(plot_promp(&ds, &file, &po)?)
            })
        },
    );
    let env = r.env();
    r.func(
        "plot_promp",
        "plot_promp(ps, path)",
        "plot ProMPs / trajectory distributions with default options",
        move |ps: Dynamic, path: ImmutableString| -> RResult<()> {
            guard(|| {
                let file = gated(&env, &path)?;
                let po = PlotOptions {
                    seed: env.next_seed(),
                    ..PlotOptions::default()
                };
                Ok(plot_promp(&dists(&ps)?, &file, &po)?)
            })
        },
    );
}

/// The path `plot_promp` writes, through the runtime's file gate (as text:
/// the plotting layer takes a `&str`; a path that is not UTF-8 is refused).
fn gated(env: &ScriptEnv, path: &str) -> RResult<String> {
    let file = env.gate("plot_promp", path, Access::Write)?;
    file.to_str().map(str::to_string).ok_or_else(|| {
        err(format!(
            "plot_promp: the path {} is not UTF-8",
            file.display()
        ))
    })
}
