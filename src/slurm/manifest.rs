//! `sweep export --slurm DIR`: the manifest (which jobs each array task runs, with everything a
//! worker needs to run them without the database) and the sbatch array script that runs it.
//!
//! A chain is one task, its steps in order; independent jobs are grouped `per_task` to a task,
//! since Slurm takes seconds to schedule each task. The array stays below Slurm's default
//! `MaxArraySize` (1001).

use std::collections::{BTreeMap, HashSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use serde::{Deserialize, Serialize};

use super::files::{parse_json, read_limited, write_atomically, MAX_RECORD_BYTES};
use crate::db::{Db, JobStatus};

/// `format` of a manifest.
pub const MANIFEST_FORMAT: &str = "sweep-slurm-manifest";
pub const MANIFEST_VERSION: u32 = 1;

/// The longest interval between checkpoints a manifest may ask for (a year).
pub const MAX_CHECKPOINT_EVERY: f64 = 3.2e7;

/// Slurm's default `MaxArraySize` is 1001: indices 0..=1000.
pub const DEFAULT_MAX_TASKS: usize = 1000;

/// `DIR/manifest-NNN.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub version: u32,
    /// `manifest-NNN`.
    pub name: String,
    pub created_at: f64,
    pub code_version: String,
    /// The database it was exported from (for the reader; workers never open it).
    pub database: String,
    /// Wall seconds between a running job's checkpoints (None: only when signalled).
    pub checkpoint_every: Option<f64>,
    pub tasks: Vec<Task>,
}

/// One array task: its jobs, run in order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Task {
    pub task: usize,
    pub jobs: Vec<ManifestJob>,
}

/// A job as a worker needs it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ManifestJob {
    pub key: String,
    pub label: String,
    /// The complete scene file (the database's `config_json`).
    pub scene: serde_json::Value,
    /// The previous chain step's key: this job starts from its final state.
    pub prev: Option<String>,
    /// Relabel disks 0..N_2 as species 2 first (a chain step in chi): the new N_2.
    pub relabel: Option<usize>,
    /// Where the previous step's final state is when it was done before this export (in
    /// `DIR/states/`); None: in `DIR/results/`, written by an earlier job of this task.
    pub prev_state: Option<StateRef>,
}

/// A state file inside `DIR`, with its hash.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateRef {
    pub path: String,
    pub sha256: String,
}

impl Manifest {
    /// Reads and checks a manifest: its format and version this code's, every key a job key
    /// (so that every file a worker writes is inside the folder), every earlier state a file of
    /// `DIR/states/`, task numbers distinct. A refusal names the file, the key and the value.
    pub fn read(path: &Path) -> anyhow::Result<Manifest> {
        let text = read_limited(path, MAX_RECORD_BYTES)?;
        let v: serde_json::Value = parse_json(path, "a sweep manifest", &text)?;
        let (format, version) = (v.get("format"), v.get("version"));
        if format.and_then(|f| f.as_str()) != Some(MANIFEST_FORMAT)
            || version.and_then(|f| f.as_u64()) != Some(MANIFEST_VERSION as u64)
        {
            let show =
                |x: Option<&serde_json::Value>| x.map_or("missing".to_string(), |x| x.to_string());
            anyhow::bail!(
                "`{}` has key `format` = {} and `version` = {}; this `sweep` reads `{MANIFEST_FORMAT}` version {MANIFEST_VERSION}",
                path.display(),
                show(format),
                show(version)
            );
        }
        let m: Manifest = parse_json(path, "a sweep manifest", &text)?;
        m.check()
            .map_err(|e| anyhow::anyhow!("`{}`: {e}", path.display()))?;
        Ok(m)
    }

