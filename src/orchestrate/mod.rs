//! The sweep orchestrator: claims pending jobs from the database, runs them on a rayon pool
//! through a `Runner`, renews their leases, saves checkpoints and stores results.
//!
//! Threads: `jobs` workers, each with its own database connection, and one watcher that renews
//! leases (every `heartbeat`) and passes a cancel request on to the running jobs. A job whose
//! lease is lost is cancelled and its outcome dropped: only the current owner writes.

mod engine;
mod job;
mod runner;

use std::collections::{HashMap, HashSet};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context as _;

pub use engine::EngineRunner;
pub use job::{run_job, JobRun, JobStore, StartError};
pub use runner::{execute_job, Hooks, JobOutcome, JobStart, Progress, Runner};

use crate::db::{Claimed, Db, DbError, Finished, PendingJob, StartBlob};

/// How `run_pending` runs.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Number of jobs run at once (the rayon pool's size).
    pub jobs: usize,
    /// `host:pid` written as the owner of claimed jobs.
    pub owner: String,
    /// A claimed job belongs to its owner until this long after the last heartbeat.
    pub lease: Duration,
    /// Interval between lease renewals (well below `lease`).
    pub heartbeat: Duration,
    /// Wall-clock interval between checkpoints of a running job.
    pub checkpoint_every: Option<Duration>,
    /// How long a database write waits for another process's lock.
    pub busy_timeout: Duration,
    /// Stop claiming after this many jobs (None: until none is left).
    pub max_jobs: Option<usize>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
            owner: crate::db::this_owner(),
            lease: Duration::from_secs(120),
            heartbeat: Duration::from_secs(20),
            checkpoint_every: Some(Duration::from_secs(300)),
            busy_timeout: crate::db::DEFAULT_BUSY_TIMEOUT,
            max_jobs: None,
        }
    }
}

/// How a job ended, as the monitor hears it.
#[derive(Clone, Debug, PartialEq)]
pub enum Ended {
    Done {
        phi: Option<f64>,
        rolls: Option<i64>,
    },
    Failed(String),
    Interrupted,
    /// Its lease was taken by another process; nothing was written.
    Lost,
}

impl Ended {
    /// The line a monitor prints for job `label` ending so.
    pub fn line(&self, label: &str) -> String {
        match self {
            Ended::Done { phi, rolls } => format!(
                "done        {label} Phi = {} rolls = {}",
                phi.map_or("-".into(), |p| format!("{p:+.4}")),
                rolls.map_or("-".into(), |r| r.to_string())
            ),
            Ended::Failed(e) => format!("failed      {label}: {e}"),
            Ended::Interrupted => format!("interrupted {label}"),
            Ended::Lost => format!("taken over  {label}"),
        }
    }
}

/// The pending jobs when a run starts: what its progress is measured against.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Workload {
    /// Pending jobs (runnable or waiting for their chain's previous step).
    pub jobs: u64,
    /// Simulated time they have left to run (from their checkpoints, where they have one).
    pub sim_time: f64,
    /// The simulated time of each pending job's checkpoint.
    pub start_t: HashMap<i64, f64>,
}

/// Watches a run: progress bars, logs. Every method has a no-op default.
pub trait Monitor: Sync {
    /// Called once, before any job is claimed.
    fn begin(&self, _todo: &Workload) {}
    fn started(&self, _job: &Claimed, _start: &str) {}
    fn progress(&self, _job_id: i64, _p: &Progress) {}
    fn ended(&self, _job: &Claimed, _how: &Ended) {}
    /// A heartbeat found the job `job_id` taken by another process (it is being cancelled).
    fn lease_lost(&self, _job_id: i64) {}
    /// More jobs were planned while the run went on (a refinement's next round).
    fn added(&self, _more: &Workload) {}
    /// A line for the reader about what a pipeline is doing (which sweep or refinement runs).
    fn note(&self, line: &str) {
        tracing::info!("{line}");
    }
}

/// A monitor that only logs.
pub struct LogMonitor;
impl Monitor for LogMonitor {}

/// Plans more jobs as the run goes: the next round of a search whose previous round has ended.
/// Called once before the workers start, then by one worker at a time after a job has ended
/// (and when a worker finds nothing to claim), at most once per ended job.
pub trait Replenish: Sync {
    /// Plans what can be planned now; returns how many jobs it added.
    fn replenish(&self, db: &mut Db) -> anyhow::Result<usize>;
}

