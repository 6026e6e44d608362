//! Headless, the simulation waits for the mission manager where it decides.
//!
//! The mission manager dispatches in rounds on the wall clock (20 Hz) and whenever the fleet
//! tells it something happened. At a time scale that is a few milliseconds of wall time, a
//! tenth of a second of sim time at 20×. Headless, the robots run as fast as the cores allow,
//! so 50 ms of wall time was seconds of sim time: a robot back from a run sat idle that long
//! before its next one, the mission took longer headless than at 20×, and with a dock's queue
//! the same mission came out different (issue 13).
//!
//! So, headless, each time the fleet thread sees something the mission manager acts on (a robot
//! gone idle, a robot event), it publishes the snapshot, asks for a round ([`RoundSync::ask`])
//! and holds the lockstep's limit where it is until the mission manager has taken that round
//! ([`RoundSync::answer`]) and its commands are on their way. The robots wait in sim time, not
//! the other way round. A mission manager that does not answer within [`ROUND_TIMEOUT`] (or is
//! not attached, as in the fleet's own tests) holds nobody.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use tokio::sync::Notify;

/// How long the fleet thread waits for an answer before it goes on with its loop (the robots
/// stay held until the answer comes, up to [`ROUND_TIMEOUT`]).
pub const ROUND_WAIT: Duration = Duration::from_millis(5);
/// A round not answered in this much wall time lets the robots go on (and is logged).
pub const ROUND_TIMEOUT: Duration = Duration::from_secs(2);

/// The fleet thread's asks and the mission manager's answers (module docs).
#[derive(Debug, Default)]
pub struct RoundSync {
    /// a mission manager is running and answers
    attached: AtomicBool,
    /// rounds asked for, counted
    asked: AtomicU64,
    /// the last ask the mission manager has taken a round after
    answered: AtomicU64,
    /// wakes the mission manager
    wake: Notify,
}

impl RoundSync {
    /// The mission manager starts (`true`) or stops answering.
    pub fn attach(&self, on: bool) {
        self.attached.store(on, Ordering::SeqCst);
    }

    /// Whether a mission manager answers.
    pub fn attached(&self) -> bool {
        self.attached.load(Ordering::SeqCst)
    }

    /// The fleet thread, after publishing the snapshot that shows what happened: asks for a
    /// round; returns the ask's number.
    pub fn ask(&self) -> u64 {
        let n = self.asked.fetch_add(1, Ordering::SeqCst) + 1;
        self.wake.notify_one();
        n
    }

    /// The mission manager, before its round: the latest ask its round will answer.
    pub fn latest(&self) -> u64 {
        self.asked.load(Ordering::SeqCst)
    }

    /// The mission manager, after its round (its commands sent): ask `n` is answered.
    pub fn answer(&self, n: u64) {
        self.answered.fetch_max(n, Ordering::SeqCst);
    }

    /// Whether ask `n` has been answered.
    pub fn is_answered(&self, n: u64) -> bool {
        self.answered.load(Ordering::SeqCst) >= n
    }

    /// Resolves when the fleet asks for a round.
    pub async fn asked(&self) {
        self.wake.notified().await;
    }
}

/// The fleet thread's side: the round it waits for, if any.
#[derive(Debug, Default)]
pub struct Hold {
    /// (ask number, the lockstep's base when asked [s], when asked)
    pending: Option<(u64, f64, Instant)>,
}

impl Hold {
    /// Asks `sync` for a round, holding the lockstep at `common_s` (or where an earlier
    /// unanswered ask held it); returns the ask's number.
    pub fn ask(&mut self, sync: &RoundSync, common_s: f64, now: Instant) -> u64 {
        let n = sync.ask();
        let (at, since) = match self.pending {
            Some((_, at, since)) => (at.min(common_s), since),
            None => (common_s, now),
        };
        self.pending = Some((n, at, since));
        n
    }

    /// The base the lockstep's limit may go from now: `common_s`, or less while a round is
    /// awaited.
    pub fn base(&mut self, sync: &RoundSync, common_s: Option<f64>, now: Instant) -> Option<f64> {
        let Some((n, at, since)) = self.pending else {
            return common_s;
        };
        if sync.is_answered(n) || !sync.attached() {
            self.pending = None;
            return common_s;
        }
        if now.duration_since(since) > ROUND_TIMEOUT {
            tracing::warn!(
                "the mission manager took no round for {ROUND_TIMEOUT:?}: the robots go on \
                 without it"
            );
            self.pending = None;
            return common_s;
        }
        common_s.map(|c| c.min(at))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lockstep_is_held_until_the_round_is_answered_and_not_past_the_timeout() {
        let sync = RoundSync::default();
        let mut hold = Hold::default();
        let t0 = Instant::now();
        // nothing asked: the lockstep goes from the common instant (a `None` here would lift
        // the lockstep altogether: the workers ran unbounded and drifted apart)
        assert_eq!(hold.base(&sync, Some(9.0), t0), Some(9.0));
        // no mission manager: nobody is held
        hold.ask(&sync, 10.0, t0);
        assert_eq!(hold.base(&sync, Some(12.0), t0), Some(12.0));
        sync.attach(true);
        hold.ask(&sync, 10.0, t0);
        assert_eq!(hold.base(&sync, Some(12.0), t0), Some(10.0));
        // a second ask before the answer keeps the first one's base
        hold.ask(&sync, 11.0, t0);
        let n = sync.latest();
        sync.answer(n - 1);
        assert_eq!(hold.base(&sync, Some(12.0), t0), Some(10.0));
        sync.answer(n);
        assert_eq!(hold.base(&sync, Some(12.0), t0), Some(12.0));
        assert_eq!(
            hold.base(&sync, Some(12.5), t0),
            Some(12.5),
            "answered: still locked"
        );
        // a mission manager that never answers holds for ROUND_TIMEOUT at most
        hold.ask(&sync, 13.0, t0);
        assert_eq!(hold.base(&sync, Some(14.0), t0), Some(13.0));
        let late = t0 + ROUND_TIMEOUT + Duration::from_millis(1);
        assert_eq!(hold.base(&sync, Some(14.0), late), Some(14.0));
    }
}
