//! The one door through which measurements see a run: snapshots of all disks at a common instant.
//!
//! The engine never moves its stored disks to take a snapshot; it extrapolates them into a
//! separate buffer, so a run's trajectory is the same bits whether or not anything is measured.

use super::accounts::Accounts;
use super::pair_energy::PairEnergy;

/// All disks at one instant `time` (global simulated time).
pub struct Snapshot<'a> {
    pub time: f64,
    pub x: &'a [f64],
    pub z: &'a [f64],
    pub vx: &'a [f64],
    pub vz: &'a [f64],
    /// Species index (0 or 1) of each disk.
    pub species: &'a [u8],
    /// Mass of each species.
    pub masses: &'a [f64],
    /// Height of the floor at `time` (0 for a fixed or thermal floor, or a periodic box).
    pub floor_z: f64,
    /// Totals at `time`.
    pub accounts: &'a Accounts,
    /// Events processed since the start of the run (not of the state).
    pub events: u64,
}

/// Something that takes snapshots during a run.
pub trait Observer {
    /// Global time of the next snapshot wanted; `f64::INFINITY` when none.
    fn next_sample(&self) -> f64;
    /// Called with the disks at exactly `next_sample()`.
    fn sample(&mut self, snapshot: &Snapshot<'_>);
    /// With `EngineOptions::energy_rows`: the pair collisions' energy by rows since the last
    /// call, handed over just before each snapshot and at each epoch boundary (so a run resumed
    /// at a boundary hands over the same totals as the uninterrupted one).
    fn pair_energy(&mut self, _totals: &PairEnergy) {}
}

/// Measures nothing: the event loop compiled with it pays nothing for measurement.
pub struct NoObserver;

impl Observer for NoObserver {
    #[inline(always)]
    fn next_sample(&self) -> f64 {
        f64::INFINITY
    }
    #[inline(always)]
    fn sample(&mut self, _: &Snapshot<'_>) {}
}
