//! The measurement of one run: an [`Observer`] that accumulates what an [`ObservablesSpec`]
//! asks for over its window and reports estimates with statistical errors.
//!
//! Sampling: snapshots at `t_start + window[0] + k dt_sample`, `k = 0, 1, ...`, up to
//! `t_start + window[1]`; with a stopping rule (`target_phi_err`, or `until_decided`) up to
//! `t_start + t_max` instead (`t_max` is ignored without a rule), stopping early once the rule
//! is met after the nominal window (which is thus the minimum averaging time).
//!
//! Errors of Phi. Phi is a linear functional of the cell velocity field for a fixed mask
//! ([`CirculationWeights`]), and the window velocity is `u_c = P_c / M_c` (summed momentum
//! over summed mass): a ratio, whose fluctuations are those of the momentum *less* those that
//! the mass in the cell carries with it. Its per-block series is the ratio's linearisation
//! (the delta method): `Phi_j = Phi + sum_c w_c (P_jc - u_c M_jc) / (s_j Mbar_c)`, with `P_jc`,
//! `M_jc` block `j`'s momentum and mass in cell `c`, `s_j` its snapshots and `Mbar_c = M_c / K`
//! the window-averaged mass per snapshot (`K` snapshots in the window). Its sample-weighted mean
//! is Phi exactly. Dividing by the window mass rather than the block's own keeps sparsely
//! filled cells from blowing up a block's value.
//! NOTE: without the mass term (`Phi_j` from the momentum alone) the error of Phi on the
//! one-roll scene was 1.3-1.4 times the scatter of Phi between windows, at every window length
//! (docs/VALIDATION.md, section 10): more mass in a cell carries more momentum, and the ratio
//! cancels that.
//! The per-block series `Phi_j` gives the standard error twice: block-averaged
//! ([`block_average`], a lower bound without a plateau) and by the correlated-series model
//! (`observe::correlated`), whose error holds in windows of a few correlation times; Phi's
//! error is blocking's at a plateau, else the larger. The sub-window series `Phi(t)` uses the
//! same `Phi_j` over longer runs of blocks, so its sample-weighted mean is Phi.
//! `|Phi|` is the mean over sub-windows of `|Phi_i|`, with the standard error of those few
//! values (rarely a plateau with the default 10 sub-windows; the report says so).
//!
//! Errors of the roll count's stream function: `Psi(x)` is linear in the momentum too, so it
//! is evaluated per block and block-averaged point by point.
//!
//! Checkpointing: the whole state is serde-serializable; a run serialized mid-window and
//! resumed gives a bit-identical report, except the `wall_s` entries of the convergence table
//! (wall-clock time is kept outside everything else).

use serde::{Deserialize, Serialize};

use super::blocking::block_average;
use super::budget::EnergyBudget;
use super::circulation::{CirclePaths, CirculationWeights};
use super::classify::{classify, Evidence, Verdict};
use super::fields::{mixture_velocity, Fields};
use super::grid::Grid;
use super::moments::{MomentBlocks, COUNT, MOMENTS, SUM_VX, SUM_VZ};
use super::report::{ConvergenceRow, Estimate, MeasurementReport, SubWindow};
use super::rolls::{count_rolls, height_integrated_stream_function, RollProfile, ROLL_THRESHOLD};
use super::series::SeriesAccumulator;
use super::temperature::box_temperatures;
use super::{validate_spec, ObservablesSpec, ObserveError};
use crate::engine::{EnergyRows, Lateral, Observer, PairEnergy, Scene, Snapshot, Species};

/// The box as the measurement sees it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxGeometry {
    pub lx: f64,
    pub lz: f64,
    /// Lowest position of the floor (`-A` for a vibrating base of amplitude `A`, else 0): the
    /// bottom of the grid.
    pub z_lo: f64,
    /// Periodic side walls (the roll count is then even).
    pub periodic: bool,
}

impl BoxGeometry {
    pub fn of_scene(scene: &Scene) -> BoxGeometry {
        BoxGeometry {
            lx: scene.lx,
            lz: scene.lz,
            z_lo: -scene.floor_amplitude(),
            periodic: scene.lateral == Lateral::Periodic,
        }
    }
}

/// Wall-clock time since the first snapshot, summed over resumed segments.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct WallClock {
    elapsed: f64,
    #[serde(skip)]
    segment: Option<(std::time::Instant, f64)>,
}

