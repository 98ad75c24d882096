//! Read-only queries: status counts, the points of a sweep, and whole tables for export.

use rusqlite::types::Value;

use super::jobs::LABEL_SQL;
use super::{now, Db, DbError};

/// Job counts per status, for the whole database and per sweep, plus the running and failed jobs.
#[derive(Clone, Debug, Default)]
pub struct Status {
    /// (status, count) for every status present.
    pub counts: Vec<(String, i64)>,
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
    pub status: String,
    pub label: String,
    pub chain: Option<(i64, i64)>,
    pub phi: Option<f64>,
    pub phi_err: Option<f64>,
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
                    sum(j.status = 'pending'), sum(j.status = 'running'), sum(j.status = 'done'),
                    sum(j.status = 'failed'), sum(j.status = 'interrupted')
                 FROM sweeps s LEFT JOIN sweep_jobs sj ON sj.sweep_id = s.id LEFT JOIN jobs j ON j.id = sj.job_id
                 GROUP BY s.id ORDER BY s.id",
            )
            .map_err(e)?;
        let sweeps = st
            .query_map([], |r| {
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
            })
            .map_err(e)?
            .collect::<Result<_, _>>()
            .map_err(e)?;
        let t = now();
        let mut st = c
            .prepare(&format!(
                "SELECT id, job_key, {LABEL_SQL}, coalesce(owner, '-'), progress_t, t_end, lease_until, attempts
                 FROM jobs WHERE status = 'running' ORDER BY id"
            ))
            .map_err(e)?;
        let running = st
            .query_map([], |r| {
                Ok(RunningJob {
                    id: r.get(0)?,
                    key: r.get(1)?,
                    label: r.get(2)?,
                    owner: r.get(3)?,
                    progress_t: r.get(4)?,
                    t_end: r.get(5)?,
                    lease_left_s: r.get::<_, Option<f64>>(6)?.map(|l| l - t),
                    attempts: r.get(7)?,
                })
            })
            .map_err(e)?
            .collect::<Result<_, _>>()
            .map_err(e)?;
        let mut st = c
            .prepare(&format!(
                "SELECT id, job_key, {LABEL_SQL}, attempts, coalesce(error, '') FROM jobs WHERE status = 'failed' ORDER BY id"
            ))
            .map_err(e)?;
        let failed = st
            .query_map([], |r| {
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
                    WHERE j.status = 'pending' AND p.status = 'failed'
                    UNION SELECT j.id FROM jobs j JOIN stuck s ON j.prev_job_id = s.id WHERE j.status = 'pending')
                 SELECT count(*) FROM stuck",
                [],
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
                    r.phi, r.phi_err, r.phi_abs, r.rolls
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
                })
            })
            .map_err(e)?
            .collect::<Result<_, _>>()
            .map_err(e)?;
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
