//! The event loop: disks on exact flights, one scheduled event per disk (its next cell crossing
//! or its next interaction), processed in time order; epochs that synchronise every disk.
//!
//! Scheduling. Each disk keeps two predictions: its next cell crossing and its next interaction
//! (a pair contact, a wall, the lid, the floor). The queue holds the earlier of the two per disk.
//! A pair prediction remembers the partner's collision counter; when the partner's velocity has
//! changed since, the event is stale and the disk is simply predicted again. A crossing does not
//! change a velocity, so it only adds the pairs in the newly adjacent cells.
//!
//! Invariant: a disk's stored (x, z, vx, vz) hold at its own local time `t`, never at the clock
//! `now`; positions at `now` are computed, not stored. Times are relative to the start of the
//! current epoch; at each epoch boundary all disks are moved to the boundary, clocks reset to 0,
//! and the cell lists and queue are rebuilt from the disks alone, so a state saved there and
//! resumed continues bit for bit like the uninterrupted run.
//!
//! Numbering. Inside the engine disks are renumbered at every rebuild so that the disks of one
//! cell are adjacent in memory (cell by cell, the cells along a Hilbert curve, and by their index
//! in the state within a cell): a prediction then reads a few cache lines instead of one per
//! neighbour. The order depends only on the positions and the state's indices, so a resumed run
//! renumbers exactly as the uninterrupted one did. Everything that leaves the engine (states,
//! snapshots, energies, error messages) uses the state's numbering.
//!
//! This file holds the engine's type, its construction, kinematics and the `Dynamics` interface;
//! `prediction`, `events`, `epochs` and `checks` the loop's parts, `records` the per-disk records.

mod checks;
mod epochs;
mod events;
mod prediction;
mod records;

use std::f64::consts::TAU;

use rand_chacha::ChaCha8Rng;

use super::accounts::{Accounts, EventTally};
use super::base::VibratingBase;
use super::cells::CellGrid;
use super::error::{EngineError, SceneError};
use super::observer::{Observer, Snapshot};
use super::pair_energy::{EnergyRows, PairEnergy};
use super::queue::{EventQueue, TournamentTree};
use super::restitution::Restitution;
use super::scene::{Floor, Lateral, Scene, Vertical};
use super::select::pick;
use super::state::{RngState, State};
use records::{Book, Disk, FloorModel, Recent};

/// Settings of the event loop that are not physics.
#[derive(Clone, Debug, PartialEq)]
pub struct EngineOptions {
    /// Length of an epoch in simulated time.
    pub epoch: f64,
    /// Check for overlaps after every event (slow); otherwise at every epoch boundary only.
    pub check: bool,
    /// Largest overlap tolerated, as a fraction of the largest diameter.
    pub overlap_tol: f64,
    /// Events allowed in one epoch before the run is stopped as a runaway. None: a default of
    /// 10^7 + 10^4 N events per unit of simulated time.
    pub max_events_per_epoch: Option<u64>,
    /// Two collisions of a disk closer in time than this count towards inelastic collapse ...
    pub collapse_window: f64,
    /// ... and this many in a row stop the run.
    pub collapse_count: u32,
    /// Smallest cell width, in largest diameters (>= 1). None: chosen from the density (see
    /// `auto_cell_width`).
    pub cell_width: Option<f64>,
    /// Neighbour scans without data-dependent branches below this many disks, with branches
    /// from it on. Both find the same contacts (ties between equal times aside).
    // NOTE: measured (docs/PERFORMANCE.md): branch-free is faster at N = 1e4 and 1e5, where the disks'
    // records sit in the caches, and slower at 3e5 and 1e6, where each neighbour is a miss to
    // memory; the branches let the processor start loading the next neighbour early.
    pub branch_free_below: usize,
    /// From this many disks on, the event loop loads the next event's disk, its surroundings and
    /// its queue path while it processes the current event (`prefetch_records`). Only when and
    /// where memory is read changes, never a value.
    // NOTE: measured (docs/PERFORMANCE.md): finding the runner-up costs a walk of the queue per event,
    // which made N = 1e4 about 1.3x slower and 3e4 a few per cent; 1e5 gained 1.1-1.3x, 3e5
    // 1.2-1.3x and 1e6 1.3-1.4x.
    pub prefetch_from: usize,
    /// Record where pair collisions dissipate and move energy, by these rows
    /// (`pair_energy::PairEnergy`, handed to the observer at each snapshot and epoch boundary).
    /// None: nothing is recorded and the pair collision pays one predictable branch.
    pub energy_rows: Option<EnergyRows>,
}

