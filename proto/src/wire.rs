//! What crosses the network between the mothership and a robot on another host (over Zenoh:
//! `skimmer_server::fleet::remote`, `skimmer_sim::remote`).
//!
//! A frame is a [`WireHeader`] and a body of the same fixed-size `#[repr(C)]` types shared
//! memory carries ([`crate::shm`]), as their bytes (little-endian, no padding anywhere:
//! `bytemuck::Pod` proves it at compile time). JSON never crosses here either. Every frame is
//! checked on arrival — magic, version, kind, length, counts, finite numbers — and one that fails
//! is a [`WireError`] for the receiver to drop and count, never a panic.
//!
//! Key expressions, per remote worker `W` (its Zenoh user name is `W`, and access control lets it
//! put only on its `up` and hear only its `down`):
//!
//! | key | direction | frames |
//! |---|---|---|
//! | `skimmer/fleet/W/up` | worker → mothership | [`Hello`], state, events |
//! | `skimmer/fleet/W/down` | mothership → worker | [`Welcome`], commands, heartbeats, traffic |
//!
//! Events up and commands down are a reliable stream each: numbered (`RobotEvent::seq`,
//! `Command::seq`), kept by the sender until the other side's [`WireHeader::ack`] covers them,
//! and sent again until then, so a cut of the link loses none; the receiver takes each in order,
//! once. States, heartbeats and traffic are latest-wins and are not replayed.

use crate::shm::{
    BatchHeader, Command, Heartbeat, MAX_ROBOTS_PER_WORKER, MAX_RUN_WAYPOINTS, NeighbourState,
    RobotEvent, RobotState, TrafficHeader,
};
use bytemuck::{Pod, Zeroable};

#[cfg(not(target_endian = "little"))]
compile_error!("the wire format is the little-endian layout of the shared-memory types");

/// The first bytes of every frame.
pub const MAGIC: [u8; 4] = *b"SKMR";
/// The wire format's version; a frame of another is refused (a newer one is counted as such).
pub const VERSION: u16 = 2;
/// Most items one frame carries (neighbours in a traffic frame, events in an events frame).
pub const MAX_ITEMS: usize = 4096;
/// The key prefix of the fleet's frames.
pub const KEY_PREFIX: &str = "skimmer/fleet";

/// Worker `worker_id`'s uplink key (worker → mothership).
pub fn up_key(worker_id: &str) -> String {
    format!("{KEY_PREFIX}/{worker_id}/up")
}

/// Worker `worker_id`'s downlink key (mothership → worker).
pub fn down_key(worker_id: &str) -> String {
    format!("{KEY_PREFIX}/{worker_id}/down")
}

/// The worker id in an uplink key, if it is one.
pub fn worker_of_up_key(key: &str) -> Option<&str> {
    let rest = key.strip_prefix(KEY_PREFIX)?.strip_prefix('/')?;
    let id = rest.strip_suffix("/up")?;
    (!id.is_empty() && !id.contains('/')).then_some(id)
}

/// What a frame carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum Kind {
    /// worker → mothership: here I am ([`Hello`]); sent until a [`Welcome`] comes back
    Hello = 1,
    /// mothership → worker: the fleet's clock and the robots' start poses ([`Welcome`] + poses)
    Welcome = 2,
    /// worker → mothership: a state batch ([`BatchHeader`] + one [`RobotState`] per robot)
    State = 3,
    /// worker → mothership: events, in `seq` order ([`RobotEvent`]s)
    Events = 4,
    /// mothership → worker: one [`Command`]
    Command = 5,
    /// mothership → worker: a [`Heartbeat`]
    Heartbeat = 6,
    /// mothership → worker: a traffic batch ([`TrafficHeader`] + [`NeighbourState`]s)
    Traffic = 7,
}

impl Kind {
    fn from_u16(v: u16) -> Option<Self> {
        Some(match v {
            1 => Self::Hello,
            2 => Self::Welcome,
            3 => Self::State,
            4 => Self::Events,
            5 => Self::Command,
            6 => Self::Heartbeat,
            7 => Self::Traffic,
            _ => return None,
        })
    }
}

