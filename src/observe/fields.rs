//! Time-averaged hydrodynamic fields on the grid: densities, packing fractions, mean
//! velocities and granular temperatures per species, and the mixture's ratios.
//!
//! Conventions (see [`Grid`] for the cell order: row-major, `iz = 0` at the bottom):
//! - Averages are over all disk-samples that fell in a cell during the window ("disk-sample":
//!   one disk in one snapshot).
//! - Densities are time-averaged counts (or masses) divided by the full cell area, for every
//!   cell (a low count is a valid measurement of a low density). The bottom row includes the
//!   strip below the floor's current position.
//! - Averages over the disks in a cell (velocities, temperatures, ratios) are None in cells with
//!   fewer than `min_samples` disk-samples of the species concerned (all species for the
//!   mixture velocity): masked, never filled.
//! - The mixture velocity `u` is mass-weighted, `sum m v / sum m`. The temperature of species
//!   `s` is `T_s = (m_s / 2) <|v - u|^2>_s` (2D, so a Maxwellian at temperature T gives T);
//!   for one species `u` is its own mean velocity, as in the paper. It needs `u`, so it is
//!   masked where `u` is.
//! - Every field has a standard error per cell (`*_err`), from block averaging of per-block
//!   values (`rho_j`) or of linearised ratio estimators (`(A_j - R B_j) / mean(B)` for a ratio
//!   `R = sum A / sum B`, with `u` held fixed for temperatures); None where the value is masked or
//!   before two blocks of snapshots are complete. Per-cell plateau flags are not kept.

use serde::{Deserialize, Serialize};

use super::blocking::block_average;
use super::grid::Grid;
use super::moments::{MomentBlocks, COUNT, MOMENTS, SUM_V2, SUM_VX, SUM_VZ};
use crate::engine::Species;

/// Fields of one species.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpeciesFields {
    /// Disk-samples per cell.
    pub disk_samples: Vec<u64>,
    /// Number density n (disks per unit area).
    pub number_density: Vec<f64>,
    /// Packing (area) fraction `n pi sigma^2 / 4`.
    pub packing_fraction: Vec<f64>,
    /// The species' own mean velocity [v_x, v_z].
    pub velocity: Vec<Option<[f64; 2]>>,
    /// Granular temperature `(m/2) <|v - u|^2>`.
    pub temperature: Vec<Option<f64>>,
    pub number_density_err: Vec<Option<f64>>,
    pub velocity_err: Vec<Option<[f64; 2]>>,
    pub temperature_err: Vec<Option<f64>>,
}

/// The time-averaged fields of a window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fields {
    pub grid: Grid,
    /// Snapshots averaged.
    pub samples: u64,
    pub min_samples: u64,
    /// Disk-samples of all species per cell.
    pub disk_samples: Vec<u64>,
    /// Mass per unit area.
    pub mass_density: Vec<f64>,
    /// Mass-weighted mean velocity [v_x, v_z].
    pub velocity: Vec<Option<[f64; 2]>>,
    pub velocity_err: Vec<Option<[f64; 2]>>,
    pub species: Vec<SpeciesFields>,
    /// `T_1 / T_2` (two species only; None where either temperature is masked or `T_2 = 0`).
    pub temperature_ratio: Option<Vec<Option<f64>>>,
    /// `gamma = n_2 / n_1` (two species only; None where species 1 is masked).
    pub density_ratio: Option<Vec<Option<f64>>>,
}

impl Fields {
    /// Fields over `grid` with these species' own fields and the mixture's left empty (one
    /// sample, no velocity, no ratios): for fields built by hand.
    pub fn of_species(grid: Grid, species: Vec<SpeciesFields>) -> Fields {
        let cells = grid.nx * grid.nz;
        Fields {
            grid,
            samples: 1,
            min_samples: 1,
            disk_samples: vec![1; cells],
            mass_density: vec![1.0; cells],
            velocity: vec![None; cells],
            velocity_err: vec![None; cells],
            species,
            temperature_ratio: None,
            density_ratio: None,
        }
    }
}

