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
fn control_step_with_traffic_does_not_allocate() {
    let _turn = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    use skimmer_sim::guidance::avoid::{MAX_NEIGHBOURS, Neighbour};
    use skimmer_sim::vessel::VesselState;
    // two robots crossing, each told of the other and of more robots than it keeps (holding
    // station near their paths, one on robot 0's), every step, as the agent will tell it
    let mut robots = [
        skimmer_sim::Robot::new(RobotParams::fleet(), VesselState::at_rest(-40.0, 0.0, 0.0)),
        skimmer_sim::Robot::new(
            RobotParams::fleet(),
            VesselState::at_rest(0.0, -40.0, std::f64::consts::FRAC_PI_2),
        ),
    ];
    robots[0].set_path(&[[60.0, 0.0]]);
    robots[1].set_path(&[[0.0, 60.0]]);
    let mut told = [Neighbour::default(); MAX_NEIGHBOURS + 4];
    for (k, n) in told.iter_mut().enumerate().skip(1) {
        let k = k as f64;
        *n = Neighbour {
            key: 10 + k as u32,
            x: 30.0 + 3.0 * k,
            y: if k == 1.0 { 0.0 } else { 30.0 + 9.0 * k },
            restricted: true,
            ..Neighbour::default()
        };
    }
    let mut engaged = [false; 2];
    let before = MINE.with(|c| c.get());
    let mut steps = 0;
    while robots.iter().any(|r| r.mode() != Mode::Finished) && steps < 200_000 {
        for i in 0..2 {
            told[0] = robots[1 - i].as_neighbour(1 - i as u32, false);
            if steps == 12_000 {
                robots[i].clear_traffic();
            } else if steps < 12_000 {
                robots[i].set_traffic(&told);
            }
            std::hint::black_box(robots[i].step());
            engaged[i] |= !robots[i].avoidance().encounters().is_empty();
        }
        steps += 1;
    }
    let after = MINE.with(|c| c.get());
    assert!(
        robots.iter().all(|r| r.mode() == Mode::Finished),
        "both arrive"
    );
    assert_eq!(engaged, [true; 2], "both kept clear of something");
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
