//! The refinement's rows: `refinements`, `boundaries` and `boundary_probes` (schema.sql), read
//! and written through the job database's connection, one transaction per write.

use std::collections::BTreeMap;

use rusqlite::{params, OptionalExtension};

use super::amplitude::AmplitudeFit;
use super::search::{Assessment, Status};
use super::Refinement;
use crate::db::{now, Db, DbError, JobStatus};
use crate::observe::SubWindow;
use crate::observe::{Evidence, Strength};

/// What `sweep export --what boundaries` selects: the keys refine, parameter, transition,
/// edge, fixed, lo, hi, lo_class, hi_class, status, jobs, cpu_s, estimate, ci_lo, ci_hi,
/// ci_open, band_lo, band_hi, separated, runs, undecided, amplitude_estimate, amplitude_ci_lo,
/// amplitude_ci_hi, amplitude_runs, note.
pub const EXPORT_SQL: &str =
    "SELECT refine, parameter, transition, edge, fixed, lo, hi, lo_class, \
    hi_class, status, jobs, cpu_s, estimate, ci_lo, ci_hi, ci_open, band_lo, band_hi, \
    separated, runs, undecided, amplitude_estimate, amplitude_ci_lo, amplitude_ci_hi, \
    amplitude_runs, note FROM boundary_intervals";

/// A boundary as stored (the `boundary_intervals` view): the one reading of a boundary's row,
/// for its claims (`reproduce::evidence`) and its figures.
#[derive(Clone, Debug, PartialEq)]
pub struct BoundaryRow {
    pub id: i64,
    pub refine: String,
    pub parameter: String,
    pub transition: String,
    pub edge: String,
    /// The `across` coordinates.
    pub fixed: BTreeMap<String, f64>,
    pub lo: Option<f64>,
    pub hi: Option<f64>,
    /// Err: a status this build does not know (a newer database), by its stored name.
    pub status: Result<Status, String>,
    /// The ensemble fit (None before both classes are seen).
    pub fit: Option<StoredFit>,
    /// The side of the interval the bracket cut (`ci_open`): that side is only a bound.
    pub ci_open: Option<OpenSide>,
    /// Jobs and summed CPU seconds the boundary's probes took.
    pub jobs: i64,
    pub cpu_s: f64,
    pub note: Option<String>,
    /// The refinement's `log`: its fit is a logistic in ln x.
    pub log: bool,
}

/// A boundary's stored ensemble fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StoredFit {
    pub estimate: f64,
    /// The 95 % interval.
    pub ci: [f64; 2],
    /// The transition band, P = 0.1 to 0.9 (None where the fit left it undefined).
    pub band: Option<[f64; 2]>,
    /// Realisations the fit rests on.
    pub runs: i64,
}

/// The side of an interval that the bracket's end cut (`boundaries.ci_open`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OpenSide {
    Lo,
    Hi,
    Both,
}

impl OpenSide {
    /// The side open for a fit open below (`lo`) and above (`hi`); None when closed.
    pub fn of(lo: bool, hi: bool) -> Option<Self> {
        match (lo, hi) {
            (true, true) => Some(Self::Both),
            (true, false) => Some(Self::Lo),
            (false, true) => Some(Self::Hi),
            (false, false) => None,
        }
    }

    /// The name stored in `boundaries.ci_open`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Lo => "lo",
            Self::Hi => "hi",
            Self::Both => "both",
        }
    }

    fn from_name(name: &str) -> Option<Self> {
        [Self::Lo, Self::Hi, Self::Both]
            .into_iter()
            .find(|s| s.name() == name)
    }
}

/// `refine.log` of a stored refine file's text.
fn log_of(text: &str) -> bool {
    toml::from_str::<toml::Table>(text)
        .ok()
        .and_then(|t| t.get("refine")?.get("log")?.as_bool())
        .unwrap_or(false)
}

/// The columns [`boundary_row`] reads, from `boundary_intervals` and the refinement's text.
const BOUNDARY_ROW_SQL: &str =
    "SELECT i.boundary_id, i.refine, i.parameter, i.transition, i.edge, i.fixed, i.lo, i.hi,
            i.status, i.estimate, i.ci_lo, i.ci_hi, i.band_lo, i.band_hi, i.runs, i.ci_open,
            i.jobs, i.cpu_s, i.note, f.text
     FROM boundary_intervals i JOIN boundaries b ON b.id = i.boundary_id
          JOIN refinements f ON f.id = b.refinement_id";

