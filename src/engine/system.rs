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

use std::f64::consts::TAU;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::accounts::Accounts;
use super::base::{BaseContact, VibratingBase};
use super::cells::{CellGrid, NONE};
use super::error::{EngineError, SceneError};
use super::flight::{fall_delay, rise_delay, time_to_fall, time_to_rise};
use super::init::gaussian_pair;
use super::observer::{Observer, Snapshot};
use super::predict::{contact_delay, predict_disk_disk};
use super::prefetch::prefetch;
use super::queue::{EventQueue, TournamentTree};
use super::restitution::Restitution;
use super::scene::{Floor, Lateral, Scene, Vertical};
use super::select::{pick, pick_u32, pick_usize};
use super::state::{RngState, State};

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
    // NOTE: measured (README, Speed): branch-free is faster at N = 1e4 and 1e5, where the disks'
    // records sit in the caches, and slower at 3e5 and 1e6, where each neighbour is a miss to
    // memory; the branches let the processor start loading the next neighbour early.
    pub branch_free_below: usize,
    /// From this many disks on, the event loop loads the next event's disk, its surroundings and
    /// its queue path while it processes the current event (`prefetch_records`). Only when and
    /// where memory is read changes, never a value.
    // NOTE: measured (README, Speed): finding the runner-up costs a walk of the queue per event,
    // which made N = 1e4 about 1.3x slower and 3e4 a few per cent; 1e5 gained 1.1-1.3x, 3e5
    // 1.2-1.3x and 1e6 1.3-1.4x.
    pub prefetch_from: usize,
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

/// What a disk's next interaction is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    None,
    Pair,
    WallLeft,
    WallRight,
    Lid,
    Floor,
    /// The floor search stopped early near a tangency: predict again then.
    Recheck,
}

/// A disk's reference point on its flight.
#[derive(Clone, Copy, Debug)]
struct Disk {
    x: f64,
    z: f64,
    vx: f64,
    vz: f64,
    /// Local time at which (x, z, vx, vz) hold.
    t: f64,
    radius: f64,
}

/// A disk's next interaction and next crossing, as predicted (`Book` stores it flat).
#[derive(Clone, Copy, Debug)]
struct Schedule {
    t_int: f64,
    t_cross: f64,
    partner: u32,
    partner_count: u32,
    kind: Kind,
    /// 0: -x, 1: +x, 2: -z, 3: +z.
    cross_dir: u8,
}

/// What every event of a disk reads and writes besides its flight, in half a cache line: its
/// schedule (flat, so that it packs with the rest), its count of velocity changes and its
/// species. What only pair collisions need is in `Recent`.
// NOTE: 32 bytes, not the 64 of an earlier layout that held `Recent` and an event count too, so
// that at N = 1e4 the per-disk records come closer to fitting the 1 MB L2 cache.
#[derive(Clone, Copy, Debug)]
#[repr(align(32))]
struct Book {
    t_int: f64,
    t_cross: f64,
    partner: u32,
    partner_count: u32,
    /// Velocity changes of this disk in the epoch: a pair prediction against it is stale when
    /// the count has moved on.
    count: u32,
    kind: Kind,
    cross_dir: u8,
    species: u8,
}

impl Book {
    fn new(species: u8) -> Book {
        let mut book = Book {
            t_int: 0.0,
            t_cross: 0.0,
            partner: NONE,
            partner_count: 0,
            count: 0,
            kind: Kind::None,
            cross_dir: 0,
            species,
        };
        book.set_sched(UNSCHEDULED);
        book
    }

    #[inline(always)]
    fn sched(&self) -> Schedule {
        Schedule {
            t_int: self.t_int,
            t_cross: self.t_cross,
            partner: self.partner,
            partner_count: self.partner_count,
            kind: self.kind,
            cross_dir: self.cross_dir,
        }
    }

    #[inline(always)]
    fn set_sched(&mut self, s: Schedule) {
        self.t_int = s.t_int;
        self.t_cross = s.t_cross;
        self.partner = s.partner;
        self.partner_count = s.partner_count;
        self.kind = s.kind;
        self.cross_dir = s.cross_dir;
    }
}

/// A disk's recent pair collisions: read and written at its pair collisions only.
#[derive(Clone, Copy, Debug)]
struct Recent {
    /// Time of the disk's last pair collision (relative to the epoch; may be negative).
    last_collision: f64,
    /// Consecutive pair collisions within `collapse_window` of each other.
    rapid: u32,
}

