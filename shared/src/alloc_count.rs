//! A counting global allocator, for the tests that prove a tick path allocates nothing.
//!
//! A test binary installs it with `#[global_allocator] static A: CountingAllocator =
//! CountingAllocator;` and wraps the code under test in [`count_allocations`]. Only the
//! calling thread is counted, so the test harness's own threads do not disturb the count.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

pub struct CountingAllocator;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // `try_with`: the thread-local may be gone while a thread is torn down.
    let _ = COUNTING.try_with(|c| {
        if c.get() {
            let _ = COUNT.try_with(|n| n.set(n.get() + 1));
        }
    });
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Run `f` and return its result with the number of heap allocations (and reallocations)
/// it made on this thread.
pub fn count_allocations<R>(f: impl FnOnce() -> R) -> (R, u64) {
    COUNT.with(|n| n.set(0));
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (r, COUNT.with(|n| n.get()))
}

/// Start counting this thread's allocations from zero (a service's tick loop after start-up).
pub fn start_counting() {
    COUNT.with(|n| n.set(0));
    COUNTING.with(|c| c.set(true));
}

/// Allocations counted on this thread since [`start_counting`] (0 if never started).
pub fn counted() -> u64 {
    COUNT.with(|n| n.get())
}

pub fn stop_counting() {
    COUNTING.with(|c| c.set(false));
}