fn boundary_row(r: &rusqlite::Row) -> rusqlite::Result<BoundaryRow> {
    let fixed: String = r.get(5)?;
    let fit = match (r.get(9)?, r.get(10)?, r.get(11)?, r.get(14)?) {
        (Some(estimate), Some(lo), Some(hi), Some(runs)) => Some(StoredFit {
            estimate,
            ci: [lo, hi],
            band: match (r.get(12)?, r.get(13)?) {
                (Some(a), Some(b)) => Some([a, b]),
                _ => None,
            },
            runs,
        }),
        _ => None,
    };
    Ok(BoundaryRow {
        id: r.get(0)?,
        refine: r.get(1)?,
        parameter: r.get(2)?,
        transition: r.get(3)?,
        edge: r.get(4)?,
        fixed: serde_json::from_str(&fixed).unwrap_or_default(),
        lo: r.get(6)?,
        hi: r.get(7)?,
        status: {
            let name: String = r.get(8)?;
            Status::from_name(&name).ok_or(name)
        },
        fit,
        ci_open: r
            .get::<_, Option<String>>(15)?
            .and_then(|s| OpenSide::from_name(&s)),
        jobs: r.get(16)?,
        cpu_s: r.get(17)?,
        note: r.get(18)?,
        log: log_of(&r.get::<_, String>(19)?),
    })
}

/// Every boundary of the latest refinement of each name (an edited refine file's earlier
/// boundaries stay in the database, but are not read here).
pub fn latest_boundaries(db: &Db) -> Result<Vec<BoundaryRow>, DbError> {
    let e = sql(db);
    let c = db.conn();
    let mut st = c
        .prepare(&format!(
            "{BOUNDARY_ROW_SQL}
             WHERE b.refinement_id = (SELECT max(f.id) FROM refinements f WHERE f.name = i.refine)"
        ))
        .map_err(&e)?;
    let rows = st
        .query_map([], boundary_row)
        .map_err(&e)?
        .collect::<Result<_, _>>()
        .map_err(&e)?;
    Ok(rows)
}

/// The boundary row `id` (None: no such row).
pub fn boundary(db: &Db, id: i64) -> Result<Option<BoundaryRow>, DbError> {
    db.conn()
        .query_row(
            &format!("{BOUNDARY_ROW_SQL} WHERE i.boundary_id = ?1"),
            [id],
            boundary_row,
        )
        .optional()
        .map_err(sql(db))
}

/// How a probe's job stands in the database.
#[derive(Clone, Debug, PartialEq)]
pub enum JobState {
    Done,
    Failed(String),
    /// Pending, running or interrupted.
    Unfinished,
}

/// A probe as stored: where it stands (value, seed, segment, end), its job and what it
/// measured. `Rule::probe` classifies it.
#[derive(Clone, Debug)]
pub struct ProbeRow {
    pub job_id: i64,
    pub value: f64,
    pub seed: u64,
    pub segment: usize,
    pub end: bool,
    pub job: JobState,
    pub evidence: Evidence,
    /// The amplitude of the mean flow (None without Phi or a temperature).
    pub strength: Option<Strength>,
    pub wall_s: f64,
}

/// The strength of a job's flow from its Phi, error, temperature and species.
fn strength_of(
    phi: Option<f64>,
    phi_err: Option<f64>,
    temperature: Option<f64>,
    species: (i64, i64, f64, Option<f64>),
) -> Option<Strength> {
    let (n1, n2, m1, m2) = species;
    let n = (n1 + n2) as f64;
    let mass = (n1 as f64 * m1 + n2 as f64 * m2.unwrap_or(0.0)) / n;
    Strength::of(phi?, phi_err?, temperature?, mass)
}

/// The SQL columns `strength_of` reads, after the others: `r.temperature, j.n1, j.n2,
/// j.mass1, j.mass2`.
const STRENGTH_COLUMNS: &str = "r.temperature, j.n1, j.n2, j.mass1, j.mass2";

/// `strength_of` for a row whose columns from `first` on are `STRENGTH_COLUMNS`.
fn row_strength(
    r: &rusqlite::Row,
    first: usize,
    phi: Option<f64>,
    phi_err: Option<f64>,
) -> rusqlite::Result<Option<Strength>> {
    Ok(strength_of(
        phi,
        phi_err,
        r.get(first)?,
        (
            r.get(first + 1)?,
            r.get(first + 2)?,
            r.get(first + 3)?,
            r.get(first + 4)?,
        ),
    ))
}

/// Phi of each sub-window from `measurements.phi_series_json` (none when absent or unreadable).
fn subwindow_phis(series: Option<String>) -> Vec<f64> {
    series
        .and_then(|s| serde_json::from_str::<Vec<SubWindow>>(&s).ok())
        .map(|v| v.into_iter().map(|w| w.phi).collect())
        .unwrap_or_default()
}

