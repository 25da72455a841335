//! The Rhai layer: thin adapters from script values to the Rust layers below,
//! argument checks and error text. [`Runtime`] builds the configured engine
//! (every domain registered, the stdlib modules, imports resolved relative to the
//! script's folder), runs files and strings, and enforces a host's limits.
//!
//! One file per API area: `linalg.rs` (Vector, Matrix), `io.rs` (save, load,
//! seeds), `plot.rs` (curves), `dmp.rs`, `promp.rs`, `robot.rs`, `learn.rs`,
//! `tasks.rs`, `sweep.rs`; `core.rs` holds the conventions they share, and
//! `registrar_ext.rs` the registration helpers beyond plain functions.

mod check;
pub mod core;
pub mod dmp;
pub mod gp;
mod imports;
pub mod io;
pub mod kinds;
pub mod learn;
pub mod linalg;
pub mod numbers;
pub mod plot;
mod printing;
pub mod promp;
pub mod registrar_ext;
pub mod robot;
pub mod sequence;
pub mod sweep;
pub mod tasks;
pub mod trajectory;

use self::core::{Docs, Registrar, Saveables, ScriptEnv};
use crate::sandbox::FileAccess;
use rhai::module_resolvers::{ModuleResolversCollection, StaticModuleResolver};
use rhai::{Dynamic, Engine, EvalAltResult, Module, ParseError, Position, Scope, AST};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Duration, Instant};

/// The Rhai modules of `stdlib/`, compiled into the binary: (import name, source).
pub const STDLIB: &[(&str, &str)] = &[("stats", include_str!("../../stdlib/stats.rhai"))];

/// Limits a host puts on the scripts it runs (sandboxing untrusted code).
/// The default is no limit at all, which is what `modpol run` does without
/// options; README's "Running untrusted scripts" says what each one covers.
#[derive(Clone, Debug, Default)]
pub struct Limits {
    /// Abort after this many Rhai operations.
    pub max_operations: Option<u64>,
    /// Maximum depth of nested function calls.
    pub max_call_depth: Option<usize>,
    /// Abort a run that takes longer than this (wall clock).
    pub deadline: Option<Duration>,
    /// Which files scripts may read and write (default: any).
    pub files: FileAccess,
    /// The most memory, in bytes, that one value may take: every size a
    /// script chooses (a vector, matrix, trajectory set, sample batch,
    /// picture, learning run) is checked against it before it is allocated,
    /// and Rhai's own arrays, strings and maps are bounded by it too. It
    /// bounds each request, not the sum of the values a script keeps.
    pub max_memory: Option<u64>,
    /// Maximum nesting of expressions in the parsed script (default 256).
    pub max_expr_depth: Option<usize>,
}

/// Rhai's size limits from a memory budget: a string of `budget` bytes, an
/// array of as many values (16 bytes each) as fit in it, a map of as many
/// entries (a value, a key and the tree's node, about 64 bytes). Rhai counts
/// nested arrays and maps together, and reads 0 as "no limit", hence the
/// floor of 1.
fn rhai_sizes(budget: u64) -> (usize, usize, usize) {
    let cap = |n: u64| usize::try_from(n.max(1)).unwrap_or(usize::MAX);
    let value = std::mem::size_of::<Dynamic>() as u64;
    (cap(budget), cap(budget / value), cap(budget / 64))
}

/// Where an error arose: compiling the script or running it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// A syntax error, found before anything ran.
    Compile,
    /// An error while the script ran.
    Runtime,
}

/// A script error rendered for people: `FILE:LINE:COL: message`, followed by
/// the call chain when it arose inside a function or an imported module.
#[derive(Clone, Debug)]
pub struct ScriptError {
    /// Compile or run time.
    pub kind: ErrorKind,
    /// The rendered message (possibly several lines).
    pub message: String,
    /// The 1-based line of the innermost position, if known.
    pub line: Option<usize>,
}

impl std::fmt::Display for ScriptError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ScriptError {}

