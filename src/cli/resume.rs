//! `sweep resume`: returns to pending the jobs whose owner died or whose lease expired (with
//! their checkpoints) and the interrupted ones, then runs them like `sweep run`.

use std::process::ExitCode;

use clap::Args;

use super::args::{DbArgs, ExecArgs};

/// Take over jobs of dead owners, expired leases and interrupted runs, and run them.
///
/// A job's owner is dead when it is on this host and its pid is gone; a job of another host is
/// taken only once its lease has expired. Jobs continue from their last checkpoint; a chain
/// continues at its first unfinished step. Ends with the results of the jobs it ran and what is
/// left of the database's jobs, and why.
///
/// Exit codes: 0 every job of the database is done; 1 error; 3 some jobs failed (or wait behind
/// a failed chain step); 4 jobs are left for another reason (owned by another live process, or
/// not started: --max-jobs); 130 interrupted by SIGINT/SIGTERM.
#[derive(Args, Debug)]
pub struct ResumeArgs {
    #[command(flatten)]
    pub db: DbArgs,
    #[command(flatten)]
    pub exec: ExecArgs,
}

pub fn run(args: ResumeArgs, verbose: bool, quiet: bool) -> anyhow::Result<ExitCode> {
    let cancel = super::setup::catch_signals()?;
    let rep = super::setup::reclaim(&args.db, args.exec.retry_failed)?;
    if !quiet {
        eprintln!(
        "resume: {} jobs of dead owners, {} with expired leases, {} interrupted{} returned to pending",
        rep.dead_owner,
        rep.expired,
        rep.interrupted,
        if args.exec.retry_failed { format!(", {} failed", rep.failed) } else { String::new() }
    );
    }
    let exec = ExecArgs {
        retry_failed: false,
        ..args.exec
    };
    let code = super::run::execute(
        &args.db,
        &exec,
        &super::run::Scope::All,
        &cancel,
        verbose,
        quiet,
    )?;
    // Refinements (`sweep refine`) with a boundary still running go on with their next rounds.
    if code == ExitCode::SUCCESS {
        let opts = exec.options(args.db.busy());
        if let Some(c) = super::refine::continue_unfinished(&args.db, &opts, verbose, quiet)? {
            return Ok(c);
        }
    }
    Ok(code)
}
