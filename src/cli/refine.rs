//! `sweep refine`: locates the boundaries of a refine file by rounds of probes (ordinary jobs
//! of the database), and prints each boundary's bracket; `--plan-round` only plans the next
//! round, for a cluster.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::Ordering;

use anyhow::Context as _;
use clap::Args;

use super::args::DbArgs;
use super::run::Bars;
use super::{EXIT_INTERRUPTED, EXIT_JOBS_FAILED};
use crate::db::Db;
use crate::orchestrate::{EngineRunner, RunOptions};
use crate::refine::{self, BoundaryReport, Refinement, Status};

/// Locate phase boundaries adaptively, each with its ensemble threshold and interval.
///
/// Rounds of probes, each an ordinary job, run until every boundary of FILE reaches its goal: the ensemble threshold's 95 % interval within `ci`
/// (probes placed by information), or a bracket within `tolerance` (bisection). Every boundary
/// reports the ensemble threshold (P = 1/2 over realisations), its interval and band.
///
/// FILE is a base scene (the tables of a sweep file, or `scene = "..."`) with a `[refine]`
/// table: `name`, `parameter` (R, F_r, K, chi, r, g), `bracket = [lo, hi]`, `log`,
/// `transition` ("onset" or "two-rolls"), `ci` or `tolerance` (relative; absolute for chi), and
/// optionally `across = { F_r = [...] }`, `seeds`, `max_jobs`, `t_max`, `undecided` ("run-on":
/// an undecided probe's run goes on until decided, up to `t_max`; or "continue"), `votes`
/// (seeds run together per point, decided by majority), `parallel`.
/// The state is the database alone: run the same command again (or `sweep resume`) after an
/// interruption.
///
/// Exit codes: 0 every boundary located, within its band or out of budget (see the table), 1
/// error (including a bracket whose two ends fall in the same class), 3 some jobs failed, 130
/// interrupted.
#[derive(Args, Debug)]
pub struct RefineArgs {
    /// The refine file.
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    #[command(flatten)]
    pub db: DbArgs,
    /// Jobs run at once [default: the number of cores]. The result does not depend on it
    /// (`refine.parallel` sets the probes per round).
    #[arg(short, long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Validate FILE and print the next round's probes without writing anything.
    #[arg(long)]
    pub dry_run: bool,
    /// Plan the next round's jobs without running them (then `export --slurm`, `ingest`, and
    /// `sweep refine --plan-round` again).
    #[arg(long, conflicts_with = "dry_run")]
    pub plan_round: bool,
    /// Instead of refining: print the classification rule's verdict (for FILE's transition)
    /// for every finished job of sweep NAME in the database (e.g. a grid over the same range).
    #[arg(long, value_name = "NAME", conflicts_with_all = ["dry_run", "plan_round"])]
    pub verdicts: Option<String>,
}

pub fn run(args: RefineArgs, verbose: bool, quiet: bool) -> anyhow::Result<ExitCode> {
    let r = refine::refine_file(&args.file)?;
    if args.dry_run {
        return dry_run(&args, &r);
    }
    if let Some(sweep) = &args.verdicts {
        let db = args.db.open()?;
        print_stdout(&refine::verdicts::table(
            &refine::store::sweep_jobs(&db, sweep)?,
            &r,
        ))?;
        return Ok(ExitCode::SUCCESS);
    }
    Db::open_with(&args.db.db, true, args.db.busy())?;
    let opts = RunOptions {
        jobs: super::args::jobs_or_cores(args.jobs),
        busy_timeout: args.db.busy(),
        ..RunOptions::default()
    };
    drive(&args.db, &r, &opts, args.plan_round, verbose, quiet)
}

/// Continues every refinement of the database with a boundary still running (after `sweep
/// resume` has run the pending jobs). Their files are read again from the stored text.
pub fn continue_unfinished(
    db: &DbArgs,
    opts: &RunOptions,
    verbose: bool,
    quiet: bool,
) -> anyhow::Result<Option<ExitCode>> {
    let stored = refine::store::unfinished(&db.open()?)?;
    let mut last = None;
    for (path, text) in stored {
        let r = refine::refine_text(&text, path.as_ref())?;
        let code = drive(db, &r, opts, false, verbose, quiet)?;
        if code != ExitCode::SUCCESS {
            return Ok(Some(code));
        }
        last = Some(code);
    }
    Ok(last)
}