/// The embeddable modpol runtime: a configured engine, a persistent scope and
/// the shared seeded generator.
pub struct Runtime {
    engine: Engine,
    scope: Scope<'static>,
    docs: Arc<Docs>,
    saveables: Arc<RwLock<Saveables>>,
    env: ScriptEnv,
    stdlib: Arc<StaticModuleResolver>,
    deadline: Arc<Mutex<Option<Instant>>>,
    limits: Limits,
    /// Functions defined by earlier `eval` calls (the REPL keeps them).
    defined: AST,
}

impl Runtime {
    /// A runtime with every domain registered, seeded with 0, without limits.
    pub fn new() -> Self {
        Self::with_limits(Limits::default())
    }

    /// A runtime with the given limits.
    pub fn with_limits(limits: Limits) -> Self {
        self::core::install_panic_hook();
        let env = ScriptEnv::with_files(0, limits.files.clone());
        let mut engine = Engine::new();
        let mut docs = Docs::default();
        let mut saveables = Saveables::default();
        {
            let mut r = Registrar::new(&mut engine, &mut docs, &mut saveables, env.clone());
            register_all(&mut r);
        }
        let saveables = Arc::new(RwLock::new(saveables));
        {
            let mut none = Saveables::default();
            let mut r = Registrar::new(&mut engine, &mut docs, &mut none, env.clone());
            io::register_save_load(&mut r, saveables.clone());
        }
        let depth = limits.max_expr_depth.unwrap_or(256);
        engine.set_max_expr_depths(depth, depth);
        if let Some(n) = limits.max_operations {
            engine.set_max_operations(n);
        }
        if let Some(n) = limits.max_call_depth {
            engine.set_max_call_levels(n);
        }
        let deadline: Arc<Mutex<Option<Instant>>> = Arc::new(Mutex::new(None));
        // Between operations: a stop request (Ctrl-C, see host::stop_on_ctrl_c)
        // ends the script; the deadline is read every 256 operations (a clock
        // read per operation would cost more than the operation). Installed
        // only when needed: it is a call per operation.
        let due = deadline.clone();
        let has_deadline = limits.deadline.is_some();
        if has_deadline || crate::host::interruptible() {
            engine.on_progress(move |ops| {
                if crate::host::interrupted() {
                    return Some(Dynamic::from("interrupted (Ctrl-C)".to_string()));
                }
                if has_deadline && ops % 256 == 0 {
                    let due = *due.lock().unwrap_or_else(|p| p.into_inner());
                    if due.is_some_and(|t| Instant::now() > t) {
                        return Some(Dynamic::from(
                            "the script ran past its wall-clock deadline".to_string(),
                        ));
                    }
                }
                None
            });
        }
        // The stdlib modules are compiled once with the configured engine.
        let mut stdlib = StaticModuleResolver::new();
        for (name, src) in STDLIB {
            let mut ast = engine
                .compile(*src)
                .unwrap_or_else(|e| panic!("stdlib module {name} does not compile: {e}"));
            ast.set_source(format!("stdlib/{name}.rhai"));
            let module = Module::eval_ast_as_new(Scope::new(), &ast, &engine)
                .unwrap_or_else(|e| panic!("stdlib module {name} fails to load: {e}"));
            stdlib.insert(*name, module);
        }
        // Set after the stdlib is loaded, so that a tiny budget refuses the
        // script's values, not the stdlib's own.
        if let Some(b) = limits.max_memory {
            let (string, array, map) = rhai_sizes(b);
            engine.set_max_string_size(string);
            engine.set_max_array_size(array);
            engine.set_max_map_size(map);
        }
        let mut rt = Runtime {
            engine,
            scope: Scope::new(),
            docs: Arc::new(docs),
            saveables,
            env,
            stdlib: Arc::new(stdlib),
            deadline,
            limits,
            defined: AST::empty(),
        };
        rt.set_import_base(Path::new("."));
        rt.scope.push("ARGS", rhai::Array::new());
        rt
    }

    /// Resolve `import "name"` first against the stdlib, then as a file relative to `dir`.
    fn set_import_base(&mut self, dir: &Path) {
        let mut resolvers = ModuleResolversCollection::new();
        resolvers.push((*self.stdlib).clone());
        resolvers.push(imports::CycleCheckedFiles::new(dir, self.env.clone()));
        self.engine.set_module_resolver(resolvers);
    }

