//! Learning curves as script values (`curve`, its properties, `to_csv`) and
//! `plot_curves`.

use super::core::{array_of, err, guard, vector, Opts, RResult, Registrar};
use crate::experiment::curve::Curve;
use crate::plot::curves::{plot_curves, CurvePlot};
use crate::sandbox::Access;
use rhai::{Array, Dynamic, ImmutableString, Map};

fn floats(v: &[f64]) -> Array {
    v.iter().map(|&x| Dynamic::from_float(x)).collect()
}

fn make_curve(map: &Map) -> RResult<Curve> {
    let o = Opts::new(map, "curve", &["label", "x", "mean", "std", "trials"])?;
    let label = o.string_opt("label")?.unwrap_or_else(|| "curve".into());
    let x = o
        .floats_opt("x")?
        .ok_or_else(|| err("curve: option `x` is required"))?;
    if let Some(trials) = o.get("trials") {
        let rows = array_of::<Dynamic>(trials, "curve: option `trials`", "array of numbers")?
            .iter()
            .enumerate()
            .map(|(k, t)| vector(t, &format!("curve: trial {k}")).map(|v| v.as_slice().to_vec()))
            .collect::<RResult<Vec<_>>>()?;
        if o.has("mean") || o.has("std") {
            return Err(err(
                "curve: give either `trials` or `mean` and `std`, not both",
            ));
        }
        return Ok(Curve::from_trials(label, x, rows)?);
    }
    let mean = o
        .floats_opt("mean")?
        .ok_or_else(|| err("curve: option `mean` (or `trials`) is required"))?;
    let std = o
        .floats_opt("std")?
        .unwrap_or_else(|| vec![0.0; mean.len()]);
    Ok(Curve::new(label, x, mean, std)?)
}

/// A picture's width or height in pixels: a whole number from 16 to 16384
/// (a larger one would have been truncated to 32 bits, a smaller one leaves
/// no room for the axes).
fn pixels(o: &Opts, key: &str, default: usize) -> RResult<u32> {
    let n = o.usize(key, default)?;
    if (16..=16384).contains(&n) {
        Ok(n as u32)
    } else {
        Err(err(format!(
            "plot_curves: option `{key}` must be between 16 and 16384 pixels, got {n}"
        )))
    }
}

/// Register curves and plotting.
pub fn register(r: &mut Registrar) {
    r.domain("curves and plots");
    r.ty::<Curve>("Curve")
        .saveable_checked::<Curve>("Curve", Curve::validate);
    r.func(
        "curve",
        "curve(#{ label, x, mean, std }) -> Curve",
        "a learning curve made by hand (or from `trials`: an array of per-trial arrays)",
        |m: Map| -> RResult<Curve> { guard(|| make_curve(&m)) },
    );
    r.getters::<Curve>(
        "c.label, c.x, c.mean, c.std, c.trials",
        "a curve's legend label (settable), interaction counts, mean and std per point, per-trial values",
        |g| {
            g.get_set(
                "label",
                |c: &mut Curve| -> ImmutableString { c.label.clone().into() },
                |c: &mut Curve, s: ImmutableString| c.label = s.to_string(),
            )
            .get("x", |c: &mut Curve| floats(&c.x))
            .get("mean", |c: &mut Curve| floats(&c.mean))
            .get("std", |c: &mut Curve| floats(&c.std))
            .get("trials", |c: &mut Curve| -> Array {
                c.trials
                    .iter()
                    .map(|t| Dynamic::from_array(floats(t)))
                    .collect()
            });
        },
    );
    r.func(
        "len",
        "c.len() -> int",
        "number of points of a curve",
        |c: &mut Curve| c.len() as i64,
    );
    let env = r.env();
    r.func(
        "to_csv",
        "c.to_csv(path)",
        "write a curve as a CSV table: x, mean, std, one column per trial (atomic)",
        move |c: &mut Curve, path: ImmutableString| -> RResult<()> {
            guard(|| {
                let file = env.gate("to_csv", &path, Access::Write)?;
                Ok(crate::io::write_atomic(file, c.to_csv().as_bytes())?)
            })
        },
    );
    r.display::<Curve>(
        "c",
        "a curve prints as its label, size and last mean",
        |c| {
            let last = c.mean.last().copied().unwrap_or(f64::NAN);
            format!(
                "Curve \"{}\" ({} points, {} trials, last mean {last:.4})",
                c.label,
                c.len(),
                c.trials.len()
            )
        },
        |c| format!("Curve \"{}\" ({} points)", c.label, c.len()),
    );
    let env = r.env();
    let plot = move |curves: Dynamic, path: ImmutableString, m: Map| -> RResult<()> {
        guard(|| {
            let file = env.gate("plot_curves", &path, Access::Write)?;
            let o = Opts::new(
                &m,
                "plot_curves",
                &["title", "xlabel", "ylabel", "log_x", "width", "height"],
            )?;
            let curves: Vec<Curve> = if curves.is::<Curve>() {
                vec![curves.cast::<Curve>()]
            } else {
                array_of::<Curve>(&curves, "plot_curves: curves", "Curve")?
            };
            let d = CurvePlot::default();
            let opts = CurvePlot {
                title: o.string_opt("title")?.unwrap_or(d.title),
                xlabel: o.string_opt("xlabel")?.unwrap_or(d.xlabel),
                ylabel: o.string_opt("ylabel")?.unwrap_or(d.ylabel),
                log_x: o.bool("log_x", false)?,
                size: (pixels(&o, "width", 900)?, pixels(&o, "height", 600)?),
            };
            Ok(plot_curves(&curves, &file, &opts)?)
        })
    };
    r.func(
        "plot_curves",
        "plot_curves(curves, path, #{ title, xlabel, ylabel, log_x, width, height })",
        "draw mean ± std bands of curves with a legend; PNG or SVG by the file extension",
        plot.clone(),
    );
    r.func(
        "plot_curves",
        "plot_curves(curves, path)",
        "plot_curves with default options",
        move |curves: Dynamic, path: ImmutableString| -> RResult<()> {
            plot(curves, path, Map::new())
        },
    );
}
