//! Running the tasks of one call on the calling thread first: it takes task indices
//! from a shared counter, and up to as many of the pool's other threads as help join it
//! as they wake. Handing the whole call to the pool instead puts the caller to sleep
//! until the pool is done: two wake-ups a call, one of them on the critical path at its
//! end, which on a 2-vCPU virtual machine is tens of microseconds, longer than a small
//! batch's whole step. The physics chunk loop and the vectorized environment's per-drone
//! passes share it.
//!
//! A helper that has run out of tasks stays awake for [`LINGER`], watching for the next
//! call: an env step makes three or four calls in a row (the actions, the references'
//! lanes, the physics, the evaluation), and a learning loop's `step(1)` follows the last
//! one within microseconds. Woken from sleep for each of them, the helper arrived about
//! 35 µs into every call on a 2-vCPU Zen 5 EPYC virtual machine; lingering, it joins
//! the next call at once. The call waits only for the tasks, never for a helper's
//! lingering.

use std::any::Any;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicPtr, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// How long a helper that has run out of tasks watches for the next call before it
/// returns to the pool (and sleeps).
const LINGER: Duration = Duration::from_micros(200);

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
    if helpers == 0 {
        return (0..count).for_each(task);
    }
    let call = Call { task: &task, count, next: AtomicUsize::new(0), panic: Mutex::new(None) };
    let call_ptr = (&call as *const Call<'_>).cast_mut().cast::<Call<'static>>();
    if BOARD.open.compare_exchange(std::ptr::null_mut(), call_ptr, Ordering::SeqCst, Ordering::SeqCst).is_err() {
        // Another call is open (a second batch stepping on another thread): the pool's
        // scope, as before helpers lingered.
        return scoped(&call, helpers);
    }
    BOARD.epoch.fetch_add(1, Ordering::SeqCst);
    // Closes the call however this function is left: no helper reads it afterwards.
    let open = Open;
    // The helpers missing (those lingering since an earlier call join this one at once).
    while BOARD.helpers.load(Ordering::SeqCst) < helpers {
        BOARD.helpers.fetch_add(1, Ordering::SeqCst);
        rayon::spawn(linger);
    }
    call.work();
    drop(open);
    if let Some(payload) = call.panic.lock().ok().and_then(|mut p| p.take()) {
        resume_unwind(payload);
    }
}

/// One call's tasks, as the helpers see them.
struct Call<'a> {
    task: &'a (dyn Fn(usize) + Sync),
    count: usize,
    next: AtomicUsize,
    /// A helper's task that panicked, for the caller to resume.
    panic: Mutex<Option<Box<dyn Any + Send>>>,
}

impl Call<'_> {
    /// Takes and runs task indices until none is left.
    fn work(&self) {
        loop {
            let c = self.next.fetch_add(1, Ordering::Relaxed);
            if c >= self.count {
                break;
            }
            (self.task)(c);
        }
    }
}

/// What the callers and the lingering helpers share, on cache lines of its own (a helper
/// reads it in a loop: a neighbour written by the caller's work would bounce between the
/// cores).
#[repr(align(128))]
struct Board {
    /// The open call that lingering helpers join (null when none is).
    open: AtomicPtr<Call<'static>>,
    /// Counts the calls opened, so that a helper joins each once (a call opened at the
    /// address of the last one is a new call all the same).
    epoch: AtomicUsize,
    /// Helpers inside the open call's tasks: its caller returns only when none is.
    active: AtomicUsize,
    /// Helpers spawned and not yet returned: a call spawns only the helpers missing.
    helpers: AtomicUsize,
}

static BOARD: Board = Board {
    open: AtomicPtr::new(std::ptr::null_mut()),
    epoch: AtomicUsize::new(0),
    active: AtomicUsize::new(0),
    helpers: AtomicUsize::new(0),
};

/// The open call's guard: on drop (the caller's tasks done, or a task of its own
/// panicking) it closes the call and waits until no helper is inside it.
struct Open;

impl Drop for Open {
    fn drop(&mut self) {
        BOARD.open.store(std::ptr::null_mut(), Ordering::SeqCst);
        while BOARD.active.load(Ordering::SeqCst) != 0 {
            std::hint::spin_loop();
        }
    }
}

