//! Horizontal averages of the window's fields: one value per row of the grid, the profile n(z),
//! T(z) a laterally uniform (non-convective) layer has and that hydrodynamics predicts
//! (`theory::Layer::profile`).
//!
//! Conventions: the density of a row is the mean over all its columns (a low count is a valid
//! measurement); its temperature is the mean over the unmasked cells (None when every cell is
//! masked). Errors combine the cells' standard errors as if the cells were independent,
//! `sqrt(sum err^2) / cells`: neighbouring cells are correlated, so this is a lower bound.

use serde::Serialize;

use super::fields::Fields;

/// One grid row averaged over its columns.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RowAverage {
    /// Height of the row's centre.
    pub z: f64,
    /// Number density n (disks per unit area).
    pub density: f64,
    pub density_err: Option<f64>,
    /// Granular temperature.
    pub temperature: Option<f64>,
    pub temperature_err: Option<f64>,
}

/// The mean of the present values and the combined error of the mean (None when any present
/// value lacks its error).
fn mean_with_error<'a>(
    values: impl Iterator<Item = (Option<f64>, &'a Option<f64>)>,
) -> (Option<f64>, Option<f64>) {
    let (mut sum, mut var, mut count, mut all_errs) = (0.0, 0.0, 0usize, true);
    for (v, e) in values {
        let Some(v) = v else { continue };
        sum += v;
        count += 1;
        match e {
            Some(e) => var += e * e,
            None => all_errs = false,
        }
    }
    if count == 0 {
        return (None, None);
    }
    let n = count as f64;
    (Some(sum / n), all_errs.then(|| var.sqrt() / n))
}

impl Fields {
    /// The rows of species `species` (0-based) from the bottom up, averaged over the columns.
    /// Empty when the species is absent.
    pub fn row_averages(&self, species: usize) -> Vec<RowAverage> {
        let Some(sp) = self.species.get(species) else {
            return Vec::new();
        };
        let g = &self.grid;
        (0..g.nz)
            .map(|iz| {
                let row = |ix: usize| g.index(ix, iz);
                let (density, density_err) = mean_with_error((0..g.nx).map(|ix| {
                    (
                        Some(sp.number_density[row(ix)]),
                        &sp.number_density_err[row(ix)],
                    )
                }));
                let (temperature, temperature_err) = mean_with_error(
                    (0..g.nx).map(|ix| (sp.temperature[row(ix)], &sp.temperature_err[row(ix)])),
                );
                RowAverage {
                    z: g.z_lo + (iz as f64 + 0.5) * g.dz,
                    density: density.unwrap_or(0.0),
                    density_err,
                    temperature,
                    temperature_err,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::fields::SpeciesFields;
    use crate::observe::grid::Grid;

    /// A 3 x 2 grid over [0, 6] x [1, 5] with given per-cell values (row-major, bottom row
    /// first).
    fn fields(density: [f64; 6], temperature: [Option<f64>; 6], err: Option<f64>) -> Fields {
        let grid = Grid::new(3, 2, 6.0, 1.0, 5.0);
        let cells = 6;
        Fields {
            grid,
            samples: 10,
            min_samples: 1,
            disk_samples: vec![10; cells],
            mass_density: density.to_vec(),
            velocity: vec![Some([0.0, 0.0]); cells],
            velocity_err: vec![None; cells],
            species: vec![SpeciesFields {
                disk_samples: vec![10; cells],
                number_density: density.to_vec(),
                packing_fraction: vec![0.0; cells],
                velocity: vec![Some([0.0, 0.0]); cells],
                temperature: temperature.to_vec(),
                number_density_err: vec![err; cells],
                velocity_err: vec![None; cells],
                temperature_err: temperature.iter().map(|t| t.and(err)).collect(),
            }],
            temperature_ratio: None,
            density_ratio: None,
        }
    }

    #[test]
    fn rows_average_their_columns_and_skip_masked_temperatures() {
        let f = fields(
            [1.0, 2.0, 3.0, 10.0, 20.0, 60.0],
            [Some(4.0), None, Some(8.0), None, None, None],
            Some(0.3),
        );
        let rows = f.row_averages(0);
        assert_eq!(rows.len(), 2);
        // Row centres: z_lo + (iz + 1/2) dz with dz = 2.
        assert_eq!((rows[0].z, rows[1].z), (2.0, 4.0));
        assert_eq!((rows[0].density, rows[1].density), (2.0, 30.0));
        // Mean of the two unmasked cells; a fully masked row has no temperature.
        assert_eq!(rows[0].temperature, Some(6.0));
        assert_eq!((rows[1].temperature, rows[1].temperature_err), (None, None));
        // Errors: sqrt(3 * 0.09) / 3 for the density, sqrt(2 * 0.09) / 2 for T.
        let close = |a: Option<f64>, b: f64| (a.unwrap() - b).abs() < 1e-15;
        assert!(close(rows[0].density_err, (3.0f64 * 0.09).sqrt() / 3.0));
        assert!(close(rows[0].temperature_err, (2.0f64 * 0.09).sqrt() / 2.0));
        assert!(f.row_averages(1).is_empty());
    }

    #[test]
    fn a_missing_error_leaves_the_row_without_one() {
        let f = fields([1.0; 6], [Some(1.0); 6], None);
        let rows = f.row_averages(0);
        assert_eq!(rows[0].density_err, None);
        assert_eq!(rows[0].temperature, Some(1.0));
    }
}