/// The head of every frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct WireHeader {
    /// [`MAGIC`]
    pub magic: [u8; 4],
    /// [`VERSION`]
    pub version: u16,
    /// [`Kind`] as u16
    pub kind: u16,
    /// the sender's session, drawn at its start: a new one means the other side restarted (its
    /// sequence numbers start again)
    pub session: u64,
    /// the other direction's reliable stream is taken in up to and including this seq
    pub ack: u64,
    /// items in the body after its fixed part
    pub count: u32,
    /// explicit padding
    pub _pad: u32,
}

/// A remote worker introduces itself.
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct Hello {
    /// robots it hosts
    pub robots: u32,
    /// its process id (for the logs)
    pub pid: u32,
    /// how often it sends its state [Hz]
    pub state_hz: f64,
}

/// The mothership's answer to a [`Hello`]: the fleet's clock, so that the robot's sim time is
/// the fleet's, and where its robots start (one pose each follows in the frame).
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct Welcome {
    /// sim seconds per wall second (> 0: a remote worker cannot be in the headless lockstep)
    pub time_scale: f64,
    /// the wall clock at the fleet's sim time 0 [ns since the Unix epoch]
    pub epoch_unix_ns: u64,
}

/// A frame, decoded and checked.
#[derive(Debug, Clone)]
pub enum Body {
    /// [`Kind::Hello`]
    Hello(Hello),
    /// [`Kind::Welcome`], with a start pose (x [m], y [m], θ [rad]) per robot
    Welcome(Welcome, Vec<[f64; 3]>),
    /// [`Kind::State`]
    State(BatchHeader, Vec<RobotState>),
    /// [`Kind::Events`]
    Events(Vec<RobotEvent>),
    /// [`Kind::Command`]
    Command(Box<Command>),
    /// [`Kind::Heartbeat`]
    Heartbeat(Heartbeat),
    /// [`Kind::Traffic`]
    Traffic(TrafficHeader, Vec<NeighbourState>),
}

impl Body {
    /// Its kind.
    pub fn kind(&self) -> Kind {
        match self {
            Self::Hello(_) => Kind::Hello,
            Self::Welcome(..) => Kind::Welcome,
            Self::State(..) => Kind::State,
            Self::Events(_) => Kind::Events,
            Self::Command(_) => Kind::Command,
            Self::Heartbeat(_) => Kind::Heartbeat,
            Self::Traffic(..) => Kind::Traffic,
        }
    }
}

/// Why a frame was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    /// not one of ours (no magic, or too short for a header)
    #[error("not a skimmer frame")]
    Foreign,
    /// a newer version than this build reads
    #[error("wire version {0} is newer than this build's {VERSION}")]
    TooNew(u16),
    /// an older version
    #[error("wire version {0} is older than this build's {VERSION}")]
    TooOld(u16),
    /// well-formed head, bad body
    #[error("malformed {kind} frame: {why}")]
    Malformed {
        /// what it said it was
        kind: &'static str,
        /// what is wrong
        why: String,
    },
}

fn malformed(kind: &'static str, why: impl Into<String>) -> WireError {
    WireError::Malformed {
        kind,
        why: why.into(),
    }
}

/// Writes a frame of `body` from `session`, acknowledging `ack`, into `out` (cleared first; its
/// buffer is reused).
pub fn encode(session: u64, ack: u64, body: &Body, out: &mut Vec<u8>) {
    let none: &[u8] = &[];
    match body {
        Body::Hello(h) => encode_parts(session, ack, Kind::Hello, h, none, out),
        Body::Welcome(w, poses) => encode_parts(session, ack, Kind::Welcome, w, poses, out),
        Body::State(h, v) => encode_parts(session, ack, Kind::State, h, v, out),
        Body::Events(v) => encode_parts(session, ack, Kind::Events, &(), v, out),
        Body::Command(c) => encode_parts(session, ack, Kind::Command, &**c, none, out),
        Body::Heartbeat(h) => encode_parts(session, ack, Kind::Heartbeat, h, none, out),
        Body::Traffic(h, v) => encode_parts(session, ack, Kind::Traffic, h, v, out),
    }
}

