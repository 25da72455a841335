//! Bindings of parameter sweeps: `sweep(#{...}, |cfg, seed| ...)` runs a
//! closure once per configuration and repetition into a result store (see
//! `experiment::sweep` for the store, its hashes and seeds), and
//! `results(DIR)` reads a store back for plotting. Script values cross as
//! JSON here: a configuration's values and a run's result are written to
//! files, so only what JSON holds is accepted.

use super::core::{err, guard, type_name, Opts, RResult, Registrar, ScriptEnv};
use super::learn::RunValue;
use crate::experiment::curve::Curve;
use crate::experiment::sweep::{
    config_label, host_name, load_failed, load_runs, read_def, RunMeta, RunRecord, Store, SweepDef,
};
use crate::math::{Matrix, Vector};
use crate::sandbox::Access;
use rhai::{Array, Dynamic, EvalAltResult, FnPtr, Map, NativeCallContext};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

/// A script value as JSON: unit, booleans, numbers, strings, arrays and maps
/// of them, vectors and matrices (as arrays), curves and learn runs (their
/// curve and summary). NaN and infinities become null, as in `save`.
fn to_json(d: &Dynamic, what: &str) -> RResult<Value> {
    if d.is_unit() {
        return Ok(Value::Null);
    }
    if let Ok(b) = d.as_bool() {
        return Ok(Value::Bool(b));
    }
    if let Ok(i) = d.as_int() {
        return Ok(Value::from(i));
    }
    if let Ok(x) = d.as_float() {
        return Ok(float(x));
    }
    if let Ok(c) = d.as_char() {
        return Ok(Value::String(c.to_string()));
    }
    if d.is_string() {
        return Ok(Value::String(d.clone().into_string().unwrap_or_default()));
    }
    if d.is_array() {
        let a = d
            .read_lock::<Array>()
            .map(|a| (*a).clone())
            .unwrap_or_default();
        return a
            .iter()
            .enumerate()
            .map(|(i, x)| to_json(x, &format!("{what}[{i}]")))
            .collect::<RResult<Vec<_>>>()
            .map(Value::Array);
    }
    if d.is_map() {
        let m = d
            .read_lock::<Map>()
            .map(|m| (*m).clone())
            .unwrap_or_default();
        let mut out = serde_json::Map::new();
        for (k, v) in &m {
            out.insert(k.to_string(), to_json(v, &format!("{what}.{k}"))?);
        }
        return Ok(Value::Object(out));
    }
    if let Some(c) = d.read_lock::<Curve>() {
        return serde_json::to_value(&*c).map_err(|e| err(e.to_string()));
    }
    if let Some(r) = d.read_lock::<RunValue>() {
        return Ok(run_summary(&r));
    }
    if let Some(v) = d.read_lock::<Vector>() {
        return Ok(Value::Array(v.iter().map(|x| float(*x)).collect()));
    }
    if let Some(m) = d.read_lock::<Matrix>() {
        return Ok(Value::Array(
            m.row_iter()
                .map(|r| Value::Array(r.iter().map(|x| float(*x)).collect()))
                .collect(),
        ));
    }
    Err(err(format!(
        "{what} is a {}, which a result file cannot hold (numbers, strings, booleans, arrays, maps, vectors, matrices, curves and learn runs can be stored)",
        type_name(d)
    )))
}

fn float(x: f64) -> Value {
    serde_json::Number::from_f64(x)
        .map(Value::Number)
        .unwrap_or(Value::Null)
}

fn run_summary(r: &RunValue) -> Value {
    serde_json::json!({
        "kind": "run",
        "label": r.0.curve.label,
        "trials": r.0.policies.len(),
        "episodes": r.0.episodes,
        "final_return": r.0.curve.mean.last().map(|x| float(*x)).unwrap_or(Value::Null),
    })
}

/// The curve of a closure's result: a run's or a curve itself, or the
/// `curve` (or `run`) entry of a map.
fn result_curve(d: &Dynamic) -> Option<Curve> {
    if let Some(c) = d.read_lock::<Curve>() {
        return Some(c.clone());
    }
    if let Some(r) = d.read_lock::<RunValue>() {
        return Some(r.0.curve.clone());
    }
    if let Some(m) = d.read_lock::<Map>() {
        for key in ["curve", "run"] {
            if let Some(c) = m.get(key).and_then(result_curve) {
                return Some(c);
            }
        }
    }
    None
}

