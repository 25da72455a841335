//! A store read back: per-configuration status, and the collected table
//! (`results.csv`, `results.json`) sorted by configuration and repetition.

use super::*;

// ------------------------------------------------------- status, collect ----

/// One configuration's state in a store.
#[derive(Clone, Debug)]
pub struct ConfigStatus {
    /// The configuration.
    pub config: Map<String, Value>,
    /// Its folder name.
    pub hash: String,
    /// Repetitions with a complete result.
    pub done: Vec<usize>,
    /// Repetitions that failed, with their errors.
    pub failed: Vec<(usize, String)>,
    /// Repetitions with neither.
    pub missing: Vec<usize>,
}

/// The state of every configuration of a store, in the definition's order.
pub fn status(dir: &Path) -> Result<Vec<ConfigStatus>> {
    let def = read_def(dir)?;
    let store = Store::existing(dir);
    let mut out: Vec<ConfigStatus> = Vec::new();
    for job in def.jobs() {
        if job.rep == 0 {
            out.push(ConfigStatus {
                config: job.config.clone(),
                hash: hash_name(job.hash),
                done: Vec::new(),
                failed: Vec::new(),
                missing: Vec::new(),
            });
        }
        let s = out.last_mut().expect("rep 0 comes first");
        if store.is_done(&job) {
            s.done.push(job.rep);
        } else {
            match crate::io::load_json::<RunRecord>(store.failed_path(&job), RUN_TAG) {
                Ok(r) => s.failed.push((job.rep, r.error.unwrap_or_default())),
                Err(_) => s.missing.push(job.rep),
            }
        }
    }
    Ok(out)
}

/// `modpol sweep status DIR` as text: a line per configuration, the errors
/// of failed runs under it, and a total. Also returns whether every run is done.
pub fn status_text(dir: &Path) -> Result<(String, bool)> {
    let st = status(dir)?;
    let mut out = String::new();
    let (mut d, mut f, mut m) = (0, 0, 0);
    for s in &st {
        d += s.done.len();
        f += s.failed.len();
        m += s.missing.len();
        out.push_str(&format!(
            "{}  {}: {} done, {} missing, {} failed\n",
            s.hash,
            config_label(&s.config),
            s.done.len(),
            s.missing.len(),
            s.failed.len()
        ));
        for (rep, e) in &s.failed {
            let first = e.lines().next().unwrap_or("");
            out.push_str(&format!("    rep {rep} failed: {first}\n"));
        }
    }
    out.push_str(&format!(
        "{} runs: {d} done, {m} missing, {f} failed\n",
        d + m + f
    ));
    Ok((out, f == 0 && m == 0))
}

/// Order JSON values: numbers by value, then strings, booleans, others by text.
fn cmp_value(a: &Value, b: &Value) -> Ordering {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap_or(0.0), y.as_f64().unwrap_or(0.0));
            x.total_cmp(&y)
        }
        (Value::String(x), Value::String(y)) => x.cmp(y),
        _ => canonical_json(a).cmp(&canonical_json(b)),
    }
}

/// Compare configurations key by key in `keys`' order (the table's columns).
pub(super) fn cmp_config(
    a: &Map<String, Value>,
    b: &Map<String, Value>,
    keys: &[String],
) -> Ordering {
    for k in keys {
        let o = match (a.get(k), b.get(k)) {
            (Some(x), Some(y)) => cmp_value(x, y),
            (x, y) => x.is_some().cmp(&y.is_some()),
        };
        if o != Ordering::Equal {
            return o;
        }
    }
    Ordering::Equal
}

/// The configuration keys in the table's column order: the grid's keys,
/// then the list's (each sorted).
pub fn table_keys(def: &SweepDef) -> Vec<String> {
    def.grid.keys().chain(def.list.keys()).cloned().collect()
}

/// Every completed run of a store, sorted by configuration (key by key in
/// [`table_keys`] order, numbers by value) and repetition. Files are read in
/// parallel; only the definition's runs are read.
pub fn load_runs(dir: &Path) -> Result<Vec<RunRecord>> {
    use rayon::prelude::*;
    let def = read_def(dir)?;
    let store = Store::existing(dir);
    let jobs = def.jobs();
    let read: Vec<Option<RunRecord>> = jobs
        .par_iter()
        .map(|job| {
            let p = store.run_path(job);
            match crate::io::load_json::<RunRecord>(&p, RUN_TAG) {
                Ok(r) if r.status == "done" && r.seed == job.seed && r.rep == job.rep => Some(r),
                _ => None,
            }
        })
        .collect();
    let mut runs: Vec<RunRecord> = read.into_iter().flatten().collect();
    let keys = table_keys(&def);
    runs.sort_by(|a, b| cmp_config(&a.config, &b.config, &keys).then(a.rep.cmp(&b.rep)));
    Ok(runs)
}

