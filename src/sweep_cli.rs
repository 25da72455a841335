//! The command line's sweep commands (`run --shard`, `sweep status|collect`,
//! `submit`), kept out of `main.rs` so that it only parses and dispatches.

use modpol::experiment::submit::{default_logs, sbatch_script, submit as sbatch, SubmitOptions};
use modpol::experiment::sweep::{self, Shard};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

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
pub fn status(dir: &Path) -> ExitCode {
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
pub fn collect(dir: &Path) -> ExitCode {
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

/// `modpol submit`.
#[allow(clippy::too_many_arguments)] // the command's options, one by one
pub fn submit(
    file: PathBuf,
    args: Vec<String>,
    array: usize,
    cpus: Option<usize>,
    mem: Option<String>,
    time: Option<String>,
    partition: Option<String>,
    logs: Option<PathBuf>,
    dry_run: bool,
) -> ExitCode {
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