fn drive(
    db: &DbArgs,
    r: &Refinement,
    opts: &RunOptions,
    plan_only: bool,
    verbose: bool,
    quiet: bool,
) -> anyhow::Result<ExitCode> {
    // A second signal exits at once; the jobs then stay `running` until `sweep resume`.
    let cancel = super::setup::catch_signals()?;
    // Jobs of a killed run go back to pending first.
    let rec = super::setup::reclaim(db, false)?;
    if let Some(line) = rec.describe() {
        tracing::info!("{line}");
    }
    let bars = Bars::new(verbose || quiet);
    let rep = refine::drive(
        &mut db.open()?,
        r,
        &EngineRunner,
        opts,
        &cancel,
        &bars,
        plan_only,
    )?;
    bars.finish();
    print_stdout(&table(r, &rep.boundaries))?;
    if !quiet {
        eprintln!(
            "refine `{}`: {} rounds, {} probes planned, {} jobs done{}",
            r.name,
            rep.rounds,
            rep.planned,
            rep.stats.done,
            if rep.stalled {
                " (stopped: the jobs left run elsewhere or wait on a failed chain step)"
            } else {
                ""
            }
        );
    }
    let unbracketed: Vec<String> = rep
        .boundaries
        .iter()
        .filter(|b| b.assessment.status == Status::Unbracketed)
        .map(|b| unbracketed_message(r, b))
        .collect();
    if !unbracketed.is_empty() {
        anyhow::bail!("{}", unbracketed.join("\n"));
    }
    Ok(if cancel.load(Ordering::SeqCst) {
        ExitCode::from(EXIT_INTERRUPTED)
    } else if rep.stats.failed > 0 {
        ExitCode::from(EXIT_JOBS_FAILED)
    } else {
        ExitCode::SUCCESS
    })
}

/// The error for a bracket whose ends fall in one class: both ends with their evidence.
pub fn unbracketed_message(r: &Refinement, b: &BoundaryReport) -> String {
    let a = &b.assessment;
    let end = |v: f64, c: Option<refine::Class>, e: &Option<refine::Evidence>| {
        format!(
            "{} = {v}: {} ({})",
            r.section.parameter,
            c.map_or("-", |c| c.name()),
            e.as_ref().map_or("-".into(), |e| e.describe())
        )
    };
    format!(
        "`{}`: `refine.bracket` = [{}, {}]{}: both ends fall in the same class, found after \
         running only the two ends: {}; {}. Widen the bracket so that its ends lie on either \
         side of the {} transition",
        r.path.display(),
        b.spec.search.lo,
        b.spec.search.hi,
        fixed_label(b),
        end(a.lo, a.lo_class, &b.lo_evidence),
        end(a.hi, a.hi_class, &b.hi_evidence),
        r.transition.name()
    )
}

fn fixed_label(b: &BoundaryReport) -> String {
    if b.spec.fixed.is_empty() {
        return String::new();
    }
    let parts: Vec<String> = b
        .spec
        .fixed
        .iter()
        .map(|(k, v)| format!("{k} = {v}"))
        .collect();
    format!(" at {}", parts.join(", "))
}

