//! Measurements on a run: coarse-grained fields, circulation Phi, roll count, statistical errors.
//!
//! Everything here is pure computation on snapshots (no I/O, no clock except the wall-clock
//! column of the convergence table). Code map:
//! - `spec`: the `[observe]` table; `validate_spec` checks it.
//! - `measurement`: [`Measurement`], the [`crate::engine::Observer`] that samples a run.
//! - `grid`, `moments`: the coarse-graining grid and the binned per-cell sums.
//! - `fields`, `temperature`: averaged fields and box temperatures; `profile`: their
//!   horizontal averages n(z), T(z).
//! - `circulation`, `rolls`: Phi (eq. (1)) and the roll count.
//! - `blocking`: standard errors by block averaging; `series`: time series.
//! - `classify`: which side of a transition (onset, two rolls) a run is on, or undecided: the
//!   rule `sweep refine` classifies its probes by and `observe.until_decided` stops a run by.
//! - `report`: [`MeasurementReport`] and its parts.

mod blocking;
mod budget;
mod circulation;
mod classify;
mod correlated;
mod fields;
mod grid;
mod measurement;
mod moments;
mod profile;
mod report;
mod rolls;
mod series;
mod spec;
mod temperature;
mod transition;

pub use blocking::{block_average, block_levels, BlockAverage, BlockLevel, MIN_PLATEAU_BLOCKS};
pub use budget::{BudgetEdge, BudgetRow, EnergyBudget, EnergyBudgetReport};
pub use circulation::{circulation, CirclePaths, CirculationWeights};
pub use classify::{
    classify, classify_strength, is_weak, Class, Evidence, Strength, Transition, Verdict,
    MIN_SUBWINDOWS, Z_ROLL, Z_STILL, Z_SUB,
};
pub use correlated::{correlated_mean_error, CorrelatedError};
pub use fields::{Fields, SpeciesFields};
pub use grid::Grid;
pub use measurement::{BoxGeometry, Measurement};
pub use profile::RowAverage;
pub use report::{format_err, ConvergenceRow, Estimate, MeasurementReport, SubWindow};
pub use rolls::{count_rolls, height_integrated_stream_function, RollProfile, ROLL_THRESHOLD};
pub use series::{Series, SeriesSummary};
pub use spec::ObservablesSpec;

use crate::engine::SceneError;

/// Why a measurement cannot be set up.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ObserveError {
    #[error(transparent)]
    Spec(#[from] SceneError),
    #[error("box geometry: {0}")]
    Geometry(String),
    #[error("species: {0}")]
    Species(String),
}

/// Checks an `[observe]` table against the run length `t_end`.
pub fn validate_spec(spec: &ObservablesSpec, t_end: f64) -> Result<(), SceneError> {
    let oor = |key: &str, value: f64, allowed: String| {
        Err(SceneError::OutOfRange {
            key: format!("observe.{key}"),
            value,
            allowed,
        })
    };
    let [t1, t2] = spec.window;
    if !(t1.is_finite() && t1 >= 0.0) {
        return oor("window[0]", t1, "a finite time >= 0".into());
    }
    if !(t2.is_finite() && t2 > t1) {
        return oor("window[1]", t2, format!("a finite time > window[0] = {t1}"));
    }
    let t_last = spec.t_max.unwrap_or(t_end);
    if t2 > t_last {
        return oor(
            "window[1]",
            t2,
            format!("<= run.t_end (or observe.t_max) = {t_last}"),
        );
    }
    if !(spec.dt_sample.is_finite() && spec.dt_sample > 0.0 && spec.dt_sample <= t2 - t1) {
        return oor(
            "dt_sample",
            spec.dt_sample,
            format!("> 0 and <= the window length {}", t2 - t1),
        );
    }
    for (k, &n) in spec.grid.iter().enumerate() {
        if n == 0 || n > 4096 {
            return oor(&format!("grid[{k}]"), n as f64, "1 to 4096 cells".into());
        }
    }
    if spec.subwindows == 0 {
        return oor("subwindows", 0.0, ">= 1".into());
    }
    if spec.paths == 0 {
        return oor("paths", 0.0, ">= 1".into());
    }
    if spec.points_per_circle < 8 {
        return oor(
            "points_per_circle",
            spec.points_per_circle as f64,
            ">= 8".into(),
        );
    }
    let [a, b] = spec.radii;
    if !(a > 0.0 && b >= a && b <= 1.0) {
        return oor(
            "radii",
            a,
            "0 < radii[0] <= radii[1] <= 1 (fractions of min(L_x, L_z)/2)".into(),
        );
    }
    if let Some(e) = spec.target_phi_err {
        if !(e.is_finite() && e > 0.0) {
            return oor("target_phi_err", e, "a finite number > 0".into());
        }
        if !spec.circulation {
            return Err(SceneError::Invalid(
                "`observe.target_phi_err` needs `observe.circulation = true` (it is the error of Phi)".into(),
            ));
        }
    }
    if let Some(t) = spec.until_decided {
        if spec.target_phi_err.is_some() {
            return Err(SceneError::Invalid(
                "`observe.until_decided` and `observe.target_phi_err` are two stopping rules: give one"
                    .into(),
            ));
        }
        if !(spec.circulation && spec.rolls) {
            return Err(SceneError::Invalid(format!(
                "`observe.until_decided` = \"{}\" needs `observe.circulation = true` and \
                 `observe.rolls = true` (a run's class comes from Phi and the roll count)",
                t.name()
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stopping_rule_needs_the_circulation() {
        let mut spec: ObservablesSpec =
            toml::from_str("window = [0, 10]\ntarget_phi_err = 0.01").unwrap();
        let e = validate_spec(&spec, 10.0).unwrap_err();
        assert!(e.to_string().contains("`observe.target_phi_err`"), "{e}");
        spec.circulation = true;
        assert_eq!(validate_spec(&spec, 10.0), Ok(()));
    }

    #[test]
    fn until_decided_needs_phi_and_rolls_and_is_the_only_rule() {
        let mut spec: ObservablesSpec =
            toml::from_str("window = [0, 10]\nuntil_decided = \"two-rolls\"\ncirculation = true")
                .unwrap();
        let e = validate_spec(&spec, 10.0).unwrap_err().to_string();
        assert!(
            e.contains("`observe.until_decided` = \"two-rolls\" needs"),
            "{e}"
        );
        spec.rolls = true;
        assert_eq!(validate_spec(&spec, 10.0), Ok(()));
        spec.target_phi_err = Some(0.1);
        let e = validate_spec(&spec, 10.0).unwrap_err().to_string();
        assert!(e.contains("two stopping rules"), "{e}");
        let bad = toml::from_str::<ObservablesSpec>("window = [0, 10]\nuntil_decided = \"soon\"");
        assert!(bad
            .unwrap_err()
            .to_string()
            .contains("unknown variant `soon`"));
    }
}