/// Counts of what `run_pending` did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RunStats {
    pub done: usize,
    pub failed: usize,
    pub interrupted: usize,
    pub lost: usize,
}

/// A running job as the watcher sees it.
struct Local {
    cancel: AtomicBool,
    lost: AtomicBool,
    /// Simulated time reached (f64 bits; NaN until the first progress report).
    progress: AtomicU64,
    /// True once this process has stored the job's outcome. Held while it stores, so that a
    /// heartbeat which finds the job no longer running (the store committed first) waits and
    /// learns that the job ended here, not that its lease was lost.
    ended_here: Mutex<bool>,
}

impl Local {
    fn new(cancel: bool) -> Local {
        Local {
            cancel: AtomicBool::new(cancel),
            lost: AtomicBool::new(false),
            progress: AtomicU64::new(f64::NAN.to_bits()),
            ended_here: Mutex::new(false),
        }
    }

    /// Runs `store` (a write of the job's outcome) under `ended_here`, and sets it on success.
    fn store<T>(&self, store: impl FnOnce() -> anyhow::Result<T>) -> anyhow::Result<T> {
        let mut ended = self.ended_here.lock().unwrap();
        let r = store()?;
        *ended = true;
        Ok(r)
    }

    /// Whether this process stored the job's outcome (waits for a store in progress).
    fn ended_here(&self) -> bool {
        *self.ended_here.lock().unwrap()
    }
}

struct Shared<'a> {
    db_path: PathBuf,
    runner: &'a dyn Runner,
    monitor: &'a dyn Monitor,
    opts: &'a RunOptions,
    cancel: &'a AtomicBool,
    local: Mutex<HashMap<i64, Arc<Local>>>,
    /// Set when a worker hits an error that stops the run (it is in `fatal`).
    stop: AtomicBool,
    fatal: Mutex<Option<anyhow::Error>>,
    claimed: AtomicUsize,
    stats: Mutex<RunStats>,
    more: Option<&'a dyn Replenish>,
    /// Jobs that ended here (their outcome stored), and jobs `more` planned.
    ended: AtomicUsize,
    planned: AtomicUsize,
    /// The count of `ended` at `more`'s last call; held while it plans.
    replenished_at: Mutex<Option<usize>>,
    /// The jobs the monitor has heard of (pending at the start, or added since).
    known: Mutex<HashSet<i64>>,
}

/// Runs the pending jobs of `db` until none is runnable, `cancel` is set, or an error stops the
/// run. On cancel, running jobs are checkpointed and marked interrupted before this returns.
/// `db` plans and counts; each worker and the lease keeper open their own connection to the
/// same file (a connection is not shared between threads), with `opts.busy_timeout`.
pub fn run_pending(
    db: &mut Db,
    runner: &dyn Runner,
    opts: &RunOptions,
    cancel: &AtomicBool,
    monitor: &dyn Monitor,
) -> anyhow::Result<RunStats> {
    run_pending_with(db, runner, opts, cancel, monitor, None)
}

/// `run_pending`, and when no job is left to claim, `more` plans the next ones: the run ends
/// when nothing is runnable, nothing runs, and `more` plans nothing.
pub fn run_pending_with(
    db: &mut Db,
    runner: &dyn Runner,
    opts: &RunOptions,
    cancel: &AtomicBool,
    monitor: &dyn Monitor,
    more: Option<&dyn Replenish>,
) -> anyhow::Result<RunStats> {
    // The first jobs `more` has (a refinement's first round), planned before anything runs.
    let planned = match more {
        Some(m) => {
            let mut known = db.pending_workload()?.iter().map(|j| j.0).collect();
            plan_more(m, db, &mut known)?.0
        }
        None => 0,
    };
    let todo = db.pending_workload()?;
    monitor.begin(&workload(&todo));
    let shared = Shared {
        db_path: db.path().to_path_buf(),
        runner,
        monitor,
        opts,
        cancel,
        local: Mutex::new(HashMap::new()),
        stop: AtomicBool::new(false),
        fatal: Mutex::new(None),
        claimed: AtomicUsize::new(0),
        stats: Mutex::new(RunStats::default()),
        more,
        ended: AtomicUsize::new(0),
        planned: AtomicUsize::new(planned),
        replenished_at: Mutex::new(more.map(|_| 0)),
        known: Mutex::new(todo.iter().map(|j| j.0).collect()),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.max(1))
        .thread_name(|i| format!("sweep-worker-{i}"))
        .build()
        .context("cannot start the worker pool")?;
    let workers_done = AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| watch(&shared, &workers_done));
        pool.scope(|s| {
            for _ in 0..opts.jobs.max(1) {
                s.spawn(|_| {
                    if let Err(e) = worker(&shared) {
                        tracing::error!("{e:#}");
                        shared.stop.store(true, Ordering::SeqCst);
                        shared.fatal.lock().unwrap().get_or_insert(e);
                    }
                });
            }
        });
        workers_done.store(true, Ordering::SeqCst);
    });
    if let Some(e) = shared.fatal.into_inner().unwrap() {
        return Err(e);
    }
    Ok(shared.stats.into_inner().unwrap())
}

