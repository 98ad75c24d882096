//! `sweep ingest DIR`: the single writer. Loads the results a Slurm array left in `DIR/results`
//! into the database, keyed by job hash, one transaction per result; failures in `DIR/failed`
//! are recorded as failed jobs. Running it again adds nothing new.

use std::path::Path;

use anyhow::Context as _;
use rusqlite::{params, OptionalExtension, TransactionBehavior};

use super::results;
use crate::config::SceneFile;
use crate::db::{Db, DbError, JobStatus};
use crate::engine::State;
use crate::orchestrate::short;

/// What `ingest` did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct IngestReport {
    /// Results written to the database now.
    pub added: usize,
    /// Results of jobs already done in the database (an earlier ingest, or `sweep run`).
    pub already: usize,
    /// Failures recorded now.
    pub failed: usize,
    /// Results for keys the database does not know (another database's export?).
    pub unknown: usize,
    /// Results of jobs a local `sweep run` is running right now: left for a later ingest.
    pub running: usize,
    /// Result files that cannot be read or whose state does not match its hash, with why.
    pub damaged: Vec<String>,
}

/// Loads `dir`'s results and failures into `db`.
pub fn ingest(db: &Db, dir: &Path) -> anyhow::Result<IngestReport> {
    if !dir.is_dir() {
        anyhow::bail!("`{}` is not a folder", dir.display());
    }
    let mut report = IngestReport::default();
    let keys = super::keys_in(dir, super::RESULTS, "json")
        .with_context(|| format!("cannot list `{}`", dir.join(super::RESULTS).display()))?;
    for key in &keys {
        let rec = match results::read_result(dir, key) {
            Ok(r) => r,
            Err(e) => {
                report.damaged.push(format!("{e:#}"));
                continue;
            }
        };
        // The database's side of the check first: an error reading it is the database's, and
        // stops the ingest, never blames the file.
        let scene = job_scene(db, &rec.job_key)?;
        let state = match results::read_result_state(dir, &rec)
            .and_then(|s| check_state(scene.as_ref(), dir, &rec, &s).map(|()| s))
        {
            Ok(s) => s,
            Err(e) => {
                report.damaged.push(format!("{e:#}"));
                continue;
            }
        };
        match store_result(db, rec, state)? {
            Stored::Added => report.added += 1,
            Stored::Already => report.already += 1,
            Stored::Unknown => report.unknown += 1,
            Stored::Running => report.running += 1,
        }
    }
    let failed = super::keys_in(dir, super::FAILED, "json")
        .with_context(|| format!("cannot list `{}`", dir.join(super::FAILED).display()))?;
    for key in &failed {
        if keys.contains(key) {
            continue; // a later attempt succeeded
        }
        let rec = match results::read_failure(dir, key) {
            Ok(r) => r,
            Err(e) => {
                report.damaged.push(format!("{e:#}"));
                continue;
            }
        };
        match store_failure(db, &rec)? {
            Stored::Added => report.failed += 1,
            Stored::Already => {}
            Stored::Unknown => report.unknown += 1,
            Stored::Running => report.running += 1,
        }
    }
    Ok(report)
}

/// The scene of job `key` as the database has it (None: a job the database lacks, counted as
/// unknown later). A read error or an unreadable `config_json` is the database's error.
fn job_scene(db: &Db, key: &str) -> anyhow::Result<Option<crate::engine::Scene>> {
    let config: Option<String> = db
        .conn()
        .query_row(
            "SELECT config_json FROM jobs WHERE job_key = ?1",
            [key],
            |r| r.get(0),
        )
        .optional()
        .map_err(|e| DbError::from_sqlite(db.path(), e))?;
    let Some(config) = config else {
        return Ok(None);
    };
    let scene = serde_json::from_str::<SceneFile>(&config)
        .map_err(anyhow::Error::from)
        .and_then(|s| s.scene().map_err(anyhow::Error::from))
        .with_context(|| {
            format!(
                "database `{}`: job `{key}` has an unreadable `config_json`",
                db.path().display()
            )
        })?;
    Ok(Some(scene))
}

/// A result's final state decodes, is at the record's `final_time`, and has the disks of its
/// job's `scene` (None: a job the database lacks, counted as unknown later).
fn check_state(
    scene: Option<&crate::engine::Scene>,
    dir: &Path,
    rec: &results::ResultRecord,
    bytes: &[u8],
) -> anyhow::Result<()> {
    let p = super::result_state_path(dir, &rec.job_key);
    let state = State::from_bytes(bytes)
        .with_context(|| format!("`{}` is not a final state", p.display()))?;
    if state.time().to_bits() != rec.final_time.to_bits() {
        anyhow::bail!(
            "`{}`: key `final_time` = {} is not the time {} of its final state `{}`",
            super::result_path(dir, &rec.job_key).display(),
            rec.final_time,
            state.time(),
            p.display()
        );
    }
    let Some(scene) = scene else {
        return Ok(());
    };
    let want = [scene.counts[0], scene.counts.get(1).copied().unwrap_or(0)];
    if state.species_counts() != want {
        anyhow::bail!(
            "`{}` has {:?} disks of each species, its job's scene {want:?}",
            p.display(),
            state.species_counts()
        );
    }
    Ok(())
}

