//! The regular grid under scalar and vector maps: its extent, cell indexing and validation.

use super::error::{finite, PlotError};

/// A rectangle [x0, x1] × [z0, z1] in physical units (x horizontal, z vertical, upwards).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extent {
    pub x0: f64,
    pub x1: f64,
    pub z0: f64,
    pub z1: f64,
}

impl Extent {
    pub fn new(x0: f64, x1: f64, z0: f64, z1: f64) -> Self {
        Extent { x0, x1, z0, z1 }
    }

    pub fn width(&self) -> f64 {
        self.x1 - self.x0
    }

    pub fn height(&self) -> f64 {
        self.z1 - self.z0
    }

    /// Checks that all four ends are finite and that x1 > x0 and z1 > z0; `what` names it.
    pub(crate) fn validate(&self, what: &str) -> Result<(), PlotError> {
        for (end, v) in [
            ("x0", self.x0),
            ("x1", self.x1),
            ("z0", self.z0),
            ("z1", self.z1),
        ] {
            finite(|| format!("{what}.{end}"), v)?;
        }
        if self.x1 <= self.x0 {
            return Err(PlotError::OutOfRange {
                what: format!("{what}.x1"),
                value: self.x1,
                allowed: "must exceed x0",
            });
        }
        if self.z1 <= self.z0 {
            return Err(PlotError::OutOfRange {
                what: format!("{what}.z1"),
                value: self.z1,
                allowed: "must exceed z0",
            });
        }
        Ok(())
    }
}

/// `nx` × `nz` equal cells over `extent`; cell (ix, iz) is entry `iz * nx + ix` of row-major
/// data whose first row is the bottom one (z0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    pub nx: usize,
    pub nz: usize,
    pub extent: Extent,
}

impl Grid {
    /// A validated grid for `len` data entries.
    pub(crate) fn new(
        nx: usize,
        nz: usize,
        extent: Extent,
        len: usize,
        what: &str,
    ) -> Result<Self, PlotError> {
        if nx == 0 || nz == 0 {
            return Err(PlotError::empty(format!("{what} grid ({nx} × {nz} cells)")));
        }
        extent.validate(&format!("{what}.extent"))?;
        let expected = nx.checked_mul(nz).ok_or(PlotError::OutOfRange {
            what: format!("{what} grid size"),
            value: nx as f64 * nz as f64,
            allowed: "nx × nz must fit in memory",
        })?;
        if len != expected {
            return Err(PlotError::LengthMismatch {
                what: format!("{what} values (nx × nz = {nx} × {nz})"),
                expected,
                got: len,
            });
        }
        Ok(Grid { nx, nz, extent })
    }

    pub fn dx(&self) -> f64 {
        self.extent.width() / self.nx as f64
    }

    pub fn dz(&self) -> f64 {
        self.extent.height() / self.nz as f64
    }

    /// (ix, iz) of data entry `i`.
    pub fn cell(&self, i: usize) -> (usize, usize) {
        (i % self.nx, i / self.nx)
    }

    /// Physical centre of data entry `i`.
    pub fn centre(&self, i: usize) -> (f64, f64) {
        let (ix, iz) = self.cell(i);
        (
            self.extent.x0 + (ix as f64 + 0.5) * self.dx(),
            self.extent.z0 + (iz as f64 + 0.5) * self.dz(),
        )
    }
}