impl WallClock {
    fn tick(&mut self) -> f64 {
        let (start, base) = *self
            .segment
            .get_or_insert((std::time::Instant::now(), self.elapsed));
        self.elapsed = base + start.elapsed().as_secs_f64();
        self.elapsed
    }
}

/// Phi over the window so far, with what its error and sub-windows need.
struct PhiState {
    phi: f64,
    /// Weights divided by `Mbar_c`, and the mass term `(w . u_c) / Mbar_c`, so that
    /// `Phi_j = Phi + (w . P_j - wm M_j) / s_j`.
    wx: Vec<f64>,
    wz: Vec<f64>,
    wm: Vec<f64>,
}

/// The measurement of one run (see the module doc).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Measurement {
    spec: ObservablesSpec,
    geometry: BoxGeometry,
    species: Vec<Species>,
    grid: Grid,
    paths: CirclePaths,
    /// Global time of snapshot 0.
    t_first: f64,
    /// Global time after which no snapshot is taken.
    t_last: f64,
    /// Snapshots in the nominal window.
    nominal: u64,
    /// Snapshots at most (with the stopping rule's `t_max`).
    max_samples: u64,
    taken: u64,
    moments: Option<MomentBlocks>,
    series: Option<SeriesAccumulator>,
    /// With `energy_budget`, made by [`Measurement::energy_rows`] (it needs gravity).
    #[serde(default)]
    budget: Option<EnergyBudget>,
    convergence: Vec<ConvergenceRow>,
    outside: u64,
    last_events: u64,
    target_reached: bool,
    clock: WallClock,
}

impl Measurement {
    /// Whether `self`, read from a checkpoint, can go on where it stopped: a measurement of the
    /// same observables, box, species, grid, paths and window as `fresh` (the one the run would
    /// start with), its accumulators of the shapes those give and its counts within them.
    pub fn check_resumable(&self, fresh: &Measurement) -> Result<(), String> {
        if self.spec != fresh.spec {
            return Err("its observables are not the scene's".into());
        }
        if self.geometry != fresh.geometry
            || self.species != fresh.species
            || self.grid != fresh.grid
            || self.paths != fresh.paths
        {
            return Err("its box, species, grid or circulation paths are not the scene's".into());
        }
        let window = |m: &Measurement| (m.t_first, m.t_last, m.nominal, m.max_samples);
        if window(self).0.to_bits() != window(fresh).0.to_bits()
            || window(self).1.to_bits() != window(fresh).1.to_bits()
            || (self.nominal, self.max_samples) != (fresh.nominal, fresh.max_samples)
        {
            return Err(format!(
                "its window (t from {} to {}, {} snapshots, at most {}) is not the scene's ({} to {}, {}, {})",
                self.t_first, self.t_last, self.nominal, self.max_samples,
                fresh.t_first, fresh.t_last, fresh.nominal, fresh.max_samples
            ));
        }
        if self.taken > self.max_samples {
            return Err(format!(
                "it has taken {} snapshots, more than the {} allowed",
                self.taken, self.max_samples
            ));
        }
        match (&self.moments, &fresh.moments) {
            (None, None) => {}
            (Some(m), Some(f)) => m.check_shape(f)?,
            _ => return Err("it measures fields where the scene does not, or the reverse".into()),
        }
        match (&self.series, &fresh.series) {
            (None, None) => {}
            (Some(s), Some(_)) => s.check_shape(self.species.len())?,
            _ => return Err("it records series where the scene does not, or the reverse".into()),
        }
        if !(self.clock.elapsed.is_finite() && self.clock.elapsed >= 0.0) {
            return Err(format!(
                "its wall clock {} is not a time >= 0",
                self.clock.elapsed
            ));
        }
        Ok(())
    }

