//! Parameter sweeps and their result store, in plain Rust (the script layer's
//! `sweep(...)` and `results(...)` and the CLI's `modpol sweep status|collect`
//! sit on top of this).
//!
//! A sweep is a definition ([`SweepDef`]: a grid, zipped lists, repetitions,
//! a seed) expanded into a job list ([`Job`]: one configuration and one
//! repetition). Each job's result goes to its own file of a store folder,
//! `DIR/<config-hash>/<rep>.json`, written atomically (renamed into place, so
//! never seen in part) and checked when read back; `DIR/sweep.json` holds
//! the definition, so a store is never mixed with another sweep's runs.
//!
//! Everything that identifies a run is a function of the definition only:
//! the configuration hash is FNV-1a 64 of the configuration's canonical JSON
//! (keys sorted, no spaces), and a run's seed mixes the sweep seed, that hash
//! and the repetition with SplitMix64, so neither depends on the position in
//! the job list, the shard or the order of execution. What does depend on the
//! machine (wall time, host) goes to a sidecar `<rep>.meta.json` that nothing
//! compares or collects.

use crate::error::{Error, Result};
use crate::experiment::curve::Curve;
use crate::rng::splitmix64;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::cmp::Ordering;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The envelope tag of a store's definition file.
pub const DEF_TAG: &str = "Sweep";
/// The envelope tag of a completed or failed run's file.
pub const RUN_TAG: &str = "SweepRun";

// ------------------------------------------------------------- hashing ----

/// FNV-1a, 64 bits (offset basis 0xcbf29ce484222325, prime 0x100000001b3):
/// fixed by its published constants, so a store's folder names are the same
/// on every platform and in every version of modpol.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// A JSON value as canonical text: object keys sorted, no whitespace,
/// numbers as serde_json prints them (integers as integers, floats in the
/// shortest form that reads back to the same bits).
pub fn canonical_json(v: &Value) -> String {
    let mut out = String::new();
    write_canonical(v, &mut out);
    out
}

fn write_canonical(v: &Value, out: &mut String) {
    match v {
        Value::Object(m) => {
            let mut keys: Vec<&String> = m.keys().collect();
            keys.sort();
            out.push('{');
            for (i, k) in keys.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                out.push_str(&Value::String((*k).clone()).to_string());
                out.push(':');
                write_canonical(&m[*k], out);
            }
            out.push('}');
        }
        Value::Array(a) => {
            out.push('[');
            for (i, x) in a.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                write_canonical(x, out);
            }
            out.push(']');
        }
        other => out.push_str(&other.to_string()),
    }
}

/// The hash that names a configuration's folder.
pub fn config_hash(config: &Map<String, Value>) -> u64 {
    fnv1a64(canonical_json(&Value::Object(config.clone())).as_bytes())
}

/// The folder name of a configuration hash: 16 hexadecimal digits.
pub fn hash_name(h: u64) -> String {
    format!("{h:016x}")
}

/// A run's seed: the sweep seed, the configuration's hash and the
/// repetition mixed by SplitMix64, kept to 63 bits so that a script sees it
/// as a non-negative integer.
pub fn run_seed(sweep_seed: u64, config_hash: u64, rep: usize) -> u64 {
    let a = splitmix64(sweep_seed ^ splitmix64(config_hash));
    splitmix64(a ^ splitmix64(rep as u64 ^ 0x5EED_0F2E_9E47)) >> 1
}

// ---------------------------------------------------------- definition ----

/// A sweep's definition: what a store is made of.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepDef {
    /// The sweep's name.
    pub name: String,
    /// Keys whose values are combined as a Cartesian product.
    pub grid: BTreeMap<String, Vec<Value>>,
    /// Keys whose lists (all of one length) are zipped: entry i of each.
    pub list: BTreeMap<String, Vec<Value>>,
    /// Seeds per configuration.
    pub repetitions: usize,
    /// The sweep seed every run's seed derives from.
    pub seed: u64,
}