/// Writes a frame of `kind` straight from its parts — the fixed part `head` (`()` for none) and
/// the `items` after it — as [`encode`] writes the [`Body`] holding them, so that a sender need
/// not copy what it has into a `Body` first (a state batch, the events or the commands it keeps).
pub fn encode_parts<H: Pod, T: Pod>(
    session: u64,
    ack: u64,
    kind: Kind,
    head: &H,
    items: &[T],
    out: &mut Vec<u8>,
) {
    out.clear();
    let header = WireHeader {
        magic: MAGIC,
        version: VERSION,
        kind: kind as u16,
        session,
        ack,
        count: items.len() as u32,
        _pad: 0,
    };
    out.extend_from_slice(bytemuck::bytes_of(&header));
    out.extend_from_slice(bytemuck::bytes_of(head));
    out.extend_from_slice(bytemuck::cast_slice(items));
}

/// Reads one `T` at the front of `bytes` and moves past it.
fn take<T: Pod>(bytes: &mut &[u8], kind: &'static str) -> Result<T, WireError> {
    let n = std::mem::size_of::<T>();
    if bytes.len() < n {
        return Err(malformed(kind, format!("{} bytes short", n - bytes.len())));
    }
    let (head, rest) = bytes.split_at(n);
    *bytes = rest;
    bytemuck::try_pod_read_unaligned(head).map_err(|e| malformed(kind, format!("{e:?}")))
}

