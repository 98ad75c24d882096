//! Errors the engine reports: a scene that cannot be simulated, or a run that went wrong.

use thiserror::Error;

/// A scene that fails validation or cannot be initialised.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SceneError {
    #[error("`{key}` = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        key: String,
        value: f64,
        allowed: String,
    },
    #[error("{0}")]
    Invalid(String),
    #[error(
        "cannot place {n} disks in the box: packing fraction {packing:.4}, and at most {max:.4} \
         can be placed here"
    )]
    TooDense { n: usize, packing: f64, max: f64 },
}

/// A run that had to stop.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EngineError {
    #[error("non-finite value at {site}: disk {disk} at t = {time}")]
    NonFinite {
        site: &'static str,
        disk: usize,
        time: f64,
    },
    #[error(
        "inelastic collapse: disks {disks:?} collided {count} times within {window:e} of \
         simulated time around t = {time} (enable the TC cut-off `tc`, or the velocity-dependent \
         restitution law)"
    )]
    InelasticCollapse {
        disks: Vec<usize>,
        count: u64,
        window: f64,
        time: f64,
    },
    #[error(
        "runaway event rate: {events} events in the epoch ending at t = {time} exceed the budget \
         of {budget}; most active disks {disks:?}{hint}"
    )]
    Runaway {
        events: u64,
        budget: u64,
        time: f64,
        disks: Vec<usize>,
        /// What makes such a run go through, where the engine knows it (else empty).
        hint: String,
    },
    #[error("overlap {overlap:e} beyond tolerance {tolerance:e} between {what} at t = {time}")]
    Overlap {
        what: String,
        overlap: f64,
        tolerance: f64,
        time: f64,
    },
    #[error("state does not match the scene: {0}")]
    StateMismatch(String),
}

/// A state blob that cannot be decoded.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum StateError {
    #[error("not a sweep state (bad magic bytes)")]
    BadMagic,
    #[error(
        "state format version {found} is not supported (this build reads version {supported})"
    )]
    Version { found: u16, supported: u16 },
    #[error("state is damaged: checksum mismatch (stored {stored:08x}, computed {computed:08x})")]
    Checksum { stored: u32, computed: u32 },
    #[error("state is truncated or malformed: {0}")]
    Malformed(String),
    /// Decoded, but not a state its scene can start from (`run::check_start`).
    #[error("state cannot start this scene: {0}")]
    Unfit(String),
}
