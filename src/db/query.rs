//! Read-only queries: status counts, the points of a sweep, and whole tables for export.

use rusqlite::types::Value;

use super::jobs::LABEL_SQL;
use super::{now, Db, DbError, JobStatus};

/// Job counts per status, for the whole database and per sweep, plus the running and failed jobs.
#[derive(Clone, Debug, Default)]
pub struct Status {
    /// (status, count) for every status present.
    pub counts: Vec<(JobStatus, i64)>,
    pub sweeps: Vec<SweepCounts>,
    pub running: Vec<RunningJob>,
    pub failed: Vec<FailedJob>,
    /// Pending chain jobs waiting for a predecessor that is pending or running.
    pub blocked: i64,
    /// Pending chain jobs behind a failed step: they run only after `--retry-failed`.
    pub stuck: i64,
}

#[derive(Clone, Debug)]
pub struct SweepCounts {
    pub id: i64,
    pub name: String,
    pub path: String,
    pub jobs: i64,
    pub pending: i64,
    pub running: i64,
    pub done: i64,
    pub failed: i64,
    pub interrupted: i64,
}

#[derive(Clone, Debug)]
pub struct RunningJob {
    pub id: i64,
    pub key: String,
    pub label: String,
    pub owner: String,
    pub progress_t: Option<f64>,
    pub t_end: f64,
    /// Seconds until the lease expires (negative: expired).
    pub lease_left_s: Option<f64>,
    pub attempts: i64,
    /// The owner ran on this host and its pid is gone (`sweep resume` takes the job at once).
    pub owner_dead: bool,
}

/// What is left of a set of jobs that is not done, and why (`sweep run`'s last line).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Outstanding {
    /// Jobs in the set.
    pub jobs: usize,
    pub done: usize,
    pub failed: usize,
    pub interrupted: usize,
    /// Running under an owner on this host whose pid is gone.
    pub dead_owner: usize,
    /// Running under an owner whose lease expired.
    pub expired: usize,
    /// Running under a live owner (another process, or another host within its lease), with
    /// the owners.
    pub elsewhere: usize,
    pub owners: Vec<String>,
    /// Pending chain steps behind a failed step (they run after `--retry-failed`).
    pub behind_failure: usize,
    /// Pending chain steps waiting for a step that is not done yet.
    pub waiting: usize,
    /// Pending jobs that could start now (a run stopped by `--max-jobs` or a signal).
    pub runnable: usize,
}

impl Outstanding {
    /// Every job of the set is done.
    pub fn complete(&self) -> bool {
        self.done == self.jobs
    }

    /// Jobs that are failed or stuck behind a failure.
    pub fn failures(&self) -> usize {
        self.failed + self.behind_failure
    }
}

#[derive(Clone, Debug)]
pub struct FailedJob {
    pub id: i64,
    pub key: String,
    pub label: String,
    pub attempts: i64,
    pub error: String,
}

/// One point of a sweep with its state and result.
#[derive(Clone, Debug)]
pub struct PointRow {
    pub point: i64,
    pub job_id: i64,
    pub key: String,
    pub status: JobStatus,
    pub label: String,
    pub chain: Option<(i64, i64)>,
    pub phi: Option<f64>,
    pub phi_err: Option<f64>,
    /// Whether `phi_err` is only a lower bound.
    pub phi_err_lower_bound: Option<bool>,
    pub phi_abs: Option<f64>,
    pub rolls: Option<i64>,
}

/// A query result: column names and rows of SQLite values.
#[derive(Clone, Debug, Default)]
pub struct Table {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<Value>>,
}

