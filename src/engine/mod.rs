//! The event-driven engine: exact free flights, pair and boundary events, cell lists, the queue.
//!
//! Invariant: nothing in `engine/` does I/O or knows of files, SQLite or the command line.

mod accounts;
mod error;
mod observer;
mod scene;

pub use accounts::Accounts;
pub use error::{EngineError, SceneError, StateError};
pub use observer::{NoObserver, Observer, Snapshot};
pub use scene::{Floor, Lateral, RestitutionLaw, Scene, Species, Vertical};