/// The final return of a result: a number itself, a map's `final_return`,
/// else the last mean of its curve.
fn result_final(d: &Dynamic, curve: Option<&Curve>) -> Option<f64> {
    if let Ok(x) = d.as_float() {
        return Some(x);
    }
    if let Ok(i) = d.as_int() {
        return Some(i as f64);
    }
    if let Some(m) = d.read_lock::<Map>() {
        if let Some(x) = m.get("final_return") {
            if let Ok(x) = x.as_float() {
                return Some(x);
            }
            if let Ok(i) = x.as_int() {
                return Some(i as f64);
            }
        }
    }
    curve.and_then(|c| c.mean.last().copied())
}

/// A map of key: [values] (grid or list) as JSON lists; a value that is not
/// an array is one value.
fn value_lists(o: &Opts, key: &str) -> RResult<BTreeMap<String, Vec<Value>>> {
    let Some(d) = o.get(key) else {
        return Ok(BTreeMap::new());
    };
    let m = d.read_lock::<Map>().map(|m| (*m).clone()).ok_or_else(|| {
        err(format!(
            "sweep: option `{key}` must be a map of key: [values], got {}",
            type_name(d)
        ))
    })?;
    let mut out = BTreeMap::new();
    for (k, v) in &m {
        let what = format!("sweep: {key} key `{k}`");
        let vals = match v.read_lock::<Array>() {
            Some(a) => (*a).clone(),
            None => {
                return Err(err(format!(
                    "{what} must be an array of values, got {}",
                    type_name(v)
                )))
            }
        };
        let vals = vals
            .iter()
            .enumerate()
            .map(|(i, x)| {
                if x.is::<Curve>() || x.is::<RunValue>() || x.is::<FnPtr>() {
                    return Err(err(format!(
                        "{what}: value {i} is a {}; configuration values must be numbers, strings, booleans or arrays and maps of them",
                        type_name(x)
                    )));
                }
                to_json(x, &format!("{what} value {i}"))
            })
            .collect::<RResult<Vec<_>>>()?;
        out.insert(k.to_string(), vals);
    }
    Ok(out)
}

fn json_to_dynamic(v: &Value) -> Dynamic {
    rhai::serde::to_dynamic(v).unwrap_or(Dynamic::UNIT)
}

/// Errors that stop the script instead of failing one run: Ctrl-C, the
/// deadline, the operations limit.
fn stops_the_script(e: &EvalAltResult) -> bool {
    match e {
        EvalAltResult::ErrorInFunctionCall(_, _, inner, _)
        | EvalAltResult::ErrorInModule(_, inner, _) => stops_the_script(inner),
        EvalAltResult::ErrorTerminated(..) | EvalAltResult::ErrorTooManyOperations(..) => true,
        _ => false,
    }
}

/// Rhai names closures `anon$<hash>`: the call chain says "the closure".
fn closure_names(msg: &str) -> String {
    let mut out = String::with_capacity(msg.len());
    let mut rest = msg;
    while let Some(i) = rest.find("anon$") {
        out.push_str(&rest[..i]);
        let tail = &rest[i + 5..];
        let n = tail.chars().take_while(char::is_ascii_hexdigit).count();
        if tail[n..].starts_with("()") {
            out.push_str("the closure");
            rest = &tail[n + 2..];
        } else {
            out.push_str("anon$");
            rest = tail;
        }
    }
    out.push_str(rest);
    out
}

fn parse_def(o: &Opts, env: &ScriptEnv) -> RResult<SweepDef> {
    let name = o.string_opt("name")?.unwrap_or_else(|| "sweep".into());
    let grid = value_lists(o, "grid")?;
    let list = value_lists(o, "list")?;
    let repetitions = o.usize("repetitions", 1)?;
    let seed = env.seed_from(o, "seed")?;
    Ok(SweepDef::new(name, grid, list, repetitions, seed)?)
}

