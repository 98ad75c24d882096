//! The number of convection rolls side by side, from the height-integrated stream function of
//! the time-averaged mass flux.
//!
//! With the stream function `psi` of the mass flux `J = rho v` (`J_x = d psi / dz`,
//! `J_z = -d psi / dx`, `psi = 0` on the left wall), its height integral is
//! `Psi(x) = int psi dz = -int_0^x dx' int J_z(x', z) dz`: minus the mass flux crossing the
//! segment `[0, x]` of any horizontal line, summed over heights. It needs no divergence-free
//! assumption and no Poisson solve. Each roll spanning the height is one lobe of `Psi` of one
//! sign (counter-clockwise rolls positive), and neighbouring rolls alternate in sign, so rolls
//! are counted as sign-alternating significant lobes:
//!
//! 1. Fixed walls: `Psi = 0` on both walls. The net vertical flux through the box (noise, or a
//!    slow drift of the centre of mass) is removed first, `Psi(x) -= (x / L_x) Psi(L_x)`.
//!    Periodic walls: `Psi` is defined up to a constant; the same net flux is removed and the
//!    mean of `Psi` over x subtracted.
//! 2. A lobe is a maximal run of points of one sign. It is significant when at one of its
//!    points `|Psi| > threshold * err` (`err` the standard error of `Psi` at that point; see
//!    the measurement for how it is obtained) and `|Psi| > 1e-9 max |Psi|` (round-off).
//! 3. Significant lobes of the same sign separated only by insignificant ones are one roll. The
//!    count is the number of remaining sign alternations plus one (cyclically with periodic
//!    walls, so it is even; a single significant lobe in a periodic box counts as the pair it
//!    forms with its return flow, 2).
//!
//! Rolls stacked vertically cancel in `Psi` and are not seen; the paper's scenes have rolls
//! side by side.

use serde::{Deserialize, Serialize};

/// Default significance threshold in standard errors.
// NOTE: the errors of Psi are themselves estimated from ~16 blocks (Student-t tails) at ~20
// correlated points per profile. Measured on pure-noise synthetic windows (24 columns, 1024
// snapshots): max |Psi / err| exceeded 5 in 2 of 300 windows and 6 in none, so 6.
pub const ROLL_THRESHOLD: f64 = 6.0;

/// Relative size below which `Psi` is round-off.
const ROUND_OFF: f64 = 1e-9;

/// The roll count with the profile it was read from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RollProfile {
    pub rolls: usize,
    /// Positions of the `Psi` values: the column boundaries `x_i = i dx` (for periodic walls
    /// without the duplicate `x = L_x`).
    pub x: Vec<f64>,
    /// Height-integrated stream function (mass flux per unit time, summed over heights).
    pub psi: Vec<f64>,
    /// Its standard error.
    pub psi_err: Vec<f64>,
    pub threshold: f64,
    pub periodic: bool,
}

/// `Psi` at the column boundaries from the height-integrated vertical mass flux of each column
/// (`column_flux[i] * dx` is the vertical mass flux through column `i`). Returns `n_x + 1`
/// values for fixed walls (both ends 0) and `n_x` for periodic ones.
pub fn height_integrated_stream_function(column_flux: &[f64], dx: f64, periodic: bool) -> Vec<f64> {
    let nx = column_flux.len();
    let mut psi = Vec::with_capacity(nx + 1);
    psi.push(0.0);
    for f in column_flux {
        psi.push(psi.last().unwrap() - f * dx);
    }
    let net = psi[nx];
    for (i, p) in psi.iter_mut().enumerate() {
        *p -= net * i as f64 / nx as f64;
    }
    if periodic {
        psi.pop();
        let mean = psi.iter().sum::<f64>() / nx as f64;
        psi.iter_mut().for_each(|p| *p -= mean);
    } else {
        psi[nx] = 0.0;
    }
    psi
}

