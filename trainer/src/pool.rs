//! Independent jobs on worker threads: evaluation trials, training
//! candidates and experiment units all run through this one pool.
//!
//! Std threads rather than rayon: the jobs are few and long (a trial, a
//! training run), so a shared counter hands them out as well as work
//! stealing would, and the trainer (which the Python bindings build too)
//! takes no new dependency for it.

use std::ops::ControlFlow;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Runs `job(k)` for every `k` in `0..jobs` on up to `workers` threads
/// (at least one), each taking the next index as soon as it is free, and
/// hands every result to `done` on the thread that made it, as soon as it is
/// ready: callers record results before the others finish. Once `done`
/// breaks, no further job starts; those already running finish and are
/// handed over too.
pub fn for_each<T>(
    workers: usize,
    jobs: usize,
    job: impl Fn(usize) -> T + Sync,
    done: impl Fn(usize, T) -> ControlFlow<()> + Sync,
) {
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    std::thread::scope(|s| {
        for _ in 0..workers.clamp(1, jobs.max(1)) {
            s.spawn(|| {
                while !stop.load(Ordering::SeqCst) {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    if k >= jobs {
                        break;
                    }
                    if done(k, job(k)).is_break() {
                        stop.store(true, Ordering::SeqCst);
                    }
                }
            });
        }
    });
}

/// `job(k)` for every `k` in `0..jobs` on up to `workers` threads, in index
/// order: the result does not depend on the thread count.
pub fn map<T: Send>(workers: usize, jobs: usize, job: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let slots: Vec<Mutex<Option<T>>> = (0..jobs).map(|_| Mutex::new(None)).collect();
    for_each(workers, jobs, job, |k, t| {
        *slots[k].lock().unwrap_or_else(|e| e.into_inner()) = Some(t);
        ControlFlow::Continue(())
    });
    slots
        .into_iter()
        .map(|s| {
            s.into_inner()
                .unwrap_or_else(|e| e.into_inner())
                .expect("every job ran")
        })
        .collect()
}