fn do_sweep(ctx: &NativeCallContext, env: &ScriptEnv, m: Map, f: FnPtr) -> RResult<Map> {
    let o = Opts::new(
        &m,
        "sweep",
        &["name", "grid", "list", "repetitions", "seed", "out"],
    )?;
    let out = o.string_opt("out")?.ok_or_else(|| {
        err("sweep: option `out` (the result store's folder, e.g. \"results/NAME\") is required")
    })?;
    let def = parse_def(&o, env)?;
    // The store is read and written: it must lie in a read-write folder.
    let dir = env
        .files()
        .gate_tree("sweep", Path::new(&out), Access::Write)?;
    let store = Store::open(&dir, &def)?;
    let (shard, script_hash) = env.with_sweep(|s| (s.shard, s.script_hash));
    let shard_text = shard
        .map(|s| format!("{}/{}", s.index, s.count))
        .unwrap_or_else(|| "0/1".into());
    let source = env
        .current_ast()
        .source()
        .map(str::to_string)
        .unwrap_or_else(|| "<script>".into());
    let jobs: Vec<_> = def
        .jobs()
        .into_iter()
        .filter(|j| shard.is_none_or(|s| s.includes(j.index)))
        .collect();
    let bar = crate::progress::bar(jobs.len() as u64, &format!("sweep {}", def.name));
    let (mut skipped, mut ran, mut failed) = (0usize, 0usize, 0usize);
    for job in &jobs {
        bar.inc(1);
        if store.is_done(job) {
            skipped += 1;
            continue;
        }
        let mut cfg: Map = job
            .config
            .iter()
            .map(|(k, v)| (k.as_str().into(), json_to_dynamic(v)))
            .collect();
        cfg.insert("rep".into(), Dynamic::from_int(job.rep as i64));
        let t0 = Instant::now();
        let outcome: RResult<Dynamic> = f.call_within_context(
            ctx,
            (Dynamic::from_map(cfg), Dynamic::from_int(job.seed as i64)),
        );
        let wall = t0.elapsed().as_secs_f64();
        let mut rec = RunRecord {
            sweep: def.name.clone(),
            config: job.config.clone(),
            rep: job.rep,
            seed: job.seed,
            status: "done".into(),
            error: None,
            final_return: None,
            curve: None,
            result: Value::Null,
            modpol_version: env!("CARGO_PKG_VERSION").into(),
            script_hash: crate::experiment::sweep::hash_name(script_hash),
        };
        let stored = outcome.and_then(|d| {
            let json = to_json(&d, "the sweep closure's result")?;
            Ok((d, json))
        });
        match stored {
            Ok((d, json)) => {
                rec.curve = result_curve(&d);
                rec.final_return = result_final(&d, rec.curve.as_ref());
                rec.result = json;
                ran += 1;
            }
            // Ctrl-C inside `learn` comes back as an ordinary error: it
            // must stop the sweep, not fail this run and then every other.
            Err(e) if stops_the_script(&e) || crate::host::interrupted() => return Err(e),
            Err(e) => {
                rec.status = "failed".into();
                rec.error = Some(closure_names(&super::runtime_error(&e, &source).message));
                failed += 1;
            }
        }
        let meta = RunMeta {
            wall_time_s: wall,
            host: host_name(),
            finished_unix: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs_f64())
                .unwrap_or(0.0),
            shard: shard_text.clone(),
        };
        store.record(job, &rec, &meta)?;
    }
    bar.finish();
    env.with_sweep(|s| s.failed += failed);
    if !crate::progress::is_quiet() {
        eprintln!(
            "sweep \"{}\": {} runs in shard {shard_text}: {skipped} already done, {ran} run, {failed} failed",
            def.name,
            jobs.len()
        );
        if failed > 0 {
            eprintln!("  see `modpol sweep status {out}`");
        }
    }
    load_results(&dir)
}

fn curve_value(c: &Option<Curve>) -> Dynamic {
    match c {
        Some(c) => Dynamic::from(c.clone()),
        None => Dynamic::UNIT,
    }
}

fn float_or_unit(x: Option<f64>) -> Dynamic {
    x.map(Dynamic::from_float).unwrap_or(Dynamic::UNIT)
}