enum Stored {
    Added,
    Already,
    Unknown,
    Running,
}

/// The job's id and status, read inside the write transaction.
fn job_of(
    tx: &rusqlite::Transaction<'_>,
    key: &str,
) -> rusqlite::Result<Option<(i64, JobStatus, Option<String>)>> {
    tx.query_row(
        "SELECT id, status, error FROM jobs WHERE job_key = ?1",
        [key],
        |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
    )
    .optional()
}

/// Result, measurement, final state and status `done` in one transaction, as `Db::finish`
/// writes them, with the worker's code version, host and times.
fn store_result(db: &Db, rec: results::ResultRecord, state: Vec<u8>) -> Result<Stored, DbError> {
    let e = |e| DbError::from_sqlite(db.path(), e);
    let tx = rusqlite::Transaction::new_unchecked(db.conn(), TransactionBehavior::Immediate)
        .map_err(e)?;
    let Some((job_id, status, _)) = job_of(&tx, &rec.job_key).map_err(e)? else {
        tracing::warn!(job = %short(&rec.job_key), "{}: no such job in the database; skipped", rec.label);
        return Ok(Stored::Unknown);
    };
    match status {
        JobStatus::Done => return Ok(Stored::Already),
        JobStatus::Running => {
            tracing::warn!(job = %short(&rec.job_key), "{}: a local `sweep run` is running it; ingest again after it ends", rec.label);
            return Ok(Stored::Running);
        }
        _ => {}
    }
    let p = &rec.provenance;
    let final_time = rec.final_time;
    let f = super::results::into_finished(rec.result.clone(), state, final_time);
    db.insert_result(&tx, job_id, &f, &p.code_version, &p.host, p.finished_at)?;
    let put = db.put_state(&tx, job_id, "final", final_time, &f.final_state)?;
    let stored =
        (|| {
            tx.execute(
            "UPDATE jobs SET status = ?5, owner = NULL, lease_until = NULL, checkpoint_id = NULL,
                error = NULL, attempts = attempts + 1, started_at = ?1, heartbeat_at = ?2,
                finished_at = ?2, progress_t = ?3 WHERE id = ?4",
            params![p.started_at, p.finished_at, final_time, job_id, JobStatus::Done],
        )
        .map_err(e)?;
            let files = db.drop_states(&tx, job_id, "checkpoint", None)?;
            tx.commit().map_err(e)?;
            Ok::<_, DbError>(files)
        })();
    match stored {
        Ok(files) => {
            for f in files {
                let _ = std::fs::remove_file(f);
            }
            tracing::info!(job = %short(&rec.job_key), "{}: ingested", rec.label);
            Ok(Stored::Added)
        }
        Err(err) => {
            if let Some(f) = put.file {
                let _ = std::fs::remove_file(f);
            }
            Err(err)
        }
    }
}

/// Marks a job failed with the worker's message (unless it is done, or already so marked).
fn store_failure(db: &Db, rec: &results::FailureRecord) -> Result<Stored, DbError> {
    let e = |e| DbError::from_sqlite(db.path(), e);
    let tx = rusqlite::Transaction::new_unchecked(db.conn(), TransactionBehavior::Immediate)
        .map_err(e)?;
    let Some((job_id, status, error)) = job_of(&tx, &rec.job_key).map_err(e)? else {
        return Ok(Stored::Unknown);
    };
    let p = &rec.provenance;
    let message = format!(
        "{} (Slurm job {} task {} on `{}`)",
        rec.error,
        p.slurm_job_id.as_deref().unwrap_or("-"),
        p.slurm_task_id.as_deref().unwrap_or("-"),
        p.host
    );
    match status {
        JobStatus::Done => return Ok(Stored::Already),
        JobStatus::Running => return Ok(Stored::Running),
        JobStatus::Failed if error.as_deref() == Some(message.as_str()) => {
            return Ok(Stored::Already)
        }
        _ => {}
    }
    tx.execute(
        "UPDATE jobs SET status = ?5, error = ?1, attempts = attempts + 1, started_at = ?2,
            finished_at = ?3 WHERE id = ?4",
        params![
            message,
            p.started_at,
            p.finished_at,
            job_id,
            JobStatus::Failed
        ],
    )
    .map_err(e)?;
    tx.commit().map_err(e)?;
    Ok(Stored::Added)
}
