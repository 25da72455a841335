//! Learning curves as script values (`curve`, its properties, `to_csv`),
//! `plot_curves`, and `plot_points` (point clouds side by side).

use super::core::{array_of, err, guard, vector, Opts, RResult, Registrar, ScriptEnv};
use crate::experiment::curve::Curve;
use crate::plot::curves::{plot_curves, CurvePlot};
use crate::plot::points::{plot_points, PointsPlot};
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

/// One point [x, y] of a cloud.
fn point(d: &Dynamic, what: &str) -> RResult<(f64, f64)> {
    let v = vector(d, what)?;
    if v.len() != 2 {
        return Err(err(format!(
            "{what} must be a point [x, y], got {} numbers",
            v.len()
        )));
    }
    Ok((v[0], v[1]))
}

/// A cloud: an array of [x, y] points, or a Matrix with two columns.
fn cloud(d: &Dynamic, i: usize) -> RResult<Vec<(f64, f64)>> {
    if let Some(m) = d.clone().try_cast::<crate::math::Matrix>() {
        if m.ncols() != 2 {
            return Err(err(format!(
                "plot_points: set {i} must have two columns (x, y), got a {} x {} Matrix",
                m.nrows(),
                m.ncols()
            )));
        }
        return Ok((0..m.nrows()).map(|k| (m[(k, 0)], m[(k, 1)])).collect());
    }
    array_of::<Dynamic>(
        d,
        &format!("plot_points: set {i}"),
        "array of [x, y] points",
    )?
    .iter()
    .enumerate()
    .map(|(k, p)| point(p, &format!("plot_points: set {i}, point {k}")))
    .collect()
}

fn points_plot(env: &ScriptEnv, sets: Dynamic, path: ImmutableString, map: Map) -> RResult<()> {
    guard(|| {
        let file = env.gate("plot_points", &path, Access::Write)?;
        let o = Opts::new(
            &map,
            "plot_points",
            &["labels", "marks", "xlabel", "ylabel", "size"],
        )?;
        let sets = array_of::<Dynamic>(&sets, "plot_points: the sets", "array of point sets")?
            .iter()
            .enumerate()
            .map(|(i, d)| cloud(d, i))
            .collect::<RResult<Vec<_>>>()?;
        let mut opts = PointsPlot::default();
        if let Some(l) = o.get("labels") {
            opts.labels =
                array_of::<Dynamic>(l, "plot_points: option `labels`", "array of strings")?
                    .iter()
                    .map(|d| d.to_string())
                    .collect();
        }
        if let Some(m) = o.get("marks") {
            let m = m
                .clone()
                .try_cast::<Map>()
                .ok_or_else(|| err("plot_points: option `marks` must be a map of name: [x, y]"))?;
            for (k, v) in m {
                opts.marks.push((
                    k.to_string(),
                    point(&v, &format!("plot_points: mark `{k}`"))?,
                ));
            }
        }
        if let Some(x) = o.string_opt("xlabel")? {
            opts.xlabel = x;
        }
        if let Some(y) = o.string_opt("ylabel")? {
            opts.ylabel = y;
        }
        let size = o.usize("size", 420)?;
        if !(100..=4096).contains(&size) {
            return Err(err(format!(
                "plot_points: option `size` (one panel's side) must be between 100 and 4096 pixels, got {size}"
            )));
        }
        opts.panel = size as u32;
        Ok(plot_points(&sets, &file, &opts)?)
    })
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
    let (env1, env2) = (r.env(), r.env());
    r.func(
        "plot_points",
        "plot_points(sets, path, #{ labels, marks, xlabel, ylabel, size })",
        "point clouds (each an array of [x, y] or an n x 2 Matrix), one square panel each on common, equally scaled axes; marks: #{ name: [x, y] } drawn in every panel",
        move |sets: Dynamic, path: ImmutableString, m: Map| -> RResult<()> {
            points_plot(&env1, sets, path, m)
        },
    );
    r.func(
        "plot_points",
        "plot_points(sets, path)",
        "plot_points with default options",
        move |sets: Dynamic, path: ImmutableString| -> RResult<()> {
            points_plot(&env2, sets, path, Map::new())
        },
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
