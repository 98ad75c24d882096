//! `sweep worker`: runs one array task of a Slurm manifest on a compute node (never opens the
//! database).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use clap::Args;

use super::{EXIT_INTERRUPTED, EXIT_JOBS_FAILED};
use crate::orchestrate::EngineRunner;
use crate::slurm::{self, WorkerOptions};

/// Run one array task of a Slurm manifest (on the compute node).
///
/// The task reads a manifest written by `sweep export --slurm` (the sbatch script calls this on
/// the compute node). Results and final states go to the manifest's folder.
///
/// Exit codes: 0 the task's jobs are done, 1 error, 3 some jobs failed, 130 stopped by
/// SIGTERM/SIGINT (the running job's checkpoint is saved; run the task again to resume it).
#[derive(Args, Debug)]
pub struct WorkerArgs {
    /// The manifest (`DIR/manifest-NNN.json`).
    #[arg(long, value_name = "FILE")]
    pub manifest: PathBuf,
    /// The task number in the manifest (Slurm's `$SLURM_ARRAY_TASK_ID`).
    #[arg(long, value_name = "N")]
    pub task: usize,
    /// Wall-clock seconds between checkpoints [default: the manifest's].
    #[arg(long, value_name = "SECS", value_parser = super::args::seconds)]
    pub checkpoint_every: Option<f64>,
}

pub fn run(args: WorkerArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let cancel = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&cancel))?;
    }
    let opts = WorkerOptions {
        checkpoint_every: args
            .checkpoint_every
            .filter(|s| *s > 0.0)
            .map(Duration::from_secs_f64),
    };
    let r = slurm::run_task(&args.manifest, args.task, &EngineRunner, &opts, &cancel)?;
    if !quiet {
        eprintln!(
            "task {}: {} done, {} already done, {} failed, {} blocked{}",
            args.task,
            r.done,
            r.skipped,
            r.failed,
            r.blocked,
            if r.interrupted {
                "; interrupted (checkpoint saved)"
            } else {
                ""
            }
        );
    }
    Ok(if r.interrupted {
        ExitCode::from(EXIT_INTERRUPTED)
    } else if r.failed + r.blocked > 0 {
        ExitCode::from(EXIT_JOBS_FAILED)
    } else {
        ExitCode::SUCCESS
    })
}
