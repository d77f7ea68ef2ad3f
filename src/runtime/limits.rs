//! Limits on what a command may ask for, checked before anything is
//! allocated or started: finite numbers on the command line, a thread
//! count, and a memory budget for resource estimates (`docs/interface.md`,
//! Limits). A request over a limit is bad input (exit 2) whose message
//! carries the estimate.

use crate::error::InputError;
use std::path::Path;

/// Most worker threads a command starts (more than any machine this runs
/// on has cores; a larger request is a typo, not a wish).
pub const MAX_THREADS: usize = 1024;

/// Environment variable overriding the memory budget, GB (10^9 bytes).
pub const MEMORY_ENV: &str = "SPOUTLAB_MEMORY_LIMIT_GB";

/// Most output files one command writes (PIV frame pairs, ECT frames...).
pub const MAX_OUTPUT_FILES: usize = 100_000;

/// Clap value parser for a floating-point flag: any finite number.
pub fn finite(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("must be a finite number, got `{s}`"))
    }
}

/// Clap value parser for a thread count: 1 ..= [`MAX_THREADS`].
pub fn threads(s: &str) -> Result<usize, String> {
    let n: usize = s.trim().parse().map_err(|_| format!("`{s}` is not a whole number of threads"))?;
    if (1..=MAX_THREADS).contains(&n) {
        Ok(n)
    } else {
        Err(format!("must lie in 1..={MAX_THREADS}, got {n}"))
    }
}

/// The memory a command may plan to use, bytes: `SPOUTLAB_MEMORY_LIMIT_GB`
/// when set, else three quarters of the machine's memory (`/proc/meminfo`),
/// else 8 GB.
pub fn memory_budget_bytes() -> f64 {
    if let Some(gb) = std::env::var(MEMORY_ENV).ok().and_then(|s| s.trim().parse::<f64>().ok()).filter(|g| g.is_finite() && *g > 0.0) {
        return gb * 1e9;
    }
    total_memory_bytes().map_or(8e9, |b| 0.75 * b)
}

/// Physical memory of the machine, bytes (`MemTotal` of `/proc/meminfo`).
fn total_memory_bytes() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// Refuse a plan whose estimated memory `bytes` exceeds the budget:
/// `FILE: FIELD: needs about X GB for WHAT (budget Y GB, ...)`.
pub fn check_memory(file: impl AsRef<Path>, field: &str, what: &str, bytes: f64) -> Result<(), InputError> {
    let budget = memory_budget_bytes();
    if bytes.is_finite() && bytes <= budget {
        return Ok(());
    }
    Err(InputError::new(
        file,
        field,
        format!("needs about {} for {what}, over the memory budget of {} (set {MEMORY_ENV} to change it)", human_bytes(bytes), human_bytes(budget)),
    ))
}

/// Refuse a plan that writes more than [`MAX_OUTPUT_FILES`] files.
pub fn check_file_count(file: impl AsRef<Path>, field: &str, files: f64) -> Result<(), InputError> {
    if files.is_finite() && files <= MAX_OUTPUT_FILES as f64 {
        Ok(())
    } else {
        Err(InputError::new(file, field, format!("would write about {files:.3e} files, more than the limit of {MAX_OUTPUT_FILES}")))
    }
}

/// Bytes in a short human form (kB, MB, GB, TB; powers of 10).
pub fn human_bytes(b: f64) -> String {
    if !b.is_finite() {
        return "an unbounded amount".to_string();
    }
    let units = [(1e12, "TB"), (1e9, "GB"), (1e6, "MB"), (1e3, "kB")];
    for (scale, unit) in units {
        if b >= scale {
            return format!("{:.1} {unit}", b / scale);
        }
    }
    format!("{b:.0} B")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finite_parser_refuses_nan_and_infinity() {
        assert_eq!(finite("-2.5e-3"), Ok(-2.5e-3));
        for bad in ["NaN", "nan", "inf", "-inf", "infinity", "1e999", "abc", ""] {
            assert!(finite(bad).is_err(), "{bad} accepted");
        }
    }

    #[test]
    fn thread_parser_bounds() {
        assert_eq!(threads("1"), Ok(1));
        assert_eq!(threads("1024"), Ok(1024));
        for bad in ["0", "1025", "1000000", "-1", "2.5", "99999999999999999999999"] {
            assert!(threads(bad).is_err(), "{bad} accepted");
        }
    }

    #[test]
    fn memory_check_names_the_estimate() {
        let e = check_memory("a.toml", "domain.size_m", "the neighbour grid", 2.4e16).unwrap_err().to_string();
        assert!(e.starts_with("a.toml: domain.size_m: needs about 24000.0 TB for the neighbour grid"), "{e}");
        assert!(check_memory("a.toml", "x", "y", f64::NAN).is_err());
        assert!(check_memory("a.toml", "x", "y", 1e3).is_ok());
    }
}
