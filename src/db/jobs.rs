//! The life of a job in the database: planned (pending), claimed (running, with an owner and a
//! lease the owner renews), checkpointed, and finished (done, failed or interrupted).
//!
//! Claiming is one `BEGIN IMMEDIATE; UPDATE ... RETURNING` transaction, so two processes never
//! claim one job; every later write checks `owner` and `status = 'running'` in its transaction.

use std::path::PathBuf;
use std::time::Duration;

use rusqlite::types::Value;
use rusqlite::{params, params_from_iter, OptionalExtension, TransactionBehavior};

use super::{code_version, hostname, now, Db, DbError, JobStatus};
use crate::config::SceneFile;
use crate::engine::{Floor, Lateral, RestitutionLaw, Vertical};
use crate::plan::{Plan, PlannedJob};

/// A pending job's workload: (id, t_end, simulated time of its checkpoint if it has one).
pub type PendingJob = (i64, f64, Option<f64>);

/// What `insert_plan` did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InsertReport {
    pub sweep_id: i64,
    /// Whether this file content was planned for the first time.
    pub new_sweep: bool,
    pub new_jobs: usize,
    pub existing_jobs: usize,
}

/// A job this process has claimed.
#[derive(Clone, Debug)]
pub struct Claimed {
    pub id: i64,
    pub key: String,
    pub seed: u64,
    /// The complete scene file of the job.
    pub scene: SceneFile,
    pub checkpoint_id: Option<i64>,
    pub prev_job_id: Option<i64>,
    pub n2: usize,
    pub attempts: i64,
    pub t_end: f64,
    /// `R = .., F_r = .., K = .., chi = ..` for progress lines and logs.
    pub label: String,
}

/// Where a claimed job starts, as stored bytes.
#[derive(Clone, Debug)]
pub enum StartBlob {
    Fresh,
    /// The previous chain step's final state; `relabel` is the new N_2 when chi changed.
    FromState {
        state: Vec<u8>,
        relabel: Option<usize>,
    },
    /// The job's own latest checkpoint.
    Resume {
        checkpoint: Vec<u8>,
        state_id: i64,
    },
}

/// Declares `ResultFields` from the table of `results` columns taken from a run's `Summary`: each
/// line names a column, its type and how it is read from the summary `s`. The struct, its
/// construction and the INSERT all come from this one table, so a new result column is one line
/// here (and its column in schema.sql with a migration step).
macro_rules! result_columns {
    (|$s:ident| { $($col:ident: $ty:ty = $from:expr,)* }) => {
        /// The result and measurement rows of a finished run; JSON texts are kept as the strings
        /// the database stores (a Slurm worker writes them to its result files as they are).
        #[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
        #[serde(default)]
        pub struct ResultFields {
            $(pub $col: $ty,)*
            /// The whole `Summary` as JSON (`sweep simulate`'s output).
            pub summary_json: String,
            pub fields_json: Option<String>,
            pub phi_series_json: Option<String>,
            pub series_json: Option<String>,
        }

        impl ResultFields {
            /// The columns of `results` filled from the summary, in the order of `values`.
            const SUMMARY_COLUMNS: &'static [&'static str] = &[$(stringify!($col)),*];

            /// The row of a finished run: its summary and, if the scene observes, its measurement.
            pub fn from_run(
                $s: &crate::run::Summary,
                measurement: Option<&crate::observe::MeasurementReport>,
            ) -> ResultFields {
                ResultFields {
                    $($col: $from,)*
                    summary_json: to_json($s),
                    fields_json: measurement.and_then(|m| m.fields.as_ref()).map(to_json),
                    phi_series_json: measurement.and_then(|m| m.phi_series.as_ref()).map(to_json),
                    series_json: measurement.and_then(|m| m.series.as_ref()).map(to_json),
                }
            }

            /// Checks a row read from outside (a Slurm result file) against itself: its
            /// `summary_json` is a run's `Summary`, every column is the one that summary gives,
            /// and the measurement's JSON texts read as their types. The error names the key
            /// and both values.
            pub fn check(&self) -> Result<(), String> {
                let de = &mut serde_json::Deserializer::from_str(&self.summary_json);
                let $s: crate::run::Summary = serde_path_to_error::deserialize(de).map_err(|e| {
                    format!("key `result.summary_json` is not a run summary: key `{}`: {}", e.path(), e.inner())
                })?;
                $(
                    let derived: $ty = $from;
                    if self.$col != derived {
                        return Err(format!(
                            "key `result.{}` = {:?} disagrees with the value {:?} of its `summary_json`",
                            stringify!($col), self.$col, derived
                        ));
                    }
                )*
                fn typed<T: serde::de::DeserializeOwned>(key: &str, text: &Option<String>) -> Result<(), String> {
                    let Some(text) = text else { return Ok(()) };
                    let de = &mut serde_json::Deserializer::from_str(text);
                    serde_path_to_error::deserialize::<_, T>(de).map(|_| ()).map_err(|e| {
                        format!("key `result.{key}` is not what a run measures: key `{}`: {}", e.path(), e.inner())
                    })
                }
                typed::<crate::observe::Fields>("fields_json", &self.fields_json)?;
                typed::<Vec<crate::observe::SubWindow>>("phi_series_json", &self.phi_series_json)?;
                typed::<crate::observe::Series>("series_json", &self.series_json)?;
                Ok(())
            }

            /// The keys of a row as JSON (a result file's `result`), each of which must be
            /// present: a missing one would be read as its default.
            pub fn keys() -> Vec<String> {
                match serde_json::to_value(ResultFields::default()) {
                    Ok(serde_json::Value::Object(o)) => o.keys().cloned().collect(),
                    _ => Vec::new(),
                }
            }

            fn summary_values(&self) -> Vec<&dyn rusqlite::ToSql> {
                vec![$(&self.$col),*]
            }
        }
    };
}

