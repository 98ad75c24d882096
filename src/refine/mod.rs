//! `sweep refine`: phase boundaries located adaptively, each as the ensemble threshold with
//! its 95 % interval and band, beside one realisation's bracket [lo, hi] with the classes of its
//! two ends, by probes that are ordinary planned jobs.
//!
//! A refine file is a base scene in the tables of a sweep file (or `scene = "..."`) and a
//! `[refine]` table.
//!
//! - `file`: the refine file, its limits and checks: a `Refinement` and its boundaries;
//! - `probes`: each probe planned by `plan::plan_point` (one point of the base scene, its seed
//!   and chain), so the conversions of R, F_r, K and chi and every check of `plan` are the ones
//!   of `sweep plan`;
//! - `rule`: a probe's class (or undecided) from its measurement, by `observe::classify` or the
//!   strength criterion;
//! - `ensemble`: the estimator, pure: the ensemble threshold, its interval and band;
//! - `amplitude`: the second estimator, pure: the onset where A^2 of the convective side
//!   extrapolates to zero, with its interval;
//! - `placement`: the placement rule, pure: where the next realisations go (`refine.ci`);
//! - `search`: one boundary's bracket, status, fit and next probes as a pure function of its
//!   probes;
//! - `store`: the `refinements`, `boundaries` and `boundary_probes` tables;
//! - `systematic`: a boundary's threshold under each class definition the project offers, pure;
//! - `drive`: the loop plan -> run -> assess, until every boundary is located, unbracketed or
//!   out of budget; `drive_all` runs several refinements' rounds on one pool
//!   (`orchestrate::Replenish`). Its state is the database alone.

pub mod amplitude;
pub mod drive;
pub mod ensemble;
pub mod file;
pub mod placement;
pub mod probes;
pub mod rule;
pub mod search;
pub mod store;
pub mod systematic;
pub mod verdicts;

pub use crate::observe::{
    classify, classify_strength, Class, Evidence, Strength, Transition, Verdict,
};
pub use drive::{drive, drive_all, BoundaryReport, DriveReport};
pub use file::{
    per_boundary, refine_file, refine_text, BoundarySpec, Edge, RefineError, RefineSection,
    Refinement, Undecided, MAX_BOUNDARY_JOBS, MAX_PARALLEL, PARAMETERS,
};
pub use rule::Rule;
pub use search::{assess, Assessment, Goal, Need, Outcome, Probe, ProbeStart, Search, Status};