/// One run of a sweep: a configuration and a repetition.
#[derive(Clone, Debug)]
pub struct Job {
    /// The position in the job list (used only to shard).
    pub index: usize,
    /// The configuration, without `rep`.
    pub config: Map<String, Value>,
    /// Its hash ([`config_hash`]).
    pub hash: u64,
    /// The repetition, 0-based.
    pub rep: usize,
    /// The run's seed ([`run_seed`]).
    pub seed: u64,
}

impl SweepDef {
    /// A definition, checked: a grid key needs at least one value, the lists
    /// need equal lengths, a key may not be in both, and there must be at
    /// least one configuration and one repetition.
    pub fn new(
        name: impl Into<String>,
        grid: BTreeMap<String, Vec<Value>>,
        list: BTreeMap<String, Vec<Value>>,
        repetitions: usize,
        seed: u64,
    ) -> Result<Self> {
        let d = SweepDef {
            name: name.into(),
            grid,
            list,
            repetitions,
            seed,
        };
        d.validate()?;
        Ok(d)
    }

    /// The checks of [`SweepDef::new`] (also run on a definition read from a store).
    pub fn validate(&self) -> Result<()> {
        if self.grid.is_empty() && self.list.is_empty() {
            return Err(Error::invalid(
                "sweep: the sweep has no configurations: give `grid` (a map of key: [values]) or `list` (a map of key: [values] of equal lengths)",
            ));
        }
        if let Some((k, _)) = self.grid.iter().find(|(_, v)| v.is_empty()) {
            return Err(Error::invalid(format!(
                "sweep: grid key `{k}` has no values, so the grid is empty (give it at least one)"
            )));
        }
        let mut lens = self.list.iter().map(|(k, v)| (k, v.len()));
        if let Some((k0, n0)) = lens.next() {
            if n0 == 0 {
                return Err(Error::invalid(format!(
                    "sweep: list key `{k0}` has no values (give it at least one)"
                )));
            }
            if let Some((k, n)) = lens.find(|(_, n)| *n != n0) {
                return Err(Error::invalid(format!(
                    "sweep: the lists must have equal lengths, but `{k0}` has {n0} values and `{k}` has {n}"
                )));
            }
        }
        if let Some(k) = self.grid.keys().find(|k| self.list.contains_key(*k)) {
            return Err(Error::invalid(format!(
                "sweep: key `{k}` is in both `grid` and `list`"
            )));
        }
        if self.grid.contains_key("rep") || self.list.contains_key("rep") {
            return Err(Error::invalid(
                "sweep: `rep` cannot be a configuration key (the closure's configuration gets it: the repetition)",
            ));
        }
        if self.repetitions == 0 {
            return Err(Error::invalid("sweep: `repetitions` must be at least 1"));
        }
        let runs = self
            .config_count()
            .and_then(|c| c.checked_mul(self.repetitions));
        // Every run is a file: a million is already more than a folder
        // tree should hold, and the job list is built in memory.
        if runs.is_none_or(|n| n > 1_000_000) {
            return Err(Error::invalid(
                "sweep: more than 1 000 000 runs (configurations × repetitions); split the sweep",
            ));
        }
        Ok(())
    }

    fn config_count(&self) -> Option<usize> {
        let mut n: usize = 1;
        for v in self.grid.values() {
            n = n.checked_mul(v.len())?;
        }
        if let Some(v) = self.list.values().next() {
            n = n.checked_mul(v.len())?;
        }
        Some(n)
    }

    /// The configurations in order: the grid's product (first key slowest,
    /// keys in sorted order) times the zipped list entries.
    pub fn configs(&self) -> Vec<Map<String, Value>> {
        let mut out = vec![Map::new()];
        for (k, vals) in &self.grid {
            let mut next = Vec::with_capacity(out.len() * vals.len());
            for c in &out {
                for v in vals {
                    let mut c = c.clone();
                    c.insert(k.clone(), v.clone());
                    next.push(c);
                }
            }
            out = next;
        }
        if let Some(n) = self.list.values().next().map(Vec::len) {
            let mut next = Vec::with_capacity(out.len() * n);
            for c in &out {
                for i in 0..n {
                    let mut c = c.clone();
                    for (k, vals) in &self.list {
                        c.insert(k.clone(), vals[i].clone());
                    }
                    next.push(c);
                }
            }
            out = next;
        }
        out
    }