/// The JSON text of a value the database stores as JSON (run results always serialise).
fn to_json<T: serde::Serialize + ?Sized>(v: &T) -> String {
    serde_json::to_string(v).expect("run results serialise to JSON")
}

result_columns!(|s| {
    phi: Option<f64> = s.phi,
    phi_err: Option<f64> = s.phi_err,
    phi_err_lower_bound: Option<bool> = s.phi_err_lower_bound,
    phi_err_blocking: Option<f64> = s.phi_err_blocking,
    phi_err_plateau: Option<bool> = s.phi_err_plateau,
    phi_err_blocks: Option<i64> = s.phi_err_blocks.map(|b| b as i64),
    phi_tau: Option<f64> = s.phi_tau,
    phi_abs: Option<f64> = s.phi_abs,
    rolls: Option<i64> = s.rolls.map(|r| r as i64),
    convergence_json: Option<String> = Some(to_json(&s.convergence)),
    // 2D: the mean kinetic energy per disk is the granular temperature T.
    temperature: Option<f64> = Some(s.energy.kinetic / s.params.scene.n().max(1) as f64),
    kinetic: Option<f64> = Some(s.energy.kinetic),
    potential: Option<f64> = Some(s.energy.potential),
    injected: Option<f64> = Some(s.energy.injected),
    dissipated: Option<f64> = Some(s.energy.dissipated),
    drift_rel: Option<f64> = Some(s.energy.drift_rel),
    collisions: Option<i64> = Some(s.collisions as i64),
    events: Option<i64> = Some(s.events as i64),
    collisions_per_s: Option<f64> = Some(s.collisions_per_s),
    wall_s: Option<f64> = Some(s.wall_s),
    max_overlap: Option<f64> = Some(s.max_overlap),
    pressure: Option<f64> = s.pressure,
    virial: Option<f64> = Some(s.virial),
    floor_impulse_rate: Option<f64> = Some(s.floor_impulse_rate),
    lid_impulse_rate: Option<f64> = Some(s.lid_impulse_rate),
});

/// A finished run, ready to be written in one transaction.
#[derive(Clone, Debug, Default)]
pub struct Finished {
    pub result: ResultFields,
    pub final_state: Vec<u8>,
    pub final_time: f64,
}

/// What `reclaim` returned to pending.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ReclaimReport {
    /// Running jobs whose owner on this host is gone.
    pub dead_owner: usize,
    /// Running jobs whose lease expired.
    pub expired: usize,
    pub interrupted: usize,
    pub failed: usize,
}

impl ReclaimReport {
    /// What went back to pending, in a line; None when nothing did.
    pub fn describe(&self) -> Option<String> {
        let any = self.dead_owner + self.expired + self.interrupted + self.failed > 0;
        any.then(|| {
            let failed = if self.failed > 0 {
                format!(", {} failed", self.failed)
            } else {
                String::new()
            };
            format!(
                "{} jobs of dead owners, {} with expired leases, {} interrupted{failed} returned \
                 to pending",
                self.dead_owner, self.expired, self.interrupted
            )
        })
    }
}