impl Default for EngineOptions {
    fn default() -> Self {
        EngineOptions {
            epoch: 1.0,
            check: false,
            overlap_tol: 1e-8,
            max_events_per_epoch: None,
            collapse_window: 1e-12,
            collapse_count: 1000,
            cell_width: None,
            branch_free_below: 200_000,
            prefetch_from: 100_000,
            energy_rows: None,
        }
    }
}

/// Cells along a periodic axis, at the least (see `Engine::new`).
pub const MIN_PERIODIC_CELLS: usize = 4;

/// The default cell width, in largest diameters: 0.4 times the square root of the box area per
/// disk, and at least one diameter.
// NOTE: measured by wall time (`SWEEP_CELL_WIDTH=w sweep bench`, disks renumbered by cell):
// one-diameter cells are fastest for the periodic gas at phi = 0.3 (1.25x faster than 1.3,
// 1.6x than 2) and at 0.6, and for the paper's driven scenes, whose gas is denser than the box
// average (reference scene 1.4x faster at 1 than at 2.1; dense high-gravity scene 2.0x). Only
// dilute gases want wider cells (phi = 0.05: best at 2-3, 1.4x faster than 1; phi = 0.01: best
// at 5 or more). 0.4 sqrt(area per disk) gives 1 for every case of `sweep bench`, 1.6 at
// phi = 0.05 and 3.5 at phi = 0.01. An earlier rule (0.8, chosen by instruction counts before
// the renumbering) favoured wider cells; cache misses and mispredicted branches, not
// instructions, set the speed here.
pub fn auto_cell_width(scene: &Scene) -> f64 {
    let per_disk = (scene.lx * scene.lz / scene.n() as f64).sqrt();
    (0.4 * per_disk / scene.max_diameter()).max(1.0)
}

/// Energies of the current configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Energies {
    pub kinetic: f64,
    pub potential: f64,
}

/// What every engine offers, whichever boundaries it was compiled for.
pub trait Dynamics: Send {
    /// Runs until global time `t` (>= the current time), giving `observer` its snapshots.
    fn advance_to(&mut self, t: f64, observer: &mut dyn Observer) -> Result<(), EngineError>;
    /// Global simulated time.
    fn time(&self) -> f64;
    /// True when the clock is on an epoch boundary (a state taken now resumes exactly).
    fn at_epoch_boundary(&self) -> bool;
    /// The state at the current time (exact at an epoch boundary).
    fn state(&self) -> State;
    fn accounts(&self) -> &Accounts;
    /// Events by kind and the floor searches' work since the engine was built.
    fn tally(&self) -> &EventTally;
    fn energies(&self) -> Energies;
    /// Largest overlap seen so far (in units of length; 0 if none).
    fn max_overlap(&self) -> f64;
    /// Events processed by this engine since it was built, plus the count it was resumed with.
    fn events(&self) -> u64;
    /// Continues counting events from `n` (a run resumed from a checkpoint).
    fn continue_event_count(&mut self, n: u64);
    fn scene(&self) -> &Scene;
}

/// Builds the engine for `scene` from `state`, monomorphised for its boundaries.
pub fn build(
    scene: &Scene,
    state: State,
    options: EngineOptions,
) -> Result<Box<dyn Dynamics>, SceneError> {
    build_with_queue::<TournamentTree>(scene, state, options)
}

