//! Where pair collisions dissipate and move energy, by horizontal rows: the engine's one
//! per-collision record, kept only when asked for (`EngineOptions::energy_rows`).
//!
//! A collision's loss is placed at its contact point, the midpoint of the two centres. Energy
//! crosses a row edge at z_e in a collision whose centres lie on either side of it: upward,
//! what the lower disk gave up if the midpoint lies above z_e (it crossed to be lost or given
//! to the upper disk there), else what the upper disk gained. With that convention a row's
//! energy changes by exactly its edges' transfers minus its loss (test
//! `every_collision_closes_the_rows_balance`).

use serde::{Deserialize, Serialize};

/// Horizontal rows of equal height `dz` from `z_lo` up (`rows` of them; edges at
/// z_lo + k dz, k = 0..=rows).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnergyRows {
    pub z_lo: f64,
    pub dz: f64,
    pub rows: usize,
}

/// Totals since the engine last handed them to its observer (`Observer::pair_energy`).
#[derive(Clone, Debug, PartialEq)]
pub struct PairEnergy {
    pub rows: EnergyRows,
    /// Kinetic energy lost in pair collisions whose contact point lies in row r.
    pub loss: Vec<f64>,
    /// Energy carried upward across edge k (z_lo + k dz) by pair collisions, k = 0..=rows.
    pub transfer: Vec<f64>,
    /// Collision virial sigma_ij |J| of the collisions whose contact point lies in row r.
    pub virial: Vec<f64>,
    /// Pair collisions recorded.
    pub collisions: u64,
}

impl PairEnergy {
    pub fn new(rows: EnergyRows) -> PairEnergy {
        PairEnergy {
            rows,
            loss: vec![0.0; rows.rows],
            transfer: vec![0.0; rows.rows + 1],
            virial: vec![0.0; rows.rows],
            collisions: 0,
        }
    }

    /// Row of height z, None outside the rows.
    pub fn row_of(&self, z: f64) -> Option<usize> {
        let r = ((z - self.rows.z_lo) / self.rows.dz).floor();
        (r >= 0.0 && r < self.rows.rows as f64).then_some(r as usize)
    }

    /// One pair collision: centres at heights `zi`, `zj`, kinetic energies changed by `dei`,
    /// `dej`, energy lost `loss` (the engine's (1 - alpha^2) mu V_n^2 / 2, exactly 0 when
    /// elastic; -(dei + dej) but for round-off), virial `virial`.
    pub fn record(&mut self, zi: f64, zj: f64, dei: f64, dej: f64, loss: f64, virial: f64) {
        self.collisions += 1;
        let mid = 0.5 * (zi + zj);
        if let Some(r) = self.row_of(mid) {
            self.loss[r] += loss;
            self.virial[r] += virial;
        }
        let ((lo, de_lo), (hi, de_hi)) = if zi <= zj {
            ((zi, dei), (zj, dej))
        } else {
            ((zj, dej), (zi, dei))
        };
        // Edges strictly above the lower centre and at or below the upper one.
        let EnergyRows { z_lo, dz, rows } = self.rows;
        let first = ((lo - z_lo) / dz).floor() + 1.0;
        let last = ((hi - z_lo) / dz).floor();
        let (first, last) = (first.max(0.0), last.min(rows as f64));
        let mut k = first;
        while k <= last {
            let ze = z_lo + k * dz;
            self.transfer[k as usize] += if mid >= ze { -de_lo } else { de_hi };
            k += 1.0;
        }
    }

    /// Back to zero (after the totals were handed over).
    pub fn clear(&mut self) {
        self.loss.iter_mut().for_each(|v| *v = 0.0);
        self.transfer.iter_mut().for_each(|v| *v = 0.0);
        self.virial.iter_mut().for_each(|v| *v = 0.0);
        self.collisions = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows() -> PairEnergy {
        PairEnergy::new(EnergyRows {
            z_lo: -0.5,
            dz: 2.0,
            rows: 4,
        })
    }

    /// Row energies after one collision, from the recorded terms: each row's change is the
    /// transfer in at its bottom edge minus the transfer out at its top minus its loss. Checked
    /// against the disks' own energy changes for collisions within a row, across an edge with
    /// the midpoint on either side, and on an edge.
    #[test]
    fn every_collision_closes_the_rows_balance() {
        for (zi, zj, dei, dej) in [
            (0.1, 0.9, -0.3, 0.1),   // one row
            (1.2, 2.0, -0.5, 0.2),   // across z = 1.5, midpoint above
            (1.0, 1.8, 0.2, -0.7),   // across z = 1.5, midpoint below
            (2.2, 1.4, -0.4, 0.4),   // elastic, across, upper disk first
            (1.5, 2.5, -0.25, -0.1), // lower centre on the edge
        ] {
            let mut p = rows();
            p.record(zi, zj, dei, dej, -(dei + dej), 1.0);
            let mut change = [0.0; 4];
            for (z, de) in [(zi, dei), (zj, dej)] {
                change[p.row_of(z).unwrap()] += de;
            }
            for r in 0..4 {
                let budget = p.transfer[r] - p.transfer[r + 1] - p.loss[r];
                assert!(
                    (budget - change[r]).abs() < 1e-15,
                    "{zi} {zj}: row {r}: {budget} vs {}",
                    change[r]
                );
            }
            assert!((p.loss.iter().sum::<f64>() + dei + dej).abs() < 1e-15);
        }
    }

    #[test]
    fn clear_returns_to_zero() {
        let mut p = rows();
        p.record(1.0, 1.8, 0.2, -0.7, 0.5, 1.0);
        p.clear();
        assert_eq!(p, rows());
    }
}