/// A helper: joins every call opened while it watches, and returns after [`LINGER`]
/// without one. While it watches it runs the pool's other pending jobs (a long call
/// split by the pool's threads), so that lingering never holds them up.
fn linger() {
    let mut idle_since = Instant::now();
    // The epoch of the last call this helper joined: it has taken every task of it.
    let mut joined = None;
    loop {
        let epoch = BOARD.epoch.load(Ordering::SeqCst);
        let call = BOARD.open.load(Ordering::SeqCst);
        if !call.is_null() && joined != Some(epoch) {
            joined = Some(epoch);
            BOARD.active.fetch_add(1, Ordering::SeqCst);
            // Still open after this helper counted itself: its caller has not closed it,
            // and will wait for `active` to drop before it returns, so the call is alive
            // until the `fetch_sub` below. (Another call opened at the same address since
            // the first load is as alive.)
            if BOARD.open.load(Ordering::SeqCst) == call {
                // SAFETY: see above: the call outlives this borrow.
                let call = unsafe { &*call };
                if let Err(payload) = catch_unwind(AssertUnwindSafe(|| call.work())) {
                    if let Ok(mut p) = call.panic.lock() {
                        p.get_or_insert(payload);
                    }
                    // Leave no task untaken: the caller finishes what is left.
                }
            }
            BOARD.active.fetch_sub(1, Ordering::SeqCst);
            idle_since = Instant::now();
        } else if idle_since.elapsed() >= LINGER {
            break;
        } else if rayon::yield_now() == Some(rayon::Yield::Executed) {
            idle_since = Instant::now();
        }
        std::hint::spin_loop();
    }
    BOARD.helpers.fetch_sub(1, Ordering::SeqCst);
}

/// The call shared through a pool scope: `helpers` tasks of the pool join the caller.
fn scoped(call: &Call<'_>, helpers: usize) {
    rayon::in_place_scope(|scope| {
        for _ in 0..helpers {
            scope.spawn(|_| call.work());
        }
        call.work();
    });
}

/// Whether no call stays open: true as soon as one look within a second finds none
/// (other tests open calls of their own, each for microseconds).
#[cfg(test)]
fn closes() -> bool {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(1) {
        if BOARD.open.load(Ordering::SeqCst).is_null() {
            return true;
        }
        std::thread::yield_now();
    }
    false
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

    /// Calls from several threads at once (one holds the lingering helpers, the others
    /// go through the pool's scope) each run every index once, and leave no call open.
    #[test]
    fn concurrent_calls_run_every_task_once() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().expect("a pool of three threads");
        pool.install(|| {
            std::thread::scope(|s| {
                for t in 0..4 {
                    s.spawn(move || {
                        for round in 0..200 {
                            let count = 1 + (t * 7 + round) % 40;
                            let runs: Vec<AtomicUsize> = (0..count).map(|_| AtomicUsize::new(0)).collect();
                            caller_first(count, true, |c| {
                                runs[c].fetch_add(1, Ordering::Relaxed);
                            });
                            assert!(runs.iter().all(|r| r.load(Ordering::Relaxed) == 1), "thread {t}, round {round}");
                        }
                    });
                }
            });
        });
        assert!(closes(), "a call was left open");
    }

    /// A task's panic reaches the caller, whichever thread ran it, and the next call
    /// runs normally.
    #[test]
    fn a_tasks_panic_reaches_the_caller() {
        let result = std::panic::catch_unwind(|| {
            caller_first(64, true, |c| {
                if c == 40 {
                    panic!("task 40");
                }
            })
        });
        assert!(result.is_err(), "the panic of task 40 was lost");
        assert!(closes(), "the panicking call was left open");
        let runs: Vec<AtomicUsize> = (0..64).map(|_| AtomicUsize::new(0)).collect();
        caller_first(64, true, |c| {
            runs[c].fetch_add(1, Ordering::Relaxed);
        });
        assert!(runs.iter().all(|r| r.load(Ordering::Relaxed) == 1));
    }
}
