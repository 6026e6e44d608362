//! The last line of keeping clear: a cap on the speed towards another hull, so that a robot can
//! always stop short of the safety distance, whatever the avoidance above it predicted or chose.
//!
//! After ArduPilot Rover's proximity avoidance (`AC_Avoid`, which limits the velocity towards an
//! obstacle to what the vehicle can still stop from at its margin) and the control-barrier-
//! function safety filters of robot swarms (Wang, Ames & Egerstedt, IEEE T-RO 33(3), 2017): each
//! robot keeps its own share of the closing speed low enough for the gap to stay above a floor.
//!
//! **What it does.** Every control step, for each neighbour near enough to matter (extrapolated
//! to now at its velocity and yaw rate): each corner of either hull against the other's
//! outline gives a gap `h` and the unit vector `e` from the robot's point towards the neighbour.
//! The commanded motion of that point has a part towards the neighbour from the speed reference
//! (`a_v`, along the heading) and one from the yaw-rate reference (`a_ω`, the point swinging
//! round the centre). The closing speed allowed is `√(2 a (h − h₀ − τ c))` less the neighbour's
//! own closing speed at its point (its velocity, and its swing at its relayed yaw rate), with
//! `a` [`AvoidParams::brake_decel_mps2`], `h₀` the safety distance plus
//! [`AvoidParams::brake_margin_m`] (the floor), `τ` [`AvoidParams::brake_lag_s`] (the speed
//! loop's lag and the relayed state's age) and `c` the point's measured speed towards it. When
//! the parts that close, `max(a_v, 0) + max(a_ω, 0)`, exceed it (a part that opens gives the
//! other no leave: a commanded swing comes later than commanded), they are scaled down: the
//! speed first, so that a robot stopped bow to bow can still turn away on the spot; the swing
//! down to 0.2 m inside the floor
//! ([`swing_floor_m`]: a swing on the spot brings a corner at most 0.16 m towards a hull ahead).
//! If every robot does this, the gap cannot close faster than a robot can stop, and stops short
//! of `h₀`, less that 0.2 m for a swing.
//!
//! **Getting out.** A robot inside the floor of a hull forward of its beam, and of none abaft
//! it, backs off ([`Caps::astern_mps`]). One stopped beside a hull it does not back away from
//! turns on the spot, the way its swing is freer, and keeps to that way ([`stalled`]). Without
//! these a robot stopped for good: the pursuit's yaw rate was for the path straight ahead, and
//! every way on closed the gap (a mission never finished; `encounters`
//! `a_robot_that_finds_itself_close_to_one_holding_station_on_its_path_gets_round_it`).
//!
//! **What it does not.** It picks no way round: that is the avoidance's (`avoid`), which sees a
//! stopped robot as stationary and keeps clear of it. A neighbour that is not told of the
//! robot, or does not brake, is met with the robot's share only: it can be struck while it
//! stops. A robot that finds itself nearer than about 1.8 m to a hull slantwise across its bow
//! can be trapped, turning back and forth: every way it can move closes some corner. A robot
//! that only slows (on a lane it sweeps, on the dock's lanes) waits behind a hull stopped on its
//! lane for as long as it stays. It acts while the robot tracks a path and while it keeps
//! station (`Robot::set_station`). In a current its frame is the water's: a robot that holds
//! station over ground moves through the water, and is taken as closing on those up-current of
//! it; a robot stopped beside a hull while the current sets it sideways onto that hull has no
//! way out but its turn on the spot (README, "At sea").

use crate::guidance::avoid::{AvoidParams, Neighbour};
use skimmer_proto::traffic::{HULL_RADIUS_M, HullPose, hulls_overlap, nearest_on_hull};