const UNSCHEDULED: Schedule = Schedule {
    t_int: f64::INFINITY,
    t_cross: f64::INFINITY,
    partner: NONE,
    partner_count: 0,
    kind: Kind::None,
    cross_dir: 0,
};

#[derive(Clone, Debug)]
enum FloorModel {
    Vibrating(VibratingBase),
    Thermal { temperature: f64 },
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
        let (floor, z0) = match &scene.vertical {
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
                    phase: state.phase,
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
        };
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
        let reach = -2.0 * z0 + 0.5 * dmax;
        let floor_rows = if floor.is_some() {
            ((reach / cells.wz).floor() as usize + 1).min(cells.ncz)
        } else {
            0
        };
        let species_mass: Vec<f64> = scene.species.iter().map(|s| s.mass).collect();
        let mut disks = Vec::with_capacity(n);
        for i in 0..n {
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

    // ----- prediction -------------------------------------------------------------------------

    /// The separation and relative velocity of disk `i` (at (x, z, vx, vz) now) from disk `j`
    /// now, nearest periodic image, and their contact distance.
    #[inline(always)]
    fn relative(&self, i: usize, j: u32, p: (f64, f64, f64, f64)) -> [f64; 5] {
        let (x, z, vx, vz) = p;
        let d = &self.disks[j as usize];
        let dt = self.now - d.t;
        let mut dx = x - (d.x + d.vx * dt);
        let mut dz = z - (d.z + d.vz * dt - 0.5 * self.g * dt * dt);
        let dvz = vz - (d.vz - self.g * dt);
        if PX {
            dx = nearest_image(dx, self.lx);
        }
        if PZ {
            dz = nearest_image(dz, self.lz);
        }
        [dx, dz, vx - d.vx, dvz, self.disks[i].radius + d.radius]
    }

    /// Keeps in `best` the earlier of itself and the contact of disk `i` (at `p` now) with disk
    /// `j`. The strict comparison keeps the first of equal times.
    #[inline(always)]
    fn consider(&self, i: usize, j: u32, p: (f64, f64, f64, f64), best: &mut (f64, u32)) {
        let [dx, dz, dvx, dvz, sigma] = self.relative(i, j, p);
        let t = self.now + contact_delay(dx, dz, dvx, dvz, sigma);
        // As a branch, this comparison is mispredicted about half the time.
        let better = t < best.0;
        *best = (pick(better, t, best.0), pick_u32(better, j, best.1));
    }

    /// Earliest contact of disk `i` with the disks in `cells`: `gather_cells`, or for large N
    /// `walk_cells` (see `EngineOptions::branch_free_below`).
    #[inline(always)]
    fn scan_cells<const K: usize>(
        &self,
        i: usize,
        cells: [usize; K],
        p: (f64, f64, f64, f64),
        best: &mut (f64, u32),
    ) {
        if BF {
            self.gather_cells(i, cells, p, best)
        } else {
            self.walk_cells(i, cells, p, best)
        }
    }

    /// `gather_cells` with branches: each cell's list followed, and only approaching pairs
    /// solved. The same contacts; of equal times the first in cell order wins.
    #[inline(always)]
    fn walk_cells<const K: usize>(
        &self,
        i: usize,
        cells: [usize; K],
        p: (f64, f64, f64, f64),
        best: &mut (f64, u32),
    ) {
        for c in cells {
            let mut j = self.cells.first(c);
            while j != NONE {
                if j as usize != i {
                    let [dx, dz, dvx, dvz, sigma] = self.relative(i, j, p);
                    if let Some(tau) = predict_disk_disk(dx, dz, dvx, dvz, sigma) {
                        let t = self.now + tau;
                        if t < best.0 {
                            *best = (t, j);
                        }
                    }
                }
                j = self.cells.next_in_cell(j);
            }
        }
    }

    /// Earliest contact of disk `i` with the disks in `cells`. The first disk of every cell is
    /// gathered without a branch (cells hold about 0.4 disks at area fraction 0.3, so whether a
    /// cell is empty is a coin toss to the branch predictor), the rarer further ones by a loop.
    /// Candidates are considered heads first, then the rest cell by cell; of equal times the
    /// first considered wins.
    #[inline(always)]
    fn gather_cells<const K: usize>(
        &self,
        i: usize,
        cells: [usize; K],
        p: (f64, f64, f64, f64),
        best: &mut (f64, u32),
    ) {
        let mut heads = [NONE; K];
        let mut second = [NONE; K];
        let mut n = 0;
        let me = i as u32;
        for k in 0..K {
            let h = self.cells.first(cells[k]);
            heads[n] = h;
            n += ((h != NONE) & (h != me)) as usize;
            second[k] = self.cells.next_or_none(h);
        }
        for &j in &heads[..n] {
            self.consider(i, j, p, best);
        }
        for &h in &second {
            let mut j = h;
            while j != NONE {
                if j != me {
                    self.consider(i, j, p, best);
                }
                j = self.cells.next_in_cell(j);
            }
        }
    }

    /// Next crossing of disk `i` out of its cell: (time, direction). No crossing towards a wall
    /// (the wall's event takes over there). Every way out is computed and the earliest chosen
    /// without branches: the signs of a disk's velocity are coin tosses to the branch predictor.
    #[inline]
    fn predict_crossing(&self, i: usize, p: (f64, f64, f64, f64)) -> (f64, u8) {
        let (x, z, vx, vz) = p;
        let c = &self.cells;
        let (cx, cz) = c.of(i);
        let x_lo = c.x0 + cx as f64 * c.wx;
        let z_lo = c.z0 + cz as f64 * c.wz;
        let right = (vx > 0.0) & (PX || cx + 1 < c.ncx);
        let left = (vx < 0.0) & (PX || cx > 0);
        let t_right = ((x_lo + c.wx - x) / vx).max(0.0);
        let t_left = ((x - x_lo) / -vx).max(0.0);
        let tx = pick(right, t_right, pick(left, t_left, f64::INFINITY));
        let up = pick(
            PZ || cz + 1 < c.ncz,
            rise_delay(z_lo + c.wz - z, vz, self.g),
            f64::INFINITY,
        );
        let down = pick(
            PZ || cz > 0,
            fall_delay(z - z_lo, vz, self.g),
            f64::INFINITY,
        );
        // Up if the disk reaches the cell's top, else down (if it can come down).
        let rises = up < f64::INFINITY;
        let tz = pick(rises, up, down);
        let vertical = tz < tx;
        let dir = pick_u32(vertical, pick_u32(rises, 3, 2), right as u32);
        (self.now + pick(vertical, tz, tx), dir as u8)
    }

    /// Walls and lid reachable from disk `i`'s cell, earlier than `best`.
    #[inline]
    fn predict_walls(&self, i: usize, p: (f64, f64, f64, f64), best: &mut (f64, Kind)) {
        let (x, z, vx, vz) = p;
        let a = self.disks[i].radius;
        let (cx, cz) = self.cells.of(i);
        if !PX {
            if cx == 0 && vx < 0.0 {
                let t = self.now + ((x - a) / -vx).max(0.0);
                if t < best.0 {
                    *best = (t, Kind::WallLeft);
                }
            }
            if cx + 1 == self.cells.ncx && vx > 0.0 {
                let t = self.now + ((self.lx - a - x) / vx).max(0.0);
                if t < best.0 {
                    *best = (t, Kind::WallRight);
                }
            }
        }
        if !PZ && cz + 1 == self.cells.ncz {
            if let Some(tau) = time_to_rise(self.lz - a - z, vz, self.g) {
                let t = self.now + tau;
                if t < best.0 {
                    *best = (t, Kind::Lid);
                }
            }
        }
    }

    /// The floor contact of disk `i`, searched up to `horizon`, if its cell is near the floor.
    #[inline]
    fn predict_floor(
        &self,
        i: usize,
        p: (f64, f64, f64, f64),
        horizon: f64,
        best: &mut (f64, Kind),
    ) {
        let cz = self.cells.row_of(i);
        if cz >= self.floor_rows {
            return;
        }
        let a = self.disks[i].radius;
        let (_, z, _, vz) = p;
        match &self.floor {
            Some(FloorModel::Vibrating(b)) => {
                match b.predict_disk_base(z, vz, a, self.g, self.now, horizon) {
                    BaseContact::At(t) => *best = (t, Kind::Floor),
                    BaseContact::Recheck(t) => *best = (t, Kind::Recheck),
                    BaseContact::None => {}
                }
            }
            Some(FloorModel::Thermal { .. }) => {
                if let Some(tau) = time_to_fall(z - a, vz, self.g) {
                    let t = self.now + tau;
                    if t < horizon {
                        *best = (t, Kind::Floor);
                    }
                }
            }
            None => {}
        }
    }

    /// Predicts everything for disk `i` from scratch and schedules it.
    fn predict(&mut self, i: usize) {
        let p = self.at(i, self.now);
        let (cx, cz) = self.cells.of(i);
        let mut pair = (f64::INFINITY, NONE);
        let ncx = self.cells.ncx;
        if cx > 0 && cx + 1 < ncx && cz > 0 && cz + 1 < self.cells.ncz {
            // NOTE: interior cells (most of them) index their neighbours directly, without the
            // wrap and wall tests of the general path.
            let b = self.cells.index(cx - 1, cz - 1);
            let (m, t) = (b + ncx, b + 2 * ncx);
            let around = [b, b + 1, b + 2, m, m + 1, m + 2, t, t + 1, t + 2];
            self.scan_cells(i, around, p, &mut pair);
        } else {
            // At the edges: wrapped neighbours, and the empty cell beyond a wall.
            let mut around = [self.cells.empty_cell(); 9];
            for (k, dz) in (-1..=1isize).enumerate() {
                let Some(row) = self.cells.row(cz, dz) else {
                    continue;
                };
                for (l, dx) in (-1..=1isize).enumerate() {
                    if let Some(col) = self.cells.column(cx, dx) {
                        around[3 * k + l] = self.cells.index(col, row);
                    }
                }
            }
            self.scan_cells(i, around, p, &mut pair);
        }
        // The scan only ever stores a partner with a finite time: no partner, infinite time.
        let mut best = (
            pair.0,
            if pair.1 != NONE {
                Kind::Pair
            } else {
                Kind::None
            },
        );
        self.predict_walls(i, p, &mut best);
        let (t_cross, dir) = self.predict_crossing(i, p);
        self.predict_floor(i, p, best.0.min(t_cross), &mut best);
        let partner = if best.1 == Kind::Pair { pair.1 } else { NONE };
        self.schedule(i, best.0, best.1, partner, t_cross, dir);
    }

    #[inline(always)]
    fn schedule(
        &mut self,
        i: usize,
        t_int: f64,
        kind: Kind,
        partner: u32,
        t_cross: f64,
        cross_dir: u8,
    ) {
        let partner_count = if partner != NONE {
            self.books[partner as usize].count
        } else {
            0
        };
        self.books[i].set_sched(Schedule {
            t_int,
            t_cross,
            partner,
            partner_count,
            kind,
            cross_dir,
        });
        self.queue.set(i, t_int.min(t_cross));
    }

    // ----- events -----------------------------------------------------------------------------

    /// Processes events strictly before relative time `stop`.
    // `!(t < stop)` also stops on a NaN time, which `t >= stop` would not.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    fn run_events(&mut self, stop: f64) -> Result<(), EngineError> {
        loop {
            let (i, t) = self.queue.min();
            if !(t < stop) {
                return Ok(());
            }
            self.now = t;
            self.events += 1;
            self.epoch_events += 1;
            if self.epoch_events > self.budget / 2 {
                self.disk_events[i] += 1;
            }
            if self.epoch_events > self.budget {
                return Err(self.runaway());
            }
            // The next event's disk is loaded while this one is processed: most often it is
            // the runner-up of the queue.
            let ahead = if self.lookahead {
                let r = self.queue.runner_up();
                self.prefetch_records(r);
                r
            } else {
                0
            };
            self.process(i)?;
            if self.lookahead {
                self.prefetch_surroundings(ahead);
            }
        }
    }

