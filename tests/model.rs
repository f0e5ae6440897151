//! The beam model, the setup dynamics and the simulator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

// Counts allocations per thread so that tests running in parallel do not interfere.
struct Counting;
thread_local! { static ALLOCS: Cell<usize> = const { Cell::new(0) }; }
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;
/// Allocations made so far by the calling thread.
fn allocations() -> usize {
    ALLOCS.with(|c| c.get())
}

#[path = "model/common.rs"]
mod common;
#[path = "common/data.rs"]
mod data;
#[path = "model/oscillation.rs"]
mod oscillation;
#[path = "model/pendulum.rs"]
mod pendulum;
#[path = "model/setup.rs"]
mod setup;
#[path = "model/simulator.rs"]
mod simulator;
