//! What the database holds for a claim: each planned job's state and measurement, and a
//! boundary's row. The only module of `reproduce` that reads the database.

use rusqlite::OptionalExtension;

use crate::db::{Db, DbError, JobStatus};
use crate::observe::{Fields, SubWindow};
use crate::plan::PlannedJob;
use crate::refine::search::Status;
use crate::refine::store::{self, BoundaryRow, OpenSide};
use crate::refine::systematic::{definitions, systematic, Systematic, DEFAULT_MIN_AMPLITUDE};
use crate::refine::Refinement;

/// One job of a claim, as the database has it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JobEvidence {
    pub seed: u64,
    /// None: not in the database (never planned there).
    pub status: Option<JobStatus>,
    pub phi: Option<f64>,
    pub phi_err: Option<f64>,
    /// Whether `phi_err` is only a lower bound.
    pub phi_err_lower_bound: bool,
    pub rolls: Option<i64>,
    pub subwindows: Vec<SubWindow>,
    /// Loaded only for the measures that need them.
    pub fields: Option<Fields>,
    /// The realised R of the job (`plan::Numbers::big_r`).
    pub big_r: f64,
    pub lz: f64,
    /// `key = value` of the job's grid point.
    pub label: String,
}

impl JobEvidence {
    pub fn done(&self) -> bool {
        self.status == Some(JobStatus::Done)
    }
}

/// The evidence of `job` (its fields too with `with_fields`).
pub fn job(db: &Db, job: &PlannedJob, with_fields: bool) -> Result<JobEvidence, DbError> {
    let row = db
        .conn()
        .query_row(
            "SELECT j.status, r.phi, r.phi_err, r.rolls, m.phi_series_json,
                    CASE WHEN ?2 THEN m.fields_json END, r.phi_err_lower_bound
             FROM jobs j LEFT JOIN results r ON r.job_id = j.id
             LEFT JOIN measurements m ON m.job_id = j.id WHERE j.job_key = ?1",
            rusqlite::params![job.key, with_fields],
            |r| {
                Ok((
                    r.get::<_, JobStatus>(0)?,
                    r.get::<_, Option<f64>>(1)?,
                    r.get::<_, Option<f64>>(2)?,
                    r.get::<_, Option<i64>>(3)?,
                    r.get::<_, Option<String>>(4)?,
                    r.get::<_, Option<String>>(5)?,
                    r.get::<_, Option<bool>>(6)?.unwrap_or(false),
                ))
            },
        )
        .optional()
        .map_err(|e| DbError::from_sqlite(db.path(), e))?;
    let mut ev = JobEvidence {
        seed: job.seed,
        big_r: job.numbers.big_r,
        lz: job.scene.box_.lz,
        label: job.label.clone(),
        ..JobEvidence::default()
    };
    if let Some((status, phi, phi_err, rolls, series, fields, lower_bound)) = row {
        ev.status = Some(status);
        ev.phi = phi;
        ev.phi_err = phi_err;
        ev.phi_err_lower_bound = lower_bound;
        ev.rolls = rolls;
        ev.subwindows = series
            .and_then(|s| serde_json::from_str(&s).ok())
            .unwrap_or_default();
        ev.fields = fields.and_then(|s| serde_json::from_str(&s).ok());
    }
    Ok(ev)
}

/// A boundary as the database has it.
#[derive(Clone, Debug, PartialEq)]
pub struct BoundaryEvidence {
    /// `boundaries.status` (None: not registered).
    pub status: Option<Status>,
    pub interval: BoundaryInterval,
    pub jobs: i64,
    pub cpu_s: f64,
    pub note: Option<String>,
    /// Once settled: the threshold under each class definition (`refine::systematic`).
    pub systematic: Option<Systematic>,
}

impl BoundaryEvidence {
    /// Registered and no longer running: a claim on it can be evaluated.
    pub fn settled(&self) -> bool {
        self.status.is_some_and(|s| s != Status::Running)
    }
}

