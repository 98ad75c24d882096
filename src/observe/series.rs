//! Time series sampled at every sample time: kinetic energy and temperature per species, and
//! rates from differences of the run's [`Accounts`] between consecutive samples.

use serde::{Deserialize, Serialize};

use super::blocking::{block_average, BlockAverage};
use crate::engine::{Accounts, Snapshot};

/// The sampled series. Rates are over the interval ending at each sample, so they have one
/// entry fewer than `time` (none for the first sample).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Series {
    /// Sample times (global simulated time).
    pub time: Vec<f64>,
    /// Total kinetic energy `sum m |v|^2 / 2` of each species: `kinetic[s][k]`.
    pub kinetic: Vec<Vec<f64>>,
    /// Temperature of each species over the whole box, `(m / 2N) sum |v - V|^2` with `V` the
    /// species' mean velocity at that instant: it includes the kinetic energy of the mean
    /// flow, unlike the field temperatures. Empty for a species with no disks.
    pub temperature: Vec<Vec<f64>>,
    /// Energy given by the base per unit time (`Accounts::injected`).
    pub injected_rate: Vec<f64>,
    /// Energy lost in pair collisions per unit time (`Accounts::dissipated`).
    pub dissipated_rate: Vec<f64>,
    /// Collisions per unit time, by kind.
    pub pair_collision_rate: Vec<f64>,
    pub floor_collision_rate: Vec<f64>,
    pub wall_collision_rate: Vec<f64>,
    pub lid_collision_rate: Vec<f64>,
    /// Events processed per unit simulated time (`Snapshot::events`).
    pub event_rate: Vec<f64>,
}

/// Means and standard errors of the series (block averaging of each series).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeriesSummary {
    pub kinetic: Vec<Option<BlockAverage>>,
    pub temperature: Vec<Option<BlockAverage>>,
    pub injected_rate: Option<BlockAverage>,
    pub dissipated_rate: Option<BlockAverage>,
    pub pair_collision_rate: Option<BlockAverage>,
    pub floor_collision_rate: Option<BlockAverage>,
    pub wall_collision_rate: Option<BlockAverage>,
    pub lid_collision_rate: Option<BlockAverage>,
    pub event_rate: Option<BlockAverage>,
}

/// Builds the series sample by sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeriesAccumulator {
    series: Series,
    /// Time, accounts and event count at the previous sample.
    previous: Option<(f64, Accounts, u64)>,
}

impl SeriesAccumulator {
    pub fn new(species: usize) -> SeriesAccumulator {
        let series = Series {
            kinetic: vec![Vec::new(); species],
            temperature: vec![Vec::new(); species],
            ..Series::default()
        };
        SeriesAccumulator {
            series,
            previous: None,
        }
    }

    /// Whether `self` (read from a checkpoint) holds a series for each of `species` species.
    pub fn check_shape(&self, species: usize) -> Result<(), String> {
        let s = &self.series;
        if s.kinetic.len() != species || s.temperature.len() != species {
            return Err(format!(
                "its series are for {} and {} species, the scene has {species}",
                s.kinetic.len(),
                s.temperature.len()
            ));
        }
        Ok(())
    }

    /// Adds one snapshot; `masses[s]` is the mass of species `s`.
    pub fn sample(&mut self, snap: &Snapshot<'_>, masses: &[f64]) {
        let ns = masses.len();
        let mut count = vec![0usize; ns];
        let mut sum_v = vec![[0.0f64; 2]; ns];
        let mut sum_v2 = vec![0.0f64; ns];
        for i in 0..snap.x.len() {
            let s = snap.species[i] as usize;
            if s >= ns {
                continue;
            }
            let (vx, vz) = (snap.vx[i], snap.vz[i]);
            count[s] += 1;
            sum_v[s][0] += vx;
            sum_v[s][1] += vz;
            sum_v2[s] += vx * vx + vz * vz;
        }
        let s = &mut self.series;
        s.time.push(snap.time);
        for k in 0..ns {
            s.kinetic[k].push(0.5 * masses[k] * sum_v2[k]);
            if count[k] > 0 {
                let n = count[k] as f64;
                let mean2 = (sum_v[k][0] * sum_v[k][0] + sum_v[k][1] * sum_v[k][1]) / n;
                s.temperature[k].push(0.5 * masses[k] * (sum_v2[k] - mean2) / n);
            }
        }
        if let Some((t0, a0, e0)) = &self.previous {
            let dt = snap.time - t0;
            let a = snap.accounts;
            let rate = |now: u64, then: u64| (now as f64 - then as f64) / dt;
            s.injected_rate.push((a.injected - a0.injected) / dt);
            s.dissipated_rate.push((a.dissipated - a0.dissipated) / dt);
            s.pair_collision_rate
                .push(rate(a.pair_collisions, a0.pair_collisions));
            s.floor_collision_rate
                .push(rate(a.floor_collisions, a0.floor_collisions));
            s.wall_collision_rate
                .push(rate(a.wall_collisions, a0.wall_collisions));
            s.lid_collision_rate
                .push(rate(a.lid_collisions, a0.lid_collisions));
            s.event_rate.push(rate(snap.events, *e0));
        }
        self.previous = Some((snap.time, snap.accounts.clone(), snap.events));
    }

    pub fn series(&self) -> &Series {
        &self.series
    }

    pub fn summary(&self) -> SeriesSummary {
        let s = &self.series;
        SeriesSummary {
            kinetic: s.kinetic.iter().map(|v| block_average(v)).collect(),
            temperature: s.temperature.iter().map(|v| block_average(v)).collect(),
            injected_rate: block_average(&s.injected_rate),
            dissipated_rate: block_average(&s.dissipated_rate),
            pair_collision_rate: block_average(&s.pair_collision_rate),
            floor_collision_rate: block_average(&s.floor_collision_rate),
            wall_collision_rate: block_average(&s.wall_collision_rate),
            lid_collision_rate: block_average(&s.lid_collision_rate),
            event_rate: block_average(&s.event_rate),
        }
    }
}
