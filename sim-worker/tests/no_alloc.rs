//! The control step allocates nothing: counted with a global allocator in its own test binary.

use skimmer_sim::experiments::paper::fig8_setting;
use skimmer_sim::{Mode, RobotParams};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    /// this thread's allocations: libtest's own threads allocate while a test runs
    static MINE: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

// SAFETY: forwards to the system allocator, only counting calls.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        let _ = MINE.try_with(|c| c.set(c.get() + 1));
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

/// The counter is global: the tests take turns.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn control_step_does_not_allocate() {
    let _turn = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut robot = fig8_setting().robot(&RobotParams::default());
    let before = MINE.with(|c| c.get());
    let mut steps = 0;
    while robot.mode() != Mode::Finished && steps < 200_000 {
        std::hint::black_box(robot.step());
        steps += 1;
    }
    let after = MINE.with(|c| c.get());
    assert_eq!(robot.mode(), Mode::Finished, "the mission completes");
    assert_eq!(
        after - before,
        0,
        "{} allocations in {steps} steps",
        after - before
    );
}

#[test]
fn agent_step_does_not_allocate() {
    let _turn = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    use skimmer_proto::shm::{Command, CommandKind, RobotEvent, RobotMode};
    use skimmer_sim::agent::{AgentParams, SkimmerAgent};
    let mut c = Box::<Command>::default();
    skimmer_sim::agent::example_zigzag_run(&mut c, 0, 1);
    let pause = Command {
        kind: CommandKind::Pause as u32,
        ..Command::default()
    };
    let resume = Command {
        kind: CommandKind::Resume as u32,
        ..Command::default()
    };
    let mut agent = SkimmerAgent::new(0, AgentParams::default(), RobotParams::default(), [0.0; 3]);
    let mut events = [RobotEvent::default(); 64];
    let mut n = 0;
    let mut out = |e: RobotEvent| {
        events[n % 64] = e;
        n += 1;
    };
    let before = MINE.with(|c| c.get());
    agent.command(&c, &mut out).unwrap();
    // pauses, link loss (hold, return home, restore), hopper full, unloading
    for i in 0..200_000u32 {
        match i {
            5_000 => agent.command(&pause, &mut out).unwrap(),
            7_000 => agent.command(&resume, &mut out).unwrap(),
            _ => {}
        }
        let silence = if (10_000..20_000).contains(&i) {
            f64::from(i - 10_000) * 0.005
        } else {
            0.0
        };
        agent.update_link(Some(silence), &mut out);
        let s = agent.step(&mut out);
        if i > 20_000 && s.mode == RobotMode::Idle as u32 {
            break;
        }
    }
    let after = MINE.with(|c| c.get());
    assert_eq!(agent.mode(), RobotMode::Idle, "the run completes");
    assert_eq!(after - before, 0, "{} allocations", after - before);
}