    /// Starts loading disk `i`'s own records.
    #[inline(always)]
    fn prefetch_records(&self, i: usize) {
        prefetch(&self.books[i]);
        prefetch(&self.disks[i]);
        self.cells.prefetch_link(i);
        self.queue.prefetch(i);
    }

    /// Starts loading what disk `i`'s next event will read beyond its own records: the heads of
    /// the cells around it, and a partner's records. Reads `i`'s records, which
    /// `prefetch_records` asked for one event earlier.
    #[inline(always)]
    fn prefetch_surroundings(&self, i: usize) {
        self.cells.prefetch_around(i);
        let b = &self.books[i];
        if b.t_int < b.t_cross && b.partner != NONE {
            self.prefetch_records(b.partner as usize);
            prefetch(&self.recent[i]);
            prefetch(&self.recent[b.partner as usize]);
        }
    }

    /// Processes the event at the head of the queue, disk `i`'s, at the clock.
    #[inline(always)]
    fn process(&mut self, i: usize) -> Result<(), EngineError> {
        let s = self.books[i].sched();
        if s.t_cross <= s.t_int {
            self.cross(i, s.cross_dir);
            return Ok(());
        }
        match s.kind {
            Kind::Pair => {
                let j = s.partner as usize;
                if self.books[j].count != s.partner_count {
                    self.accounts.stale_events += 1;
                    self.predict(i);
                } else {
                    self.collide_pair(i, j)?;
                    self.predict(i);
                    self.predict(j);
                    if self.options.check {
                        self.check_disk(i)?;
                        self.check_disk(j)?;
                    }
                }
            }
            Kind::Recheck => self.predict(i),
            Kind::None => {
                unreachable!("a disk with no event is never at the head of the queue")
            }
            wall => {
                self.collide_boundary(i, wall)?;
                self.predict(i);
                if self.options.check {
                    self.check_disk(i)?;
                }
            }
        }
        Ok(())
    }

