//! The telemetry state frame's two encodings, made from one fleet snapshot:
//! - **JSON** (`format=json`, the default): `{"type": "state", "t", "seq", "robots": [...]}` with
//!   every field of every robot, or only the `fields` asked for (and `robot_id`);
//! - **binary** (`format=binary`): a WebSocket binary message of fixed little-endian columns, a fifth
//!   of the JSON's bytes with every field (148 against 749 B a robot, BENCHMARKS.md). Its layout, version 1:
//!
//! | offset | type | what |
//! | --- | --- | --- |
//! | 0 | `[u8; 4]` | magic `SKTS` |
//! | 4 | u16 | layout version, 1 |
//! | 6 | u16 | C, the number of columns |
//! | 8 | u32 | N, the number of robots |
//! | 12 | u32 | 0 (reserved) |
//! | 16 | f64 | `t`, wall clock [s since the Unix epoch] |
//! | 24 | u64 | `seq` |
//! | 32 | `[u8; C]` | the columns' codes ([`COLUMNS`]), ascending, zero-padded to a multiple of 8 |
//! | … | | the columns in that order: N values each (robot k's is the k-th), each column zero-padded to a multiple of 8 bytes |
//!
//! Numeric columns come first (so every one starts at an offset the header alone gives, aligned to
//! 8 bytes for typed-array views), then the string columns: N × (u16 length, UTF-8 bytes). The
//! robot id (code 31) is always there, last. A field of the JSON maps to one column or, for
//! `lookahead`, `current_estimate` and `drift_m`, to two. Modes are [`RobotMode`]'s wire values,
//! health is 0 starting, 1 up, 2 lost; a run id of 0 means none. A reader skips codes it does not
//! know by their type, which [`COLUMNS`] fixes for good: a new column gets a new code, a changed
//! one a new layout version.

use serde::Serialize;
use serde::ser::SerializeMap;
use skimmer_proto::shm::RobotMode;

use crate::fleet::{Health, RobotTelemetry};

/// How a client wants its state frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Format {
    /// JSON text messages
    #[default]
    Json,
    /// the binary layout of the module doc
    Binary,
}

/// A field of [`RobotTelemetry`] a client can ask for by its JSON name (`robot_id` is always
/// sent). The order is the JSON's.
pub const FIELDS: [&str; 27] = [
    "worker_id",
    "health",
    "mode",
    "x",
    "y",
    "theta",
    "v_x",
    "v_y",
    "omega",
    "v_ref",
    "omega_ref",
    "l_d",
    "lookahead",
    "u_left",
    "u_right",
    "trash_on_board_kg",
    "capacity_kg",
    "distance_m",
    "energy_j",
    "run_id",
    "waypoint_index",
    "waypoint_count",
    "sim_time_s",
    "publish_unix_ns",
    "receive_unix_ns",
    "current_estimate",
    "drift_m",
];

/// A set of [`FIELDS`] (bit i: `FIELDS[i]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FieldSet(u32);

impl FieldSet {
    /// Every field.
    pub const ALL: FieldSet = FieldSet((1 << FIELDS.len()) - 1);

    /// From a comma-separated list of JSON names (repeats are fine); the error names the first
    /// unknown one.
    pub fn parse(list: &str) -> Result<FieldSet, String> {
        let mut bits = 0u32;
        for name in list.split(',') {
            if name == "robot_id" {
                continue;
            }
            let i = FIELDS.iter().position(|f| *f == name).ok_or_else(|| {
                format!(
                    "fields: no field {name:?} (robot_id, {})",
                    FIELDS.join(", ")
                )
            })?;
            bits |= 1 << i;
        }
        Ok(FieldSet(bits))
    }

    fn has(self, name: &str) -> bool {
        FIELDS
            .iter()
            .position(|f| *f == name)
            .is_some_and(|i| self.0 & (1 << i) != 0)
    }
}

/// The value type of a binary column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColType {
    /// u8
    U8,
    /// u32
    U32,
    /// u64
    U64,
    /// f32
    F32,
    /// f64
    F64,
    /// u16 length and UTF-8 bytes
    Str,
}