/// Number of rolls from `Psi` and its standard error (same length, as returned by
/// [`height_integrated_stream_function`]).
pub fn count_rolls(psi: &[f64], psi_err: &[f64], periodic: bool, threshold: f64) -> usize {
    assert_eq!(psi.len(), psi_err.len());
    let scale = psi.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    if scale == 0.0 || psi.is_empty() {
        return 0;
    }
    let floor = ROUND_OFF * scale;
    // Points considered: interior ones for fixed walls (the walls are 0 by construction).
    let points: Vec<(i8, bool)> = {
        let range = if periodic {
            0..psi.len()
        } else {
            1..psi.len() - 1
        };
        range
            .map(|i| {
                let p = psi[i];
                let sign = if p.abs() <= floor {
                    0
                } else if p > 0.0 {
                    1
                } else {
                    -1
                };
                (sign, sign != 0 && p.abs() > threshold * psi_err[i])
            })
            .collect()
    };
    // For periodic walls start at a sign change so that no lobe wraps around.
    let start = if periodic {
        let n = points.len();
        (0..n)
            .find(|&i| points[i].0 != points[(i + n - 1) % n].0)
            .unwrap_or(0)
    } else {
        0
    };
    let mut lobes: Vec<i8> = Vec::new();
    let mut current: (i8, bool) = (0, false);
    let close = |lobe: (i8, bool), lobes: &mut Vec<i8>| {
        if lobe.1 && lobes.last() != Some(&lobe.0) {
            lobes.push(lobe.0);
        }
    };
    for k in 0..points.len() {
        let (sign, significant) = points[(start + k) % points.len()];
        if sign != current.0 {
            close(current, &mut lobes);
            current = (sign, false);
        }
        current.1 |= significant;
    }
    close(current, &mut lobes);
    if periodic {
        if lobes.len() > 1 && lobes.first() == lobes.last() {
            lobes.pop();
        }
        if lobes.len() == 1 {
            return 2;
        }
    }
    lobes.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(psi: &[f64], periodic: bool, expected: usize) {
        let err = vec![0.1; psi.len()];
        assert_eq!(
            count_rolls(psi, &err, periodic, ROLL_THRESHOLD),
            expected,
            "{psi:?}"
        );
    }

    #[test]
    fn lobes_are_counted_when_significant() {
        check(&[0.0, 1.0, 2.0, 1.0, 0.0], false, 1);
        check(&[0.0, 1.0, -1.0, 0.0], false, 2);
        check(&[0.0, 0.4, -0.4, 0.0], false, 0);
        // An insignificant wiggle inside a lobe does not split it.
        check(&[0.0, 1.0, -0.2, 1.0, 0.0], false, 1);
        check(&[0.0, 1.0, -0.2, 1.0, -1.0, 0.0], false, 2);
    }

    #[test]
    fn periodic_counts_are_even() {
        check(&[1.0, 1.0, -1.0, -1.0], true, 2);
        check(&[-1.0, 1.0, 1.0, -1.0], true, 2);
        check(&[1.0, -1.0, 1.0, -1.0], true, 4);
        check(&[1.0, -0.1, -0.1, -0.1], true, 2);
        check(&[0.1, -0.1, 0.1, -0.1], true, 0);
    }

    #[test]
    fn stream_function_vanishes_on_fixed_walls_and_has_zero_mean_when_periodic() {
        let flux = [1.0, 2.0, -4.0, 2.0];
        let psi = height_integrated_stream_function(&flux, 0.5, false);
        assert_eq!(psi.len(), 5);
        // Net flux 1 is removed: psi_i = -(cumsum - i/4) * 0.5.
        assert_eq!(psi, vec![0.0, -0.375, -1.25, 0.875, 0.0]);
        let psi = height_integrated_stream_function(&flux, 0.5, true);
        assert_eq!(psi.len(), 4);
        assert!(psi.iter().sum::<f64>().abs() < 1e-15);
    }
}
