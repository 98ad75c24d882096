//! What a measurement returns: estimates with their errors, the convergence table, fields and
//! series. Parts that were not requested are absent (None, and no JSON key), never zero-filled.

use serde::{Deserialize, Serialize};

use super::blocking::BlockAverage;
use super::correlated::correlated_mean_error;
use super::fields::Fields;
use super::rolls::RollProfile;
use super::series::{Series, SeriesSummary};
use super::transition::Transition;

/// A number with its standard error, and what kind of error it is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    pub value: f64,
    /// The standard error: block averaging's for fields and temperatures; for Phi blocking's at
    /// a plateau, else the larger of blocking's and the correlated-series model's
    /// (`observe::correlated`).
    pub err: f64,
    /// Statistical uncertainty of the blocking error, `err_blocking / sqrt(2 (blocks - 1))`.
    pub err_err: f64,
    /// Snapshots per block at the chosen block size.
    pub block_samples: u64,
    /// Whether the block-size criterion found a plateau (see `blocking`).
    pub plateau: bool,
    /// Blocks at the chosen block size: the independent blocks behind `err_blocking`.
    #[serde(default)]
    pub blocks: u64,
    /// Block averaging's error alone: a lower bound where `plateau` is false.
    #[serde(default)]
    pub err_blocking: f64,
    /// The model's integrated autocorrelation time (Sokal's, `1/2 + sum_{k>=1} rho_k`), in
    /// snapshots (None where the model was not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau_samples: Option<f64>,
    /// Whether `err` is itself only a lower bound: blocking without a plateau and no model, a
    /// model whose decay time is as long as the window, or a window shorter than two of the
    /// model's integrated times.
    #[serde(default)]
    pub lower_bound: bool,
}

impl Estimate {
    /// `value` with the error of a block average of per-block values, each block holding
    /// `block_len` snapshots; `coverage` (<= 1) is the fraction of the snapshots that the full
    /// blocks hold, the error of the whole window being smaller by `sqrt(coverage)`.
    pub fn from_blocks(
        value: f64,
        blocks: &BlockAverage,
        block_len: u64,
        coverage: f64,
    ) -> Estimate {
        let s = coverage.sqrt();
        Estimate {
            value,
            err: blocks.std_err * s,
            err_err: blocks.std_err_err * s,
            block_samples: blocks.block_size as u64 * block_len,
            plateau: blocks.plateau,
            blocks: blocks.blocks as u64,
            err_blocking: blocks.std_err * s,
            tau_samples: None,
            lower_bound: !blocks.plateau,
        }
    }

    /// [`Estimate::from_blocks`] of the per-block values `series`, with the correlated-series
    /// model of the same values beside it: where blocking reached its plateau, its error (the
    /// model is not fitted); otherwise the larger of the two, a lower bound only when the
    /// model's is.
    // NOTE: at a plateau blocking measures the integrated correlation directly, while the model
    // has no negative correlations and can overestimate it: in the one-roll scene's windows of
    // 50 and 200 time units it did by 1.5-2.5 times, where blocking alone was within 0.99-1.20
    // of the truth (docs/VALIDATION.md, section 10).
    pub fn from_blocks_and_model(
        value: f64,
        blocks: &BlockAverage,
        series: &[f64],
        block_len: u64,
        coverage: f64,
    ) -> Estimate {
        let mut e = Estimate::from_blocks(value, blocks, block_len, coverage);
        if blocks.plateau {
            return e;
        }
        if let Some(m) = correlated_mean_error(series) {
            e.err = e.err.max(m.std_err * coverage.sqrt());
            e.tau_samples = Some(m.tau_int * block_len as f64);
            e.lower_bound = m.lower_bound;
        }
        e
    }
}

/// An error for tables: `0.128`, or `>=0.128` where it is only a lower bound.
pub fn format_err(err: f64, lower_bound: bool, decimals: usize) -> String {
    format!("{}{err:.decimals$}", if lower_bound { ">=" } else { "" })
}

/// Phi of one sub-window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SubWindow {
    /// Times of its first and last snapshot (global simulated time).
    pub t_start: f64,
    pub t_end: f64,
    pub samples: u64,
    pub phi: f64,
}

/// Phi and its error after part of the window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConvergenceRow {
    /// Simulated time spanned by the snapshots so far.
    pub t_avg: f64,
    pub samples: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phi: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phi_err: Option<f64>,
    /// Whether `phi_err` is only a lower bound (see `Estimate::lower_bound`).
    #[serde(default)]
    pub phi_err_lower_bound: bool,
    /// `Snapshot::events` at the last snapshot.
    pub events: u64,
    /// Wall-clock seconds since the first snapshot (summed over resumed segments). The only
    /// number in a report that is not reproducible.
    pub wall_s: f64,
}

/// Everything a measurement found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeasurementReport {
    /// Times of the first and last snapshot (global simulated time).
    pub t_start: f64,
    pub t_end: f64,
    /// Simulated time spanned, `t_end - t_start`.
    pub t_avg: f64,
    pub samples: u64,
    /// Disk-samples outside the grid (not finite, or out of the box), left out of the fields.
    pub outside: u64,
    /// Circulation of the window-averaged velocity field, eq. (1), counter-clockwise positive.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phi: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phi_err: Option<f64>,
    /// Phi with the details of its error estimate.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phi_estimate: Option<Estimate>,
    /// Mean of |Phi| over the sub-windows, and its error.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phi_abs: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phi_abs_err: Option<f64>,
    /// Phi of `subwindows` consecutive sub-windows (fewer when fewer blocks of snapshots exist).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phi_series: Option<Vec<SubWindow>>,
    /// Phi after 1/8, 1/4, 1/2 and all of the nominal window (and at the end, if later).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub convergence: Option<Vec<ConvergenceRow>>,
    /// Number of rolls side by side (None before two blocks of snapshots are complete: no
    /// error, so no significance).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rolls: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub roll_profile: Option<RollProfile>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fields: Option<Fields>,
    /// Every term of the energy balance per grid row (`observe.energy_budget`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub energy_budget: Option<super::budget::EnergyBudgetReport>,
    /// Box-averaged field temperature of each species (None for a species with no disk in an
    /// unmasked cell, or before two blocks of snapshots are complete).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temperature: Option<Vec<Option<Estimate>>>,
    /// `T_1 / T_2` of the box-averaged temperatures (two species).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temperature_ratio: Option<Estimate>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub series: Option<Series>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub series_summary: Option<SeriesSummary>,
    /// The stopping rule (a target error of Phi, or a transition whose class decides), and
    /// whether it was met.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_phi_err: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub until_decided: Option<Transition>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_reached: Option<bool>,
}
