//! File capabilities for scripts a host does not trust: [`FileAccess`] says
//! which folders a script may read and write, and [`FileAccess::gate`] is the
//! one check every file-touching function (and `import`) passes before it
//! opens anything. Plain Rust, no Rhai: the script layer holds one per
//! `Runtime` and calls the gate with the script function's name.
//!
//! The gate resolves a path the way the operating system would (relative to
//! the working folder, `..` and symlinks resolved by `canonicalize`; for a file
//! that does not exist yet, its nearest existing ancestor is canonicalised and
//! the rest applied by name, which is what creating the missing folders would
//! do) and compares the result with the roots, which are canonicalised once
//! when the sandbox is made. The caller then opens the resolved path, so a
//! `..` or a symlink cannot lead the open somewhere the check did not look.
//! What remains is a race: a process that swaps a folder of a root for a
//! symlink between the check and the open. A host that shares the roots with
//! processes it does not trust needs an operating-system sandbox as well.

use crate::error::{Error, Result};
use std::path::{Component, Path, PathBuf};

/// What a file operation does with the file: a read needs a readable root
/// (read-only or read-write), a write (or a read-and-write, such as a
/// checkpoint) a read-write root.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    /// The file is only read (`load`, `load_demos`, `robot`, `import`).
    Read,
    /// The file is created, replaced or updated (`save`, plots, checkpoints).
    Write,
}

/// Which files the scripts of a runtime may touch.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum FileAccess {
    /// Any file the process may open: what `modpol run` does without `--sandbox`.
    #[default]
    Unrestricted,
    /// No file at all: every file-touching function and every file import
    /// is refused (built-in robots and the stdlib modules still work).
    NoFiles,
    /// Only files under these folders (canonical paths; make them with
    /// [`FileAccess::roots`]).
    Roots {
        /// Folders whose files may be read.
        read: Vec<PathBuf>,
        /// Folders whose files may be read and written.
        write: Vec<PathBuf>,
    },
}

impl FileAccess {
    /// Files under `read` may be read, files under `write` read and written.
    /// Each folder must exist; it is canonicalised now, so a later change of
    /// the working folder or of a symlink on the way does not move a root.
    pub fn roots<R: AsRef<Path>, W: AsRef<Path>>(read: &[R], write: &[W]) -> Result<FileAccess> {
        let canonical = |p: &Path| -> Result<PathBuf> {
            let c = p
                .canonicalize()
                .map_err(|e| Error::io(p, format!("cannot be a sandbox folder: {e}")))?;
            if !c.is_dir() {
                return Err(Error::io(
                    p,
                    "cannot be a sandbox folder: it is not a folder",
                ));
            }
            Ok(c)
        };
        Ok(FileAccess::Roots {
            read: read
                .iter()
                .map(|p| canonical(p.as_ref()))
                .collect::<Result<_>>()?,
            write: write
                .iter()
                .map(|p| canonical(p.as_ref()))
                .collect::<Result<_>>()?,
        })
    }

    /// Whether every file is allowed (the gate then passes paths on unchanged).
    pub fn is_unrestricted(&self) -> bool {
        matches!(self, FileAccess::Unrestricted)
    }

    /// Check that `func` (the script function, named in the error) may
    /// `access` `path`, before anything is opened. Returns the path to open:
    /// the resolved one in a sandbox, `path` itself when unrestricted. A
    /// refusal names the function and the path as the script gave it, and
    /// says nothing about the file (not even whether it exists).
    pub fn gate(&self, func: &str, path: &Path, access: Access) -> Result<PathBuf> {
        let verb = match access {
            Access::Read => "read",
            Access::Write => "write",
        };
        let refuse = |why: String| {
            Error::invalid(format!(
                "{func}: refused to {verb} \"{}\": {why}",
                path.display()
            ))
        };
        match self {
            FileAccess::Unrestricted => Ok(path.to_path_buf()),
            FileAccess::NoFiles => Err(refuse("this script has no file access".into())),
            FileAccess::Roots { read, write } => {
                let resolved = resolve(path).map_err(|e| refuse(format!("the path {e}")))?;
                let inside = |roots: &[PathBuf]| roots.iter().any(|r| resolved.starts_with(r));
                let allowed = match access {
                    Access::Read => inside(read) || inside(write),
                    Access::Write => inside(write),
                };
                if allowed {
                    Ok(resolved)
                } else {
                    let roots = match access {
                        Access::Read => read.iter().chain(write.iter()).collect::<Vec<_>>(),
                        Access::Write => write.iter().collect(),
                    };
                    Err(refuse(if roots.is_empty() {
                        format!("this script may not {verb} files")
                    } else {
                        format!(
                            "it is outside the folders this script may {verb} ({})",
                            roots
                                .iter()
                                .map(|r| r.display().to_string())
                                .collect::<Vec<_>>()
                                .join(", ")
                        )
                    }))
                }
            }
        }
    }

