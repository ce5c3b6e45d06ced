//! A two-lane fork-join for one SAC update: the calling thread and one
//! helper thread that spins between tasks.
//!
//! The SAC updates are four or five fork-join phases of 0.2–1 ms each, in
//! a tight loop with the environment. On rayon's pool the waiting worker
//! falls asleep between phases and every `join` then pays a futex wake-up
//! (≈ 100 µs measured on this project's VMs, about 10% of a Pendulum-sized
//! update), and `install` hands the update to the pool and back. Here the
//! caller runs the first closure itself, the helper runs the second, and the
//! helper spins for a short while after each task before it parks, so the
//! next phase starts within microseconds.
//!
//! A nested `join` (from inside a task, on either thread) runs its two
//! closures one after the other: the update's phases are two-way by design.
//! Results never depend on which thread ran a closure.

use std::cell::UnsafeCell;
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Arc;
use std::thread::{self, JoinHandle, Thread};
use std::time::{Duration, Instant};

/// No task; the lane can be claimed.
const IDLE: u8 = 0;
/// A caller claimed the lane and is writing its task.
const CLAIMED: u8 = 1;
/// A task is ready for the helper.
const POSTED: u8 = 2;
/// The helper finished the task.
const DONE: u8 = 3;
/// The helper must exit.
const EXIT: u8 = 4;

/// How long the helper spins for the next task before it parks.
const SPIN: Duration = Duration::from_micros(300);

