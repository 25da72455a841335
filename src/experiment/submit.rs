//! `modpol submit`: a sweep script as a SLURM job array. The sbatch script
//! runs `modpol run FILE --shard auto -- ARGS` in every task with the
//! absolute path of the binary that wrote it, so every task runs the same
//! modpol; completed runs are skipped, so submitting again reruns only what
//! is missing or failed.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// What `modpol submit` was asked for.
#[derive(Clone, Debug)]
pub struct SubmitOptions {
    /// The script (made absolute).
    pub file: PathBuf,
    /// The script's arguments.
    pub args: Vec<String>,
    /// The number of array tasks.
    pub array: usize,
    /// `--cpus-per-task`.
    pub cpus: Option<usize>,
    /// `--mem` (SLURM's syntax, e.g. 4G).
    pub mem: Option<String>,
    /// `--time` (SLURM's syntax, e.g. 1:00:00).
    pub time: Option<String>,
    /// `--partition`.
    pub partition: Option<String>,
    /// The folder of the per-task logs.
    pub logs: PathBuf,
    /// The job's name.
    pub job_name: String,
    /// The modpol binary the tasks run.
    pub binary: PathBuf,
    /// The folder the tasks start in (relative paths of the script resolve there).
    pub workdir: PathBuf,
    /// Options of `modpol` itself for every task (`--seed=3`, `--timeout=60`).
    pub flags: Vec<String>,
}

/// Quote a word for bash: left alone when it is made of safe characters,
/// else in single quotes.
pub fn shell_quote(s: &str) -> String {
    let safe = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+%@".contains(c));
    if safe {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// A value for an `#SBATCH` line: one word without spaces or quotes.
fn sbatch_value(key: &str, v: &str) -> Result<String> {
    if v.is_empty()
        || v.chars()
            .any(|c| c.is_whitespace() || c == '"' || c == '\'' || c == '#')
    {
        return Err(Error::invalid(format!(
            "submit: --{key} must be one word without spaces or quotes, got `{v}`"
        )));
    }
    Ok(v.to_string())
}

/// The folder for the tasks' logs when none is given: `DIR/logs` for the
/// script's `--out=DIR` (or `--out DIR`) argument, the convention of
/// modpol's scripts, so the logs sit next to the results; else `slurm-logs`.
pub fn default_logs(args: &[String]) -> PathBuf {
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if let Some(d) = a.strip_prefix("--out=") {
            return Path::new(d).join("logs");
        }
        if a == "--out" {
            if let Some(d) = it.next() {
                return Path::new(d).join("logs");
            }
        }
    }
    PathBuf::from("slurm-logs")
}

/// The sbatch script.
pub fn sbatch_script(o: &SubmitOptions) -> Result<String> {
    if o.array == 0 || o.array > 100_000 {
        return Err(Error::invalid(format!(
            "submit: --array must be between 1 and 100000 tasks, got {}",
            o.array
        )));
    }
    let mut s = String::from("#!/bin/bash\n");
    s.push_str(&format!(
        "#SBATCH --job-name={}\n",
        sbatch_value("job-name", &o.job_name)?
    ));
    s.push_str(&format!("#SBATCH --array=0-{}\n", o.array - 1));
    if let Some(c) = o.cpus {
        if c == 0 {
            return Err(Error::invalid("submit: --cpus must be at least 1"));
        }
        s.push_str(&format!("#SBATCH --cpus-per-task={c}\n"));
    }
    if let Some(m) = &o.mem {
        s.push_str(&format!("#SBATCH --mem={}\n", sbatch_value("mem", m)?));
    }
    if let Some(t) = &o.time {
        s.push_str(&format!("#SBATCH --time={}\n", sbatch_value("time", t)?));
    }
    if let Some(p) = &o.partition {
        s.push_str(&format!(
            "#SBATCH --partition={}\n",
            sbatch_value("partition", p)?
        ));
    }
    let logs = o.logs.display().to_string();
    let logs = sbatch_value("logs (a folder)", &logs)?;
    // %A is the array's job id, %a the task's index.
    s.push_str(&format!("#SBATCH --output={logs}/%A_%a.out\n"));
    s.push_str(&format!("#SBATCH --error={logs}/%A_%a.err\n"));
    s.push_str("set -eu\n");
    s.push_str(&format!(
        "cd {}\n",
        shell_quote(&o.workdir.display().to_string())
    ));
    let mut cmd = vec![
        "exec".to_string(),
        shell_quote(&o.binary.display().to_string()),
        "--quiet".into(),
    ];
    cmd.extend(o.flags.iter().map(|f| shell_quote(f)));
    cmd.extend([
        "run".into(),
        shell_quote(&o.file.display().to_string()),
        "--shard".into(),
        "auto".into(),
    ]);
    if !o.args.is_empty() {
        cmd.push("--".into());
        cmd.extend(o.args.iter().map(|a| shell_quote(a)));
    }
    s.push_str(&cmd.join(" "));
    s.push('\n');
    Ok(s)
}

/// Write the sbatch script into the logs folder and submit it with
/// `sbatch --parsable`; returns the job id.
pub fn submit(o: &SubmitOptions) -> Result<String> {
    let script = sbatch_script(o)?;
    std::fs::create_dir_all(&o.logs).map_err(|e| Error::io(&o.logs, e))?;
    let path = o.logs.join(format!("{}.sbatch", o.job_name));
    crate::io::write_atomic(&path, script.as_bytes())?;
    let out = std::process::Command::new("sbatch")
        .arg("--parsable")
        .arg(&path)
        .current_dir(&o.workdir)
        .output()
        .map_err(|e| {
            Error::invalid(format!(
                "submit: cannot run sbatch ({e}); is SLURM installed on this machine? `--dry-run` prints the script"
            ))
        })?;
    if !out.status.success() {
        return Err(Error::invalid(format!(
            "submit: sbatch refused the job: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    // --parsable prints `jobid` or `jobid;cluster`.
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() {
        return Err(Error::invalid("submit: sbatch printed no job id"));
    }
    Ok(id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoting_and_default_logs() {
        assert_eq!(shell_quote("--out=results/x"), "--out=results/x");
        assert_eq!(shell_quote("a b"), "'a b'");
        assert_eq!(shell_quote("it's"), "'it'\\''s'");
        assert_eq!(shell_quote(""), "''");
        assert_eq!(
            default_logs(&["--quick".into(), "--out=r/s".into()]),
            PathBuf::from("r/s/logs")
        );
        assert_eq!(default_logs(&[]), PathBuf::from("slurm-logs"));
    }
}
