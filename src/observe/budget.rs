//! The granular energy budget of each row of the field grid, every term measured directly:
//! collisional loss, kinetic and collisional heat flux through the row's edges, the work of
//! gravity, the change of stored energy, the pressure work p div u, and the injection at the
//! plate; errors by batch means.
//!
//! Per unit area (rows) and per unit width (edges), over the averaging window:
//! - loss: energy dissipated in pair collisions whose contact point lies in the row, per time
//!   (the engine's `PairEnergy`);
//! - collisional flux: energy carried upward across an edge by pair collisions whose partners
//!   sit on either side (`PairEnergy::transfer`), per time;
//! - kinetic flux: sum of (m/2)|v|^2 v_z over the disks within dz/2 of the edge, over L_x dz (the
//!   flux density at the edge, smoothed over one row height: its error is O(dz^2) curvature);
//!   zero at the bottom edge (no disk below the floor) and at the lid;
//! - gravity work: -g sum m v_z over the row's disks (zero on average where no mass flows);
//! - storage: the change of the row's kinetic energy over the window, per time;
//! - injection: the energy the floor's collisions gave, per time (row 0).
//!
//! The kinetic energy of row r then obeys, exactly but for the kinetic flux's smoothing,
//!   storage = injection / dz [r = 0] + (q(bottom) - q(top)) / dz - loss + gravity work,
//! q = kinetic + collisional flux; `residual` is the right side minus the left. The pressure
//! work p div u of the hydrodynamic temperature equation is reported beside it (from the
//! window's fields; it is part of the kinetic flux and gravity terms in this exact balance,
//! and near zero in a still layer).

use serde::{Deserialize, Serialize};

use super::correlated::correlated_mean_error;
use super::fields::Fields;
use super::grid::Grid;
use crate::engine::{EnergyRows, PairEnergy, Snapshot};

/// Batches the errors are estimated from.
pub const BATCHES: usize = 10;
/// Stored blocks at most; pairs are merged beyond (memory stays bounded).
const MAX_BLOCKS: usize = 64;

/// Per-sample values in consecutive blocks of equal length (a power of two).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Blocks {
    block_len: u64,
    full: Vec<Vec<f64>>,
    partial: Vec<f64>,
    partial_samples: u64,
    samples: u64,
    totals: Vec<f64>,
}

impl Blocks {
    fn new(width: usize) -> Blocks {
        Blocks {
            block_len: 1,
            full: Vec::new(),
            partial: vec![0.0; width],
            partial_samples: 0,
            samples: 0,
            totals: vec![0.0; width],
        }
    }

    fn push(&mut self, values: &[f64]) {
        for ((p, t), v) in self.partial.iter_mut().zip(&mut self.totals).zip(values) {
            *p += v;
            *t += v;
        }
        self.partial_samples += 1;
        self.samples += 1;
        if self.partial_samples == self.block_len {
            let done = std::mem::replace(&mut self.partial, vec![0.0; values.len()]);
            self.full.push(done);
            self.partial_samples = 0;
            if self.full.len() == MAX_BLOCKS {
                self.full = self
                    .full
                    .chunks(2)
                    .map(|p| p[0].iter().zip(&p[1]).map(|(a, b)| a + b).collect())
                    .collect();
                self.block_len *= 2;
            }
        }
    }

    /// The full blocks grouped into `BATCHES` batches of equal length (fewer if there are
    /// fewer blocks), each as the mean per sample.
    fn batch_means(&self) -> Vec<Vec<f64>> {
        let nb = self.full.len();
        let per = (nb / BATCHES).max(1);
        let groups = nb / per;
        (0..groups)
            .map(|g| {
                let mut m = vec![0.0; self.partial.len()];
                for b in &self.full[g * per..(g + 1) * per] {
                    m.iter_mut().zip(b).for_each(|(a, v)| *a += v);
                }
                let n = (per as u64 * self.block_len) as f64;
                m.iter_mut().for_each(|a| *a /= n);
                m
            })
            .collect()
    }
}

