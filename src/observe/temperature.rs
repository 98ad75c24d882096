//! Box-averaged field temperatures per species and their ratio, with errors.
//!
//! `T_s = (m_s / 2) sum_c sum |v - u_c|^2 / sum_c N_sc` over the unmasked cells (those where the
//! mixture velocity `u_c` is defined), i.e. the disk-weighted mean of the field `T_s(x, z)`.
//! It is a ratio `A / B` of sums over snapshots. Its error is that of the linearised ratio
//! estimator: the per-block series `y_j = (A_j - T B_j) / mean(B)` (with `u_c` held at its
//! window value) has the fluctuations of `T` and is block-averaged. Holding `u_c` fixed is
//! exact to first order for one species (`dT / du_c` vanishes where `u_c` is the species' own
//! mean) and neglects a small term for mixtures. `T_1 / T_2` uses
//! `y_j = R (y1_j / T_1 - y2_j / T_2)`.

use super::blocking::block_average;
use super::fields::squared_deviation;
use super::moments::{MomentBlocks, COUNT, MOMENTS};
use super::report::Estimate;

/// Numerator `A` and denominator `B` of species `s` for one block of moments.
fn ratio_terms(
    moments: &[f64],
    s: usize,
    ns: usize,
    mass: f64,
    velocity: &[Option<[f64; 2]>],
) -> (f64, f64) {
    let (mut a, mut b) = (0.0, 0.0);
    for (c, u) in velocity.iter().enumerate() {
        if let Some(u) = u {
            let m = &moments[(c * ns + s) * MOMENTS..][..MOMENTS];
            a += 0.5 * mass * squared_deviation(m, *u);
            b += m[COUNT];
        }
    }
    (a, b)
}

/// Box temperatures of each species and, for two species, their ratio. `velocity` is the
/// masked mixture velocity of the window.
pub fn box_temperatures(
    blocks: &MomentBlocks,
    masses: &[f64],
    velocity: &[Option<[f64; 2]>],
) -> (Vec<Option<Estimate>>, Option<Estimate>) {
    let ns = masses.len();
    let totals = blocks.totals();
    let coverage = blocks.full_samples() as f64 / blocks.samples().max(1) as f64;
    // Per species: value and linearised per-block series.
    let per_species: Vec<Option<(f64, Vec<f64>)>> = (0..ns)
        .map(|s| {
            let (a, b) = ratio_terms(&totals, s, ns, masses[s], velocity);
            if b <= 0.0 {
                return None;
            }
            let t = a / b;
            let terms: Vec<(f64, f64)> = blocks
                .full_blocks()
                .iter()
                .map(|blk| ratio_terms(blk, s, ns, masses[s], velocity))
                .collect();
            let mean_b = terms.iter().map(|(_, b)| b).sum::<f64>() / terms.len().max(1) as f64;
            let y = if mean_b > 0.0 {
                terms.iter().map(|(a, b)| (a - t * b) / mean_b).collect()
            } else {
                Vec::new()
            };
            Some((t, y))
        })
        .collect();
    let estimate = |value: f64, y: &[f64]| {
        block_average(y).map(|ba| Estimate::from_blocks(value, &ba, blocks.block_len(), coverage))
    };
    let temperatures = per_species
        .iter()
        .map(|p| p.as_ref().and_then(|(t, y)| estimate(*t, y)))
        .collect();
    let ratio = match (ns, per_species.first(), per_species.get(1)) {
        (2, Some(Some((t1, y1))), Some(Some((t2, y2)))) if *t1 > 0.0 && *t2 > 0.0 => {
            let r = t1 / t2;
            let y: Vec<f64> = y1
                .iter()
                .zip(y2)
                .map(|(a, b)| r * (a / t1 - b / t2))
                .collect();
            estimate(r, &y)
        }
        _ => None,
    };
    (temperatures, ratio)
}