    /// A measurement of `spec` in `geometry` for disks of `species` (indexed by
    /// `Snapshot::species`), the run having started at global time `t_start`.
    pub fn new(
        spec: &ObservablesSpec,
        geometry: BoxGeometry,
        species: &[Species],
        t_start: f64,
    ) -> Result<Measurement, ObserveError> {
        validate_spec(spec, f64::INFINITY)?;
        let BoxGeometry { lx, lz, z_lo, .. } = geometry;
        if !(lx.is_finite()
            && lx > 0.0
            && lz.is_finite()
            && lz > 0.0
            && z_lo.is_finite()
            && z_lo <= 0.0)
        {
            return Err(ObserveError::Geometry(format!(
                "need finite L_x > 0, L_z > 0 and z_lo <= 0, got L_x = {lx}, L_z = {lz}, z_lo = {z_lo}"
            )));
        }
        if species.is_empty() || species.len() > 256 {
            return Err(ObserveError::Species(format!(
                "{} species (allowed 1 to 256)",
                species.len()
            )));
        }
        if let Some(s) = species.iter().find(|s| {
            !(s.mass > 0.0 && s.mass.is_finite() && s.diameter >= 0.0 && s.diameter.is_finite())
        }) {
            return Err(ObserveError::Species(format!(
                "mass `{}` and diameter `{}`",
                s.mass, s.diameter
            )));
        }
        if !t_start.is_finite() {
            return Err(ObserveError::Geometry(format!(
                "start time `{t_start}` is not finite"
            )));
        }
        let [w0, w1] = spec.window;
        let end = if spec.target_phi_err.is_some() || spec.until_decided.is_some() {
            spec.t_max.map_or(w1, |t| t.max(w1))
        } else {
            w1
        };
        let count = |span: f64| (span / spec.dt_sample * (1.0 + 1e-12) + 1e-9).floor() as u64 + 1;
        let grid = Grid::new(spec.grid[0], spec.grid[1], lx, z_lo, lz);
        let needs_moments = spec.fields || spec.circulation || spec.rolls;
        Ok(Measurement {
            paths: CirclePaths::new(lx, lz, spec.radii, spec.paths, spec.points_per_circle),
            moments: needs_moments.then(|| MomentBlocks::new(grid.cells(), species.len())),
            series: spec.series.then(|| SeriesAccumulator::new(species.len())),
            budget: None,
            grid,
            spec: spec.clone(),
            geometry,
            species: species.to_vec(),
            t_first: t_start + w0,
            t_last: t_start + end,
            nominal: count(w1 - w0),
            max_samples: count(end - w0),
            taken: 0,
            convergence: Vec::new(),
            outside: 0,
            last_events: 0,
            target_reached: false,
            clock: WallClock::default(),
        })
    }

    /// Whether anything is measured at all.
    fn active(&self) -> bool {
        self.moments.is_some() || self.series.is_some()
    }

    /// The stopping rule: true once the standard error of Phi is at most `target_phi_err`, checked
    /// when a block of snapshots completes after the nominal window; or once the class for
    /// `until_decided` is decided, checked at the end of the nominal window and when a block
    /// completes after it. The runner may then stop; `next_sample` returns infinity from then on.
    pub fn target_reached(&self) -> bool {
        self.target_reached
    }

    /// Snapshots taken so far.
    pub fn samples(&self) -> u64 {
        self.taken
    }

    fn masses(&self) -> Vec<f64> {
        self.species.iter().map(|s| s.mass).collect()
    }

    /// Summed momentum `(P_x, P_z)` of cell `c` from a block of moments.
    fn momentum(&self, block: &[f64], c: usize) -> (f64, f64) {
        let (px, pz, _) = self.momentum_and_mass(block, c);
        (px, pz)
    }

    /// Summed momentum `(P_x, P_z)` and mass of cell `c` from a block of moments.
    fn momentum_and_mass(&self, block: &[f64], c: usize) -> (f64, f64, f64) {
        let ns = self.species.len();
        let (mut px, mut pz, mut mass) = (0.0, 0.0, 0.0);
        for (s, sp) in self.species.iter().enumerate() {
            let m = &block[(c * ns + s) * MOMENTS..][..MOMENTS];
            px += sp.mass * m[SUM_VX];
            pz += sp.mass * m[SUM_VZ];
            mass += sp.mass * m[COUNT];
        }
        (px, pz, mass)
    }

    fn phi_state(&self, moments: &MomentBlocks) -> Option<PhiState> {
        let totals = moments.totals();
        let k = moments.samples() as f64;
        let (velocity, mass) = mixture_velocity(
            &totals,
            &self.masses(),
            self.grid.cells(),
            self.spec.min_samples,
        );
        let valid: Vec<bool> = velocity.iter().map(Option::is_some).collect();
        let weights = CirculationWeights::new(&self.grid, &self.paths, &valid)?;
        let vx: Vec<f64> = velocity.iter().map(|v| v.map_or(0.0, |v| v[0])).collect();
        let vz: Vec<f64> = velocity.iter().map(|v| v.map_or(0.0, |v| v[1])).collect();
        let phi = weights.apply(&vx, &vz);
        let scale = |w: &[f64]| -> Vec<f64> {
            w.iter()
                .zip(&mass)
                .map(|(w, m)| if *w != 0.0 { w * k / m } else { 0.0 })
                .collect()
        };
        let mass_term: Vec<f64> = (0..self.grid.cells())
            .map(|c| weights.wx[c] * vx[c] + weights.wz[c] * vz[c])
            .collect();
        Some(PhiState {
            phi,
            wx: scale(&weights.wx),
            wz: scale(&weights.wz),
            wm: scale(&mass_term),
        })
    }

