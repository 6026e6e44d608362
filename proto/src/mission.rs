//! Missions: the trash map and the fleet that go into the coverage planner, and the plan that comes out.
//!
//! All geometry is in the local metric frame of the crate: metres, x east, y north. Every struct
//! rejects unknown JSON fields so that a typo in a map file is an error, not a silently ignored key.
//! Each derives `utoipa::ToSchema` for the mothership's OpenAPI document.

use serde::{Deserialize, Serialize};

use crate::Waypoint;

/// The frame tag of a local trash map; only `"local"` (metres, x east, y north) exists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, utoipa::ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum Frame {
    /// metres east/north of an arbitrary local origin
    #[default]
    Local,
}

/// A trash map in the local metric frame (the GeoJSON form is projected into this one).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TrashMap {
    /// always `local`
    pub frame: Frame,
    /// where runs start and end (unloading point), `[x, y]` [m]
    #[schema(value_type = PointSchema)]
    pub mothership: Waypoint,
    /// the trash regions
    pub regions: Vec<Region>,
    /// where the local frame's origin is on the earth, `[lon, lat]` [deg] (WGS 84): set for a
    /// map that came as GeoJSON, so that exports (the mission report's GeoJSON) go back to WGS 84
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Vec<f64>>)]
    pub geo_origin: Option<[f64; 2]>,
}

/// Largest coordinate the mothership's planner accepts, in the OpenAPI document [m]; the
/// planner's own bound is `skimmer_server::plan::validate::MAX_COORD_M` (a test keeps them equal).
pub const SCHEMA_MAX_COORD_M: f64 = 1e8;

/// A point `[x, y]` [m] (the OpenAPI form of [`Waypoint`]: exactly two numbers, each within
/// ±[`SCHEMA_MAX_COORD_M`]).
#[derive(Debug)]
pub struct PointSchema;

impl utoipa::PartialSchema for PointSchema {
    fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
        use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, Type};
        ArrayBuilder::new()
            .items(
                ObjectBuilder::new()
                    .schema_type(Type::Number)
                    .minimum(Some(-SCHEMA_MAX_COORD_M))
                    .maximum(Some(SCHEMA_MAX_COORD_M)),
            )
            .min_items(Some(2))
            .max_items(Some(2))
            .description(Some("`[x, y]` [m], each within ±1e8 m"))
            .into()
    }
}

/// Most points in one ring (an outline or a hole): the planner refuses more (422), and the OpenAPI
/// document says so.
pub const MAX_RING_VERTICES: usize = 5_000;

/// A ring `[[x, y], ...]` [m] (the OpenAPI form of a polygon or hole): 3 to
/// [`MAX_RING_VERTICES`] points.
/// That they are distinct, span an area and do not cross is checked by the planner (422).
#[derive(Debug)]
pub struct RingSchema;

impl utoipa::PartialSchema for RingSchema {
    fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
        use utoipa::openapi::schema::ArrayBuilder;
        ArrayBuilder::new()
            .items(utoipa::openapi::Ref::from_schema_name("Point"))
            .min_items(Some(3))
            .max_items(Some(MAX_RING_VERTICES))
            .description(Some(
                "a simple ring of at least 3 distinct points, `[x, y]` [m], either orientation, \
                 closing point optional",
            ))
            .into()
    }
}

impl utoipa::ToSchema for RingSchema {
    fn name() -> std::borrow::Cow<'static, str> {
        "Ring".into()
    }
}

impl utoipa::ToSchema for PointSchema {
    fn name() -> std::borrow::Cow<'static, str> {
        "Point".into()
    }
}

/// One trash region: a simple polygon minus simple holes, with a uniform surface density.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// outer ring, `[x, y]` [m], either orientation, closing point optional; at most
    /// [`MAX_RING_VERTICES`] points per ring (holes too), and the planner's limits per region and
    /// map (docs/planner.md)
    #[schema(value_type = RingSchema)]
    pub polygon: Vec<Waypoint>,
    /// rings that hold no trash and must not be crossed by lanes (islands, moored boats) [m]
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    #[schema(value_type = Vec<RingSchema>)]
    pub holes: Vec<Vec<Waypoint>>,
    /// floating trash per unit surface, ≥ 0 [kg/m²]
    #[schema(minimum = 0.0)]
    pub density_kg_per_m2: f64,
}

/// The robots available for a plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Fleet {
    /// the robots, in the order their plans are reported
    pub robots: Vec<RobotSpec>,
}

