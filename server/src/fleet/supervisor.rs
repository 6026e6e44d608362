//! The supervisor's decisions about one worker, as a pure function of its times and state: no
//! clock is read here, every instant comes in as an argument, so each edge is a unit test.
//!
//! A worker is lost when its process exited, or when its state stream has been silent for longer
//! than [`LOST_AFTER`] (or, before its first state, than [`START_GRACE`] after its start). A lost
//! worker is restarted at once; one that fails again before its first state is restarted no
//! sooner than [`RESTART_BACKOFF`] after its last start (a crash loop backs off). When the fleet
//! thread itself did not run for a while ([`thread_gap`]), the silence was its own, not the
//! workers': [`Liveness::forgive_gap`] counts their silence from the end of the gap.

use std::process::ExitStatus;
use std::time::{Duration, Instant};

/// A worker silent for this long (wall time) is lost.
pub const LOST_AFTER: Duration = Duration::from_millis(400);
/// Grace period after (re)starting a worker before silence counts against it.
pub const START_GRACE: Duration = Duration::from_secs(10);
/// A restarted worker that exits again is restarted no sooner than this after its last start.
pub const RESTART_BACKOFF: Duration = Duration::from_secs(1);
/// A fleet-thread iteration further than this from the one before is a gap in the supervisor's
/// own hearing (SIGSTOP, a stalled host), not silence of the workers.
pub const THREAD_GAP: Duration = Duration::from_millis(LOST_AFTER.as_millis() as u64 / 2);

/// What the supervisor knows of one worker's liveness.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Liveness {
    /// when the worker was (re)started or re-attached
    pub started: Instant,
    /// when its last state batch arrived (none since its start)
    pub last_state: Option<Instant>,
    /// it was restarted after a loss and has sent no state since: its robots' loss is not news
    pub restarting: bool,
}

/// Why a worker is lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reason {
    /// its process exited
    Exited(ExitStatus),
    /// no state for longer than its allowance ([`LOST_AFTER`], or [`START_GRACE`] before its
    /// first state)
    Silent,
}

impl std::fmt::Display for Reason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Exited(status) => write!(f, "{status}"),
            Self::Silent => f.write_str("state stream silent"),
        }
    }
}

/// The supervisor's verdict on a worker at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// (re)started, no state yet, within its grace: wait
    Starting,
    /// states arriving: nothing to do
    Up,
    /// newly lost: mark its robots lost, tell the missions, restart it now
    Lost(Reason),
    /// a restart that failed (exited or silent before its first state): restart it again now,
    /// without new loss events
    RestartNow(Reason),
    /// a restart that failed within [`RESTART_BACKOFF`] of its start: wait
    BackOff(Reason),
}

impl Liveness {
    /// A worker (re)started or re-attached at `now`, not yet heard from.
    pub fn new(now: Instant) -> Self {
        Self {
            started: now,
            last_state: None,
            restarting: false,
        }
    }

    /// A state batch arrived at `now`.
    pub fn on_state(&mut self, now: Instant) {
        self.last_state = Some(now);
        self.restarting = false;
    }

    /// The worker was restarted (after a loss) at `now`.
    pub fn on_restart(&mut self, now: Instant) {
        *self = Self {
            started: now,
            last_state: None,
            restarting: true,
        };
    }

    /// The fleet thread did not run until `now` (see [`thread_gap`]): the worker's silence counts
    /// from `now`. A worker not yet heard from keeps its start (its grace is long).
    pub fn forgive_gap(&mut self, now: Instant) {
        if let Some(t) = self.last_state.as_mut() {
            *t = now;
        }
    }

    /// Time from the last state to `now` (none before the first state).
    pub fn silence(&self, now: Instant) -> Option<Duration> {
        self.last_state.map(|t| now.saturating_duration_since(t))
    }
}

/// The verdict on a worker with liveness `w` at `now`; `exited` is its process's exit status if
/// it has exited (a re-attached worker, not our child, never has one: only silence counts).
pub fn verdict(w: &Liveness, exited: Option<ExitStatus>, now: Instant) -> Verdict {
    let (since, allowance) = match w.last_state {
        Some(t) => (t, LOST_AFTER),
        None => (w.started, START_GRACE),
    };
    let reason = match exited {
        Some(status) => Reason::Exited(status),
        None if now.saturating_duration_since(since) > allowance => Reason::Silent,
        None if w.last_state.is_some() => return Verdict::Up,
        None => return Verdict::Starting,
    };
    if !w.restarting {
        Verdict::Lost(reason)
    } else if now.saturating_duration_since(w.started) < RESTART_BACKOFF {
        Verdict::BackOff(reason)
    } else {
        Verdict::RestartNow(reason)
    }
}

