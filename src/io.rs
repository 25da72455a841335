//! Files: atomic writes (temporary file in the same folder, then rename, so an
//! interrupted write never leaves a broken file) and the versioned JSON
//! envelope that every saved modpol object carries.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

/// The format version written into every saved object.
pub const FORMAT_VERSION: u32 = 1;

/// The JSON envelope of a saved object: a type tag, the format version, the data.
#[derive(Serialize, Deserialize)]
pub struct Envelope {
    /// The object's type tag, e.g. "Curve".
    #[serde(rename = "type")]
    pub tag: String,
    /// The format version it was written with.
    pub version: u32,
    /// The object itself.
    pub data: serde_json::Value,
}

/// Write `bytes` to `path` atomically: write a temporary file beside it, flush
/// it to disk, then rename it over the target.
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
    write_atomic_opt(path.as_ref(), bytes, true)
}

/// [`write_atomic`] without the flush to disk: still all or nothing for
/// other processes and after the writer is killed (the rename is atomic),
/// but after a power loss the file may be empty or cut short. For files
/// whose readers check them and treat a damaged one as absent (the sweep
/// store: the flush was 5 of its 6 ms per run).
pub fn write_atomic_unflushed(path: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
    write_atomic_opt(path.as_ref(), bytes, false)
}

fn write_atomic_opt(path: &Path, bytes: &[u8], flush: bool) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    if !dir.exists() {
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    }
    let file_name = path
        .file_name()
        .ok_or_else(|| Error::invalid(format!("{} is not a file path", path.display())))?;
    // The rename below would replace a read-only file without a word (a
    // rename asks the folder, not the file): a read-only file is kept.
    if let Ok(meta) = std::fs::metadata(path) {
        if meta.permissions().readonly() {
            return Err(Error::io(
                path,
                "the file is read-only; it was left as it is".to_string(),
            ));
        }
        if meta.is_dir() {
            return Err(Error::io(path, "a folder of that name exists".to_string()));
        }
    }
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        file_name.to_string_lossy(),
        std::process::id()
    ));
    {
        // A leftover of a crashed write is removed, and the file is created
        // anew: an existing name (a symlink put there) is never followed.
        let _ = std::fs::remove_file(&tmp);
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(|e| Error::io(&tmp, e))?;
        f.write_all(bytes).map_err(|e| Error::io(&tmp, e))?;
        if flush {
            f.sync_all().map_err(|e| Error::io(&tmp, e))?;
        }
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

/// Save a serialisable value in the envelope with `tag`, atomically.
pub fn save_json<T: Serialize>(path: impl AsRef<Path>, tag: &str, value: &T) -> Result<()> {
    let data = serde_json::to_value(value)
        .map_err(|e| Error::invalid(format!("cannot serialise {tag}: {e}")))?;
    save_envelope(path, tag, data)
}

/// Save already-serialised data in the envelope with `tag`, atomically.
pub fn save_envelope(path: impl AsRef<Path>, tag: &str, data: serde_json::Value) -> Result<()> {
    let env = Envelope {
        tag: tag.to_string(),
        version: FORMAT_VERSION,
        data,
    };
    let text = serde_json::to_string_pretty(&env)
        .map_err(|e| Error::invalid(format!("cannot serialise {tag}: {e}")))?;
    write_atomic(path, text.as_bytes())
}

/// Read an envelope, checking the format version.
pub fn load_envelope(path: impl AsRef<Path>) -> Result<Envelope> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let env: Envelope = serde_json::from_str(&text).map_err(|e| Error::Parse {
        file: path.display().to_string(),
        line: e.line(),
        msg: format!(
            "not a modpol object file: {}",
            crate::error::bounded(&e.to_string(), crate::error::PARSER_MESSAGE_CHARS)
        ),
    })?;
    if env.version > FORMAT_VERSION {
        return Err(Error::invalid(format!(
            "{} was written by a newer modpol (format version {}, this one reads up to {})",
            path.display(),
            env.version,
            FORMAT_VERSION
        )));
    }
    Ok(env)
}

/// Load a value saved with [`save_json`], checking its tag.
pub fn load_json<T: for<'de> Deserialize<'de>>(path: impl AsRef<Path>, tag: &str) -> Result<T> {
    let path = path.as_ref();
    let env = load_envelope(path)?;
    if env.tag != tag {
        return Err(Error::invalid(format!(
            "{} holds a {}, expected a {tag}",
            path.display(),
            crate::error::excerpt(&env.tag)
        )));
    }
    serde_json::from_value(env.data).map_err(|e| Error::Parse {
        file: path.display().to_string(),
        line: 0,
        msg: format!(
            "malformed {tag}: {}",
            crate::error::bounded(&e.to_string(), crate::error::PARSER_MESSAGE_CHARS)
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_roundtrip_and_no_temp_left() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.json");
        save_json(&p, "Numbers", &vec![1.0, 2.5]).unwrap();
        let back: Vec<f64> = load_json(&p, "Numbers").unwrap();
        assert_eq!(back, vec![1.0, 2.5]);
        assert!(load_json::<Vec<f64>>(&p, "Other").is_err());
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 1);
    }
}
