//! The result store: a folder with the definition (`sweep.json`), one file per
//! completed or failed run, and a sidecar per run for what depends on the
//! machine.

use super::*;

// ---------------------------------------------------------------- store ----

/// What a run's file holds. Everything here is a function of the sweep and
/// the script, so equal sweeps write equal files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// The sweep's name.
    pub sweep: String,
    /// The configuration (without `rep`).
    pub config: Map<String, Value>,
    /// The repetition.
    pub rep: usize,
    /// The run's seed.
    pub seed: u64,
    /// "done" or "failed".
    pub status: String,
    /// The error of a failed run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The return at the end (the curve's last mean, or a number the closure returned).
    #[serde(default)]
    pub final_return: Option<f64>,
    /// The learning curve, if the result had one.
    #[serde(default)]
    pub curve: Option<Curve>,
    /// The closure's result as JSON (a run's summary, a map, a number).
    #[serde(default)]
    pub result: Value,
    /// The modpol version that wrote it.
    pub modpol_version: String,
    /// FNV-1a 64 of the script's source, as 16 hex digits.
    pub script_hash: String,
}

/// The machine-dependent facts of a run, kept beside its result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunMeta {
    /// Seconds the closure took.
    pub wall_time_s: f64,
    /// The host that ran it.
    pub host: String,
    /// Seconds since 1970 when it finished.
    pub finished_unix: f64,
    /// The shard that ran it, as I/N.
    pub shard: String,
}

/// The name of this machine (empty if unknown).
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_default()
}

/// A store folder whose definition has been written or checked.
pub struct Store {
    dir: PathBuf,
}

impl Store {
    /// A store folder read as it is (its definition read separately, with
    /// [`read_def`]), for status and collect.
    pub(super) fn existing(dir: &Path) -> Store {
        Store {
            dir: dir.to_path_buf(),
        }
    }

    /// Open the store of `def` in `dir`: create it with its `sweep.json`, or
    /// check that the one there was written by the same definition (else the
    /// error names the first key that differs).
    pub fn open(dir: impl AsRef<Path>, def: &SweepDef) -> Result<Store> {
        let dir = dir.as_ref().to_path_buf();
        let path = dir.join("sweep.json");
        if path.exists() {
            let there = read_def(&dir)?;
            if let Some((key, a, b)) = there.difference(def) {
                return Err(Error::invalid(format!(
                    "sweep: {} holds the store of a different sweep: `{key}` is {a} there but {b} here (use another `out` folder, or delete that one to start again)",
                    dir.display()
                )));
            }
        } else {
            crate::io::save_json(&path, DEF_TAG, def)?;
        }
        Ok(Store { dir })
    }

    /// The store's folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The file of a completed run.
    pub fn run_path(&self, job: &Job) -> PathBuf {
        self.dir
            .join(hash_name(job.hash))
            .join(format!("{}.json", job.rep))
    }

    /// The file of a failed run (removed once it succeeds).
    pub fn failed_path(&self, job: &Job) -> PathBuf {
        self.dir
            .join(hash_name(job.hash))
            .join(format!("{}.failed.json", job.rep))
    }

    /// The sidecar with wall time and host.
    pub fn meta_path(&self, job: &Job) -> PathBuf {
        self.dir
            .join(hash_name(job.hash))
            .join(format!("{}.meta.json", job.rep))
    }

    /// Whether the job has a complete result: its file reads back as a
    /// completed run of this configuration, repetition and seed. Files are
    /// written atomically, so a run interrupted while writing leaves only a
    /// hidden temporary file; a file that does not read back (written by
    /// something else, or damaged) does not count and is computed again.
    pub fn is_done(&self, job: &Job) -> bool {
        match crate::io::load_json::<RunRecord>(self.run_path(job), RUN_TAG) {
            Ok(r) => {
                r.status == "done"
                    && r.rep == job.rep
                    && r.seed == job.seed
                    && r.config == job.config
            }
            Err(_) => false,
        }
    }

    /// Record a run's outcome: a completed run goes to `<rep>.json` (and a
    /// failure file of an earlier attempt is removed), a failed one to
    /// `<rep>.failed.json`; the sidecar is written first, so a result file
    /// always has one.
    pub fn record(&self, job: &Job, rec: &RunRecord, meta: &RunMeta) -> Result<()> {
        save_unflushed(&self.meta_path(job), "SweepRunMeta", meta)?;
        if rec.status == "done" {
            save_unflushed(&self.run_path(job), RUN_TAG, rec)?;
            let f = self.failed_path(job);
            if f.exists() {
                std::fs::remove_file(&f).map_err(|e| Error::io(&f, e))?;
            }
        } else {
            save_unflushed(&self.failed_path(job), RUN_TAG, rec)?;
        }
        Ok(())
    }
}

/// A run's file in the envelope of `save`, written atomically but not
/// flushed to disk: a kill leaves the old state or the new file, never a
/// part, and a file damaged by a power loss fails [`Store::is_done`]'s
/// read-back and is computed again, so the flush (5 ms per run on this
/// machine's disk, the store's whole budget) buys nothing here.
fn save_unflushed<T: Serialize>(path: &Path, tag: &str, value: &T) -> Result<()> {
    let data = serde_json::to_value(value)
        .map_err(|e| Error::invalid(format!("cannot serialise {tag}: {e}")))?;
    let env = crate::io::Envelope {
        tag: tag.to_string(),
        version: crate::io::FORMAT_VERSION,
        data,
    };
    let text = serde_json::to_string_pretty(&env)
        .map_err(|e| Error::invalid(format!("cannot serialise {tag}: {e}")))?;
    crate::io::write_atomic_unflushed(path, text.as_bytes())
}

/// Read a store's definition.
pub fn read_def(dir: &Path) -> Result<SweepDef> {
    let path = dir.join("sweep.json");
    if !path.exists() {
        return Err(Error::invalid(format!(
            "{} is not a sweep store (it has no sweep.json)",
            dir.display()
        )));
    }
    let def: SweepDef = crate::io::load_json(&path, DEF_TAG)?;
    def.validate()?;
    Ok(def)
}
