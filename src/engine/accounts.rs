//! Running totals the event loop keeps: energy exchanged with the base and lost in collisions,
//! impulses on the floor and lid, the collision virial, and event counts per kind.

use serde::{Deserialize, Serialize};

/// Cumulative since the state was created (they travel with the state across resume).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Accounts {
    /// Kinetic energy given to the disks by the floor (net; negative for a lossy floor).
    pub injected: f64,
    /// Kinetic energy lost in inelastic pair collisions.
    pub dissipated: f64,
    /// Sum over pair collisions of sigma_ij * |J| (J the impulse): the collision virial.
    pub virial: f64,
    /// Total upward impulse the floor gave to the disks.
    pub floor_impulse: f64,
    /// Total downward impulse (as a positive number) the lid gave to the disks.
    pub lid_impulse: f64,
    pub pair_collisions: u64,
    pub floor_collisions: u64,
    pub wall_collisions: u64,
    pub lid_collisions: u64,
    pub cell_crossings: u64,
    /// Events popped from the queue that had been invalidated by an earlier collision.
    pub stale_events: u64,
    /// Pair collisions made elastic by the TC cut-off.
    pub tc_elastic: u64,
}

impl Accounts {
    /// All collisions of every kind.
    pub fn collisions(&self) -> u64 {
        self.pair_collisions + self.floor_collisions + self.wall_collisions + self.lid_collisions
    }

    /// Every event the loop processed (collisions, crossings and stale events).
    pub fn events(&self) -> u64 {
        self.collisions() + self.cell_crossings + self.stale_events
    }
}
