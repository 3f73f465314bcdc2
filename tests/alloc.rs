//! The unlogged loop allocates nothing per step: a counting global allocator proves it.

use armlab::control::Scheme;
use armlab::scenario::Scenario;
use armlab::sim::{Runner, Step};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn unlogged_closed_loop_makes_no_heap_allocation_per_step() {
    // 1 kHz control with a 1 ms physics step: every physics step includes a controller call.
    let sc = Scenario::parse(
        armlab::scenario::PAPER_TOML,
        "paper",
        &["timing.control_period_s=0.001".into(), "timing.duration_s=4.0".into()],
    )
    .unwrap();
    for scheme in Scheme::ALL {
        let mut plant = sc.rapier_plant();
        let mut controller = sc.controller(scheme);
        let traj = sc.trajectory();
        let mut runner = Runner::new(&sc.run_config());
        // Warm up: rapier sizes its solver buffers on the first steps.
        for _ in 0..100 {
            assert_eq!(runner.step(&mut plant, &mut controller, traj.as_ref(), &mut []), Step::Continue);
        }
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        for _ in 0..2000 {
            assert_eq!(runner.step(&mut plant, &mut controller, traj.as_ref(), &mut []), Step::Continue);
        }
        let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
        println!("{scheme}: {during} allocations in 2000 steps");
        assert_eq!(during, 0, "{scheme} allocated {during} times in 2000 steps");
    }
}