/// As `build`, with a chosen event queue (for benchmarks).
pub fn build_with_queue<Q: EventQueue + 'static>(
    scene: &Scene,
    state: State,
    options: EngineOptions,
) -> Result<Box<dyn Dynamics>, SceneError> {
    let px = scene.lateral == Lateral::Periodic;
    let pz = scene.vertical == Vertical::Periodic;
    let bf = scene.n() < options.branch_free_below;
    fn boxed<const PX: bool, const PZ: bool, Q: EventQueue + 'static, const BF: bool>(
        scene: &Scene,
        state: State,
        options: EngineOptions,
    ) -> Result<Box<dyn Dynamics>, SceneError> {
        Ok(Box::new(Engine::<PX, PZ, Q, BF>::new(
            scene, state, options,
        )?))
    }
    match (px, pz, bf) {
        (false, false, true) => boxed::<false, false, Q, true>(scene, state, options),
        (true, false, true) => boxed::<true, false, Q, true>(scene, state, options),
        (false, true, true) => boxed::<false, true, Q, true>(scene, state, options),
        (true, true, true) => boxed::<true, true, Q, true>(scene, state, options),
        (false, false, false) => boxed::<false, false, Q, false>(scene, state, options),
        (true, false, false) => boxed::<true, false, Q, false>(scene, state, options),
        (false, true, false) => boxed::<false, true, Q, false>(scene, state, options),
        (true, true, false) => boxed::<true, true, Q, false>(scene, state, options),
    }
}

/// The event-driven engine, for periodic x (`PX`) or not and periodic z (`PZ`) or not, with
/// neighbour scans without data-dependent branches (`BF`) or with them (see
/// `EngineOptions::branch_free_below`).
pub struct Engine<const PX: bool, const PZ: bool, Q: EventQueue, const BF: bool = true> {
    scene: Scene,
    g: f64,
    lx: f64,
    lz: f64,
    floor: Option<FloorModel>,
    disks: Vec<Disk>,
    /// Index in the state of each disk (the engine's own numbering changes at every rebuild).
    ext: Vec<u32>,
    /// The engine's index of each disk of the state: the inverse of `ext`.
    int: Vec<u32>,
    /// Species of each disk of the state, in the state's order (for snapshots).
    species_ext: Vec<u8>,
    books: Vec<Book>,
    recent: Vec<Recent>,
    /// Events per disk once the epoch has used half its event budget (to name the disks of a
    /// runaway; not counted before, so that ordinary events do not pay for it).
    disk_events: Vec<u32>,
    cells: CellGrid,
    /// Each cell's rank in the order the disks are numbered in (`CellGrid::curve_ranks`).
    cell_rank: Vec<u32>,
    /// Rows 0..floor_rows can hold a disk touching the floor.
    floor_rows: usize,
    queue: Q,
    restitution: Restitution,
    tc: f64,
    rng: ChaCha8Rng,
    accounts: Accounts,
    /// Events by kind since the engine was built (diagnostics; not in the state).
    tally: EventTally,
    /// Pair collisions' energy by rows, since last handed to the observer (with
    /// `EngineOptions::energy_rows`). Never read by the dynamics.
    pair_energy: Option<PairEnergy>,
    /// Global time at the start of the current epoch.
    time: f64,
    /// Clock relative to the start of the epoch.
    now: f64,
    options: EngineOptions,
    /// Whether the event loop prefetches (`EngineOptions::prefetch_from`).
    lookahead: bool,
    budget: u64,
    epoch_events: u64,
    events: u64,
    max_overlap: f64,
    species_mass: Vec<f64>,
    snap: [Vec<f64>; 4],
}

/// The nearest periodic image of a separation `d` in a period `l` (|d| < 1.5 l).
#[inline(always)]
fn nearest_image(d: f64, l: f64) -> f64 {
    let h = 0.5 * l;
    pick(d > h, d - l, pick(d < -h, d + l, d))
}

/// The state has the scene's number of disks, species by species.
fn check_state_fits(scene: &Scene, state: &State) -> Result<(), SceneError> {
    let n = scene.n();
    if state.n() != n {
        return Err(SceneError::Invalid(format!(
            "the state has {} disks, the scene {n}",
            state.n()
        )));
    }
    let counts = state.species_counts();
    let want = [scene.counts[0], scene.counts.get(1).copied().unwrap_or(0)];
    if counts != want {
        return Err(SceneError::Invalid(format!(
            "the state has {counts:?} disks per species, the scene {want:?}"
        )));
    }
    Ok(())
}

