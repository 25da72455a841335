//! `handover([p, q], #{ at, width, times | steps })`: a hand-over from ProMP p
//! to ProMP q, which is `blend` with the sigmoid activations
//! α_p(t) = 1 − σ((t − at)/width), α_q(t) = σ((t − at)/width). It lives
//! beside `blend` (a child of `script/promp.rs`) so that it reuses blend's
//! grid, activation and error handling rather than a copy of them.

use super::{blend_impl, promps, times_of, Activation};
use crate::primitives::trajdist::TrajDist;
use crate::script::core::{err, guard, Opts, RResult, Registrar};
use rhai::{Array, Dynamic, Map, NativeCallContext};

const OPTIONS: [&str; 4] = ["at", "width", "times", "steps"];

fn handover(ctx: &NativeCallContext, ps: &Dynamic, map: &Map) -> RResult<TrajDist> {
    let o = Opts::new(map, "handover", &OPTIONS)?;
    let list = promps(ps, "handover: ProMPs")?;
    if list.len() != 2 {
        return Err(err(format!(
            "handover needs exactly two ProMPs [from, to], got {}",
            list.len()
        )));
    }
    let (p, q) = (&list[0], &list[1]);
    if p.dof() != q.dof() {
        return Err(err(format!(
            "handover needs two ProMPs with the same DOFs: the first has {}, the second {}",
            p.dof(),
            q.dof()
        )));
    }
    let at = o.f64_opt("at")?.ok_or_else(|| {
        err("handover: option `at` (the time of the hand-over, within the movement) is required")
    })?;
    let width = o.f64_opt("width")?.ok_or_else(|| {
        err("handover: option `width` (the sigmoid's time scale, a positive number of seconds) is required")
    })?;
    if !(width.is_finite() && width > 0.0) {
        return Err(err(format!(
            "handover: option `width` must be a positive number of seconds, got {width}"
        )));
    }
    // The movement is the grid the blend is evaluated on: `times` if given,
    // else [0, T] of the first ProMP (as for blend).
    let (t0, t1) = match o.get("times") {
        Some(d) => {
            let ts = times_of(d, "handover: option `times`")?;
            match (ts.first(), ts.last()) {
                (Some(&a), Some(&b)) => (a, b),
                _ => return Err(err("handover: option `times` is empty")),
            }
        }
        None => (0.0, p.duration()),
    };
    if !(at.is_finite() && at >= t0 && at <= t1) {
        return Err(err(format!(
            "handover: option `at` must lie within the movement [{t0}, {t1}], got {at}"
        )));
    }
    let sigma = Activation {
        offset: 0.0,
        terms: vec![(1.0, at, width)],
    };
    let acts: Array = vec![
        Dynamic::from(Activation::constant(1.0).plus(&sigma.scaled(-1.0))),
        Dynamic::from(sigma),
    ];
    blend_impl(ctx, ps, &Dynamic::from(acts), &o)
}

/// Register `handover`.
pub fn register(r: &mut Registrar) {
    r.func(
        "handover",
        "handover([p, q], #{ at, width, times | steps }) -> TrajDist",
        "hand over from ProMP p to ProMP q at time `at`: blend with activations 1 − σ((t − at)/width) and σ((t − at)/width), on blend's grid (default 101 times over p's duration); followed by a controller, plotted by plot_promp",
        |ctx: NativeCallContext, ps: Dynamic, opts: Map| -> RResult<TrajDist> {
            guard(|| handover(&ctx, &ps, &opts))
        },
    );
}
