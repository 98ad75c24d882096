//! Standard error of the mean of a correlated series by block averaging (Flyvbjerg & Petersen).
//!
//! The series is repeatedly halved by averaging neighbouring pairs (an odd last element is
//! dropped at each level). At level `l` (blocks of `B = 2^l` samples, `n_l` blocks) the error of
//! the mean is estimated as `sqrt(s_l^2 / n_l)` with `s_l^2` the unbiased variance of the block
//! means; it grows with `B` until the blocks are longer than the correlation time and then
//! stays on a plateau, where it is estimated to a relative accuracy `1/sqrt(2 (n_l - 1))`.
//!
//! Block-size choice: the criterion of Lee, Needs & Towler (Phys. Rev. B 83, 125423 (2011)),
//! also used by `pyblock`: the smallest `B` with `B^3 > 2 n (e_l / e_0)^4`, `n` the length of
//! the series and `e_l` the error estimate at level `l`. It balances the bias of too-short
//! blocks (relative `~ tau / B`) against the noise of too few blocks. A plateau is declared
//! reached when that level still has at least [`MIN_PLATEAU_BLOCKS`] blocks; otherwise the
//! error of the deepest level with that many blocks is returned (a lower bound) and `plateau`
//! is false.

use serde::{Deserialize, Serialize};

/// A level with fewer blocks than this is too noisy (relative error of the error > 27%) to
/// certify a plateau.
pub const MIN_PLATEAU_BLOCKS: usize = 8;

/// The mean of a series with its standard error.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BlockAverage {
    /// Mean of the whole series.
    pub mean: f64,
    /// Standard error of `mean` at the chosen block size.
    pub std_err: f64,
    /// Statistical uncertainty of `std_err` itself, `std_err / sqrt(2 (blocks - 1))`.
    pub std_err_err: f64,
    /// Chosen block size, in elements of the series.
    pub block_size: usize,
    /// Number of blocks at the chosen size.
    pub blocks: usize,
    /// Whether the block-size criterion was met with enough blocks (see the module doc).
    pub plateau: bool,
}

/// One level of the blocking transformation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlockLevel {
    pub block_size: usize,
    pub blocks: usize,
    /// Standard error of the mean estimated at this level.
    pub std_err: f64,
}

/// The error estimate at every level with at least two blocks, from blocks of 1 upwards.
pub fn block_levels(series: &[f64]) -> Vec<BlockLevel> {
    let mut x = series.to_vec();
    let mut levels = Vec::new();
    let mut block_size = 1;
    while x.len() >= 2 {
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let ss: f64 = x.iter().map(|v| (v - mean) * (v - mean)).sum();
        levels.push(BlockLevel {
            block_size,
            blocks: x.len(),
            std_err: (ss / (n * (n - 1.0))).sqrt(),
        });
        x = x.chunks_exact(2).map(|p| 0.5 * (p[0] + p[1])).collect();
        block_size *= 2;
    }
    levels
}

/// Mean and standard error of `series`; None for fewer than two elements or non-finite values.
pub fn block_average(series: &[f64]) -> Option<BlockAverage> {
    if series.len() < 2 || !series.iter().all(|v| v.is_finite()) {
        return None;
    }
    let n = series.len();
    let mean = series.iter().sum::<f64>() / n as f64;
    let levels = block_levels(series);
    let e0 = levels[0].std_err;
    let chosen = if e0 == 0.0 {
        // A constant series: every level gives 0.
        Some(0)
    } else {
        levels.iter().position(|l| {
            let b = l.block_size as f64;
            b * b * b > 2.0 * n as f64 * (l.std_err / e0).powi(4)
        })
    };
    let enough = |i: usize| levels[i].blocks >= MIN_PLATEAU_BLOCKS;
    let (index, plateau) = match chosen {
        Some(i) if enough(i) => (i, true),
        _ => {
            // Deepest level that still has enough blocks, else the first level.
            let i = (0..levels.len()).rev().find(|&i| enough(i)).unwrap_or(0);
            (i, false)
        }
    };
    let level = levels[index];
    Some(BlockAverage {
        mean,
        std_err: level.std_err,
        std_err_err: level.std_err / (2.0 * (level.blocks as f64 - 1.0)).sqrt(),
        block_size: level.block_size,
        blocks: level.blocks,
        plateau,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uncorrelated_pairs_give_the_textbook_error() {
        // Alternating +-1: mean 0, unbiased variance n/(n-1), so e_0 = sqrt(1/(n-1)) exactly.
        let x: Vec<f64> = (0..64)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let levels = block_levels(&x);
        assert!((levels[0].std_err - (1.0f64 / 63.0).sqrt()).abs() < 1e-15);
        // Pair averages are all 0: the anticorrelation is removed at level 1.
        assert_eq!(levels[1].std_err, 0.0);
        assert_eq!(levels.len(), 6);
        assert_eq!(levels[5].blocks, 2);
    }

    #[test]
    fn constant_series_has_zero_error_and_a_plateau() {
        let b = block_average(&[2.5; 100]).unwrap();
        assert_eq!(
            (b.mean, b.std_err, b.block_size, b.plateau),
            (2.5, 0.0, 1, true)
        );
    }

    #[test]
    fn too_short_or_non_finite_series_have_no_estimate() {
        assert!(block_average(&[1.0]).is_none());
        assert!(block_average(&[1.0, f64::NAN]).is_none());
    }

    #[test]
    fn a_linear_drift_never_reaches_a_plateau() {
        // A trend is the extreme correlated series: e_l keeps growing as sqrt(B).
        let x: Vec<f64> = (0..4096).map(|i| i as f64).collect();
        assert!(!block_average(&x).unwrap().plateau);
    }
}
