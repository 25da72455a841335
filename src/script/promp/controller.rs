//! Script bindings for the stochastic feedback controller: `p.controller`,
//! `d.controller`, `ctrl.gains(t)`, `ctrl.simulate(n, #{ seed, y0 })`.

use super::to_array;
use crate::primitives::controller::{FeedbackController, System};
use crate::primitives::promp::ProMp;
use crate::primitives::trajdist::TrajDist;
use crate::script::core::{count, guard, num, Opts, RResult, Registrar};
use rhai::{Array, Dynamic, Map};

fn controller_opts(o: &Opts) -> RResult<System> {
    o.choice("system", &["double_integrator"], "double_integrator")?;
    Ok(System::DoubleIntegrator)
}

fn gains_map(c: &FeedbackController, t: f64) -> RResult<Map> {
    let g = c.gains(t)?;
    let mut m = Map::new();
    m.insert("t".into(), Dynamic::from_float(g.t));
    m.insert("dt".into(), Dynamic::from_float(g.dt));
    m.insert("K".into(), Dynamic::from(g.k_mat.clone()));
    m.insert("k".into(), Dynamic::from(g.k_vec.clone()));
    m.insert("sigma_u".into(), Dynamic::from(g.sigma_u.clone()));
    Ok(m)
}

/// Register the controller functions (in the ProMP domain).
pub fn register(r: &mut Registrar) {
    r.func(
        "controller",
        "p.controller(#{ dt, system: \"double_integrator\" }) -> Controller",
        "the stochastic linear feedback controller u = K_t y + k_t + ε that reproduces the ProMP",
        |p: &mut ProMp, opts: Map| -> RResult<FeedbackController> {
            guard(|| {
                let o = Opts::new(&opts, "controller", &["dt", "system"])?;
                let system = controller_opts(&o)?;
                Ok(FeedbackController::for_promp(
                    p,
                    o.positive("dt", 0.01)?,
                    system,
                )?)
            })
        },
    );
    r.func(
        "controller",
        "p.controller() -> Controller",
        "the controller with dt = 0.01",
        |p: &mut ProMp| -> RResult<FeedbackController> {
            guard(|| {
                Ok(FeedbackController::for_promp(
                    p,
                    0.01,
                    System::DoubleIntegrator,
                )?)
            })
        },
    );
    r.func(
        "controller",
        "d.controller(#{ system }) -> Controller",
        "the controller that follows a trajectory distribution on its time grid",
        |d: &mut TrajDist, opts: Map| -> RResult<FeedbackController> {
            guard(|| {
                let o = Opts::new(&opts, "controller", &["system"])?;
                Ok(FeedbackController::new(d, controller_opts(&o)?)?)
            })
        },
    );
    r.func(
        "controller",
        "d.controller() -> Controller",
        "the controller for a trajectory distribution",
        |d: &mut TrajDist| -> RResult<FeedbackController> {
            guard(|| Ok(FeedbackController::new(d, System::DoubleIntegrator)?))
        },
    );
    r.func(
        "gains",
        "ctrl.gains(t) -> #{ t, dt, K, k, sigma_u }",
        "the feedback gain, feed-forward term and control noise in force at time t",
        |c: &mut FeedbackController, t: Dynamic| -> RResult<Map> {
            guard(|| gains_map(c, num(&t, "t")?))
        },
    );
    r.func(
        "dof",
        "ctrl.dof() -> int",
        "number of degrees of freedom",
        |c: &mut FeedbackController| c.dof() as i64,
    );
    let env = r.env();
    r.func(
        "simulate",
        "ctrl.simulate(n, #{ seed, y0 }) -> array of Trajectory",
        "roll out the closed loop n times (y0 = [q; q̇], default drawn from the start distribution)",
        move |c: &mut FeedbackController, n: Dynamic, opts: Map| -> RResult<Array> {
            guard(|| {
                let o = Opts::new(&opts, "simulate", &["seed", "y0"])?;
                let n = count(&n, "simulate: n")?;
                let y0 = o.vector_opt("y0")?;
                Ok(to_array(c.simulate(
                    n,
                    y0.as_ref(),
                    env.seed_from(&o, "seed")?,
                )?))
            })
        },
    );
    let env = r.env();
    r.func(
        "simulate",
        "ctrl.simulate(n) -> array of Trajectory",
        "roll out the closed loop n times from the start distribution",
        move |c: &mut FeedbackController, n: Dynamic| -> RResult<Array> {
            guard(|| {
                let n = count(&n, "simulate: n")?;
                Ok(to_array(c.simulate(n, None, env.next_seed())?))
            })
        },
    );
}