    fn check(&self) -> Result<(), String> {
        if let Some(s) = self.checkpoint_every {
            if !(s.is_finite() && (0.0..=MAX_CHECKPOINT_EVERY).contains(&s)) {
                return Err(format!(
                    "key `checkpoint_every` = {s} is not a number of seconds in 0..={MAX_CHECKPOINT_EVERY}"
                ));
            }
        }
        let mut tasks = HashSet::new();
        for (i, t) in self.tasks.iter().enumerate() {
            if !tasks.insert(t.task) {
                return Err(format!(
                    "key `tasks[{i}].task` = {}: a second task of that number",
                    t.task
                ));
            }
            for (j, job) in t.jobs.iter().enumerate() {
                let at = format!("tasks[{i}].jobs[{j}]");
                let key = |k: &str, v: &str| {
                    if super::files::is_job_key(v) {
                        Ok(())
                    } else {
                        Err(format!(
                            "key `{at}.{k}` = `{}` is not a job key (64 hex digits)",
                            v.escape_debug()
                        ))
                    }
                };
                key("key", &job.key)?;
                if let Some(p) = &job.prev {
                    key("prev", p)?;
                }
                if let Some(s) = &job.prev_state {
                    let file = s
                        .path
                        .strip_prefix(super::STATES)
                        .and_then(|r| r.strip_prefix('/'))
                        .and_then(|r| r.strip_suffix(".state"));
                    if !file.is_some_and(super::files::is_job_key) {
                        return Err(format!(
                            "key `{at}.prev_state.path` = `{}` is not a state file `{}/KEY.state` of the folder",
                            s.path.escape_debug(),
                            super::STATES
                        ));
                    }
                    if !super::files::is_sha256(&s.sha256) {
                        return Err(format!(
                            "key `{at}.prev_state.sha256` = `{}` is not 64 hex digits",
                            s.sha256.escape_debug()
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// Every job key in the manifest.
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.tasks
            .iter()
            .flat_map(|t| t.jobs.iter().map(|j| j.key.as_str()))
    }
}

/// How `export` writes the manifest and the script.
#[derive(Clone, Debug)]
pub struct ExportOptions {
    /// Leave out the jobs whose result is already in `DIR/results` (not yet ingested).
    pub missing: bool,
    /// Independent jobs per array task (raised when the array would exceed `max_tasks`).
    pub per_task: usize,
    pub max_tasks: usize,
    pub partition: Option<String>,
    /// Slurm's `--time`: `MM`, `HH:MM:SS`, `D-HH:MM:SS`, ...
    pub time: String,
    pub cpus_per_task: u32,
    /// At most this many tasks at once (`--array=...%M`).
    pub max_running: Option<usize>,
    /// Seconds before the time limit at which Slurm sends SIGTERM (`--signal=B:TERM@s`).
    pub signal_lead: u64,
    /// Wall seconds between checkpoints of a running job (0: only on SIGTERM).
    pub checkpoint_every: f64,
    /// Extra `#SBATCH` lines, written as given (with or without the `#SBATCH` prefix).
    pub sbatch_lines: Vec<String>,
    /// The `sweep` binary the compute nodes run.
    pub sweep_bin: PathBuf,
    pub job_name: String,
}

/// What `export` wrote.
#[derive(Clone, Debug)]
pub struct ExportReport {
    /// None when no job was left to export.
    pub manifest: Option<PathBuf>,
    pub script: Option<PathBuf>,
    pub tasks: usize,
    pub jobs: usize,
    pub per_task: usize,
    /// Jobs left out: done in the database, result waiting in `DIR/results`, running locally.
    pub done: usize,
    pub in_folder: usize,
    pub running: usize,
}

struct Row {
    key: String,
    config: String,
    chain: Option<i64>,
    n2: i64,
    status: JobStatus,
    prev: Option<(i64, String, i64, JobStatus)>,
    label: String,
}

/// Writes `DIR/manifest-NNN.json` and `DIR/sweep-NNN.sbatch` for the jobs of `db` that are not
/// done (with `missing`, nor have a result in `DIR`). Reads the database, never writes it.
pub fn export(db: &Db, dir: &Path, opts: &ExportOptions) -> anyhow::Result<ExportReport> {
    let time_s = parse_slurm_time(&opts.time)?;
    if opts.signal_lead >= time_s {
        anyhow::bail!(
            "`--signal-lead` {} s is not shorter than `--time` `{}` ({time_s} s): a task would be signalled before it starts",
            opts.signal_lead,
            opts.time
        );
    }
    if !(opts.checkpoint_every.is_finite()
        && (0.0..=MAX_CHECKPOINT_EVERY).contains(&opts.checkpoint_every))
    {
        anyhow::bail!(
            "`--checkpoint-every` {} is not a number of seconds in 0..={MAX_CHECKPOINT_EVERY}",
            opts.checkpoint_every
        );
    }
    if opts.max_tasks == 0 || opts.max_tasks > 1_000_000 {
        anyhow::bail!(
            "`--max-tasks` {} is out of range 1..=1000000",
            opts.max_tasks
        );
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create `{}`", dir.display()))?;
    let dir = dir
        .canonicalize()
        .with_context(|| format!("cannot resolve `{}`", dir.display()))?;
    let in_folder: HashSet<String> = super::keys_in(&dir, super::RESULTS, "json")
        .with_context(|| format!("cannot list `{}`", dir.join(super::RESULTS).display()))?
        .into_iter()
        .collect();
    let rows = job_rows(db)?;

    let mut report = ExportReport {
        manifest: None,
        script: None,
        tasks: 0,
        jobs: 0,
        per_task: opts.per_task.max(1),
        done: 0,
        in_folder: 0,
        running: 0,
    };
    // Keys whose result exists or will exist (done, in the folder, or in this manifest).
    let mut excluded_running: HashSet<String> = HashSet::new();
    let mut chains: BTreeMap<i64, Vec<ManifestJob>> = BTreeMap::new();
    let mut single: Vec<ManifestJob> = Vec::new();
    let mut exported: HashSet<String> = HashSet::new();
    for r in &rows {
        if r.status == JobStatus::Done {
            report.done += 1;
            continue;
        }
        if opts.missing && in_folder.contains(&r.key) {
            report.in_folder += 1;
            continue;
        }
        if r.status == JobStatus::Running {
            report.running += 1;
            excluded_running.insert(r.key.clone());
            continue;
        }
        let mut job = ManifestJob {
            key: r.key.clone(),
            label: r.label.clone(),
            scene: serde_json::from_str(&r.config)
                .with_context(|| format!("job `{}` has an unreadable `config_json`", r.key))?,
            prev: None,
            relabel: None,
            prev_state: None,
        };
        if let Some((prev_id, prev_key, prev_n2, prev_status)) = &r.prev {
            if excluded_running.contains(prev_key) {
                tracing::warn!(job = %super::super::orchestrate::short(&r.key), "left out: its previous chain step is running here");
                report.running += 1;
                excluded_running.insert(r.key.clone());
                continue;
            }
            job.prev = Some(prev_key.clone());
            job.relabel = (*prev_n2 != r.n2).then_some(r.n2 as usize);
            if *prev_status == JobStatus::Done {
                job.prev_state = Some(copy_final_state(db, &dir, *prev_id, prev_key)?);
            } else if !exported.contains(prev_key) && !in_folder.contains(prev_key) {
                anyhow::bail!(
                    "job `{}` follows `{prev_key}`, which is neither done, nor in `{}`, nor exported",
                    r.key,
                    dir.display()
                );
            }
        }
        exported.insert(r.key.clone());
        match r.chain {
            Some(c) => chains.entry(c).or_default().push(job),
            None => single.push(job),
        }
    }
    if exported.is_empty() {
        return Ok(report);
    }

    let n_chains = chains.len();
    if n_chains > opts.max_tasks || (n_chains == opts.max_tasks && !single.is_empty()) {
        anyhow::bail!(
            "{n_chains} chains need {n_chains} array tasks, more than `--max-tasks` {} allows; export part of the sweep, or raise the cluster's MaxArraySize and `--max-tasks`",
            opts.max_tasks
        );
    }
    let room = opts.max_tasks - n_chains;
    let mut per_task = opts.per_task.max(1);
    if !single.is_empty() && single.len().div_ceil(per_task) > room {
        per_task = single.len().div_ceil(room);
    }
    let mut tasks: Vec<Task> = chains
        .into_values()
        .map(|jobs| Task { task: 0, jobs })
        .collect();
    for chunk in single.chunks(per_task) {
        tasks.push(Task {
            task: 0,
            jobs: chunk.to_vec(),
        });
    }
    for (i, t) in tasks.iter_mut().enumerate() {
        t.task = i;
    }

    let number = next_number(&dir)?;
    let name = format!("manifest-{number:03}");
    let manifest = Manifest {
        format: MANIFEST_FORMAT.into(),
        version: MANIFEST_VERSION,
        name: name.clone(),
        created_at: crate::db::now(),
        code_version: crate::db::code_version(),
        database: db
            .path()
            .canonicalize()
            .unwrap_or_else(|_| db.path().into())
            .display()
            .to_string(),
        checkpoint_every: (opts.checkpoint_every > 0.0).then_some(opts.checkpoint_every),
        tasks,
    };
    let manifest_path = dir.join(format!("{name}.json"));
    let text = serde_json::to_string_pretty(&manifest).context("serialising the manifest")?;
    write_atomically(&manifest_path, text.as_bytes())?;
    std::fs::create_dir_all(dir.join(super::LOGS))
        .with_context(|| format!("cannot create `{}`", dir.join(super::LOGS).display()))?;
    let script_path = dir.join(format!("sweep-{number:03}.sbatch"));
    let script = sbatch_script(&manifest, &manifest_path, &dir, opts);
    write_atomically(&script_path, script.as_bytes())?;

    report.tasks = manifest.tasks.len();
    report.jobs = exported.len();
    report.per_task = per_task;
    report.manifest = Some(manifest_path);
    report.script = Some(script_path);
    Ok(report)
}

fn job_rows(db: &Db) -> anyhow::Result<Vec<Row>> {
    let sql = format!(
        "SELECT j.job_key, j.config_json, j.chain_id, j.n2, j.status,
                p.id, p.job_key, p.n2, p.status, {}
         FROM jobs j LEFT JOIN jobs p ON p.id = j.prev_job_id
         ORDER BY j.chain_id IS NULL, j.chain_id, j.chain_pos, j.id",
        label_sql("j")
    );
    let e = |e| crate::db::DbError::from_sqlite(db.path(), e);
    let mut st = db.conn().prepare(&sql).map_err(e)?;
    let rows = st
        .query_map([], |r| {
            let prev_id: Option<i64> = r.get(5)?;
            Ok(Row {
                key: r.get(0)?,
                config: r.get(1)?,
                chain: r.get(2)?,
                n2: r.get(3)?,
                status: r.get(4)?,
                prev: match prev_id {
                    Some(id) => Some((id, r.get(6)?, r.get(7)?, r.get(8)?)),
                    None => None,
                },
                label: r.get(9)?,
            })
        })
        .map_err(e)?
        .collect::<Result<Vec<_>, _>>()
        .map_err(e)?;
    Ok(rows)
}

/// The job label of `db::jobs` (`R=.. F_r=.. K=.. chi=.. seed=..`) for table alias `t`.
fn label_sql(t: &str) -> String {
    format!(
        "printf('R=%.4g F_r=%s K=%.4g chi=%.3g seed=%d', {t}.R, coalesce(printf('%.4g', {t}.F_r), 'inf'), {t}.K, {t}.chi, {t}.seed)"
    )
}

/// Copies the final state of a job done in the database to `DIR/states/KEY.state`.
fn copy_final_state(db: &Db, dir: &Path, job_id: i64, key: &str) -> anyhow::Result<StateRef> {
    let state_id = db
        .final_state_id(job_id)?
        .with_context(|| format!("job `{key}` is done but has no final state"))?;
    let bytes = db.get_state(state_id)?;
    let rel = format!("{}/{key}.state", super::STATES);
    let target = dir.join(&rel);
    if !target.exists() {
        write_atomically(&target, &bytes)?;
    }
    Ok(StateRef {
        path: rel,
        sha256: crate::plan::hex_sha256(&bytes),
    })
}

/// One more than the highest `manifest-NNN.json` in `dir`.
fn next_number(dir: &Path) -> anyhow::Result<u32> {
    let mut n = 0;
    for p in super::manifests_in(dir).with_context(|| format!("cannot list `{}`", dir.display()))? {
        let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        if let Some(k) = stem
            .strip_prefix("manifest-")
            .and_then(|k| k.parse::<u32>().ok())
        {
            n = n.max(k);
        }
    }
    Ok(n + 1)
}

/// The sbatch array script for `manifest`.
pub fn sbatch_script(
    manifest: &Manifest,
    manifest_path: &Path,
    dir: &Path,
    opts: &ExportOptions,
) -> String {
    let k = manifest.tasks.len();
    let mut s = String::new();
    let _ = writeln!(s, "#!/bin/bash");
    let _ = writeln!(
        s,
        "# Written by `sweep export --slurm` ({}): {k} array tasks, {} jobs.",
        manifest.code_version,
        manifest.keys().count()
    );
    let _ = writeln!(
        s,
        "# Submit with `sbatch {}`; afterwards `sweep ingest {}`.",
        shell_quote(
            &dir.join(format!(
                "sweep-{}.sbatch",
                &manifest.name["manifest-".len()..]
            ))
            .display()
            .to_string()
        ),
        shell_quote(&dir.display().to_string())
    );
    let _ = writeln!(s, "#SBATCH --job-name={}", opts.job_name);
    match opts.max_running {
        Some(m) => {
            let _ = writeln!(s, "#SBATCH --array=0-{}%{}", k - 1, m.max(1));
        }
        None => {
            let _ = writeln!(s, "#SBATCH --array=0-{}", k - 1);
        }
    }
    let _ = writeln!(s, "#SBATCH --time={}", opts.time);
    let _ = writeln!(s, "#SBATCH --cpus-per-task={}", opts.cpus_per_task.max(1));
    let _ = writeln!(s, "#SBATCH --ntasks=1");
    // B: the batch shell, which `exec` below replaces by the worker, gets SIGTERM this long
    // before the time limit and checkpoints its running job.
    let _ = writeln!(s, "#SBATCH --signal=B:TERM@{}", opts.signal_lead);
    let _ = writeln!(s, "#SBATCH --requeue");
    let _ = writeln!(s, "#SBATCH --open-mode=append");
    let _ = writeln!(
        s,
        "#SBATCH --output={}/{}/%A_%a.out",
        dir.display(),
        super::LOGS
    );
    if let Some(p) = &opts.partition {
        let _ = writeln!(s, "#SBATCH --partition={p}");
    }
    for line in &opts.sbatch_lines {
        let line = line.trim();
        if line.starts_with("#SBATCH") {
            let _ = writeln!(s, "{line}");
        } else {
            let _ = writeln!(s, "#SBATCH {line}");
        }
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "exec {} worker --manifest {} --task \"$SLURM_ARRAY_TASK_ID\"",
        shell_quote(&opts.sweep_bin.display().to_string()),
        shell_quote(&manifest_path.display().to_string())
    );
    s
}

/// Single-quotes `s` for the shell when it needs it.
fn shell_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c))
    {
        s.into()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// Seconds in a Slurm time limit: `M`, `M:S`, `H:M:S`, `D-H`, `D-H:M`, `D-H:M:S`.
pub fn parse_slurm_time(t: &str) -> anyhow::Result<u64> {
    let bad = || {
        anyhow::anyhow!(
            "`--time` `{t}` is not a Slurm time limit (MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS)"
        )
    };
    let num = |s: &str| s.trim().parse::<u64>().map_err(|_| bad());
    let (days, rest) = match t.split_once('-') {
        Some((d, r)) => (Some(num(d)?), r),
        None => (None, t),
    };
    let parts: Vec<u64> = rest.split(':').map(num).collect::<Result<_, _>>()?;
    let s = match (days, parts.as_slice()) {
        (None, [m]) => m * 60,
        (None, [m, s]) => m * 60 + s,
        (None, [h, m, s]) => h * 3600 + m * 60 + s,
        (Some(d), [h]) => d * 86400 + h * 3600,
        (Some(d), [h, m]) => d * 86400 + h * 3600 + m * 60,
        (Some(d), [h, m, s]) => d * 86400 + h * 3600 + m * 60 + s,
        _ => return Err(bad()),
    };
    if s == 0 {
        return Err(bad());
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::parse_slurm_time;

    #[test]
    fn slurm_time_limits_in_seconds() {
        for (t, s) in [
            ("30", 1800),
            ("5:30", 330),
            ("01:00:00", 3600),
            ("1-0", 86400),
            ("1-02:03", 93780),
            ("2-00:00:10", 172810),
        ] {
            assert_eq!(parse_slurm_time(t).unwrap(), s, "{t}");
        }
        for t in ["", "0", "a:b", "1:2:3:4", "-1"] {
            assert!(parse_slurm_time(t).is_err(), "{t}");
        }
    }
}