    /// Every run: each configuration with each repetition.
    pub fn jobs(&self) -> Vec<Job> {
        let mut jobs = Vec::new();
        for config in self.configs() {
            let hash = config_hash(&config);
            for rep in 0..self.repetitions {
                jobs.push(Job {
                    index: jobs.len(),
                    seed: run_seed(self.seed, hash, rep),
                    config: config.clone(),
                    hash,
                    rep,
                });
            }
        }
        jobs
    }

    /// The first part in which two definitions differ, named as a key
    /// (`name`, `seed`, `repetitions`, `grid.KEY`, `list.KEY`), with both values.
    pub fn difference(&self, other: &SweepDef) -> Option<(String, String, String)> {
        if self.name != other.name {
            return Some(("name".into(), json_text(&self.name), json_text(&other.name)));
        }
        for (part, a, b) in [
            ("grid", &self.grid, &other.grid),
            ("list", &self.list, &other.list),
        ] {
            let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
            for k in keys {
                let (x, y) = (a.get(k), b.get(k));
                if x != y {
                    let show = |v: Option<&Vec<Value>>| match v {
                        Some(v) => json_text(v),
                        None => "absent".into(),
                    };
                    return Some((format!("{part}.{k}"), show(x), show(y)));
                }
            }
        }
        if self.repetitions != other.repetitions {
            return Some((
                "repetitions".into(),
                self.repetitions.to_string(),
                other.repetitions.to_string(),
            ));
        }
        if self.seed != other.seed {
            return Some(("seed".into(), self.seed.to_string(), other.seed.to_string()));
        }
        None
    }
}

fn json_text<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .map(|v| canonical_json(&v))
        .unwrap_or_else(|_| "?".into())
}