    /// A folder and what it holds, for functions that read a whole tree of
    /// files by name (a sweep's store): the folder and every entry in it, to
    /// `MAX_TREE_DEPTH` levels, must pass the gate, so a symlink planted
    /// inside a root cannot lead a read or a write out of it. Returns the
    /// folder to open. Unrestricted access checks nothing.
    pub fn gate_tree(&self, func: &str, dir: &Path, access: Access) -> Result<PathBuf> {
        let root = self.gate(func, dir, access)?;
        if self.is_unrestricted() || !root.is_dir() {
            return Ok(root);
        }
        let mut stack = vec![(root.clone(), 0usize)];
        while let Some((d, depth)) = stack.pop() {
            let entries = std::fs::read_dir(&d).map_err(|e| Error::io(&d, e))?;
            for e in entries {
                let p = e.map_err(|e| Error::io(&d, e))?.path();
                let resolved = self.gate(func, &p, access)?;
                if resolved.is_dir() && depth < MAX_TREE_DEPTH {
                    stack.push((p, depth + 1));
                }
            }
        }
        Ok(root)
    }

    /// The folder a glob pattern lists (its components before the first
    /// wildcard), checked for reading before the pattern is expanded: listing
    /// a folder outside the roots would tell the script which files it holds.
    pub fn gate_glob(&self, func: &str, pattern: &str) -> Result<()> {
        if self.is_unrestricted() {
            return Ok(());
        }
        let mut base = PathBuf::new();
        for c in Path::new(pattern).components() {
            if c.as_os_str().to_string_lossy().contains(['*', '?', '[']) {
                break;
            }
            base.push(c);
        }
        if base.as_os_str().is_empty() {
            base.push(".");
        }
        self.gate(func, &base, Access::Read).map(|_| ())
    }
}

/// How deep [`FileAccess::gate_tree`] looks into a folder (a sweep's store
/// is two levels: configuration folders, then run files).
const MAX_TREE_DEPTH: usize = 4;

/// `path` made absolute and canonical, also when it does not exist yet: the
/// nearest existing ancestor is canonicalised (symlinks and `..` resolved by
/// the operating system) and the components after it are applied by name,
/// `..` included: they do not exist, so none of them is a symlink.
pub fn resolve(path: &Path) -> std::result::Result<PathBuf, String> {
    if path.as_os_str().is_empty() {
        return Err("is empty".into());
    }
    let abs = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()
            .map_err(|e| format!("is relative and the working folder is unknown ({e})"))?
            .join(path)
    };
    if let Ok(p) = abs.canonicalize() {
        return Ok(p);
    }
    let parts: Vec<Component> = abs.components().collect();
    for k in (1..parts.len()).rev() {
        let prefix: PathBuf = parts[..k].iter().collect();
        if let Ok(mut p) = prefix.canonicalize() {
            // The first missing component must not exist at all: a dangling
            // symlink would be followed by whatever creates the file.
            if std::fs::symlink_metadata(prefix.join(parts[k])).is_ok() {
                return Err("is a symlink to a file that does not exist".into());
            }
            for c in &parts[k..] {
                match c {
                    Component::ParentDir => {
                        p.pop();
                    }
                    Component::Normal(n) => p.push(n),
                    _ => {}
                }
            }
            return Ok(p);
        }
    }
    Err("cannot be resolved".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_that_do_not_exist_resolve_as_creating_them_would() {
        let dir = std::env::temp_dir().join(format!("modpol-sandbox-unit-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("a")).unwrap();
        let root = dir.canonicalize().unwrap();
        assert_eq!(
            resolve(&dir.join("a/new/x.json")).unwrap(),
            root.join("a/new/x.json")
        );
        assert_eq!(resolve(&dir.join("a/new/../../y")).unwrap(), root.join("y"));
        assert_eq!(
            resolve(&dir.join("a/new/../../../z")).unwrap(),
            root.parent().unwrap().join("z")
        );
        let fa = FileAccess::roots(&[] as &[&Path], &[&dir.join("a")]).unwrap();
        assert!(fa
            .gate("save", &dir.join("a/b/c.json"), Access::Write)
            .is_ok());
        let e = fa
            .gate("save", &dir.join("a/b/../../c.json"), Access::Write)
            .unwrap_err();
        assert!(e.to_string().starts_with("save: refused to write"), "{e}");
        assert!(fa
            .gate_glob("load_demos", &format!("{}/*.csv", dir.display()))
            .is_err());
        assert!(fa
            .gate_glob("load_demos", &format!("{}/a/*.csv", dir.display()))
            .is_ok());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