/// The robot's own motion as the brake sees it in one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// sim time [s]
    pub t_s: f64,
    /// where its hull is
    pub pose: HullPose,
    /// the guidance's speed reference, along the heading [m/s]
    pub v_ref_mps: f64,
    /// the guidance's yaw-rate reference [rad/s, counter-clockwise]
    pub omega_ref_rad_s: f64,
    /// its velocity over ground now [m/s]
    pub v_ground: [f64; 2],
    /// the current as it estimates it (east, north) [m/s]. The brake works in the water, where
    /// a current carries both hulls alike: what it can command is the motion through the water
    /// (a robot it stops drifts), so each hull's velocity is taken less the current
    pub current_mps: [f64; 2],
    /// its yaw rate now [rad/s]
    pub omega_rad_s: f64,
    /// the gap a swing of the hull may close to: [`swing_floor_m`], or less while it turns on
    /// the spot to get out of a stop ([`stalled`]) [m]
    pub swing_floor_m: f64,
}

/// The factors the brake puts on the speed and the yaw-rate references (1: no cap), and the
/// speed to back off at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Caps {
    /// on the speed reference
    pub speed: f64,
    /// on the yaw-rate reference
    pub yaw_rate: f64,
    /// astern, instead of the speed reference, when inside the floor of a hull forward of the
    /// beam and of none abaft it [m/s, ≥ 0]
    pub astern_mps: f64,
    /// stopped by a hull it does not back away from: it turns on the spot instead (see
    /// [`stalled`])
    pub stalled: bool,
    /// the least gap to any hull it checked [m] (infinite: none near)
    pub nearest_gap_m: f64,
}

impl Caps {
    /// No cap.
    pub const NONE: Self = Self {
        speed: 1.0,
        yaw_rate: 1.0,
        astern_mps: 0.0,
        stalled: false,
        nearest_gap_m: f64::INFINITY,
    };
}

/// How far a swing may close inside the floor ([`swing_floor_m`]), and inside the gap a stop
/// found the robot at ([`stall_floor_m`]): the most a swing on the spot brings a corner towards
/// a hull ahead is `HULL_RADIUS_M − HULL_LENGTH_M / 2`, 0.16 m [m].
pub const STALL_SLACK_M: f64 = 0.2;

/// The gap a swing may close to as a rule: [`STALL_SLACK_M`] inside the floor, so that a robot
/// stopped at the floor can still turn away on the spot [m].
pub fn swing_floor_m(p: &AvoidParams) -> f64 {
    p.safety_distance_m + p.brake_margin_m - STALL_SLACK_M
}

/// The swing floor of a robot that stops now with `caps`: [`STALL_SLACK_M`] under its nearest
/// gap or [`swing_floor_m`], the less (it is kept while the stop lasts), but never under the
/// safety distance plus half [`STALL_SLACK_M`]: each new stop let a robot turning on the spot
/// beside a passing one close 0.2 m more (it came to 1.8 m, 1 run of 40 10-robot missions) [m].
pub fn stall_floor_m(p: &AvoidParams, caps: &Caps) -> f64 {
    (caps.nearest_gap_m.min(swing_floor_m(p)) - STALL_SLACK_M)
        .max(p.safety_distance_m + 0.5 * STALL_SLACK_M)
}

/// How fast a robot stopped beside a hull turns away from it [rad/s].
const TURN_AWAY_RAD_S: f64 = 0.3;

/// How fast a robot inside the floor of a hull ahead backs away [m/s].
const ASTERN_MPS: f64 = 0.3;
/// A hull inside the floor is backed away from when its direction is this far forward of the
/// beam (the cosine with the heading), and none inside the floor is abaft the beam [1].
const FORE_COS: f64 = 0.1;