    fn cross(&mut self, i: usize, dir: u8) {
        self.accounts.cell_crossings += 1;
        let (cx, cz) = self.cells.of(i);
        // A table, not a match: the direction is a coin toss to the branch predictor.
        const STEP: [(isize, isize); 4] = [(-1, 0), (1, 0), (0, -1), (0, 1)];
        let (dx, dz) = STEP[dir as usize & 3];
        let (ncx, ncz) = (self.cells.ncx, self.cells.ncz);
        let ncxi = cx as isize + dx;
        let nczi = cz as isize + dz;
        // Wrapping through a periodic boundary shifts the disk's reference point by a period.
        if PX && ncxi < 0 {
            self.disks[i].x += self.lx;
        } else if PX && ncxi >= ncx as isize {
            self.disks[i].x -= self.lx;
        }
        if PZ && nczi < 0 {
            self.disks[i].z += self.lz;
        } else if PZ && nczi >= ncz as isize {
            self.disks[i].z -= self.lz;
        }
        let wrap = |k: isize, n: usize| {
            if k < 0 {
                n - 1
            } else if k as usize >= n {
                0
            } else {
                k as usize
            }
        };
        let ncx_new = wrap(ncxi, ncx);
        let ncz_new = wrap(nczi, ncz);
        self.cells.remove(i);
        self.cells.insert(i, ncx_new, ncz_new);
        let p = self.at(i, self.now);
        let (t_cross, cross_dir) = self.predict_crossing(i, p);
        // The cells that just became adjacent: one row or column further in the direction of motion.
        let mut pair = (f64::INFINITY, NONE);
        let (fx, fz) = (ncx_new as isize + 2 * dx, ncz_new as isize + 2 * dz);
        let interior = fx >= 1 && fz >= 1 && (fx as usize) + 1 < ncx && (fz as usize) + 1 < ncz;
        if interior {
            // The three new cells are a row or column of the interior: index them directly.
            let (ax, az) = (
                (ncx_new as isize + dx) as usize,
                (ncz_new as isize + dz) as usize,
            );
            // A column (moving sideways) or a row, centred on (ax, az).
            let step = pick_usize(dx != 0, ncx, 1);
            let first = self.cells.index(ax, az) - step;
            self.scan_cells(i, [first, first + step, first + 2 * step], p, &mut pair);
        } else {
            let mut fresh = [self.cells.empty_cell(); 3];
            for (slot, k) in fresh.iter_mut().zip(-1..=1isize) {
                let cell = if dx != 0 {
                    self.cells
                        .column(ncx_new, dx)
                        .zip(self.cells.row(ncz_new, k))
                } else {
                    self.cells
                        .column(ncx_new, k)
                        .zip(self.cells.row(ncz_new, dz))
                };
                if let Some((col, row)) = cell {
                    *slot = self.cells.index(col, row);
                }
            }
            self.scan_cells(i, fresh, p, &mut pair);
        }
        let s = self.books[i].sched();
        let mut best = (s.t_int, s.kind);
        let mut fresh_pair = NONE;
        if pair.0 < best.0 {
            best = (pair.0, Kind::Pair);
            fresh_pair = pair.1;
        }
        let before = best.0;
        self.predict_walls(i, p, &mut best);
        self.predict_floor(i, p, best.0.min(t_cross), &mut best);
        if best.0 == s.t_int && best.1 == s.kind && fresh_pair == NONE {
            // The old interaction stands, with the partner counter it was predicted against.
            self.books[i].set_sched(Schedule {
                t_cross,
                cross_dir,
                ..s
            });
            self.queue.set(i, s.t_int.min(t_cross));
        } else {
            let partner = if best.0 == before && best.1 == Kind::Pair {
                fresh_pair
            } else {
                NONE
            };
            self.schedule(i, best.0, best.1, partner, t_cross, cross_dir);
        }
    }

