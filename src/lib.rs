//! sidewall: event-driven simulation of vibrated, quasi-two-dimensional granular gases of rough
//! inelastic spheres between frictional sidewalls (van Zon et al., PRE 70, 040301, 2004).
//!
//! Layers, from the bottom up: [`physics`] (one contact), [`predict`] (times of impact),
//! [`engine`] (state, event loop, ledger), [`scene`] (named set-ups), [`config`] (parameters and
//! units), [`run`] (schedule, observers, summary). The engine does no I/O; everything it does
//! leaves through sinks and observers.

pub mod analysis;
pub mod bench;
pub mod checkpoint;
pub mod cli;
pub mod config;
pub mod engine;
pub mod numeric;
pub mod physics;
pub mod predict;
pub mod record;
pub mod reproduce;
pub mod run;
pub mod scene;
pub mod sweep;
