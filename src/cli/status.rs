//! `sweep status`: job counts per state and per sweep, the running jobs and the failures; with
//! `--points SWEEP`, every point of a sweep with its state and result.

use std::fmt::Write as _;
use std::process::ExitCode;

use clap::Args;

use super::run::DbArgs;
use crate::db::Db;

/// Show job counts per state and per sweep, running jobs and failures.
#[derive(Args, Debug)]
pub struct StatusArgs {
    /// List every point of this sweep (by name or file path) with its state and result.
    #[arg(long, value_name = "SWEEP")]
    pub points: Option<String>,
    #[command(flatten)]
    pub db: DbArgs,
}

pub fn run(args: StatusArgs) -> anyhow::Result<ExitCode> {
    let db = args.db.open()?;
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
                "{:>6}  {}  {}  owner {}  t = {} / {}  lease {}  attempt {}",
                r.id,
                &r.key[..8],
                r.label,
                r.owner,
                r.progress_t.map_or("-".into(), |t| format!("{t:.1}")),
                r.t_end,
                r.lease_left_s.map_or("-".into(), |l| if l >= 0.0 {
                    format!("{l:.0} s left")
                } else {
                    format!("expired {:.0} s ago", -l)
                }),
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
    print!("{out}");
    Ok(ExitCode::SUCCESS)
}

/// The points of a sweep as a table.
pub fn points_table(db: &Db, sweep: &str) -> anyhow::Result<String> {
    let rows = db.points(sweep)?;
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
            r.status,
            r.chain.map_or("-".into(), |(c, p)| format!("{c}:{p}")),
            f(r.phi),
            r.phi_err.map_or("-".into(), |v| format!("{v:.4}")),
            r.phi_abs.map_or("-".into(), |v| format!("{v:.4}")),
            r.rolls.map_or("-".into(), |v| v.to_string()),
            r.label
        );
    }
    Ok(out)
}
