//! Reactive collision avoidance between robots: a COLREGs-style layer over the pure pursuit,
//! after MOOS-IvP's avoid-collision behaviour (closest point of approach, roles by the rules)
//! and velocity-obstacle planners (Kuwata et al., IEEE J. Oceanic Eng. 39(1), 2014).
//!
//! **Seeing.** The robot is told, at about 20 Hz, the recent states of the robots near it
//! ([`Neighbour`]; the [`MAX_NEIGHBOURS`] nearest are kept). Every control step each one is
//! extrapolated to the robot's own time at its velocity, then predicted along its intent: the
//! point it steers for and the two waypoints after it, in straight legs at its speed over ground,
//! then on along the last (a sweeper's lane end, its turn and its next lane); one that shows no
//! intent, or moves slower than `stationary_mps`, is held at its velocity. The robot itself is predicted
//! on its path at the guidance's cruise speed, from abreast of where it is; under a manoeuvre, as
//! two straight legs: sideways onto the shifted path (at the rate the shift is ramped, plus a
//! look-ahead distance for the pursuit to settle), then along it. Each leg's closest point of
//! approach (CPA) is solved in closed form. The gap there is the centres' distance less the
//! other hull's half-extent along the line between them and the robot's own half-diagonal (it
//! turns as it manoeuvres): a lower bound of the hull-to-hull distance. A gap below
//! `safety_distance_m + margin_m` within `horizon_s` is a conflict and opens an encounter.
//!
//! **Who acts.** An encounter is judged when it opens, and the role held until it closes (a
//! manoeuvre changes the bearings it was judged on):
//! - Rule 18: a neighbour that is `restricted` (sweeping, unloading, holding station) or
//!   stationary is kept clear of by a robot that is not; a restricted robot stands on for one
//!   that is not; two restricted robots are equals. This is judged again every step (a
//!   stationary robot may set off).
//! - Rule 14, head-on (each within 22.5° of the other's bow): both shift to starboard.
//! - Rule 13, overtaking (coming up from more than 22.5° abaft the other's beam): the overtaker
//!   keeps clear on the side of the other's track it is on (on the track: to port, leaving the
//!   other to starboard, so that the other's own last-moment action, to starboard, opens the
//!   range); the overtaken stands on.
//! - Rule 15, crossing: the robot that has the other on its starboard side gives way, never to
//!   port (it slows down to pass astern); the other stands on. When each has the other on its
//!   port side, both give way: a tie never leaves both standing on.
//! - Rule 17: a robot that stands on acts too when the give-way one has not made it safe by the
//!   time the CPA is `close_quarters_s` away or the gap is down to `close_quarters_m`, never
//!   shifting to port for a crossing robot on its port side.
//!
//! **How it acts.** By shifting the path sideways (the segment being followed, both ends: the
//! pure pursuit holds a parallel lane, and rejoins the path when the shift is ramped out) and
//! by scaling the speed reference (and the yaw-rate reference with it: the same curvature).
//! Candidates: shifts of `max_offset_m · i / 8`, i = −8…8, times four speed factors from 1 to
//! `min_speed_factor`. The cheapest safe one is taken: 1 per shift step, 1 per speed step (10 for
//! an overtaker: following is not passing), 100 on a side the rules forbid, 4 for changing
//! sides within an encounter; it must also not bring any other neighbour closer than the path
//! would. The manoeuvre under way is kept unless another is cheaper by more than a step. A
//! slower candidate is judged over as much path, not as much time (`horizon_s` / factor):
//! slowing down only puts off what sits on the path. When nothing is safe, the least short. An
//! encounter closes, and its manoeuvre is released, when the path clears it by
//! `release_margin_m` more and the gap has opened as far; the shift and the speed factor are
//! ramped both ways (`offset_rate_mps`, `speed_rate_per_s`). With no neighbours and nothing left
//! to ramp out, none of this runs: the control step is the paper's, bit for bit.
//!
//! **Parameters** ([`AvoidParams`], defaults): safety distance 2 m, margin 1 m, release margin
//! 1 m, horizon 20 s, close quarters 8 s or 10 m, shifts up to 12 m ramped at 1.5 m/s, speed
//! down to 0.2 of the guidance's at 0.5 per second, stationary below 0.2 m/s, samples
//! extrapolated up to 1 s.
//!
//! **Limits.** Neighbours beyond the [`MAX_NEIGHBOURS`] nearest are not seen. A neighbour's
//! intent is straight legs at its present speed: the arcs of its turns, its accelerations and the
//! shifts its own avoidance makes later are not in it (one without intent is held at its
//! velocity; its turn shows only as its samples change), the robot's own manoeuvre is
//! a two-leg sketch of what the pure pursuit does, the path is taken as straight beyond the
//! segment being followed, and the current is not added to the robot's own velocity. A
//! neighbour that breaks the rules is met by Rule 17 only, late: a head-on one that holds its
//! course, closing at 4 m/s, needs about 40 m of warning to be cleared alone, and nothing keeps
//! clear of one that turns into the robot. A neighbour within a shift's width of the robot's
//! final waypoint leaves it arriving off that waypoint by up to the shift (the pure pursuit's
//! crossing rule ends the path where it passes it). The neighbours' `t_s` must be on the robot's
//! own clock; a sample is extrapolated at most `max_extrapolation_s`, so an older one is taken as
//! it was then.

use serde::{Deserialize, Serialize};
use skimmer_proto::traffic::{
    DEFAULT_SAFETY_DISTANCE_M, HULL_BEAM_M, HULL_LENGTH_M, HULL_RADIUS_M, HullPose,
};
use std::f64::consts::FRAC_1_SQRT_2;

/// How many neighbours a robot keeps track of (the nearest, when told of more).
pub const MAX_NEIGHBOURS: usize = 8;

/// How many of its path's points a neighbour's intent holds (as the mothership relays it).
pub use skimmer_proto::shm::INTENT_POINTS;