/// A store as `#{ name, runs, configs, failed }`: every completed run
/// (sorted by configuration and repetition), per configuration the mean ±
/// std over its repetitions, and the runs that failed with their errors.
fn load_results(dir: &Path) -> RResult<Map> {
    let def = read_def(dir)?;
    let runs = load_runs(dir)?;
    let mut rows = Array::new();
    let mut configs = Array::new();
    let mut i = 0;
    while i < runs.len() {
        let mut j = i;
        while j < runs.len() && runs[j].config == runs[i].config {
            j += 1;
        }
        let group: &[RunRecord] = &runs[i..j];
        let label = config_label(&group[0].config);
        let cfg: Map = group[0]
            .config
            .iter()
            .map(|(k, v)| (k.as_str().into(), json_to_dynamic(v)))
            .collect();
        for r in group {
            let mut row = Map::new();
            let mut c = cfg.clone();
            c.insert("rep".into(), Dynamic::from_int(r.rep as i64));
            row.insert("config".into(), Dynamic::from_map(c));
            row.insert("label".into(), label.clone().into());
            row.insert("rep".into(), Dynamic::from_int(r.rep as i64));
            row.insert("seed".into(), Dynamic::from_int(r.seed as i64));
            row.insert("final_return".into(), float_or_unit(r.final_return));
            row.insert("curve".into(), curve_value(&r.curve));
            row.insert("result".into(), json_to_dynamic(&r.result));
            rows.push(Dynamic::from_map(row));
        }
        // Mean ± std over repetitions, when every repetition has a curve
        // over the same x.
        let curves: Vec<&Curve> = group.iter().filter_map(|r| r.curve.as_ref()).collect();
        let curve = if curves.len() == group.len() && curves.iter().all(|c| c.x == curves[0].x) {
            Curve::from_trials(
                label.clone(),
                curves[0].x.clone(),
                curves.iter().map(|c| c.mean.clone()).collect(),
            )
            .ok()
        } else {
            None
        };
        let finals: Vec<f64> = group.iter().filter_map(|r| r.final_return).collect();
        let n = finals.len() as f64;
        let mean = (n > 0.0).then(|| finals.iter().sum::<f64>() / n);
        let std = mean.map(|m| {
            if finals.len() < 2 {
                0.0
            } else {
                (finals.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
            }
        });
        let mut g = Map::new();
        g.insert("config".into(), Dynamic::from_map(cfg));
        g.insert("label".into(), label.into());
        g.insert("reps".into(), Dynamic::from_int(group.len() as i64));
        g.insert("curve".into(), curve_value(&curve));
        g.insert("final_return".into(), float_or_unit(mean));
        g.insert("final_std".into(), float_or_unit(std));
        configs.push(Dynamic::from_map(g));
        i = j;
    }
    let mut out = Map::new();
    out.insert("name".into(), def.name.into());
    out.insert("runs".into(), Dynamic::from_array(rows));
    out.insert("configs".into(), Dynamic::from_array(configs));
    let failed: Array = load_failed(dir)?
        .iter()
        .map(|r| {
            let mut c: Map = r
                .config
                .iter()
                .map(|(k, v)| (k.as_str().into(), json_to_dynamic(v)))
                .collect();
            c.insert("rep".into(), Dynamic::from_int(r.rep as i64));
            let mut m = Map::new();
            m.insert("config".into(), Dynamic::from_map(c));
            m.insert("label".into(), config_label(&r.config).into());
            m.insert("rep".into(), Dynamic::from_int(r.rep as i64));
            m.insert("error".into(), r.error.clone().unwrap_or_default().into());
            Dynamic::from_map(m)
        })
        .collect();
    out.insert("failed".into(), Dynamic::from_array(failed));
    Ok(out)
}

/// Register `sweep` and `results`.
pub fn register(r: &mut Registrar) {
    r.domain("sweeps");
    let env = r.env();
    let files = r.env();
    r.func(
        "sweep",
        "sweep(#{ name, grid, list, repetitions, seed, out: path }, f) -> map",
        "run f = |cfg, seed| ... per configuration (grid: product of key: [values]; list: zipped equal-length lists) and repetition, each result stored atomically in out/<config-hash>/<rep>.json; done runs are skipped, failures recorded; --shard I/N runs every Nth; returns results(out)",
        move |ctx: NativeCallContext, m: Map, f: FnPtr| -> RResult<Map> {
            guard(|| do_sweep(&ctx, &env, m, f))
        },
    );
    r.func(
        "results",
        "results(path) -> #{ name, runs, configs, failed }",
        "a sweep store's completed runs (#{ config, label, rep, seed, final_return, curve, result }, sorted), per configuration #{ config, label, reps, curve (mean ± std over reps), final_return, final_std }, and the failed runs #{ config, label, rep, error }",
        move |dir: rhai::ImmutableString| -> RResult<Map> {
            guard(|| {
                let dir = files
                    .files()
                    .gate_tree("results", Path::new(dir.as_str()), Access::Read)?;
                load_results(&dir)
            })
        },
    );
}
