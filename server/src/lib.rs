//! skimmer-server: the mothership. For now the coverage planner ([`plan`]) and its CLI ([`cli`]).

pub mod cli;
pub mod fleet;
pub mod plan;