/// The workload of pending jobs (id, t_end, the checkpoint's time).
fn workload(todo: &[PendingJob]) -> Workload {
    Workload {
        jobs: todo.len() as u64,
        sim_time: todo
            .iter()
            .map(|(_, t_end, from)| t_end - from.unwrap_or(0.0))
            .sum(),
        start_t: todo
            .iter()
            .filter_map(|(id, _, from)| from.map(|t| (*id, t)))
            .collect(),
    }
}

/// Renews leases and forwards cancellation until the workers are done.
fn watch(shared: &Shared<'_>, workers_done: &AtomicBool) {
    let tick = Duration::from_millis(50);
    let mut db: Option<Db> = None;
    let mut last_beat = Instant::now();
    while !workers_done.load(Ordering::SeqCst) {
        std::thread::sleep(tick);
        let running: Vec<(i64, Arc<Local>)> = shared
            .local
            .lock()
            .unwrap()
            .iter()
            .map(|(k, v)| (*k, Arc::clone(v)))
            .collect();
        if shared.cancel.load(Ordering::SeqCst) {
            for (_, l) in &running {
                l.cancel.store(true, Ordering::SeqCst);
            }
        }
        if last_beat.elapsed() < shared.opts.heartbeat || running.is_empty() {
            continue;
        }
        last_beat = Instant::now();
        if db.is_none() {
            match Db::open_with(&shared.db_path, false, shared.opts.busy_timeout) {
                Ok(d) => db = Some(d),
                Err(e) => {
                    tracing::warn!("heartbeat: {e}");
                    continue;
                }
            }
        }
        let beats: Vec<(i64, Option<f64>)> = running
            .iter()
            .map(|(id, l)| {
                let t = f64::from_bits(l.progress.load(Ordering::Relaxed));
                (*id, (!t.is_nan()).then_some(t))
            })
            .collect();
        match db
            .as_mut()
            .unwrap()
            .heartbeat(&shared.opts.owner, &beats, shared.opts.lease)
        {
            Ok(lost) => {
                for id in lost {
                    if let Some((_, l)) = running.iter().find(|(i, _)| *i == id) {
                        if l.ended_here() {
                            // The job's outcome was stored by this process after the list of
                            // running jobs was taken: not a lost lease.
                            continue;
                        }
                        shared.monitor.lease_lost(id);
                        if !l.lost.swap(true, Ordering::SeqCst) {
                            tracing::warn!(
                                job = id,
                                "lease lost to another process: cancelling the job"
                            );
                        }
                        l.cancel.store(true, Ordering::SeqCst);
                    }
                }
            }
            // NOTE: a missed heartbeat is not fatal: the lease outlasts several heartbeats.
            Err(e) => tracing::warn!("heartbeat: {e}"),
        }
    }
}

