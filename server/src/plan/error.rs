//! Planner errors: every input error names the offending feature (`regions[2].holes[0]`,
//! `fleet.robots[1]`) and says what is wrong with it.

/// What is wrong with one feature of the input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Problem {
    /// a coordinate is NaN or infinite
    #[error("point {index} has a non-finite coordinate")]
    NonFinite {
        /// index of the point in its ring
        index: usize,
    },
    /// a coordinate farther than [`crate::plan::validate::MAX_COORD_M`] from the origin
    #[error("point {index} is more than 1e8 m from the origin")]
    TooFar {
        /// index of the point
        index: usize,
    },
    /// a ring with fewer than 3 distinct points
    #[error("has {0} distinct points, at least 3 are needed")]
    TooFewPoints(usize),
    /// all points on a line
    #[error("has zero area (its points are collinear)")]
    ZeroArea,
    /// two edges of the same ring meet away from their shared vertex
    #[error("is self-intersecting: edge {0} meets edge {1}")]
    SelfIntersecting(usize, usize),
    /// two rings of the same region meet
    #[error("meets {0}")]
    Crosses(String),
    /// a hole not inside its polygon
    #[error("is not inside its polygon")]
    HoleOutside,
    /// a hole inside another hole
    #[error("lies inside {0}")]
    Nested(String),
    /// density negative or not finite
    #[error("density {0} kg/m² is negative or not finite")]
    BadDensity(f64),
    /// region too large to plan
    #[error("area {0:.0} m² exceeds the limit of 100 km²")]
    TooLarge(f64),
    /// more vertices than a limit of [`crate::plan::validate::Limits`]
    #[error("has {count} vertices, more than the limit of {limit} per {scope}")]
    TooManyVertices {
        /// vertices sent
        count: usize,
        /// the limit
        limit: usize,
        /// what the limit is per: `ring`, `region (outline and holes)`, `map`
        scope: &'static str,
    },
    /// a quantity that must be strictly positive and finite
    #[error("{field} must be positive and finite, got {value}")]
    NotPositive {
        /// field name with unit
        field: &'static str,
        /// offending value
        value: f64,
    },
    /// free-form problem (GeoJSON structure, fleet ids, look-ahead bounds)
    #[error("{0}")]
    Other(String),
}

/// Why no plan could be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// a feature of the map, the fleet or the parameters is invalid
    #[error("{at}: {problem}")]
    Invalid {
        /// the feature, e.g. `regions[2].holes[0]`
        at: String,
        /// what is wrong with it
        problem: Problem,
    },
    /// the lane count guard (10⁶)
    #[error(
        "the map needs {lanes} lanes at intake width {intake_width_m} m, more than the limit of {limit}"
    )]
    TooManyLanes {
        /// lanes needed
        lanes: u64,
        /// limit
        limit: u64,
        /// swath used [m]
        intake_width_m: f64,
    },
    /// the run count guard ([`crate::plan::MAX_RUNS`])
    #[error(
        "the map needs at least {runs} runs with a hold of {capacity_kg} kg, more than the limit of {limit}"
    )]
    TooManyRuns {
        /// runs needed at least
        runs: f64,
        /// limit
        limit: u64,
        /// the smallest hold [kg]
        capacity_kg: f64,
    },
    /// the input is not valid JSON of the expected shape
    #[error("{what}: {message}")]
    Parse {
        /// which input (`map`, `fleet`)
        what: String,
        /// serde's message (with line and column)
        message: String,
    },
}

impl PlanError {
    /// Shorthand for [`PlanError::Invalid`].
    pub fn invalid(at: impl Into<String>, problem: Problem) -> Self {
        PlanError::Invalid {
            at: at.into(),
            problem,
        }
    }
}
