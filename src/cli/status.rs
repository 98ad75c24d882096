//! `sweep status`: job counts per state and per sweep, the running jobs and the failures; with
//! `--points SWEEP`, every point of a sweep with its state and result; with `--slurm DIR`, the
//! jobs exported to a Slurm folder: ingested, waiting for `sweep ingest`, missing.

use std::fmt::Write as _;
use std::process::ExitCode;

use clap::Args;

use super::args::DbArgs;
use crate::db::Db;
use crate::observe::format_err;

/// Show job counts per state and per sweep, running jobs and failures.
#[derive(Args, Debug)]
pub struct StatusArgs {
    /// List every point of this sweep (by name or file path) with its state and result.
    #[arg(long, value_name = "SWEEP")]
    pub points: Option<String>,
    /// Also show the Slurm folder DIR: exported jobs that are ingested, waiting, missing.
    #[arg(long, value_name = "DIR")]
    pub slurm: Option<std::path::PathBuf>,
    /// With `--slurm`: list every missing job (with its checkpoint or failure).
    #[arg(long, requires = "slurm")]
    pub missing: bool,
    #[command(flatten)]
    pub db: DbArgs,
}

pub fn run(args: StatusArgs) -> anyhow::Result<ExitCode> {
    let db = args.db.open_read_only()?;
    if let Some(s) = &args.points {
        print!("{}", points_table(&db, s)?);
        return Ok(ExitCode::SUCCESS);
    }
    let st = db.status()?;
    let mut out = String::new();
    let counts: Vec<String> = st.counts.iter().map(|(s, n)| format!("{n} {s}")).collect();
    let _ = writeln!(
        out,
        "jobs: {}",
        if counts.is_empty() {
            "none".into()
        } else {
            counts.join(", ")
        }
    );
    if st.blocked > 0 {
        let _ = writeln!(
            out,
            "  {} waiting for the previous step of their chain",
            st.blocked
        );
    }
    if st.stuck > 0 {
        let _ = writeln!(
            out,
            "  {} behind a failed chain step (run with --retry-failed)",
            st.stuck
        );
    }
    let _ = writeln!(out, "\nsweeps:");
    let _ = writeln!(
        out,
        "{:>4}  {:<20} {:>6} {:>8} {:>8} {:>6} {:>7} {:>12}  path",
        "id", "name", "jobs", "pending", "running", "done", "failed", "interrupted"
    );
    for s in &st.sweeps {
        let _ = writeln!(
            out,
            "{:>4}  {:<20} {:>6} {:>8} {:>8} {:>6} {:>7} {:>12}  {}",
            s.id, s.name, s.jobs, s.pending, s.running, s.done, s.failed, s.interrupted, s.path
        );
    }
    if !st.running.is_empty() {
        let _ = writeln!(out, "\nrunning:");
        for r in &st.running {
            let _ = writeln!(
                out,
                "{:>6}  {}  {}  owner {}{}  t = {} / {}  lease {}  attempt {}",
                r.id,
                &r.key[..8],
                r.label,
                r.owner,
                if r.owner_dead { " (dead)" } else { "" },
                r.progress_t.map_or("-".into(), |t| format!("{t:.1}")),
                r.t_end,
                if r.owner_dead {
                    "-: the owner no longer runs (`sweep resume` takes the job)".to_string()
                } else {
                    r.lease_left_s.map_or("-".into(), |l| {
                        if l >= 0.0 {
                            format!("{l:.0} s left")
                        } else {
                            format!("expired {:.0} s ago", -l)
                        }
                    })
                },
                r.attempts
            );
        }
    }
    if !st.failed.is_empty() {
        let _ = writeln!(out, "\nfailed:");
        for f in &st.failed {
            let _ = writeln!(
                out,
                "{:>6}  {}  {}  attempts {}\n        {}",
                f.id,
                &f.key[..8],
                f.label,
                f.attempts,
                f.error
            );
        }
    }
    if let Some(dir) = &args.slurm {
        out.push_str(&slurm_section(&db, dir, args.missing)?);
    }
    print!("{out}");
    Ok(ExitCode::SUCCESS)
}

/// The Slurm folder's exported, ingested, waiting and missing jobs.
fn slurm_section(db: &Db, dir: &std::path::Path, list: bool) -> anyhow::Result<String> {
    let s = crate::slurm::survey(db, dir)?;
    let mut out = String::new();
    let with_ckpt = s
        .missing
        .iter()
        .filter(|m| m.checkpoint_t.is_some())
        .count();
    let failed = s.missing.iter().filter(|m| m.failed.is_some()).count();
    let _ = writeln!(
        out,
        "\nslurm `{}`: {} manifests, {} jobs exported",
        dir.display(),
        s.manifests.len(),
        s.exported
    );
    let _ = writeln!(out, "  ingested  {:>6}", s.ingested);
    let _ = writeln!(
        out,
        "  waiting   {:>6}  (results not yet loaded: `sweep ingest`)",
        s.waiting
    );
    let _ = writeln!(
        out,
        "  missing   {:>6}  ({with_ckpt} with a checkpoint, {failed} failed: `sweep export --slurm DIR --missing`)",
        s.missing.len()
    );
    if s.not_exported > 0 {
        let _ = writeln!(
            out,
            "  {} jobs of the database are in no manifest of this folder",
            s.not_exported
        );
    }
    if list {
        for m in &s.missing {
            let _ = writeln!(
                out,
                "    {}  {}  {} task {}  {}",
                &m.key[..8],
                m.label,
                m.manifest,
                m.task,
                match (&m.failed, m.checkpoint_t) {
                    (Some(e), _) => format!("failed: {e}"),
                    (None, Some(t)) => format!("checkpoint at t = {t}"),
                    (None, None) => "not started".into(),
                }
            );
        }
    }
    Ok(out)
}

/// The points of a sweep as a table.
pub fn points_table(db: &Db, sweep: &str) -> anyhow::Result<String> {
    Ok(format_points(&db.points(sweep)?))
}

/// Rows of jobs with their state and result, as a table.
pub fn format_points(rows: &[crate::db::PointRow]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:>5} {:>6} {:>8} {:<11} {:>7} {:>9} {:>9} {:>9} {:>6}  point",
        "#", "job", "key", "status", "chain", "Phi", "+-", "|Phi|", "rolls"
    );
    for r in rows {
        let f = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:+.4}"));
        let _ = writeln!(
            out,
            "{:>5} {:>6} {:>8} {:<11} {:>7} {:>9} {:>9} {:>9} {:>6}  {}",
            r.point,
            r.job_id,
            &r.key[..8],
            r.status.as_str(),
            r.chain.map_or("-".into(), |(c, p)| format!("{c}:{p}")),
            f(r.phi),
            r.phi_err.map_or("-".into(), |v| format_err(
                v,
                r.phi_err_lower_bound.unwrap_or(false),
                4
            )),
            r.phi_abs.map_or("-".into(), |v| format!("{v:.4}")),
            r.rolls.map_or("-".into(), |v| v.to_string()),
            r.label
        );
    }
    out
}
