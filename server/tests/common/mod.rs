//! Shared test helpers.
pub mod fake_fleet;
pub mod test_app;