/// Mean of a linear function of the per-sample values, and its standard error: the larger of
/// the batch means' (`BATCHES` batches) and the correlated-series model's on the stored
/// blocks (`correlated_mean_error`), which sees correlations longer than a batch. NaN with
/// fewer than two batches.
fn estimate(blocks: &Blocks, f: impl Fn(&[f64]) -> f64) -> (f64, f64) {
    let n = blocks.samples.max(1) as f64;
    let mean: Vec<f64> = blocks.totals.iter().map(|t| t / n).collect();
    let value = f(&mean);
    let batches: Vec<f64> = blocks.batch_means().iter().map(|b| f(b)).collect();
    let k = batches.len();
    if k < 2 {
        return (value, f64::NAN);
    }
    let m = batches.iter().sum::<f64>() / k as f64;
    let var = batches.iter().map(|b| (b - m).powi(2)).sum::<f64>() / (k - 1) as f64;
    let batch_err = (var / k as f64).sqrt();
    let per_block: Vec<f64> = blocks
        .full
        .iter()
        .map(|b| {
            f(&b.iter()
                .map(|v| v / blocks.block_len as f64)
                .collect::<Vec<_>>())
        })
        .collect();
    let model_err = correlated_mean_error(&per_block).map_or(0.0, |c| c.std_err);
    (value, batch_err.max(model_err))
}

/// The accumulating budget of one measurement.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnergyBudget {
    rows: EnergyRows,
    lx: f64,
    gravity: f64,
    blocks: Blocks,
    /// Pair collisions' totals handed over since the last snapshot: loss, transfer, virial.
    pending: Vec<f64>,
    /// Time and energy injected at the last snapshot (None before the first).
    last: Option<(f64, f64)>,
    /// First and last snapshot's time and row energies (the storage term).
    first_energy: Option<(f64, Vec<f64>)>,
    last_energy: Option<(f64, Vec<f64>)>,
}

/// One row's terms, per unit area and time, each with its standard error.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BudgetRow {
    pub z_lo: f64,
    pub z_hi: f64,
    pub loss: f64,
    pub loss_err: f64,
    pub gravity_work: f64,
    pub gravity_work_err: f64,
    pub storage: f64,
    pub storage_err: f64,
    /// Collisional pressure (virial) in the row: sum sigma |J| / (2 t L_x dz).
    pub collisional_pressure: f64,
    /// p div u from the window's fields (None without fields), p the kinetic plus the
    /// collisional pressure; its error propagates the velocity errors only.
    pub pressure_work: Option<f64>,
    pub pressure_work_err: Option<f64>,
    /// Right side of the row's balance minus the storage (zero where the balance closes).
    pub residual: f64,
    pub residual_err: f64,
}

/// One edge's fluxes, upward, per unit width and time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BudgetEdge {
    pub z: f64,
    pub kinetic_flux: f64,
    pub kinetic_flux_err: f64,
    pub collisional_flux: f64,
    pub collisional_flux_err: f64,
}

/// The budget of the window, row by row (`MeasurementReport::energy_budget`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnergyBudgetReport {
    /// Snapshot intervals averaged over, and the batches of the errors.
    pub intervals: u64,
    pub batches: usize,
    /// Energy the floor's collisions gave, per unit width and time.
    pub injection: f64,
    pub injection_err: f64,
    pub rows: Vec<BudgetRow>,
    /// nz + 1 edges, from the grid's bottom to its top.
    pub edges: Vec<BudgetEdge>,
}

impl EnergyBudget {
    pub fn new(grid: &Grid, lx: f64, gravity: f64) -> EnergyBudget {
        let rows = EnergyRows {
            z_lo: grid.z_lo,
            dz: grid.dz,
            rows: grid.nz,
        };
        let nz = grid.nz;
        EnergyBudget {
            rows,
            lx,
            gravity,
            blocks: Blocks::new(Layout(nz).width()),
            pending: vec![0.0; 3 * nz + 1],
            last: None,
            first_energy: None,
            last_energy: None,
        }
    }

    pub fn rows(&self) -> EnergyRows {
        self.rows
    }

    /// The engine's pair-collision totals since its last hand-over.
    pub fn add_pairs(&mut self, p: &PairEnergy) {
        let nz = self.rows.rows;
        let (loss, rest) = self.pending.split_at_mut(nz);
        let (transfer, virial) = rest.split_at_mut(nz + 1);
        loss.iter_mut().zip(&p.loss).for_each(|(a, v)| *a += v);
        transfer
            .iter_mut()
            .zip(&p.transfer)
            .for_each(|(a, v)| *a += v);
        virial.iter_mut().zip(&p.virial).for_each(|(a, v)| *a += v);
    }

