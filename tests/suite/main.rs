//! The integration tests, as modules of one test binary: every extra binary in tests/ would link
//! the whole crate again. Add a module here, not a file beside this one.

mod db;
mod engine;
mod ensemble;
mod extreme;
mod figures;
mod input;
mod observables;
mod orchestrate;
mod paper_scenes;
mod plan;
mod plot;
mod readme;
mod refine;
mod reproduce;
mod slurm;
mod theory;
mod validate;

/// The `sweep` binary under test, without the caller's `RUST_LOG` (so its stderr is the
/// default one the tests read).
pub fn sweep() -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_sweep"));
    c.env_remove("RUST_LOG");
    c
}
