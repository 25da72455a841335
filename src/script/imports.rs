//! `import "name"` from files, with cycle detection: Rhai's file resolver
//! evaluates an imported file as it is imported, so a file that imports
//! itself (or a ring of files that import each other) recursed until the
//! stack overflowed and the process aborted. [`CycleCheckedFiles`] keeps the
//! chain of files being imported on this thread and refuses the import that
//! would close a ring, naming it. Every file import passes the runtime's
//! file gate first (`ScriptEnv::gate`), so a sandboxed script imports only
//! from folders it may read.

use super::core::ScriptEnv;
use crate::sandbox::Access;
use rhai::module_resolvers::FileModuleResolver;
use rhai::{
    Engine, EvalAltResult, GlobalRuntimeState, Module, ModuleResolver, Position, Scope, Shared,
};
use std::cell::RefCell;
use std::path::{Path, PathBuf};

type SharedModule = Shared<Module>;

thread_local! {
    /// The files whose import is under way on this thread, outermost first.
    static IMPORTING: RefCell<Vec<PathBuf>> = const { RefCell::new(Vec::new()) };
}

/// Rhai's [`FileModuleResolver`] (paths relative to one folder, modules
/// cached) that refuses an import cycle with an error naming it.
pub struct CycleCheckedFiles {
    files: FileModuleResolver,
    env: ScriptEnv,
}

impl CycleCheckedFiles {
    /// Resolve `import "name"` as `dir/name.rhai`, through `env`'s file gate.
    pub fn new(dir: &Path, env: ScriptEnv) -> Self {
        CycleCheckedFiles {
            files: FileModuleResolver::new_with_path(dir.to_path_buf()),
            env,
        }
    }

    /// The file an import path names, made canonical when it exists (so
    /// `a` and `./a` are one file).
    fn file(&self, path: &str) -> PathBuf {
        let p = self.files.get_file_path(path, None);
        p.canonicalize().unwrap_or(p)
    }

    /// Run `load` with `path`'s file on the import chain, or refuse it when
    /// the file is already being imported.
    fn checked(
        &self,
        path: &str,
        pos: Position,
        load: impl FnOnce() -> Result<SharedModule, Box<EvalAltResult>>,
    ) -> Result<SharedModule, Box<EvalAltResult>> {
        // The gate looks at the file Rhai would open, before it is opened.
        let wanted = self.files.get_file_path(path, None);
        if let Err(e) = self.env.files().gate("import", &wanted, Access::Read) {
            // Rhai takes only module errors from a resolver; without a
            // position inside the module, it is reported at the import
            // statement (nothing of the file was read).
            return Err(Box::new(EvalAltResult::ErrorInModule(
                path.to_string(),
                Box::new(EvalAltResult::ErrorRuntime(
                    e.to_string().into(),
                    Position::NONE,
                )),
                pos,
            )));
        }
        let file = self.file(path);
        let ring = IMPORTING.with(|s| {
            let s = s.borrow();
            s.iter().position(|f| *f == file).map(|i| {
                let mut names: Vec<String> = s[i..].iter().map(|f| name_of(f)).collect();
                names.push(name_of(&file));
                names.join(" → ")
            })
        });
        if let Some(ring) = ring {
            return Err(Box::new(EvalAltResult::ErrorInModule(
                path.to_string(),
                Box::new(EvalAltResult::ErrorRuntime(
                    format!("import cycle: {ring} (a module cannot import itself, directly or through others)")
                        .into(),
                    pos,
                )),
                pos,
            )));
        }
        IMPORTING.with(|s| s.borrow_mut().push(file));
        // Popped on the way out, also when a panic unwinds through the import.
        let _on_chain = PopOnDrop;
        load()
    }
}

struct PopOnDrop;

impl Drop for PopOnDrop {
    fn drop(&mut self) {
        IMPORTING.with(|s| {
            s.borrow_mut().pop();
        });
    }
}

fn name_of(f: &Path) -> String {
    f.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| f.display().to_string())
}

impl ModuleResolver for CycleCheckedFiles {
    fn resolve(
        &self,
        engine: &Engine,
        source: Option<&str>,
        path: &str,
        pos: Position,
    ) -> Result<SharedModule, Box<EvalAltResult>> {
        self.checked(path, pos, || self.files.resolve(engine, source, path, pos))
    }

    fn resolve_raw(
        &self,
        engine: &Engine,
        global: &mut GlobalRuntimeState,
        scope: &mut Scope,
        path: &str,
        pos: Position,
    ) -> Result<SharedModule, Box<EvalAltResult>> {
        self.checked(path, pos, || {
            self.files.resolve_raw(engine, global, scope, path, pos)
        })
    }
}
