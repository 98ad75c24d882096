//! The coarse-graining grid: `n_x` x `n_z` equal rectangular cells over `[0, L_x] x [z_lo, L_z]`.
//!
//! Conventions used by every field in `observe`: cell `(ix, iz)` has the flat index
//! `iz * n_x + ix` (row-major, rows are heights, `iz = 0` is the bottom row); cell centres are at
//! `x = (ix + 1/2) dx`, `z = z_lo + (iz + 1/2) dz`.

use serde::{Deserialize, Serialize};

/// Geometry of the grid. `z_lo` is the lowest floor position (`-A` for a base vibrating with
/// amplitude `A`, 0 otherwise), so that every disk centre lies inside the grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    pub nx: usize,
    pub nz: usize,
    /// Height of the bottom edge of the grid.
    pub z_lo: f64,
    /// Cell width.
    pub dx: f64,
    /// Cell height.
    pub dz: f64,
}

/// Up to four cells and their bilinear weights (weights sum to 1; some may be 0).
pub type Stencil = [(usize, f64); 4];

impl Grid {
    /// A grid of `nx` x `nz` cells over `[0, lx] x [z_lo, z_hi]`. Panics unless `nx, nz >= 1` and
    /// the extents are positive (callers validate first).
    pub fn new(nx: usize, nz: usize, lx: f64, z_lo: f64, z_hi: f64) -> Grid {
        assert!(
            nx >= 1 && nz >= 1 && lx > 0.0 && z_hi > z_lo,
            "invalid grid"
        );
        Grid {
            nx,
            nz,
            z_lo,
            dx: lx / nx as f64,
            dz: (z_hi - z_lo) / nz as f64,
        }
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.nx * self.nz
    }

    /// Flat index of cell `(ix, iz)`.
    pub fn index(&self, ix: usize, iz: usize) -> usize {
        iz * self.nx + ix
    }

    /// Area of one cell.
    pub fn cell_area(&self) -> f64 {
        self.dx * self.dz
    }

    /// Centre `(x, z)` of the cell with flat index `c`.
    pub fn centre(&self, c: usize) -> (f64, f64) {
        let (ix, iz) = (c % self.nx, c / self.nx);
        (
            (ix as f64 + 0.5) * self.dx,
            self.z_lo + (iz as f64 + 0.5) * self.dz,
        )
    }

    /// The cell containing `(x, z)`, or None when the point is outside the grid or not finite.
    /// Points on the far edges (`x = L_x`, `z = L_z`) belong to the last cell.
    pub fn cell_of(&self, x: f64, z: f64) -> Option<usize> {
        let fx = x / self.dx;
        let fz = (z - self.z_lo) / self.dz;
        // NOTE: negated comparisons so that NaN is rejected too.
        if !(fx >= 0.0 && fx <= self.nx as f64 && fz >= 0.0 && fz <= self.nz as f64) {
            return None;
        }
        let ix = (fx as usize).min(self.nx - 1);
        let iz = (fz as usize).min(self.nz - 1);
        Some(self.index(ix, iz))
    }

    /// Bilinear interpolation stencil on the lattice of cell centres at `(x, z)`. Outside the
    /// lattice of centres (within half a cell of a wall) the value of the nearest centre row or
    /// column is used (constant extrapolation).
    pub fn bilinear(&self, x: f64, z: f64) -> Stencil {
        let (ix, tx) = axis(x / self.dx - 0.5, self.nx);
        let (iz, tz) = axis((z - self.z_lo) / self.dz - 0.5, self.nz);
        let ix1 = (ix + 1).min(self.nx - 1);
        let iz1 = (iz + 1).min(self.nz - 1);
        [
            (self.index(ix, iz), (1.0 - tx) * (1.0 - tz)),
            (self.index(ix1, iz), tx * (1.0 - tz)),
            (self.index(ix, iz1), (1.0 - tx) * tz),
            (self.index(ix1, iz1), tx * tz),
        ]
    }
}

/// Lower lattice index and fractional offset along one axis of `n` centres, clamped.
fn axis(f: f64, n: usize) -> (usize, f64) {
    if n == 1 {
        return (0, 0.0);
    }
    let f = f.clamp(0.0, (n - 1) as f64);
    let i = (f.floor() as usize).min(n - 2);
    (i, f - i as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_are_row_major_from_the_bottom() {
        let g = Grid::new(4, 3, 4.0, -0.5, 2.5);
        assert_eq!(g.cell_of(0.1, -0.4), Some(0));
        assert_eq!(g.cell_of(3.9, -0.4), Some(3));
        assert_eq!(g.cell_of(0.1, 2.4), Some(8));
        assert_eq!(g.cell_of(4.0, 2.5), Some(11));
        assert_eq!(g.cell_of(4.01, 1.0), None);
        assert_eq!(g.cell_of(f64::NAN, 1.0), None);
        assert_eq!(g.centre(5), (1.5, 1.0));
    }

    #[test]
    fn bilinear_reproduces_a_linear_field_between_centres() {
        let g = Grid::new(5, 4, 5.0, 0.0, 2.0);
        let f = |c: usize| {
            let (x, z) = g.centre(c);
            2.0 * x - 3.0 * z + 1.0
        };
        let (x, z) = (2.3, 1.1);
        let value: f64 = g.bilinear(x, z).iter().map(|&(c, w)| w * f(c)).sum();
        // Exact for a linear field up to round-off (a few ulps of values of order 10).
        assert!((value - (2.0 * x - 3.0 * z + 1.0)).abs() < 1e-13);
        let weights: f64 = g.bilinear(0.01, 1.99).iter().map(|&(_, w)| w).sum();
        assert!((weights - 1.0).abs() < 1e-15);
    }
}