/// The caps for `own` among `traffic` (their `t_s` on the robot's clock). Allocates nothing.
pub fn caps(p: &AvoidParams, own: &Motion, traffic: &[Neighbour]) -> Caps {
    let mut caps = Caps::NONE;
    let floor_m = p.safety_distance_m + p.brake_margin_m;
    let a = p.brake_decel_mps2;
    let current = own.current_mps;
    // its velocity through the water
    let v_water = [own.v_ground[0] - current[0], own.v_ground[1] - current[1]];
    let own_speed = v_water[0].hypot(v_water[1]);
    let mine = own.pose.corners();
    let centre = [own.pose.x, own.pose.y];
    let (sin, cos) = own.pose.theta.sin_cos();
    let v = [own.v_ref_mps * cos, own.v_ref_mps * sin];
    let w = own.omega_ref_rad_s;
    // inside the floor of a hull forward of the beam, and of one abaft it
    let (mut inside_ahead, mut inside_astern) = (false, false);

    for n in traffic {
        let at = n.pose_at(own.t_s, p.max_extrapolation_s);
        // the neighbour's velocity through the same water
        let (n_vx, n_vy) = (n.vx_mps - current[0], n.vy_mps - current[1]);
        // farther than it could close from before stopping cannot matter
        let swings = (w.abs() + own.omega_rad_s.abs() + n.omega_rad_s.abs()) * HULL_RADIUS_M;
        let closing_max = own.v_ref_mps.abs() + own_speed + n_vx.hypot(n_vy) + swings;
        let reach_m = floor_m + closing_max * (p.brake_lag_s + closing_max / (2.0 * a));
        let (dx, dy) = (at.x - centre[0], at.y - centre[1]);
        let within = 2.0 * HULL_RADIUS_M + reach_m;
        if dx * dx + dy * dy > within * within {
            continue;
        }
        let theirs = at.corners();
        // each corner of either hull against the other's outline: (the robot's point, the gap
        // there, the unit vector from it towards the neighbour)
        let mut pairs = [([0.0; 2], 0.0, [0.0; 2]); 8];
        if hulls_overlap(&mine, &theirs) {
            let d = dx.hypot(dy).max(1e-9);
            pairs = [(centre, 0.0, [dx / d, dy / d]); 8];
        } else {
            for (k, c) in mine.iter().enumerate() {
                let (g, foot) = nearest_on_hull(&theirs, *c);
                pairs[k] = (*c, g, [(foot[0] - c[0]) / g, (foot[1] - c[1]) / g]);
            }
            for (k, c) in theirs.iter().enumerate() {
                let (g, foot) = nearest_on_hull(&mine, *c);
                pairs[4 + k] = (foot, g, [(c[0] - foot[0]) / g, (c[1] - foot[1]) / g]);
            }
        }
        for (point, gap_m, e) in pairs {
            caps.nearest_gap_m = caps.nearest_gap_m.min(gap_m);
            if gap_m < floor_m {
                // stopped inside the floor (by what no prediction had, or it could not turn
                // away without closing): it backs off, the one way it has left
                let fore = cos * e[0] + sin * e[1];
                inside_ahead |= fore > FORE_COS;
                inside_astern |= fore < 0.0;
            }
            let arm = [point[0] - centre[0], point[1] - centre[1]];
            // the commanded motion of that point towards the neighbour: the speed's part and
            // the swing's
            // how fast the point moves towards it per rad/s of yaw rate [m/rad]
            let swing_m = -arm[1] * e[0] + arm[0] * e[1];
            let a_v = v[0] * e[0] + v[1] * e[1];
            let a_w = w * swing_m;
            // what closes: a swing that opens the gap is no leave for the speed to close it (it
            // comes later than commanded, and turns the point off the line it opens along: a
            // robot waiting at a neighbour's side, edging on at 0.3 m/s while its small yaw rate
            // "opened" that corner as fast, came from 2.0 m to 1.6 m)
            let closing = a_v.max(0.0) + a_w.max(0.0);
            if closing <= 0.0 {
                continue;
            }
            let measured =
                (v_water[0] * e[0] + v_water[1] * e[1] + own.omega_rad_s * swing_m).max(0.0);
            // the neighbour's point there, and how fast it comes towards the robot's: its
            // velocity and its swing about its centre (a sweeper turning at a lane's end
            // swings its stern out at up to a metre a second)
            let (tx, ty) = (
                point[0] + gap_m * e[0] - at.x,
                point[1] + gap_m * e[1] - at.y,
            );
            let their_v = [n_vx - n.omega_rad_s * ty, n_vy + n.omega_rad_s * tx];
            let theirs_closing = (-(their_v[0] * e[0] + their_v[1] * e[1])).max(0.0);
            // how fast this point may close from `floor` on (a square root of the distance
            // left: it can stop in that at `a`)
            let allowed = |floor: f64| {
                let free_m = (gap_m - floor - p.brake_lag_s * measured).max(0.0);
                ((2.0 * a * free_m).sqrt() - theirs_closing).max(0.0)
            };
            let by_speed = allowed(floor_m);
            if closing <= by_speed {
                continue;
            }
            // the swing may close 0.2 m further: turning on the spot moves a corner at most
            // `HULL_RADIUS_M − HULL_LENGTH_M / 2` (0.16 m) towards what is ahead of it, then away;
            // and the speed gives way first, so that a robot stopped bow to bow can turn away
            let (k_v, k_w) = if a_w <= 0.0 {
                (by_speed / a_v, 1.0)
            } else {
                let k_w = (allowed(own.swing_floor_m) / a_w).min(1.0);
                let k_v = if a_v > 0.0 {
                    (by_speed - a_w * k_w) / a_v
                } else {
                    1.0
                };
                (k_v, k_w)
            };
            caps.speed = caps.speed.min(k_v.clamp(0.0, 1.0));
            caps.yaw_rate = caps.yaw_rate.min(k_w.clamp(0.0, 1.0));
        }
    }
    if inside_ahead && !inside_astern && caps.speed == 0.0 {
        caps.astern_mps = ASTERN_MPS;
    } else {
        caps.stalled = caps.speed == 0.0 && own.v_ref_mps > 0.0;
    }
    caps
}