/// The floor as the event loop sees it, at the state's base phase, and the lowest height it
/// reaches (the bottom of the cell grid).
fn floor_model(scene: &Scene, phase: f64) -> (Option<FloorModel>, f64) {
    match &scene.vertical {
        Vertical::Periodic => (None, 0.0),
        Vertical::Walled {
            floor:
                Floor::Vibrating {
                    amplitude,
                    omega,
                    restitution,
                    ..
                },
        } => {
            let (amplitude, omega) = if *omega == 0.0 {
                (0.0, 0.0)
            } else {
                (*amplitude, *omega)
            };
            let base = VibratingBase {
                amplitude,
                omega,
                phase,
                restitution: *restitution,
            };
            (Some(FloorModel::Vibrating(base)), -amplitude.abs())
        }
        Vertical::Walled {
            floor: Floor::Thermal { temperature },
        } => (
            Some(FloorModel::Thermal {
                temperature: *temperature,
            }),
            0.0,
        ),
    }
}

/// The cell grid from `z0` up to the lid: cells of `EngineOptions::cell_width` (or
/// `auto_cell_width`) largest diameters, and at least `MIN_PERIODIC_CELLS` along a periodic axis.
fn cell_grid<const PX: bool, const PZ: bool>(
    scene: &Scene,
    options: &EngineOptions,
    z0: f64,
) -> Result<CellGrid, SceneError> {
    let n = scene.n();
    let dmax = scene.max_diameter();
    for (axis, l, periodic) in [("lx", scene.lx, PX), ("lz", scene.lz, PZ)] {
        // NOTE: with fewer than 4 cells along a periodic axis every cell neighbours every
        // other, no crossing ever brings a new pair into view, and a pair predicted with the
        // wrong periodic image is never predicted again: collisions are missed.
        if periodic && l < MIN_PERIODIC_CELLS as f64 * dmax * (1.0 + 1e-6) {
            return Err(SceneError::Invalid(format!(
                "a periodic `{axis}` = {l} must be more than {MIN_PERIODIC_CELLS} largest diameters ({dmax})"
            )));
        }
    }
    let height = scene.lz - z0;
    let mut width = dmax
        * options
            .cell_width
            .unwrap_or_else(|| auto_cell_width(scene))
            .max(1.0);
    for (l, periodic) in [(scene.lx, PX), (scene.lz, PZ)] {
        if periodic {
            width = width
                .min(l / (MIN_PERIODIC_CELLS as f64 * (1.0 + 1e-7)))
                .max(dmax);
        }
    }
    let cells = CellGrid::new(n, 0.0, scene.lx, z0, height, width, PX, PZ, 16 * n + 1024);
    if (PX && cells.ncx < MIN_PERIODIC_CELLS) || (PZ && cells.ncz < MIN_PERIODIC_CELLS) {
        return Err(SceneError::Invalid(format!(
            "a periodic box needs at least {MIN_PERIODIC_CELLS} cells along each periodic axis (got {} x {})",
            cells.ncx, cells.ncz
        )));
    }
    Ok(cells)
}

/// The disks of the state at local time 0, each with its species' radius; a non-finite
/// coordinate is an error naming the disk.
fn disks_of(scene: &Scene, state: &State) -> Result<Vec<Disk>, SceneError> {
    let mut disks = Vec::with_capacity(state.n());
    for i in 0..state.n() {
        let s = state.species[i] as usize;
        for (v, what) in [
            (state.x[i], "x"),
            (state.z[i], "z"),
            (state.vx[i], "vx"),
            (state.vz[i], "vz"),
        ] {
            if !v.is_finite() {
                return Err(SceneError::Invalid(format!(
                    "the state's `{what}` of disk {i} is {v}"
                )));
            }
        }
        disks.push(Disk {
            x: state.x[i],
            z: state.z[i],
            vx: state.vx[i],
            vz: state.vz[i],
            t: 0.0,
            radius: 0.5 * scene.species[s].diameter,
        });
    }
    Ok(disks)
}