    fn collide_pair(&mut self, i: usize, j: usize) -> Result<(), EngineError> {
        self.bring_to_now(i);
        self.bring_to_now(j);
        let (di, dj) = (self.disks[i], self.disks[j]);
        let mut dx = di.x - dj.x;
        let mut dz = di.z - dj.z;
        if PX {
            dx = nearest_image(dx, self.lx);
        }
        if PZ {
            dz = nearest_image(dz, self.lz);
        }
        let r2 = dx * dx + dz * dz;
        let dist = r2.sqrt();
        // b = V_n |d|: the normal is never normalised (see the impulse below).
        let b = (di.vx - dj.vx) * dx + (di.vz - dj.vz) * dz;
        let vn = b / dist;
        let now = self.now;
        for k in [i, j] {
            let recent = &mut self.recent[k];
            if now - recent.last_collision < self.options.collapse_window {
                recent.rapid += 1;
                if recent.rapid > self.options.collapse_count {
                    return Err(EngineError::InelasticCollapse {
                        disks: vec![self.ext[i] as usize, self.ext[j] as usize],
                        count: recent.rapid as u64,
                        window: self.options.collapse_window,
                        time: self.time + now,
                    });
                }
            } else {
                recent.rapid = 0;
            }
        }
        let elastic_by_tc = self.tc > 0.0
            && (now - self.recent[i].last_collision < self.tc
                || now - self.recent[j].last_collision < self.tc);
        for k in [i, j] {
            self.recent[k].last_collision = now;
            let book = &mut self.books[k];
            book.count = book.count.wrapping_add(1);
        }
        self.accounts.pair_collisions += 1;
        if vn >= 0.0 {
            // Touching and already separating (round-off at a grazing contact): nothing to do.
            return Ok(());
        }
        let alpha = if elastic_by_tc {
            self.accounts.tc_elastic += 1;
            1.0
        } else {
            self.restitution
                .alpha(self.books[i].species, self.books[j].species, vn)
        };
        let (mi, mj) = (self.mass(i), self.mass(j));
        let mu = mi * mj / (mi + mj);
        let impulse = -(1.0 + alpha) * mu * vn;
        // NOTE: the impulse is applied along d / |d|^2 rather than a rounded unit normal: the
        // rounding of d / |d| made the elastic energy drift upwards by ~1.5e-19 per collision
        // (docs/VALIDATION.md); the projection b d / |d|^2 has no such bias.
        let k = -(1.0 + alpha) * mu * b / r2;
        let (ki, kj) = (k / mi, k / mj);
        let a = &mut self.disks[i];
        a.vx += ki * dx;
        a.vz += ki * dz;
        let d = &mut self.disks[j];
        d.vx -= kj * dx;
        d.vz -= kj * dz;
        self.accounts.dissipated += 0.5 * mu * vn * vn * (1.0 - alpha * alpha);
        self.accounts.virial += dist * impulse;
        let (a, d) = (self.disks[i], self.disks[j]);
        if !(a.vx.is_finite() && a.vz.is_finite() && d.vx.is_finite() && d.vz.is_finite()) {
            return Err(EngineError::NonFinite {
                site: "pair collision",
                disk: self.ext[i] as usize,
                time: self.time + now,
            });
        }
        Ok(())
    }

