//! `sweep plan`: turns sweep files into jobs in the database; planning is idempotent.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use super::args::DbArgs;
use super::output::print_data;
use crate::db::Db;
use crate::plan::Plan;

/// Plan sweep files: add their jobs to the database (only the points not already there).
///
/// With --dry-run, print the job table (one line per job, with the realised dimensionless
/// numbers and the requested ones) and write nothing.
#[derive(Args, Debug)]
#[command(after_long_help = crate::plan::axes::help())]
pub struct PlanArgs {
    /// Sweep files (TOML).
    #[arg(required = true, value_name = "SWEEP_FILE")]
    pub files: Vec<PathBuf>,
    /// Print the job table and write nothing.
    #[arg(long)]
    pub dry_run: bool,
    #[command(flatten)]
    pub db: DbArgs,
}

pub fn run(args: PlanArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    // Plan everything first: one bad file means nothing is written.
    let plans: Vec<Plan> = args
        .files
        .iter()
        .map(|f| crate::reproduce::ClaimedPlan::read(f).map(|c| c.plan))
        .collect::<Result<_, _>>()?;
    if args.dry_run {
        let mut out = String::new();
        for p in &plans {
            out.push_str(&format!(
                "# sweep `{}` (`{}`): {} jobs, {} chains\n",
                p.name,
                p.path.display(),
                p.jobs.len(),
                p.chains.len()
            ));
            out.push_str(&p.table());
        }
        print_data(&out)?;
        return Ok(ExitCode::SUCCESS);
    }
    let mut db = Db::open_with(&args.db.db, true, args.db.busy())?;
    for p in &plans {
        record(&mut db, p, quiet)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Inserts a plan and says what was added (on stderr, unless `quiet`).
pub fn record(db: &mut Db, plan: &Plan, quiet: bool) -> anyhow::Result<()> {
    let rep = db.insert_plan(plan)?;
    if quiet {
        return Ok(());
    }
    eprintln!(
        "sweep `{}` (`{}`): {} jobs, {} new, {} already planned{}",
        plan.name,
        plan.path.display(),
        plan.jobs.len(),
        rep.new_jobs,
        rep.existing_jobs,
        if rep.new_sweep {
            ""
        } else {
            " (file unchanged)"
        }
    );
    Ok(())
}