impl Db {
    pub fn status(&self) -> Result<Status, DbError> {
        let e = |e| self.err(e);
        let c = &self.conn;
        let mut st = c
            .prepare("SELECT status, count(*) FROM jobs GROUP BY status ORDER BY status")
            .map_err(e)?;
        let counts = st
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
            .map_err(e)?
            .collect::<Result<_, _>>()
            .map_err(e)?;
        let mut st = c
            .prepare(
                "SELECT s.id, s.name, s.path, count(j.id),
                    sum(j.status = ?1), sum(j.status = ?2), sum(j.status = ?3),
                    sum(j.status = ?4), sum(j.status = ?5)
                 FROM sweeps s LEFT JOIN sweep_jobs sj ON sj.sweep_id = s.id LEFT JOIN jobs j ON j.id = sj.job_id
                 GROUP BY s.id ORDER BY s.id",
            )
            .map_err(e)?;
        let sweeps = st
            .query_map(
                [
                    JobStatus::Pending,
                    JobStatus::Running,
                    JobStatus::Done,
                    JobStatus::Failed,
                    JobStatus::Interrupted,
                ],
                |r| {
                    Ok(SweepCounts {
                        id: r.get(0)?,
                        name: r.get(1)?,
                        path: r.get(2)?,
                        jobs: r.get(3)?,
                        pending: r.get::<_, Option<i64>>(4)?.unwrap_or(0),
                        running: r.get::<_, Option<i64>>(5)?.unwrap_or(0),
                        done: r.get::<_, Option<i64>>(6)?.unwrap_or(0),
                        failed: r.get::<_, Option<i64>>(7)?.unwrap_or(0),
                        interrupted: r.get::<_, Option<i64>>(8)?.unwrap_or(0),
                    })
                },
            )
            .map_err(e)?
            .collect::<Result<_, _>>()
            .map_err(e)?;
        let t = now();
        let mut st = c
            .prepare(&format!(
                "SELECT id, job_key, {LABEL_SQL}, coalesce(owner, '-'), progress_t, t_end, lease_until, attempts
                 FROM jobs WHERE status = ?1 ORDER BY id"
            ))
            .map_err(e)?;
        let running: Vec<RunningJob> = st
            .query_map([JobStatus::Running], |r| {
                Ok(RunningJob {
                    id: r.get(0)?,
                    key: r.get(1)?,
                    label: r.get(2)?,
                    owner: r.get(3)?,
                    progress_t: r.get(4)?,
                    t_end: r.get(5)?,
                    lease_left_s: r.get::<_, Option<f64>>(6)?.map(|l| l - t),
                    attempts: r.get(7)?,
                    owner_dead: false,
                })
            })
            .map_err(e)?
            .collect::<Result<_, _>>()
            .map_err(e)?;
        let mut st = c
            .prepare(&format!(
                "SELECT id, job_key, {LABEL_SQL}, attempts, coalesce(error, '') FROM jobs WHERE status = ?1 ORDER BY id"
            ))
            .map_err(e)?;
        let host = super::hostname();
        let running: Vec<RunningJob> = running
            .into_iter()
            .map(|r| RunningJob {
                owner_dead: super::owner_is_dead(&r.owner, &host),
                ..r
            })
            .collect();
        let failed = st
            .query_map([JobStatus::Failed], |r| {
                Ok(FailedJob {
                    id: r.get(0)?,
                    key: r.get(1)?,
                    label: r.get(2)?,
                    attempts: r.get(3)?,
                    error: r.get(4)?,
                })
            })
            .map_err(e)?
            .collect::<Result<_, _>>()
            .map_err(e)?;
        let stuck = c
            .query_row(
                "WITH RECURSIVE stuck(id) AS (
                    SELECT j.id FROM jobs j JOIN jobs p ON p.id = j.prev_job_id
                    WHERE j.status = ?1 AND p.status = ?2
                    UNION SELECT j.id FROM jobs j JOIN stuck s ON j.prev_job_id = s.id WHERE j.status = ?1)
                 SELECT count(*) FROM stuck",
                [JobStatus::Pending, JobStatus::Failed],
                |r| r.get(0),
            )
            .map_err(e)?;
        Ok(Status {
            counts,
            sweeps,
            running,
            failed,
            blocked: self.blocked_jobs()?,
            stuck,
        })
    }

    /// The points of a sweep (by name; the latest planned content of that name) with their state.
    pub fn points(&self, sweep: &str) -> Result<Vec<PointRow>, DbError> {
        let e = |e| self.err(e);
        let id: Option<i64> = self
            .conn
            .query_row(
                "SELECT max(id) FROM sweeps WHERE name = ?1 OR path = ?1",
                [sweep],
                |r| r.get(0),
            )
            .map_err(e)?;
        let id = id.ok_or_else(|| DbError::NoSuchJob(format!("sweep `{sweep}`")))?;
        let mut st = self
            .conn
            .prepare(&format!(
                "SELECT sj.point, j.id, j.job_key, j.status, {LABEL_SQL}, j.chain_id, j.chain_pos,
                    r.phi, r.phi_err, r.phi_abs, r.rolls, r.phi_err_lower_bound
                 FROM sweep_jobs sj JOIN jobs j ON j.id = sj.job_id LEFT JOIN results r ON r.job_id = j.id
                 WHERE sj.sweep_id = ?1 ORDER BY sj.point"
            ))
            .map_err(e)?;
        let rows = st
            .query_map([id], |r| {
                let chain: Option<i64> = r.get(5)?;
                let pos: Option<i64> = r.get(6)?;
                Ok(PointRow {
                    point: r.get(0)?,
                    job_id: r.get(1)?,
                    key: r.get(2)?,
                    status: r.get(3)?,
                    label: r.get(4)?,
                    chain: chain.zip(pos),
                    phi: r.get(7)?,
                    phi_err: r.get(8)?,
                    phi_abs: r.get(9)?,
                    rolls: r.get(10)?,
                    phi_err_lower_bound: r.get(11)?,
                })
            })
            .map_err(e)?
            .collect::<Result<_, _>>()
            .map_err(e)?;
        Ok(rows)
    }

    /// What is left of the jobs of `sweeps` (by name, their latest planned content; None: every
    /// job of the database) that is not done, and why.
    pub fn outstanding(&self, sweeps: Option<&[String]>) -> Result<Outstanding, DbError> {
        let e = |e| self.err(e);
        // (status, owner, lease_until, prev_job_id) of every job.
        let mut st = self
            .conn
            .prepare("SELECT id, status, owner, lease_until, prev_job_id FROM jobs")
            .map_err(e)?;
        type Row = (JobStatus, Option<String>, Option<f64>, Option<i64>);
        let all: std::collections::HashMap<i64, Row> = st
            .query_map([], |r| {
                Ok((r.get(0)?, (r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?)))
            })
            .map_err(e)?
            .collect::<Result<_, _>>()
            .map_err(e)?;
        let ids: Vec<i64> = match sweeps {
            None => all.keys().copied().collect(),
            Some(names) => {
                let mut ids = Vec::new();
                let mut st = self
                    .conn
                    .prepare(
                        "SELECT job_id FROM sweep_jobs WHERE sweep_id =
                            (SELECT max(id) FROM sweeps WHERE name = ?1 OR path = ?1)",
                    )
                    .map_err(e)?;
                for name in names {
                    let rows = st.query_map([name], |r| r.get(0)).map_err(e)?;
                    for id in rows {
                        ids.push(id.map_err(e)?);
                    }
                }
                ids.sort_unstable();
                ids.dedup();
                ids
            }
        };
        let host = super::hostname();
        let t = now();
        let mut out = Outstanding {
            jobs: ids.len(),
            ..Outstanding::default()
        };
        // Whether a pending job's chain has a failed step before it.
        let behind_failure = |mut id: i64| {
            while let Some((_, _, _, Some(prev))) = all.get(&id) {
                match all.get(prev).map(|p| p.0) {
                    Some(JobStatus::Failed) => return true,
                    Some(JobStatus::Done) | None => return false,
                    Some(_) => id = *prev,
                }
            }
            false
        };
        for id in ids {
            let Some((status, owner, lease, prev)) = all.get(&id) else {
                continue;
            };
            match status {
                JobStatus::Done => out.done += 1,
                JobStatus::Failed => out.failed += 1,
                JobStatus::Interrupted => out.interrupted += 1,
                JobStatus::Running => {
                    let owner = owner.as_deref().unwrap_or("-");
                    if super::owner_is_dead(owner, &host) {
                        out.dead_owner += 1;
                    } else if lease.is_none_or(|l| l < t) {
                        out.expired += 1;
                    } else {
                        out.elsewhere += 1;
                        if !out.owners.iter().any(|o| o == owner) {
                            out.owners.push(owner.to_string());
                        }
                    }
                }
                JobStatus::Pending => {
                    let prev_done =
                        prev.is_none_or(|p| all.get(&p).is_none_or(|p| p.0 == JobStatus::Done));
                    if prev_done {
                        out.runnable += 1;
                    } else if behind_failure(id) {
                        out.behind_failure += 1;
                    } else {
                        out.waiting += 1;
                    }
                }
            }
        }
        out.owners.sort();
        Ok(out)
    }

    /// The rows of the jobs `ids` (in that order; `point` is the position in `ids`) with their
    /// state and result.
    pub fn job_rows(&self, ids: &[i64]) -> Result<Vec<PointRow>, DbError> {
        let e = |e| self.err(e);
        let mut st = self
            .conn
            .prepare(&format!(
                "SELECT j.id, j.job_key, j.status, {LABEL_SQL}, j.chain_id, j.chain_pos,
                    r.phi, r.phi_err, r.phi_abs, r.rolls, r.phi_err_lower_bound
                 FROM jobs j LEFT JOIN results r ON r.job_id = j.id WHERE j.id = ?1"
            ))
            .map_err(e)?;
        let mut rows = Vec::with_capacity(ids.len());
        for (point, id) in ids.iter().enumerate() {
            let row = st
                .query_row([id], |r| {
                    let chain: Option<i64> = r.get(4)?;
                    let pos: Option<i64> = r.get(5)?;
                    Ok(PointRow {
                        point: point as i64,
                        job_id: r.get(0)?,
                        key: r.get(1)?,
                        status: r.get(2)?,
                        label: r.get(3)?,
                        chain: chain.zip(pos),
                        phi: r.get(6)?,
                        phi_err: r.get(7)?,
                        phi_abs: r.get(8)?,
                        rolls: r.get(9)?,
                        phi_err_lower_bound: r.get(10)?,
                    })
                })
                .map_err(e)?;
            rows.push(row);
        }
        Ok(rows)
    }

    /// Runs a read-only query and returns every row.
    pub fn table(&self, sql: &str, params: &[&dyn rusqlite::ToSql]) -> Result<Table, DbError> {
        let e = |e| self.err(e);
        let mut st = self.conn.prepare(sql).map_err(e)?;
        let columns: Vec<String> = st.column_names().iter().map(|s| s.to_string()).collect();
        let n = columns.len();
        let rows = st
            .query_map(params, |r| {
                (0..n)
                    .map(|i| r.get::<_, Value>(i))
                    .collect::<Result<Vec<_>, _>>()
            })
            .map_err(e)?
            .collect::<Result<_, _>>()
            .map_err(e)?;
        Ok(Table { columns, rows })
    }
}
