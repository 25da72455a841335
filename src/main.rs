//! The `modpol` command line: run a script, start the REPL, check a script
//! without running it, or list the registered functions.
//!
//! Exit status: 0 on success, 1 for a script error (compile or run time),
//! 2 for a usage error.

use clap::{Parser, Subcommand};
use modpol::Runtime;
use std::path::PathBuf;
use std::process::ExitCode;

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
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a script; the remaining arguments reach it as the array ARGS.
    Run {
        /// The script file.
        file: PathBuf,
        /// Arguments for the script (strings in ARGS).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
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

fn main() -> ExitCode {
    modpol::host::keep_freed_memory();
    let cli = Cli::parse();
    modpol::progress::set_quiet(cli.quiet);
    match cli.command {
        Command::Run { file, args } => {
            let mut rt = Runtime::new();
            rt.set_seed(cli.seed);
            rt.set_args(&args);
            match rt.run_file(&file) {
                Ok(_) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("{e}");
                    ExitCode::from(1)
                }
            }
        }
        Command::Repl => {
            let mut rt = Runtime::new();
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
