//! `sweep run`: plans any sweep files given, then runs the pending jobs of the database on a
//! worker pool with progress bars, checkpoints, and a clean stop on SIGINT/SIGTERM; ends with
//! the results of the jobs it ran and what is left of the jobs it was asked for, and why.

use std::collections::HashMap;
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use clap::Args;
use indicatif::{MultiProgress, ProgressBar};

use super::args::{DbArgs, ExecArgs};
use super::{EXIT_INTERRUPTED, EXIT_JOBS_FAILED, EXIT_JOBS_LEFT};
use crate::db::{Claimed, Db, Outstanding};
use crate::orchestrate::{self, Ended, EngineRunner, Monitor, Progress, Workload};

/// The embedded demonstration sweep (`sweep run --demo`).
pub const DEMO_SWEEP: &str = include_str!("../../sweeps/paper/fig2_rolls.toml");

/// Run the pending jobs of the database, after planning any sweep files given.
///
/// Ends with the results of the jobs it ran and a line on what is left, and why. With sweep
/// files (or --demo) the jobs asked for are those of the sweeps; without, every job of the
/// database.
///
/// Exit codes: 0 every job asked for is done; 1 error; 3 some jobs failed (or wait behind a
/// failed chain step); 4 jobs are left for another reason (owned by another live process, by a
/// dead one: `sweep resume`, or not started: --max-jobs); 130 interrupted by SIGINT/SIGTERM
/// (running jobs were checkpointed; `sweep resume` continues them).
#[derive(Args, Debug)]
pub struct RunArgs {
    /// Sweep files to plan before running (as `sweep plan` does).
    #[arg(value_name = "SWEEP_FILE")]
    pub files: Vec<std::path::PathBuf>,
    /// Plan and run the embedded demonstration: no roll, one roll, two rolls (about 10 s here).
    #[arg(long)]
    pub demo: bool,
    #[command(flatten)]
    pub db: DbArgs,
    #[command(flatten)]
    pub exec: ExecArgs,
}

/// Which jobs a run was asked for.
pub enum Scope {
    /// Every job of the database.
    All,
    /// The jobs of these sweeps (names).
    Sweeps(Vec<String>),
}