impl Default for Fleet {
    /// The mothership's own robots: three skimmers `r1`..`r3` with the default [`RobotSpec`].
    fn default() -> Self {
        Fleet {
            robots: (1..=3)
                .map(|i| RobotSpec {
                    id: format!("r{i}"),
                    ..RobotSpec::default()
                })
                .collect(),
        }
    }
}

/// One skimmer robot as the planner sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// unique robot id, e.g. `r1`
    pub id: String,
    /// trash the hold takes before the robot must unload, > 0 [kg]
    #[serde(default = "RobotSpec::default_capacity_kg")]
    #[schema(exclusive_minimum = 0.0)]
    pub capacity_kg: f64,
    /// swath swept by the intake; lane spacing, > 0 [m]
    #[serde(default = "RobotSpec::default_intake_width_m")]
    #[schema(exclusive_minimum = 0.0)]
    pub intake_width_m: f64,
    /// cruise speed of the velocity profile, eq 21, > 0 [m/s]
    #[serde(default = "RobotSpec::default_v_d")]
    #[schema(exclusive_minimum = 0.0)]
    pub v_d: f64,
}

impl RobotSpec {
    /// Default hold: 500 kg, a plausible load for a 6 m skimmer of Table 1 (not given by the paper).
    pub const DEFAULT_CAPACITY_KG: f64 = 500.0;
    /// Default intake width: the beam of Table 1 [m].
    pub const DEFAULT_INTAKE_WIDTH_M: f64 = 2.0;
    /// Default cruise speed: the paper's §4.5 value [m/s].
    pub const DEFAULT_V_D: f64 = 2.0;

    fn default_capacity_kg() -> f64 {
        Self::DEFAULT_CAPACITY_KG
    }
    fn default_intake_width_m() -> f64 {
        Self::DEFAULT_INTAKE_WIDTH_M
    }
    fn default_v_d() -> f64 {
        Self::DEFAULT_V_D
    }
}

impl Default for RobotSpec {
    fn default() -> Self {
        RobotSpec {
            id: "r1".into(),
            capacity_kg: Self::DEFAULT_CAPACITY_KG,
            intake_width_m: Self::DEFAULT_INTAKE_WIDTH_M,
            v_d: Self::DEFAULT_V_D,
        }
    }
}

/// Parameters of the planner: the look-ahead bounds of the robot's improved pure pursuit
/// (eqs 18–21), which set how much each turn slows the robot and where it declares a waypoint
/// reached, and the margins that make the lanes cover the region for a follower that is not
/// exact (README, "Planning for the follower").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerParams {
    /// minimum look-ahead distance l_min, > 0 and ≤ l_max [m] (paper §4.5: 1.5)
    #[schema(exclusive_minimum = 0.0)]
    pub l_min_m: f64,
    /// maximum look-ahead distance l_max, ≥ l_min [m] (paper: 8.0)
    #[schema(exclusive_minimum = 0.0)]
    pub l_max_m: f64,
    /// how much adjacent lanes' swaths overlap: lanes are laid `intake − overlap` apart, in
    /// [0, intake/2) [m]. The default covers the follower's measured cross-track error where a
    /// lane begins after a turn (README).
    #[schema(minimum = 0.0)]
    pub lane_overlap_m: f64,
    /// how far each lane runs on past the region's edge at both ends (and two runs overlap where
    /// the hopper's capacity cuts a lane), ≥ 0 [m]: the robot declares a waypoint reached l_min
    /// short of it (eq 23) and turns there, and after the turn onto the next lane it swings about
    /// as far again before it holds the lane, so a lane that ends at the edge leaves water
    /// unswept at both ends. Default: 2 × l_min (README, "Planning for the follower").
    #[schema(minimum = 0.0)]
    pub lane_extension_m: Option<f64>,
    /// unloading berths the schedule queues the runs' ends for (one robot unloads per berth at
    /// a time; 0: none, all unload at once), 0–64; default: the mothership's `--berths` (1 for
    /// `mothership plan`)
    #[schema(minimum = 0, maximum = 64)]
    pub berths: Option<u32>,
    /// time a robot takes to unload at a berth, 0–3600 [s] (the worker's `--unload-time-s`)
    #[schema(minimum = 0.0, maximum = 3600.0)]
    pub unload_time_s: f64,
}