/// Steps of path offset on each side: the candidates are `max_offset_m · i / OFFSET_STEPS`.
const OFFSET_STEPS: usize = 8;
/// Speed factors tried: 1 down to `min_speed_factor`, evenly.
const SPEED_STEPS: usize = 4;
/// Within this of each other's bow, two robots meet head-on (Rule 14) [rad] (22.5°).
const HEAD_ON_RAD: f64 = std::f64::consts::PI / 8.0;
/// Coming up from more than this off the other's bow (22.5° abaft its beam) is overtaking
/// (Rule 13) [rad] (112.5°).
const ABAFT_BEAM_RAD: f64 = 5.0 * std::f64::consts::PI / 8.0;
/// An overtaker this close to the other's track counts as on it [m].
const ON_TRACK_M: f64 = 0.5;
/// A robot this close to the lane it is to follow is on it: no approach to check [m].
const ON_LANE_M: f64 = 0.5;
/// Cost of a manoeuvre to the side the rules forbid: more than any allowed one.
const FORBIDDEN: f64 = 100.0;
/// Cost of changing sides in an encounter.
const SIDE_SWITCH: f64 = 4.0;
/// Scores of unsafe candidates start here, plus 100 per metre of missing gap.
const UNSAFE: f64 = 1.0e4;
/// How often the neighbours are judged and the manoeuvre chosen, as often as the mothership
/// relays them (what is applied is ramped every step) [s].
pub const DECISION_PERIOD_S: f64 = 0.05;

/// A robot nearby, as the mothership relays it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Neighbour {
    /// stable id (the robot id): an encounter's role is kept by it
    pub key: u32,
    /// sim time of the sample, on the receiving robot's clock [s]
    pub t_s: f64,
    /// east [m]
    pub x: f64,
    /// north [m]
    pub y: f64,
    /// heading [rad, counter-clockwise from east]
    pub theta: f64,
    /// yaw rate [rad/s, counter-clockwise]: the brake counts the swing of its bow and stern
    /// towards the robot
    pub omega_rad_s: f64,
    /// velocity over ground, east [m/s]
    pub vx_mps: f64,
    /// velocity over ground, north [m/s]
    pub vy_mps: f64,
    /// sweeping, unloading or holding station: restricted in its ability to manoeuvre, others
    /// keep clear of it (COLREGs Rule 18 analogue)
    pub restricted: bool,
    /// its intent, over ground: the point it steers for (its target waypoint, shifted as its own
    /// avoidance shifts it) and the [`INTENT_POINTS`]` − 1` waypoints after (the last repeated
    /// at the path's end); `None` without a path. It is predicted along them, not held at its
    /// velocity: a sweeper's turn at its lane's end onto the next lane is on its path
    pub intent: Option<[[f64; 2]; INTENT_POINTS]>,
}

impl Neighbour {
    /// Where it is at `t_s` (the receiving robot's clock): its sample extrapolated at its
    /// velocity, at most `max_extrapolation_s` (an older one is taken as it was then) [m].
    #[inline]
    pub fn position_at(&self, t_s: f64, max_extrapolation_s: f64) -> [f64; 2] {
        let at = self.pose_at(t_s, max_extrapolation_s);
        [at.x, at.y]
    }

    /// Its hull at `t_s`: [`Self::position_at`], the heading turned on at its yaw rate as long.
    #[inline]
    pub fn pose_at(&self, t_s: f64, max_extrapolation_s: f64) -> HullPose {
        let age = (t_s - self.t_s).clamp(0.0, max_extrapolation_s);
        HullPose {
            x: self.x + self.vx_mps * age,
            y: self.y + self.vy_mps * age,
            theta: self.theta + self.omega_rad_s * age,
        }
    }

    /// Whether every number is finite (others are dropped, not avoided).
    pub fn is_finite(&self) -> bool {
        [
            self.t_s,
            self.x,
            self.y,
            self.theta,
            self.omega_rad_s,
            self.vx_mps,
            self.vy_mps,
        ]
        .iter()
        .chain(self.intent.iter().flatten().flatten())
        .all(|v| v.is_finite())
    }
}

/// Collision-avoidance parameters; `Default` is the fleet's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AvoidParams {
    /// hull-to-hull distance to keep [m]
    pub safety_distance_m: f64,
    /// planned on top of the safety distance, for what a constant-velocity prediction misses
    /// (the robot's own turn and slowing, the samples' age) [m]
    pub margin_m: f64,
    /// once in an encounter, the gap the path must clear by before the manoeuvre is released,
    /// on top of the other two (hysteresis) [m]
    pub release_margin_m: f64,
    /// how far ahead closest approaches count, at the path's speed [s]
    pub horizon_s: f64,
    /// Rule 17: a robot that stands on acts when the closest approach is this near in time [s]
    pub close_quarters_s: f64,
    /// or when the gap is this small already (an encounter that closes slowly) [m]
    pub close_quarters_m: f64,
    /// the largest sideways shift of the path, either side [m]
    pub max_offset_m: f64,
    /// how fast the shift is applied and released [m/s]
    pub offset_rate_mps: f64,
    /// the slowest the robot goes, as a fraction of the guidance's speed (above 0: it never
    /// stops and waits) [1]
    pub min_speed_factor: f64,
    /// how fast the speed factor changes [1/s]
    pub speed_rate_per_s: f64,
    /// a neighbour slower than this over ground is stationary: kept clear of [m/s]
    pub stationary_mps: f64,
    /// a neighbour's sample is extrapolated at most this far [s]
    pub max_extrapolation_s: f64,
    /// the brake ([`crate::guidance::brake`]): the deceleration its closing speeds are worked
    /// out for, well within what the hull does (its surge drag alone stops it at several m/s²)
    /// [m/s²]
    pub brake_decel_mps2: f64,
    /// the brake stops this far outside the safety distance [m]
    pub brake_margin_m: f64,
    /// the brake's allowance for the speed loop's lag and the neighbours' age [s]
    pub brake_lag_s: f64,
}

impl Default for AvoidParams {
    fn default() -> Self {
        Self {
            safety_distance_m: DEFAULT_SAFETY_DISTANCE_M,
            margin_m: 1.0,
            release_margin_m: 1.0,
            horizon_s: 20.0,
            close_quarters_s: 8.0,
            close_quarters_m: 10.0,
            max_offset_m: 12.0,
            offset_rate_mps: 1.5,
            min_speed_factor: 0.2,
            speed_rate_per_s: 0.5,
            stationary_mps: 0.2,
            max_extrapolation_s: 1.0,
            brake_decel_mps2: 1.0,
            brake_margin_m: 0.5,
            brake_lag_s: 0.25,
        }
    }
}