const JOB_COLUMNS: &str = "job_key, seed, chain_id, chain_pos, prev_job_id, n, n1, n2, lx, lz, lateral, \
    gravity, base_kind, amplitude, omega, phase, base_restitution, base_temperature, sigma1, mass1, \
    sigma2, mass2, r11, r22, r12, law, v0, tc, temperature0, t_end, epoch, window_t1, window_t2, \
    req_R, req_F_r, req_K, req_chi, R, F_r, K, chi, n_layers, restitution_eff, R_eff, config_json, created_at";

fn real(x: f64) -> Value {
    if x.is_finite() {
        Value::Real(x)
    } else {
        Value::Null
    }
}
fn opt(x: Option<f64>) -> Value {
    x.map_or(Value::Null, real)
}
fn text(s: &str) -> Value {
    Value::Text(s.into())
}

/// A planned job's row, filled from its validated `RunConfig` (what the run will simulate); only
/// `config_json` is the scene file as planned (the job's identity).
fn job_values(job: &PlannedJob, chain_id: Option<i64>, prev_id: Option<i64>) -> Vec<Value> {
    let run = &job.run;
    let s = &run.scene;
    let n1 = s.counts[0];
    let n2 = s.counts.get(1).copied().unwrap_or(0);
    let sp2 = s.species.get(1);
    let mixture = s.species.len() == 2;
    // NOTE: a thermal floor and a periodic z do not vibrate: their amplitude, omega and phase
    // are 0; base_restitution is 1 for them (the columns are NOT NULL).
    let (base_kind, amplitude, omega, phase, base_restitution, base_temperature) = match s.vertical
    {
        Vertical::Walled {
            floor:
                Floor::Vibrating {
                    amplitude,
                    omega,
                    phase,
                    restitution,
                },
        } => ("vibrating", amplitude, omega, phase, restitution, None),
        Vertical::Walled {
            floor: Floor::Thermal { temperature },
        } => ("thermal", 0.0, 0.0, 0.0, 1.0, Some(temperature)),
        Vertical::Periodic => ("periodic", 0.0, 0.0, 0.0, 1.0, None),
    };
    let (law, v0) = match s.law {
        RestitutionLaw::VelocityDependent { v0 } => ("velocity", v0),
        RestitutionLaw::Constant => ("constant", None),
    };
    let nb = &job.numbers;
    let rq = &job.requested;
    vec![
        text(&job.key),
        Value::Integer(job.seed as i64),
        chain_id.map_or(Value::Null, Value::Integer),
        job.chain
            .map_or(Value::Null, |(_, p)| Value::Integer(p as i64)),
        prev_id.map_or(Value::Null, Value::Integer),
        Value::Integer((n1 + n2) as i64),
        Value::Integer(n1 as i64),
        Value::Integer(n2 as i64),
        real(s.lx),
        real(s.lz),
        text(match s.lateral {
            Lateral::Fixed => "fixed",
            Lateral::Periodic => "periodic",
        }),
        real(s.gravity),
        text(base_kind),
        real(amplitude),
        real(omega),
        real(phase),
        real(base_restitution),
        opt(base_temperature),
        real(s.species[0].diameter),
        real(s.species[0].mass),
        opt(sp2.map(|x| x.diameter)),
        opt(sp2.map(|x| x.mass)),
        real(s.r(0, 0)),
        opt(mixture.then(|| s.r(1, 1))),
        opt(mixture.then(|| s.r(0, 1))),
        text(law),
        opt(v0),
        opt(s.tc),
        real(run.temperature),
        real(run.t_end),
        real(run.epoch),
        opt(run.observe.as_ref().map(|o| o.window[0])),
        opt(run.observe.as_ref().map(|o| o.window[1])),
        opt(rq.big_r),
        opt(rq.froude),
        opt(rq.knudsen),
        opt(rq.chi),
        real(nb.big_r),
        // The schema's F_r is NOT NULL: infinite for a base that does not vibrate.
        Value::Real(nb.froude.unwrap_or(f64::INFINITY)),
        real(nb.knudsen),
        real(nb.chi),
        real(nb.n_layers),
        real(nb.r_eff),
        real(nb.big_r_eff),
        text(&serde_json::to_string(&job.scene).expect("a scene serialises")),
        Value::Real(now()),
    ]
}