fn sql(db: &Db) -> impl Fn(rusqlite::Error) -> DbError + '_ {
    |e| DbError::from_sqlite(db.path(), e)
}

/// Records the refinement and its boundaries (idempotent); returns the boundaries' ids in the
/// order of `r.boundaries`.
pub fn register(db: &Db, r: &Refinement) -> Result<Vec<i64>, DbError> {
    let e = sql(db);
    let tx = db.conn().unchecked_transaction().map_err(&e)?;
    tx.execute(
        "INSERT INTO refinements (name, path, content_hash, text, planned_at) VALUES (?1, ?2, ?3, ?4, ?5)
         ON CONFLICT (path, content_hash) DO NOTHING",
        params![r.name, r.path.to_string_lossy(), r.content_hash, r.text, now()],
    )
    .map_err(&e)?;
    let rid: i64 = tx
        .query_row(
            "SELECT id FROM refinements WHERE path = ?1 AND content_hash = ?2",
            params![r.path.to_string_lossy(), r.content_hash],
            |row| row.get(0),
        )
        .map_err(&e)?;
    let mut ids = Vec::new();
    for b in &r.boundaries {
        tx.execute(
            "INSERT INTO boundaries (refinement_id, parameter, transition, edge, fixed_json, lo, hi, status, updated_at)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, 'running', ?8) ON CONFLICT DO NOTHING",
            params![
                rid,
                r.section.parameter,
                r.transition.name(),
                b.edge.name(),
                b.fixed_json(),
                b.search.lo,
                b.search.hi,
                now()
            ],
        )
        .map_err(&e)?;
        ids.push(
            tx.query_row(
                "SELECT id FROM boundaries WHERE refinement_id = ?1 AND edge = ?2 AND fixed_json = ?3",
                params![rid, b.edge.name(), b.fixed_json()],
                |row| row.get(0),
            )
            .map_err(&e)?,
        );
    }
    tx.commit().map_err(&e)?;
    Ok(ids)
}

/// The boundary ids of a refinement already in the database (None: not registered).
pub fn registered(db: &Db, r: &Refinement) -> Result<Option<Vec<i64>>, DbError> {
    let e = sql(db);
    let rid: Option<i64> = db
        .conn()
        .query_row(
            "SELECT id FROM refinements WHERE path = ?1 AND content_hash = ?2",
            params![r.path.to_string_lossy(), r.content_hash],
            |row| row.get(0),
        )
        .optional()
        .map_err(&e)?;
    let Some(rid) = rid else { return Ok(None) };
    let mut ids = Vec::new();
    for b in &r.boundaries {
        let id: Option<i64> = db
            .conn()
            .query_row(
                "SELECT id FROM boundaries WHERE refinement_id = ?1 AND edge = ?2 AND fixed_json = ?3",
                params![rid, b.edge.name(), b.fixed_json()],
                |row| row.get(0),
            )
            .optional()
            .map_err(&e)?;
        match id {
            Some(id) => ids.push(id),
            None => return Ok(None),
        }
    }
    Ok(Some(ids))
}

/// The stored refine files with a boundary still running: (path, text).
pub fn unfinished(db: &Db) -> Result<Vec<(String, String)>, DbError> {
    let e = sql(db);
    let mut st = db
        .conn()
        .prepare(
            "SELECT f.path, f.text FROM refinements f WHERE EXISTS
               (SELECT 1 FROM boundaries b WHERE b.refinement_id = f.id AND b.status = 'running')
             ORDER BY f.id",
        )
        .map_err(&e)?;
    let rows = st
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
        .map_err(&e)?
        .collect::<Result<_, _>>()
        .map_err(&e)?;
    Ok(rows)
}