    /// `Phi_j` of a block of `samples` snapshots.
    fn block_phi(&self, state: &PhiState, block: &[f64], samples: u64) -> f64 {
        let mut sum = 0.0;
        for c in 0..self.grid.cells() {
            if state.wx[c] != 0.0 || state.wz[c] != 0.0 {
                let (px, pz, mass) = self.momentum_and_mass(block, c);
                sum += state.wx[c] * px + state.wz[c] * pz - state.wm[c] * mass;
            }
        }
        state.phi + sum / samples as f64
    }

    /// Phi so far with its error estimate.
    fn phi_estimate(&self) -> Option<(f64, Option<Estimate>)> {
        let moments = self.moments.as_ref()?;
        let state = self.phi_state(moments)?;
        let series: Vec<f64> = moments
            .full_blocks()
            .iter()
            .map(|b| self.block_phi(&state, b, moments.block_len()))
            .collect();
        let coverage = moments.full_samples() as f64 / moments.samples() as f64;
        let estimate = block_average(&series).map(|ba| {
            Estimate::from_blocks_and_model(state.phi, &ba, &series, moments.block_len(), coverage)
        });
        Some((state.phi, estimate))
    }

    fn convergence_row(&self, wall_s: f64) -> ConvergenceRow {
        let estimate = self.phi_estimate();
        let err = estimate.as_ref().and_then(|e| e.1.as_ref());
        ConvergenceRow {
            t_avg: self.taken.saturating_sub(1) as f64 * self.spec.dt_sample,
            samples: self.taken,
            phi: estimate.as_ref().map(|e| e.0),
            phi_err: err.map(|e| e.err),
            phi_err_lower_bound: err.is_some_and(|e| e.lower_bound),
            events: self.last_events,
            wall_s,
        }
    }

    /// Phi of each sub-window.
    fn phi_series(&self) -> Option<Vec<SubWindow>> {
        let moments = self.moments.as_ref()?;
        let state = self.phi_state(moments)?;
        let dt = self.spec.dt_sample;
        Some(
            moments
                .groups(self.spec.subwindows)
                .iter()
                .map(|(sum, samples, first)| SubWindow {
                    t_start: self.t_first + *first as f64 * dt,
                    t_end: self.t_first + (first + samples - 1) as f64 * dt,
                    samples: *samples,
                    phi: self.block_phi(&state, sum, *samples),
                })
                .collect(),
        )
    }

    /// `Psi(x)` of a block of `samples` snapshots.
    fn block_psi(&self, block: &[f64], samples: u64) -> Vec<f64> {
        let (nx, nz) = (self.grid.nx, self.grid.nz);
        let flux: Vec<f64> = (0..nx)
            .map(|ix| {
                let pz: f64 = (0..nz)
                    .map(|iz| self.momentum(block, self.grid.index(ix, iz)).1)
                    .sum();
                pz / (samples as f64 * self.grid.dx)
            })
            .collect();
        height_integrated_stream_function(&flux, self.grid.dx, self.geometry.periodic)
    }

    fn roll_profile(&self) -> Option<RollProfile> {
        let moments = self.moments.as_ref()?;
        if moments.samples() == 0 {
            return None;
        }
        let psi = self.block_psi(&moments.totals(), moments.samples());
        let blocks: Vec<Vec<f64>> = moments
            .full_blocks()
            .iter()
            .map(|b| self.block_psi(b, moments.block_len()))
            .collect();
        let coverage = (moments.full_samples() as f64 / moments.samples() as f64).sqrt();
        let psi_err: Vec<f64> = (0..psi.len())
            .map(|i| {
                let point: Vec<f64> = blocks.iter().map(|b| b[i]).collect();
                block_average(&point).map_or(f64::INFINITY, |ba| ba.std_err * coverage)
            })
            .collect();
        if psi_err.iter().any(|e| !e.is_finite()) {
            // Fewer than two blocks: no error, so no significance.
            return None;
        }
        let periodic = self.geometry.periodic;
        Some(RollProfile {
            rolls: count_rolls(&psi, &psi_err, periodic, ROLL_THRESHOLD),
            x: (0..psi.len()).map(|i| i as f64 * self.grid.dx).collect(),
            psi,
            psi_err,
            threshold: ROLL_THRESHOLD,
            periodic,
        })
    }

