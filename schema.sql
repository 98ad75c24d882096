-- The sweep job database: sweeps, chains, jobs, results, measurements, states, and the views that
-- turn them into phase diagrams. `sweep` applies this file to a new database (src/db/schema.rs)
-- and records its version in PRAGMA user_version; older databases are migrated forward by the
-- steps listed there, and a database from a newer `sweep` is refused.
--
-- Times are Unix seconds (REAL). Blobs are either inline (`bytes`) or in a file beside the
-- database (`path`, relative to it); either way `sha256` is the hash of the bytes.

-- One row per distinct sweep file content that was planned.
CREATE TABLE sweeps (
    id            INTEGER PRIMARY KEY,
    name          TEXT NOT NULL,
    path          TEXT NOT NULL,          -- as given to `sweep plan`
    content_hash  TEXT NOT NULL,          -- sha256 of the file's bytes
    spec_json     TEXT NOT NULL,          -- the parsed sweep file, as JSON
    planned_at    REAL NOT NULL,
    UNIQUE (path, content_hash)
);

-- A hysteresis chain: jobs that each start from the previous one's final state.
CREATE TABLE chains (
    id            INTEGER PRIMARY KEY,
    chain_key     TEXT NOT NULL UNIQUE,   -- hash of the chain's job keys
    parameter     TEXT NOT NULL,          -- the swept parameter: r, g, chi, R or F_r
    length        INTEGER NOT NULL
);