/// The table printed at the end: one line per boundary (its bracket, status and cost), then
/// the ensemble threshold with its interval and band.
pub fn table(r: &Refinement, reports: &[BoundaryReport]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<20} {:<8} {:<9} {:<18} {:>11} {:>11} {:<11} {:<11} {:<12} {:>5} {:>9}",
        "refine",
        "edge",
        "parameter",
        "fixed",
        "lo",
        "hi",
        "lo_class",
        "hi_class",
        "status",
        "jobs",
        "cpu_s"
    );
    for b in reports {
        let a = &b.assessment;
        let fixed: Vec<String> = b
            .spec
            .fixed
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        let _ = writeln!(
            s,
            "{:<20} {:<8} {:<9} {:<18} {:>11.5} {:>11.5} {:<11} {:<11} {:<12} {:>5} {:>9.1}",
            r.name,
            b.spec.edge.name(),
            r.section.parameter,
            if fixed.is_empty() {
                "-".into()
            } else {
                fixed.join(",")
            },
            a.lo,
            a.hi,
            a.lo_class.map_or("-", |c| c.name()),
            a.hi_class.map_or("-", |c| c.name()),
            a.status.name(),
            b.jobs,
            b.cpu_s
        );
        let _ = writeln!(s, "    {}", ensemble_line(&r.section.parameter, a));
        if let (Some(sens), Some(lo), Some(hi)) = (&a.sensitivity, a.lo_class, a.hi_class) {
            let line = sens.describe(&r.section.parameter, lo.name(), hi.name());
            let _ = writeln!(s, "    {line}");
        }
        match &b.amplitude {
            Some(Ok(f)) => {
                let _ = writeln!(s, "    {}", f.describe(&r.section.parameter));
            }
            Some(Err(why)) => {
                let _ = writeln!(s, "    amplitude: no onset ({why})");
            }
            None => {}
        }
        if let Some(sys) = &b.systematic {
            let _ = writeln!(s, "    {}", sys.describe(4));
        }
        if !a.note.is_empty() {
            let _ = writeln!(s, "    note: {}", a.note);
        }
    }
    s
}

/// The ensemble fit's line of the table (`Fit::describe`), or why there is none yet.
pub fn ensemble_line(parameter: &str, a: &refine::Assessment) -> String {
    match &a.fit {
        Some(f) => f.describe(parameter, a.undecided),
        None => format!(
            "ensemble: no fit yet (both classes needed), {} undecided",
            a.undecided
        ),
    }
}

fn dry_run(args: &RefineArgs, r: &Refinement) -> anyhow::Result<ExitCode> {
    let mut out = format!(
        "refine `{}`: {} boundaries along {} ({}), bracket [{}, {}], {} {} ({}), \
         t_end {} per segment, {} segment(s) per seed, seeds {:?}, at most {} jobs each\n",
        r.name,
        r.boundaries.len(),
        r.section.parameter,
        r.transition.name(),
        r.section.bracket[0],
        r.section.bracket[1],
        match r.boundaries[0].search.goal {
            refine::Goal::Bracket(_) => "tolerance",
            refine::Goal::Interval(_) => "ci",
        },
        match r.boundaries[0].search.goal {
            refine::Goal::Bracket(w) | refine::Goal::Interval(w) => w,
        },
        if r.section.parameter == "chi" {
            "absolute"
        } else {
            "relative"
        },
        r.t_end,
        r.boundaries[0].search.max_segments,
        r.boundaries[0].search.seeds,
        r.section.max_jobs
    );
    // The next round from the database's probes, if it holds this refinement.
    let reports = if args.db.db.exists() {
        let db = args.db.open()?;
        match refine::store::registered(&db, r)? {
            Some(ids) => Some(refine::drive::assess_all(&db, r, &ids)?),
            None => None,
        }
    } else {
        None
    };
    let fresh: Vec<(usize, refine::Assessment)> = match &reports {
        Some(reps) => reps
            .iter()
            .enumerate()
            .map(|(i, b)| (i, b.assessment.clone()))
            .collect(),
        None => r
            .boundaries
            .iter()
            .enumerate()
            .map(|(i, b)| (i, refine::assess(&b.search, &[], 0, 1)))
            .collect(),
    };
    for (i, a) in fresh {
        let b = &r.boundaries[i];
        for n in &a.next {
            let plan = r.plan_need(b, n)?;
            let _ = writeln!(
                out,
                "next: {} {} {} = {} seed {} segment {}{}",
                b.edge.name(),
                fixed_label_spec(b),
                r.section.parameter,
                n.value,
                n.seed,
                n.segment,
                if n.end { " (bracket end)" } else { "" }
            );
            out.push_str(&plan.table());
        }
    }
    print_stdout(&out)?;
    Ok(ExitCode::SUCCESS)
}

fn fixed_label_spec(b: &refine::BoundarySpec) -> String {
    let parts: Vec<String> = b.fixed.iter().map(|(k, v)| format!("{k}={v}")).collect();
    if parts.is_empty() {
        "-".into()
    } else {
        parts.join(",")
    }
}

fn print_stdout(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            return Err(e).context("cannot write to stdout");
        }
    }
    Ok(())
}