impl AvoidParams {
    /// Checks every field; `prefix` names the object in the error.
    pub fn validate(&self, prefix: &str) -> Result<(), crate::ConfigError> {
        use crate::config::{finite_positive, finite_positive_or_zero};
        finite_positive(prefix, "safety_distance_m", self.safety_distance_m)?;
        finite_positive_or_zero(prefix, "margin_m", self.margin_m)?;
        finite_positive_or_zero(prefix, "release_margin_m", self.release_margin_m)?;
        finite_positive(prefix, "horizon_s", self.horizon_s)?;
        finite_positive_or_zero(prefix, "close_quarters_s", self.close_quarters_s)?;
        finite_positive_or_zero(prefix, "close_quarters_m", self.close_quarters_m)?;
        finite_positive(prefix, "max_offset_m", self.max_offset_m)?;
        finite_positive(prefix, "offset_rate_mps", self.offset_rate_mps)?;
        finite_positive(prefix, "min_speed_factor", self.min_speed_factor)?;
        if self.min_speed_factor > 1.0 {
            return Err(crate::ConfigError::invalid(
                prefix,
                "min_speed_factor",
                format!("must not exceed 1, got {}", self.min_speed_factor),
            ));
        }
        finite_positive(prefix, "speed_rate_per_s", self.speed_rate_per_s)?;
        finite_positive_or_zero(prefix, "stationary_mps", self.stationary_mps)?;
        finite_positive_or_zero(prefix, "max_extrapolation_s", self.max_extrapolation_s)?;
        finite_positive(prefix, "brake_decel_mps2", self.brake_decel_mps2)?;
        finite_positive_or_zero(prefix, "brake_margin_m", self.brake_margin_m)?;
        finite_positive_or_zero(prefix, "brake_lag_s", self.brake_lag_s)
    }
}

/// What an encounter is, from the robot's side: who acts follows from it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Situation {
    /// Rule 14: both shift to starboard
    HeadOn,
    /// Rule 15, the other on our starboard side (or a tie): give way, passing astern of it
    CrossingGiveWay,
    /// Rule 15, the other on our port side: stand on (Rule 17 at close quarters)
    CrossingStandOn,
    /// Rule 13, we overtake: keep clear, passing it on its port side (`to_port`) or starboard
    Overtaking {
        /// pass on the other's port side
        to_port: bool,
    },
    /// Rule 13, we are overtaken: stand on (Rule 17: shift away from the overtaker's side)
    Overtaken {
        /// the overtaker comes up on our port side
        from_port: bool,
    },
    /// Rule 18: the other is restricted or stationary and we are not: keep clear of it
    KeepClear,
    /// Rule 18: we are restricted and the other is not: stand on (Rule 17 at close quarters)
    Privileged,
}

impl Situation {
    /// Whether the robot acts as soon as the conflict is seen (otherwise at close quarters).
    pub fn gives_way(self) -> bool {
        matches!(
            self,
            Self::HeadOn | Self::CrossingGiveWay | Self::Overtaking { .. } | Self::KeepClear
        )
    }

    /// Whether it follows from the robots' status (restricted, stationary), not their geometry.
    fn by_status(self) -> bool {
        matches!(self, Self::KeepClear | Self::Privileged)
    }

    /// Costs of a shift to starboard and to port, and the weight of slowing down.
    fn preference(self) -> (f64, f64, f64) {
        match self {
            Self::HeadOn | Self::CrossingGiveWay | Self::CrossingStandOn => (0.0, FORBIDDEN, 1.0),
            Self::Overtaking { to_port: true } => (2.0, 0.0, 10.0),
            Self::Overtaking { to_port: false } => (0.0, 2.0, 10.0),
            Self::Overtaken { from_port: true } => (0.0, FORBIDDEN, 1.0),
            Self::Overtaken { from_port: false } => (FORBIDDEN, 0.0, 1.0),
            Self::KeepClear | Self::Privileged => (0.0, 1.0, 1.0),
        }
    }
}

/// An open encounter: a neighbour in conflict, and the role judged when it was first seen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encounter {
    /// the neighbour's key
    pub key: u32,
    /// what it is
    pub situation: Situation,
}

/// The robot as the avoidance sees it in one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OwnShip {
    /// sim time [s]
    pub t_s: f64,
    /// position over ground [m]
    pub position: [f64; 2],
    /// the foot of the perpendicular from the robot on its path's line, over ground [m]
    pub path_point: [f64; 2],
    /// the path's direction there (unit vector)
    pub path_dir: [f64; 2],
    /// the pure pursuit's look-ahead distance [m]
    pub lookahead_m: f64,
    /// the speed the path is sailed at: the guidance's cruise speed [m/s]
    pub speed_mps: f64,
    /// whether the robot is itself restricted in its ability to manoeuvre
    pub restricted: bool,
    /// keep to the path: only slow down, never shift it (a robot sweeping a lane: a shift
    /// leaves a strip of the lane unswept)
    pub keep_track: bool,
}

/// One straight leg of a neighbour's predicted motion.
#[derive(Debug, Clone, Copy, Default)]
struct Leg {
    v: [f64; 2],
    axis: [f64; 2],
}

/// A manoeuvre: the path shifted by `offset` steps to starboard (negative: to port), and a
/// speed step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Manoeuvre {
    offset: i8,
    speed: u8,
}

const ON_PATH: Manoeuvre = Manoeuvre {
    offset: 0,
    speed: 0,
};

/// A neighbour at the robot's time.
#[derive(Debug, Clone, Copy, Default)]
struct Seen {
    /// from the robot to it [m]
    r: [f64; 2],
    /// its predicted motion: velocity [m/s] and hull axis (a unit vector) on each leg, leg `k`
    /// until `until_s[k]` after now (the last held); held at its velocity when it shows no
    /// intent
    legs: [Leg; INTENT_POINTS + 1],
    until_s: [f64; INTENT_POINTS],
    /// the clearance it must be passed with [m]
    clear_m: f64,
    /// counts in full (an encounter the robot acts in), or only where a manoeuvre brings it
    /// closer than the path would (by `path_shortfall_m`)
    acting: bool,
    path_shortfall_m: f64,
}

/// The avoidance layer's state: open encounters, the chosen manoeuvre, and what is applied.
#[derive(Debug, Clone)]
pub struct Avoidance {
    params: AvoidParams,
    /// one step of offset between candidates [m]
    step_m: f64,
    speed_factors: [f64; SPEED_STEPS],
    encounters: [Encounter; MAX_NEIGHBOURS],
    n_encounters: usize,
    target: Manoeuvre,
    /// the side committed to in this encounter (+1 starboard, −1 port, 0 none yet)
    side: i8,
    /// the path's shift applied now [m, positive to starboard]
    applied_offset_m: f64,
    applied_speed: f64,
    /// when the next decision is due [s]
    next_decision_s: f64,
}