/// Mass-weighted cell velocities from summed moments, masked below `min_samples`; also the
/// summed mass of each cell.
pub fn mixture_velocity(
    totals: &[f64],
    masses: &[f64],
    cells: usize,
    min_samples: u64,
) -> (Vec<Option<[f64; 2]>>, Vec<f64>) {
    let ns = masses.len();
    let mut velocity = Vec::with_capacity(cells);
    let mut mass = Vec::with_capacity(cells);
    for c in 0..cells {
        let (mut n, mut m, mut px, mut pz) = (0.0, 0.0, 0.0, 0.0);
        for (s, &ms) in masses.iter().enumerate() {
            let t = &totals[(c * ns + s) * MOMENTS..][..MOMENTS];
            n += t[COUNT];
            m += ms * t[COUNT];
            px += ms * t[SUM_VX];
            pz += ms * t[SUM_VZ];
        }
        mass.push(m);
        velocity.push((n >= min_samples as f64 && m > 0.0).then(|| [px / m, pz / m]));
    }
    (velocity, mass)
}

/// `sum |v - u|^2` over the disk-samples of species `s` in one cell, from its moments.
#[inline]
pub fn squared_deviation(moments: &[f64], u: [f64; 2]) -> f64 {
    moments[SUM_V2] - 2.0 * (moments[SUM_VX] * u[0] + moments[SUM_VZ] * u[1])
        + moments[COUNT] * (u[0] * u[0] + u[1] * u[1])
}

impl Fields {
    /// The fields of the snapshots in `blocks`, with their errors.
    pub(crate) fn from_blocks(
        grid: &Grid,
        species: &[Species],
        blocks: &MomentBlocks,
        min_samples: u64,
    ) -> Fields {
        let mut fields = Fields::from_totals(
            grid,
            species,
            &blocks.totals(),
            blocks.samples(),
            min_samples,
        );
        fields.add_errors(species, blocks);
        fields
    }

    /// The fields from moments summed over `samples` snapshots, without errors.
    fn from_totals(
        grid: &Grid,
        species: &[Species],
        totals: &[f64],
        samples: u64,
        min_samples: u64,
    ) -> Fields {
        let ns = species.len();
        let cells = grid.cells();
        let masses: Vec<f64> = species.iter().map(|s| s.mass).collect();
        let (velocity, mass) = mixture_velocity(totals, &masses, cells, min_samples);
        let per_area = 1.0 / (samples.max(1) as f64 * grid.cell_area());
        let min = min_samples as f64;
        let species_fields: Vec<SpeciesFields> = species
            .iter()
            .enumerate()
            .map(|(s, sp)| {
                let m = |c: usize| &totals[(c * ns + s) * MOMENTS..][..MOMENTS];
                let disk_area = std::f64::consts::PI * sp.diameter * sp.diameter / 4.0;
                let number_density: Vec<f64> = (0..cells).map(|c| m(c)[COUNT] * per_area).collect();
                SpeciesFields {
                    disk_samples: (0..cells).map(|c| m(c)[COUNT] as u64).collect(),
                    packing_fraction: number_density.iter().map(|n| n * disk_area).collect(),
                    number_density,
                    velocity: (0..cells)
                        .map(|c| {
                            let t = m(c);
                            (t[COUNT] >= min && t[COUNT] > 0.0)
                                .then(|| [t[SUM_VX] / t[COUNT], t[SUM_VZ] / t[COUNT]])
                        })
                        .collect(),
                    temperature: (0..cells)
                        .map(|c| {
                            let t = m(c);
                            let u = velocity[c]?;
                            (t[COUNT] >= min && t[COUNT] > 0.0)
                                .then(|| 0.5 * sp.mass * squared_deviation(t, u) / t[COUNT])
                        })
                        .collect(),
                    number_density_err: vec![None; cells],
                    velocity_err: vec![None; cells],
                    temperature_err: vec![None; cells],
                }
            })
            .collect();
        let (temperature_ratio, density_ratio) = if ns == 2 {
            let (a, b) = (&species_fields[0], &species_fields[1]);
            let tr = (0..cells)
                .map(|c| match (a.temperature[c], b.temperature[c]) {
                    (Some(t1), Some(t2)) if t2 > 0.0 => Some(t1 / t2),
                    _ => None,
                })
                .collect();
            let dr = (0..cells)
                .map(|c| {
                    (a.disk_samples[c] >= min_samples && a.disk_samples[c] > 0)
                        .then(|| b.number_density[c] / a.number_density[c])
                })
                .collect();
            (Some(tr), Some(dr))
        } else {
            (None, None)
        };
        Fields {
            grid: grid.clone(),
            samples,
            min_samples,
            disk_samples: (0..cells)
                .map(|c| {
                    (0..ns)
                        .map(|s| totals[(c * ns + s) * MOMENTS + COUNT] as u64)
                        .sum()
                })
                .collect(),
            mass_density: mass.iter().map(|m| m * per_area).collect(),
            velocity,
            velocity_err: vec![None; cells],
            species: species_fields,
            temperature_ratio,
            density_ratio,
        }
    }