/// What the robot does when [`caps`] stops it short of its speed reference beside a hull: the
/// yaw rate to turn on the spot at, whichever way its swing is freer (checked as any other, at
/// the bow or at the stern, but down to the floor `(last_rad_s, floor_m).1`, [`stall_floor_m`]
/// of where the stop found it: a robot stopped inside the floor may have no swing that closes
/// nothing). On a tie, the way it turned last step (`last_rad_s`), else the pursuit's: that one
/// flips about zero, and turning each way in turn is no turn. `None` when it is not stopped so.
pub fn stalled(
    p: &AvoidParams,
    own: &Motion,
    traffic: &[Neighbour],
    caps: &Caps,
    (last_rad_s, floor_m): (f64, f64),
) -> Option<f64> {
    if !caps.stalled || caps.astern_mps > 0.0 {
        return None;
    }
    let free = |w: f64| {
        let turn = Motion {
            v_ref_mps: 0.0,
            omega_ref_rad_s: w,
            swing_floor_m: floor_m,
            ..*own
        };
        w * self::caps(p, &turn, traffic).yaw_rate
    };
    let way = if last_rad_s != 0.0 {
        last_rad_s
    } else {
        own.omega_ref_rad_s
    };
    let pursuit = if way < 0.0 { -1.0 } else { 1.0 };
    let (ours, other) = (
        free(pursuit * TURN_AWAY_RAD_S),
        free(-pursuit * TURN_AWAY_RAD_S),
    );
    Some(if other.abs() > ours.abs() {
        other
    } else {
        ours
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn still(x: f64, y: f64, theta: f64) -> Neighbour {
        Neighbour {
            key: 1,
            x,
            y,
            theta,
            ..Neighbour::default()
        }
    }

    fn moving(v_ref_mps: f64, omega_ref_rad_s: f64) -> Motion {
        Motion {
            t_s: 0.0,
            pose: HullPose::default(),
            v_ref_mps,
            omega_ref_rad_s,
            v_ground: [v_ref_mps, 0.0],
            current_mps: [0.0; 2],
            omega_rad_s: omega_ref_rad_s,
            swing_floor_m: swing_floor_m(&AvoidParams::default()),
        }
    }

    #[test]
    fn far_off_or_opening_it_leaves_the_references_alone() {
        let p = AvoidParams::default();
        let none =
            |c: Caps| (c.speed, c.yaw_rate, c.astern_mps, c.stalled) == (1.0, 1.0, 0.0, false);
        // 40 m ahead
        assert!(none(caps(&p, &moving(2.0, 0.0), &[still(40.0, 0.0, 0.0)])));
        // close, but astern and the robot sails away from it
        assert!(none(caps(&p, &moving(2.0, 0.0), &[still(-8.0, 0.0, 0.0)])));
        // close abeam, sailing past it
        assert!(none(caps(&p, &moving(2.0, 0.0), &[still(0.0, 4.5, 0.0)])));
    }

    #[test]
    fn bow_on_it_slows_to_a_stop_at_the_floor_and_backs_off_inside_it() {
        let p = AvoidParams::default();
        let floor = p.safety_distance_m + p.brake_margin_m;
        // the other's stern 4 m ahead of the bow, in line, at 2 m/s: slowed, not stopped
        let c = caps(&p, &moving(2.0, 0.0), &[still(10.0, 0.0, 0.0)]);
        assert!(c.speed < 0.9 && c.speed > 0.0, "{c:?}");
        // stopped at the floor: held, but free to turn on the spot
        let at_floor = still(6.0 + floor, 0.0, 0.0);
        let stopped = Motion {
            v_ground: [0.0; 2],
            omega_rad_s: 0.0,
            ..moving(2.0, 0.3)
        };
        let c = caps(&p, &stopped, &[at_floor]);
        assert_eq!(
            (c.speed, c.yaw_rate, c.astern_mps),
            (0.0, 1.0, 0.0),
            "{c:?}"
        );
        assert!((c.nearest_gap_m - floor).abs() < 1e-9, "{c:?}");
        // inside the floor: it backs off, unless a hull as near lies astern
        let c = caps(&p, &moving(2.0, 0.0), &[still(7.5, 0.0, 0.0)]);
        assert_eq!((c.speed, c.astern_mps), (0.0, ASTERN_MPS), "{c:?}");
        let c = caps(
            &p,
            &moving(2.0, 0.0),
            &[still(7.5, 0.0, 0.0), still(-7.5, 0.0, 0.0)],
        );
        assert_eq!((c.speed, c.astern_mps), (0.0, 0.0), "{c:?}");
        // touching: stopped
        let c = caps(&p, &moving(2.0, 0.0), &[still(5.0, 0.0, 0.0)]);
        assert_eq!(c.speed, 0.0, "{c:?}");
    }

    #[test]
    fn a_swing_towards_a_hull_abeam_is_capped_and_one_away_is_not() {
        let p = AvoidParams::default();
        // a hull 2.1 m off the port side, parallel: swinging the bow to port closes it
        let beside = still(0.0, 1.0 + 2.1 + 1.0, 0.0);
        let port = caps(&p, &moving(0.0, 0.5), &[beside]);
        assert!(port.yaw_rate < 0.5, "{port:?}");
        // the stern swings to port then: capped as well
        let starboard = caps(&p, &moving(0.0, -0.5), &[beside]);
        assert!(starboard.yaw_rate < 0.5, "{starboard:?}");
        // a length ahead, to port: the bow swinging to starboard opens the gap, the stern is
        // clear of it; to port it closes
        let ahead = still(6.0, 1.0 + 2.1 + 1.0, 0.0);
        assert_eq!(caps(&p, &moving(0.0, -0.5), &[ahead]).yaw_rate, 1.0);
        assert!(caps(&p, &moving(0.0, 0.5), &[ahead]).yaw_rate < 0.5);
    }

    #[test]
    fn stopped_beside_a_hull_it_turns_the_freer_way_and_keeps_to_it() {
        let p = AvoidParams::default();
        // a hull to port, parallel, half a length ahead and inside the floor, the bow a little
        // towards it: sailing on closes it, and it is too near the beam to back away from
        let across = still(3.0, 1.0 + 2.1 + 1.0, 0.0);
        let own = Motion {
            pose: HullPose {
                theta: 0.03,
                ..HullPose::default()
            },
            v_ground: [0.0; 2],
            omega_rad_s: 0.0,
            ..moving(2.0, 0.0)
        };
        let c = caps(&p, &own, &[across]);
        assert!(c.stalled && c.speed == 0.0, "{c:?}");
        let floor = stall_floor_m(&p, &c);
        // its swing may not close to the safety distance, however near the stop found it
        assert!(floor > p.safety_distance_m, "{floor} {c:?}");
        // to starboard the bow swings away from it
        let turn = stalled(&p, &own, &[across], &c, (0.0, floor)).unwrap();
        assert!(turn < 0.0, "{turn}");
        // not stopped: none
        let free = caps(&p, &moving(2.0, 0.0), &[]);
        assert_eq!(stalled(&p, &own, &[], &free, (0.0, floor)), None);
    }

    #[test]
    fn a_neighbour_swinging_towards_it_takes_its_share() {
        let p = AvoidParams::default();
        // a length ahead and 2 m to port, parallel: its stern corner 4 m off the bow
        let ahead = still(10.0, 2.0, 0.0);
        let turning = |omega_rad_s: f64| {
            let mut n = ahead;
            n.omega_rad_s = omega_rad_s;
            n
        };
        let straight = caps(&p, &moving(2.0, 0.0), &[ahead]);
        // turning to starboard, its nearer stern corner swings towards the bow
        let towards = caps(&p, &moving(2.0, 0.0), &[turning(-0.5)]);
        assert!(towards.speed < straight.speed, "{towards:?} {straight:?}");
        // and its heading is where its yaw rate has turned it by now
        let sampled = Neighbour {
            t_s: -0.1,
            ..turning(0.5)
        };
        let at = sampled.pose_at(0.0, p.max_extrapolation_s);
        assert!((at.theta - 0.05).abs() < 1e-12, "{at:?}");
    }

    /// A near miss of the twelfth session, its inputs as the debug log gave them: a robot
    /// keeping station at its waiting point edges on at 0.26 m/s beside one coming back, 1.82 m
    /// off, its yaw rate (−0.056 rad/s) opening that corner about as fast as its speed closes it.
    /// Taken as leave, the swing let the speed through uncapped.
    #[test]
    fn a_swing_that_opens_gives_the_speed_no_leave() {
        let p = AvoidParams::default();
        let heading = 2.163_f64;
        let own = Motion {
            t_s: 0.0,
            pose: HullPose {
                x: -90.75,
                y: 80.55,
                theta: heading,
            },
            v_ref_mps: 0.26,
            omega_ref_rad_s: -0.056,
            v_ground: [0.26 * heading.cos(), 0.26 * heading.sin()],
            current_mps: [0.0; 2],
            omega_rad_s: -0.054,
            swing_floor_m: swing_floor_m(&p),
        };
        let (theta, v) = (4.819_f64, -0.07);
        let back = Neighbour {
            x: -96.17,
            y: 83.24,
            theta,
            omega_rad_s: 0.125,
            vx_mps: v * theta.cos(),
            vy_mps: v * theta.sin(),
            ..still(0.0, 0.0, 0.0)
        };
        let c = caps(&p, &own, &[back]);
        assert!(c.nearest_gap_m < 1.85, "{c:?}");
        assert_eq!(c.speed, 0.0, "{c:?}");
    }

    #[test]
    fn a_current_that_carries_both_alike_changes_nothing() {
        let p = AvoidParams::default();
        let ahead = still(14.0, 0.0, std::f64::consts::PI);
        let calm = caps(&p, &moving(2.0, 0.0), &[ahead]);
        // 0.4 m/s towards the robot from ahead, and across: the neighbour stopped in the water
        // drifts with it, and so does the robot
        for c in [[-0.4, 0.0], [0.0, 0.4]] {
            let own = Motion {
                v_ground: [2.0 + c[0], c[1]],
                current_mps: c,
                ..moving(2.0, 0.0)
            };
            let drifting = Neighbour {
                vx_mps: c[0],
                vy_mps: c[1],
                ..ahead
            };
            let sea = caps(&p, &own, &[drifting]);
            assert!((sea.speed - calm.speed).abs() < 1e-9, "{sea:?} {calm:?}");
        }
    }

    #[test]
    fn a_neighbour_closing_takes_its_share() {
        let p = AvoidParams::default();
        let ahead = still(14.0, 0.0, std::f64::consts::PI);
        let alone = caps(&p, &moving(2.0, 0.0), &[ahead]);
        let coming = Neighbour {
            vx_mps: -1.5,
            ..ahead
        };
        let both = caps(&p, &moving(2.0, 0.0), &[coming]);
        assert!(both.speed < alone.speed, "{both:?} {alone:?}");
    }
}