impl Avoidance {
    /// Avoidance with these parameters (validated by the caller).
    pub fn new(params: AvoidParams) -> Self {
        let mut speed_factors = [1.0; SPEED_STEPS];
        for (i, k) in speed_factors.iter_mut().enumerate() {
            let f = i as f64 / (SPEED_STEPS - 1) as f64;
            *k = 1.0 - f * (1.0 - params.min_speed_factor);
        }
        Self {
            params,
            step_m: params.max_offset_m / OFFSET_STEPS as f64,
            speed_factors,
            encounters: [Encounter {
                key: 0,
                situation: Situation::KeepClear,
            }; MAX_NEIGHBOURS],
            n_encounters: 0,
            target: ON_PATH,
            side: 0,
            applied_offset_m: 0.0,
            applied_speed: 1.0,
            next_decision_s: f64::NEG_INFINITY,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &AvoidParams {
        &self.params
    }

    /// Whether anything is applied or open: a robot with no neighbours still steps this layer
    /// until it has released its manoeuvre.
    pub fn is_active(&self) -> bool {
        self.applied_offset_m != 0.0 || self.applied_speed != 1.0 || self.n_encounters > 0
    }

    /// The open encounters.
    pub fn encounters(&self) -> &[Encounter] {
        &self.encounters[..self.n_encounters]
    }

    /// How far the path is shifted now [m, positive to starboard of its direction].
    #[inline]
    pub fn offset_m(&self) -> f64 {
        self.applied_offset_m
    }

    /// The factor applied to the guidance's speed (and yaw-rate) references now.
    pub fn speed_factor(&self) -> f64 {
        self.applied_speed
    }

    /// Drops every encounter and manoeuvre at once (the robot stopped tracking a path).
    pub fn reset(&mut self) {
        *self = Self::new(self.params);
    }

    /// One control step of `dt_s`: every [`DECISION_PERIOD_S`], judges the neighbours and picks
    /// the manoeuvre; every step, ramps what is applied towards it. Allocates nothing.
    pub fn update(&mut self, own: &OwnShip, traffic: &[Neighbour], dt_s: f64) {
        if own.t_s >= self.next_decision_s {
            self.decide(own, traffic);
            self.next_decision_s = own.t_s + DECISION_PERIOD_S - 1e-9;
        }
        self.ramp(dt_s);
    }

    /// Judges the neighbours and picks the manoeuvre.
    fn decide(&mut self, own: &OwnShip, traffic: &[Neighbour]) {
        let p = self.params;
        let clear_m = p.safety_distance_m + p.margin_m;
        // encounters with neighbours no longer told of are closed
        let mut kept = 0;
        for i in 0..self.n_encounters {
            if traffic.iter().any(|n| n.key == self.encounters[i].key) {
                self.encounters[kept] = self.encounters[i];
                kept += 1;
            }
        }
        self.n_encounters = kept;

        let mut seen = [Seen::default(); MAX_NEIGHBOURS];
        let mut n_seen = 0;
        let (mut starboard_cost, mut port_cost, mut slow_weight) = (0.0, 0.0, 1.0f64);
        let mut acting = false;
        for n in traffic.iter().take(MAX_NEIGHBOURS) {
            let at = n.position_at(own.t_s, p.max_extrapolation_s);
            let r = [at[0] - own.position[0], at[1] - own.position[1]];
            let (s, c) = n.theta.sin_cos();
            let (legs, until_s) = predicted_legs(n, at, [c, s], p.stationary_mps);
            let mut nb = Seen {
                r,
                legs,
                until_s,
                clear_m,
                acting: false,
                path_shortfall_m: 0.0,
            };
            let open = self.encounters().iter().position(|e| e.key == n.key);
            if open.is_some() {
                nb.clear_m += p.release_margin_m;
            }
            let (shortfall, t_cpa) = self.shortfall_m(own, &nb, ON_PATH);
            let gap_now = gap_m(r, nb.legs[0].axis);
            let situation = match open {
                Some(i) if shortfall == 0.0 && gap_now >= nb.clear_m => {
                    // past, and clear: closed
                    self.n_encounters -= 1;
                    self.encounters[i] = self.encounters[self.n_encounters];
                    None
                }
                Some(i) => {
                    // the rules between equals are judged once; whether the other is
                    // restricted or stationary, every step (it may set off)
                    let latched = &mut self.encounters[i].situation;
                    let now = classify(own, n, r, p.stationary_mps);
                    if latched.by_status() || now.by_status() {
                        *latched = now;
                    }
                    Some(*latched)
                }
                None if shortfall > 0.0 => {
                    let situation = classify(own, n, r, p.stationary_mps);
                    self.encounters[self.n_encounters] = Encounter {
                        key: n.key,
                        situation,
                    };
                    self.n_encounters += 1;
                    Some(situation)
                }
                None => None,
            };
            if let Some(s) = situation {
                let close = t_cpa <= p.close_quarters_s || gap_now <= p.close_quarters_m;
                nb.acting = shortfall > 0.0 && (s.gives_way() || close);
                if nb.acting {
                    acting = true;
                    let (sc, pc, w) = s.preference();
                    starboard_cost += sc;
                    port_cost += pc;
                    slow_weight = slow_weight.max(w);
                }
            }
            if !nb.acting {
                // the others: a manoeuvre must not bring them closer than the path would
                nb.path_shortfall_m = if nb.clear_m == clear_m {
                    shortfall
                } else {
                    nb.clear_m = clear_m;
                    self.shortfall_m(own, &nb, ON_PATH).0
                };
            }
            seen[n_seen] = nb;
            n_seen += 1;
        }
        let seen = &seen[..n_seen];

        if !acting {
            self.target = ON_PATH;
            self.side = 0;
        } else {
            // the cheapest safe manoeuvre; the one under way is kept unless another is cheaper
            // by more than a step
            let cost = |m: Manoeuvre| {
                let steps = f64::from(m.offset.unsigned_abs());
                let mut c = steps + slow_weight * f64::from(m.speed);
                if m.offset != 0 {
                    c += if m.offset > 0 {
                        starboard_cost
                    } else {
                        port_cost
                    };
                    if self.side != 0 && m.offset.signum() != self.side {
                        c += SIDE_SWITCH;
                    }
                }
                c
            };
            let score = |m: Manoeuvre, c: f64| {
                let risk = self.risk_m(own, seen, m);
                if risk > 0.0 {
                    UNSAFE + 100.0 * risk + c
                } else {
                    c
                }
            };
            let mut best = (f64::INFINITY, ON_PATH);
            if self.target != ON_PATH {
                best = (score(self.target, cost(self.target) - 1.0), self.target);
            }
            let steps = if own.keep_track {
                0
            } else {
                OFFSET_STEPS as i8
            };
            for step in 0..=steps {
                for sign in [1, -1] {
                    if step == 0 && sign < 0 {
                        continue;
                    }
                    for speed in 0..SPEED_STEPS as u8 {
                        let m = Manoeuvre {
                            offset: step * sign,
                            speed,
                        };
                        let c = cost(m);
                        if c >= best.0 {
                            continue;
                        }
                        let sc = score(m, c);
                        if sc < best.0 {
                            best = (sc, m);
                        }
                    }
                }
            }
            self.target = best.1;
            if self.target.offset != 0 {
                self.side = self.target.offset.signum();
            }
        }
    }

    /// How far the manoeuvre `m` falls short of the clearances [m]: the worst of the
    /// neighbours'; 0 when safe.
    fn risk_m(&self, own: &OwnShip, seen: &[Seen], m: Manoeuvre) -> f64 {
        let mut worst = 0.0f64;
        for nb in seen {
            let short = self.shortfall_m(own, nb, m).0;
            let counted = if nb.acting {
                short
            } else {
                short - nb.path_shortfall_m
            };
            worst = worst.max(counted);
        }
        if worst > 1e-9 { worst } else { 0.0 }
    }

    /// How far the closest approach of `nb` falls short of its clearance when the robot sails
    /// the manoeuvre `m`, and when [m, s]. The robot is taken to move in two straight legs: to
    /// the shifted path, sideways at the rate the shift is ramped (at most at 45°) and a look-ahead
    /// distance later for the pursuit to settle, then along it. A slower manoeuvre is judged
    /// over as much path, not as much time, as the path's speed: slowing down only puts off
    /// what lies on the path.
    fn shortfall_m(&self, own: &OwnShip, nb: &Seen, m: Manoeuvre) -> (f64, f64) {
        let k = self.speed_factors[usize::from(m.speed)];
        let speed = k * own.speed_mps;
        let horizon_s = self.params.horizon_s / k;
        let dir = own.path_dir;
        let starboard = [dir[1], -dir[0]];
        // how far the robot has to go sideways, to starboard
        let now = (own.position[0] - own.path_point[0]) * starboard[0]
            + (own.position[1] - own.path_point[1]) * starboard[1];
        let sideways = self.step_m * f64::from(m.offset) - now;
        let lane_v = [speed * dir[0], speed * dir[1]];
        // the approach to the shifted path: (until [s], velocity [m/s]); none when on it
        let mut approach = (0.0, lane_v);
        if sideways.abs() > ON_LANE_M && speed > 0.0 {
            let rate = self.params.offset_rate_mps.min(speed * FRAC_1_SQRT_2);
            let t = sideways.abs() / rate + own.lookahead_m / speed;
            let across = sideways / t;
            let along = (speed * speed - across * across).sqrt();
            approach = (
                t.min(horizon_s),
                [
                    along * dir[0] + across * starboard[0],
                    along * dir[1] + across * starboard[1],
                ],
            );
        }
        closest_on(nb, approach, lane_v, horizon_s)
    }

    /// Moves what is applied towards the target at the parameters' rates.
    fn ramp(&mut self, dt_s: f64) {
        self.applied_offset_m = approach(
            self.applied_offset_m,
            self.step_m * f64::from(self.target.offset),
            self.params.offset_rate_mps * dt_s,
        );
        self.applied_speed = approach(
            self.applied_speed,
            self.speed_factors[usize::from(self.target.speed)],
            self.params.speed_rate_per_s * dt_s,
        );
    }
}

/// The closest approach of `nb` to a robot that sails at `first_v` [m/s] until `switch_s` [s],
/// then at `lane_v` to `horizon_s`, both moving in straight legs: (how far the gap then falls
/// short of `nb.clear_m` [m], 0 when it never does; its time [s]).
fn closest_on(
    nb: &Seen,
    (switch_s, first_v): (f64, [f64; 2]),
    lane_v: [f64; 2],
    horizon_s: f64,
) -> (f64, f64) {
    let mut worst = (0.0, 0.0);
    let (mut t, mut r) = (0.0, nb.r);
    let (mut on_lane, mut j) = (false, 0);
    while t < horizon_s {
        let (own_end, own_v) = if on_lane {
            (horizon_s, lane_v)
        } else {
            (switch_s, first_v)
        };
        let nb_end = nb.until_s.get(j).copied().unwrap_or(f64::INFINITY);
        let end = own_end.min(nb_end).min(horizon_s);
        let leg = nb.legs[j];
        let w = [leg.v[0] - own_v[0], leg.v[1] - own_v[1]];
        let c = closest_leg(nb.clear_m, leg.axis, r, w, end - t);
        if c.0 > worst.0 {
            worst = (c.0, t + c.1);
        }
        r = [r[0] + w[0] * (end - t), r[1] + w[1] * (end - t)];
        t = end;
        on_lane |= end >= own_end;
        if end >= nb_end && j < INTENT_POINTS {
            j += 1;
        }
    }
    worst
}

/// The closest approach within `duration_s` of a neighbour `r` from the robot whose relative
/// velocity is `w`, hull along `axis`: (how far the gap then falls short of `clear_m` [m], 0 when
/// it does not or the range is not closing; its time [s]).
#[inline]
fn closest_leg(
    clear_m: f64,
    axis: [f64; 2],
    r: [f64; 2],
    w: [f64; 2],
    duration_s: f64,
) -> (f64, f64) {
    let ww = w[0] * w[0] + w[1] * w[1];
    let closing = -(r[0] * w[0] + r[1] * w[1]);
    if ww <= 1e-12 || closing <= 0.0 || duration_s <= 0.0 {
        return (0.0, 0.0);
    }
    let t = (closing / ww).min(duration_s);
    let rc = [r[0] + w[0] * t, r[1] + w[1] * t];
    ((clear_m - gap_m(rc, axis)).max(0.0), t)
}

/// The legs a neighbour now at `at` (extrapolated to the robot's time) with hull `axis` is
/// predicted on, and when each ends [s from now]: along its intent (to the point it steers for,
/// on through the points after, then on along the last leg) at its speed over ground; held at
/// its velocity when it shows none or moves slower than `stationary_mps`.
fn predicted_legs(
    n: &Neighbour,
    at: [f64; 2],
    axis: [f64; 2],
    stationary_mps: f64,
) -> ([Leg; INTENT_POINTS + 1], [f64; INTENT_POINTS]) {
    let v = [n.vx_mps, n.vy_mps];
    let held = Leg { v, axis };
    let speed = v[0].hypot(v[1]);
    let mut legs = [held; INTENT_POINTS + 1];
    let mut until_s = [f64::INFINITY; INTENT_POINTS];
    let Some(points) = n.intent.filter(|_| speed >= stationary_mps) else {
        return (legs, until_s);
    };
    let (mut from, mut t, mut last) = (at, 0.0, held);
    for (k, &to) in points.iter().enumerate() {
        let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
        let d = dx.hypot(dy);
        if d >= 1e-6 {
            let u = [dx / d, dy / d];
            last = Leg {
                v: [speed * u[0], speed * u[1]],
                // the first leg keeps the hull's own axis: it is where the hull is now
                axis: if k == 0 { axis } else { u },
            };
            t += d / speed;
        }
        legs[k] = last;
        until_s[k] = t;
        from = to;
    }
    legs[INTENT_POINTS] = last;
    (legs, until_s)
}

/// The point of the segment `a` → `b`'s line abreast of `position`, and the segment's
/// direction (a unit vector; `heading` for a segment of no length): what [`OwnShip`] wants.
pub fn abreast(
    position: [f64; 2],
    a: [f64; 2],
    b: [f64; 2],
    heading: [f64; 2],
) -> ([f64; 2], [f64; 2]) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = (dx * dx + dy * dy).sqrt();
    let dir = if len > 1e-9 {
        [dx / len, dy / len]
    } else {
        heading
    };
    let along = (position[0] - a[0]) * dir[0] + (position[1] - a[1]) * dir[1];
    ([a[0] + along * dir[0], a[1] + along * dir[1]], dir)
}

/// The segment `a` → `b` shifted `offset_m` to its starboard side (port if negative); a
/// segment of no length is not shifted.
#[inline]
pub fn shift(a: [f64; 2], b: [f64; 2], offset_m: f64) -> ([f64; 2], [f64; 2]) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = (dx * dx + dy * dy).sqrt();
    if len == 0.0 {
        return (a, b);
    }
    // clockwise of the direction of travel
    let (sx, sy) = (offset_m * dy / len, -offset_m * dx / len);
    ([a[0] + sx, a[1] + sy], [b[0] + sx, b[1] + sy])
}

