//! The state bindings share with the runtime: the seeded generator behind
//! `rand()` and every default seed (with a per-thread stand-in for episodes
//! run in parallel), the AST being evaluated, and the runtime's registry of
//! policy and task kinds, and the runtime's file capabilities (the gate every
//! file-touching function calls).

use super::opts::Opts;
use super::RResult;
use crate::rng::Rng;
use crate::sandbox::{Access, FileAccess};
use crate::script::kinds::ScriptKinds;
use rhai::AST;
use std::sync::{Arc, Mutex, RwLock, RwLockReadGuard};

thread_local! {
    static THREAD_RNG: std::cell::RefCell<Option<Rng>> = const { std::cell::RefCell::new(None) };
}

/// Run `f` with `rng` standing in for the runtime generator on this thread, so
/// that `rand()`/`randn()` inside script closures called from parallel Rust
/// code (one episode each) draw from that episode's own stream: reproducible at
/// any thread count. Restores the previous state afterwards, even on a panic.
pub fn with_thread_rng<T>(rng: Rng, f: impl FnOnce() -> T) -> T {
    struct Restore(Option<Rng>);
    impl Drop for Restore {
        fn drop(&mut self) {
            let prev = self.0.take();
            THREAD_RNG.with(|cell| *cell.borrow_mut() = prev);
        }
    }
    let prev = THREAD_RNG.with(|cell| cell.borrow_mut().replace(rng));
    let _restore = Restore(prev);
    f()
}

/// State the bindings share with the runtime: the seeded generator behind
/// `seed()`, `rand()`, `randn()` and every default seed, the AST being run
/// (needed to call script closures from Rust, also from rayon threads), and
/// the runtime's registry of policy and task kinds ([`ScriptKinds`]).
#[derive(Clone)]
pub struct ScriptEnv {
    rng: Arc<Mutex<Rng>>,
    ast: Arc<RwLock<Arc<AST>>>,
    kinds: Arc<RwLock<ScriptKinds>>,
    files: Arc<FileAccess>,
    sweep: Arc<Mutex<SweepState>>,
}

/// What `sweep(...)` needs from the process and reports back to it: the
/// shard to run (`--shard`), the hash of the script being run (recorded in
/// each result) and the number of runs that failed (the exit status).
#[derive(Clone, Debug, Default)]
pub struct SweepState {
    /// The part of every sweep's job list this process runs (None: all).
    pub shard: Option<crate::experiment::sweep::Shard>,
    /// FNV-1a 64 of the source of the script being run.
    pub script_hash: u64,
    /// Runs that failed in this process, over all sweeps.
    pub failed: usize,
}

impl ScriptEnv {
    /// A fresh environment seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Self::with_files(seed, FileAccess::Unrestricted)
    }

    /// A fresh environment seeded with `seed` whose scripts may touch the
    /// files `files` allows.
    pub fn with_files(seed: u64, files: FileAccess) -> Self {
        ScriptEnv {
            rng: Arc::new(Mutex::new(crate::rng::from_seed(seed))),
            ast: Arc::new(RwLock::new(Arc::new(AST::empty()))),
            kinds: Arc::new(RwLock::new(ScriptKinds::default())),
            files: Arc::new(files),
            sweep: Arc::new(Mutex::new(SweepState::default())),
        }
    }

    /// The files this runtime's scripts may touch.
    pub fn files(&self) -> &FileAccess {
        &self.files
    }

    /// The file gate ([`FileAccess::gate`]): whether the script function
    /// `func` may `access` `path`, checked before anything is opened. Returns
    /// the path to open; every binding that touches a file calls this first.
    pub fn gate(&self, func: &str, path: &str, access: Access) -> RResult<std::path::PathBuf> {
        Ok(self.files.gate(func, std::path::Path::new(path), access)?)
    }

    /// The runtime's policy and task kinds.
    pub fn kinds(&self) -> RwLockReadGuard<'_, ScriptKinds> {
        self.kinds.read().unwrap_or_else(|p| p.into_inner())
    }

    /// Change the runtime's policy and task kinds (registration).
    pub fn with_kinds<T>(&self, f: impl FnOnce(&mut ScriptKinds) -> T) -> T {
        let mut k = self.kinds.write().unwrap_or_else(|p| p.into_inner());
        f(&mut k)
    }

    /// Re-seed the runtime generator (`seed(n)` in scripts).
    pub fn reseed(&self, seed: u64) {
        let mut g = self.rng.lock().unwrap_or_else(|p| p.into_inner());
        *g = crate::rng::from_seed(seed);
    }

    /// Run `f` with the generator in force on this thread: an episode's own
    /// stream while [`with_thread_rng`] is active (closures called from the
    /// learning loop), otherwise the runtime generator.
    pub fn with_rng<T>(&self, f: impl FnOnce(&mut Rng) -> T) -> T {
        let mut f = Some(f);
        let local = THREAD_RNG.with(|cell| {
            let mut slot = cell.borrow_mut();
            slot.as_mut().map(|g| (f.take().expect("taken once"))(g))
        });
        match local {
            Some(out) => out,
            None => {
                let mut g = self.rng.lock().unwrap_or_else(|p| p.into_inner());
                (f.take().expect("not taken above"))(&mut g)
            }
        }
    }

    /// A seed drawn from the runtime generator: the default for every `seed`
    /// option, so an unseeded call is still reproducible from the script's seed.
    pub fn next_seed(&self) -> u64 {
        use rand::RngCore;
        self.with_rng(|r| r.next_u64())
    }

    /// `opts.seed` if given, else [`ScriptEnv::next_seed`].
    pub fn seed_from(&self, opts: &Opts, key: &str) -> RResult<u64> {
        Ok(match opts.seed_opt(key)? {
            Some(s) => s,
            None => self.next_seed(),
        })
    }

    /// Read or change the sweep state.
    pub fn with_sweep<T>(&self, f: impl FnOnce(&mut SweepState) -> T) -> T {
        let mut g = self.sweep.lock().unwrap_or_else(|p| p.into_inner());
        f(&mut g)
    }

    /// The AST the runtime is currently evaluating (its functions and closures).
    pub fn current_ast(&self) -> Arc<AST> {
        self.ast.read().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Set the AST being evaluated (done by the runtime and the REPL).
    pub fn set_current_ast(&self, ast: Arc<AST>) {
        *self.ast.write().unwrap_or_else(|p| p.into_inner()) = ast;
    }
}