/// A task with its lifetime erased; see [`Lanes::join`] for why that is sound.
struct TaskPtr(*mut (dyn FnMut() + Send + 'static));

// SAFETY: the pointee is `Send` and only one thread touches it at a time
// (the poster before `POSTED`, the helper until `DONE`).
unsafe impl Send for TaskPtr {}

struct Shared {
    state: AtomicU8,
    task: UnsafeCell<Option<TaskPtr>>,
}

// SAFETY: `task` is written only by the thread that moved `state` from
// `IDLE` to `CLAIMED`, and read only by the helper after it saw `POSTED`
// (release/acquire on `state` orders the accesses).
unsafe impl Sync for Shared {}

/// The calling thread plus one spinning helper thread.
pub(crate) struct Lanes {
    shared: Arc<Shared>,
    helper: Thread,
    handle: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for Lanes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Lanes").finish_non_exhaustive()
    }
}

impl Lanes {
    /// Start the helper thread.
    pub(crate) fn new() -> std::io::Result<Self> {
        let shared = Arc::new(Shared {
            state: AtomicU8::new(IDLE),
            task: UnsafeCell::new(None),
        });
        let s = Arc::clone(&shared);
        let handle = thread::Builder::new()
            .name("eatc-rl-lane".into())
            .spawn(move || helper_loop(&s))?;
        Ok(Lanes {
            shared,
            helper: handle.thread().clone(),
            handle: Some(handle),
        })
    }

    /// Run `a` on the calling thread and `b` on the helper, and return both
    /// results. If the helper is already busy (a nested or concurrent
    /// `join`), `a` and then `b` run on the calling thread. A panic in
    /// either closure is re-raised here after both have finished.
    pub(crate) fn join<A, B, RA, RB>(&self, a: A, b: B) -> (RA, RB)
    where
        A: FnOnce() -> RA + Send,
        B: FnOnce() -> RB + Send,
        RA: Send,
        RB: Send,
    {
        let s = &*self.shared;
        if s.state
            .compare_exchange(IDLE, CLAIMED, Ordering::Acquire, Ordering::Relaxed)
            .is_err()
        {
            let ra = a();
            return (ra, b());
        }
        let mut b = Some(b);
        let mut rb: Option<thread::Result<RB>> = None;
        let mut task = || {
            if let Some(b) = b.take() {
                rb = Some(panic::catch_unwind(AssertUnwindSafe(b)));
            }
        };
        let ptr: *mut (dyn FnMut() + Send + '_) = &mut task;
        // SAFETY: only the lifetime is changed. `task` lives on this stack
        // frame and is neither moved nor dropped before the helper reports
        // `DONE` below — also when `a` panics, because `a` runs under
        // `catch_unwind` and the wait comes first — so the helper never
        // touches it after this function has returned.
        let ptr: *mut (dyn FnMut() + Send + 'static) = unsafe { std::mem::transmute(ptr) };
        // SAFETY: this thread holds the `CLAIMED` state (see `Shared`).
        unsafe { *s.task.get() = Some(TaskPtr(ptr)) };
        s.state.store(POSTED, Ordering::Release);
        self.helper.unpark();
        let ra = panic::catch_unwind(AssertUnwindSafe(a));
        let mut spins = 0u32;
        while s.state.load(Ordering::Acquire) != DONE {
            spins = spins.saturating_add(1);
            if spins < 1 << 14 {
                std::hint::spin_loop();
            } else {
                thread::yield_now();
            }
        }
        s.state.store(IDLE, Ordering::Release);
        let rb = rb.take();
        match (ra, rb) {
            (Ok(ra), Some(Ok(rb))) => (ra, rb),
            (Err(p), _) | (_, Some(Err(p))) => panic::resume_unwind(p),
            (Ok(_), None) => unreachable!("the helper reported DONE without running the task"),
        }
    }
}

impl Drop for Lanes {
    fn drop(&mut self) {
        // `join` borrows `self`, so no task is in flight here.
        self.shared.state.store(EXIT, Ordering::Release);
        self.helper.unpark();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

fn helper_loop(s: &Shared) {
    loop {
        let mut since = Instant::now();
        let state = loop {
            let st = s.state.load(Ordering::Acquire);
            if st == POSTED || st == EXIT {
                break st;
            }
            if since.elapsed() < SPIN {
                for _ in 0..64 {
                    std::hint::spin_loop();
                }
            } else {
                // `unpark` after `POSTED` wakes this (or makes it return
                // at once), so no task is missed.
                thread::park();
                since = Instant::now();
            }
        };
        if state == EXIT {
            return;
        }
        // SAFETY: `POSTED` was seen with acquire ordering, so the poster's
        // write of `task` is visible and the poster waits for `DONE`.
        let task = unsafe { (*s.task.get()).take() };
        if let Some(TaskPtr(f)) = task {
            // SAFETY: the poster keeps the closure alive until `DONE`; the
            // closure catches its own panics.
            unsafe { (*f)() };
        }
        s.state.store(DONE, Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_closures_run_and_return_their_results() {
        let lanes = Lanes::new().unwrap();
        let mut xs = vec![0u64; 1000];
        for round in 0..2000u64 {
            let (lo, hi) = xs.split_at_mut(500);
            let (a, b) = lanes.join(
                || {
                    lo.iter_mut().for_each(|x| *x += round);
                    lo.len()
                },
                || {
                    hi.iter_mut().for_each(|x| *x += 2 * round);
                    thread::current().name().map(str::to_owned)
                },
            );
            assert_eq!(a, 500);
            assert_eq!(b.as_deref(), Some("eatc-rl-lane"), "b ran on the helper");
        }
        let s: u64 = (0..2000).sum();
        assert!(xs[..500].iter().all(|&x| x == s));
        assert!(xs[500..].iter().all(|&x| x == 2 * s));
    }

    #[test]
    fn nested_joins_run_in_sequence() {
        let lanes = Lanes::new().unwrap();
        let ((a, b), (c, d)) = lanes.join(
            || lanes.join(|| 1, || 2),
            || lanes.join(|| 3, || thread::current().name().map(str::to_owned)),
        );
        assert_eq!((a, b, c), (1, 2, 3));
        assert_eq!(d.as_deref(), Some("eatc-rl-lane"));
    }

    #[test]
    fn a_panic_in_either_lane_reaches_the_caller_and_the_lanes_still_work() {
        let lanes = Lanes::new().unwrap();
        for which in 0..2 {
            let r = panic::catch_unwind(AssertUnwindSafe(|| {
                lanes.join(
                    || assert!(which != 0, "lane a"),
                    || assert!(which != 1, "lane b"),
                )
            }));
            assert!(r.is_err());
            assert_eq!(lanes.join(|| 5, || 6), (5, 6));
        }
    }

    #[test]
    fn the_helper_wakes_from_parking() {
        let lanes = Lanes::new().unwrap();
        for _ in 0..3 {
            thread::sleep(SPIN * 4);
            assert_eq!(lanes.join(|| 1, || 2), (1, 2));
        }
    }
}
