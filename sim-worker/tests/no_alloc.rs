//! The control step allocates nothing: counted with a global allocator in its own test binary.

use skimmer_sim::experiments::paper::fig8_setting;
use skimmer_sim::vessel::VesselState;
use skimmer_sim::{Mode, Robot, RobotParams};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator, only counting calls.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn control_step_does_not_allocate() {
    let s = fig8_setting();
    let params = RobotParams {
        guidance: s.guidance,
        ..RobotParams::default()
    };
    let mut robot = Robot::new(
        params,
        VesselState::at_rest(s.start[0], s.start[1], s.start[2]),
    );
    robot.set_path(&s.waypoints);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let mut steps = 0;
    while robot.mode() != Mode::Finished && steps < 200_000 {
        std::hint::black_box(robot.step());
        steps += 1;
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert_eq!(robot.mode(), Mode::Finished, "the mission completes");
    assert_eq!(
        after - before,
        0,
        "{} allocations in {steps} steps",
        after - before
    );
}
