//! Running a computation of many short parallel passes on the worker pool with a second
//! worker kept busy.
//!
//! A projective factorization is a dozen parallel passes of a few hundred microseconds each,
//! with short sequential steps between them. The pool's idle policy does not suit that: a
//! worker that finds no work spins for a few microseconds and then sleeps, so at nearly every
//! pass the worker that starts it has to wake the other with a system call, and the other
//! starts its share late; while waiting for that share, the first may fall asleep in turn.
//! On a 2-core machine those hand-overs cost about a sixth of a 50 × 2 000 factorization.
//!
//! [`run_with_helper`] runs the computation in one scope of the pool and spawns beside it a
//! helper job that keeps one more worker looking for work until the computation ends. The
//! helper executes whatever is pending, as any worker would (so the passes split exactly as
//! they did: which thread runs what never changes a result), and spins when nothing is;
//! every so often it also yields to the operating system, so that on a busy machine it gives
//! up its core to runnable threads.
//!
//! What the helper gives up:
//! - It holds a core for the whole call, spinning between passes.
//! - Like a worker waiting on a join, it may take up unrelated pending work of the pool (an
//!   injected job, another caller's call); the call then returns once that job is done too.
//! - One helper runs at a time in the process: concurrent calls share it instead of stacking
//!   helpers inside helpers.
//! - The worker running the computation never runs its own helper (a pool that pops its own
//!   jobs first would otherwise spin there until the call ends, which it then never would).
//!
//! When the computation ends, by returning or by a panic, the helper stops at its next look
//! (after the job it is running, if any) and the pool goes back to its own policy.

use std::sync::atomic::{AtomicBool, Ordering};

/// Idle rounds of the helper between two yields to the operating system (a round is one
/// look for pending work, well under a microsecond).
const ROUNDS_PER_OS_YIELD: u32 = 1024;

/// Whether a helper is running in the process.
static HELPER_RUNNING: AtomicBool = AtomicBool::new(false);

/// Sets its flag when dropped, on return or on unwinding.
struct SetOnDrop<'a>(&'a AtomicBool, bool);

impl Drop for SetOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(self.1, Ordering::Release);
    }
}

/// `f()` on a worker of the global pool, with one more worker kept looking for work while it
/// runs (module documentation). Called from a worker of any pool (a batch run in parallel,
/// or a call inside `ThreadPool::install`), `f` runs in place without a helper; with a pool
/// of one worker, or while another call's helper runs, it runs in a plain scope.
pub(crate) fn run_with_helper<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    if rayon::current_thread_index().is_some() {
        return f();
    }
    let claimed = rayon::current_num_threads() >= 2
        && HELPER_RUNNING
            .compare_exchange(false, true, Ordering::AcqRel, Ordering::Acquire)
            .is_ok();
    if !claimed {
        return rayon::scope(|_| f());
    }
    let _release = SetOnDrop(&HELPER_RUNNING, false);
    let done = AtomicBool::new(false);
    rayon::scope(|s| {
        let owner = rayon::current_thread_index();
        let done = &done;
        s.spawn(move |_| {
            if rayon::current_thread_index() != owner {
                keep_looking(done);
            }
        });
        let _stop = SetOnDrop(done, true);
        f()
    })
}

/// The helper: executes pending work of the pool until `done`, spinning between looks.
fn keep_looking(done: &AtomicBool) {
    let mut idle = 0u32;
    while !done.load(Ordering::Acquire) {
        if rayon::yield_now() == Some(rayon::Yield::Executed) {
            idle = 0;
            continue;
        }
        idle = idle.wrapping_add(1);
        if idle.is_multiple_of(ROUNDS_PER_OS_YIELD) {
            std::thread::yield_now();
        } else {
            std::hint::spin_loop();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;

    fn sum(n: u64) -> u64 {
        (0..n).into_par_iter().map(|k| k * k).sum()
    }

    /// The parallel work inside is done, whoever runs it; nested calls from the pool run in
    /// place; calls from several threads at once all finish; a panic inside reaches the
    /// caller (and the call returns: its helper stopped).
    #[test]
    fn work_is_done_nested_and_concurrent_calls_finish_and_panics_propagate() {
        let want = sum(100_000);
        assert_eq!(run_with_helper(|| sum(100_000)), want);
        let nested = run_with_helper(|| {
            (0..8)
                .into_par_iter()
                .map(|_| run_with_helper(|| sum(100_000)))
                .collect::<Vec<_>>()
        });
        assert!(nested.iter().all(|&s| s == want));
        let threads: Vec<_> = (0..4)
            .map(|_| {
                std::thread::spawn(move || {
                    (0..20)
                        .map(|_| run_with_helper(|| sum(50_000)))
                        .sum::<u64>()
                })
            })
            .collect();
        for t in threads {
            assert_eq!(t.join().unwrap(), 20 * sum(50_000));
        }
        let caught = std::panic::catch_unwind(|| run_with_helper(|| -> u64 { panic!("inside") }));
        assert!(caught.is_err());
    }

    /// The worker running the computation may pop its own helper job (a pool that takes its
    /// newest job first does, when nothing steals it sooner): the helper then returns at once
    /// instead of spinning until a call that cannot end.
    #[test]
    fn the_computation_may_run_its_own_helper() {
        let got = run_with_helper(|| {
            for _ in 0..10_000 {
                if rayon::yield_now() == Some(rayon::Yield::Executed) {
                    break;
                }
            }
            sum(1_000)
        });
        assert_eq!(got, sum(1_000));
    }
}