impl PlannerParams {
    /// Default lane overlap [m] (see [`PlannerParams::lane_overlap_m`]).
    pub const DEFAULT_LANE_OVERLAP_M: f64 = 0.3;
    /// Default unloading time [s]: the worker's.
    pub const DEFAULT_UNLOAD_TIME_S: f64 = 10.0;
    /// Berths when the request names none and the caller has no dock of its own.
    pub const DEFAULT_BERTHS: u32 = 1;

    /// The lane extension in effect [m].
    pub fn lane_extension_m(&self) -> f64 {
        self.lane_extension_m.unwrap_or(2.0 * self.l_min_m)
    }
}

impl Default for PlannerParams {
    fn default() -> Self {
        PlannerParams {
            l_min_m: 1.5,
            l_max_m: 8.0,
            lane_overlap_m: Self::DEFAULT_LANE_OVERLAP_M,
            lane_extension_m: None,
            berths: None,
            unload_time_s: Self::DEFAULT_UNLOAD_TIME_S,
        }
    }
}

/// Everything the planner needs: map, fleet and time-model parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PlanRequest {
    /// the trash map, local frame
    pub map: TrashMap,
    /// the robots; the mothership's defaults when absent
    #[serde(default)]
    pub fleet: Fleet,
    /// time-model parameters
    #[serde(default)]
    pub params: PlannerParams,
}

/// The planner's answer: runs per robot and totals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    /// one entry per robot of the fleet, in fleet order (a robot may have no runs)
    pub robots: Vec<RobotPlan>,
    /// figures over the whole plan
    pub totals: PlanTotals,
}

/// The runs of one robot, executed in order, each starting and ending at the mothership.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RobotPlan {
    /// robot id from the fleet
    pub robot_id: String,
    /// runs in execution order
    pub runs: Vec<Run>,
    /// sum of the runs' lengths [m]
    pub length_m: f64,
    /// sum of the runs' estimated times: when this robot is back for good [s]
    pub time_s: f64,
}

/// One sortie: mothership → sweep lanes → mothership.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Run {
    /// robot that flies the run
    pub robot_id: String,
    /// indices into `TrashMap::regions` that this run sweeps (sorted, unique)
    pub regions: Vec<usize>,
    /// path, `[x, y]` [m]; first and last are the mothership
    #[schema(value_type = Vec<Vec<f64>>)]
    pub waypoints: Vec<Waypoint>,
    /// index of the first waypoint of the sweep part (end of the outbound transit)
    pub sweep_start: usize,
    /// index of the last waypoint of the sweep part (start of the return transit)
    pub sweep_end: usize,
    /// indices `i` such that `waypoints[i] → waypoints[i + 1]` is a swept lane (the other sweep
    /// segments are the turns between lanes)
    pub lanes: Vec<usize>,
    /// number of (possibly partial) lanes swept
    pub lane_count: usize,
    /// estimated trash collected, ≤ the robot's capacity [kg]
    pub trash_kg: f64,
    /// path length [m]
    pub length_m: f64,
    /// estimated duration at the robot's v_d with the eq 21 velocity profile [s]
    pub est_time_s: f64,
    /// planned start, counted from the start of the plan [s]
    pub start_s: f64,
}

/// Figures over the whole plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PlanTotals {
    /// trash area: regions with density > 0, holes excluded [m²]
    pub area_m2: f64,
    /// trash on the map: Σ area × density [kg]
    pub trash_kg: f64,
    /// trash assigned to runs: Σ runs' trash_kg [kg] (equals `trash_kg` up to rounding)
    pub planned_trash_kg: f64,
    /// fraction of the trash area within half a swath of a lane, in [0, 1]
    pub covered_fraction: f64,
    /// number of runs
    pub run_count: usize,
    /// number of (possibly partial) lanes over all runs
    pub lane_count: usize,
    /// Σ of all runs' lengths [m]
    pub total_length_m: f64,
    /// time until the last robot has unloaded at the mothership, its runs back to back and
    /// their ends queued for the berths (`params.berths`, `params.unload_time_s`) [s]
    pub makespan_s: f64,
    /// time the robots wait for a free berth, summed over the runs [s]
    #[serde(default)]
    pub dock_wait_s: f64,
    /// the planned overlap of adjacent lanes' swaths [m] (`params.lane_overlap_m`; the mission
    /// report states the overlap achieved)
    #[serde(default)]
    pub lane_overlap_m: f64,
    /// how far lanes run on past the region's edge [m] (`params.lane_extension_m` in effect)
    #[serde(default)]
    pub lane_extension_m: f64,
}
