//! The output folder of a run (`docs/interface.md`, One run per folder): one run
//! per folder. A run's outputs are `truth.h5`, `plots/`, one folder per
//! instrument, the temporaries of unfinished atomic writes, and
//! `report.json`, written last as the completion mark and listing every
//! file the run wrote. A folder holding another run's outputs is refused
//! unless the run is forced, which removes them (the report first, so a
//! folder is never left with an old report beside new data); files that
//! are not a run's outputs are left alone. A folder whose run left a
//! checkpoint can be resumed: its other outputs are cleared, the
//! checkpoint and the truth spool kept.

use crate::error::InputError;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The completion mark and index of a run folder.
pub const REPORT: &str = "report.json";

/// The checkpoint of an unfinished run (`docs/architecture.md`, Checkpoints).
pub const CHECKPOINT: &str = "checkpoint.bin";

/// Top-level names a run writes besides its instruments' folders.
/// The run summary page (`crate::summary_page`).
pub const PAGE: &str = "report.html";

const OWN: [&str; 7] = [REPORT, PAGE, "truth.h5", "truth.xmf", "plots", CHECKPOINT, crate::sim::recorder::SPOOL];

/// What a resumed run keeps of the folder.
const KEPT_ON_RESUME: [&str; 2] = [CHECKPOINT, crate::sim::recorder::SPOOL];

/// A prepared output folder and the files it held before the run.
#[derive(Debug, Clone)]
pub struct RunDir {
    pub path: PathBuf,
    before: BTreeSet<String>,
}

/// Whether `name` is the temporary of an atomic write (`.NAME.XXXXXX.tmp`).
fn is_temporary(name: &str) -> bool {
    name.starts_with('.') && name.ends_with(".tmp")
}

/// The files an earlier `report.json` in `dir` says its run wrote.
fn listed_by_report(dir: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(dir.join(REPORT)) else { return Vec::new() };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else { return Vec::new() };
    v.get("files").and_then(|f| f.as_array()).map_or_else(Vec::new, |a| a.iter().filter_map(|s| s.as_str().map(str::to_string)).collect())
}

/// Entries of `dir` that belong to a run: its own names, the instrument
/// folders, temporaries, and what an old report lists (relative paths
/// without `..`, so nothing outside the folder is touched).
fn run_outputs(dir: &Path, instruments: &[&str]) -> Vec<PathBuf> {
    let mut out = BTreeSet::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if OWN.contains(&name.as_str()) || instruments.contains(&name.as_str()) || is_temporary(&name) {
                out.insert(e.path());
            }
        }
    }
    for f in listed_by_report(dir) {
        let rel = Path::new(&f);
        if rel.is_relative() && rel.components().all(|c| matches!(c, std::path::Component::Normal(_))) && dir.join(rel).exists() {
            out.insert(dir.join(rel));
        }
    }
    out.into_iter().collect()
}

/// Every file under `dir`, as `/`-separated paths relative to it.
fn files_under(dir: &Path) -> BTreeSet<String> {
    fn walk(root: &Path, d: &Path, out: &mut BTreeSet<String>) {
        let Ok(rd) = std::fs::read_dir(d) else { return };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else if let Ok(rel) = p.strip_prefix(root) {
                out.insert(rel.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/"));
            }
        }
    }
    let mut out = BTreeSet::new();
    walk(dir, dir, &mut out);
    out
}

/// Remove a file or folder; one already gone (inside a folder removed
/// before it) is fine.
fn remove(p: &Path) -> std::io::Result<()> {
    let r = if p.is_dir() { std::fs::remove_dir_all(p) } else { std::fs::remove_file(p) };
    match r {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        r => r,
    }
}

impl RunDir {
    /// Make `dir` ready for a run with these instruments: refuse a path that
    /// is not a folder, and a folder with another run's outputs unless
    /// `force` (which removes them).
    pub fn prepare(dir: &Path, instruments: &[&str], force: bool) -> Result<RunDir, InputError> {
        let flag = |problem: String| InputError::arg("--out", format!("{}: {problem}", dir.display()));
        if dir.exists() && !dir.is_dir() {
            return Err(flag("exists and is not a folder".into()));
        }
        Self::clear(dir, run_outputs(dir, instruments), force)
    }

    /// Make the folder of an unfinished run ready to go on from its
    /// checkpoint: everything else the run wrote is removed (it is written
    /// again), the checkpoint and the truth spool are kept.
    pub fn prepare_resume(dir: &Path, instruments: &[&str]) -> Result<RunDir, InputError> {
        if !dir.join(CHECKPOINT).is_file() {
            return Err(InputError::arg("--resume", format!("{}: holds no {CHECKPOINT} to resume from", dir.display())));
        }
        let keep: Vec<PathBuf> = KEPT_ON_RESUME.iter().map(|k| dir.join(k)).collect();
        let found = run_outputs(dir, instruments).into_iter().filter(|p| !keep.contains(p)).collect();
        Self::clear(dir, found, true)
    }

