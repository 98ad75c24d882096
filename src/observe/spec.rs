//! What a scene asks to be measured (the `[observe]` table of a scene file), with documented defaults.

use serde::{Deserialize, Serialize};

use super::transition::Transition;

/// The observables of one run. Everything is off unless asked for; a scene with no `[observe]`
/// table runs the bare engine.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservablesSpec {
    /// Averaging window [t1, t2] of simulated time (relative to the start of the run).
    pub window: [f64; 2],
    /// Simulated time between two snapshots.
    #[serde(default = "default_dt_sample")]
    pub dt_sample: f64,
    /// Coarse-graining grid [n_x, n_z].
    #[serde(default = "default_grid")]
    pub grid: [usize; 2],
    /// Density, velocity and temperature fields (per species).
    #[serde(default)]
    pub fields: bool,
    /// The circulation Phi (implies the velocity field).
    #[serde(default)]
    pub circulation: bool,
    /// The roll count (implies the velocity field).
    #[serde(default)]
    pub rolls: bool,
    /// Energy and collision series.
    #[serde(default)]
    pub series: bool,
    /// The granular energy budget of each grid row (`observe::budget`): collisional loss,
    /// kinetic and collisional heat flux, gravity work, storage, pressure work, injection.
    // NOTE: not serialised when false, so that a job's identity (the hash of its complete
    // scene) is what it was before the key existed.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub energy_budget: bool,
    /// Number of consecutive sub-windows for Phi(t) and for |Phi|.
    #[serde(default = "default_subwindows")]
    pub subwindows: usize,
    /// Number of circular paths N_paths for Phi.
    #[serde(default = "default_paths")]
    pub paths: usize,
    /// Smallest and largest path radius as fractions of min(L_x, L_z)/2.
    #[serde(default = "default_radii")]
    pub radii: [f64; 2],
    /// Points on each circle for the line integral.
    #[serde(default = "default_points")]
    pub points_per_circle: usize,
    /// A cell with fewer disk-samples than this is marked empty rather than filled with noise.
    #[serde(default = "default_min_samples")]
    pub min_samples: u64,
    /// Optional stopping rule: run until the standard error of Phi is below this value ...
    #[serde(default)]
    pub target_phi_err: Option<f64>,
    /// ... or until this time, extending the window's end.
    #[serde(default)]
    pub t_max: Option<f64>,
    /// Optional stopping rule: run on past the window's end until the run's class for this
    /// transition (`onset` or `two-rolls`, by the rule of `observe::classify`) is decided, up to
    /// `t_max`. Checked at the window's end and whenever a block of snapshots completes after
    /// it, so the window is the minimum averaging time and a run decided there stops there.
    #[serde(default)]
    pub until_decided: Option<Transition>,
}

fn default_dt_sample() -> f64 {
    0.1
}
fn default_grid() -> [usize; 2] {
    [20, 20]
}
fn default_subwindows() -> usize {
    10
}
fn default_paths() -> usize {
    10
}
fn default_radii() -> [f64; 2] {
    [0.1, 0.8]
}
fn default_points() -> usize {
    64
}
fn default_min_samples() -> u64 {
    20
}
