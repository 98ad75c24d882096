//! `sweep worker`: runs the jobs of one array task of a manifest, in order, with the same
//! `Runner` as `sweep run`, and writes each result and final state into `DIR/results`.
//!
//! Restartable at any point: a job with a result is skipped, a job with a checkpoint resumes
//! from it (a task killed at its time limit or requeued), a chain step starts from its
//! predecessor's final state. On SIGTERM (Slurm's `--signal`, `scancel`) the running job is
//! checkpointed at its next epoch boundary and the task stops.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Context as _;

use super::files::{read_checked, write_atomically};
use super::manifest::{Manifest, ManifestJob};
use super::results::{self, Provenance};
use crate::config::SceneFile;
use crate::orchestrate::{execute_job, short, Hooks, JobOutcome, JobStart, Progress, Runner};

/// How a worker runs.
#[derive(Clone, Debug, Default)]
pub struct WorkerOptions {
    /// Wall-clock interval between checkpoints; None: the manifest's.
    pub checkpoint_every: Option<Duration>,
}

/// What a task did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TaskReport {
    pub done: usize,
    /// Jobs whose result was already in the folder (a requeued or resubmitted task).
    pub skipped: usize,
    pub failed: usize,
    /// Chain steps not run because an earlier step of the task failed.
    pub blocked: usize,
    /// Stopped by a signal; the running job's checkpoint is saved.
    pub interrupted: bool,
}

/// Runs task `task` of the manifest at `manifest_path`; results go to the manifest's folder.
pub fn run_task(
    manifest_path: &Path,
    task: usize,
    runner: &dyn Runner,
    opts: &WorkerOptions,
    cancel: &AtomicBool,
) -> anyhow::Result<TaskReport> {
    let manifest = Manifest::read(manifest_path)?;
    let dir: PathBuf = manifest_path
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    let Some(t) = manifest.tasks.iter().find(|t| t.task == task) else {
        anyhow::bail!(
            "the manifest `{}` has no task {task} (it has tasks 0..{})",
            manifest_path.display(),
            manifest.tasks.len()
        );
    };
    let checkpoint_every = opts.checkpoint_every.or_else(|| {
        manifest
            .checkpoint_every
            .filter(|s| *s > 0.0)
            .map(Duration::from_secs_f64)
    });
    let base = Provenance {
        code_version: crate::db::code_version(),
        host: crate::db::hostname(),
        slurm_job_id: std::env::var("SLURM_ARRAY_JOB_ID")
            .or_else(|_| std::env::var("SLURM_JOB_ID"))
            .ok(),
        slurm_task_id: std::env::var("SLURM_ARRAY_TASK_ID").ok(),
        manifest: manifest.name.clone(),
        task,
        ..Provenance::default()
    };
    let mut report = TaskReport::default();
    let mut failed_keys: Vec<&str> = Vec::new();
    for job in &t.jobs {
        if cancel.load(Ordering::SeqCst) {
            report.interrupted = true;
            break;
        }
        if super::result_path(&dir, &job.key).exists() {
            match results::read_result(&dir, &job.key)
                .and_then(|r| results::read_result_state(&dir, &r).map(|_| ()))
            {
                Ok(()) => {
                    tracing::info!(job = %short(&job.key), "{}: result already in the folder", job.label);
                    report.skipped += 1;
                    continue;
                }
                Err(e) => tracing::warn!(job = %short(&job.key), "{e:#}: running the job again"),
            }
        }
        if let Some(p) = &job.prev {
            if failed_keys.contains(&p.as_str()) {
                tracing::warn!(job = %short(&job.key), "{}: not run, its previous chain step failed", job.label);
                report.blocked += 1;
                failed_keys.push(&job.key);
                continue;
            }
        }
        match run_one(&dir, job, runner, checkpoint_every, cancel, &base)? {
            Ran::Done => report.done += 1,
            Ran::Failed => {
                report.failed += 1;
                failed_keys.push(&job.key);
            }
            Ran::Interrupted => {
                report.interrupted = true;
                break;
            }
        }
    }
    Ok(report)
}

enum Ran {
    Done,
    Failed,
    Interrupted,
}