    fn collide_boundary(&mut self, i: usize, kind: Kind) -> Result<(), EngineError> {
        self.bring_to_now(i);
        self.books[i].count = self.books[i].count.wrapping_add(1);
        let m = self.mass(i);
        let now = self.now;
        match kind {
            Kind::WallLeft | Kind::WallRight => {
                self.disks[i].vx = -self.disks[i].vx;
                self.accounts.wall_collisions += 1;
            }
            Kind::Lid => {
                let vz = self.disks[i].vz;
                self.disks[i].vz = -vz;
                self.accounts.lid_impulse += 2.0 * m * vz.abs();
                self.accounts.lid_collisions += 1;
            }
            Kind::Floor => {
                let (vx, vz) = (self.disks[i].vx, self.disks[i].vz);
                let (vx_new, vz_new) = match &self.floor {
                    Some(FloorModel::Vibrating(b)) => {
                        (vx, b.collide(now, vz, self.disks[i].radius, self.g))
                    }
                    Some(FloorModel::Thermal { temperature }) => {
                        // Re-emission from the flux-weighted Maxwellian: vz is Rayleigh distributed.
                        let sd = (temperature / m).sqrt();
                        let u: f64 = 1.0 - self.rng.gen::<f64>();
                        let vz_new = sd * (-2.0 * u.ln()).sqrt();
                        let (gx, _) = gaussian_pair(&mut self.rng);
                        (sd * gx, vz_new)
                    }
                    None => unreachable!("no floor events without a floor"),
                };
                self.disks[i].vx = vx_new;
                self.disks[i].vz = vz_new;
                self.accounts.injected +=
                    0.5 * m * (vx_new * vx_new + vz_new * vz_new - vx * vx - vz * vz);
                self.accounts.floor_impulse += m * (vz_new - vz);
                self.accounts.floor_collisions += 1;
                if !(vz_new.is_finite() && vx_new.is_finite()) {
                    return Err(EngineError::NonFinite {
                        site: "floor collision",
                        disk: self.ext[i] as usize,
                        time: self.time + now,
                    });
                }
            }
            _ => unreachable!(),
        }
        Ok(())
    }