    /// A snapshot: closes the interval since the previous one.
    pub fn sample(&mut self, snap: &Snapshot<'_>) {
        let EnergyRows { z_lo, dz, rows: nz } = self.rows;
        let l = Layout(nz);
        let mut energy = vec![0.0; nz];
        let mut values = vec![0.0; l.width()];
        let area = self.lx * dz;
        for i in 0..snap.x.len() {
            let (z, vx, vz) = (snap.z[i], snap.vx[i], snap.vz[i]);
            let m = snap.masses[snap.species[i] as usize];
            let e = 0.5 * m * (vx * vx + vz * vz);
            let u = (z - z_lo) / dz;
            let r = u.floor();
            if r >= 0.0 && (r as usize) < nz {
                energy[r as usize] += e / area;
                values[l.gravity(r as usize)] -= self.gravity * m * vz / area;
            }
            // The edge within dz/2: the nearest one, interior edges only.
            let k = u.round();
            if k >= 1.0 && (k as usize) < nz {
                values[l.kinetic(k as usize)] += e * vz / area;
            }
        }
        values[l.energy(0)..l.energy(0) + nz].copy_from_slice(&energy);
        let injected = snap.accounts.injected;
        if let Some((t0, inj0)) = self.last {
            let dt = snap.time - t0;
            if dt > 0.0 {
                let (loss, rest) = self.pending.split_at(nz);
                let (transfer, virial) = rest.split_at(nz + 1);
                for r in 0..nz {
                    values[l.loss(r)] = loss[r] / (dt * area);
                    values[l.virial(r)] = virial[r] / (2.0 * dt * area);
                }
                for k in 0..=nz {
                    values[l.collisional(k)] = transfer[k] / (dt * self.lx);
                }
                values[l.injection()] = (injected - inj0) / (dt * self.lx);
                self.blocks.push(&values);
            }
        }
        if self.first_energy.is_none() {
            self.first_energy = Some((snap.time, energy.clone()));
        }
        self.last_energy = Some((snap.time, energy));
        self.last = Some((snap.time, injected));
        self.pending.iter_mut().for_each(|v| *v = 0.0);
    }

    /// The budget so far (None before two snapshots); `fields` for the pressure work.
    pub fn report(&self, fields: Option<&Fields>) -> Option<EnergyBudgetReport> {
        if self.blocks.samples == 0 {
            return None;
        }
        let EnergyRows { z_lo, dz, rows: nz } = self.rows;
        let l = Layout(nz);
        let b = &self.blocks;
        let (injection, injection_err) = estimate(b, |v| v[l.injection()]);
        let flux = |v: &[f64], k: usize| {
            v[l.collisional(k)]
                + if k >= 1 && k < nz {
                    v[l.kinetic(k)]
                } else {
                    0.0
                }
        };
        // Storage: the change of the row's energy between the first and the last batch, over
        // the time between their centres (the batches span the window); its error that of a
        // difference of two batch means, sqrt(2) times their scatter.
        let (t1, _) = self.first_energy.clone()?;
        let (t2, _) = self.last_energy.clone()?;
        let batches = b.batch_means();
        let span = (t2 - t1) * (1.0 - 1.0 / batches.len().max(1) as f64);
        let pressure = fields.map(|f| pressure_work(f, nz));
        let mut rows = Vec::with_capacity(nz);
        for r in 0..nz {
            let (loss, loss_err) = estimate(b, |v| v[l.loss(r)]);
            let (gw, gw_err) = estimate(b, |v| v[l.gravity(r)]);
            let (pc, _) = estimate(b, |v| v[l.virial(r)]);
            let (storage, storage_err) = if batches.len() >= 2 && span > 0.0 {
                let e: Vec<f64> = batches.iter().map(|m| m[l.energy(r)]).collect();
                let mean = e.iter().sum::<f64>() / e.len() as f64;
                let sd = (e.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (e.len() - 1) as f64)
                    .sqrt();
                ((e[e.len() - 1] - e[0]) / span, 2f64.sqrt() * sd / span)
            } else {
                (0.0, f64::NAN)
            };
            let balance = |v: &[f64]| {
                let inj = if r == 0 { v[l.injection()] / dz } else { 0.0 };
                inj + (flux(v, r) - flux(v, r + 1)) / dz - v[l.loss(r)] + v[l.gravity(r)]
            };
            let (net, net_err) = estimate(b, balance);
            let (pw, pw_err) = match &pressure {
                Some(p) => {
                    let (w, e, div) = p[r];
                    (Some(w + pc * div), Some(e))
                }
                None => (None, None),
            };
            rows.push(BudgetRow {
                z_lo: z_lo + r as f64 * dz,
                z_hi: z_lo + (r + 1) as f64 * dz,
                loss,
                loss_err,
                gravity_work: gw,
                gravity_work_err: gw_err,
                storage,
                storage_err,
                collisional_pressure: pc,
                pressure_work: pw,
                pressure_work_err: pw_err,
                residual: net - storage,
                residual_err: (net_err * net_err + storage_err * storage_err).sqrt(),
            });
        }
        let edges = (0..=nz)
            .map(|k| {
                let (kin, kin_err) = if k >= 1 && k < nz {
                    estimate(b, |v| v[l.kinetic(k)])
                } else {
                    (0.0, 0.0)
                };
                let (col, col_err) = estimate(b, |v| v[l.collisional(k)]);
                BudgetEdge {
                    z: z_lo + k as f64 * dz,
                    kinetic_flux: kin,
                    kinetic_flux_err: kin_err,
                    collisional_flux: col,
                    collisional_flux_err: col_err,
                }
            })
            .collect();
        Some(EnergyBudgetReport {
            intervals: b.samples,
            batches: b.batch_means().len(),
            injection,
            injection_err,
            rows,
            edges,
        })
    }
}