/// Reads `count` `T`s, which must be all that is left.
fn take_all<T: Pod>(
    mut bytes: &[u8],
    count: usize,
    kind: &'static str,
) -> Result<Vec<T>, WireError> {
    let n = std::mem::size_of::<T>();
    if bytes.len() != count * n {
        return Err(malformed(
            kind,
            format!("{} bytes for {count} items of {n}", bytes.len()),
        ));
    }
    (0..count).map(|_| take::<T>(&mut bytes, kind)).collect()
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn state_is_finite(s: &RobotState) -> bool {
    finite(&[
        s.sim_time_s,
        s.x,
        s.y,
        s.theta,
        s.v_x,
        s.v_y,
        s.omega,
        s.v_ref,
        s.omega_ref,
        s.l_d,
        s.lookahead_x,
        s.lookahead_y,
        s.u_left,
        s.u_right,
        s.distance_m,
        s.energy_j,
        s.drift_x_m,
        s.drift_y_m,
        s.current_est_x_mps,
        s.current_est_y_mps,
    ]) && s.intent_m.iter().flatten().all(|x| x.is_finite())
}

/// Reads and checks a frame: its header and body.
pub fn decode(bytes: &[u8]) -> Result<(WireHeader, Body), WireError> {
    let mut rest = bytes;
    if rest.len() < std::mem::size_of::<WireHeader>() || rest[..4] != MAGIC {
        return Err(WireError::Foreign);
    }
    let header: WireHeader = take(&mut rest, "header")?;
    if header.version > VERSION {
        return Err(WireError::TooNew(header.version));
    }
    if header.version < VERSION {
        return Err(WireError::TooOld(header.version));
    }
    let Some(kind) = Kind::from_u16(header.kind) else {
        return Err(malformed("unknown", format!("kind {}", header.kind)));
    };
    let count = header.count as usize;
    let body = match kind {
        Kind::Hello => {
            let h: Hello = take(&mut rest, "hello")?;
            let robots = h.robots as usize;
            if robots == 0 || robots > MAX_ROBOTS_PER_WORKER {
                return Err(malformed("hello", format!("{robots} robots")));
            }
            if !(h.state_hz.is_finite() && h.state_hz > 0.0) {
                return Err(malformed("hello", "state rate"));
            }
            empty(rest, "hello")?;
            Body::Hello(h)
        }
        Kind::Welcome => {
            let w: Welcome = take(&mut rest, "welcome")?;
            if count == 0 || count > MAX_ROBOTS_PER_WORKER {
                return Err(malformed("welcome", format!("{count} start poses")));
            }
            if !(w.time_scale.is_finite() && w.time_scale > 0.0) {
                return Err(malformed("welcome", "time scale"));
            }
            let poses: Vec<[f64; 3]> = take_all(rest, count, "welcome")?;
            if !poses.iter().all(|p| finite(p)) {
                return Err(malformed("welcome", "a start pose is not finite"));
            }
            Body::Welcome(w, poses)
        }
        Kind::State => {
            let h: BatchHeader = take(&mut rest, "state")?;
            if count == 0 || count > MAX_ROBOTS_PER_WORKER {
                return Err(malformed("state", format!("{count} robots")));
            }
            let v: Vec<RobotState> = take_all(rest, count, "state")?;
            if !v.iter().all(state_is_finite) {
                return Err(malformed("state", "a number is not finite"));
            }
            Body::State(h, v)
        }
        Kind::Events => {
            if count == 0 || count > MAX_ITEMS {
                return Err(malformed("events", format!("{count} events")));
            }
            let v: Vec<RobotEvent> = take_all(rest, count, "events")?;
            if !v
                .iter()
                .all(|e| finite(&[e.sim_time_s, e.value, e.x, e.y]) && e.seq > 0)
            {
                return Err(malformed("events", "a number is not finite, or a seq is 0"));
            }
            Body::Events(v)
        }
        Kind::Command => {
            let c: Command = take(&mut rest, "command")?;
            empty(rest, "command")?;
            if c.waypoint_count as usize > MAX_RUN_WAYPOINTS || c.seq == 0 {
                return Err(malformed("command", "waypoint count, or a seq of 0"));
            }
            Body::Command(Box::new(c))
        }
        Kind::Heartbeat => {
            let h: Heartbeat = take(&mut rest, "heartbeat")?;
            empty(rest, "heartbeat")?;
            Body::Heartbeat(h)
        }
        Kind::Traffic => {
            let h: TrafficHeader = take(&mut rest, "traffic")?;
            if count > MAX_ITEMS {
                return Err(malformed("traffic", format!("{count} neighbours")));
            }
            let v: Vec<NeighbourState> = take_all(rest, count, "traffic")?;
            if !v.iter().all(|n| {
                finite(&[n.age_s, n.x, n.y, n.theta, n.vx_mps, n.vy_mps])
                    && n.intent_m.iter().flatten().all(|x| x.is_finite())
            }) {
                return Err(malformed("traffic", "a number is not finite"));
            }
            Body::Traffic(h, v)
        }
    };
    Ok((header, body))
}

fn empty(rest: &[u8], kind: &'static str) -> Result<(), WireError> {
    if rest.is_empty() {
        Ok(())
    } else {
        Err(malformed(kind, format!("{} bytes too many", rest.len())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames() -> Vec<Body> {
        let mut cmd = Command {
            seq: 3,
            kind: 1,
            run_id: 9,
            ..Command::default()
        };
        cmd.set_path(&[[0.0, 0.0], [10.0, 5.0]], &[0.0, 0.1])
            .unwrap();
        vec![
            Body::Hello(Hello {
                robots: 2,
                pid: 7,
                state_hz: 20.0,
            }),
            Body::Welcome(
                Welcome {
                    time_scale: 5.0,
                    epoch_unix_ns: 1,
                },
                vec![[10.0, 0.0, 1.5], [20.0, 0.0, 1.5]],
            ),
            Body::State(
                BatchHeader {
                    seq: 4,
                    ..BatchHeader::default()
                },
                vec![
                    RobotState {
                        x: 1.0,
                        ..RobotState::default()
                    };
                    2
                ],
            ),
            Body::Events(vec![RobotEvent {
                seq: 1,
                kind: 2,
                ..RobotEvent::default()
            }]),
            Body::Command(Box::new(cmd)),
            Body::Heartbeat(Heartbeat {
                seq: 5,
                ..Heartbeat::default()
            }),
            Body::Traffic(TrafficHeader { seq: 1 }, vec![NeighbourState::default(); 3]),
        ]
    }

    #[test]
    fn every_kind_comes_back_whole() {
        let mut buf = Vec::new();
        for body in frames() {
            encode(42, 7, &body, &mut buf);
            let (h, back) = decode(&buf).unwrap();
            assert_eq!((h.session, h.ack, h.version), (42, 7, VERSION));
            assert_eq!(back.kind(), body.kind());
            let mut again = Vec::new();
            encode(42, 7, &back, &mut again);
            assert_eq!(again, buf);
        }
    }

    #[test]
    fn foreign_newer_older_and_cut_frames_are_errors() {
        let mut buf = Vec::new();
        encode(1, 0, &frames()[2], &mut buf);
        let err = |b: &[u8]| decode(b).err();
        assert_eq!(err(b"hello"), Some(WireError::Foreign));
        assert_eq!(err(&[0u8; 64]), Some(WireError::Foreign));
        let mut newer = buf.clone();
        newer[4..6].copy_from_slice(&(VERSION + 1).to_le_bytes());
        assert_eq!(err(&newer), Some(WireError::TooNew(VERSION + 1)));
        let mut older = buf.clone();
        older[4..6].copy_from_slice(&0u16.to_le_bytes());
        assert_eq!(err(&older), Some(WireError::TooOld(0)));
        for cut in [buf.len() - 1, 40, 33] {
            assert!(
                matches!(decode(&buf[..cut]), Err(WireError::Malformed { .. })),
                "{cut}"
            );
        }
        let mut kind = buf.clone();
        kind[6..8].copy_from_slice(&99u16.to_le_bytes());
        assert!(matches!(decode(&kind), Err(WireError::Malformed { .. })));
        // a count that does not match the body
        let mut count = buf.clone();
        count[24..28].copy_from_slice(&3u32.to_le_bytes());
        assert!(matches!(decode(&count), Err(WireError::Malformed { .. })));
    }

    #[test]
    fn a_state_with_a_nan_is_refused() {
        let mut buf = Vec::new();
        let bad = Body::State(
            BatchHeader::default(),
            vec![RobotState {
                y: f64::NAN,
                ..RobotState::default()
            }],
        );
        encode(1, 0, &bad, &mut buf);
        assert!(matches!(
            decode(&buf),
            Err(WireError::Malformed { kind: "state", .. })
        ));
    }

    #[test]
    fn keys_name_their_worker() {
        assert_eq!(worker_of_up_key(&up_key("r2")), Some("r2"));
        assert_eq!(worker_of_up_key(&down_key("r2")), None);
        assert_eq!(worker_of_up_key("skimmer/fleet//up"), None);
        assert_eq!(worker_of_up_key("skimmer/fleet/a/b/up"), None);
        assert_eq!(worker_of_up_key("other/r2/up"), None);
    }

    proptest::proptest! {
        /// Any bytes, and any valid frame with bytes flipped or cut, decode to a frame or an
        /// error: never a panic.
        #[test]
        fn no_input_panics(
            raw in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..600),
            which in 0usize..7,
            flips in proptest::collection::vec((0usize..30000, proptest::prelude::any::<u8>()), 0..8),
            cut in 0usize..30000,
        ) {
            let _ = decode(&raw);
            let mut buf = Vec::new();
            encode(1, 2, &frames()[which], &mut buf);
            for (at, b) in flips {
                let n = buf.len();
                buf[at % n] ^= b;
            }
            let n = buf.len();
            let _ = decode(&buf[..cut % (n + 1)]);
            let _ = decode(&buf);
        }
    }
}