    // ----- epochs -----------------------------------------------------------------------------

    /// Renumbers the disks cell by cell (cells along the Hilbert curve, `cell_rank`; by state
    /// index within a cell).
    fn renumber(&mut self) {
        let n = self.disks.len();
        let ncells = self.cells.ncx * self.cells.ncz;
        // A counting sort over the disks in the state's order: stable, so within a cell the
        // order is the state's, whatever the engine's numbering was before.
        let mut start = vec![0u32; ncells + 1];
        let cell_of: Vec<u32> = self
            .int
            .iter()
            .map(|&i| {
                let d = &self.disks[i as usize];
                let (cx, cz) = self.cells.locate(d.x, d.z);
                let c = self.cell_rank[self.cells.index(cx, cz)] as usize;
                start[c + 1] += 1;
                c as u32
            })
            .collect();
        for c in 0..ncells {
            start[c + 1] += start[c];
        }
        let mut order = vec![0u32; n];
        for (&c, &i) in cell_of.iter().zip(&self.int) {
            let slot = &mut start[c as usize];
            order[*slot as usize] = i;
            *slot += 1;
        }
        // The disk with new index k is the one with old index order[k].
        fn permute<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            *v = order.iter().map(|&o| v[o as usize]).collect();
        }
        permute(&mut self.disks, &order);
        permute(&mut self.ext, &order);
        permute(&mut self.books, &order);
        permute(&mut self.recent, &order);
        for (k, &e) in self.ext.iter().enumerate() {
            self.int[e as usize] = k as u32;
        }
    }

    /// Rebuilds the cell lists and the queue from the disks alone (index order throughout),
    /// after renumbering them.
    fn rebuild(&mut self) {
        self.renumber();
        self.cells.clear();
        for i in 0..self.disks.len() {
            let (x, z) = (self.disks[i].x, self.disks[i].z);
            let (cx, cz) = self.cells.locate(x, z);
            self.cells.insert(i, cx, cz);
        }
        for book in &mut self.books {
            book.set_sched(UNSCHEDULED);
            book.count = 0;
        }
        for recent in &mut self.recent {
            recent.rapid = 0;
        }
        self.disk_events.fill(0);
        self.epoch_events = 0;
        self.queue.clear();
        for i in 0..self.disks.len() {
            self.predict(i);
        }
    }

    /// Moves every disk to relative time `tau`, starts a new epoch there, and rebuilds.
    fn start_epoch_at(&mut self, tau: f64) -> Result<(), EngineError> {
        self.now = tau;
        for i in 0..self.disks.len() {
            self.bring_to_now(i);
            let d = &mut self.disks[i];
            d.t = 0.0;
            if PX {
                d.x = d.x.rem_euclid(self.lx);
            }
            if PZ {
                d.z = d.z.rem_euclid(self.lz);
            }
            if !(d.x.is_finite() && d.z.is_finite() && d.vx.is_finite() && d.vz.is_finite()) {
                return Err(EngineError::NonFinite {
                    site: "epoch boundary",
                    disk: self.ext[i] as usize,
                    time: self.time + tau,
                });
            }
            self.recent[i].last_collision -= tau;
        }
        if let Some(FloorModel::Vibrating(b)) = &mut self.floor {
            b.phase = (b.phase + b.omega * tau).rem_euclid(TAU);
        }
        self.time += tau;
        self.now = 0.0;
        self.rebuild();
        self.check_all_overlaps()
    }

    fn runaway(&self) -> EngineError {
        let mut idx: Vec<usize> = (0..self.disks.len()).collect();
        idx.sort_by_key(|&i| std::cmp::Reverse(self.disk_events[i]));
        idx.truncate(5);
        let idx = idx.into_iter().map(|i| self.ext[i] as usize).collect();
        EngineError::Runaway {
            events: self.epoch_events,
            budget: self.budget,
            time: self.time + self.now,
            disks: idx,
        }
    }

    // ----- checks -----------------------------------------------------------------------------

    /// Overlap of disk `i` with its neighbours and the boundaries, now; errors past tolerance.
    fn check_disk(&mut self, i: usize) -> Result<(), EngineError> {
        let (x, z, _, _) = self.at(i, self.now);
        let a = self.disks[i].radius;
        let mut worst = (0.0f64, String::new());
        let (cx, cz) = self.cells.of(i);
        for dzc in -1..=1isize {
            let Some(row) = self.cells.row(cz, dzc) else {
                continue;
            };
            for dxc in -1..=1isize {
                let Some(col) = self.cells.column(cx, dxc) else {
                    continue;
                };
                let mut j = self.cells.first(self.cells.index(col, row));
                while j != NONE {
                    let ju = j as usize;
                    if ju != i {
                        let (xj, zj, _, _) = self.at(ju, self.now);
                        let mut dx = x - xj;
                        let mut dz = z - zj;
                        if PX {
                            dx = nearest_image(dx, self.lx);
                        }
                        if PZ {
                            dz = nearest_image(dz, self.lz);
                        }
                        let o = a + self.disks[ju].radius - (dx * dx + dz * dz).sqrt();
                        if o > worst.0 {
                            worst = (o, format!("disks {} and {}", self.ext[i], self.ext[ju]));
                        }
                    }
                    j = self.cells.next_in_cell(j);
                }
            }
        }
        let ext_i = self.ext[i];
        let mut wall = |o: f64, what: &str| {
            if o > worst.0 {
                worst = (o, format!("disk {} and the {what}", ext_i));
            }
        };
        if !PX {
            wall(a - x, "left wall");
            wall(x + a - self.lx, "right wall");
        }
        if !PZ {
            wall(z + a - self.lz, "lid");
            wall(self.floor_height(self.now) + a - z, "floor");
        }
        self.max_overlap = self.max_overlap.max(worst.0);
        let tolerance = self.options.overlap_tol * self.scene.max_diameter();
        if worst.0 > tolerance {
            return Err(EngineError::Overlap {
                what: worst.1,
                overlap: worst.0,
                tolerance,
                time: self.time + self.now,
            });
        }
        Ok(())
    }

    fn check_all_overlaps(&mut self) -> Result<(), EngineError> {
        for i in 0..self.disks.len() {
            self.check_disk(i)?;
        }
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_disk_records_keep_their_sizes() {
        // README ("Cost per collision against N") counts the bytes per disk from these sizes; at
        // large N each record is a cache miss per event, and one that outgrows its cache line
        // costs a second one.
        assert_eq!(std::mem::size_of::<Disk>(), 48);
        assert_eq!(std::mem::size_of::<Book>(), 32);
        assert_eq!(std::mem::align_of::<Book>(), 32);
        assert_eq!(std::mem::size_of::<Recent>(), 16);
        assert_eq!(std::mem::size_of::<super::super::cells::Link>(), 16);
    }
}
