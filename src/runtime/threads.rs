//! Worker threads: how many, and the rayon pool a command runs in. Results
//! never depend on the count (fixed reduction orders everywhere).

use super::limits::MAX_THREADS;
use anyhow::Result;

/// Number of threads to use: the flag, else `RAYON_NUM_THREADS`, else all
/// cores; at least 1 and at most [`MAX_THREADS`] (flags are refused above
/// it by [`super::limits::threads`]).
pub fn thread_count(requested: Option<usize>) -> usize {
    requested
        .or_else(|| std::env::var("RAYON_NUM_THREADS").ok().and_then(|s| s.parse().ok()))
        .unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
        .clamp(1, MAX_THREADS)
}

/// Run `f` in a rayon pool of `threads` workers (clamped to 1..=[`MAX_THREADS`]).
pub fn with_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> Result<T> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads.clamp(1, MAX_THREADS)).build()?;
    Ok(pool.install(f))
}
