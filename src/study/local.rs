//! The local executor: the unfinished variants, at most `concurrent` runs at
//! a time, each with the study's thread count.

use super::plan::Plan;
use super::task::{run_variant, TaskRecord};
use anyhow::Result;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Run the variants `todo` (indices into the plan); returns the records of
/// those that ran, in the order of `todo`. After a stop signal no further
/// variant starts (the running ones get it passed on, [`run_variant`]).
pub fn run(plan: &Plan, dir: &Path, todo: &[usize], concurrent: usize) -> Result<Vec<TaskRecord>> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<TaskRecord>>>> = Mutex::new((0..todo.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..concurrent.min(todo.len()) {
            s.spawn(|| loop {
                if crate::runtime::signals::requested().is_some() {
                    break;
                }
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(&i) = todo.get(k) else { break };
                let r = run_variant(plan, dir, i, "local");
                if let Ok(rec) = &r {
                    eprintln!("study: {} exit {} after {:.1} s", rec.id, rec.exit_code, rec.wall_s);
                }
                results.lock().expect("no panic while holding the lock")[k] = Some(r);
            });
        }
    });
    results.into_inner().expect("no panic while holding the lock").into_iter().flatten().collect()
}