/// `R = .., F_r = .., K = .., chi = ..` of a job row.
pub(crate) const LABEL_SQL: &str = "printf('R=%.4g F_r=%s K=%.4g chi=%.3g seed=%d', R, \
    coalesce(printf('%.4g', F_r), 'inf'), K, chi, seed)";

impl Db {
    /// Records a plan: the sweep, its chains and its jobs, in one transaction. Jobs already in
    /// the database (same identity) are linked to the sweep, not added again.
    pub fn insert_plan(&mut self, plan: &Plan) -> Result<InsertReport, DbError> {
        let e = |e| self.err(e);
        let tx = self.immediate()?;
        let existing: Option<i64> = tx
            .query_row(
                "SELECT id FROM sweeps WHERE path = ?1 AND content_hash = ?2",
                params![plan.path.to_string_lossy(), plan.content_hash],
                |r| r.get(0),
            )
            .optional()
            .map_err(e)?;
        let new_sweep = existing.is_none();
        let sweep_id = match existing {
            Some(id) => id,
            None => {
                tx.execute(
                    "INSERT INTO sweeps (name, path, content_hash, spec_json, planned_at) VALUES (?1, ?2, ?3, ?4, ?5)",
                    params![
                        plan.name,
                        plan.path.to_string_lossy(),
                        plan.content_hash,
                        serde_json::to_string(&plan.spec).expect("a sweep file serialises"),
                        now()
                    ],
                )
                .map_err(e)?;
                tx.last_insert_rowid()
            }
        };
        let mut chain_ids = Vec::with_capacity(plan.chains.len());
        for c in &plan.chains {
            tx.execute(
                "INSERT INTO chains (chain_key, parameter, length) VALUES (?1, ?2, ?3) ON CONFLICT (chain_key) DO NOTHING",
                params![c.key, c.parameter, c.jobs.len() as i64],
            )
            .map_err(e)?;
            let id: i64 = tx
                .query_row(
                    "SELECT id FROM chains WHERE chain_key = ?1",
                    [&c.key],
                    |r| r.get(0),
                )
                .map_err(e)?;
            chain_ids.push(id);
        }
        let placeholders: Vec<String> = (1..=JOB_COLUMNS.split(',').count())
            .map(|i| format!("?{i}"))
            .collect();
        let insert = format!(
            "INSERT INTO jobs ({JOB_COLUMNS}) VALUES ({}) ON CONFLICT (job_key) DO NOTHING",
            placeholders.join(", ")
        );
        let (mut new_jobs, mut existing_jobs) = (0, 0);
        let mut ids: Vec<i64> = Vec::with_capacity(plan.jobs.len());
        {
            let mut st = tx.prepare(&insert).map_err(e)?;
            for (point, job) in plan.jobs.iter().enumerate() {
                let chain_id = job.chain.map(|(c, _)| chain_ids[c]);
                let prev_id = job.prev.map(|p| ids[p]);
                let added = st
                    .execute(params_from_iter(job_values(job, chain_id, prev_id)))
                    .map_err(e)?;
                let id: i64 = tx
                    .query_row("SELECT id FROM jobs WHERE job_key = ?1", [&job.key], |r| {
                        r.get(0)
                    })
                    .map_err(e)?;
                if added == 1 {
                    new_jobs += 1;
                } else {
                    existing_jobs += 1;
                }
                ids.push(id);
                tx.execute(
                    "INSERT INTO sweep_jobs (sweep_id, job_id, point) VALUES (?1, ?2, ?3) ON CONFLICT DO NOTHING",
                    params![sweep_id, id, point as i64],
                )
                .map_err(e)?;
            }
        }
        tx.commit().map_err(e)?;
        Ok(InsertReport {
            sweep_id,
            new_sweep,
            new_jobs,
            existing_jobs,
        })
    }

