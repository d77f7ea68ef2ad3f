//! Error-versus-run-time sweeps (filled below).
use anyhow::Result;
use std::path::Path;

pub fn dem_step(_out: &Path, _quick: bool) -> Result<()> {
    anyhow::bail!("not yet")
}
