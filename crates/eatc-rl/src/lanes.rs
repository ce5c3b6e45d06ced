//! A two-lane fork-join for one SAC update: the calling thread and one
//! helper thread that spins between tasks.
//!
//! The SAC updates are four or five fork-join phases of 0.2–1 ms each, in
//! a tight loop with the environment. On rayon's pool the waiting worker
//! falls asleep between phases and every `join` then pays a futex wake-up
//! (≈ 100 µs measured on this project's VMs, about 10% of a Pendulum-sized
//! update), and `install` hands the update to the pool and back. Here the
//! caller runs the first closure itself, the helper runs the second, and the
//! helper waits for a short while after each task before it parks, so the
//! next phase starts within microseconds.
//!
//! On a shared machine the helper may not be running when a task is posted
//! (its core is busy with another process). The caller therefore never
//! waits for a task the helper has not *started*: when it has finished its
//! own closure and the helper has not claimed the second one, it takes the
//! second one back and runs it itself, so two lanes are never much slower
//! than one. Waiting threads yield their core (`yield_now`) between short
//! spins rather than burn it, and the helper parks after
//! [`SPIN`] without work.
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
/// A task is ready for the helper (or for the caller to take back).
const POSTED: u8 = 2;
/// The helper claimed the task and is running it.
const RUNNING: u8 = 5;
/// The helper finished the task.
const DONE: u8 = 3;
/// The helper must exit.
const EXIT: u8 = 4;

/// How long the helper waits for the next task before it parks. It spins
/// [`SPIN_BURST`] iterations at a time and yields its core in between, so
/// a waiting helper takes little from other runnable threads.
const SPIN: Duration = Duration::from_micros(300);
/// `spin_loop` hints between two yields of a waiting thread.
const SPIN_BURST: u32 = 64;

/// A task with its lifetime erased; see [`Lanes::join`] for why that is sound.
struct TaskPtr(*mut (dyn FnMut() + Send + 'static));

// SAFETY: the pointee is `Send` and only one thread touches it at a time
// (the poster before `POSTED`, the helper until `DONE`).
unsafe impl Send for TaskPtr {}

struct Shared {
    state: AtomicU8,
    task: UnsafeCell<Option<TaskPtr>>,
    /// Tests: the helper claims nothing, as if it were never scheduled.
    #[cfg(test)]
    paused: std::sync::atomic::AtomicBool,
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
            #[cfg(test)]
            paused: std::sync::atomic::AtomicBool::new(false),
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
        // The helper has not started `b`: take it back and run it here
        // rather than wait for a thread that may not even be scheduled.
        if s.state
            .compare_exchange(POSTED, CLAIMED, Ordering::Acquire, Ordering::Relaxed)
            .is_ok()
        {
            // SAFETY: this thread holds the `CLAIMED` state again, and the
            // helper only reads the slot after moving `POSTED` to `RUNNING`.
            unsafe { *s.task.get() = None };
            task();
        } else {
            let mut spins = 0u32;
            while s.state.load(Ordering::Acquire) != DONE {
                spins += 1;
                if spins < SPIN_BURST {
                    std::hint::spin_loop();
                } else {
                    spins = 0;
                    thread::yield_now();
                }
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
        loop {
            let st = s.state.load(Ordering::Acquire);
            if st == EXIT {
                return;
            }
            #[cfg(test)]
            if s.paused.load(Ordering::Relaxed) {
                thread::yield_now();
                continue;
            }
            // claim a posted task (the caller may take it back first)
            if st == POSTED
                && s.state
                    .compare_exchange(POSTED, RUNNING, Ordering::Acquire, Ordering::Relaxed)
                    .is_ok()
            {
                break;
            }
            if since.elapsed() < SPIN {
                for _ in 0..SPIN_BURST {
                    std::hint::spin_loop();
                }
                thread::yield_now();
            } else {
                // `unpark` after `POSTED` wakes this (or makes it return
                // at once), so no task is missed.
                thread::park();
                since = Instant::now();
            }
        }
        // SAFETY: `POSTED` → `RUNNING` was won with acquire ordering, so the
        // poster's write of `task` is visible, and the poster waits for
        // `DONE` (it can no longer take the task back).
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
                    round
                },
            );
            assert_eq!((a, b), (500, round));
        }
        let s: u64 = (0..2000).sum();
        assert!(xs[..500].iter().all(|&x| x == s));
        assert!(xs[500..].iter().all(|&x| x == 2 * s));
    }

    /// The helper runs the second closure when it is free to (the first
    /// one takes long enough for it to claim the task).
    #[test]
    fn the_helper_runs_the_second_closure() {
        let lanes = Lanes::new().unwrap();
        let (_, name) = lanes.join(
            || thread::sleep(Duration::from_millis(20)),
            || thread::current().name().map(str::to_owned),
        );
        assert_eq!(name.as_deref(), Some("eatc-rl-lane"));
    }

    /// A helper that is not scheduled (another process has its core) never
    /// makes the caller wait: the caller takes the task back. Before that
    /// fix these joins never returned.
    #[test]
    fn an_unscheduled_helper_does_not_stall_the_caller() {
        let (tx, rx) = std::sync::mpsc::channel();
        thread::spawn(move || {
            let lanes = Lanes::new().unwrap();
            lanes.shared.paused.store(true, Ordering::Relaxed);
            let me = thread::current().id();
            let mut on_caller = 0;
            for i in 0..100 {
                let (a, (b, id)) = lanes.join(|| i, || (2 * i, thread::current().id()));
                assert_eq!((a, b), (i, 2 * i));
                on_caller += usize::from(id == me);
            }
            lanes.shared.paused.store(false, Ordering::Relaxed);
            let _ = tx.send(on_caller);
        });
        let on_caller = rx
            .recv_timeout(Duration::from_secs(20))
            .expect("join waited for a helper that never ran");
        assert_eq!(on_caller, 100);
    }

    #[test]
    fn nested_joins_run_in_sequence() {
        let lanes = Lanes::new().unwrap();
        let ((a, b), (c, d)) = lanes.join(
            || {
                thread::sleep(Duration::from_millis(20));
                lanes.join(|| 1, || 2)
            },
            || lanes.join(|| 3, || 4),
        );
        assert_eq!((a, b, c, d), (1, 2, 3, 4));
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
