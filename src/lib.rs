//! sidewall: event-driven simulation of vibrated, quasi-two-dimensional granular gases of rough
//! inelastic spheres between frictional sidewalls (van Zon et al., PRE 70, 040301, 2004).
//!
//! Layers, from the bottom up: [`physics`] (one contact), [`predict`] (times of impact),
//! [`engine`] (state, event loop, ledger), [`config`] and [`scene`] (parameters, units, named
//! set-ups), [`run`] (schedule, observers, summary), [`analysis`] (distributions, fits, error
//! bars) and [`map`] (the paper's map model), [`pattern`] (the layer's patterns), [`record`] (Rerun recordings), [`checkpoint`];
//! then [`plan`], the composition root that wires a run's observers, and what uses it:
//! [`sweep`], [`bench`], [`reproduce`] and the command line ([`cli`], [`output`]). The engine
//! does no I/O; everything it does leaves through sinks and observers. The model and the
//! algorithms are described in `docs/physics.md`, which the code cites by section.

pub mod analysis;
pub mod bench;
pub mod checkpoint;
pub mod cli;
pub mod config;
pub mod engine;
pub mod map;
pub mod numeric;
pub mod output;
pub mod packed;
pub mod pattern;
pub mod patterns;
pub mod physics;
pub mod plan;
pub mod predict;
pub mod record;
pub mod reproduce;
pub mod run;
pub mod scene;
pub mod sweep;
pub mod trajectory;
