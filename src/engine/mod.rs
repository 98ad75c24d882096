//! The event-driven engine: exact free flights, pair and boundary events, cell lists, the queue.
//!
//! Invariant: nothing in `engine/` does I/O or knows of files, SQLite or the command line.

mod accounts;
pub mod base;
mod cells;
mod error;
pub mod flight;
mod hilbert;
mod init;
mod observer;
pub mod pair_energy;
pub mod predict;
mod prefetch;
pub mod queue;
mod restitution;
mod scene;
mod select;
mod state;
mod system;

pub use accounts::{impulse_rate, virial_pressure, Accounts, EventTally};
pub use error::{EngineError, SceneError, StateError};
pub use init::{gaussian_pair, initial_state};
pub use observer::{NoObserver, Observer, Snapshot};
pub use pair_energy::{EnergyRows, PairEnergy};
pub use restitution::Restitution;
pub use scene::{Floor, Lateral, RestitutionLaw, Scene, SceneBuilder, Species, Vertical};
pub use state::{RngState, State, STATE_VERSION};
pub use system::{
    auto_cell_width, build, build_with_queue, Dynamics, Energies, Engine, EngineOptions,
};
