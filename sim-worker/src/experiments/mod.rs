//! The paper's §4 experiments, the guidance laws in a current and wind ([`current`], not in the
//! paper), the `simulate` scenario runner and the step benchmark.
//!
//! Each experiment returns plain serialisable data; the CLI prints it as JSON or a summary
//! and [`plot`] draws it.

pub mod bench;
pub mod current;
pub mod paper;
pub mod plot;
pub mod scenario;
pub mod step_response;
pub mod table2;
pub mod trace;