/// `from` moved towards `to` by at most `max_step`, landing on it exactly.
fn approach(from: f64, to: f64, max_step: f64) -> f64 {
    if (to - from).abs() <= max_step {
        to
    } else {
        from + max_step.copysign(to - from)
    }
}

/// A lower bound of the distance between the robot's hull, in any orientation (it turns as it
/// manoeuvres and rejoins its path), and a hull `r` from it along `axis` (a unit vector): the
/// centres' distance less the robot's radius and the other's half-extent along the line
/// between them (the gap along that axis; any axis's is a lower bound) [m].
#[inline]
fn gap_m(r: [f64; 2], axis: [f64; 2]) -> f64 {
    let d = (r[0] * r[0] + r[1] * r[1]).sqrt();
    if d < 1e-9 {
        return -2.0 * HULL_RADIUS_M;
    }
    let u = [r[0] / d, r[1] / d];
    let extent = 0.5 * HULL_LENGTH_M * (u[0] * axis[0] + u[1] * axis[1]).abs()
        + 0.5 * HULL_BEAM_M * (u[0] * axis[1] - u[1] * axis[0]).abs();
    d - HULL_RADIUS_M - extent
}

/// The angle of `v` off the direction `course` [rad, positive to port, in (−π, π]].
pub(crate) fn bearing(course: [f64; 2], v: [f64; 2]) -> f64 {
    let cross = course[0] * v[1] - course[1] * v[0];
    let dot = course[0] * v[0] + course[1] * v[1];
    cross.atan2(dot)
}