    /// Fills the `*_err` vectors from the full blocks (see the module doc).
    fn add_errors(&mut self, species: &[Species], blocks: &MomentBlocks) {
        let full = blocks.full_blocks();
        let ns = species.len();
        let scale = (blocks.full_samples() as f64 / blocks.samples().max(1) as f64).sqrt();
        let per_area = 1.0 / (blocks.block_len() as f64 * self.grid.cell_area());
        let err = |y: Vec<f64>| block_average(&y).map(|b| b.std_err * scale);
        let ratio_err = |a: &[f64], b: &[f64], r: f64| {
            let mean_b = b.iter().sum::<f64>() / b.len().max(1) as f64;
            if mean_b > 0.0 {
                err(a.iter().zip(b).map(|(a, b)| (a - r * b) / mean_b).collect())
            } else {
                None
            }
        };
        let both = |x: Option<f64>, z: Option<f64>| Some([x?, z?]);
        for c in 0..self.grid.cells() {
            let m = |blk: &[f64], s: usize, q: usize| blk[(c * ns + s) * MOMENTS + q];
            let mass: Vec<f64> = full
                .iter()
                .map(|b| {
                    species
                        .iter()
                        .enumerate()
                        .map(|(s, sp)| sp.mass * m(b, s, COUNT))
                        .sum()
                })
                .collect();
            let momentum = |q: usize| -> Vec<f64> {
                full.iter()
                    .map(|b| {
                        species
                            .iter()
                            .enumerate()
                            .map(|(s, sp)| sp.mass * m(b, s, q))
                            .sum()
                    })
                    .collect()
            };
            if let Some(u) = self.velocity[c] {
                self.velocity_err[c] = both(
                    ratio_err(&momentum(SUM_VX), &mass, u[0]),
                    ratio_err(&momentum(SUM_VZ), &mass, u[1]),
                );
            }
            for (s, sp) in species.iter().enumerate() {
                let f = &mut self.species[s];
                let count: Vec<f64> = full.iter().map(|b| m(b, s, COUNT)).collect();
                f.number_density_err[c] = err(count.iter().map(|n| n * per_area).collect());
                if let Some(v) = f.velocity[c] {
                    let sum = |q: usize| -> Vec<f64> { full.iter().map(|b| m(b, s, q)).collect() };
                    f.velocity_err[c] = both(
                        ratio_err(&sum(SUM_VX), &count, v[0]),
                        ratio_err(&sum(SUM_VZ), &count, v[1]),
                    );
                }
                if let (Some(t), Some(u)) = (f.temperature[c], self.velocity[c]) {
                    let a: Vec<f64> = full
                        .iter()
                        .map(|b| {
                            0.5 * sp.mass
                                * squared_deviation(&b[(c * ns + s) * MOMENTS..][..MOMENTS], u)
                        })
                        .collect();
                    f.temperature_err[c] = ratio_err(&a, &count, t);
                }
            }
        }
    }
}