    /// The configured engine.
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// Keep the module `import "path" as alias` resolves available as
    /// `alias::...` in later calls (Rhai drops a script's imports when it
    /// ends; the REPL keeps them from one entry to the next).
    pub fn keep_import(&mut self, path: &str, alias: &str) -> Result<(), ScriptError> {
        let module = crate::memory::with_budget(self.limits.max_memory, || {
            self.engine
                .module_resolver()
                .resolve(&self.engine, None, path, Position::NONE)
        })
        .map_err(|e| self.with_size_note(&e, runtime_error(&e, "<import>")))?;
        self.engine.register_static_module(alias, module);
        Ok(())
    }

    /// The configured engine, to register more functions.
    pub fn engine_mut(&mut self) -> &mut Engine {
        &mut self.engine
    }

    /// The persistent scope: variables survive between `eval` calls.
    pub fn scope(&self) -> &Scope<'static> {
        &self.scope
    }

    /// The persistent scope, to push values in or read results back.
    pub fn scope_mut(&mut self) -> &mut Scope<'static> {
        &mut self.scope
    }

    /// The documentation of every registered function.
    pub fn docs(&self) -> &Docs {
        &self.docs
    }

    /// Add a host program's own functions, types, policy kinds, learners and
    /// tasks, registered and documented the way modpol's own domains are:
    /// `f` gets the runtime's [`Registrar`], whose `func` registers a function
    /// with its `modpol doc` line, `policy_kind` makes a Rust [`crate::policy::Policy`]
    /// a script type that `learn`, checkpoints and `save`/`load` accept,
    /// `task_type` does the same for a [`crate::task::Task`], and a learner
    /// is a function returning [`learn::LearnerValue`]. See
    /// `examples/embed_learner/`.
    pub fn extend(&mut self, f: impl FnOnce(&mut Registrar)) {
        let docs = Arc::make_mut(&mut self.docs);
        let mut saveables = self.saveables.write().unwrap_or_else(|p| p.into_inner());
        let mut r = Registrar::new(&mut self.engine, docs, &mut saveables, self.env.clone());
        r.domain("host");
        f(&mut r);
    }

    /// The limits this runtime enforces.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// Seed the runtime generator (what `--seed N` does; `seed(n)` in a script overrides it).
    pub fn set_seed(&mut self, seed: u64) {
        self.env.reseed(seed);
    }

    /// Run only one shard of every sweep's job list (`--shard I/N`); None runs all.
    pub fn set_shard(&mut self, shard: Option<crate::experiment::sweep::Shard>) {
        self.env.with_sweep(|s| s.shard = shard);
    }

    /// How many sweep runs failed so far (each was recorded in its store and
    /// did not stop the others); `modpol run` exits non-zero when any did.
    pub fn sweep_failures(&self) -> usize {
        self.env.with_sweep(|s| s.failed)
    }

    /// Set the `ARGS` array the script sees.
    pub fn set_args(&mut self, args: &[String]) {
        let arr: rhai::Array = args.iter().map(|a| Dynamic::from(a.clone())).collect();
        self.scope.set_value("ARGS", arr);
    }

    /// Compile a script without running it and return every syntax error found,
    /// or, if it has none, every call to a function that does not exist.
    ///
    /// Rhai stops at the first syntax error, so after each one the offending line
    /// is blanked and the file compiled again, as long as that moves forward.
    pub fn check(&self, source: &str, name: &str) -> Vec<ScriptError> {
        let mut errors = Vec::new();
        let mut lines: Vec<String> = source.lines().map(|l| l.to_string()).collect();
        let mut last_line = 0usize;
        for _ in 0..50 {
            match self.engine.compile(lines.join("\n")) {
                Ok(ast) => {
                    // Calls are looked up only in a file that parses whole:
                    // with lines blanked out, a missing name may be a
                    // definition that was on one of them.
                    if errors.is_empty() {
                        errors = check::unknown_calls(&self.engine, &self.scope, &ast, name);
                    }
                    break;
                }
                Err(e) => {
                    let line = e.position().line().unwrap_or(0);
                    if line == 0 || (line <= last_line && !errors.is_empty()) {
                        if errors.is_empty() {
                            errors.push(parse_error(&e, name));
                        }
                        break;
                    }
                    errors.push(parse_error(&e, name));
                    last_line = line;
                    if line > lines.len() {
                        break;
                    }
                    lines[line - 1] = String::new();
                }
            }
        }
        errors
    }

    /// Compile `source` (named `name` in messages).
    pub fn compile(&self, source: &str, name: &str) -> Result<AST, ScriptError> {
        let mut ast = self
            .engine
            .compile_with_scope(&self.scope, source)
            .map_err(|e| parse_error(&e, name))?;
        ast.set_source(name.to_string());
        Ok(ast)
    }

    /// Run a script file; imports resolve relative to its folder.
    pub fn run_file(&mut self, path: &Path) -> Result<Dynamic, ScriptError> {
        let name = path.display().to_string();
        let source = std::fs::read_to_string(path).map_err(|e| ScriptError {
            kind: ErrorKind::Runtime,
            message: format!("{name}: cannot read the script: {e}"),
            line: None,
        })?;
        let dir = path
            .parent()
            .map(|p| {
                if p.as_os_str().is_empty() {
                    PathBuf::from(".")
                } else {
                    p.to_path_buf()
                }
            })
            .unwrap_or_else(|| PathBuf::from("."));
        self.set_import_base(&dir);
        self.run_source(&source, &name)
    }

    /// Run a string as a script named `name`. Variables and functions persist
    /// into later calls (this is what the REPL uses).
    pub fn run_source(&mut self, source: &str, name: &str) -> Result<Dynamic, ScriptError> {
        let ast = self.compile(source, name)?;
        let hash = crate::experiment::sweep::fnv1a64(source.as_bytes());
        self.env.with_sweep(|s| s.script_hash = hash);
        let merged = self.defined.merge(&ast);
        self.env.set_current_ast(Arc::new(merged.clone()));
        let due = self.limits.deadline.map(|d| Instant::now() + d);
        if due.is_some() {
            *self.deadline.lock().unwrap_or_else(|p| p.into_inner()) = due;
        }
        // A panic that escaped a binding's own guard is still caught here
        // (silently, with its Rust location) and reported as a modpol bug.
        // The memory budget holds on this thread for the whole evaluation;
        // parallel code hands it on to its workers (see memory::with_budget).
        let budget = self.limits.max_memory;
        // So is the deadline, for the native loops that poll it.
        let out = crate::host::with_deadline(due, || {
            crate::memory::with_budget(budget, || {
                self::core::guard(|| {
                    self.engine
                        .eval_ast_with_scope::<Dynamic>(&mut self.scope, &merged)
                })
            })
        });
        // Keep only the function definitions for later entries.
        self.defined = merged.clone_functions_only();
        out.map_err(|e| self.with_size_note(&e, runtime_error(&e, name)))
    }

    /// Rhai's size errors ("Length of string too large") say nothing of the
    /// limit: add the budget they come from.
    fn with_size_note(&self, e: &EvalAltResult, mut err: ScriptError) -> ScriptError {
        let mut cur = e;
        while let EvalAltResult::ErrorInFunctionCall(.., inner, _)
        | EvalAltResult::ErrorInModule(_, inner, _) = cur
        {
            cur = inner;
        }
        if let (EvalAltResult::ErrorDataTooLarge(..), Some(b)) = (cur, self.limits.max_memory) {
            let (string, array, map) = rhai_sizes(b);
            let note = format!(
                " (the memory budget of {} allows strings of {string} bytes, arrays of {array} values, maps of {map} entries)",
                crate::memory::human(b as f64)
            );
            // The note goes after the first line, before the call chain.
            let at = err.message.find('\n').unwrap_or(err.message.len());
            err.message.insert_str(at, &note);
        }
        err
    }

    /// Evaluate an expression or statements, as `run_source` with the name `<eval>`.
    pub fn eval(&mut self, source: &str) -> Result<Dynamic, ScriptError> {
        self.run_source(source, "<eval>")
    }

    /// A value as `print` shows it (its registered `to_string`, if any).
    pub fn display(&self, v: &Dynamic) -> String {
        let f = rhai::FnPtr::new("to_string");
        if let Ok(f) = f {
            let shown = crate::memory::with_budget(self.limits.max_memory, || {
                f.call::<String>(&self.engine, &self.defined, (v.clone(),))
            });
            if let Ok(s) = shown {
                return s;
            }
        }
        v.to_string()
    }

    /// The script-facing name of a value's type ("Vector", "ProMP", "int").
    pub fn type_name(&self, v: &Dynamic) -> String {
        match self.engine.map_type_name(v.type_name()) {
            "i64" => "int".into(),
            "f64" => "float".into(),
            "bool" => "bool".into(),
            "char" => "char".into(),
            n if n.ends_with("ImmutableString") || n == "string" => "string".into(),
            n if n.ends_with("Array") || n == "array" => "array".into(),
            n if n.ends_with("Map") || n == "map" => "map".into(),
            n => n.rsplit("::").next().unwrap_or(n).to_string(),
        }
    }
}