impl<const PX: bool, const PZ: bool, Q: EventQueue, const BF: bool> Engine<PX, PZ, Q, BF> {
    pub fn new(scene: &Scene, state: State, options: EngineOptions) -> Result<Self, SceneError> {
        scene.validate()?;
        if !(options.epoch.is_finite() && options.epoch > 0.0) {
            return Err(SceneError::OutOfRange {
                key: "epoch".into(),
                value: options.epoch,
                allowed: "a finite time > 0".into(),
            });
        }
        check_state_fits(scene, &state)?;
        let n = scene.n();
        let (floor, z0) = floor_model(scene, state.phase);
        let cells = cell_grid::<PX, PZ>(scene, &options, z0)?;
        let reach = -2.0 * z0 + 0.5 * scene.max_diameter();
        let floor_rows = if floor.is_some() {
            ((reach / cells.wz).floor() as usize + 1).min(cells.ncz)
        } else {
            0
        };
        let species_mass: Vec<f64> = scene.species.iter().map(|s| s.mass).collect();
        let disks = disks_of(scene, &state)?;
        let budget = options
            .max_events_per_epoch
            .unwrap_or(((1e7 + 1e4 * n as f64) * options.epoch).ceil() as u64);
        let mut engine = Engine {
            scene: scene.clone(),
            g: scene.gravity,
            lx: scene.lx,
            lz: scene.lz,
            floor,
            books: state.species.iter().map(|&s| Book::new(s)).collect(),
            recent: state
                .last_collision
                .iter()
                .map(|&t| Recent {
                    last_collision: t,
                    rapid: 0,
                })
                .collect(),
            disk_events: vec![0; n],
            species_ext: state.species.clone(),
            ext: (0..n as u32).collect(),
            int: (0..n as u32).collect(),
            disks,
            cell_rank: cells.curve_ranks(),
            cells,
            floor_rows,
            queue: Q::with_len(n),
            restitution: Restitution::new(scene),
            tc: scene.tc.unwrap_or(0.0),
            rng: state.rng.restore(),
            accounts: state.accounts.clone(),
            tally: EventTally::default(),
            pair_energy: options.energy_rows.map(PairEnergy::new),
            time: state.time,
            now: 0.0,
            lookahead: n >= options.prefetch_from,
            options,
            budget,
            epoch_events: 0,
            events: 0,
            max_overlap: 0.0,
            species_mass,
            snap: [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]],
        };
        engine.rebuild();
        if let Err(e) = engine.check_all_overlaps() {
            return Err(SceneError::Invalid(format!(
                "the initial state is not valid: {e}"
            )));
        }
        Ok(engine)
    }

    // ----- kinematics -------------------------------------------------------------------------

    #[inline(always)]
    fn mass(&self, i: usize) -> f64 {
        self.species_mass[self.books[i].species as usize]
    }

    /// Position and velocity of disk `i` at local time `t`.
    #[inline(always)]
    fn at(&self, i: usize, t: f64) -> (f64, f64, f64, f64) {
        let d = &self.disks[i];
        let dt = t - d.t;
        (
            d.x + d.vx * dt,
            d.z + d.vz * dt - 0.5 * self.g * dt * dt,
            d.vx,
            d.vz - self.g * dt,
        )
    }

    /// Moves disk `i`'s reference point to the clock.
    #[inline(always)]
    fn bring_to_now(&mut self, i: usize) {
        let (x, z, vx, vz) = self.at(i, self.now);
        let d = &mut self.disks[i];
        d.x = x;
        d.z = z;
        d.vx = vx;
        d.vz = vz;
        d.t = self.now;
    }

    #[inline(always)]
    fn floor_height(&self, t: f64) -> f64 {
        match &self.floor {
            Some(FloorModel::Vibrating(b)) => b.height(t),
            _ => 0.0,
        }
    }

    /// The disks now, in the state's order.
    fn fill_snapshot(&mut self) {
        for e in 0..self.disks.len() {
            let (mut x, mut z, vx, vz) = self.at(self.int[e] as usize, self.now);
            if PX {
                x = x.rem_euclid(self.lx);
            }
            if PZ {
                z = z.rem_euclid(self.lz);
            }
            self.snap[0][e] = x;
            self.snap[1][e] = z;
            self.snap[2][e] = vx;
            self.snap[3][e] = vz;
        }
    }
}