impl ColType {
    /// Bytes per value (strings: 0, they vary).
    pub fn size(self) -> usize {
        match self {
            ColType::U8 => 1,
            ColType::U32 | ColType::F32 => 4,
            ColType::U64 | ColType::F64 => 8,
            ColType::Str => 0,
        }
    }
}

/// One binary column: its code, its name (what the browser calls it), the JSON field it comes
/// from, and its type.
#[derive(Debug, Clone, Copy)]
pub struct Column {
    /// code in the frame's header
    pub code: u8,
    /// column name: the JSON field's, or `field_x`/`field_y` (`current_east_mps`, …) for pairs
    pub name: &'static str,
    /// the JSON field of [`FIELDS`] it belongs to (`robot_id` for the id)
    pub field: &'static str,
    /// value type
    pub ty: ColType,
}

const fn col(code: u8, name: &'static str, field: &'static str, ty: ColType) -> Column {
    Column {
        code,
        name,
        field,
        ty,
    }
}

/// Every binary column, by code (numeric ones first, then the strings; the id last).
/// Positions are f64 (a robot 10 km out keeps its millimetres); the rest f32.
pub const COLUMNS: [Column; 31] = [
    col(1, "health", "health", ColType::U8),
    col(2, "mode", "mode", ColType::U8),
    col(3, "x", "x", ColType::F64),
    col(4, "y", "y", ColType::F64),
    col(5, "theta", "theta", ColType::F32),
    col(6, "v_x", "v_x", ColType::F32),
    col(7, "v_y", "v_y", ColType::F32),
    col(8, "omega", "omega", ColType::F32),
    col(9, "v_ref", "v_ref", ColType::F32),
    col(10, "omega_ref", "omega_ref", ColType::F32),
    col(11, "l_d", "l_d", ColType::F32),
    col(12, "lookahead_x", "lookahead", ColType::F64),
    col(13, "lookahead_y", "lookahead", ColType::F64),
    col(14, "u_left", "u_left", ColType::F32),
    col(15, "u_right", "u_right", ColType::F32),
    col(16, "trash_on_board_kg", "trash_on_board_kg", ColType::F32),
    col(17, "capacity_kg", "capacity_kg", ColType::F32),
    col(18, "distance_m", "distance_m", ColType::F32),
    col(19, "energy_j", "energy_j", ColType::F32),
    col(20, "run_id", "run_id", ColType::U32),
    col(21, "waypoint_index", "waypoint_index", ColType::U32),
    col(22, "waypoint_count", "waypoint_count", ColType::U32),
    col(23, "sim_time_s", "sim_time_s", ColType::F64),
    col(24, "publish_unix_ns", "publish_unix_ns", ColType::U64),
    col(25, "receive_unix_ns", "receive_unix_ns", ColType::U64),
    col(26, "current_east_mps", "current_estimate", ColType::F32),
    col(27, "current_north_mps", "current_estimate", ColType::F32),
    col(28, "drift_x_m", "drift_m", ColType::F32),
    col(29, "drift_y_m", "drift_m", ColType::F32),
    col(30, "worker_id", "worker_id", ColType::Str),
    col(31, "robot_id", "robot_id", ColType::Str),
];

/// The binary layout's magic and version.
pub const MAGIC: [u8; 4] = *b"SKTS";
/// Layout version of the module doc.
pub const VERSION: u16 = 1;
const HEADER: usize = 32;

fn health_code(h: Health) -> u8 {
    match h {
        Health::Starting => 0,
        Health::Up => 1,
        Health::Lost => 2,
    }
}

fn mode_code(m: RobotMode) -> u8 {
    m as u8
}

fn pad8(out: &mut Vec<u8>) {
    while !out.len().is_multiple_of(8) {
        out.push(0);
    }
}