/// The verdict on a remote worker (on another host: `super::remote`) with liveness `w` at
/// `now`. The mothership never starts one, so there is no grace to run out and no restart: it is
/// `Starting` until its first state (or, once lost, until it is heard from again), and lost when
/// its states stop for longer than `lost_after` — long enough for a cut of the radio link that
/// its robots ride out holding position (`sim-worker run --link-return-after-s`).
pub fn verdict_remote(w: &Liveness, lost_after: Duration, now: Instant) -> Verdict {
    match w.last_state {
        None => Verdict::Starting,
        Some(t) if now.saturating_duration_since(t) > lost_after => Verdict::Lost(Reason::Silent),
        Some(_) => Verdict::Up,
    }
}

/// The gap since the fleet thread's previous iteration at `last_iteration`, if it is longer
/// than [`THREAD_GAP`].
pub fn thread_gap(last_iteration: Instant, now: Instant) -> Option<Duration> {
    let gap = now.saturating_duration_since(last_iteration);
    (gap > THREAD_GAP).then_some(gap)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::process::ExitStatusExt;

    const NS: Duration = Duration::from_nanos(1);

    fn killed() -> ExitStatus {
        ExitStatus::from_raw(9) // terminated by SIGKILL
    }

    /// A worker started at `t0` that sent its last state at `t0 + 1 s`.
    fn up(t0: Instant) -> (Liveness, Instant) {
        let mut w = Liveness::new(t0);
        let last = t0 + Duration::from_secs(1);
        w.on_state(last);
        (w, last)
    }

    #[test]
    fn silent_exactly_lost_after_is_up_one_ns_more_is_lost() {
        let t0 = Instant::now();
        let (w, last) = up(t0);
        assert_eq!(verdict(&w, None, last), Verdict::Up);
        assert_eq!(verdict(&w, None, last + LOST_AFTER), Verdict::Up);
        assert_eq!(
            verdict(&w, None, last + LOST_AFTER + NS),
            Verdict::Lost(Reason::Silent)
        );
        assert_eq!(w.silence(last + LOST_AFTER), Some(LOST_AFTER));
    }

    #[test]
    fn a_never_up_worker_has_exactly_start_grace() {
        let t0 = Instant::now();
        let w = Liveness::new(t0);
        assert_eq!(verdict(&w, None, t0), Verdict::Starting);
        // long past LOST_AFTER, but no state yet: still starting
        assert_eq!(verdict(&w, None, t0 + LOST_AFTER * 2), Verdict::Starting);
        assert_eq!(verdict(&w, None, t0 + START_GRACE), Verdict::Starting);
        assert_eq!(
            verdict(&w, None, t0 + START_GRACE + NS),
            Verdict::Lost(Reason::Silent)
        );
        assert_eq!(w.silence(t0 + START_GRACE), None);
    }

    #[test]
    fn an_exited_process_is_lost_at_once_up_or_starting() {
        let t0 = Instant::now();
        let (w, last) = up(t0);
        assert_eq!(
            verdict(&w, Some(killed()), last),
            Verdict::Lost(Reason::Exited(killed()))
        );
        let fresh = Liveness::new(t0);
        assert_eq!(
            verdict(&fresh, Some(killed()), t0),
            Verdict::Lost(Reason::Exited(killed()))
        );
        assert_eq!(Reason::Silent.to_string(), "state stream silent");
        assert_eq!(Reason::Exited(killed()).to_string(), "signal: 9 (SIGKILL)");
    }

    #[test]
    fn a_restart_that_dies_backs_off_until_restart_backoff_then_restarts_again() {
        let t0 = Instant::now();
        let mut w = Liveness::new(t0);
        w.on_restart(t0);
        assert_eq!(verdict(&w, None, t0), Verdict::Starting);
        let dead = Some(killed());
        let why = Reason::Exited(killed());
        assert_eq!(verdict(&w, dead, t0), Verdict::BackOff(why));
        assert_eq!(
            verdict(&w, dead, t0 + RESTART_BACKOFF - NS),
            Verdict::BackOff(why)
        );
        assert_eq!(
            verdict(&w, dead, t0 + RESTART_BACKOFF),
            Verdict::RestartNow(why)
        );
        // restarted again: the back-off counts from the new start
        let t1 = t0 + RESTART_BACKOFF;
        w.on_restart(t1);
        assert_eq!(verdict(&w, dead, t1 + NS), Verdict::BackOff(why));
        // a restart that never sends a state is restarted again after its grace, no news
        assert_eq!(
            verdict(&w, None, t1 + START_GRACE + NS),
            Verdict::RestartNow(Reason::Silent)
        );
    }

    #[test]
    fn a_restart_that_sent_a_state_then_dies_is_news_again() {
        let t0 = Instant::now();
        let mut w = Liveness::new(t0);
        w.on_restart(t0);
        w.on_state(t0 + Duration::from_millis(300));
        assert!(!w.restarting);
        assert_eq!(
            verdict(&w, Some(killed()), t0 + Duration::from_millis(400)),
            Verdict::Lost(Reason::Exited(killed()))
        );
    }

    #[test]
    fn a_stalled_clock_is_forgiven_but_an_exit_still_counts() {
        let t0 = Instant::now();
        let (mut w, last) = up(t0);
        // the fleet thread ran last at `last` and again 3 s later
        let resumed = last + Duration::from_secs(3);
        assert_eq!(thread_gap(last, resumed), Some(Duration::from_secs(3)));
        // without forgiving the gap, a healthy worker would be lost
        assert_eq!(verdict(&w, None, resumed), Verdict::Lost(Reason::Silent));
        w.forgive_gap(resumed);
        assert_eq!(verdict(&w, None, resumed), Verdict::Up);
        assert_eq!(verdict(&w, None, resumed + LOST_AFTER), Verdict::Up);
        assert_eq!(
            verdict(&w, None, resumed + LOST_AFTER + NS),
            Verdict::Lost(Reason::Silent)
        );
        assert_eq!(
            verdict(&w, Some(killed()), resumed),
            Verdict::Lost(Reason::Exited(killed()))
        );
        // a worker not yet heard from keeps its start
        let mut fresh = Liveness::new(t0);
        fresh.forgive_gap(resumed);
        assert_eq!(fresh, Liveness::new(t0));
    }

    #[test]
    fn a_remote_worker_waits_to_join_is_lost_only_after_its_allowance_and_is_waited_for_again() {
        let t0 = Instant::now();
        let allow = Duration::from_secs(6);
        let mut w = Liveness::new(t0);
        // never heard from: waited for, however long
        assert_eq!(
            verdict_remote(&w, allow, t0 + START_GRACE * 10),
            Verdict::Starting
        );
        w.on_state(t0);
        assert_eq!(verdict_remote(&w, allow, t0 + allow), Verdict::Up);
        // silent well past LOST_AFTER but within its allowance: a cut it rides out
        assert_eq!(verdict_remote(&w, allow, t0 + LOST_AFTER * 5), Verdict::Up);
        assert_eq!(
            verdict_remote(&w, allow, t0 + allow + NS),
            Verdict::Lost(Reason::Silent)
        );
        // lost: waited for (no restart, no second loss) until it is heard from again
        w.on_restart(t0 + allow + NS);
        assert_eq!(
            verdict_remote(&w, allow, t0 + allow * 100),
            Verdict::Starting
        );
        w.on_state(t0 + allow * 100);
        assert!(!w.restarting);
        assert_eq!(verdict_remote(&w, allow, t0 + allow * 100), Verdict::Up);
    }

    #[test]
    fn a_thread_gap_is_longer_than_half_lost_after() {
        let t = Instant::now();
        assert_eq!(THREAD_GAP, LOST_AFTER / 2);
        assert_eq!(thread_gap(t, t), None);
        assert_eq!(thread_gap(t, t + THREAD_GAP), None);
        assert_eq!(thread_gap(t, t + THREAD_GAP + NS), Some(THREAD_GAP + NS));
        // a clock read before the last iteration (it cannot go back, but never panics)
        assert_eq!(thread_gap(t + THREAD_GAP * 4, t), None);
    }
}
