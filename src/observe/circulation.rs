//! The circulation Phi of a cell velocity field, eq. (1) of the paper: the mean over `N_paths`
//! circles `C(R)` around the box centre of `(1/L(C)) * oint_C v . dl`.
//!
//! Conventions:
//! - Counter-clockwise positive, in the plane with x to the right and z up: a solid-body
//!   rotation `v = Omega (-(z - z_c), x - x_c)` with `Omega > 0` has `Phi = Omega * mean(R)`.
//! - The centre is that of the nominal box, `(L_x / 2, L_z / 2)`; the radii are equally spaced
//!   from `radii[0]` to `radii[1]` times `min(L_x, L_z) / 2` (their mean for a single path).
//! - Each line integral is the mean of `v . t` over `points_per_circle` equally spaced points
//!   (`theta_k = 2 pi k / N`; spectrally accurate for a smooth periodic integrand), `v` being
//!   bilinearly interpolated between cell centres ([`Grid::bilinear`]).
//! - Masked cells (too few disk-samples): their bilinear weights are dropped and the remaining
//!   weights renormalised; a point whose four cells are all masked is left out of its circle's
//!   mean, a circle with no valid point is left out of the mean over circles, and Phi is None
//!   when no circle is left.
//!
//! The result is a fixed linear functional of the field for a given mask
//! ([`CirculationWeights`]); the statistical errors rely on that linearity.

use serde::{Deserialize, Serialize};

use super::grid::Grid;

/// The circles of eq. (1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CirclePaths {
    pub centre: [f64; 2],
    pub radii: Vec<f64>,
    pub points_per_circle: usize,
}

impl CirclePaths {
    /// `paths` circles with radii spaced from `radii[0]` to `radii[1]` times `min(lx, lz) / 2`.
    pub fn new(
        lx: f64,
        lz: f64,
        radii: [f64; 2],
        paths: usize,
        points_per_circle: usize,
    ) -> CirclePaths {
        let half = 0.5 * lx.min(lz);
        let radii = if paths == 1 {
            vec![0.5 * (radii[0] + radii[1]) * half]
        } else {
            (0..paths)
                .map(|i| (radii[0] + (radii[1] - radii[0]) * i as f64 / (paths - 1) as f64) * half)
                .collect()
        };
        CirclePaths {
            centre: [0.5 * lx, 0.5 * lz],
            radii,
            points_per_circle,
        }
    }

    /// Mean radius, `Omega * mean_radius()` being Phi of a solid-body rotation.
    pub fn mean_radius(&self) -> f64 {
        self.radii.iter().sum::<f64>() / self.radii.len() as f64
    }
}

/// Phi as a linear functional of a cell field: `Phi[v] = sum_c wx[c] vx[c] + wz[c] vz[c]`.
#[derive(Clone, Debug, PartialEq)]
pub struct CirculationWeights {
    pub wx: Vec<f64>,
    pub wz: Vec<f64>,
}

impl CirculationWeights {
    /// Weights for the cells where `valid` is true; None when no circle has a valid point.
    pub fn new(grid: &Grid, paths: &CirclePaths, valid: &[bool]) -> Option<CirculationWeights> {
        let n = grid.cells();
        assert_eq!(valid.len(), n);
        let mut wx = vec![0.0; n];
        let mut wz = vec![0.0; n];
        let mut circles: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
        for &r in &paths.radii {
            let mut cx = vec![0.0; n];
            let mut cz = vec![0.0; n];
            let mut points = 0usize;
            for k in 0..paths.points_per_circle {
                let theta = std::f64::consts::TAU * k as f64 / paths.points_per_circle as f64;
                let (s, c) = theta.sin_cos();
                let (x, z) = (paths.centre[0] + r * c, paths.centre[1] + r * s);
                let stencil = grid.bilinear(x, z);
                let total: f64 = stencil
                    .iter()
                    .filter(|(c, _)| valid[*c])
                    .map(|(_, w)| w)
                    .sum();
                if total <= 0.0 {
                    continue;
                }
                points += 1;
                // Unit tangent of a counter-clockwise circle: (-sin, cos).
                for &(cell, w) in stencil.iter().filter(|(c, _)| valid[*c]) {
                    cx[cell] -= s * w / total;
                    cz[cell] += c * w / total;
                }
            }
            if points > 0 {
                let inv = 1.0 / points as f64;
                cx.iter_mut().chain(cz.iter_mut()).for_each(|w| *w *= inv);
                circles.push((cx, cz));
            }
        }
        if circles.is_empty() {
            return None;
        }
        let inv = 1.0 / circles.len() as f64;
        for (cx, cz) in &circles {
            for c in 0..n {
                wx[c] += cx[c] * inv;
                wz[c] += cz[c] * inv;
            }
        }
        Some(CirculationWeights { wx, wz })
    }