    /// What `observe::classify` reads, from everything so far: the Phi, error, roll count and
    /// sub-window Phi that `report` gives (None where the report has none).
    pub fn evidence(&self) -> Evidence {
        if self.taken == 0 {
            return Evidence::default();
        }
        let estimate = self.phi_estimate();
        let err = estimate.as_ref().and_then(|e| e.1.as_ref());
        Evidence {
            phi: estimate.as_ref().map(|e| e.0),
            phi_err: err.map(|e| e.err),
            phi_err_lower_bound: err.is_some_and(|e| e.lower_bound),
            rolls: self.roll_profile().map(|p| p.rolls as i64),
            subwindows: self
                .phi_series()
                .map(|s| s.iter().map(|w| w.phi).collect())
                .unwrap_or_default(),
        }
    }

    /// The report on everything so far (the measurement can go on afterwards).
    pub fn report(&self) -> MeasurementReport {
        let dt = self.spec.dt_sample;
        let t_end = self.t_first + self.taken.saturating_sub(1) as f64 * dt;
        let mut report = MeasurementReport {
            t_start: self.t_first,
            t_end,
            t_avg: t_end - self.t_first,
            samples: self.taken,
            outside: self.outside,
            phi: None,
            phi_err: None,
            phi_estimate: None,
            phi_abs: None,
            phi_abs_err: None,
            phi_series: None,
            convergence: None,
            rolls: None,
            roll_profile: None,
            fields: None,
            energy_budget: None,
            temperature: None,
            temperature_ratio: None,
            series: None,
            series_summary: None,
            target_phi_err: self.spec.target_phi_err,
            until_decided: self.spec.until_decided,
            target_reached: (self.spec.target_phi_err.is_some()
                || self.spec.until_decided.is_some())
            .then_some(self.target_reached),
        };
        if let (Some(moments), true) = (&self.moments, self.taken > 0) {
            if self.spec.circulation {
                if let Some((phi, estimate)) = self.phi_estimate() {
                    report.phi = Some(phi);
                    report.phi_err = estimate.as_ref().map(|e| e.err);
                    report.phi_estimate = estimate;
                }
                if let Some(sub) = self.phi_series() {
                    let abs: Vec<f64> = sub.iter().map(|s| s.phi.abs()).collect();
                    report.phi_abs = Some(abs.iter().sum::<f64>() / abs.len() as f64);
                    report.phi_abs_err = block_average(&abs).map(|b| b.std_err);
                    report.phi_series = Some(sub);
                }
                let mut rows = self.convergence.clone();
                if rows.last().map(|r| r.samples) != Some(self.taken) {
                    rows.push(self.convergence_row(self.clock.elapsed));
                }
                report.convergence = Some(rows);
            }
            if self.spec.rolls {
                if let Some(profile) = self.roll_profile() {
                    report.rolls = Some(profile.rolls);
                    report.roll_profile = Some(profile);
                }
            }
            if self.spec.fields {
                let fields =
                    Fields::from_blocks(&self.grid, &self.species, moments, self.spec.min_samples);
                let (temperature, ratio) =
                    box_temperatures(moments, &self.masses(), &fields.velocity);
                report.fields = Some(fields);
                report.temperature = Some(temperature);
                report.temperature_ratio = ratio;
            }
        }
        if let Some(b) = &self.budget {
            report.energy_budget = b.report(report.fields.as_ref());
        }
        if let Some(series) = &self.series {
            report.series = Some(series.series().clone());
            report.series_summary = Some(series.summary());
        }
        report
    }

    /// The rows the engine should record pair-collision energy by (`EngineOptions::energy_rows`),
    /// with `energy_budget`; sets the budget up at `gravity` on first call.
    pub fn energy_rows(&mut self, gravity: f64) -> Option<EnergyRows> {
        if !self.spec.energy_budget {
            return None;
        }
        let lx = self.grid.dx * self.grid.nx as f64;
        let grid = &self.grid;
        Some(
            self.budget
                .get_or_insert_with(|| EnergyBudget::new(grid, lx, gravity))
                .rows(),
        )
    }