/// Row by row: (mean of p_kin div u, its error, mean of div u) over the row's unmasked cells,
/// p_kin = sum_s n_s T_s; div u by central differences (one-sided at the grid's edges).
fn pressure_work(f: &Fields, nz: usize) -> Vec<(f64, f64, f64)> {
    let g = &f.grid;
    let nx = g.nx;
    let u = |ix: usize, iz: usize| f.velocity[g.index(ix, iz)];
    let ue = |ix: usize, iz: usize| f.velocity_err[g.index(ix, iz)].unwrap_or([0.0; 2]);
    let p = |c: usize| -> Option<f64> {
        f.species
            .iter()
            .map(|s| Some(s.number_density[c] * s.temperature[c]?))
            .sum()
    };
    (0..nz)
        .map(|iz| {
            let (mut w, mut var, mut div_sum, mut count) = (0.0, 0.0, 0.0, 0usize);
            for ix in 0..nx {
                let (xa, xb) = (ix.saturating_sub(1), (ix + 1).min(nx - 1));
                let (za, zb) = (iz.saturating_sub(1), (iz + 1).min(nz - 1));
                let (Some(a), Some(b2), Some(c), Some(d), Some(pc)) = (
                    u(xa, iz),
                    u(xb, iz),
                    u(ix, za),
                    u(ix, zb),
                    p(g.index(ix, iz)),
                ) else {
                    continue;
                };
                let (hx, hz) = ((xb - xa) as f64 * g.dx, (zb - za) as f64 * g.dz);
                let div = (b2[0] - a[0]) / hx + (d[1] - c[1]) / hz;
                let e2 = (ue(xb, iz)[0].powi(2) + ue(xa, iz)[0].powi(2)) / (hx * hx)
                    + (ue(ix, zb)[1].powi(2) + ue(ix, za)[1].powi(2)) / (hz * hz);
                w += pc * div;
                var += pc * pc * e2;
                div_sum += div;
                count += 1;
            }
            if count == 0 {
                return (f64::NAN, f64::NAN, f64::NAN);
            }
            let n = count as f64;
            (w / n, var.sqrt() / n, div_sum / n)
        })
        .collect()
}

/// Where each term sits in a sample's values.
struct Layout(usize);

impl Layout {
    fn width(&self) -> usize {
        6 * self.0 + 3
    }
    fn loss(&self, r: usize) -> usize {
        r
    }
    fn collisional(&self, k: usize) -> usize {
        self.0 + k
    }
    fn kinetic(&self, k: usize) -> usize {
        2 * self.0 + 1 + k
    }
    fn gravity(&self, r: usize) -> usize {
        3 * self.0 + 2 + r
    }
    fn virial(&self, r: usize) -> usize {
        4 * self.0 + 2 + r
    }
    fn energy(&self, r: usize) -> usize {
        5 * self.0 + 2 + r
    }
    fn injection(&self) -> usize {
        6 * self.0 + 2
    }
}
