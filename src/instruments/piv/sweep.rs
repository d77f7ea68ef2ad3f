//! `spoutlab piv sweep`: error versus analysis time (placeholder, filled below).
use anyhow::Result;
use std::path::Path;
pub fn sweep(_out: &Path, _quick: bool) -> Result<()> {
    anyhow::bail!("not yet")
}