impl Default for Runtime {
    fn default() -> Self {
        Self::new()
    }
}

/// Register every domain, in the order `modpol doc` lists them.
fn register_all(r: &mut Registrar) {
    numbers::register(r);
    printing::register(r);
    linalg::register(r);
    io::register(r);
    plot::register(r);
    trajectory::register(r);
    dmp::register(r);
    promp::register(r);
    sequence::register(r);
    robot::register(r);
    learn::register(r);
    tasks::register(r);
    sweep::register(r);
    gp::register(r);
}

fn pos_text(file: &str, pos: Position) -> String {
    match (pos.line(), pos.position()) {
        (Some(l), Some(c)) => format!("{file}:{l}:{c}"),
        (Some(l), None) => format!("{file}:{l}:1"),
        _ => file.to_string(),
    }
}

fn parse_error(e: &ParseError, name: &str) -> ScriptError {
    ScriptError {
        kind: ErrorKind::Compile,
        message: format!(
            "{}: syntax error: {}",
            pos_text(name, e.position()),
            e.err_type()
        ),
        line: e.position().line(),
    }
}

/// The message of one error without Rhai's position suffix.
fn bare_message(e: &EvalAltResult) -> String {
    match e {
        EvalAltResult::ErrorRuntime(d, _) => d.to_string(),
        EvalAltResult::ErrorTooManyOperations(_) => {
            "the script exceeded its limit on the number of operations".into()
        }
        EvalAltResult::ErrorTerminated(d, _) => d.to_string(),
        other => {
            // Rhai appends " (line L, position C)"; the position is printed in front.
            let text = other.to_string();
            match text.rfind(" (line ") {
                Some(i) if text.ends_with(')') => text[..i].to_string(),
                _ => text,
            }
        }
    }
}

