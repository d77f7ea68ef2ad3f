//! Atomic file output on `tempfile`: every output is written to a temporary
//! file in its target's directory and renamed over the target only when it
//! is complete, so a failed or interrupted run never leaves a half-written
//! file that looks complete. The temporary is removed when it is dropped
//! unfinished (an error or a panic on the way).

use anyhow::{Context, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use tempfile::{NamedTempFile, TempPath};

/// Create the directory that will hold `path`.
fn ensure_parent(path: &Path) -> Result<PathBuf> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}

/// A temporary file beside `path`, named `.NAME.XXXXXX.tmp`.
fn sibling_temp(path: &Path) -> Result<NamedTempFile> {
    let dir = ensure_parent(path)?;
    let name = path.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".tmp")
        .tempfile_in(&dir)
        .with_context(|| format!("creating a temporary file in {}", dir.display()))
}

/// A file being written under a temporary name; [`AtomicFile::commit`]
/// renames it to its target.
pub struct AtomicFile {
    file: NamedTempFile,
    target: PathBuf,
}

impl AtomicFile {
    pub fn create(path: &Path) -> Result<Self> {
        Ok(AtomicFile { file: sibling_temp(path)?, target: path.to_path_buf() })
    }

    /// The target path.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Flush and rename over the target.
    pub fn commit(mut self) -> Result<()> {
        self.file.flush().with_context(|| format!("writing {}", self.target.display()))?;
        let target = self.target;
        self.file.persist(&target).map_err(|e| anyhow::Error::new(e.error)).with_context(|| format!("renaming a temporary file to {}", target.display()))?;
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.file.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

/// Write `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes).with_context(|| format!("writing {}", path.display()))?;
    f.commit()
}

/// A temporary path beside a target for writers that open files by name
/// (HDF5): the library writes [`TempTarget::path`], then
/// [`TempTarget::commit`] renames it; dropped uncommitted, it is removed.
pub struct TempTarget {
    temp: TempPath,
    target: PathBuf,
}

impl TempTarget {
    pub fn new(path: &Path) -> Result<Self> {
        Ok(TempTarget { temp: sibling_temp(path)?.into_temp_path(), target: path.to_path_buf() })
    }

    pub fn path(&self) -> &Path {
        &self.temp
    }

    pub fn target(&self) -> &Path {
        &self.target
    }

    pub fn commit(self) -> Result<()> {
        let target = self.target;
        self.temp.persist(&target).map_err(|e| anyhow::Error::new(e.error)).with_context(|| format!("renaming a temporary file to {}", target.display()))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commit_renames_and_drop_removes() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("sub").join("out.txt");
        write_atomic(&target, b"one").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"one");
        {
            let mut f = AtomicFile::create(&target).unwrap();
            f.write_all(b"two, unfinished").unwrap();
            // dropped without commit
        }
        assert_eq!(std::fs::read(&target).unwrap(), b"one", "an unfinished write must not replace the target");
        let left: Vec<_> = std::fs::read_dir(target.parent().unwrap()).unwrap().collect();
        assert_eq!(left.len(), 1, "the temporary file must be removed");
        let t = TempTarget::new(&target).unwrap();
        std::fs::write(t.path(), b"three").unwrap();
        t.commit().unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"three");
    }
}
