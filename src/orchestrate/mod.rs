//! The sweep orchestrator: claims pending jobs from the database, runs them on a rayon pool
//! through a `Runner`, renews their leases, saves checkpoints and stores results.
//!
//! Threads: `jobs` workers, each with its own database connection, and one watcher that renews
//! leases (every `heartbeat`) and passes a cancel request on to the running jobs. A job whose
//! lease is lost is cancelled and its outcome dropped: only the current owner writes.

mod engine;
mod runner;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context as _;

pub use engine::EngineRunner;
pub use runner::{execute_job, finished_from_json, Hooks, JobOutcome, JobStart, Progress, Runner};

use crate::db::{Claimed, Db, DbError, StartBlob};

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

/// Watches a run: progress bars, logs. Every method has a no-op default.
pub trait Monitor: Sync {
    /// `todo` runnable or blocked jobs exist when the run starts.
    fn begin(&self, _todo: u64) {}
    fn started(&self, _job: &Claimed, _start: &str) {}
    fn progress(&self, _job_id: i64, _p: &Progress) {}
    fn ended(&self, _job: &Claimed, _how: &Ended) {}
}

/// A monitor that only logs.
pub struct LogMonitor;
impl Monitor for LogMonitor {}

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
}

/// Runs pending jobs until none is runnable, `cancel` is set, or an error stops the run. On
/// cancel, running jobs are checkpointed and marked interrupted before this returns.
pub fn run_pending(
    db_path: &Path,
    runner: &dyn Runner,
    opts: &RunOptions,
    cancel: &AtomicBool,
    monitor: &dyn Monitor,
) -> anyhow::Result<RunStats> {
    let todo: i64 = {
        let db = Db::open_with(db_path, false, opts.busy_timeout)?;
        db.conn()
            .query_row(
                "SELECT count(*) FROM jobs WHERE status = 'pending'",
                [],
                |r| r.get(0),
            )
            .map_err(|e| DbError::from_sqlite(db_path, e))?
    };
    monitor.begin(todo as u64);
    let shared = Shared {
        db_path: db_path.into(),
        runner,
        monitor,
        opts,
        cancel,
        local: Mutex::new(HashMap::new()),
        stop: AtomicBool::new(false),
        fatal: Mutex::new(None),
        claimed: AtomicUsize::new(0),
        stats: Mutex::new(RunStats::default()),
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
            // Nothing runnable now; chain steps may become runnable when our running jobs end.
            let running_here = !shared.local.lock().unwrap().is_empty();
            if running_here && db.blocked_jobs()? > 0 {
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
        let local = Arc::new(Local {
            cancel: AtomicBool::new(shared.cancel.load(Ordering::SeqCst)),
            lost: AtomicBool::new(false),
            progress: AtomicU64::new(f64::NAN.to_bits()),
        });
        shared
            .local
            .lock()
            .unwrap()
            .insert(job.id, Arc::clone(&local));
        let r = run_claimed(shared, &mut db, &job, &local);
        shared.local.lock().unwrap().remove(&job.id);
        let ended = r?;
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

/// Claim -> run -> store for one claimed job. Errors returned here stop the run (database
/// failures); a failing simulation is recorded as a failed job instead.
fn run_claimed(
    shared: &Shared<'_>,
    db: &mut Db,
    job: &Claimed,
    local: &Local,
) -> anyhow::Result<Ended> {
    let owner = shared.opts.owner.as_str();
    let start = match db.start_of(job) {
        Ok(s) => s,
        Err(DbError::StateDamaged { kind, why, .. }) if kind == "checkpoint" => {
            tracing::warn!(job = %short(&job.key), "checkpoint damaged ({why}): starting the job again from its beginning");
            db.drop_checkpoint(job.id, owner)?;
            let mut j = job.clone();
            j.checkpoint_id = None;
            match db.start_of(&j) {
                Ok(s) => s,
                Err(e @ DbError::StateDamaged { .. }) => {
                    return fail(db, job, owner, &e.to_string())
                }
                Err(e) => return Err(e.into()),
            }
        }
        Err(e @ DbError::StateDamaged { .. }) => return fail(db, job, owner, &e.to_string()),
        Err(e) => return Err(e.into()),
    };
    let mut retried_fresh = false;
    let mut start = start;
    loop {
        let was_resume = matches!(start, StartBlob::Resume { .. });
        let js = match start.clone() {
            StartBlob::Fresh => JobStart::Fresh,
            StartBlob::FromState { state, relabel } => JobStart::FromState { state, relabel },
            StartBlob::Resume { checkpoint, .. } => JobStart::Resume(checkpoint),
        };
        shared.monitor.started(job, js.kind());
        tracing::info!(job = %short(&job.key), attempt = job.attempts, "{}: starting {}", job.label, js.kind());
        let mut ckpt_err: Option<DbError> = None;
        let outcome = {
            let db_cell = std::cell::RefCell::new(&mut *db);
            let mut on_checkpoint = |t: f64, bytes: &[u8]| -> anyhow::Result<()> {
                match db_cell
                    .borrow_mut()
                    .save_checkpoint(job.id, owner, t, bytes)
                {
                    Ok(()) => {
                        tracing::debug!(job = %short(&job.key), t, "checkpoint saved");
                        Ok(())
                    }
                    Err(e) if e.is_transient() => {
                        // NOTE: a checkpoint is an optimisation; skipping one under lock
                        // contention only costs recomputation after a crash.
                        tracing::warn!(job = %short(&job.key), "checkpoint skipped: {e}");
                        Ok(())
                    }
                    Err(e) => {
                        let msg = e.to_string();
                        ckpt_err = Some(e);
                        Err(anyhow::anyhow!(msg))
                    }
                }
            };
            let mut on_progress = |p: &Progress| {
                local.progress.store(p.t.to_bits(), Ordering::Relaxed);
                shared.monitor.progress(job.id, p);
            };
            let mut hooks = Hooks {
                checkpoint_every: shared.opts.checkpoint_every,
                on_checkpoint: &mut on_checkpoint,
                cancel: &local.cancel,
                on_progress: &mut on_progress,
            };
            // A panic in the engine fails this job, not the whole run.
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                execute_job(shared.runner, &job.scene, js, &mut hooks)
            }))
            .unwrap_or_else(|p| {
                let what = p
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| p.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "a panic".into());
                Err(anyhow::anyhow!("the run panicked: {what}"))
            })
        };
        if local.lost.load(Ordering::SeqCst) || matches!(ckpt_err, Some(DbError::NotOwner { .. })) {
            tracing::warn!(job = %short(&job.key), "lease lost: outcome discarded, the new owner runs the job");
            return Ok(Ended::Lost);
        }
        if let Some(e) = ckpt_err {
            // The database refused a checkpoint (full disk, read-only): stop the run; the job
            // stays ours until the lease expires, then `sweep resume` takes it.
            return Err(e.into());
        }
        match outcome {
            Ok(JobOutcome::Finished(f)) => {
                store_finished(db, job, owner, &f)?;
                tracing::info!(job = %short(&job.key), "{}: done, Phi = {:?}, rolls = {:?}", job.label, f.result.phi, f.result.rolls);
                return Ok(Ended::Done {
                    phi: f.result.phi,
                    rolls: f.result.rolls,
                });
            }
            Ok(JobOutcome::Interrupted { time, checkpoint }) => {
                db.interrupt(job.id, owner, Some((time, &checkpoint)))?;
                tracing::info!(job = %short(&job.key), t = time, "interrupted; checkpoint saved");
                return Ok(Ended::Interrupted);
            }
            Err(e) => {
                let damaged = e
                    .chain()
                    .any(|c| c.downcast_ref::<crate::engine::StateError>().is_some());
                if damaged && was_resume && !retried_fresh {
                    tracing::warn!(job = %short(&job.key), "checkpoint unreadable ({e:#}): starting again from the beginning");
                    db.drop_checkpoint(job.id, owner)?;
                    let mut j = job.clone();
                    j.checkpoint_id = None;
                    start = match db.start_of(&j) {
                        Ok(s) => s,
                        Err(e @ DbError::StateDamaged { .. }) => {
                            return fail(db, job, owner, &e.to_string())
                        }
                        Err(e) => return Err(e.into()),
                    };
                    retried_fresh = true;
                    continue;
                }
                return fail(db, job, owner, &format!("{e:#}"));
            }
        }
    }
}

/// Writes a finished result, retrying while another process holds the lock.
fn store_finished(
    db: &mut Db,
    job: &Claimed,
    owner: &str,
    f: &crate::db::Finished,
) -> anyhow::Result<()> {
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

fn fail(db: &mut Db, job: &Claimed, owner: &str, message: &str) -> anyhow::Result<Ended> {
    tracing::error!(job = %short(&job.key), "{}: failed: {message}", job.label);
    db.fail(job.id, owner, message)?;
    Ok(Ended::Failed(message.into()))
}

/// The first 8 hex digits of a job key.
pub fn short(key: &str) -> &str {
    &key[..key.len().min(8)]
}
