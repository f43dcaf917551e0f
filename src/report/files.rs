//! Output folders and atomic file writes: a result file is either absent or
//! complete, never half-written (temp file in the same folder, then rename),
//! and a command that is refused or fails before writing a result leaves no
//! output folder behind.

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically: a temporary sibling, flushed, then renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Writes `path` atomically from a stream of writes: `fill` writes into a
/// buffered temporary sibling, which is flushed, synced and renamed over
/// `path` only when every write succeeded (else it is removed). For outputs
/// too large to hold in memory.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .ok_or_else(|| Error::input(format!("{}: not a file path", path.display())))?;
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let res = (|| {
        let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
        fill(&mut f)?;
        let f = f.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = res {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

/// An output folder of a command.
///
/// A folder that [`OutDir::prepare`] had to create (with any missing parent)
/// is removed again when the `OutDir` is dropped while it is still empty: a
/// command refused or failed before its first result leaves nothing behind.
/// Clones share the folder but not that duty.
#[derive(Debug)]
pub struct OutDir {
    /// The folder.
    pub path: PathBuf,
    /// The folders `prepare` created, deepest first, to remove if unused.
    created: Vec<PathBuf>,
}

impl Clone for OutDir {
    fn clone(&self) -> OutDir {
        OutDir {
            path: self.path.clone(),
            created: Vec::new(),
        }
    }
}

impl OutDir {
    /// Checks that `path` can take results: an existing non-empty folder is
    /// refused unless `overwrite`; a missing folder is created (and removed
    /// again if it is still empty when this `OutDir` is dropped). Call this
    /// after every other check of the command's input, so bad input fails
    /// fast.
    pub fn prepare(path: &Path, overwrite: bool) -> Result<OutDir> {
        let mut created = Vec::new();
        if path.exists() {
            if !path.is_dir() {
                return Err(Error::input(format!(
                    "--out {}: exists and is not a folder",
                    path.display()
                )));
            }
            let non_empty = std::fs::read_dir(path)
                .map_err(|e| Error::io(path, e))?
                .next()
                .is_some();
            if non_empty && !overwrite {
                return Err(Error::input(format!(
                    "--out {}: folder exists and is not empty (pass --overwrite to replace its results)",
                    path.display()
                )));
            }
        } else {
            created = path
                .ancestors()
                .take_while(|p| !p.as_os_str().is_empty() && !p.exists())
                .map(Path::to_path_buf)
                .collect();
            if let Err(e) = std::fs::create_dir_all(path) {
                remove_empty(&created);
                return Err(Error::io(path, e));
            }
        }
        let out = OutDir {
            path: path.to_path_buf(),
            created,
        };
        // Probe writability now rather than after an hour of computing.
        let probe = path.join(".failmode-write-probe");
        std::fs::write(&probe, b"").map_err(|e| Error::io(path, e))?;
        let _ = std::fs::remove_file(&probe);
        Ok(out)
    }
    /// Path of a file inside the folder.
    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }
    /// Writes a file inside the folder atomically.
    pub fn write(&self, name: &str, bytes: impl AsRef<[u8]>) -> Result<()> {
        write_atomic(&self.file(name), bytes.as_ref())
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        remove_empty(&self.created);
    }
}

/// Removes `dirs` (deepest first) while they are empty; stops at the first
/// that is not (or cannot be removed).
fn remove_empty(dirs: &[PathBuf]) {
    for d in dirs {
        if std::fs::remove_dir(d).is_err() {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("failmode-outdir-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn an_unused_folder_it_created_is_removed_with_its_new_parents() {
        let top = scratch("unused");
        let path = top.join("a").join("b");
        let out = OutDir::prepare(&path, false).unwrap();
        assert!(path.is_dir());
        // A clone going away first does not take the folder with it.
        drop(out.clone());
        assert!(path.is_dir());
        drop(out);
        assert!(!top.exists(), "{} left behind", top.display());
    }

    #[test]
    fn a_folder_with_results_or_one_that_existed_stays() {
        let top = scratch("used");
        let out = OutDir::prepare(&top, false).unwrap();
        out.write("x.csv", "a\n").unwrap();
        drop(out);
        assert_eq!(std::fs::read_to_string(top.join("x.csv")).unwrap(), "a\n");
        let existing = top.join("empty");
        std::fs::create_dir(&existing).unwrap();
        drop(OutDir::prepare(&existing, false).unwrap());
        assert!(
            existing.is_dir(),
            "a folder the user made is not ours to remove"
        );
        std::fs::remove_dir_all(&top).unwrap();
    }

    #[test]
    fn a_streamed_write_is_all_or_nothing() {
        let top = scratch("stream");
        std::fs::create_dir_all(&top).unwrap();
        let p = top.join("rows.csv");
        write_atomic_with(&p, |w| w.write_all(b"x\n1\n")).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "x\n1\n");
        let err = write_atomic_with(&p, |w| {
            w.write_all(b"half")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert!(err.to_string().contains("disk full"), "{err}");
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "x\n1\n");
        assert_eq!(
            std::fs::read_dir(&top).unwrap().count(),
            1,
            "temp file left"
        );
        std::fs::remove_dir_all(&top).unwrap();
    }
}