fn worker(shared: &Shared<'_>) -> anyhow::Result<()> {
    let mut db = Db::open_with(&shared.db_path, false, shared.opts.busy_timeout)?;
    let idle = Duration::from_millis(100);
    loop {
        if shared.cancel.load(Ordering::SeqCst) || shared.stop.load(Ordering::SeqCst) {
            return Ok(());
        }
        if let Some(max) = shared.opts.max_jobs {
            if shared.claimed.load(Ordering::SeqCst) >= max {
                return Ok(());
            }
        }
        let planned_before = shared.planned.load(Ordering::SeqCst);
        let job = match db.claim(&shared.opts.owner, shared.opts.lease) {
            Ok(job) => job,
            Err(e) if e.is_transient() => {
                tracing::warn!("{e}; trying again");
                std::thread::sleep(idle);
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        let Some(job) = job else {
            if let Some(more) = shared.more {
                if replenish(shared, more, &mut db, planned_before)? {
                    continue;
                }
            }
            // Nothing runnable now; chain steps, or the next jobs `more` plans, may become
            // runnable when our running jobs end.
            let running_here = !shared.local.lock().unwrap().is_empty();
            if running_here && (shared.more.is_some() || db.blocked_jobs()? > 0) {
                std::thread::sleep(idle);
                continue;
            }
            return Ok(());
        };
        if let Some(max) = shared.opts.max_jobs {
            if shared.claimed.fetch_add(1, Ordering::SeqCst) >= max {
                db.release(job.id, &shared.opts.owner)?;
                return Ok(());
            }
        } else {
            shared.claimed.fetch_add(1, Ordering::SeqCst);
        }
        let local = Arc::new(Local::new(shared.cancel.load(Ordering::SeqCst)));
        shared
            .local
            .lock()
            .unwrap()
            .insert(job.id, Arc::clone(&local));
        let r = run_claimed(shared, &mut db, &job, &local);
        shared.local.lock().unwrap().remove(&job.id);
        let ended = r?;
        shared.ended.fetch_add(1, Ordering::SeqCst);
        // A refinement's round may have ended with this job: its next one is planned now, not
        // only once the workers run out of other jobs.
        if let Some(more) = shared.more {
            replenish(shared, more, &mut db, 0)?;
        }
        {
            let mut st = shared.stats.lock().unwrap();
            match ended {
                Ended::Done { .. } => st.done += 1,
                Ended::Failed(_) => st.failed += 1,
                Ended::Interrupted => st.interrupted += 1,
                Ended::Lost => st.lost += 1,
            }
        }
        shared.monitor.ended(&job, &ended);
    }
}

/// Whether there may be something to claim again: `more` planned jobs (here, or in another
/// worker since this one last tried to claim). `more` is asked only once per ended job.
fn replenish(
    shared: &Shared<'_>,
    more: &dyn Replenish,
    db: &mut Db,
    planned_before: usize,
) -> anyhow::Result<bool> {
    let mut at = shared.replenished_at.lock().unwrap();
    let ended = shared.ended.load(Ordering::SeqCst);
    if *at != Some(ended) {
        *at = Some(ended);
        let (n, new) = plan_more(more, db, &mut shared.known.lock().unwrap())?;
        if !new.is_empty() {
            shared.monitor.added(&workload(&new));
        }
        shared.planned.fetch_add(n, Ordering::SeqCst);
    }
    Ok(shared.planned.load(Ordering::SeqCst) != planned_before)
}

/// Asks `more` for jobs until it plans some that are pending and not `known`, or plans
/// nothing: the jobs it plans may have run already (the same jobs planned earlier, by a sweep or
/// by an earlier version of a refine file), and then no job ends to ask it again. Returns the
/// jobs planned and the new pending ones, which join `known`.
fn plan_more(
    more: &dyn Replenish,
    db: &mut Db,
    known: &mut HashSet<i64>,
) -> anyhow::Result<(usize, Vec<PendingJob>)> {
    let mut planned = 0;
    loop {
        let n = more.replenish(db)?;
        planned += n;
        let new: Vec<_> = db
            .pending_workload()?
            .into_iter()
            .filter(|j| known.insert(j.0))
            .collect();
        if n == 0 || !new.is_empty() {
            return Ok((planned, new));
        }
    }
}

/// Run -> store for one claimed job, through the one job loop (`job::run_job`). Errors
/// returned here stop the run (database failures); a failing simulation is recorded as a failed
/// job instead.
fn run_claimed(
    shared: &Shared<'_>,
    db: &mut Db,
    job: &Claimed,
    local: &Local,
) -> anyhow::Result<Ended> {
    let mut store = DbJob {
        db,
        job: job.clone(),
        owner: shared.opts.owner.as_str(),
        local,
        checkpoint_error: None,
    };
    let mut on_start = |s: &JobStart| shared.monitor.started(job, s.kind());
    let mut on_progress = |p: &Progress| {
        local.progress.store(p.t.to_bits(), Ordering::Relaxed);
        shared.monitor.progress(job.id, p);
    };
    job::run_job(
        JobRun {
            runner: shared.runner,
            scene: &job.scene,
            checkpoint_every: shared.opts.checkpoint_every,
            cancel: &local.cancel,
            on_start: &mut on_start,
            on_progress: &mut on_progress,
        },
        &mut store,
    )
}

/// A claimed job in the database: every write checks that this process still owns it.
struct DbJob<'a> {
    db: &'a mut Db,
    /// The claimed row; its `checkpoint_id` is cleared when a damaged checkpoint is dropped.
    job: Claimed,
    owner: &'a str,
    local: &'a Local,
    /// A checkpoint the database refused (not for lock contention): it decides `still_ours`.
    checkpoint_error: Option<DbError>,
}

impl JobStore for DbJob<'_> {
    fn key(&self) -> &str {
        &self.job.key
    }

    fn label(&self) -> &str {
        &self.job.label
    }

    fn start(&mut self) -> Result<JobStart, StartError> {
        match self.db.start_of(&self.job) {
            Ok(StartBlob::Fresh) => Ok(JobStart::Fresh),
            Ok(StartBlob::FromState { state, relabel }) => {
                Ok(JobStart::FromState { state, relabel })
            }
            Ok(StartBlob::Resume { checkpoint, .. }) => Ok(JobStart::Resume(checkpoint)),
            Err(DbError::StateDamaged { kind, why, .. }) if kind == "checkpoint" => {
                Err(StartError::CheckpointDamaged(why))
            }
            Err(e @ DbError::StateDamaged { .. }) => Err(StartError::Unusable(e.to_string())),
            Err(e) => Err(StartError::Storage(e.into())),
        }
    }

    fn drop_checkpoint(&mut self) -> anyhow::Result<()> {
        self.db.drop_checkpoint(self.job.id, self.owner)?;
        self.job.checkpoint_id = None;
        Ok(())
    }

    fn save_checkpoint(&mut self, t: f64, bytes: &[u8]) -> anyhow::Result<()> {
        match self.db.save_checkpoint(self.job.id, self.owner, t, bytes) {
            Ok(()) => {
                tracing::debug!(job = %short(&self.job.key), t, "checkpoint saved");
                Ok(())
            }
            Err(e) if e.is_transient() => {
                // NOTE: a checkpoint is an optimisation; skipping one under lock contention only
                // costs recomputation after a crash.
                tracing::warn!(job = %short(&self.job.key), "checkpoint skipped: {e}");
                Ok(())
            }
            Err(e) => {
                let msg = e.to_string();
                self.checkpoint_error = Some(e);
                Err(anyhow::anyhow!(msg))
            }
        }
    }

    fn still_ours(&mut self) -> anyhow::Result<bool> {
        if self.local.lost.load(Ordering::SeqCst)
            || matches!(self.checkpoint_error, Some(DbError::NotOwner { .. }))
        {
            return Ok(false);
        }
        match self.checkpoint_error.take() {
            // The database refused a checkpoint (full disk, read-only): stop the run; the job
            // stays ours until the lease expires, then `sweep resume` takes it.
            Some(e) => Err(e.into()),
            None => Ok(true),
        }
    }

    fn store_finished(&mut self, f: &Finished) -> anyhow::Result<()> {
        let (db, job, owner) = (&mut *self.db, &self.job, self.owner);
        self.local.store(|| store_finished(db, job, owner, f))
    }

    fn store_interrupted(&mut self, t: f64, checkpoint: &[u8]) -> anyhow::Result<()> {
        let (db, id, owner) = (&mut *self.db, self.job.id, self.owner);
        self.local
            .store(|| Ok(db.interrupt(id, owner, Some((t, checkpoint)))?))
    }

    fn store_failed(&mut self, message: &str) -> anyhow::Result<()> {
        let (db, id, owner) = (&mut *self.db, self.job.id, self.owner);
        self.local.store(|| Ok(db.fail(id, owner, message)?))
    }
}

/// Writes a finished result, retrying while another process holds the lock.
fn store_finished(db: &mut Db, job: &Claimed, owner: &str, f: &Finished) -> anyhow::Result<()> {
    let mut tries = 0;
    loop {
        match db.finish(job.id, owner, f) {
            Ok(()) => return Ok(()),
            Err(e) if e.is_transient() && tries < 3 => {
                tries += 1;
                tracing::warn!(job = %short(&job.key), "{e}; retrying ({tries}/3)");
            }
            Err(e) => {
                return Err(anyhow::Error::new(e).context(format!(
                    "cannot store the result of job `{}` ({})",
                    short(&job.key),
                    job.label
                )))
            }
        }
    }
}

/// The first 8 hex digits of a job key.
pub fn short(key: &str) -> &str {
    &key[..key.len().min(8)]
}