/// The failed runs of a store without a completed result (a run that
/// failed and then succeeded is not one), in the definition's order.
pub fn load_failed(dir: &Path) -> Result<Vec<RunRecord>> {
    let def = read_def(dir)?;
    let store = Store::existing(dir);
    Ok(def
        .jobs()
        .iter()
        .filter(|job| store.failed_path(job).exists() && !store.run_path(job).exists())
        .filter_map(|job| crate::io::load_json::<RunRecord>(store.failed_path(job), RUN_TAG).ok())
        .collect())
}

/// The merged table as JSON: `{"sweep", "keys", "rows": [{config, rep, seed,
/// final_return, curve: {x, mean, std}}]}`.
pub fn table_json(def: &SweepDef, runs: &[RunRecord]) -> Value {
    let keys: Vec<Value> = def
        .grid
        .keys()
        .chain(def.list.keys())
        .map(|k| Value::String(k.clone()))
        .collect();
    let rows: Vec<Value> = runs
        .iter()
        .map(|r| {
            let mut m = Map::new();
            m.insert("config".into(), Value::Object(r.config.clone()));
            m.insert("rep".into(), Value::from(r.rep));
            m.insert("seed".into(), Value::from(r.seed));
            m.insert("final_return".into(), num_value(r.final_return));
            m.insert(
                "curve".into(),
                match &r.curve {
                    Some(c) => serde_json::json!({"x": c.x, "mean": c.mean, "std": c.std}),
                    None => Value::Null,
                },
            );
            Value::Object(m)
        })
        .collect();
    serde_json::json!({"sweep": def.name, "keys": keys, "rows": rows})
}

fn num_value(x: Option<f64>) -> Value {
    x.and_then(serde_json::Number::from_f64)
        .map(Value::Number)
        .unwrap_or(Value::Null)
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn csv_numbers(v: &[f64]) -> String {
    v.iter()
        .map(|x| num_value(Some(*x)).to_string())
        .collect::<Vec<_>>()
        .join(" ")
}

/// The merged table as CSV: the configuration keys, rep, seed,
/// final_return, and the curve as three columns of space-separated numbers
/// (curve_x, curve_mean, curve_std).
pub fn table_csv(def: &SweepDef, runs: &[RunRecord]) -> String {
    let keys: Vec<&String> = def.grid.keys().chain(def.list.keys()).collect();
    let mut out = String::new();
    for k in &keys {
        out.push_str(&csv_field(k));
        out.push(',');
    }
    out.push_str("rep,seed,final_return,curve_x,curve_mean,curve_std\n");
    for r in runs {
        for k in &keys {
            let v = match r.config.get(*k) {
                Some(Value::String(s)) => s.clone(),
                Some(v) => canonical_json(v),
                None => String::new(),
            };
            out.push_str(&csv_field(&v));
            out.push(',');
        }
        let (x, m, s) = match &r.curve {
            Some(c) => (csv_numbers(&c.x), csv_numbers(&c.mean), csv_numbers(&c.std)),
            None => Default::default(),
        };
        out.push_str(&format!(
            "{},{},{},{x},{m},{s}\n",
            r.rep,
            r.seed,
            num_value(r.final_return)
        ));
    }
    out
}

/// `modpol sweep collect DIR`: write DIR/results.csv and DIR/results.json
/// (atomically) and return the number of rows.
pub fn collect(dir: &Path) -> Result<usize> {
    let def = read_def(dir)?;
    let runs = load_runs(dir)?;
    let json = serde_json::to_string_pretty(&table_json(&def, &runs))
        .map_err(|e| Error::invalid(format!("cannot serialise the table: {e}")))?;
    crate::io::write_atomic(dir.join("results.json"), json.as_bytes())?;
    crate::io::write_atomic(dir.join("results.csv"), table_csv(&def, &runs).as_bytes())?;
    Ok(runs.len())
}