/// Where a job starts: its checkpoint, else its predecessor's final state, else fresh.
fn start_of(dir: &Path, job: &ManifestJob) -> anyhow::Result<(JobStart, Option<f64>)> {
    let ckpt = super::checkpoint_path(dir, &job.key);
    if ckpt.exists() {
        let bytes =
            std::fs::read(&ckpt).with_context(|| format!("cannot read `{}`", ckpt.display()))?;
        // The checkpoint's own CRC is checked here; a damaged one starts the job afresh.
        match crate::run::Checkpoint::from_bytes(&bytes) {
            Ok(c) => return Ok((JobStart::Resume(bytes), Some(c.time()))),
            Err(e) => {
                tracing::warn!(job = %short(&job.key), "checkpoint `{}` is damaged ({e}): starting the job from its beginning", ckpt.display());
                let _ = std::fs::remove_file(&ckpt);
            }
        }
    }
    let Some(prev) = &job.prev else {
        return Ok((JobStart::Fresh, None));
    };
    let state = match &job.prev_state {
        Some(s) => read_checked(&dir.join(&s.path), &s.sha256)?,
        None => {
            let rec = results::read_result(dir, prev).with_context(|| {
                format!("the previous chain step `{}` has no result", short(prev))
            })?;
            results::read_result_state(dir, &rec)?
        }
    };
    Ok((
        JobStart::FromState {
            state,
            relabel: job.relabel,
        },
        None,
    ))
}

fn run_one(
    dir: &Path,
    job: &ManifestJob,
    runner: &dyn Runner,
    checkpoint_every: Option<Duration>,
    cancel: &AtomicBool,
    base: &Provenance,
) -> anyhow::Result<Ran> {
    let started_at = crate::db::now();
    let fail = |msg: &str| -> anyhow::Result<Ran> {
        tracing::error!(job = %short(&job.key), "{}: failed: {msg}", job.label);
        let prov = Provenance {
            started_at,
            finished_at: crate::db::now(),
            ..base.clone()
        };
        results::write_failure(dir, &job.key, &job.label, prov, msg)?;
        Ok(Ran::Failed)
    };
    let scene: SceneFile = match serde_json::from_value(job.scene.clone()) {
        Ok(s) => s,
        Err(e) => return fail(&format!("the manifest's scene is unreadable: {e}")),
    };
    let (mut start, mut resumed_from) = match start_of(dir, job) {
        Ok(s) => s,
        Err(e) => return fail(&format!("{e:#}")),
    };
    let ckpt_path = super::checkpoint_path(dir, &job.key);
    let mut retried_fresh = false;
    loop {
        let was_resume = matches!(start, JobStart::Resume(_));
        tracing::info!(job = %short(&job.key), "{}: starting {}", job.label, start.kind());
        let mut on_checkpoint = |_t: f64, bytes: &[u8]| write_atomically(&ckpt_path, bytes);
        let mut on_progress = |_p: &Progress| {};
        let mut hooks = Hooks {
            checkpoint_every,
            on_checkpoint: &mut on_checkpoint,
            cancel,
            on_progress: &mut on_progress,
        };
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            execute_job(runner, &scene, start.clone(), &mut hooks)
        }))
        .unwrap_or_else(|p| {
            let what = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic".into());
            Err(anyhow::anyhow!("the run panicked: {what}"))
        });
        match outcome {
            Ok(JobOutcome::Finished(f)) => {
                let prov = Provenance {
                    started_at,
                    finished_at: crate::db::now(),
                    wall_s: f.result.wall_s,
                    resumed_from,
                    ..base.clone()
                };
                results::write_result(dir, &job.key, &job.label, prov, &f)?;
                let _ = std::fs::remove_file(&ckpt_path);
                tracing::info!(job = %short(&job.key), "{}: done, Phi = {:?}, rolls = {:?}", job.label, f.result.phi, f.result.rolls);
                return Ok(Ran::Done);
            }
            Ok(JobOutcome::Interrupted { time, checkpoint }) => {
                write_atomically(&ckpt_path, &checkpoint)?;
                tracing::warn!(job = %short(&job.key), t = time, "{}: interrupted; checkpoint saved at t = {time}", job.label);
                return Ok(Ran::Interrupted);
            }
            Err(e) => {
                let damaged = e
                    .chain()
                    .any(|c| c.downcast_ref::<crate::engine::StateError>().is_some());
                if damaged && was_resume && !retried_fresh {
                    tracing::warn!(job = %short(&job.key), "checkpoint unreadable ({e:#}): starting again from the beginning");
                    let _ = std::fs::remove_file(&ckpt_path);
                    (start, resumed_from) = match start_of(dir, job) {
                        Ok(s) => s,
                        Err(e) => return fail(&format!("{e:#}")),
                    };
                    retried_fresh = true;
                    continue;
                }
                return fail(&format!("{e:#}"));
            }
        }
    }
}