/// Writes column `c` of `robots` to `out`.
fn write_column(out: &mut Vec<u8>, c: &Column, robots: &[&RobotTelemetry]) {
    for r in robots {
        match c.code {
            1 => out.push(health_code(r.health)),
            2 => out.push(mode_code(r.mode)),
            3 => out.extend_from_slice(&r.x.to_le_bytes()),
            4 => out.extend_from_slice(&r.y.to_le_bytes()),
            5 => out.extend_from_slice(&(r.theta as f32).to_le_bytes()),
            6 => out.extend_from_slice(&(r.v_x as f32).to_le_bytes()),
            7 => out.extend_from_slice(&(r.v_y as f32).to_le_bytes()),
            8 => out.extend_from_slice(&(r.omega as f32).to_le_bytes()),
            9 => out.extend_from_slice(&(r.v_ref as f32).to_le_bytes()),
            10 => out.extend_from_slice(&(r.omega_ref as f32).to_le_bytes()),
            11 => out.extend_from_slice(&(r.l_d as f32).to_le_bytes()),
            12 => out.extend_from_slice(&r.lookahead[0].to_le_bytes()),
            13 => out.extend_from_slice(&r.lookahead[1].to_le_bytes()),
            14 => out.extend_from_slice(&(r.u_left as f32).to_le_bytes()),
            15 => out.extend_from_slice(&(r.u_right as f32).to_le_bytes()),
            16 => out.extend_from_slice(&(r.trash_on_board_kg as f32).to_le_bytes()),
            17 => out.extend_from_slice(&(r.capacity_kg as f32).to_le_bytes()),
            18 => out.extend_from_slice(&(r.distance_m as f32).to_le_bytes()),
            19 => out.extend_from_slice(&(r.energy_j as f32).to_le_bytes()),
            // a run id past u32 (not made by a store numbering from 1) reads as none
            20 => {
                let id = r.run_id.map_or(0, |id| u32::try_from(id.0).unwrap_or(0));
                out.extend_from_slice(&id.to_le_bytes())
            }
            21 => out.extend_from_slice(&r.waypoint_index.to_le_bytes()),
            22 => out.extend_from_slice(&r.waypoint_count.to_le_bytes()),
            23 => out.extend_from_slice(&r.sim_time_s.to_le_bytes()),
            24 => out.extend_from_slice(&r.publish_unix_ns.to_le_bytes()),
            25 => out.extend_from_slice(&r.receive_unix_ns.to_le_bytes()),
            26 => out.extend_from_slice(&(r.current_estimate.east_mps as f32).to_le_bytes()),
            27 => out.extend_from_slice(&(r.current_estimate.north_mps as f32).to_le_bytes()),
            28 => out.extend_from_slice(&(r.drift_m[0] as f32).to_le_bytes()),
            29 => out.extend_from_slice(&(r.drift_m[1] as f32).to_le_bytes()),
            30 | 31 => {
                let s = if c.code == 30 {
                    &r.worker_id
                } else {
                    &r.robot_id
                };
                // ids and worker names are short; one past 64 KiB is cut at a char boundary
                let mut n = s.len().min(u16::MAX as usize);
                while !s.is_char_boundary(n) {
                    n -= 1;
                }
                out.extend_from_slice(&(n as u16).to_le_bytes());
                out.extend_from_slice(&s.as_bytes()[..n]);
            }
            _ => {}
        }
    }
    pad8(out);
}

/// The binary state frame (module doc) of `robots`' `fields`.
pub fn binary(robots: &[&RobotTelemetry], fields: FieldSet, t: f64, seq: u64) -> Vec<u8> {
    let cols: Vec<&Column> = COLUMNS
        .iter()
        .filter(|c| c.field == "robot_id" || fields.has(c.field))
        .collect();
    let numeric: usize = cols.iter().map(|c| c.ty.size() * robots.len()).sum();
    let mut out = Vec::with_capacity(HEADER + 8 + numeric + cols.len() * 8 + robots.len() * 8);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(cols.len() as u16).to_le_bytes());
    out.extend_from_slice(&(robots.len() as u32).to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&t.to_le_bytes());
    out.extend_from_slice(&seq.to_le_bytes());
    out.extend(cols.iter().map(|c| c.code));
    pad8(&mut out);
    for c in &cols {
        write_column(&mut out, c, robots);
    }
    out
}

/// One robot's selected fields, for the JSON frame.
#[derive(Debug)]
pub struct Selected<'a>(pub &'a RobotTelemetry, pub FieldSet);