    /// Remove `found` (a run's outputs) when `force`, refuse otherwise;
    /// create the folder.
    fn clear(dir: &Path, found: Vec<PathBuf>, force: bool) -> Result<RunDir, InputError> {
        let flag = |problem: String| InputError::arg("--out", format!("{}: {problem}", dir.display()));
        if !found.is_empty() {
            if !force {
                let names: Vec<String> = found.iter().take(4).filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned())).collect();
                return Err(flag(format!("holds the outputs of another run ({}); pass --force to replace them, or choose another --out", names.join(", "))));
            }
            let report = dir.join(REPORT);
            for p in std::iter::once(&report).filter(|r| r.exists()).chain(found.iter().filter(|p| **p != report)) {
                remove(p).map_err(|e| flag(format!("cannot remove {}: {e}", p.display())))?;
            }
        }
        std::fs::create_dir_all(dir).map_err(|e| flag(format!("cannot create the folder: {e}")))?;
        Ok(RunDir { path: dir.to_path_buf(), before: files_under(dir) })
    }

    /// Files the run wrote into the folder so far (sorted, relative,
    /// `report.json` left out).
    pub fn written(&self) -> Vec<String> {
        files_under(&self.path).into_iter().filter(|f| !self.before.contains(f) && f != REPORT).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_a_used_folder_and_clears_it_when_forced() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path().join("run");
        std::fs::create_dir_all(d.join("pept")).unwrap();
        std::fs::write(d.join("pept/locations.csv"), "x").unwrap();
        std::fs::write(d.join("truth.h5"), "x").unwrap();
        std::fs::write(d.join("notes.txt"), "mine").unwrap();
        std::fs::write(d.join(REPORT), r#"{"files": ["extra.csv", "../outside.txt", "pept/locations.csv"]}"#).unwrap();
        std::fs::write(d.join("extra.csv"), "x").unwrap();
        std::fs::write(tmp.path().join("outside.txt"), "x").unwrap();
        let e = RunDir::prepare(&d, &["pept"], false).unwrap_err().to_string();
        assert!(e.contains("--out") && e.contains("another run") && e.contains("--force"), "{e}");
        let rd = RunDir::prepare(&d, &["pept"], true).unwrap();
        for gone in ["pept", "truth.h5", REPORT, "extra.csv"] {
            assert!(!d.join(gone).exists(), "{gone} left");
        }
        assert!(d.join("notes.txt").exists() && tmp.path().join("outside.txt").exists());
        std::fs::create_dir_all(d.join("plots")).unwrap();
        std::fs::write(d.join("plots/a.png"), "x").unwrap();
        std::fs::write(d.join(REPORT), "{}").unwrap();
        assert_eq!(rd.written(), vec!["plots/a.png".to_string()]);
    }

    #[test]
    fn a_resumed_folder_keeps_its_checkpoint_and_spool_only() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path().join("run");
        let e = RunDir::prepare_resume(&d, &["ect"]).unwrap_err().to_string();
        assert!(e.starts_with("<command line>: --resume: ") && e.contains("no checkpoint.bin"), "{e}");
        std::fs::create_dir_all(d.join("ect")).unwrap();
        for f in [CHECKPOINT, crate::sim::recorder::SPOOL, "truth.h5", REPORT, ".checkpoint.bin.a1b2c3.tmp", "ect/frames.csv", "mine.txt"] {
            std::fs::write(d.join(f), "x").unwrap();
        }
        let e = RunDir::prepare(&d, &["ect"], false).unwrap_err().to_string();
        assert!(e.contains("another run"), "a leftover checkpoint marks a used folder: {e}");
        RunDir::prepare_resume(&d, &["ect"]).unwrap();
        let mut left: Vec<String> = std::fs::read_dir(&d).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
        left.sort();
        assert_eq!(left, vec![CHECKPOINT, "mine.txt", crate::sim::recorder::SPOOL]);
    }

    #[test]
    fn a_file_is_not_a_folder() {
        let tmp = tempfile::NamedTempFile::new().unwrap();
        let e = RunDir::prepare(tmp.path(), &[], true).unwrap_err().to_string();
        assert!(e.starts_with("<command line>: --out: ") && e.ends_with("exists and is not a folder"), "{e}");
    }
}