/// A configuration as a short label: `epsilon = 0.5, learner = "reps"`
/// (strings without quotes).
pub fn config_label(config: &Map<String, Value>) -> String {
    let mut keys: Vec<&String> = config.keys().collect();
    keys.sort();
    keys.iter()
        .map(|k| match &config[*k] {
            Value::String(s) => format!("{k} = {s}"),
            v => format!("{k} = {}", canonical_json(v)),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

// --------------------------------------------------------------- shards ----

/// Which part of a job list a process runs: the jobs whose index ≡ `index`
/// (mod `count`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This shard, 0-based.
    pub index: usize,
    /// The number of shards.
    pub count: usize,
}

impl Shard {
    /// Parse `I/N` (0 ≤ I < N), or `auto` with SLURM's array variables of
    /// the process environment.
    pub fn parse(text: &str) -> Result<Shard> {
        if text == "auto" {
            return Shard::from_env(|k| std::env::var(k).ok());
        }
        let bad = || {
            Error::invalid(format!(
                "--shard must be I/N with 0 <= I < N (e.g. 0/4), or auto, got `{text}`"
            ))
        };
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let i: usize = i.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if n == 0 || i >= n {
            return Err(bad());
        }
        Ok(Shard { index: i, count: n })
    }

    /// The shard of a SLURM array task: `SLURM_ARRAY_TASK_ID` minus
    /// `SLURM_ARRAY_TASK_MIN` (0 when unset) of `SLURM_ARRAY_TASK_COUNT`.
    pub fn from_env(var: impl Fn(&str) -> Option<String>) -> Result<Shard> {
        let get = |k: &str| -> Result<Option<usize>> {
            match var(k) {
                None => Ok(None),
                Some(s) => s.trim().parse::<usize>().map(Some).map_err(|_| {
                    Error::invalid(format!("--shard auto: {k} must be a number, got `{s}`"))
                }),
            }
        };
        let (Some(id), Some(count)) = (get("SLURM_ARRAY_TASK_ID")?, get("SLURM_ARRAY_TASK_COUNT")?)
        else {
            return Err(Error::invalid(
                "--shard auto needs SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT (it runs inside a SLURM job array); outside one, give --shard I/N",
            ));
        };
        let min = get("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
        let index = id.checked_sub(min).filter(|i| *i < count).ok_or_else(|| {
            Error::invalid(format!(
                "--shard auto: task {id} of an array starting at {min} with {count} tasks is not one of them (arrays with gaps or steps are not supported; use 0-{})",
                count.saturating_sub(1)
            ))
        })?;
        Ok(Shard { index, count })
    }

    /// Whether the job at `index` is this shard's.
    pub fn includes(&self, index: usize) -> bool {
        index % self.count == self.index
    }
}

mod collect;
mod store;
pub use collect::*;
pub use store::*;

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn grid(pairs: &[(&str, Value)]) -> BTreeMap<String, Vec<Value>> {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.as_array().unwrap().clone()))
            .collect()
    }

    #[test]
    fn fnv_matches_published_vectors() {
        // From the FNV reference test suite.
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x85944171f73967e8);
    }

    #[test]
    fn canonical_json_sorts_keys_and_is_hashed_stably() {
        let a = json!({"b": 1, "a": [0.5, "x"]});
        assert_eq!(canonical_json(&a), r#"{"a":[0.5,"x"],"b":1}"#);
        let mut m = Map::new();
        m.insert("epsilon".into(), json!(0.5));
        // Pinned: a change here would orphan every existing store.
        assert_eq!(
            hash_name(config_hash(&m)),
            hash_name(fnv1a64(br#"{"epsilon":0.5}"#))
        );
        assert_eq!(hash_name(config_hash(&m)).len(), 16);
    }

    #[test]
    fn grid_times_list_and_seeds_independent_of_position() {
        let d = SweepDef::new(
            "s",
            grid(&[("a", json!([1, 2])), ("b", json!(["x", "y", "z"]))]),
            grid(&[("c", json!([10, 20])), ("d", json!([0.1, 0.2]))]),
            3,
            7,
        )
        .unwrap();
        let jobs = d.jobs();
        assert_eq!(jobs.len(), 2 * 3 * 2 * 3);
        assert_eq!(
            jobs[0].config,
            json!({"a":1,"b":"x","c":10,"d":0.1})
                .as_object()
                .unwrap()
                .clone()
        );
        assert_eq!(
            jobs[3].config,
            json!({"a":1,"b":"x","c":20,"d":0.2})
                .as_object()
                .unwrap()
                .clone()
        );
        // A sweep with fewer grid values gives the shared configurations the same seeds.
        let small = SweepDef::new(
            "s",
            grid(&[("a", json!([2])), ("b", json!(["z"]))]),
            grid(&[("c", json!([10, 20])), ("d", json!([0.1, 0.2]))]),
            3,
            7,
        )
        .unwrap();
        for j in small.jobs() {
            let same = jobs
                .iter()
                .find(|k| k.config == j.config && k.rep == j.rep)
                .unwrap();
            assert_eq!(same.seed, j.seed);
            assert_ne!(same.index, j.index);
        }
        let mut seeds: Vec<u64> = jobs.iter().map(|j| j.seed).collect();
        seeds.sort();
        seeds.dedup();
        assert_eq!(seeds.len(), jobs.len());
        assert!(seeds.iter().all(|s| *s < 1 << 63));
    }

    #[test]
    fn bad_definitions_are_refused() {
        let e = SweepDef::new("s", BTreeMap::new(), BTreeMap::new(), 1, 0).unwrap_err();
        assert!(e.to_string().contains("no configurations"), "{e}");
        let e = SweepDef::new("s", grid(&[("a", json!([]))]), BTreeMap::new(), 1, 0).unwrap_err();
        assert!(e.to_string().contains("`a` has no values"), "{e}");
        let e = SweepDef::new(
            "s",
            BTreeMap::new(),
            grid(&[("a", json!([1, 2])), ("b", json!([1]))]),
            1,
            0,
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("`a` has 2 values and `b` has 1"),
            "{e}"
        );
        let e = SweepDef::new("s", grid(&[("a", json!([1]))]), BTreeMap::new(), 0, 0).unwrap_err();
        assert!(e.to_string().contains("repetitions"), "{e}");
    }

    #[test]
    fn shards_parse_and_partition() {
        assert_eq!(Shard::parse("1/3").unwrap(), Shard { index: 1, count: 3 });
        for bad in ["3/2", "0/0", "2/2", "1", "a/b", "-1/2", ""] {
            let e = Shard::parse(bad).unwrap_err().to_string();
            assert!(e.contains("--shard must be I/N"), "{bad}: {e}");
        }
        let env = |id: &'static str, count: &'static str, min: Option<&'static str>| {
            move |k: &str| match k {
                "SLURM_ARRAY_TASK_ID" => Some(id.to_string()),
                "SLURM_ARRAY_TASK_COUNT" => Some(count.to_string()),
                "SLURM_ARRAY_TASK_MIN" => min.map(str::to_string),
                _ => None,
            }
        };
        assert_eq!(
            Shard::from_env(env("2", "4", None)).unwrap(),
            Shard { index: 2, count: 4 }
        );
        assert_eq!(
            Shard::from_env(env("5", "4", Some("3"))).unwrap(),
            Shard { index: 2, count: 4 }
        );
        assert!(Shard::from_env(env("9", "4", Some("3"))).is_err());
        assert!(Shard::from_env(|_| None)
            .unwrap_err()
            .to_string()
            .contains("SLURM_ARRAY_TASK_ID"));
        let s = Shard { index: 1, count: 3 };
        let mine: Vec<usize> = (0..9).filter(|i| s.includes(*i)).collect();
        assert_eq!(mine, vec![1, 4, 7]);
    }

    #[test]
    fn a_store_of_another_sweep_is_refused_by_key() {
        let dir = tempfile::tempdir().unwrap();
        let a = SweepDef::new(
            "s",
            grid(&[("eps", json!([0.5, 1.0]))]),
            BTreeMap::new(),
            2,
            1,
        )
        .unwrap();
        Store::open(dir.path(), &a).unwrap();
        Store::open(dir.path(), &a).unwrap();
        let mut b = a.clone();
        b.grid.insert("eps".into(), vec![json!(0.5), json!(2.0)]);
        let e = Store::open(dir.path(), &b).err().unwrap().to_string();
        assert!(
            e.contains("`grid.eps` is [0.5,1.0] there but [0.5,2.0] here"),
            "{e}"
        );
        let mut c = a.clone();
        c.repetitions = 3;
        let e = Store::open(dir.path(), &c).err().unwrap().to_string();
        assert!(e.contains("`repetitions` is 2 there but 3 here"), "{e}");
    }

    #[test]
    fn rows_sort_numbers_by_value() {
        let mk = |eps: f64, rep: usize| RunRecord {
            sweep: "s".into(),
            config: json!({"eps": eps}).as_object().unwrap().clone(),
            rep,
            seed: 0,
            status: "done".into(),
            error: None,
            final_return: Some(eps),
            curve: None,
            result: Value::Null,
            modpol_version: String::new(),
            script_hash: String::new(),
        };
        let mut v = [mk(10.0, 1), mk(2.0, 0), mk(10.0, 0)];
        let keys = ["eps".to_string()];
        v.sort_by(|a, b| cmp_config(&a.config, &b.config, &keys).then(a.rep.cmp(&b.rep)));
        let order: Vec<(f64, usize)> = v.iter().map(|r| (r.final_return.unwrap(), r.rep)).collect();
        assert_eq!(order, vec![(2.0, 0), (10.0, 0), (10.0, 1)]);
    }
}
