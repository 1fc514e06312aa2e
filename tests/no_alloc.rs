//! The time loop allocates nothing: a counting global allocator watches
//! `Simulation::advance` after set-up, with and without time histories.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use quakedrive::example::example_field;
use quakedrive::sim::{
    HistoryRequest, Origin, Preset, Scenario, Simulation, SolverOptions, VehicleParams,
};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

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
fn stepping_does_not_allocate() {
    let field = example_field();
    for (speed, history) in [
        (20.0, None),
        (20.0, Some(HistoryRequest::all(1))),
        (0.0, Some(HistoryRequest::all(7))),
    ] {
        let scenario = Scenario::new(
            VehicleParams::preset(Preset::Truck),
            Origin::ChainageM(0.0),
            speed,
        );
        let mut sim = Simulation::new(
            &field,
            &scenario,
            &SolverOptions::default(),
            history.as_ref(),
        )
        .unwrap();
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        while sim.advance(1000) {}
        let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
        assert_eq!(
            during,
            0,
            "speed {speed}, history {:?}: {during} allocations",
            history.map(|h| h.decimation)
        );
        assert!(sim.is_done());
    }
}
