//! Running the tasks of one call on the calling thread first: it takes task indices
//! from a shared counter, and up to as many of the pool's other threads as help join it
//! as they wake. Handing the whole call to the pool instead puts the caller to sleep
//! until the pool is done: two wake-ups a call, one of them on the critical path at its
//! end, which on a 2-vCPU virtual machine is tens of microseconds, longer than a small
//! batch's whole step. The physics chunk loop and the vectorized environment's per-drone
//! passes share it.

use std::sync::atomic::{AtomicUsize, Ordering};

/// Runs `task(c)` once for every `c` in `0..count`: on the calling thread alone unless
/// `share` (and there are at least two tasks and two threads), else on the calling thread
/// and the pool's other threads, each taking the next index not yet taken. Returns when
/// every task has returned. Which thread runs a task is not fixed, so a task must not
/// depend on it.
pub(crate) fn caller_first(count: usize, share: bool, task: impl Fn(usize) + Sync) {
    let helpers = match share {
        true => rayon::current_num_threads().min(count).saturating_sub(1),
        false => 0,
    };
    let next = AtomicUsize::new(0);
    let work = || loop {
        let c = next.fetch_add(1, Ordering::Relaxed);
        if c >= count {
            break;
        }
        task(c);
    };
    if helpers == 0 {
        return work();
    }
    rayon::in_place_scope(|scope| {
        for _ in 0..helpers {
            scope.spawn(|_| work());
        }
        work();
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every index runs exactly once, shared or not, from outside the pool and from one
    /// of its threads.
    #[test]
    fn every_task_runs_once() {
        for share in [false, true] {
            for count in [0, 1, 2, 7, 64] {
                let runs: Vec<AtomicUsize> = (0..count).map(|_| AtomicUsize::new(0)).collect();
                caller_first(count, share, |c| {
                    runs[c].fetch_add(1, Ordering::Relaxed);
                });
                assert!(runs.iter().all(|r| r.load(Ordering::Relaxed) == 1), "share {share}, {count} tasks");
                let again: Vec<AtomicUsize> = (0..count).map(|_| AtomicUsize::new(0)).collect();
                rayon::scope(|_| {
                    caller_first(count, share, |c| {
                        again[c].fetch_add(1, Ordering::Relaxed);
                    })
                });
                assert!(again.iter().all(|r| r.load(Ordering::Relaxed) == 1), "in the pool, share {share}, {count}");
            }
        }
    }
}
