//! Running a computation of many short parallel passes on the worker pool with a second
//! worker kept awake.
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
//! up its core to runnable threads. When the computation ends, by returning or by a panic, the
//! helper stops and the pool goes back to its own policy.

use std::sync::atomic::{AtomicBool, Ordering};

/// Idle rounds of the helper between two yields to the operating system (a round is one
/// look for pending work, well under a microsecond).
const ROUNDS_PER_OS_YIELD: u32 = 1024;

/// Sets the flag when dropped, on return or on unwinding.
struct StopOnDrop<'a>(&'a AtomicBool);

impl Drop for StopOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
    }
}

/// `f()` on a worker of the pool, with one more worker kept looking for work while it runs
/// (module documentation). Called from a worker of the pool (a batch run in parallel, whose
/// workers are busy already), `f` runs in place; with a pool of one worker, it runs there
/// without a helper.
pub(crate) fn run_with_helper<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    if rayon::current_thread_index().is_some() {
        return f();
    }
    if rayon::current_num_threads() < 2 {
        return rayon::scope(|_| f());
    }
    let done = AtomicBool::new(false);
    rayon::scope(|s| {
        s.spawn(|_| keep_looking(&done));
        let _stop = StopOnDrop(&done);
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

    /// The parallel work inside is done, whoever runs it; nested calls from the pool run in
    /// place; calls from several threads at once all finish; a panic inside reaches the
    /// caller and stops the helper.
    #[test]
    fn work_is_done_nested_and_concurrent_calls_finish_and_panics_propagate() {
        let sum = |n: u64| (0..n).into_par_iter().map(|k| k * k).sum::<u64>();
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
        // The pool is not held by a helper left spinning.
        assert_eq!(run_with_helper(|| sum(1_000)), sum(1_000));
    }
}