/// The encounter with neighbour `n`, `r` from the robot, as the rules judge it.
fn classify(own: &OwnShip, n: &Neighbour, r: [f64; 2], stationary_mps: f64) -> Situation {
    let speed = n.vx_mps.hypot(n.vy_mps);
    if speed < stationary_mps || (n.restricted && !own.restricted) {
        return Situation::KeepClear;
    }
    if own.restricted && !n.restricted {
        return Situation::Privileged;
    }
    let their_course = [n.vx_mps / speed, n.vy_mps / speed];
    let back = [-r[0], -r[1]];
    // where it is off our course, and we off its
    let (ours, theirs) = (bearing(own.path_dir, r), bearing(their_course, back));
    if ours.abs() <= HEAD_ON_RAD && theirs.abs() <= HEAD_ON_RAD {
        return Situation::HeadOn;
    }
    if theirs.abs() > ABAFT_BEAM_RAD {
        // on its track, pass leaving it to starboard: its own late turn (to starboard) opens
        let lateral = their_course[0] * back[1] - their_course[1] * back[0];
        return Situation::Overtaking {
            to_port: lateral > -ON_TRACK_M,
        };
    }
    if ours.abs() > ABAFT_BEAM_RAD {
        return Situation::Overtaken {
            from_port: ours > 0.0,
        };
    }
    if ours <= 0.0 || theirs > 0.0 {
        // on our starboard side; or each has the other to port, and both give way
        Situation::CrossingGiveWay
    } else {
        Situation::CrossingStandOn
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    /// A robot at (x, y) on a straight path through it in the direction `course_rad`.
    fn own(x: f64, y: f64, course_rad: f64) -> OwnShip {
        let (s, c) = course_rad.sin_cos();
        OwnShip {
            t_s: 0.0,
            position: [x, y],
            path_point: [x, y],
            path_dir: [c, s],
            lookahead_m: 8.0,
            speed_mps: 2.0,
            restricted: false,
            keep_track: false,
        }
    }

    fn moving(x: f64, y: f64, course_rad: f64, speed: f64) -> Neighbour {
        let (s, c) = course_rad.sin_cos();
        Neighbour {
            key: 7,
            t_s: 0.0,
            x,
            y,
            theta: course_rad,
            omega_rad_s: 0.0,
            vx_mps: speed * c,
            vy_mps: speed * s,
            restricted: false,
            intent: None,
        }
    }

    fn judge(o: &OwnShip, n: &Neighbour) -> Situation {
        let r = [n.x - o.position[0], n.y - o.position[1]];
        classify(o, n, r, AvoidParams::default().stationary_mps)
    }

    /// The same encounter from the neighbour's side.
    fn mirror(o: &OwnShip, n: &Neighbour) -> (OwnShip, Neighbour) {
        let theta = o.path_dir[1].atan2(o.path_dir[0]);
        (
            own(n.x, n.y, n.theta),
            moving(o.position[0], o.position[1], theta, o.speed_mps),
        )
    }

    fn seen(r: [f64; 2], v: [f64; 2], axis: [f64; 2]) -> Seen {
        Seen {
            r,
            legs: [Leg { v, axis }; INTENT_POINTS + 1],
            until_s: [f64::INFINITY; INTENT_POINTS],
            clear_m: 3.0,
            acting: true,
            path_shortfall_m: 0.0,
        }
    }

    #[test]
    fn the_rules_give_each_side_its_role() {
        use Situation::*;
        // head-on on the same line: both alter to starboard
        let (o, n) = (own(0.0, 0.0, 0.0), moving(40.0, 0.0, PI, 2.0));
        assert_eq!(judge(&o, &n), HeadOn);
        let (o2, n2) = mirror(&o, &n);
        assert_eq!(judge(&o2, &n2), HeadOn);
        // crossing at 90°: the one with the other on its starboard side gives way
        let (o, n) = (own(-30.0, 0.0, 0.0), moving(0.0, -30.0, FRAC_PI_2, 2.0));
        assert_eq!(judge(&o, &n), CrossingGiveWay);
        let (o2, n2) = mirror(&o, &n);
        assert_eq!(judge(&o2, &n2), CrossingStandOn);
        // overtaking on the same line: the overtaker keeps clear, leaving the other to starboard
        let (o, n) = (own(0.0, 0.0, 0.0), moving(15.0, 0.0, 0.0, 1.0));
        assert_eq!(judge(&o, &n), Overtaking { to_port: true });
        let (o2, n2) = mirror(&o, &n);
        assert_eq!(judge(&o2, &n2), Overtaken { from_port: true });
        // coming up on its starboard quarter: pass on its starboard side
        let n = moving(15.0, 3.0, 0.0, 1.0);
        assert_eq!(judge(&o, &n), Overtaking { to_port: false });
        // restricted or stationary: kept clear of; a restricted robot stands on
        let mut r = moving(20.0, 0.0, FRAC_PI_2, 1.0);
        r.restricted = true;
        assert_eq!(judge(&o, &r), KeepClear);
        assert_eq!(judge(&o, &moving(20.0, 0.0, PI, 0.1)), KeepClear);
        let mut restricted = o;
        restricted.restricted = true;
        assert_eq!(judge(&restricted, &moving(20.0, 0.0, PI, 2.0)), Privileged);
        // two restricted robots are equals: it crosses ahead from starboard
        assert_eq!(judge(&restricted, &r), CrossingGiveWay);
    }

    #[test]
    fn when_each_has_the_other_to_port_both_give_way() {
        // converging, each seeing the other on its port bow (neither would give way by Rule 15)
        let o = own(0.0, 0.0, 0.0);
        let n = moving(30.0, 20.0, -2.6, 2.0);
        let r = [n.x, n.y];
        assert!(bearing(o.path_dir, r) > 0.0);
        assert_eq!(judge(&o, &n), Situation::CrossingGiveWay);
        let (o2, n2) = mirror(&o, &n);
        let back = bearing(o2.path_dir, [-r[0], -r[1]]);
        assert!(back > 0.0 && back < ABAFT_BEAM_RAD, "{back}");
        assert_eq!(judge(&o2, &n2), Situation::CrossingGiveWay);
    }

    #[test]
    fn the_gap_bounds_the_hull_distance_from_below() {
        use skimmer_proto::traffic::{HULL_RADIUS_M as R, HullPose, hull_distance_m};
        // the other abreast 5 m off: 5 less its half beam and our radius; in line 10 m off:
        // 10 less its half length and our radius
        assert!((gap_m([0.0, 5.0], [1.0, 0.0]) - (4.0 - R)).abs() < 1e-12);
        assert!((gap_m([10.0, 0.0], [1.0, 0.0]) - (7.0 - R)).abs() < 1e-12);
        for k in 0..200 {
            let t = f64::from(k) * 0.37;
            let (a, b) = (0.7 * t, -1.3 * t);
            let r = [12.0 * (0.2 * t).cos(), 9.0 * (0.3 * t).sin()];
            let lower = gap_m(r, [b.cos(), b.sin()]);
            let pose = |x, y, theta| HullPose { x, y, theta };
            let true_m = hull_distance_m(&pose(0.0, 0.0, a), &pose(r[0], r[1], b));
            assert!(lower <= true_m + 1e-9, "{t}: {lower} > {true_m}");
        }
    }

    #[test]
    fn closest_approach_hand_worked() {
        use skimmer_proto::traffic::HULL_RADIUS_M as R;
        // 20 m ahead coming at 2 m/s, 6 m to port of the line, the robot at rest: closest after
        // 10 s, abreast 6 m off: a gap of 6 − 1 − R, that much short of the 3 m clearance
        let nb = seen([20.0, 6.0], [-2.0, 0.0], [-1.0, 0.0]);
        let still = |h: f64| closest_on(&nb, (0.0, [0.0; 2]), [0.0; 2], h);
        let (short, t) = still(20.0);
        let want = 3.0 - (6.0 - 1.0 - R);
        assert!(
            (t - 10.0).abs() < 1e-12 && (short - want).abs() < 1e-12,
            "{t} {short}"
        );
        // beyond the horizon: judged where it is at the horizon (12 m ahead: clear)
        assert_eq!(still(4.0), (0.0, 0.0));
        // opening: no conflict
        let away = seen([4.0, 0.0], [2.0, 0.0], [1.0, 0.0]);
        assert_eq!(
            closest_on(&away, (0.0, [0.0; 2]), [0.0; 2], 20.0),
            (0.0, 0.0)
        );
    }

    #[test]
    fn a_neighbour_is_predicted_along_its_intent() {
        // a sweeper 20 m east going away east at 1 m/s, whose lane ends 10 m on, whose next lane
        // starts 4 m north and runs back west; the robot waits at rest 4 m north of where the
        // sweeper is now, abreast the next lane. Held at its velocity, the sweeper only opens
        // the range; along its intent it comes back down the next lane, at the robot
        let mut n = moving(20.0, -4.0, 0.0, 1.0);
        let o = own(0.0, 0.0, 0.0);
        let at = [n.x, n.y];
        let clear = |nb: &Neighbour| {
            let (legs, until_s) = predicted_legs(nb, at, [1.0, 0.0], 0.2);
            let s = Seen {
                r: [at[0] - o.position[0], at[1] - o.position[1]],
                legs,
                until_s,
                clear_m: 3.0,
                acting: true,
                path_shortfall_m: 0.0,
            };
            closest_on(&s, (0.0, [0.0; 2]), [0.0; 2], 60.0)
        };
        assert_eq!(clear(&n), (0.0, 0.0));
        n.intent = Some([[30.0, -4.0], [30.0, 0.0], [-40.0, 0.0]]);
        let (legs, until_s) = predicted_legs(&n, at, [1.0, 0.0], 0.2);
        assert_eq!(until_s, [10.0, 14.0, 84.0]);
        assert!((legs[1].v[1] - 1.0).abs() < 1e-12 && legs[1].v[0].abs() < 1e-12);
        assert_eq!(legs[3].v, [-1.0, 0.0]);
        // it reaches the robot 30 s after its lane's end (10 s) and the turn (4 s): at 44 s
        let (short, t) = clear(&n);
        assert!(short > 0.0 && (t - 44.0).abs() < 8.0, "{short} at {t} s");
        // slower than stationary: held
        let mut slow = n;
        (slow.vx_mps, slow.vy_mps) = (0.1, 0.0);
        assert_eq!(
            predicted_legs(&slow, at, [1.0, 0.0], 0.2).1,
            [f64::INFINITY; 3]
        );
    }

    #[test]
    fn a_robot_dead_ahead_head_on_is_passed_to_starboard_and_released() {
        let mut a = Avoidance::new(AvoidParams::default());
        let o = own(0.0, 0.0, 0.0);
        let n = moving(35.0, 0.0, PI, 2.0);
        a.update(&o, &[n], 0.005);
        assert_eq!(a.encounters()[0].situation, Situation::HeadOn);
        assert!(a.target.offset > 0, "to starboard: {:?}", a.target);
        // ramped
        assert!((a.offset_m() - a.params().offset_rate_mps * 0.005).abs() < 1e-12);
        assert!(a.is_active());
        // once it has passed and the range opens, the manoeuvre is released and ramped out
        let behind = moving(-20.0, -9.0, PI, 2.0);
        for i in 1..4000 {
            let o = OwnShip {
                t_s: 0.005 * f64::from(i),
                ..o
            };
            a.update(&o, &[behind], 0.005);
        }
        assert!(a.encounters().is_empty());
        assert_eq!((a.offset_m(), a.speed_factor()), (0.0, 1.0));
        assert!(!a.is_active());
    }

    #[test]
    fn a_stand_on_robot_acts_only_at_close_quarters() {
        let mut a = Avoidance::new(AvoidParams::default());
        // the give-way one is 40 m off on the port bow, crossing: CPA in about 14 s
        let o = own(0.0, -40.0 / 2f64.sqrt(), FRAC_PI_2);
        let n = moving(-40.0 / 2f64.sqrt(), 0.0, 0.0, 2.0);
        a.update(&o, &[n], 0.005);
        assert_eq!(a.encounters()[0].situation, Situation::CrossingStandOn);
        assert_eq!(a.target, ON_PATH);
        // 6 s from the CPA it has not given way: Rule 17, never to port
        let o = OwnShip {
            t_s: 1.0,
            ..own(0.0, -12.0 / 2f64.sqrt(), FRAC_PI_2)
        };
        let n = moving(-12.0 / 2f64.sqrt(), 0.0, 0.0, 2.0);
        a.update(&o, &[n], 0.005);
        assert_eq!(a.encounters()[0].situation, Situation::CrossingStandOn);
        assert!(
            a.target != ON_PATH && a.target.offset >= 0,
            "{:?}",
            a.target
        );
    }

    #[test]
    fn a_give_way_robot_slows_to_pass_astern() {
        // 90° crossing, both 28 m from the crossing point: shifting does not help, slowing does
        let mut a = Avoidance::new(AvoidParams::default());
        let o = own(-28.0, 0.0, 0.0);
        let n = moving(0.0, -28.0, FRAC_PI_2, 2.0);
        a.update(&o, &[n], 0.005);
        assert_eq!(a.encounters()[0].situation, Situation::CrossingGiveWay);
        assert!(a.target.speed > 0 && a.target.offset >= 0, "{:?}", a.target);
    }

    #[test]
    fn slowing_down_does_not_resolve_a_robot_sitting_on_the_path() {
        let a = Avoidance::new(AvoidParams::default());
        let o = own(0.0, 0.0, 0.0);
        let nb = seen([30.0, 0.0], [0.0, 0.0], [0.0, 1.0]);
        let slowest = Manoeuvre {
            offset: 0,
            speed: SPEED_STEPS as u8 - 1,
        };
        assert!(a.risk_m(&o, &[nb], ON_PATH) > 0.0);
        assert!(a.risk_m(&o, &[nb], slowest) > 0.0);
        // shifted by 9 m either way, it clears (9 − 3 − R > 3 m? no: 9 − 3 − 3.16 = 2.84)
        let wide = |offset| Manoeuvre { offset, speed: 0 };
        assert!(a.risk_m(&o, &[nb], wide(6)) > 0.0);
        assert_eq!(a.risk_m(&o, &[nb], wide(8)), 0.0);
        assert_eq!(a.risk_m(&o, &[nb], wide(-8)), 0.0);
    }

    #[test]
    fn shift_moves_the_segment_to_starboard() {
        // heading east: starboard is south
        let (a, b) = shift([0.0, 0.0], [10.0, 0.0], 2.0);
        assert_eq!((a, b), ([0.0, -2.0], [10.0, -2.0]));
        let (a, b) = shift([0.0, 0.0], [0.0, 10.0], -3.0);
        assert!((a[0] + 3.0).abs() < 1e-12 && (b[0] + 3.0).abs() < 1e-12);
        assert_eq!(shift([1.0, 1.0], [1.0, 1.0], 5.0), ([1.0, 1.0], [1.0, 1.0]));
    }

    #[test]
    fn validation_names_the_field() {
        let ok = AvoidParams::default();
        assert!(ok.validate("avoid").is_ok());
        let bad = AvoidParams {
            min_speed_factor: 0.0,
            ..ok
        };
        assert_eq!(
            bad.validate("avoid").unwrap_err().to_string(),
            "avoid.min_speed_factor: must be positive, got 0"
        );
        let bad = AvoidParams {
            min_speed_factor: 1.5,
            ..ok
        };
        assert!(
            bad.validate("avoid")
                .unwrap_err()
                .to_string()
                .starts_with("avoid.min_speed_factor: must not exceed 1")
        );
        let bad = AvoidParams {
            horizon_s: f64::NAN,
            ..ok
        };
        assert!(
            bad.validate("a")
                .unwrap_err()
                .to_string()
                .starts_with("a.horizon_s: must be a finite")
        );
    }
}