-- One simulation. Its identity `job_key` is the sha256 of its physical parameters, seed,
-- observables and (in a chain) its predecessor's key: planning twice never adds a job twice.
CREATE TABLE jobs (
    id              INTEGER PRIMARY KEY,
    job_key         TEXT NOT NULL UNIQUE,
    seed            INTEGER NOT NULL,
    chain_id        INTEGER REFERENCES chains(id),
    chain_pos       INTEGER,              -- 0-based position in the chain
    prev_job_id     INTEGER REFERENCES jobs(id),
    -- physical parameters (lengths in units of sigma_1 in the paper's scenes)
    n               INTEGER NOT NULL,
    n1              INTEGER NOT NULL,
    n2              INTEGER NOT NULL,
    lx              REAL NOT NULL,
    lz              REAL NOT NULL,
    lateral         TEXT NOT NULL,        -- fixed | periodic
    gravity         REAL NOT NULL,
    base_kind       TEXT NOT NULL,        -- vibrating | thermal | periodic
    amplitude       REAL NOT NULL,
    omega           REAL NOT NULL,
    phase           REAL NOT NULL,
    base_restitution REAL NOT NULL,
    base_temperature REAL,
    sigma1          REAL NOT NULL,
    mass1           REAL NOT NULL,
    sigma2          REAL,
    mass2           REAL,
    r11             REAL NOT NULL,
    r22             REAL,
    r12             REAL,
    law             TEXT NOT NULL,        -- velocity | constant
    v0              REAL,
    tc              REAL,
    temperature0    REAL NOT NULL,        -- initial temperature
    t_end           REAL NOT NULL,
    epoch           REAL NOT NULL,
    window_t1       REAL,
    window_t2       REAL,
    -- dimensionless numbers: requested by the sweep file (NULL when not on its grid) ...
    req_R           REAL,
    req_F_r         REAL,
    req_K           REAL,
    req_chi         REAL,
    -- ... and realised after rounding N and N_2 (paper, section II)
    R               REAL NOT NULL,        -- pi (1 - r11) N_layers^2
    F_r             REAL NOT NULL,        -- 2 g L_z / (A omega)^2 (inf for a still base)
    K               REAL NOT NULL,        -- 2 / (sqrt(pi) N_layers)
    chi             REAL NOT NULL,        -- N_2 / N
    n_layers        REAL NOT NULL,        -- N sigma_1 / L_x
    restitution_eff           REAL NOT NULL,        -- composition-weighted restitution
    R_eff           REAL NOT NULL,        -- pi (1 - restitution_eff) N_layers^2
    config_json     TEXT NOT NULL,        -- the complete scene file of this job, as JSON
    -- execution
    status          TEXT NOT NULL DEFAULT 'pending'
                    CHECK (status IN ('pending', 'running', 'done', 'failed', 'interrupted')),
    attempts        INTEGER NOT NULL DEFAULT 0,
    owner           TEXT,                 -- host:pid of the process running it
    lease_until     REAL,                 -- the owner must renew before this time
    progress_t      REAL,                 -- simulated time at the last heartbeat
    error           TEXT,                 -- why it failed
    checkpoint_id   INTEGER REFERENCES states(id),
    created_at      REAL NOT NULL,
    started_at      REAL,
    heartbeat_at    REAL,
    finished_at     REAL
);
CREATE INDEX jobs_status ON jobs (status);
CREATE INDEX jobs_chain ON jobs (chain_id, chain_pos);
CREATE INDEX jobs_prev ON jobs (prev_job_id);
CREATE INDEX jobs_point ON jobs (R, F_r, K, chi);

-- Which sweeps planned which jobs (a job may belong to several sweeps).
CREATE TABLE sweep_jobs (
    sweep_id  INTEGER NOT NULL REFERENCES sweeps(id),
    job_id    INTEGER NOT NULL REFERENCES jobs(id),
    point     INTEGER NOT NULL,           -- index of the job in the sweep's plan
    PRIMARY KEY (sweep_id, job_id)
);
CREATE INDEX sweep_jobs_job ON sweep_jobs (job_id);

-- The result of a finished job, written in the same transaction as its measurement, its final
-- state and its status `done`.
CREATE TABLE results (
    job_id            INTEGER PRIMARY KEY REFERENCES jobs(id),
    phi               REAL,               -- circulation Phi (eq. 1)
    phi_err           REAL,               -- its standard error
    phi_abs           REAL,               -- mean |Phi| over sub-windows
    rolls             INTEGER,            -- number of convection rolls
    convergence_json  TEXT,               -- Phi over growing windows
    temperature       REAL,               -- mean kinetic energy per disk at t_end (T in 2D)
    kinetic           REAL,
    potential         REAL,
    injected          REAL,
    dissipated        REAL,
    drift_rel         REAL,               -- relative energy-balance drift
    collisions        INTEGER,
    events            INTEGER,
    collisions_per_s  REAL,
    wall_s            REAL,
    max_overlap       REAL,
    summary_json      TEXT NOT NULL,      -- the run's full summary
    code_version      TEXT NOT NULL,
    host              TEXT NOT NULL,
    finished_at       REAL NOT NULL,
    pressure          REAL,               -- virial pressure, periodic elastic boxes only (else NULL)
    virial            REAL,               -- the run's collision virial, sum of sigma_ij |J|
    floor_impulse_rate REAL,              -- upward impulse of the floor per unit time
    lid_impulse_rate  REAL,               -- downward impulse of the lid per unit time
    phi_err_lower_bound INTEGER,          -- 1 when phi_err is only a lower bound
    phi_err_blocking  REAL,               -- block averaging's error alone (a lower bound without a plateau)
    phi_err_plateau   INTEGER,            -- 1 when blocking reached its plateau
    phi_err_blocks    INTEGER,            -- blocks behind phi_err_blocking
    phi_tau           REAL                -- Phi's correlation time as fitted (simulated time)
);

-- Measured fields and time series (JSON as the run reports them), enough to redraw every figure.
CREATE TABLE measurements (
    job_id       INTEGER PRIMARY KEY REFERENCES jobs(id),
    fields_json  TEXT,                    -- coarse-grained density, velocity, temperature fields
    phi_series_json TEXT,                 -- Phi per sub-window
    series_json  TEXT                     -- energy and collision series
);

-- Engine states: the final state of each finished job (chains start from it) and the latest
-- checkpoint of a running or interrupted job (resume starts from it).
CREATE TABLE states (
    id          INTEGER PRIMARY KEY,
    job_id      INTEGER NOT NULL REFERENCES jobs(id),
    kind        TEXT NOT NULL CHECK (kind IN ('final', 'checkpoint')),
    sim_time    REAL NOT NULL,
    size        INTEGER NOT NULL,
    sha256      TEXT NOT NULL,
    bytes       BLOB,                     -- inline, or ...
    path        TEXT,                     -- ... a file beside the database
    created_at  REAL NOT NULL,
    CHECK ((bytes IS NULL) <> (path IS NULL))
);
CREATE UNIQUE INDEX states_final ON states (job_id) WHERE kind = 'final';
CREATE INDEX states_job ON states (job_id, kind);

-- One row per job with its dimensionless point and its result (NULL until done).
CREATE VIEW points AS
SELECT j.id AS job_id, j.job_key, j.status, j.seed, j.chain_id, j.chain_pos,
       j.R, j.F_r, j.K, j.chi, j.R_eff, j.restitution_eff, j.r11, j.n, j.n2, j.lx, j.lz,
       r.phi, r.phi_err, r.phi_abs, r.rolls, r.temperature, r.wall_s, r.phi_err_lower_bound
FROM jobs j LEFT JOIN results r ON r.job_id = j.id;

-- The phase diagram: one row per (R, F_r, K, chi) point outside chains, averaged over seeds.
-- phi_err combines the per-seed errors; phi_err_lower_bound is 1 when any of them is a lower bound.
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

-- Hysteresis loops: the jobs of every chain in order, with the value of the chained parameter.
CREATE VIEW hysteresis AS
SELECT c.id AS chain_id, c.parameter, j.chain_pos, j.seed,
       CASE c.parameter WHEN 'r' THEN j.r11 WHEN 'g' THEN j.gravity WHEN 'chi' THEN j.chi
                        WHEN 'R' THEN j.R WHEN 'F_r' THEN j.F_r END AS value,
       j.R, j.F_r, j.K, j.chi, j.status, r.phi, r.phi_err, r.phi_abs, r.rolls,
       r.phi_err_lower_bound
FROM chains c JOIN jobs j ON j.chain_id = c.id LEFT JOIN results r ON r.job_id = j.id
ORDER BY c.id, j.chain_pos;

-- Every result joined with every parameter of its job (what `sweep export` writes); finished_at
-- as an ISO 8601 UTC time, finished_at_unix as Unix seconds.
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
FROM jobs j JOIN results r ON r.job_id = j.id;

-- Where the wall time of each finished job went: in the engine (`wall_s`, measured by the run)
-- and around it (claiming, loading, storing: `overhead_s`). `sweep export --what timings`.
CREATE VIEW timings AS
SELECT j.id AS job_id, j.job_key, j.n, j.t_end, j.attempts, r.wall_s,
       j.finished_at - j.started_at AS job_s,
       j.finished_at - j.started_at - r.wall_s AS overhead_s,
       (j.finished_at - j.started_at - r.wall_s) / r.wall_s AS overhead_rel,
       r.collisions_per_s, r.host
FROM jobs j JOIN results r ON r.job_id = j.id
ORDER BY j.id;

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

-- One boundary: a transition along `parameter` at the `across` point `fixed_json`. `lo` and
-- `hi` are one realisation's bracket; `estimate`, `ci_lo`, `ci_hi`, `band_lo` and `band_hi` the
-- ensemble's (refine/ensemble.rs): a logistic P(class of `hi` | value) fitted to every decided
-- realisation of every seed.
CREATE TABLE boundaries (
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
    amplitude_estimate REAL,              -- the onset where A^2 of the convective side extrapolates to 0
    amplitude_ci_lo REAL,                 -- its 95 % (Fieller) interval
    amplitude_ci_hi REAL,
    amplitude_runs INTEGER,               -- realisations in that fit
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
       b.estimate, b.ci_lo, b.ci_hi, b.ci_open, b.band_lo, b.band_hi, b.separated, b.runs,
       b.undecided, b.amplitude_estimate, b.amplitude_ci_lo, b.amplitude_ci_hi,
       b.amplitude_runs, b.note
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