impl<const PX: bool, const PZ: bool, Q: EventQueue, const BF: bool> Dynamics
    for Engine<PX, PZ, Q, BF>
{
    fn advance_to(
        &mut self,
        t_target: f64,
        observer: &mut dyn Observer,
    ) -> Result<(), EngineError> {
        loop {
            let epoch_end = self.time + self.options.epoch;
            let sample = observer.next_sample();
            // Never run backwards: a target or a sample in the past is taken now.
            let stop = t_target
                .min(epoch_end)
                .min(sample)
                .max(self.time + self.now);
            self.run_events(stop - self.time)?;
            self.now = stop - self.time;
            if let Some(p) = &mut self.pair_energy {
                if sample <= stop || stop >= epoch_end {
                    observer.pair_energy(p);
                    p.clear();
                }
            }
            if sample <= stop {
                self.fill_snapshot();
                let floor_z = self.floor_height(self.now);
                let [x, z, vx, vz] = &self.snap;
                let snapshot = Snapshot {
                    time: stop,
                    x,
                    z,
                    vx,
                    vz,
                    species: &self.species_ext,
                    masses: &self.species_mass,
                    floor_z,
                    accounts: &self.accounts,
                    events: self.events,
                };
                observer.sample(&snapshot);
            }
            if stop >= epoch_end {
                self.start_epoch_at(self.options.epoch)?;
            }
            if stop >= t_target {
                return Ok(());
            }
        }
    }

    fn time(&self) -> f64 {
        self.time + self.now
    }

    fn at_epoch_boundary(&self) -> bool {
        self.now == 0.0
    }

    fn state(&self) -> State {
        let n = self.disks.len();
        let (mut x, mut z, mut vx, mut vz) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for e in 0..n {
            let (mut xi, mut zi, vxi, vzi) = self.at(self.int[e] as usize, self.now);
            if PX {
                xi = xi.rem_euclid(self.lx);
            }
            if PZ {
                zi = zi.rem_euclid(self.lz);
            }
            x.push(xi);
            z.push(zi);
            vx.push(vxi);
            vz.push(vzi);
        }
        let phase = match &self.floor {
            Some(FloorModel::Vibrating(b)) => (b.phase + b.omega * self.now).rem_euclid(TAU),
            _ => 0.0,
        };
        State {
            time: self.time + self.now,
            phase,
            x,
            z,
            vx,
            vz,
            species: self.species_ext.clone(),
            last_collision: self
                .int
                .iter()
                .map(|&i| self.recent[i as usize].last_collision - self.now)
                .collect(),
            rng: RngState::capture(&self.rng),
            accounts: self.accounts.clone(),
        }
    }

    fn accounts(&self) -> &Accounts {
        &self.accounts
    }

    fn tally(&self) -> &EventTally {
        &self.tally
    }

    fn energies(&self) -> Energies {
        let (mut kinetic, mut potential) = (0.0, 0.0);
        for &i in &self.int {
            let i = i as usize;
            let (_, z, vx, vz) = self.at(i, self.now);
            kinetic += 0.5 * self.mass(i) * (vx * vx + vz * vz);
            potential += self.mass(i) * self.g * z;
        }
        Energies { kinetic, potential }
    }

    fn max_overlap(&self) -> f64 {
        self.max_overlap
    }

    fn events(&self) -> u64 {
        self.events
    }

    fn continue_event_count(&mut self, n: u64) {
        self.events = n;
    }

    fn scene(&self) -> &Scene {
        &self.scene
    }
}
