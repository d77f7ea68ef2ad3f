//! Finding instrument definition files (`instruments/<name>.toml`): one rule
//! for every instrument.
//!
//! A reference that looks like a path (it ends in `.toml` or holds a `/`)
//! is taken as given, then relative to the case file's folder. A bare name
//! `N` is looked up as `instruments/N.toml` in the case file's folder and in
//! each folder above it (up to four levels: `cases/scene_a/x.toml` finds the
//! project's `instruments/`), then in the current directory.

use crate::error::InputError;
use std::path::{Path, PathBuf};

/// Folders above the case file searched for `instruments/`.
const LEVELS_UP: usize = 4;

/// Whether `reference` is a path rather than a bare name.
pub fn is_path(reference: &str) -> bool {
    reference.ends_with(".toml") || reference.contains('/') || reference.contains('\\')
}

/// Candidate files for `reference`, in search order.
pub fn candidates(reference: &str, case_path: Option<&Path>) -> Vec<PathBuf> {
    let case_dir = case_path.and_then(Path::parent).map(Path::to_path_buf);
    let mut out = Vec::new();
    if is_path(reference) {
        out.push(PathBuf::from(reference));
        if let Some(dir) = &case_dir {
            if !Path::new(reference).is_absolute() {
                out.push(dir.join(reference));
            }
        }
        return out;
    }
    let file = format!("{reference}.toml");
    if let Some(mut dir) = case_dir {
        for _ in 0..=LEVELS_UP {
            out.push(dir.join("instruments").join(&file));
            if dir.as_os_str().is_empty() || !dir.pop() {
                break;
            }
        }
    }
    out.push(Path::new("instruments").join(&file));
    out.dedup();
    out
}

/// The definition file `reference` names, if it exists.
pub fn find(reference: &str, case_path: Option<&Path>) -> Option<PathBuf> {
    candidates(reference, case_path).into_iter().find(|p| p.is_file())
}

/// As [`find`], or an error naming `field` of the file `origin` and every
/// place looked at.
pub fn require(reference: &str, case_path: Option<&Path>, origin: &Path, field: &str, what: &str) -> Result<PathBuf, InputError> {
    find(reference, case_path).ok_or_else(|| {
        let looked: Vec<String> = candidates(reference, case_path).iter().map(|p| p.display().to_string()).collect();
        InputError::new(origin, field, format!("{what} `{reference}` not found (looked for {})", looked.join(", ")))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_search_upwards_and_paths_resolve_beside_the_case() {
        let root = tempfile::tempdir().unwrap();
        let inst = root.path().join("instruments");
        std::fs::create_dir_all(&inst).unwrap();
        std::fs::write(inst.join("cam.toml"), "x = 1").unwrap();
        let cases = root.path().join("cases").join("scene_a");
        std::fs::create_dir_all(&cases).unwrap();
        std::fs::write(cases.join("own.toml"), "").unwrap();
        let case = cases.join("a.toml");
        let found = find("cam", Some(&case)).unwrap();
        assert_eq!(found.canonicalize().unwrap(), inst.join("cam.toml").canonicalize().unwrap());
        assert_eq!(find("own.toml", Some(&case)).unwrap(), cases.join("own.toml"));
        assert!(find("missing", Some(&case)).is_none());
        let e = require("missing", Some(&case), &case, "instruments.piv.camera", "camera").unwrap_err().to_string();
        assert!(e.contains("instruments.piv.camera: camera `missing` not found (looked for"), "{e}");
    }
}