/// The probes of a boundary, classified by `rule` (a transition, with or without the strength
/// criterion).
pub fn probes(db: &Db, boundary: i64) -> Result<Vec<ProbeRow>, DbError> {
    let e = sql(db);
    let mut st = db
        .conn()
        .prepare(&format!(
            "SELECT p.job_id, p.value, p.seed, p.segment, p.is_end, j.status, j.error,
                    r.phi, r.phi_err, r.rolls, m.phi_series_json, r.wall_s,
                    r.phi_err_lower_bound, {STRENGTH_COLUMNS}
             FROM boundary_probes p JOIN jobs j ON j.id = p.job_id
             LEFT JOIN results r ON r.job_id = j.id LEFT JOIN measurements m ON m.job_id = j.id
             WHERE p.boundary_id = ?1 ORDER BY p.job_id"
        ))
        .map_err(&e)?;
    let rows = st
        .query_map([boundary], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                r.get::<_, f64>(1)?,
                r.get::<_, i64>(2)?,
                r.get::<_, i64>(3)?,
                r.get::<_, i64>(4)?,
                r.get::<_, String>(5)?,
                r.get::<_, Option<String>>(6)?,
                r.get::<_, Option<f64>>(7)?,
                r.get::<_, Option<f64>>(8)?,
                r.get::<_, Option<i64>>(9)?,
                r.get::<_, Option<String>>(10)?,
                r.get::<_, Option<f64>>(11)?,
                r.get::<_, Option<bool>>(12)?.unwrap_or(false),
                row_strength(r, 13, r.get(7)?, r.get(8)?)?,
            ))
        })
        .map_err(&e)?
        .collect::<Result<Vec<_>, _>>()
        .map_err(&e)?;
    Ok(rows
        .into_iter()
        .map(
            |(
                job_id,
                value,
                seed,
                segment,
                is_end,
                status,
                error,
                phi,
                phi_err,
                rolls,
                series,
                wall,
                phi_err_lower_bound,
                strength,
            )| {
                let subwindows = subwindow_phis(series);
                let evidence = Evidence {
                    phi,
                    phi_err,
                    phi_err_lower_bound,
                    rolls,
                    subwindows,
                };
                let job = match status.as_str() {
                    "done" => JobState::Done,
                    "failed" => JobState::Failed(error.unwrap_or_default()),
                    _ => JobState::Unfinished,
                };
                ProbeRow {
                    job_id,
                    value,
                    seed: seed as u64,
                    segment: segment as usize,
                    end: is_end != 0,
                    job,
                    evidence,
                    strength,
                    wall_s: wall.unwrap_or(0.0),
                }
            },
        )
        .collect())
}

/// Links planned jobs to a boundary: (job id, value, seed, segment, is_end).
pub fn add_probes(
    db: &Db,
    boundary: i64,
    rows: &[(i64, f64, u64, usize, bool)],
) -> Result<(), DbError> {
    let e = sql(db);
    let tx = db.conn().unchecked_transaction().map_err(&e)?;
    for &(job, value, seed, segment, end) in rows {
        tx.execute(
            "INSERT INTO boundary_probes (boundary_id, job_id, value, seed, segment, is_end)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6) ON CONFLICT DO NOTHING",
            params![
                boundary,
                job,
                value,
                seed as i64,
                segment as i64,
                end as i64
            ],
        )
        .map_err(&e)?;
    }
    tx.commit().map_err(&e)?;
    Ok(())
}

/// The id of the job with this key.
pub fn job_id(db: &Db, key: &str) -> Result<i64, DbError> {
    db.conn()
        .query_row("SELECT id FROM jobs WHERE job_key = ?1", [key], |r| {
            r.get(0)
        })
        .map_err(sql(db))
}

/// Writes a boundary's summary row: its bracket, status, ensemble fit and the onset from the
/// amplitude.
pub fn update(
    db: &Db,
    boundary: i64,
    a: &Assessment,
    amp: Option<&AmplitudeFit>,
    jobs: usize,
    cpu_s: f64,
) -> Result<(), DbError> {
    let f = a.fit.as_ref();
    let ci_open = f.and_then(|f| OpenSide::of(f.open_lo, f.open_hi).map(OpenSide::name));
    db.conn()
        .execute(
            "UPDATE boundaries SET lo = ?2, hi = ?3, lo_class = ?4, hi_class = ?5, status = ?6,
                 jobs = ?7, cpu_s = ?8, note = ?9, updated_at = ?10, estimate = ?11, ci_lo = ?12,
                 ci_hi = ?13, ci_open = ?14, band_lo = ?15, band_hi = ?16, separated = ?17,
                 runs = ?18, undecided = ?19, amplitude_estimate = ?20, amplitude_ci_lo = ?21,
                 amplitude_ci_hi = ?22, amplitude_runs = ?23
             WHERE id = ?1",
            params![
                boundary,
                a.lo,
                a.hi,
                a.lo_class.map(|c| c.name()),
                a.hi_class.map(|c| c.name()),
                a.status.name(),
                jobs as i64,
                cpu_s,
                (!a.note.is_empty()).then_some(a.note.as_str()),
                now(),
                f.map(|f| f.estimate),
                f.map(|f| f.ci_lo),
                f.map(|f| f.ci_hi),
                ci_open,
                f.map(|f| f.band_lo),
                f.map(|f| f.band_hi),
                f.map(|f| i64::from(f.separated)),
                f.map_or(0, |f| f.runs as i64),
                a.undecided as i64,
                amp.map(|f| f.onset),
                amp.map(|f| f.ci_lo),
                amp.map(|f| f.ci_hi),
                amp.map(|f| f.points as i64),
            ],
        )
        .map_err(sql(db))?;
    Ok(())
}

