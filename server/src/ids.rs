//! Typed ids for the things that cross the mothership's modules: a mission id cannot be passed
//! where a run id is meant. Both serialise as plain integers (the JSON is unchanged).

use serde::{Deserialize, Serialize};

macro_rules! id {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(
            Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default,
            Serialize, Deserialize, utoipa::ToSchema,
        )]
        #[serde(transparent)]
        pub struct $name(pub u64);

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                self.0.fmt(f)
            }
        }

        impl From<u64> for $name {
            fn from(v: u64) -> Self {
                Self(v)
            }
        }
    };
}

id!(
    /// A mission, as numbered by the store (from 1).
    MissionId
);
id!(
    /// A run, as numbered by the store (from 1) and sent to robots; 0 on the wire means none.
    RunId
);
