//! The result store's cost: per run, the configuration hash, the skip check
//! (reading the run's file back) and writing the result with its sidecar
//! (two atomic writes, not flushed to disk: see `Store::record`); and
//! `sweep collect` of a store of 10 000 small run files. Goals: under 1 ms
//! per run, under 2 s per collect. Measured with `cargo bench --profile dev
//! --bench sweep` (the I/O dominates; the dev profile reuses the test build).

use criterion::{criterion_group, criterion_main, Criterion};
use modpol::experiment::curve::Curve;
use modpol::experiment::sweep::{
    collect, config_hash, run_seed, Job, RunMeta, RunRecord, Store, SweepDef,
};
use serde_json::{json, Value};
use std::collections::BTreeMap;

fn record(job: &Job) -> RunRecord {
    let x: Vec<f64> = (0..11).map(|i| i as f64 * 100.0).collect();
    let mean: Vec<f64> = x.iter().map(|v| -1.0 / (1.0 + v)).collect();
    RunRecord {
        sweep: "bench".into(),
        config: job.config.clone(),
        rep: job.rep,
        seed: job.seed,
        status: "done".into(),
        error: None,
        final_return: mean.last().copied(),
        curve: Some(Curve::new("c", x.clone(), mean, vec![0.0; x.len()]).unwrap()),
        result: json!({"kind": "run"}),
        modpol_version: "0.1.0".into(),
        script_hash: "0000000000000000".into(),
    }
}

fn meta() -> RunMeta {
    RunMeta {
        wall_time_s: 1.0,
        host: "bench".into(),
        finished_unix: 0.0,
        shard: "0/1".into(),
    }
}

fn def(configs: usize, reps: usize) -> SweepDef {
    let mut grid = BTreeMap::new();
    grid.insert(
        "a".to_string(),
        (0..configs)
            .map(|i| json!(i as f64 * 0.5))
            .collect::<Vec<Value>>(),
    );
    SweepDef::new("bench", grid, BTreeMap::new(), reps, 1).unwrap()
}

fn bench_store(c: &mut Criterion) {
    // On the disk the tests use (not a RAM disk).
    let dir = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).unwrap();
    let d = def(1, 1_000_000);
    let store = Store::open(dir.path(), &d).unwrap();
    let config = d.configs().remove(0);
    let mut rep = 0usize;
    c.bench_function("store_per_run_hash_check_write", |b| {
        b.iter(|| {
            let hash = config_hash(&config);
            let job = Job {
                index: rep,
                seed: run_seed(1, hash, rep),
                config: config.clone(),
                hash,
                rep,
            };
            rep += 1;
            assert!(!store.is_done(&job));
            store.record(&job, &record(&job), &meta()).unwrap();
        })
    });
    let job = Job {
        index: 0,
        seed: run_seed(1, config_hash(&config), 0),
        config: config.clone(),
        hash: config_hash(&config),
        rep: 0,
    };
    c.bench_function("store_skip_check_of_a_done_run", |b| {
        b.iter(|| assert!(store.is_done(&job)))
    });

    let dir = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).unwrap();
    let d = def(100, 100);
    let store = Store::open(dir.path(), &d).unwrap();
    for job in d.jobs() {
        store.record(&job, &record(&job), &meta()).unwrap();
    }
    let mut g = c.benchmark_group("collect");
    g.sample_size(10);
    g.bench_function("collect_10000_runs", |b| {
        b.iter(|| assert_eq!(collect(dir.path()).unwrap(), 10_000))
    });
    g.finish();
}

criterion_group!(benches, bench_store);
criterion_main!(benches);