/// Render a run-time error: the innermost place first, then the call chain.
pub(crate) fn runtime_error(e: &EvalAltResult, name: &str) -> ScriptError {
    let mut frames: Vec<String> = Vec::new();
    let mut file = name.to_string();
    let mut cur = e;
    let mut at = None;
    loop {
        match cur {
            // An error without a place inside the module (a refused import)
            // is the import statement's own.
            EvalAltResult::ErrorInModule(_, inner, pos) if inner.position().is_none() => {
                at = Some(*pos);
                cur = inner;
                break;
            }
            EvalAltResult::ErrorInFunctionCall(func, src, inner, pos) => {
                frames.push(format!(
                    "  in {func}(), called at {}",
                    pos_text(&file, *pos)
                ));
                if !src.is_empty() {
                    file = src.clone();
                }
                cur = inner;
            }
            EvalAltResult::ErrorInModule(module, inner, pos) => {
                frames.push(format!(
                    "  in module \"{module}\", imported at {}",
                    pos_text(&file, *pos)
                ));
                file = module.clone();
                cur = inner;
            }
            _ => break,
        }
    }
    let place = at.unwrap_or(cur.position());
    let mut message = format!("{}: {}", pos_text(&file, place), bare_message(cur));
    for f in frames.iter().rev() {
        message.push('\n');
        message.push_str(f);
    }
    ScriptError {
        kind: ErrorKind::Runtime,
        message,
        line: place.line(),
    }
}
