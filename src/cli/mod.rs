//! The command line: clap definitions, logging setup, and dispatch to one module per subcommand.
//!
//! Exit codes: 0 success (`run`, `resume`: every job asked for is done), 1 failure (the error is
//! printed to stderr), 2 bad usage (clap), 3 some jobs failed or wait behind a failed chain step
//! (`run`, `resume`, `worker`), 4 jobs asked for are left for another reason: running in another
//! process, under a dead owner, or not started (`run`, `resume`), 5 some claims could not be
//! evaluated (`reproduce`), 6 the quick reproduction differs from its record (`reproduce
//! --quick`), 130 interrupted by SIGINT/SIGTERM (`run`, `resume`, `worker`,
//! `reproduce`).

mod args;
mod bars;
mod bench;
mod export;
mod ingest;
mod output;
mod plan;
mod plot;
mod refine;
mod reproduce;
mod resume;
mod run;
mod setup;
pub mod simulate;
mod status;
mod theory;
mod validate;
mod worker;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Exit code when some jobs failed (their errors are in `sweep status`), or wait behind a failed
/// chain step.
pub const EXIT_JOBS_FAILED: u8 = 3;
/// Exit code when jobs asked for are left, none failed: running in another process or under a
/// dead owner (`sweep resume` takes those), or not started (`--max-jobs`).
pub const EXIT_JOBS_LEFT: u8 = 4;
/// Exit code of `reproduce` when some claims could not be evaluated (their jobs failed or are
/// left); a claim that disagrees with the paper is a result, not this.
pub const EXIT_CLAIMS_UNEVALUATED: u8 = 5;
/// Exit code of `reproduce --quick` when a verdict or a value differs from the record.
pub const EXIT_RECORD_DIFFERS: u8 = 6;
/// Exit code after SIGINT/SIGTERM: running jobs were checkpointed and marked interrupted.
pub const EXIT_INTERRUPTED: u8 = 130;

/// Event-driven simulations of vibrated granular gases and sweeps over their convection phase
/// diagram.
#[derive(Parser, Debug)]
#[command(name = "sweep", version, about, long_about = None)]
pub struct Cli {
    /// More log output (repeat for more); RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// Only errors on stderr.
    #[arg(short, long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one scene and print a JSON summary (Phi, rolls, energy accounts, ...) on stdout.
    Simulate(simulate::SimulateArgs),
    /// Benchmark the engine: collisions/s and events/s on fixed cases.
    Bench(bench::BenchArgs),
    Plan(plan::PlanArgs),
    Run(run::RunArgs),
    Resume(resume::ResumeArgs),
    Status(status::StatusArgs),
    Export(export::ExportArgs),
    Worker(worker::WorkerArgs),
    Ingest(ingest::IngestArgs),
    /// Run the physics validation suite: short simulations against theory.
    ///
    /// Prints a table; exit code 1 when a check fails.
    Validate(validate::ValidateArgs),
    /// Draw the paper's figures from the database (SVG and PNG).
    Plot(plot::PlotArgs),
    Refine(refine::RefineArgs),
    Theory(theory::TheoryArgs),
    Reproduce(reproduce::ReproduceArgs),
}

fn init_logging(verbose: u8, quiet: bool) {
    let default = if quiet {
        "error"
    } else {
        match verbose {
            0 => "warn",
            1 => "info",
            2 => "debug",
            _ => "trace",
        }
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
}

/// Entry point of the binary.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose, cli.quiet);
    let (verbose, quiet) = (cli.verbose > 0, cli.quiet);
    let result = match cli.command {
        Command::Bench(a) => bench::run(a),
        Command::Simulate(a) => simulate::run_cmd(a),
        Command::Plan(a) => plan::run(a, quiet),
        Command::Run(a) => run::run(a, verbose, quiet),
        Command::Resume(a) => resume::run(a, verbose, quiet),
        Command::Status(a) => status::run(a),
        Command::Export(a) => export::run(a, quiet),
        Command::Worker(a) => worker::run(a, quiet),
        Command::Ingest(a) => ingest::run(a, quiet),
        Command::Validate(a) => validate::run(a),
        Command::Plot(a) => plot::run(a, quiet),
        Command::Refine(a) => refine::run(a, verbose, quiet),
        Command::Theory(a) => theory::run(a),
        Command::Reproduce(a) => reproduce::run(a, verbose, quiet),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