pub fn run(args: RunArgs, verbose: bool, quiet: bool) -> anyhow::Result<ExitCode> {
    // Signals are caught from the start: one during planning stops before anything is written.
    let cancel = super::setup::catch_signals()?;
    let mut plans = Vec::new();
    if args.demo {
        plans.push(crate::plan::plan_text(
            DEMO_SWEEP,
            Path::new("sweeps/paper/fig2_rolls.toml"),
        )?);
    }
    for f in &args.files {
        if cancel.load(Ordering::SeqCst) {
            break;
        }
        plans.push(crate::reproduce::ClaimedPlan::read(f)?.plan);
    }
    if cancel.load(Ordering::SeqCst) {
        eprintln!("interrupted while planning: nothing was written");
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    let scope = if plans.is_empty() {
        Scope::All
    } else {
        let mut db = Db::open_with(&args.db.db, true, args.db.busy())?;
        for plan in &plans {
            super::plan::record(&mut db, plan, quiet)?;
        }
        Scope::Sweeps(plans.iter().map(|p| p.name.clone()).collect())
    };
    execute(&args.db, &args.exec, &scope, &cancel, verbose, quiet)
}

/// Runs the pending jobs with the engine, bars and signal handling, then prints the results of
/// the jobs it ran and what is left of `scope`; shared with `resume`.
pub fn execute(
    db: &DbArgs,
    exec: &ExecArgs,
    scope: &Scope,
    cancel: &AtomicBool,
    verbose: bool,
    quiet: bool,
) -> anyhow::Result<ExitCode> {
    if exec.retry_failed {
        let n = super::setup::reclaim(db, true)?.failed;
        if n > 0 {
            tracing::info!("{n} failed jobs returned to pending");
        }
    } else {
        db.open()?;
    }
    let opts = exec.options(db.busy());
    let bars = Bars::new(verbose || quiet);
    tracing::info!(jobs = opts.jobs, owner = %opts.owner, "running pending jobs of `{}`", db.db.display());
    let mut handle = db.open()?;
    let stats = orchestrate::run_pending(&mut handle, &EngineRunner, &opts, cancel, &bars);
    bars.finish();
    let stats = stats?;
    let ran = bars.ended_jobs();
    if !quiet {
        match scope {
            Scope::Sweeps(names) => {
                for name in names {
                    print!("{}", super::status::points_table(&handle, name)?);
                }
            }
            Scope::All if !ran.is_empty() => {
                print!("{}", super::status::format_points(&handle.job_rows(&ran)?));
            }
            Scope::All => {}
        }
    }
    let left = handle.outstanding(match scope {
        Scope::All => None,
        Scope::Sweeps(names) => Some(names),
    })?;
    let interrupted = cancel.load(Ordering::SeqCst);
    if !quiet {
        eprintln!(
            "jobs: {} done in this run, {} failed; {}",
            stats.done,
            stats.failed,
            left_line(&left, interrupted)
        );
    }
    Ok(if interrupted {
        ExitCode::from(EXIT_INTERRUPTED)
    } else if left.failures() > 0 {
        ExitCode::from(EXIT_JOBS_FAILED)
    } else if !left.complete() {
        ExitCode::from(EXIT_JOBS_LEFT)
    } else {
        ExitCode::SUCCESS
    })
}

/// "all N done", or what is left of the jobs and why.
pub fn left_line(o: &Outstanding, interrupted: bool) -> String {
    if o.complete() {
        return format!("all {} jobs asked for are done", o.jobs);
    }
    let mut parts = Vec::new();
    if o.failed > 0 {
        parts.push(format!(
            "{} failed (see `sweep status`; run again with --retry-failed)",
            o.failed
        ));
    }
    if o.behind_failure > 0 {
        parts.push(format!(
            "{} chain steps behind a failed step",
            o.behind_failure
        ));
    }
    if o.dead_owner > 0 {
        parts.push(format!(
            "{} running under an owner that no longer runs (`sweep resume` takes them)",
            o.dead_owner
        ));
    }
    if o.expired > 0 {
        parts.push(format!(
            "{} running under an owner whose lease expired (`sweep resume` takes them)",
            o.expired
        ));
    }
    if o.elsewhere > 0 {
        parts.push(format!(
            "{} running in another process ({})",
            o.elsewhere,
            o.owners.join(", ")
        ));
    }
    if o.waiting > 0 {
        parts.push(format!(
            "{} chain steps waiting for their previous step",
            o.waiting
        ));
    }
    if o.interrupted > 0 {
        parts.push(format!(
            "{} interrupted (continue with `sweep resume`)",
            o.interrupted
        ));
    }
    if o.runnable > 0 {
        parts.push(format!(
            "{} pending, not started{}",
            o.runnable,
            if interrupted {
                " (continue with `sweep resume`)"
            } else {
                ""
            }
        ));
    }
    format!(
        "{} of {} jobs asked for are left: {}",
        o.jobs - o.done,
        o.jobs,
        parts.join(", ")
    )
}

/// Progress bars on stderr (`bars.rs`): one overall bar of simulated time with elapsed time and
/// ETA, and one line per running job; and the list of jobs that ended in this run.
pub struct Bars {
    multi: MultiProgress,
    overall: Mutex<Option<ProgressBar>>,
    state: Mutex<Tally>,
    running: Mutex<HashMap<i64, ProgressBar>>,
}

/// The overall bar's books, in simulated time.
#[derive(Default)]
struct Tally {
    todo: u64,
    /// Jobs ended for good (done or failed); interrupted ones are not counted.
    ended: u64,
    /// Simulated time of ended jobs, counted from where this run started them.
    ended_time: f64,
    /// Where each job stood when this run started (its checkpoint), and where it is now.
    start_t: HashMap<i64, f64>,
    now_t: HashMap<i64, f64>,
    t_end: HashMap<i64, f64>,
    /// Jobs that ended in this run, in order.
    ended_jobs: Vec<i64>,
}

impl Tally {
    fn position(&self) -> f64 {
        self.ended_time
            + self
                .now_t
                .iter()
                .map(|(id, t)| t - self.start_t.get(id).copied().unwrap_or(0.0))
                .sum::<f64>()
    }
}

impl Bars {
    pub fn new(verbose: bool) -> Bars {
        let multi = super::bars::multi();
        if verbose {
            multi.set_draw_target(indicatif::ProgressDrawTarget::hidden());
        }
        Bars {
            multi,
            overall: Mutex::new(None),
            state: Mutex::new(Tally::default()),
            running: Mutex::new(HashMap::new()),
        }
    }

    pub fn finish(&self) {
        if let Some(b) = self.overall.lock().unwrap().take() {
            b.finish_and_clear();
        }
    }

    /// The jobs that ended in this run (done, failed, interrupted or taken over), in order.
    pub fn ended_jobs(&self) -> Vec<i64> {
        self.state.lock().unwrap().ended_jobs.clone()
    }

    fn redraw(&self, tally: &Tally) {
        if let Some(b) = &*self.overall.lock().unwrap() {
            b.set_position((tally.position() * super::bars::SCALE) as u64);
            b.set_message(format!("{}/{} jobs", tally.ended, tally.todo));
        }
    }
}

impl Monitor for Bars {
    fn begin(&self, todo: &Workload) {
        let mut tally = self.state.lock().unwrap();
        tally.todo = todo.jobs;
        tally.start_t = todo.start_t.clone();
        if todo.jobs > 0 && !self.multi.is_hidden() {
            let remaining = (todo.sim_time * super::bars::SCALE) as u64;
            let b = self.multi.add(super::bars::bar(remaining.max(1), "sweep"));
            *self.overall.lock().unwrap() = Some(b);
        }
        self.redraw(&tally);
    }

    fn added(&self, more: &Workload) {
        let mut tally = self.state.lock().unwrap();
        tally.todo += more.jobs;
        tally
            .start_t
            .extend(more.start_t.iter().map(|(k, v)| (*k, *v)));
        let length = (more.sim_time * super::bars::SCALE) as u64;
        let mut overall = self.overall.lock().unwrap();
        match &*overall {
            Some(b) => b.inc_length(length),
            None if !self.multi.is_hidden() => {
                *overall = Some(self.multi.add(super::bars::bar(length.max(1), "sweep")));
            }
            None => {}
        }
        drop(overall);
        self.redraw(&tally);
    }

    fn started(&self, job: &Claimed, start: &str) {
        self.state.lock().unwrap().t_end.insert(job.id, job.t_end);
        let pb = self.multi.add(super::bars::bar(
            super::bars::SCALE as u64,
            orchestrate::short(&job.key),
        ));
        pb.set_message(format!("{} ({start})", job.label));
        self.running.lock().unwrap().insert(job.id, pb);
    }

    fn progress(&self, job_id: i64, p: &Progress) {
        if let Some(pb) = self.running.lock().unwrap().get(&job_id) {
            pb.set_position(
                (p.t / p.t_end.max(1e-300) * super::bars::SCALE).clamp(0.0, super::bars::SCALE)
                    as u64,
            );
            pb.set_message(format!(
                "t = {:.1} / {:.1}, {:.3e} events/s",
                p.t, p.t_end, p.events_per_s
            ));
        }
        let mut tally = self.state.lock().unwrap();
        tally.now_t.insert(job_id, p.t);
        self.redraw(&tally);
    }

    fn ended(&self, job: &Claimed, how: &Ended) {
        if let Some(pb) = self.running.lock().unwrap().remove(&job.id) {
            pb.finish_and_clear();
            self.multi.remove(&pb);
        }
        {
            let mut tally = self.state.lock().unwrap();
            let from = tally.start_t.get(&job.id).copied().unwrap_or(0.0);
            tally.now_t.remove(&job.id);
            tally.ended_jobs.push(job.id);
            if matches!(how, Ended::Done { .. } | Ended::Failed(_)) {
                tally.ended += 1;
                tally.ended_time += (job.t_end - from).max(0.0);
            }
            self.redraw(&tally);
        }
        let line = how.line(&job.label);
        if self.multi.is_hidden() {
            tracing::info!("{line}");
        } else {
            let _ = self.multi.println(line);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SceneFile;

    fn job(id: i64, t_end: f64) -> Claimed {
        Claimed {
            id,
            key: format!("{id:08}"),
            seed: 1,
            scene: SceneFile::parse(include_str!("../../tests/data/scene_base.toml")).unwrap(),
            checkpoint_id: None,
            prev_job_id: None,
            n2: 0,
            attempts: 1,
            t_end,
            label: format!("job {id}"),
        }
    }

    fn at(t: f64, t_end: f64) -> Progress {
        Progress {
            t,
            t_end,
            events: 0,
            events_per_s: 0.0,
        }
    }

    /// The overall count and simulated time: an interrupted job is not done, a job resumed
    /// from its checkpoint counts only the time run in this run.
    #[test]
    fn interrupted_jobs_are_not_counted_as_done() {
        let bars = Bars::new(true);
        bars.begin(&Workload {
            jobs: 2,
            sim_time: 100.0 + 60.0,
            start_t: [(2, 40.0)].into(),
        });
        let (a, b) = (job(1, 100.0), job(2, 100.0));
        bars.started(&a, "fresh");
        bars.started(&b, "from its checkpoint");
        bars.progress(1, &at(30.0, 100.0));
        bars.progress(2, &at(50.0, 100.0));
        assert_eq!(bars.state.lock().unwrap().position(), 30.0 + 10.0);
        bars.ended(&a, &Ended::Interrupted);
        {
            let t = bars.state.lock().unwrap();
            assert_eq!((t.ended, t.position()), (0, 10.0));
        }
        bars.ended(
            &b,
            &Ended::Done {
                phi: None,
                rolls: None,
            },
        );
        let t = bars.state.lock().unwrap();
        assert_eq!((t.ended, t.todo, t.position()), (1, 2, 60.0));
        assert_eq!(t.ended_jobs, vec![1, 2]);
    }

    #[test]
    fn the_line_on_what_is_left_says_why() {
        let all = Outstanding {
            jobs: 3,
            done: 3,
            ..Outstanding::default()
        };
        assert_eq!(left_line(&all, false), "all 3 jobs asked for are done");
        let left = Outstanding {
            jobs: 7,
            done: 1,
            dead_owner: 2,
            waiting: 3,
            elsewhere: 1,
            owners: vec!["node7:12".into()],
            ..Outstanding::default()
        };
        assert_eq!(
            left_line(&left, false),
            "6 of 7 jobs asked for are left: 2 running under an owner that no longer runs \
             (`sweep resume` takes them), 1 running in another process (node7:12), 3 chain \
             steps waiting for their previous step"
        );
    }
}
