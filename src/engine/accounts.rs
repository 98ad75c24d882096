//! Running totals the event loop keeps: energy exchanged with the base and lost in collisions,
//! impulses on the floor and lid, the collision virial, and event counts per kind; and the
//! pressure and impulse rates computed from them.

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

/// What the event loop did, by kind, since the engine was built: diagnostics of its cost, not
/// part of the state (a resumed engine starts them at zero) and never read by the physics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct EventTally {
    /// Pair contacts carried out (including touching-and-separating ones).
    pub pair: u64,
    /// Pair events popped after the partner's velocity had changed: predicted again.
    pub stale: u64,
    /// Contacts with the floor.
    pub floor: u64,
    /// Floor searches cut short near a tangency and resumed (`Kind::Recheck`).
    pub recheck: u64,
    pub wall: u64,
    pub lid: u64,
    /// Cell crossings.
    pub crossing: u64,
    /// Disks predicted at epoch boundaries (one per disk per epoch; not events of the queue).
    pub rebuild_predictions: u64,
    /// Searches for a floor contact of a vibrating base (`VibratingBase::predict_disk_base`) ...
    pub floor_searches: u64,
    /// ... and the steps they took (safe-advance steps and jumps over the band's top).
    pub floor_steps: u64,
}

impl EventTally {
    /// Every event popped from the queue.
    pub fn events(&self) -> u64 {
        self.pair + self.stale + self.floor + self.recheck + self.wall + self.lid + self.crossing
    }

    /// The counts since `earlier`, a tally of the same engine taken before.
    pub fn since(&self, earlier: &EventTally) -> EventTally {
        EventTally {
            pair: self.pair - earlier.pair,
            stale: self.stale - earlier.stale,
            floor: self.floor - earlier.floor,
            recheck: self.recheck - earlier.recheck,
            wall: self.wall - earlier.wall,
            lid: self.lid - earlier.lid,
            crossing: self.crossing - earlier.crossing,
            rebuild_predictions: self.rebuild_predictions - earlier.rebuild_predictions,
            floor_searches: self.floor_searches - earlier.floor_searches,
            floor_steps: self.floor_steps - earlier.floor_steps,
        }
    }
}

/// The pressure of hard disks in two dimensions by the virial theorem,
/// P A = K + W / (2 t): `kinetic` the kinetic energy K = N T (constant, for elastic disks), `virial`
/// the sum W of sigma_ij |J| over the pair collisions of a span `duration` of time, `area` the
/// box's. P A / (N T) is the compressibility factor Z = 1 + W / (2 K t).
pub fn virial_pressure(kinetic: f64, virial: f64, duration: f64, area: f64) -> f64 {
    (kinetic + virial / (2.0 * duration)) / area
}

/// Impulse per unit of time that a boundary gave to the disks over a span of time (the floor's
/// or lid's load, averaged).
pub fn impulse_rate(impulse: f64, duration: f64) -> f64 {
    impulse / duration
}
