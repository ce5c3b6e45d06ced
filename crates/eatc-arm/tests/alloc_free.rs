//! The hot paths (FK, Jacobian, collision queries) allocate nothing once their
//! buffers exist. A counting global allocator checks it.
#![allow(
    unsafe_code,
    reason = "a GlobalAlloc wrapper needs unsafe impls; it only counts and forwards to System"
)]

use eatc_arm::{Chain, CollisionChecker, Obstacle};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    // counts this thread's allocations only (the test harness has other threads)
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    ALLOCS.with(|c| c.set(c.get() + 1));
}

fn allocs() -> usize {
    ALLOCS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged to the system allocator
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged to the system allocator
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn fk_jacobian_and_collision_do_not_allocate() {
    let chain = Chain::arm7();
    let (mut frames, mut jac) = chain.buffers();
    let mut cc = CollisionChecker::new(&chain, Some(0.0));
    let obstacles = [
        Obstacle::cube([0.5, 0.0, 0.4], 0.1),
        Obstacle::cube([0.4, 0.3, 0.2], 0.08),
        Obstacle::cube([0.6, -0.3, 0.6], 0.12),
        Obstacle::cube([0.3, -0.1, 0.7], 0.06),
        Obstacle::cube([0.7, 0.2, 0.3], 0.1),
    ];
    let q = [0.1, -0.5, 0.2, -2.0, 0.1, 1.6, 0.5];
    // first call sizes the obstacle scratch
    chain.forward(&q, &mut frames);
    cc.check(&frames, &obstacles);
    let before = allocs();
    let mut acc = 0.0;
    for k in 0..100 {
        let mut qk = q;
        qk[0] += 0.01 * k as f64;
        chain.forward(&qk, &mut frames);
        chain.jacobian(&frames, &mut jac);
        acc += chain.tip_pose(&qk).translation.x + jac[0];
        acc += cc.check(&frames, &obstacles).min_distance;
        acc += f64::from(u8::from(cc.in_collision(&frames, &obstacles)));
    }
    let after = allocs();
    assert!(acc.is_finite());
    assert_eq!(
        after - before,
        0,
        "hot paths allocated {} times",
        after - before
    );
}