    /// Phi of the field `(vx, vz)` (values of masked cells are ignored: their weight is 0).
    pub fn apply(&self, vx: &[f64], vz: &[f64]) -> f64 {
        let sx: f64 = self
            .wx
            .iter()
            .zip(vx)
            .filter(|(w, _)| **w != 0.0)
            .map(|(w, v)| w * v)
            .sum();
        let sz: f64 = self
            .wz
            .iter()
            .zip(vz)
            .filter(|(w, _)| **w != 0.0)
            .map(|(w, v)| w * v)
            .sum();
        sx + sz
    }
}

/// Phi of a cell velocity field, None for masked cells. Returns None when no circle has a
/// point in unmasked cells.
pub fn circulation(grid: &Grid, paths: &CirclePaths, velocity: &[Option<[f64; 2]>]) -> Option<f64> {
    let valid: Vec<bool> = velocity.iter().map(Option::is_some).collect();
    let weights = CirculationWeights::new(grid, paths, &valid)?;
    let vx: Vec<f64> = velocity.iter().map(|v| v.map_or(0.0, |v| v[0])).collect();
    let vz: Vec<f64> = velocity.iter().map(|v| v.map_or(0.0, |v| v[1])).collect();
    Some(weights.apply(&vx, &vz))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(grid: &Grid, f: impl Fn(f64, f64) -> [f64; 2]) -> Vec<Option<[f64; 2]>> {
        (0..grid.cells())
            .map(|c| grid.centre(c))
            .map(|(x, z)| Some(f(x, z)))
            .collect()
    }

    #[test]
    fn uniform_flow_has_no_circulation() {
        // The mean of sin and cos over equally spaced angles vanishes (to round-off).
        let g = Grid::new(10, 10, 1.0, 0.0, 1.0);
        let p = CirclePaths::new(1.0, 1.0, [0.1, 0.8], 5, 64);
        let phi = circulation(&g, &p, &field(&g, |_, _| [0.7, -0.3])).unwrap();
        assert!(phi.abs() < 1e-15);
    }

    #[test]
    fn masked_cells_are_left_out_and_an_empty_field_has_no_circulation() {
        let g = Grid::new(10, 10, 1.0, 0.0, 1.0);
        let p = CirclePaths::new(1.0, 1.0, [0.1, 0.8], 5, 64);
        assert_eq!(circulation(&g, &p, &vec![None; 100]), None);
        // Masking the lower half of a solid-body rotation: renormalised weights on the masked
        // border make it inexact, but the sign and rough size survive.
        let omega = 2.0;
        let mut v = field(&g, |x, z| [-omega * (z - 0.5), omega * (x - 0.5)]);
        v.iter_mut().take(30).for_each(|v| *v = None);
        let phi = circulation(&g, &p, &v).unwrap();
        assert!(phi > 0.5 * omega * p.mean_radius() && phi < 1.5 * omega * p.mean_radius());
    }

    #[test]
    fn one_path_uses_the_mean_radius() {
        let p = CirclePaths::new(2.0, 4.0, [0.2, 0.6], 1, 16);
        assert_eq!(p.radii, vec![0.4]);
        assert_eq!(p.centre, [1.0, 2.0]);
    }
}