/// Pending jobs in the database (any sweep's).
pub fn pending_jobs(db: &Db) -> Result<i64, DbError> {
    db.conn()
        .query_row(
            "SELECT count(*) FROM jobs WHERE status = ?1",
            [JobStatus::Pending],
            |r| r.get(0),
        )
        .map_err(sql(db))
}

/// A finished job of a sweep as `sweep refine --verdicts` reads it.
#[derive(Clone, Debug)]
pub struct SweepJob {
    pub id: i64,
    /// R, F_r (infinite without gravity), K and chi.
    pub point: [f64; 4],
    pub seed: u64,
    pub evidence: Evidence,
    pub strength: Option<Strength>,
}

/// Every finished job of sweep `sweep` (by name), ordered by K, chi, F_r, R, seed.
pub fn sweep_jobs(db: &Db, sweep: &str) -> Result<Vec<SweepJob>, DbError> {
    let e = sql(db);
    let mut st = db
        .conn()
        .prepare(&format!(
            "SELECT DISTINCT j.id, j.R, j.F_r, j.K, j.chi, j.seed, r.phi, r.phi_err, r.rolls,
                    m.phi_series_json, r.phi_err_lower_bound, {STRENGTH_COLUMNS}
             FROM sweeps s JOIN sweep_jobs sj ON sj.sweep_id = s.id JOIN jobs j ON j.id = sj.job_id
             JOIN results r ON r.job_id = j.id LEFT JOIN measurements m ON m.job_id = j.id
             WHERE s.name = ?1 AND j.status = ?2 ORDER BY j.K, j.chi, j.F_r, j.R, j.seed, j.id"
        ))
        .map_err(&e)?;
    let rows = st
        .query_map(params![sweep, JobStatus::Done], |r| {
            Ok(SweepJob {
                id: r.get(0)?,
                point: [
                    r.get::<_, f64>(1)?,
                    r.get::<_, Option<f64>>(2)?.unwrap_or(f64::INFINITY),
                    r.get::<_, f64>(3)?,
                    r.get::<_, f64>(4)?,
                ],
                seed: r.get::<_, i64>(5)? as u64,
                evidence: Evidence {
                    phi: r.get(6)?,
                    phi_err: r.get(7)?,
                    phi_err_lower_bound: r.get::<_, Option<bool>>(10)?.unwrap_or(false),
                    rolls: r.get(8)?,
                    subwindows: subwindow_phis(r.get(9)?),
                },
                strength: row_strength(r, 11, r.get(6)?, r.get(7)?)?,
            })
        })
        .map_err(&e)?
        .collect::<Result<Vec<_>, _>>()
        .map_err(&e)?;
    Ok(rows)
}

/// Whether a probe of these boundaries has a job that has not ended (pending, running or
/// interrupted): their refinement's round is still in flight.
pub fn in_flight(db: &Db, boundaries: &[i64]) -> Result<bool, DbError> {
    let e = sql(db);
    for &b in boundaries {
        let n: i64 = db
            .conn()
            .query_row(
                "SELECT count(*) FROM boundary_probes p JOIN jobs j ON j.id = p.job_id
                 WHERE p.boundary_id = ?1 AND j.status NOT IN (?2, ?3)",
                params![b, JobStatus::Done, JobStatus::Failed],
                |r| r.get(0),
            )
            .map_err(&e)?;
        if n > 0 {
            return Ok(true);
        }
    }
    Ok(false)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stored_refinement_is_logarithmic_only_when_it_says_so() {
        assert!(log_of("[refine]\nlog = true\n"));
        assert!(!log_of("[refine]\nlog = false\n"));
        assert!(!log_of("[refine]\nname = \"x\"\n"));
        assert!(!log_of("not toml ["));
    }

    #[test]
    fn an_open_side_is_stored_and_read_as_the_schema_names_it() {
        assert_eq!(OpenSide::of(false, false), None);
        for (lo, hi, name) in [
            (true, false, "lo"),
            (false, true, "hi"),
            (true, true, "both"),
        ] {
            let side = OpenSide::of(lo, hi).unwrap();
            assert_eq!(side.name(), name);
            assert_eq!(OpenSide::from_name(name), Some(side));
        }
        assert_eq!(OpenSide::from_name("neither"), None);
    }
}
