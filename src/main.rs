//! The `modpol` command line: run a script, start the REPL, check a script
//! without running it, list the registered functions, inspect or merge a
//! sweep's result store, or submit a sweep as a SLURM job array.
//!
//! Exit status: 0 on success, 1 for a script error (compile or run time,
//! or a sweep run that failed), 2 for a usage error.

use clap::{Parser, Subcommand};
use modpol::script::Limits;
use modpol::{FileAccess, Runtime};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

mod sweep_cli;

#[derive(Parser)]
#[command(
    name = "modpol",
    version,
    about = "Learn modular robot policies from movement primitives, in Rhai scripts"
)]
struct Cli {
    /// Default seed of the runtime's generator (a script's own seed(n) overrides it).
    #[arg(long, global = true, default_value_t = 0)]
    seed: u64,
    /// Hide progress bars.
    #[arg(long, short, global = true)]
    quiet: bool,
    /// Stop a script after this many Rhai operations (default: no limit).
    #[arg(long, global = true, value_name = "N")]
    max_ops: Option<u64>,
    /// Stop a script that runs longer than this many seconds of wall-clock
    /// time (default: no limit; each REPL entry has its own).
    #[arg(long, global = true, value_name = "SECONDS")]
    timeout: Option<f64>,
    /// The deepest nesting of function calls a script may reach.
    #[arg(long, global = true, value_name = "N", default_value_t = 256)]
    max_depth: usize,
    /// Let the script read and write files only under DIR, which must exist
    /// (`run` may also read the script's own folder, for its imports);
    /// every other file access is a script error. Default: any file.
    #[arg(long, global = true, value_name = "DIR")]
    sandbox: Option<PathBuf>,
    /// The most memory one value may take: every vector, matrix, sample set
    /// or picture a script asks for is checked against it before it is
    /// allocated (bytes, or with K, M, G: 256M, 1G). Default: the machine's.
    #[arg(long, global = true, value_name = "SIZE", value_parser = modpol::memory::parse_size)]
    max_memory: Option<u64>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a script; the remaining arguments reach it as the array ARGS.
    Run {
        /// The script file.
        file: PathBuf,
        /// Run only the sweep runs whose index ≡ I (mod N): `I/N`, or `auto`
        /// inside a SLURM job array (SLURM_ARRAY_TASK_ID, _COUNT, _MIN).
        #[arg(long, value_name = "I/N|auto")]
        shard: Option<String>,
        /// Arguments for the script (strings in ARGS).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// A sweep's result store: `status DIR` (done / missing / failed per
    /// configuration) or `collect DIR` (DIR/results.csv and DIR/results.json).
    Sweep {
        #[command(subcommand)]
        action: sweep_cli::SweepAction,
    },
    /// Submit a sweep script as a SLURM job array: each task runs
    /// `modpol run FILE --shard auto -- ARGS`.
    Submit(sweep_cli::SubmitArgs),
    /// Start the interactive prompt.
    Repl,
    /// Compile a script without running it and report every syntax error found,
    /// or else every call to a function that does not exist.
    Check {
        /// The script file.
        file: PathBuf,
    },
    /// Print every registered function with its signature and one line of help.
    Doc {
        /// Only entries whose name, domain or help contains this text.
        filter: Option<String>,
    },
}

/// The stack of the thread that runs scripts. Rhai evaluates, prints and
/// drops nested values recursively; the main thread's 8 MiB overflowed (and
/// aborted the process) at about 20 000 levels of a nested array. The stack
/// is reserved, not committed: untouched pages cost nothing.
const SCRIPT_STACK: usize = 1 << 30;

fn main() -> ExitCode {
    modpol::host::keep_freed_memory();
    let cli = Cli::parse();
    modpol::progress::set_quiet(cli.quiet);
    modpol::host::stop_on_ctrl_c();
    let runner = std::thread::Builder::new()
        .name("modpol".into())
        .stack_size(SCRIPT_STACK)
        .spawn(move || run(cli));
    match runner.map(|t| t.join()) {
        Ok(Ok(code)) => code,
        _ => {
            eprintln!("modpol: the script thread could not start or ended abnormally");
            ExitCode::from(1)
        }
    }
}

/// The runtime limits the command line asks for; `script` is the file
/// `run` runs (its folder is readable in a sandbox).
fn limits(cli: &Cli, script: Option<&std::path::Path>) -> Result<Limits, String> {
    let deadline = match cli.timeout {
        None => None,
        Some(t) if t.is_finite() && t > 0.0 && t < 1e9 => Some(Duration::from_secs_f64(t)),
        Some(t) => {
            return Err(format!(
                "--timeout must be a positive number of seconds, got {t}"
            ))
        }
    };
    if cli.max_depth == 0 {
        return Err("--max-depth must be at least 1".into());
    }
    let files = match &cli.sandbox {
        None => FileAccess::Unrestricted,
        Some(dir) => {
            let own = script.map(|f| match f.parent() {
                Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
                _ => PathBuf::from("."),
            });
            FileAccess::roots(own.as_slice(), &[dir]).map_err(|e| format!("--sandbox: {e}"))?
        }
    };
    Ok(Limits {
        max_operations: cli.max_ops,
        max_call_depth: Some(cli.max_depth),
        deadline,
        files,
        max_memory: cli.max_memory,
        max_expr_depth: None,
    })
}

fn run(cli: Cli) -> ExitCode {
    let script = match &cli.command {
        Command::Run { file, .. } => Some(file.as_path()),
        _ => None,
    };
    let limits = match limits(&cli, script) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("modpol: {e}");
            return ExitCode::from(2);
        }
    };
    match cli.command {
        Command::Run { file, shard, args } => {
            let (shard, args) = match sweep_cli::shard_and_args(shard, args) {
                Ok(x) => x,
                Err(e) => {
                    eprintln!("modpol: {e}");
                    return ExitCode::from(2);
                }
            };
            let mut rt = Runtime::with_limits(limits);
            rt.set_seed(cli.seed);
            rt.set_args(&args);
            rt.set_shard(shard);
            match rt.run_file(&file) {
                Ok(_) if rt.sweep_failures() > 0 => {
                    let n = rt.sweep_failures();
                    eprintln!(
                        "modpol: {n} sweep run{} failed (recorded in the store; `modpol sweep status DIR` lists them)",
                        if n == 1 { "" } else { "s" }
                    );
                    ExitCode::from(1)
                }
                Ok(_) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("{e}");
                    ExitCode::from(1)
                }
            }
        }
        Command::Sweep { action } => sweep_cli::sweep(action),
        Command::Submit(args) => {
            // The tasks run with the options this command was given.
            let flags = sweep_cli::task_flags(cli.seed, cli.max_ops, cli.timeout, cli.max_depth);
            sweep_cli::submit(args, flags)
        }
        Command::Repl => {
            let mut rt = Runtime::with_limits(limits);
            rt.set_seed(cli.seed);
            match modpol::repl::run(&mut rt) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("modpol repl: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Command::Check { file } => {
            let name = file.display().to_string();
            let source = match std::fs::read_to_string(&file) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("{name}: cannot read the script: {e}");
                    return ExitCode::from(1);
                }
            };
            let rt = Runtime::new();
            let errors = rt.check(&source, &name);
            if errors.is_empty() {
                println!("{name}: ok");
                ExitCode::SUCCESS
            } else {
                for e in &errors {
                    eprintln!("{e}");
                }
                eprintln!(
                    "{name}: {} error{}",
                    errors.len(),
                    if errors.len() == 1 { "" } else { "s" }
                );
                ExitCode::from(1)
            }
        }
        Command::Doc { filter } => {
            let rt = Runtime::new();
            let entries = rt.docs().matching(filter.as_deref());
            if entries.is_empty() {
                eprintln!("no function matches \"{}\"", filter.unwrap_or_default());
                return ExitCode::from(1);
            }
            print!("{}", modpol::script::core::Docs::render(&entries));
            ExitCode::SUCCESS
        }
    }
}