    /// Claims the next runnable job for `owner`: pending, and in a chain only once its
    /// predecessor is done. A refinement's probes go first (its next round waits for them),
    /// then chain jobs (the longest serial work of a sweep), then the rest in order.
    pub fn claim(&mut self, owner: &str, lease: Duration) -> Result<Option<Claimed>, DbError> {
        let e = |e| self.err(e);
        let tx = self.immediate()?;
        // NOTE: the time is read once the write lock is held: read before, while another
        // worker's `finish` held the lock, a chain step's `started_at` came out earlier than its
        // predecessor's `finished_at`, which that `finish` wrote after it.
        let t = now();
        let row = tx
            .query_row(
                &format!(
                    "UPDATE jobs SET status = ?4, owner = ?1, lease_until = ?2, heartbeat_at = ?3,
                        started_at = ?3, attempts = attempts + 1, progress_t = NULL
                     WHERE status = ?5 AND id = (
                        SELECT j.id FROM jobs j LEFT JOIN jobs p ON p.id = j.prev_job_id
                        WHERE j.status = ?5 AND (j.prev_job_id IS NULL OR p.status = ?6)
                        ORDER BY NOT EXISTS (SELECT 1 FROM boundary_probes b WHERE b.job_id = j.id),
                                 j.chain_id IS NULL, j.chain_id, j.chain_pos, j.id LIMIT 1)
                     RETURNING id, job_key, seed, config_json, checkpoint_id, prev_job_id, n2, attempts, t_end, {LABEL_SQL}"
                ),
                params![
                    owner,
                    t + lease.as_secs_f64(),
                    t,
                    JobStatus::Running,
                    JobStatus::Pending,
                    JobStatus::Done
                ],
                |r| {
                    Ok((
                        r.get::<_, i64>(0)?,
                        r.get::<_, String>(1)?,
                        r.get::<_, i64>(2)?,
                        r.get::<_, String>(3)?,
                        r.get::<_, Option<i64>>(4)?,
                        r.get::<_, Option<i64>>(5)?,
                        r.get::<_, i64>(6)?,
                        r.get::<_, i64>(7)?,
                        r.get::<_, f64>(8)?,
                        r.get::<_, String>(9)?,
                    ))
                },
            )
            .optional()
            .map_err(e)?;
        tx.commit().map_err(e)?;
        let Some((id, key, seed, config, checkpoint_id, prev_job_id, n2, attempts, t_end, label)) =
            row
        else {
            return Ok(None);
        };
        let scene: SceneFile = serde_json::from_str(&config).map_err(|err| DbError::NotSweep {
            path: self.path.clone(),
            why: format!("job `{key}` has an unreadable `config_json`: {err}"),
        })?;
        Ok(Some(Claimed {
            id,
            key,
            seed: seed as u64,
            scene,
            checkpoint_id,
            prev_job_id,
            n2: n2 as usize,
            attempts,
            t_end,
            label,
        }))
    }

    /// Where a claimed job starts: its checkpoint, else its predecessor's final state, else
    /// fresh. A damaged checkpoint is an error the caller may recover from with `drop_checkpoint`.
    pub fn start_of(&self, job: &Claimed) -> Result<StartBlob, DbError> {
        if let Some(state_id) = job.checkpoint_id {
            return Ok(StartBlob::Resume {
                checkpoint: self.get_state(state_id)?,
                state_id,
            });
        }
        if let Some(prev) = job.prev_job_id {
            let e = |e| self.err(e);
            let prev_n2: i64 = self
                .conn
                .query_row("SELECT n2 FROM jobs WHERE id = ?1", [prev], |r| r.get(0))
                .map_err(e)?;
            let state_id = self
                .final_state_id(prev)?
                .ok_or_else(|| DbError::StateDamaged {
                    state: -1,
                    kind: "final".into(),
                    job: format!("{prev}"),
                    why: "the previous chain step is done but has no final state".into(),
                })?;
            let state = self.get_state(state_id)?;
            let relabel = (prev_n2 as usize != job.n2).then_some(job.n2);
            return Ok(StartBlob::FromState { state, relabel });
        }
        Ok(StartBlob::Fresh)
    }

    /// Forgets a job's checkpoint (a damaged one: the job then starts again from the beginning,
    /// which gives the same result).
    pub fn drop_checkpoint(&mut self, job_id: i64, owner: &str) -> Result<(), DbError> {
        let files = self.owned_tx(job_id, owner, |db, tx| {
            tx.execute(
                "UPDATE jobs SET checkpoint_id = NULL WHERE id = ?1",
                [job_id],
            )
            .map_err(|e| db.err(e))?;
            db.drop_states(tx, job_id, "checkpoint", None)
        })?;
        remove_files(&files);
        Ok(())
    }

