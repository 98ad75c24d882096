//! `sweep ingest DIR`: loads the results of a Slurm array into the database (the only command
//! that writes Slurm results to it).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use super::args::DbArgs;

/// Load the results a Slurm array wrote to DIR into the database.
///
/// One transaction per result, keyed by job hash. Safe to repeat: results already in the
/// database are skipped.
///
/// Exit codes: 0 success, 1 error (also when some result files are damaged: they are listed).
#[derive(Args, Debug)]
pub struct IngestArgs {
    /// The folder given to `sweep export --slurm`.
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
    #[command(flatten)]
    pub db: DbArgs,
}

pub fn run(args: IngestArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let db = args.db.open()?;
    let r = crate::slurm::ingest(&db, &args.dir)?;
    if !quiet {
        let mut parts = vec![
            format!("{} results added", r.added),
            format!("{} already in the database", r.already),
        ];
        if r.failed > 0 {
            parts.push(format!(
                "{} failures recorded (see `sweep status`)",
                r.failed
            ));
        }
        if r.running > 0 {
            parts.push(format!(
                "{} left: a local `sweep run` is running them",
                r.running
            ));
        }
        if r.unknown > 0 {
            parts.push(format!(
                "{} for jobs this database does not have",
                r.unknown
            ));
        }
        eprintln!("ingest `{}`: {}", args.dir.display(), parts.join(", "));
    }
    if !r.damaged.is_empty() {
        for d in &r.damaged {
            eprintln!("damaged: {d}");
        }
        anyhow::bail!(
            "{} result files in `{}` are damaged (listed above); their jobs stay missing: run `sweep export --slurm {} --missing` after removing them",
            r.damaged.len(),
            args.dir.display(),
            args.dir.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
