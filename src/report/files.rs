//! Output folders and atomic file writes: a result file is either absent or
//! complete, never half-written (temp file in the same folder, then rename).

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically: a temporary sibling, flushed, then renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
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
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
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
#[derive(Clone, Debug)]
pub struct OutDir {
    /// The folder.
    pub path: PathBuf,
}

impl OutDir {
    /// Checks that `path` can take results: an existing non-empty folder is
    /// refused unless `overwrite`; a missing folder is created. Call this
    /// before any computing, so bad input fails fast and creates nothing
    /// (the folder is created only when it can be).
    pub fn prepare(path: &Path, overwrite: bool) -> Result<OutDir> {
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
            std::fs::create_dir_all(path).map_err(|e| Error::io(path, e))?;
        }
        // Probe writability now rather than after an hour of computing.
        let probe = path.join(".failmode-write-probe");
        std::fs::write(&probe, b"").map_err(|e| Error::io(path, e))?;
        let _ = std::fs::remove_file(&probe);
        Ok(OutDir {
            path: path.to_path_buf(),
        })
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