    /// Begins an IMMEDIATE transaction: the write lock is taken at BEGIN, so what the
    /// transaction reads and writes is one atomic step (and a busy database fails here, with the
    /// error classified like every other).
    fn immediate(&self) -> Result<rusqlite::Transaction<'_>, DbError> {
        rusqlite::Transaction::new_unchecked(&self.conn, TransactionBehavior::Immediate)
            .map_err(|e| self.err(e))
    }

    /// Runs `f` in an immediate transaction after checking `owner` still runs `job_id`.
    fn owned_tx<T>(
        &mut self,
        job_id: i64,
        owner: &str,
        f: impl FnOnce(&Db, &rusqlite::Transaction<'_>) -> Result<T, DbError>,
    ) -> Result<T, DbError> {
        // IMMEDIATE: take the write lock before reading the owner, so the check and the writes
        // are one atomic step.
        let tx = self.immediate()?;
        let row: Option<(Option<String>, String, String)> = tx
            .query_row(
                "SELECT owner, status, job_key FROM jobs WHERE id = ?1",
                [job_id],
                |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
            )
            .optional()
            .map_err(|e| self.err(e))?;
        let Some((cur, status, key)) = row else {
            return Err(self.vanished(job_id));
        };
        if cur.as_deref() != Some(owner) || status != JobStatus::Running.as_str() {
            return Err(DbError::NotOwner {
                job: key,
                owner: owner.into(),
            });
        }
        let out = f(self, &tx)?;
        tx.commit().map_err(|e| self.err(e))?;
        Ok(out)
    }

    /// Renews the leases of `jobs` (id, simulated time reached) held by `owner`; returns the ids
    /// whose lease was lost (reclaimed by someone else).
    pub fn heartbeat(
        &mut self,
        owner: &str,
        jobs: &[(i64, Option<f64>)],
        lease: Duration,
    ) -> Result<Vec<i64>, DbError> {
        let e = |e| self.err(e);
        let tx = self.immediate()?;
        // Read under the write lock (see `claim`): a lease counts from when it is written.
        let t = now();
        let mut lost = Vec::new();
        for &(id, progress) in jobs {
            let n = tx
                .execute(
                    "UPDATE jobs SET lease_until = ?1, heartbeat_at = ?2, progress_t = coalesce(?3, progress_t)
                     WHERE id = ?4 AND owner = ?5 AND status = ?6",
                    params![t + lease.as_secs_f64(), t, progress, id, owner, JobStatus::Running],
                )
                .map_err(e)?;
            if n == 0 {
                lost.push(id);
            }
        }
        tx.commit().map_err(e)?;
        Ok(lost)
    }

    /// Saves `bytes` as the job's checkpoint at simulated time `sim_time`, replacing the previous.
    pub fn save_checkpoint(
        &mut self,
        job_id: i64,
        owner: &str,
        sim_time: f64,
        bytes: &[u8],
    ) -> Result<(), DbError> {
        let mut new_file = None;
        let r = self.owned_tx(job_id, owner, |db, tx| {
            let put = db.put_state(tx, job_id, "checkpoint", sim_time, bytes)?;
            new_file = put.file.clone();
            tx.execute(
                "UPDATE jobs SET checkpoint_id = ?1, progress_t = ?2 WHERE id = ?3",
                params![put.id, sim_time, job_id],
            )
            .map_err(|e| db.err(e))?;
            db.drop_states(tx, job_id, "checkpoint", Some(put.id))
        });
        match r {
            Ok(files) => {
                remove_files(&files);
                Ok(())
            }
            Err(e) => {
                remove_files(&new_file.into_iter().collect::<Vec<_>>());
                Err(e)
            }
        }
    }

    /// Writes a finished job: result, measurement, final state and status `done`, in one
    /// transaction, and only while `owner` still owns the job.
    pub fn finish(&mut self, job_id: i64, owner: &str, f: &Finished) -> Result<(), DbError> {
        let host = hostname();
        let mut new_file = None;
        let r = self.owned_tx(job_id, owner, |db, tx| {
            let e = |e| db.err(e);
            db.insert_result(tx, job_id, f, &code_version(), &host, now())?;
            let put = db.put_state(tx, job_id, "final", f.final_time, &f.final_state)?;
            new_file = put.file.clone();
            tx.execute(
                "UPDATE jobs SET status = ?4, owner = NULL, lease_until = NULL, checkpoint_id = NULL,
                    error = NULL, finished_at = ?1, progress_t = ?2 WHERE id = ?3",
                params![now(), f.final_time, job_id, JobStatus::Done],
            )
            .map_err(e)?;
            db.drop_states(tx, job_id, "checkpoint", None)
        });
        match r {
            Ok(files) => {
                remove_files(&files);
                Ok(())
            }
            Err(e) => {
                remove_files(&new_file.into_iter().collect::<Vec<_>>());
                Err(e)
            }
        }
    }

    /// Inserts the result and measurement rows of a finished run inside `tx`. Shared by
    /// `finish` and the Slurm ingest, which records the worker's code version, host and time.
    pub(crate) fn insert_result(
        &self,
        tx: &rusqlite::Transaction<'_>,
        job_id: i64,
        f: &Finished,
        code_version: &str,
        host: &str,
        finished_at: f64,
    ) -> Result<(), DbError> {
        let e = |e| self.err(e);
        let f = &f.result;
        let mut columns: Vec<&str> = vec!["job_id"];
        columns.extend(ResultFields::SUMMARY_COLUMNS);
        columns.extend(["summary_json", "code_version", "host", "finished_at"]);
        let mut values: Vec<&dyn rusqlite::ToSql> = vec![&job_id];
        values.extend(f.summary_values());
        values.extend([
            &f.summary_json as &dyn rusqlite::ToSql,
            &code_version,
            &host,
            &finished_at,
        ]);
        let placeholders: Vec<String> = (1..=columns.len()).map(|i| format!("?{i}")).collect();
        tx.execute(
            &format!(
                "INSERT INTO results ({}) VALUES ({})",
                columns.join(", "),
                placeholders.join(", ")
            ),
            values.as_slice(),
        )
        .map_err(e)?;
        if f.fields_json.is_some() || f.phi_series_json.is_some() || f.series_json.is_some() {
            tx.execute(
                "INSERT INTO measurements (job_id, fields_json, phi_series_json, series_json) VALUES (?1, ?2, ?3, ?4)",
                params![job_id, f.fields_json, f.phi_series_json, f.series_json],
            )
            .map_err(e)?;
        }
        Ok(())
    }

    /// Marks a job failed with its error message (kept until it is retried and succeeds).
    pub fn fail(&mut self, job_id: i64, owner: &str, message: &str) -> Result<(), DbError> {
        self.owned_tx(job_id, owner, |db, tx| {
            tx.execute(
                "UPDATE jobs SET status = ?4, owner = NULL, lease_until = NULL, error = ?1, finished_at = ?2
                 WHERE id = ?3",
                params![message, now(), job_id, JobStatus::Failed],
            )
            .map_err(|e| db.err(e))?;
            Ok(())
        })
    }

    /// Marks a job interrupted, saving `checkpoint` (if any) in the same transaction.
    pub fn interrupt(
        &mut self,
        job_id: i64,
        owner: &str,
        checkpoint: Option<(f64, &[u8])>,
    ) -> Result<(), DbError> {
        let mut new_file = None;
        let r = self.owned_tx(job_id, owner, |db, tx| {
            let e = |e| db.err(e);
            let mut files = Vec::new();
            if let Some((t, bytes)) = checkpoint {
                let put = db.put_state(tx, job_id, "checkpoint", t, bytes)?;
                new_file = put.file.clone();
                tx.execute(
                    "UPDATE jobs SET checkpoint_id = ?1, progress_t = ?2 WHERE id = ?3",
                    params![put.id, t, job_id],
                )
                .map_err(e)?;
                files = db.drop_states(tx, job_id, "checkpoint", Some(put.id))?;
            }
            tx.execute(
                "UPDATE jobs SET status = ?2, owner = NULL, lease_until = NULL WHERE id = ?1",
                params![job_id, JobStatus::Interrupted],
            )
            .map_err(e)?;
            Ok(files)
        });
        match r {
            Ok(files) => {
                remove_files(&files);
                Ok(())
            }
            Err(e) => {
                remove_files(&new_file.into_iter().collect::<Vec<_>>());
                Err(e)
            }
        }
    }

    /// Gives a claimed job back, untouched, as pending (e.g. cancelled before it started).
    pub fn release(&mut self, job_id: i64, owner: &str) -> Result<(), DbError> {
        self.owned_tx(job_id, owner, |db, tx| {
            tx.execute(
                "UPDATE jobs SET status = ?2, owner = NULL, lease_until = NULL, attempts = attempts - 1
                 WHERE id = ?1",
                params![job_id, JobStatus::Pending],
            )
            .map_err(|e| db.err(e))?;
            Ok(())
        })
    }

    /// Returns to pending: running jobs whose owner on this host is dead or whose lease expired,
    /// interrupted jobs, and with `retry_failed` failed ones. Their checkpoints are kept.
    pub fn reclaim(&mut self, retry_failed: bool) -> Result<ReclaimReport, DbError> {
        let host = hostname();
        let e = |e| self.err(e);
        let tx = self.immediate()?;
        // Read under the write lock (see `claim`): a lease that ran out while this waited counts.
        let t = now();
        let mut report = ReclaimReport::default();
        let running: Vec<(i64, Option<String>, Option<f64>)> = {
            let mut st = tx
                .prepare("SELECT id, owner, lease_until FROM jobs WHERE status = ?1")
                .map_err(e)?;
            let rows = st
                .query_map([JobStatus::Running], |r| {
                    Ok((r.get(0)?, r.get(1)?, r.get(2)?))
                })
                .map_err(e)?;
            rows.collect::<Result<_, _>>().map_err(e)?
        };
        for (id, owner, lease) in running {
            let dead = owner
                .as_deref()
                .is_none_or(|o| super::owner_is_dead(o, &host));
            let expired = lease.is_none_or(|l| l < t);
            if dead || expired {
                if dead {
                    report.dead_owner += 1;
                } else {
                    report.expired += 1;
                }
                tracing::info!(
                    job = id,
                    owner = owner.as_deref().unwrap_or("-"),
                    "returning job to pending ({})",
                    if dead {
                        "its owner is gone"
                    } else {
                        "its lease expired"
                    }
                );
                tx.execute(
                    "UPDATE jobs SET status = ?2, owner = NULL, lease_until = NULL WHERE id = ?1",
                    params![id, JobStatus::Pending],
                )
                .map_err(e)?;
            }
        }
        report.interrupted = tx
            .execute(
                "UPDATE jobs SET status = ?1 WHERE status = ?2",
                [JobStatus::Pending, JobStatus::Interrupted],
            )
            .map_err(e)?;
        if retry_failed {
            report.failed = tx
                .execute(
                    "UPDATE jobs SET status = ?1 WHERE status = ?2",
                    [JobStatus::Pending, JobStatus::Failed],
                )
                .map_err(e)?;
        }
        tx.commit().map_err(e)?;
        Ok(report)
    }

    /// The pending jobs' workloads.
    pub fn pending_workload(&self) -> Result<Vec<PendingJob>, DbError> {
        let e = |e| self.err(e);
        let mut st = self
            .conn
            .prepare(
                "SELECT id, t_end, CASE WHEN checkpoint_id IS NOT NULL THEN progress_t END
                 FROM jobs WHERE status = ?1 ORDER BY id",
            )
            .map_err(e)?;
        let rows = st
            .query_map([JobStatus::Pending], |r| {
                Ok((r.get(0)?, r.get(1)?, r.get(2)?))
            })
            .map_err(e)?;
        rows.collect::<Result<_, _>>().map_err(e)
    }

    /// Number of pending jobs that are waiting for a predecessor that is pending or running.
    pub fn blocked_jobs(&self) -> Result<i64, DbError> {
        self.conn
            .query_row(
                "SELECT count(*) FROM jobs j JOIN jobs p ON p.id = j.prev_job_id
                 WHERE j.status = ?1 AND p.status IN (?1, ?2)",
                [JobStatus::Pending, JobStatus::Running],
                |r| r.get(0),
            )
            .map_err(|e| self.err(e))
    }
}

fn remove_files(files: &[PathBuf]) {
    for f in files {
        if let Err(e) = std::fs::remove_file(f) {
            tracing::warn!("cannot remove `{}`: {e}", f.display());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::ReclaimReport;

    #[test]
    fn a_reclaim_is_described_only_when_it_returned_jobs() {
        assert_eq!(ReclaimReport::default().describe(), None);
        let r = ReclaimReport {
            dead_owner: 2,
            interrupted: 1,
            ..ReclaimReport::default()
        };
        assert_eq!(
            r.describe().as_deref(),
            Some("2 jobs of dead owners, 0 with expired leases, 1 interrupted returned to pending")
        );
    }
}
