//! skimmer-server: the mothership: the coverage planner ([`plan`]) and its CLI ([`cli`]), the
//! fleet interface ([`fleet`]), the store ([`store`]), the mission lifecycle ([`mission`]) and the
//! REST/WebSocket API ([`api`]) wired together by [`app`] and served, with limits on slow and
//! many clients, by [`http`].

pub mod api;
pub mod app;
pub mod basemap;
pub mod cli;
pub mod fleet;
pub mod http;
pub mod ids;
pub mod mission;
pub mod plan;
pub mod run;
pub mod store;
pub mod web;
pub mod world;