    /// The final report.
    pub fn finish(self) -> MeasurementReport {
        self.report()
    }
}

impl Observer for Measurement {
    fn next_sample(&self) -> f64 {
        if !self.active() || self.taken >= self.max_samples || self.target_reached {
            return f64::INFINITY;
        }
        (self.t_first + self.taken as f64 * self.spec.dt_sample).min(self.t_last)
    }

    fn pair_energy(&mut self, totals: &PairEnergy) {
        if let Some(b) = &mut self.budget {
            b.add_pairs(totals);
        }
    }

    fn sample(&mut self, snap: &Snapshot<'_>) {
        let mut block_done = false;
        if let Some(b) = &mut self.budget {
            b.sample(snap);
        }
        if let Some(moments) = &mut self.moments {
            let ns = self.species.len();
            for i in 0..snap.x.len() {
                let s = snap.species[i] as usize;
                match self.grid.cell_of(snap.x[i], snap.z[i]) {
                    Some(c) if s < ns && snap.vx[i].is_finite() && snap.vz[i].is_finite() => {
                        moments.add_disk(c, s, snap.vx[i], snap.vz[i])
                    }
                    _ => self.outside += 1,
                }
            }
            block_done = moments.end_sample();
        }
        if let Some(series) = &mut self.series {
            let masses: Vec<f64> = self.species.iter().map(|s| s.mass).collect();
            series.sample(snap, &masses);
        }
        self.taken += 1;
        self.last_events = snap.events;
        let wall = self.clock.tick();
        if self.spec.circulation {
            let n = self.nominal;
            let checkpoints = [n.div_ceil(8), n.div_ceil(4), n.div_ceil(2), n];
            if checkpoints.contains(&self.taken)
                && self.convergence.last().map(|r| r.samples) != Some(self.taken)
            {
                let row = self.convergence_row(wall);
                self.convergence.push(row);
            }
        }
        if let Some(target) = self.spec.target_phi_err {
            if block_done && self.taken >= self.nominal {
                let err = self.phi_estimate().and_then(|e| e.1).map(|e| e.err);
                self.target_reached = err.is_some_and(|e| e <= target);
            }
        }
        if let Some(transition) = self.spec.until_decided {
            if self.taken == self.nominal || (block_done && self.taken > self.nominal) {
                self.target_reached =
                    matches!(classify(transition, &self.evidence()), Verdict::Class(_));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(window: [f64; 2], dt: f64) -> ObservablesSpec {
        let mut s: ObservablesSpec =
            toml::from_str(&format!("window = [{}, {}]", window[0], window[1])).unwrap();
        s.dt_sample = dt;
        s
    }

    fn geometry() -> BoxGeometry {
        BoxGeometry {
            lx: 10.0,
            lz: 10.0,
            z_lo: 0.0,
            periodic: false,
        }
    }

    fn species() -> Vec<Species> {
        vec![Species {
            diameter: 1.0,
            mass: 1.0,
        }]
    }

    #[test]
    fn nothing_requested_samples_nothing() {
        let m = Measurement::new(&spec([0.0, 1.0], 0.1), geometry(), &species(), 5.0).unwrap();
        assert_eq!(m.next_sample(), f64::INFINITY);
    }

    #[test]
    fn sample_times_cover_the_window_relative_to_the_start() {
        let mut s = spec([2.0, 2.3], 0.1);
        s.series = true;
        let m = Measurement::new(&s, geometry(), &species(), 5.0).unwrap();
        // (2.3 - 2.0) / 0.1 is 2.999999999999998 in floating point: the slack keeps t = 2.3.
        assert_eq!((m.nominal, m.max_samples), (4, 4));
        assert_eq!(m.next_sample(), 7.0);
        s.target_phi_err = Some(0.1);
        s.circulation = true;
        s.t_max = Some(3.0);
        let m = Measurement::new(&s, geometry(), &species(), 5.0).unwrap();
        assert_eq!((m.nominal, m.max_samples, m.t_last), (4, 11, 8.0));
    }

    #[test]
    fn invalid_geometry_is_rejected_with_its_values() {
        let g = BoxGeometry {
            z_lo: 0.5,
            ..geometry()
        };
        let e = Measurement::new(&spec([0.0, 1.0], 0.1), g, &species(), 0.0).unwrap_err();
        assert!(e.to_string().contains("z_lo = 0.5"), "{e}");
    }
}
