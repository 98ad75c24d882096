//! The schema (`schema.sql`) and its versions: a new database gets the whole schema, an older
//! one the migration steps since its version, a newer one is refused.

use std::path::Path;

use rusqlite::Connection;

use super::DbError;

/// The complete current schema, applied to a new database.
pub const SCHEMA: &str = include_str!("../../schema.sql");

/// Migration steps: `MIGRATIONS[k]` takes a database from version k + 1 to k + 2. Append a step
/// (and change `schema.sql` to match its end state) whenever the schema changes.
pub const MIGRATIONS: &[&str] = &[
    // v1 -> v2: refinements, boundaries, boundary_probes and the boundary_intervals and
    // boundary_points views.
    r#"
-- Refinements (`sweep refine`): one row per distinct refine file content. Its boundaries are
-- located by probes, ordinary jobs linked to them in `boundary_probes`; a boundary's row is
-- recomputed from its probes after every round (the probes are the state, the row a summary).
CREATE TABLE refinements (
    id            INTEGER PRIMARY KEY,
    name          TEXT NOT NULL,
    path          TEXT NOT NULL,          -- as given to `sweep refine`
    content_hash  TEXT NOT NULL,          -- sha256 of the file's bytes
    text          TEXT NOT NULL,          -- the refine file as written
    planned_at    REAL NOT NULL,
    UNIQUE (path, content_hash)
);

-- One boundary: a transition along `parameter` at the `across` point `fixed_json`.
CREATE TABLE boundaries (
    id             INTEGER PRIMARY KEY,
    refinement_id  INTEGER NOT NULL REFERENCES refinements(id),
    parameter      TEXT NOT NULL,         -- R, F_r, K, chi, r or g
    transition     TEXT NOT NULL CHECK (transition IN ('onset', 'two-rolls')),
    edge           TEXT NOT NULL CHECK (edge IN ('onset', 'from-lo', 'from-hi')),
    fixed_json     TEXT NOT NULL,         -- the `across` coordinates, a JSON object
    lo             REAL,                  -- the bracket: the boundary lies in [lo, hi]
    hi             REAL,
    lo_class       TEXT,                  -- still | convecting | one-roll | two-rolls
    hi_class       TEXT,
    status         TEXT NOT NULL CHECK (status IN ('located', 'unbracketed', 'running', 'budget')),
    jobs           INTEGER NOT NULL DEFAULT 0,   -- probes run or planned, bracket ends included
    cpu_s          REAL NOT NULL DEFAULT 0,      -- sum of the probes' run walls (one core each)
    note           TEXT,                  -- why the status: undecided points, exhausted budgets
    updated_at     REAL NOT NULL,
    UNIQUE (refinement_id, edge, fixed_json)
);

-- Which jobs probe which boundary, at which value, seed and segment (0: a run of its own; k:
-- the k-th continuation of segment 0's final state). A bracket end is shared by the two edges
-- of a two-roll refinement.
CREATE TABLE boundary_probes (
    boundary_id  INTEGER NOT NULL REFERENCES boundaries(id),
    job_id       INTEGER NOT NULL REFERENCES jobs(id),
    value        REAL NOT NULL,           -- the requested value of the parameter
    seed         INTEGER NOT NULL,
    segment      INTEGER NOT NULL,
    is_end       INTEGER NOT NULL,        -- 1 for a bracket end
    PRIMARY KEY (boundary_id, job_id)
);
CREATE INDEX boundary_probes_job ON boundary_probes (job_id);

-- The boundaries with their refinement's name: what `sweep export --what boundaries` writes.
CREATE VIEW boundary_intervals AS
SELECT b.id AS boundary_id, f.name AS refine, b.parameter, b.transition, b.edge,
       b.fixed_json AS fixed, b.lo, b.hi, b.lo_class, b.hi_class, b.status, b.jobs, b.cpu_s,
       b.note
FROM boundaries b JOIN refinements f ON f.id = b.refinement_id
ORDER BY f.id, b.id;
-- Every probe of every boundary with its job's point and result (Phi against the parameter).
CREATE VIEW boundary_points AS
SELECT p.boundary_id, f.name AS refine, b.edge, b.fixed_json AS fixed, b.parameter, p.value,
       p.seed, p.segment, p.is_end, j.id AS job_id, j.status, j.R, j.F_r, j.K, j.chi,
       r.phi, r.phi_err, r.rolls, r.wall_s
FROM boundary_probes p JOIN boundaries b ON b.id = p.boundary_id
     JOIN refinements f ON f.id = b.refinement_id JOIN jobs j ON j.id = p.job_id
     LEFT JOIN results r ON r.job_id = j.id
ORDER BY p.boundary_id, p.value, p.seed, p.segment;
"#,
    // v2 -> v3: `results_full.finished_at` as ISO 8601 UTC, the Unix seconds as `finished_at_unix`.
    "DROP VIEW results_full;
CREATE VIEW results_full AS
SELECT j.id AS job_id, j.job_key, j.seed, j.chain_id, j.chain_pos,
       j.n, j.n1, j.n2, j.lx, j.lz, j.lateral, j.gravity, j.base_kind, j.amplitude, j.omega,
       j.base_restitution, j.sigma1, j.mass1, j.sigma2, j.mass2, j.r11, j.r22, j.r12, j.law,
       j.t_end, j.window_t1, j.window_t2,
       j.req_R, j.req_F_r, j.req_K, j.req_chi, j.R, j.F_r, j.K, j.chi, j.n_layers, j.restitution_eff, j.R_eff,
       r.phi, r.phi_err, r.phi_abs, r.rolls, r.temperature, r.kinetic, r.potential, r.injected,
       r.dissipated, r.drift_rel, r.collisions, r.events, r.collisions_per_s, r.wall_s,
       r.max_overlap, r.code_version, r.host,
       strftime('%Y-%m-%dT%H:%M:%fZ', r.finished_at, 'unixepoch') AS finished_at,
       r.finished_at AS finished_at_unix
FROM jobs j JOIN results r ON r.job_id = j.id;",
    // v3 -> v4: the results' pressure, virial and floor and lid impulse rates (run::Summary).
    "ALTER TABLE results ADD COLUMN pressure REAL;
ALTER TABLE results ADD COLUMN virial REAL;
ALTER TABLE results ADD COLUMN floor_impulse_rate REAL;
ALTER TABLE results ADD COLUMN lid_impulse_rate REAL;
DROP VIEW results_full;
CREATE VIEW results_full AS
SELECT j.id AS job_id, j.job_key, j.seed, j.chain_id, j.chain_pos,
       j.n, j.n1, j.n2, j.lx, j.lz, j.lateral, j.gravity, j.base_kind, j.amplitude, j.omega,
       j.base_restitution, j.sigma1, j.mass1, j.sigma2, j.mass2, j.r11, j.r22, j.r12, j.law,
       j.t_end, j.window_t1, j.window_t2,
       j.req_R, j.req_F_r, j.req_K, j.req_chi, j.R, j.F_r, j.K, j.chi, j.n_layers, j.restitution_eff, j.R_eff,
       r.phi, r.phi_err, r.phi_abs, r.rolls, r.temperature, r.kinetic, r.potential, r.injected,
       r.dissipated, r.drift_rel, r.collisions, r.events, r.collisions_per_s, r.wall_s,
       r.max_overlap, r.pressure, r.virial, r.floor_impulse_rate, r.lid_impulse_rate,
       r.code_version, r.host,
       strftime('%Y-%m-%dT%H:%M:%fZ', r.finished_at, 'unixepoch') AS finished_at,
       r.finished_at AS finished_at_unix
FROM jobs j JOIN results r ON r.job_id = j.id;",
    // v4 -> v5: Phi's error says what kind it is: lower bound or not, blocking's value, its
    // plateau and blocks, Phi's correlation time (issue: blocking without a plateau). `phi_tau`
    // is the model's integrated autocorrelation time (Sokal's, 1/2 + sum_{k>=1} rho_k), in
    // simulated time.
    "ALTER TABLE results ADD COLUMN phi_err_lower_bound INTEGER;
ALTER TABLE results ADD COLUMN phi_err_blocking REAL;
ALTER TABLE results ADD COLUMN phi_err_plateau INTEGER;
ALTER TABLE results ADD COLUMN phi_err_blocks INTEGER;
ALTER TABLE results ADD COLUMN phi_tau REAL;
DROP VIEW points;
DROP VIEW phase_diagram;
DROP VIEW hysteresis;
DROP VIEW results_full;
CREATE VIEW points AS
SELECT j.id AS job_id, j.job_key, j.status, j.seed, j.chain_id, j.chain_pos,
       j.R, j.F_r, j.K, j.chi, j.R_eff, j.restitution_eff, j.r11, j.n, j.n2, j.lx, j.lz,
       r.phi, r.phi_err, r.phi_abs, r.rolls, r.temperature, r.wall_s, r.phi_err_lower_bound
FROM jobs j LEFT JOIN results r ON r.job_id = j.id;
CREATE VIEW phase_diagram AS
SELECT j.R, j.F_r, j.K, j.chi, MIN(j.R_eff) AS R_eff,
       COUNT(r.job_id) AS runs, COUNT(*) AS planned,
       AVG(r.phi) AS phi,
       CASE WHEN COUNT(r.job_id) = 0 THEN NULL
            ELSE sqrt(SUM(r.phi_err * r.phi_err)) / COUNT(r.job_id) END AS phi_err,
       MAX(r.phi_err_lower_bound) AS phi_err_lower_bound,
       AVG(r.phi_abs) AS phi_abs,
       MAX(r.rolls) AS rolls_max, MIN(r.rolls) AS rolls_min,
       CAST(ROUND(AVG(r.rolls)) AS INTEGER) AS rolls
FROM jobs j LEFT JOIN results r ON r.job_id = j.id
WHERE j.chain_id IS NULL
GROUP BY j.R, j.F_r, j.K, j.chi;
CREATE VIEW hysteresis AS
SELECT c.id AS chain_id, c.parameter, j.chain_pos, j.seed,
       CASE c.parameter WHEN 'r' THEN j.r11 WHEN 'g' THEN j.gravity WHEN 'chi' THEN j.chi
                        WHEN 'R' THEN j.R WHEN 'F_r' THEN j.F_r END AS value,
       j.R, j.F_r, j.K, j.chi, j.status, r.phi, r.phi_err, r.phi_abs, r.rolls,
       r.phi_err_lower_bound
FROM chains c JOIN jobs j ON j.chain_id = c.id LEFT JOIN results r ON r.job_id = j.id
ORDER BY c.id, j.chain_pos;
CREATE VIEW results_full AS
SELECT j.id AS job_id, j.job_key, j.seed, j.chain_id, j.chain_pos,
       j.n, j.n1, j.n2, j.lx, j.lz, j.lateral, j.gravity, j.base_kind, j.amplitude, j.omega,
       j.base_restitution, j.sigma1, j.mass1, j.sigma2, j.mass2, j.r11, j.r22, j.r12, j.law,
       j.t_end, j.window_t1, j.window_t2,
       j.req_R, j.req_F_r, j.req_K, j.req_chi, j.R, j.F_r, j.K, j.chi, j.n_layers, j.restitution_eff, j.R_eff,
       r.phi, r.phi_err, r.phi_abs, r.rolls, r.temperature, r.kinetic, r.potential, r.injected,
       r.dissipated, r.drift_rel, r.collisions, r.events, r.collisions_per_s, r.wall_s,
       r.max_overlap, r.pressure, r.virial, r.floor_impulse_rate, r.lid_impulse_rate,
       r.phi_err_lower_bound, r.phi_err_blocking, r.phi_err_plateau, r.phi_err_blocks, r.phi_tau,
       r.code_version, r.host,
       strftime('%Y-%m-%dT%H:%M:%fZ', r.finished_at, 'unixepoch') AS finished_at,
       r.finished_at AS finished_at_unix
FROM jobs j JOIN results r ON r.job_id = j.id;",
    // v5 -> v6: the ensemble threshold's columns on `boundaries` and the status `within-band`
    // (a CHECK constraint: the table is rebuilt). With foreign keys on, `boundary_probes` is
    // rebuilt with it, referencing the new table, so that no drop leaves a dangling reference;
    // the renames then point it at `boundaries`.
    r#"
DROP VIEW boundary_intervals;
DROP VIEW boundary_points;
-- One boundary: a transition along `parameter` at the `across` point `fixed_json`. `lo` and
-- `hi` are one realisation's bracket; `estimate`, `ci_lo`, `ci_hi`, `band_lo` and `band_hi` the
-- ensemble's (refine/ensemble.rs): a logistic P(class of `hi` | value) fitted to every decided
-- realisation of every seed.
CREATE TABLE boundaries_new (
    id             INTEGER PRIMARY KEY,
    refinement_id  INTEGER NOT NULL REFERENCES refinements(id),
    parameter      TEXT NOT NULL,         -- R, F_r, K, chi, r or g
    transition     TEXT NOT NULL CHECK (transition IN ('onset', 'two-rolls')),
    edge           TEXT NOT NULL CHECK (edge IN ('onset', 'from-lo', 'from-hi')),
    fixed_json     TEXT NOT NULL,         -- the `across` coordinates, a JSON object
    lo             REAL,                  -- one realisation's bracket: its crossing lies in [lo, hi]
    hi             REAL,
    lo_class       TEXT,                  -- still | convecting | one-roll | two-rolls
    hi_class       TEXT,
    status         TEXT NOT NULL CHECK (status IN ('located', 'within-band', 'unbracketed', 'running', 'budget')),
    jobs           INTEGER NOT NULL DEFAULT 0,   -- probes run or planned, bracket ends included
    cpu_s          REAL NOT NULL DEFAULT 0,      -- sum of the probes' run walls (one core each)
    note           TEXT,                  -- why the status: undecided points, exhausted budgets
    updated_at     REAL NOT NULL,
    estimate       REAL,                  -- the ensemble threshold: P = 1/2 (NULL: no fit yet)
    ci_lo          REAL,                  -- its 95 % profile-likelihood interval
    ci_hi          REAL,
    ci_open        TEXT CHECK (ci_open IN ('lo', 'hi', 'both')),  -- a side cut by the bracket: a bound
    band_lo        REAL,                  -- P = 0.1 and 0.9: the spread of single realisations
    band_hi        REAL,
    separated      INTEGER,               -- 1: the classes do not overlap, or meet at one value only; the band is the penalty's
    runs           INTEGER NOT NULL DEFAULT 0,   -- decided realisations in the fit
    undecided      INTEGER NOT NULL DEFAULT 0,   -- undecided realisations (never classed)
    UNIQUE (refinement_id, edge, fixed_json)
);

INSERT INTO boundaries_new (id, refinement_id, parameter, transition, edge, fixed_json, lo, hi,
                            lo_class, hi_class, status, jobs, cpu_s, note, updated_at)
SELECT id, refinement_id, parameter, transition, edge, fixed_json, lo, hi, lo_class, hi_class,
       status, jobs, cpu_s, note, updated_at FROM boundaries;
CREATE TABLE boundary_probes_new (
    boundary_id  INTEGER NOT NULL REFERENCES boundaries_new(id),
    job_id       INTEGER NOT NULL REFERENCES jobs(id),
    value        REAL NOT NULL,           -- the requested value of the parameter
    seed         INTEGER NOT NULL,
    segment      INTEGER NOT NULL,
    is_end       INTEGER NOT NULL,        -- 1 for a bracket end
    PRIMARY KEY (boundary_id, job_id)
);
INSERT INTO boundary_probes_new SELECT boundary_id, job_id, value, seed, segment, is_end
FROM boundary_probes;
DROP TABLE boundary_probes;
DROP TABLE boundaries;
ALTER TABLE boundaries_new RENAME TO boundaries;
ALTER TABLE boundary_probes_new RENAME TO boundary_probes;
CREATE INDEX boundary_probes_job ON boundary_probes (job_id);
-- The boundaries with their refinement's name: what `sweep export --what boundaries` writes.
CREATE VIEW boundary_intervals AS
SELECT b.id AS boundary_id, f.name AS refine, b.parameter, b.transition, b.edge,
       b.fixed_json AS fixed, b.lo, b.hi, b.lo_class, b.hi_class, b.status, b.jobs, b.cpu_s,
       b.estimate, b.ci_lo, b.ci_hi, b.ci_open, b.band_lo, b.band_hi, b.separated, b.runs,
       b.undecided, b.note
FROM boundaries b JOIN refinements f ON f.id = b.refinement_id
ORDER BY f.id, b.id;
-- Every probe of every boundary with its job's point and result (Phi against the parameter).
CREATE VIEW boundary_points AS
SELECT p.boundary_id, f.name AS refine, b.edge, b.fixed_json AS fixed, b.parameter, p.value,
       p.seed, p.segment, p.is_end, j.id AS job_id, j.status, j.R, j.F_r, j.K, j.chi,
       r.phi, r.phi_err, r.rolls, r.wall_s
FROM boundary_probes p JOIN boundaries b ON b.id = p.boundary_id
     JOIN refinements f ON f.id = b.refinement_id JOIN jobs j ON j.id = p.job_id
     LEFT JOIN results r ON r.job_id = j.id
ORDER BY p.boundary_id, p.value, p.seed, p.segment;
"#,
    // v6 -> v7: the onset from the squared amplitude of the mean flow (refine/amplitude.rs)
    // beside the ensemble threshold, and the view that exports it.
    r#"
ALTER TABLE boundaries ADD COLUMN amplitude_estimate REAL;
ALTER TABLE boundaries ADD COLUMN amplitude_ci_lo REAL;
ALTER TABLE boundaries ADD COLUMN amplitude_ci_hi REAL;
ALTER TABLE boundaries ADD COLUMN amplitude_runs INTEGER;
DROP VIEW boundary_intervals;
CREATE VIEW boundary_intervals AS
SELECT b.id AS boundary_id, f.name AS refine, b.parameter, b.transition, b.edge,
       b.fixed_json AS fixed, b.lo, b.hi, b.lo_class, b.hi_class, b.status, b.jobs, b.cpu_s,
       b.estimate, b.ci_lo, b.ci_hi, b.ci_open, b.band_lo, b.band_hi, b.separated, b.runs,
       b.undecided, b.amplitude_estimate, b.amplitude_ci_lo, b.amplitude_ci_hi,
       b.amplitude_runs, b.note
FROM boundaries b JOIN refinements f ON f.id = b.refinement_id
ORDER BY f.id, b.id;
"#,
];

/// The version `schema.sql` describes, stored in `PRAGMA user_version`.
pub const VERSION: i64 = 1 + MIGRATIONS.len() as i64;

/// Checks that a database opened read-only can be read by this code: a sweep schema, not newer
/// than this code's. An older one is read as it is (with a warning: newer columns are missing
/// until a writing command migrates it).
pub fn check_readable(conn: &Connection, path: &Path) -> Result<(), DbError> {
    let sql = |e| DbError::from_sqlite(path, e);
    let found: i64 = conn
        .query_row("PRAGMA user_version", [], |r| r.get(0))
        .map_err(sql)?;
    if found > VERSION {
        return Err(DbError::Newer {
            path: path.into(),
            found,
            supported: VERSION,
        });
    }
    if found == 0 {
        return Err(DbError::NotSweep {
            path: path.into(),
            why: "it has no sweep schema version (PRAGMA user_version = 0)".into(),
        });
    }
    if found < VERSION {
        tracing::warn!(
            "database `{}` has schema version {found}, older than this `sweep`'s {VERSION}: \
             read as it is; a writing command (`sweep resume`, `sweep plan`) migrates it",
            path.display()
        );
    }
    Ok(())
}

/// Brings the database at `path` to the current version.
pub fn migrate(conn: &mut Connection, path: &Path) -> Result<(), DbError> {
    migrate_with(conn, path, SCHEMA, MIGRATIONS)
}

/// `migrate` with an explicit schema and steps (the tests use it to check a forward migration).
pub fn migrate_with(
    conn: &mut Connection,
    path: &Path,
    schema: &str,
    steps: &[&str],
) -> Result<(), DbError> {
    let version_now = 1 + steps.len() as i64;
    let sql = |e| DbError::from_sqlite(path, e);
    // The common case, an up-to-date database, needs no write lock.
    let found: i64 = conn
        .query_row("PRAGMA user_version", [], |r| r.get(0))
        .map_err(sql)?;
    if found > version_now {
        return Err(DbError::Newer {
            path: path.into(),
            found,
            supported: version_now,
        });
    }
    if found == version_now {
        return Ok(());
    }
    let tx = conn
        .transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)
        .map_err(sql)?;
    let found: i64 = tx
        .query_row("PRAGMA user_version", [], |r| r.get(0))
        .map_err(sql)?;
    if found > version_now {
        return Err(DbError::Newer {
            path: path.into(),
            found,
            supported: version_now,
        });
    }
    if found == version_now {
        return Ok(());
    }
    if found == 0 {
        let tables: i64 = tx
            .query_row(
                "SELECT count(*) FROM sqlite_schema WHERE type = 'table'",
                [],
                |r| r.get(0),
            )
            .map_err(sql)?;
        if tables > 0 {
            return Err(DbError::NotSweep {
                path: path.into(),
                why: format!(
                    "it has {tables} tables but no sweep schema version (PRAGMA user_version = 0)"
                ),
            });
        }
        tx.execute_batch(schema).map_err(sql)?;
    } else {
        for step in &steps[(found - 1) as usize..] {
            tx.execute_batch(step).map_err(sql)?;
        }
    }
    tx.pragma_update(None, "user_version", version_now)
        .map_err(sql)?;
    tx.commit().map_err(sql)?;
    Ok(())
}