impl Serialize for Selected<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let (r, f) = (self.0, self.1);
        if f == FieldSet::ALL {
            return r.serialize(s);
        }
        let mut m = s.serialize_map(None)?;
        m.serialize_entry("robot_id", &r.robot_id)?;
        for (i, name) in FIELDS.iter().enumerate() {
            if f.0 & (1 << i) == 0 {
                continue;
            }
            match *name {
                "worker_id" => m.serialize_entry(name, &r.worker_id)?,
                "health" => m.serialize_entry(name, &r.health)?,
                "mode" => m.serialize_entry(name, &r.mode)?,
                "x" => m.serialize_entry(name, &r.x)?,
                "y" => m.serialize_entry(name, &r.y)?,
                "theta" => m.serialize_entry(name, &r.theta)?,
                "v_x" => m.serialize_entry(name, &r.v_x)?,
                "v_y" => m.serialize_entry(name, &r.v_y)?,
                "omega" => m.serialize_entry(name, &r.omega)?,
                "v_ref" => m.serialize_entry(name, &r.v_ref)?,
                "omega_ref" => m.serialize_entry(name, &r.omega_ref)?,
                "l_d" => m.serialize_entry(name, &r.l_d)?,
                "lookahead" => m.serialize_entry(name, &r.lookahead)?,
                "u_left" => m.serialize_entry(name, &r.u_left)?,
                "u_right" => m.serialize_entry(name, &r.u_right)?,
                "trash_on_board_kg" => m.serialize_entry(name, &r.trash_on_board_kg)?,
                "capacity_kg" => m.serialize_entry(name, &r.capacity_kg)?,
                "distance_m" => m.serialize_entry(name, &r.distance_m)?,
                "energy_j" => m.serialize_entry(name, &r.energy_j)?,
                "run_id" => m.serialize_entry(name, &r.run_id)?,
                "waypoint_index" => m.serialize_entry(name, &r.waypoint_index)?,
                "waypoint_count" => m.serialize_entry(name, &r.waypoint_count)?,
                "sim_time_s" => m.serialize_entry(name, &r.sim_time_s)?,
                "publish_unix_ns" => m.serialize_entry(name, &r.publish_unix_ns)?,
                "receive_unix_ns" => m.serialize_entry(name, &r.receive_unix_ns)?,
                "current_estimate" => m.serialize_entry(name, &r.current_estimate)?,
                "drift_m" => m.serialize_entry(name, &r.drift_m)?,
                _ => {}
            }
        }
        m.end()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::ids::RunId;

    fn robot(id: &str, x: f64) -> RobotTelemetry {
        RobotTelemetry {
            robot_id: id.into(),
            worker_id: "w1".into(),
            health: Health::Up,
            mode: RobotMode::Sweeping,
            x,
            y: -2.5,
            theta: 0.5,
            lookahead: [x + 3.0, 1.25],
            run_id: Some(RunId(7)),
            waypoint_index: 3,
            sim_time_s: 12.345,
            publish_unix_ns: 1_797_000_000_123_456_789,
            drift_m: [1.5, -0.25],
            ..Default::default()
        }
    }

    /// A frame as read back: t, seq, (code, values as f64) per numeric column, robot ids.
    type Read = (f64, u64, Vec<(u8, Vec<f64>)>, Vec<String>);

    /// A reader written from the module doc alone.
    fn read(b: &[u8]) -> Read {
        let u16_at = |o: usize| u16::from_le_bytes([b[o], b[o + 1]]) as usize;
        let u32_at = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap()) as usize;
        assert_eq!(&b[0..4], b"SKTS");
        assert_eq!(u16_at(4), 1);
        let (c, n) = (u16_at(6), u32_at(8));
        let t = f64::from_le_bytes(b[16..24].try_into().unwrap());
        let seq = u64::from_le_bytes(b[24..32].try_into().unwrap());
        let codes = &b[32..32 + c];
        let mut o = 32 + c.div_ceil(8) * 8;
        let (mut cols, mut ids) = (vec![], vec![]);
        for &code in codes {
            let col = COLUMNS.iter().find(|k| k.code == code).unwrap();
            let mut vals = vec![];
            for _ in 0..n {
                let v = match col.ty {
                    ColType::U8 => b[o] as f64,
                    ColType::U32 => u32_at(o) as f64,
                    ColType::U64 => u64::from_le_bytes(b[o..o + 8].try_into().unwrap()) as f64,
                    ColType::F32 => f32::from_le_bytes(b[o..o + 4].try_into().unwrap()) as f64,
                    ColType::F64 => f64::from_le_bytes(b[o..o + 8].try_into().unwrap()),
                    ColType::Str => {
                        let len = u16_at(o);
                        let s = String::from_utf8(b[o + 2..o + 2 + len].to_vec()).unwrap();
                        o += 2 + len;
                        if code == 31 {
                            ids.push(s);
                        }
                        continue;
                    }
                };
                o += col.ty.size();
                vals.push(v);
            }
            o = o.div_ceil(8) * 8;
            cols.push((code, vals));
        }
        assert_eq!(o, b.len(), "no bytes past the last column");
        (t, seq, cols, ids)
    }

    #[test]
    fn the_binary_frame_reads_back_by_its_documented_layout() {
        let (a, b) = (robot("r1", 10.0), robot("robot-two", -4000.125));
        let f =
            FieldSet::parse("x,mode,lookahead,run_id,sim_time_s,health,drift_m,worker_id").unwrap();
        let bytes = binary(&[&a, &b], f, 1.5e9, 42);
        let (t, seq, cols, ids) = read(&bytes);
        assert_eq!((t, seq), (1.5e9, 42));
        assert_eq!(ids, ["r1", "robot-two"]);
        let get = |code: u8| cols.iter().find(|c| c.0 == code).unwrap().1.clone();
        let codes: Vec<u8> = cols.iter().map(|c| c.0).collect();
        assert_eq!(codes, [1, 2, 3, 12, 13, 20, 23, 28, 29, 30, 31]);
        assert_eq!(get(1), [1.0, 1.0]);
        assert_eq!(get(2), [RobotMode::Sweeping as u8 as f64; 2]);
        assert_eq!(get(3), [10.0, -4000.125]);
        assert_eq!(get(12), [13.0, -3997.125]);
        assert_eq!(get(13), [1.25, 1.25]);
        assert_eq!(get(20), [7.0, 7.0]);
        assert_eq!(get(23), [12.345, 12.345]);
        assert_eq!(get(28), [1.5, 1.5]);
        assert_eq!(get(29), [-0.25, -0.25]);
    }

    #[test]
    fn every_column_reads_back_and_the_numeric_ones_are_aligned() {
        let rs: Vec<RobotTelemetry> = (0..3).map(|i| robot(&format!("r{i}"), i as f64)).collect();
        let refs: Vec<&RobotTelemetry> = rs.iter().collect();
        let bytes = binary(&refs, FieldSet::ALL, 0.0, 1);
        let (_, _, cols, ids) = read(&bytes);
        assert_eq!(cols.len(), COLUMNS.len());
        assert_eq!(ids, ["r0", "r1", "r2"]);
        // no robot: a header and the codes, still readable
        let (_, _, cols, ids) = read(&binary(&[], FieldSet::ALL, 0.0, 2));
        assert!(cols.iter().all(|c| c.1.is_empty()) && ids.is_empty());
    }

    /// Three robots with a different, non-zero value in every field.
    fn golden_robots() -> Vec<RobotTelemetry> {
        (0..3u32)
            .map(|i| {
                let f = i as f64 + 1.0;
                RobotTelemetry {
                    robot_id: ["r1", "r-two", "robot_drei"][i as usize].into(),
                    worker_id: format!("w{i}"),
                    link: Default::default(),
                    health: [Health::Up, Health::Lost, Health::Starting][i as usize],
                    mode: [RobotMode::Sweeping, RobotMode::LinkLost, RobotMode::Idle][i as usize],
                    x: 1_234.567_891 * f,
                    y: -98.765_432_1 * f,
                    theta: 0.1 * f,
                    v_x: 1.1 * f,
                    v_y: -0.01 * f,
                    omega: 0.2 * f,
                    v_ref: 1.3 * f,
                    omega_ref: -0.3 * f,
                    l_d: 2.7 * f,
                    lookahead: [1236.1 * f, -97.3 * f],
                    u_left: 45.5 * f,
                    u_right: -12.25 * f,
                    trash_on_board_kg: 3.3 * f,
                    capacity_kg: 30.0 * f,
                    distance_m: 1000.1 * f,
                    energy_j: 123_456.7 * f,
                    run_id: (i != 2).then_some(RunId(40 + i as u64)),
                    waypoint_index: 3 + i,
                    waypoint_count: 17 + i,
                    sim_time_s: 312.345_678 * f,
                    publish_unix_ns: 1_797_000_000_123_456_789 + i as u64,
                    receive_unix_ns: 1_797_000_000_124_456_789 + i as u64,
                    current_estimate: crate::fleet::CurrentEstimate {
                        east_mps: 0.11 * f,
                        north_mps: -0.07 * f,
                    },
                    drift_m: [5.5 * f, -2.25 * f],
                    intent: None,
                }
            })
            .collect()
    }

    /// The wire format of version 1, pinned: web/test/fixtures/state-frame-v1.bin is what this
    /// build writes for [`golden_robots`] (and .json their JSON); web/test/frame.mjs reads the pair
    /// with the dashboard's reader. `UPDATE_GOLDEN=1` rewrites them (only with a new version).
    #[test]
    fn the_binary_frame_is_the_pinned_version_1() {
        let rs = golden_robots();
        let refs: Vec<&RobotTelemetry> = rs.iter().collect();
        let bin = binary(&refs, FieldSet::ALL, 1_797_000_000.25, 7);
        let json = serde_json::to_string_pretty(&rs).unwrap() + "\n";
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../web/test/fixtures");
        if std::env::var_os("UPDATE_GOLDEN").is_some() {
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(dir.join("state-frame-v1.bin"), &bin).unwrap();
            std::fs::write(dir.join("state-frame-v1.json"), &json).unwrap();
        }
        let want = std::fs::read(dir.join("state-frame-v1.bin")).unwrap();
        assert!(
            bin == want,
            "the binary frame changed: a new layout needs a new version"
        );
        let want = std::fs::read_to_string(dir.join("state-frame-v1.json")).unwrap();
        assert_eq!(json, want);
    }

    #[test]
    fn fields_parse_by_json_name_and_name_the_unknown_one() {
        assert_eq!(FieldSet::parse("robot_id").unwrap(), FieldSet(0));
        assert_eq!(
            FieldSet::parse("x,x").unwrap(),
            FieldSet::parse("x").unwrap()
        );
        let e = FieldSet::parse("x,speed").unwrap_err();
        assert!(e.contains("\"speed\""), "{e}");
        assert_eq!(FieldSet::parse(&FIELDS.join(",")).unwrap(), FieldSet::ALL);
        // every field has a column, and every column's field is a field
        for f in FIELDS {
            assert!(COLUMNS.iter().any(|c| c.field == f), "{f}");
        }
        for c in COLUMNS {
            assert!(
                c.field == "robot_id" || FIELDS.contains(&c.field),
                "{}",
                c.name
            );
        }
    }

    #[test]
    fn selected_json_has_the_id_and_only_the_fields_asked_for() {
        let r = robot("r1", 2.0);
        let v =
            serde_json::to_value(Selected(&r, FieldSet::parse("x,mode,drift_m").unwrap())).unwrap();
        assert_eq!(
            v,
            serde_json::json!({"robot_id": "r1", "x": 2.0, "mode": "sweeping", "drift_m": [1.5, -0.25]})
        );
        // all fields: exactly the full serialisation
        assert_eq!(
            serde_json::to_value(Selected(&r, FieldSet::ALL)).unwrap(),
            serde_json::to_value(&r).unwrap()
        );
        // a partial set serialises each field as the full one does
        let full = serde_json::to_value(&r).unwrap();
        for f in FIELDS {
            let one = serde_json::to_value(Selected(&r, FieldSet::parse(f).unwrap())).unwrap();
            assert_eq!(one[f], full[f], "{f}");
        }
    }
}
