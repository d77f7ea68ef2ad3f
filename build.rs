//! Build script: records the git commit of the source tree (when it is a
//! git checkout with `git` installed) as `SPOUTLAB_GIT_COMMIT`, for the
//! provenance of `report.json` (`docs/interface.md`): the commit HEAD
//! pointed to when the binary was built (uncommitted edits are not marked).

use std::process::Command;

/// Output of `git ARGS` in the package folder, trimmed, when it succeeds.
fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string()).filter(|s| !s.is_empty())
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=SPOUTLAB_GIT_COMMIT");
    // A commit given from outside (a source tarball's build) wins.
    let commit = std::env::var("SPOUTLAB_GIT_COMMIT").ok().filter(|s| !s.is_empty()).or_else(|| git(&["rev-parse", "HEAD"]));
    if let Some(dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        // HEAD moves on checkout, the branch ref (or packed-refs) on commit.
        println!("cargo:rerun-if-changed={dir}/HEAD");
        if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"]) {
            if let Some(common) = git(&["rev-parse", "--path-format=absolute", "--git-common-dir"]) {
                println!("cargo:rerun-if-changed={common}/{r}");
                println!("cargo:rerun-if-changed={common}/packed-refs");
            }
        }
    }
    if let Some(c) = commit {
        println!("cargo:rustc-env=SPOUTLAB_GIT_COMMIT={c}");
    }
}
