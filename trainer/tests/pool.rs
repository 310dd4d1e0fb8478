//! The worker pool: every job exactly once, results in index order whatever
//! the thread count, and no new job after `done` breaks.

use corral_trainer::pool::{for_each, map};
use std::ops::ControlFlow;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

#[test]
fn map_gives_index_order_whatever_the_workers() {
    let want: Vec<u64> = (0..37).map(|k| k * k).collect();
    for workers in [0, 1, 2, 3, 8, 100] {
        assert_eq!(
            map(workers, 37, |k| (k * k) as u64),
            want,
            "{workers} workers"
        );
    }
    assert!(map(4, 0, |k| k).is_empty());
}

#[test]
fn for_each_runs_every_job_once_and_shows_it_on_its_thread() {
    for workers in [1, 2, 5] {
        let seen = Mutex::new(Vec::new());
        for_each(
            workers,
            50,
            |k| (k, std::thread::current().id()),
            |k, (job, thread)| {
                assert_eq!(k, job);
                assert_eq!(thread, std::thread::current().id());
                seen.lock().unwrap().push(k);
                ControlFlow::Continue(())
            },
        );
        let mut seen = seen.into_inner().unwrap();
        seen.sort_unstable();
        assert_eq!(seen, (0..50).collect::<Vec<_>>(), "{workers} workers");
    }
}

#[test]
fn no_job_starts_after_done_breaks() {
    // One worker: jobs run in order, so the break at 3 is the last.
    let started = AtomicUsize::new(0);
    let shown = Mutex::new(Vec::new());
    for_each(
        1,
        10,
        |k| {
            started.fetch_add(1, Ordering::SeqCst);
            k
        },
        |k, _| {
            shown.lock().unwrap().push(k);
            if k == 3 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        },
    );
    assert_eq!(started.load(Ordering::SeqCst), 4);
    assert_eq!(shown.into_inner().unwrap(), [0, 1, 2, 3]);
    // More workers: those running finish and are shown, no more start.
    let started = AtomicUsize::new(0);
    let shown = AtomicUsize::new(0);
    for_each(
        3,
        1000,
        |_| started.fetch_add(1, Ordering::SeqCst),
        |_, _| {
            shown.fetch_add(1, Ordering::SeqCst);
            ControlFlow::Break(())
        },
    );
    let (started, shown) = (started.into_inner(), shown.into_inner());
    assert_eq!(started, shown);
    assert!(started <= 3, "{started} jobs started after a break");
}
