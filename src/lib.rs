//! `sweep`: event-driven molecular dynamics of vibrated granular gases, their measurements, and
//! parameter sweeps over the convection phase diagram.
//!
//! See ARCHITECTURE.md for the code map and the invariants.

pub mod bench;
pub mod cli;
pub mod config;
pub mod db;
pub mod engine;
pub mod figures;
pub mod hugepages;
pub mod observe;
pub mod orchestrate;
pub mod params;
pub mod plan;
pub mod plot;
pub mod refine;
pub mod reproduce;
pub mod run;
pub mod slurm;
pub mod theory;
pub mod validate;
