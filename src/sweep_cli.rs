//! The command line's sweep commands (`run --shard`, `sweep status|collect`,
//! `submit`), kept out of `main.rs` so that it only parses and dispatches.

use clap::{Args, Subcommand};
use modpol::experiment::submit::{default_logs, sbatch_script, submit as sbatch, SubmitOptions};
use modpol::experiment::sweep::{self, Shard};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `modpol sweep ...`.
#[derive(Subcommand)]
pub enum SweepAction {
    /// Print done / missing / failed per configuration (exit 1 unless all are done).
    Status {
        /// The store's folder (the sweep's `out`).
        dir: PathBuf,
    },
    /// Merge the store into DIR/results.csv and DIR/results.json.
    Collect {
        /// The store's folder (the sweep's `out`).
        dir: PathBuf,
    },
}

/// `modpol submit`'s options.
#[derive(Args)]
pub struct SubmitArgs {
    /// The script file.
    file: PathBuf,
    /// The number of array tasks.
    #[arg(long, value_name = "N")]
    array: usize,
    /// CPUs per task.
    #[arg(long, value_name = "C")]
    cpus: Option<usize>,
    /// Memory per task (SLURM's syntax, e.g. 4G).
    #[arg(long, value_name = "M")]
    mem: Option<String>,
    /// Time limit per task (SLURM's syntax, e.g. 2:00:00).
    #[arg(long, value_name = "T")]
    time: Option<String>,
    /// The partition.
    #[arg(long, value_name = "P")]
    partition: Option<String>,
    /// The folder of the per-task logs (default: DIR/logs for a script
    /// argument --out=DIR, else slurm-logs).
    #[arg(long, value_name = "DIR")]
    logs: Option<PathBuf>,
    /// Print the sbatch script instead of submitting it.
    #[arg(long)]
    dry_run: bool,
    /// Arguments for the script, after `--`.
    #[arg(last = true)]
    args: Vec<String>,
}

/// `modpol sweep status|collect DIR`.
pub fn sweep(action: SweepAction) -> ExitCode {
    match action {
        SweepAction::Status { dir } => status(&dir),
        SweepAction::Collect { dir } => collect(&dir),
    }
}

/// The shard of `modpol run` and the script's arguments. Clap hands every
/// word after FILE to the script, so `--shard I/N` (or `--shard=I/N`) given
/// there is taken out of them, up to a `--`; after `--` every word is the
/// script's.
pub fn shard_and_args(
    shard: Option<String>,
    args: Vec<String>,
) -> Result<(Option<Shard>, Vec<String>), String> {
    let mut shard = shard;
    let mut rest = Vec::with_capacity(args.len());
    let mut it = args.into_iter();
    while let Some(a) = it.next() {
        if a == "--" {
            rest.extend(it.by_ref());
            break;
        }
        let value = if a == "--shard" {
            Some(it.next().ok_or("--shard needs a value: I/N or auto")?)
        } else {
            a.strip_prefix("--shard=").map(str::to_string)
        };
        match value {
            Some(v) if shard.is_some() => {
                return Err(format!("--shard given twice (the second is `{v}`)"))
            }
            Some(v) => shard = Some(v),
            None => rest.push(a),
        }
    }
    let shard = shard
        .map(|s| Shard::parse(&s).map_err(|e| e.to_string()))
        .transpose()?;
    Ok((shard, rest))
}

/// `modpol sweep status DIR`.
fn status(dir: &Path) -> ExitCode {
    match sweep::status_text(dir) {
        Ok((text, complete)) => {
            print!("{text}");
            if complete {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
        Err(e) => {
            eprintln!("modpol sweep status: {e}");
            ExitCode::from(1)
        }
    }
}

/// `modpol sweep collect DIR`.
fn collect(dir: &Path) -> ExitCode {
    match sweep::collect(dir) {
        Ok(n) => {
            println!(
                "{n} runs written to {} and {}",
                dir.join("results.csv").display(),
                dir.join("results.json").display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("modpol sweep collect: {e}");
            ExitCode::from(1)
        }
    }
}

fn absolute(p: &Path) -> std::io::Result<PathBuf> {
    std::path::absolute(p)
}

/// The global options every task must run with, as flags: those that
/// differ from their defaults.
pub fn task_flags(
    seed: u64,
    max_ops: Option<u64>,
    timeout: Option<f64>,
    max_depth: usize,
) -> Vec<String> {
    let mut f = Vec::new();
    if seed != 0 {
        f.push(format!("--seed={seed}"));
    }
    if let Some(n) = max_ops {
        f.push(format!("--max-ops={n}"));
    }
    if let Some(t) = timeout {
        f.push(format!("--timeout={t}"));
    }
    if max_depth != 256 {
        f.push(format!("--max-depth={max_depth}"));
    }
    f
}

/// `modpol submit`.
pub fn submit(a: SubmitArgs, flags: Vec<String>) -> ExitCode {
    let SubmitArgs {
        file,
        array,
        cpus,
        mem,
        time,
        partition,
        logs,
        dry_run,
        args,
    } = a;
    let run = || -> Result<String, String> {
        if !file.is_file() {
            return Err(format!("{}: no such script", file.display()));
        }
        let binary = std::env::current_exe()
            .map_err(|e| format!("cannot find this modpol binary's path: {e}"))?;
        let workdir = std::env::current_dir().map_err(|e| e.to_string())?;
        let logs = logs.unwrap_or_else(|| default_logs(&args));
        let job_name = format!(
            "modpol-{}",
            file.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
                .replace(
                    |c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '-'),
                    "_"
                )
        );
        let o = SubmitOptions {
            file: absolute(&file).map_err(|e| e.to_string())?,
            args,
            array,
            cpus,
            mem,
            time,
            partition,
            logs: absolute(&logs).map_err(|e| e.to_string())?,
            job_name,
            binary,
            workdir,
            flags,
        };
        if dry_run {
            return sbatch_script(&o).map_err(|e| e.to_string());
        }
        let id = sbatch(&o).map_err(|e| e.to_string())?;
        Ok(format!(
            "submitted job array {id} ({array} tasks); logs in {}\n",
            o.logs.display()
        ))
    };
    match run() {
        Ok(text) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("modpol submit: {e}");
            ExitCode::from(1)
        }
    }
}