/// What a boundary's row says of where the threshold is.
#[derive(Clone, Debug, PartialEq)]
pub enum BoundaryInterval {
    /// The ensemble estimate with its 95 % interval, from `runs` runs.
    Ensemble {
        estimate: f64,
        ci: [f64; 2],
        runs: i64,
    },
    /// The ensemble estimate with a 95 % interval open on a side (`ci_open`): that side is only
    /// a bound at the bracket's end, taken as unbounded (None).
    Bound {
        estimate: f64,
        ci: [Option<f64>; 2],
        runs: i64,
    },
    /// One realisation's bracket [lo, hi] only.
    Bracket([f64; 2]),
    /// Not known: not located yet, or both ends of the bracket fell in one class.
    None,
}

/// The boundary `index` of refinement `r`.
pub fn boundary(db: &Db, r: &Refinement, index: usize) -> Result<BoundaryEvidence, DbError> {
    let missing = BoundaryEvidence {
        status: None,
        interval: BoundaryInterval::None,
        jobs: 0,
        cpu_s: 0.0,
        note: None,
        systematic: None,
    };
    let Some(ids) = store::registered(db, r)? else {
        return Ok(missing);
    };
    let Some(&id) = ids.get(index) else {
        return Ok(missing);
    };
    let Some(row) = store::boundary(db, id)? else {
        return Ok(missing);
    };
    let status = row.status.clone().map_err(|name| DbError::NotSweep {
        path: db.path().into(),
        why: format!("boundary {id} has the unknown status `{name}`"),
    })?;
    // An unbracketed boundary's [lo, hi] holds no threshold: both ends fell in one class.
    let interval = if status == Status::Unbracketed {
        BoundaryInterval::None
    } else {
        interval(&row)
    };
    let systematic = if status == Status::Running {
        None
    } else {
        let a_min = r.section.min_amplitude.unwrap_or(DEFAULT_MIN_AMPLITUDE);
        Some(systematic(
            &r.boundaries[index].search,
            r.transition,
            &store::probes(db, id)?,
            &definitions(r.transition, a_min),
        ))
    };
    Ok(BoundaryEvidence {
        status: Some(status),
        interval,
        jobs: row.jobs,
        cpu_s: row.cpu_s,
        note: row.note,
        systematic,
    })
}

/// The threshold a boundary row gives: the ensemble estimate and its 95 % interval where the
/// refinement fitted one with a closed interval, a bound where the bracket cut one side, else
/// the one-realisation bracket `[lo, hi]` (on which no verdict rests).
fn interval(row: &BoundaryRow) -> BoundaryInterval {
    match (row.fit, row.ci_open) {
        (Some(f), None) => BoundaryInterval::Ensemble {
            estimate: f.estimate,
            ci: f.ci,
            runs: f.runs,
        },
        (Some(f), Some(side)) if side != OpenSide::Both => BoundaryInterval::Bound {
            estimate: f.estimate,
            ci: if side == OpenSide::Lo {
                [None, Some(f.ci[1])]
            } else {
                [Some(f.ci[0]), None]
            },
            runs: f.runs,
        },
        _ => match (row.lo, row.hi) {
            (Some(lo), Some(hi)) => BoundaryInterval::Bracket([lo, hi]),
            _ => BoundaryInterval::None,
        },
    }
}

/// Wall and CPU time of a set of jobs: (first start to last finish, summed run walls).
pub fn times(db: &Db, keys: &[&str]) -> Result<(f64, f64), DbError> {
    let e = |e| DbError::from_sqlite(db.path(), e);
    let mut st = db
        .conn()
        .prepare(
            "SELECT j.started_at, j.finished_at, r.wall_s FROM jobs j
             LEFT JOIN results r ON r.job_id = j.id WHERE j.job_key = ?1",
        )
        .map_err(e)?;
    let (mut first, mut last, mut cpu) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    for k in keys {
        let row: Option<(Option<f64>, Option<f64>, Option<f64>)> = st
            .query_row([k], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
            .optional()
            .map_err(e)?;
        if let Some((s, f, w)) = row {
            if let Some(s) = s {
                first = first.min(s);
            }
            if let Some(f) = f {
                last = last.max(f);
            }
            cpu += w.unwrap_or(0.0);
        }
    }
    let wall = if last >= first { last - first } else { 0.0 };
    Ok((wall, cpu))
}
