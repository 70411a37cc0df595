//! Physics of a single contact: the collision operator and the contact models (restitution law,
//! materials, TC). Pure functions on plain numbers; no time stepping, no I/O.

pub mod collision;
pub mod model;
