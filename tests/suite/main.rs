//! The integration tests, as modules of one test binary: every extra binary in tests/ would link
//! the whole crate again. Add a module here, not a file beside this one.

mod amplitude;
mod claims;
mod coverage;
mod db;
mod energy_budget;
mod engine;
mod ensemble;
mod extreme;
mod faults;
mod figures;
mod files;
mod fuzz;
mod fuzz_files;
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
mod vfs;

/// `orchestrate::run_pending` on the database at `path`, opened as `sweep run` opens it (with
/// the run's busy timeout): the tests hold paths, the library takes an open database.
pub fn run_pending_at(
    path: &std::path::Path,
    runner: &dyn sweep::orchestrate::Runner,
    opts: &sweep::orchestrate::RunOptions,
    cancel: &std::sync::atomic::AtomicBool,
    monitor: &dyn sweep::orchestrate::Monitor,
) -> anyhow::Result<sweep::orchestrate::RunStats> {
    let mut db = sweep::db::Db::open_with(path, false, opts.busy_timeout)?;
    sweep::orchestrate::run_pending(&mut db, runner, opts, cancel, monitor)
}

/// The `sweep` binary under test, without the caller's `RUST_LOG` (so its stderr is the
/// default one the tests read).
pub fn sweep() -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_sweep"));
    c.env_remove("RUST_LOG");
    c
}

/// A small vibrated gas (N = 400 in a 40 x 40 box, F_r = 0.36) with runs of 100 time units:
/// real physics in a few seconds, for tests that need a scene whose onset lies in R = [0.5, 20].
pub const SMALL_VIBRATED_SCENE: &str = r#"
gravity = 1.0
[box]
lx = 40.0
lz = 40.0
[base]
amplitude = 0.5
omega = 30.0
[[species]]
count = 400
[restitution]
r11 = 0.9
[init]
temperature = 20.0
[run]
t_end = 100.0
epoch = 0.5
[observe]
window = [30.0, 100.0]
grid = [8, 8]
circulation = true
rolls = true
"#;
