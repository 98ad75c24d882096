//! `sweep export`: writes results joined with their parameters (or any view) as CSV or JSON;
//! with `--slurm DIR`, a manifest and an sbatch array script for a Slurm cluster instead.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Args, ValueEnum};
use rusqlite::types::Value;

use super::args::DbArgs;
use crate::db::Table;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Format {
    Csv,
    Json,
}

/// What to export: a table or view of the database.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum What {
    /// Every result with every parameter of its job (`results_full`).
    Results,
    /// One row per (R, F_r, K, chi), averaged over seeds (`phase_diagram`).
    PhaseDiagram,
    /// Chains in order with the chained value (`hysteresis`).
    Hysteresis,
    /// Every job with its point and result, done or not (`points`).
    Points,
    /// Wall time per finished job, in the engine and around it (`timings`).
    Timings,
    /// The boundaries of `sweep refine` with their brackets (`boundary_intervals`).
    Boundaries,
}

/// Export results as CSV or JSON, or the jobs left as a Slurm array (`--slurm DIR`).
///
/// Results are joined with their parameters (to stdout, or --out). With `--slurm DIR`: a
/// manifest and an sbatch array script that run the jobs not yet done on a Slurm cluster (then
/// `sbatch DIR/sweep-NNN.sbatch`, and `sweep ingest DIR` afterwards).
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// Output format: CSV with a header line, or a JSON array of objects keyed by column.
    #[arg(long, value_enum, default_value = "csv")]
    pub format: Format,
    /// Which table or view to export.
    #[arg(long, value_enum, default_value = "results")]
    pub what: What,
    /// Write here instead of stdout.
    #[arg(long, short, value_name = "PATH")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub db: DbArgs,
    #[command(flatten)]
    pub slurm: SlurmExportArgs,
}

/// The options of `sweep export --slurm DIR`.
#[derive(Args, Debug)]
pub struct SlurmExportArgs {
    /// Write a Slurm manifest and sbatch script into this folder (results come back into it).
    #[arg(long, value_name = "DIR", help_heading = "Slurm")]
    pub slurm: Option<PathBuf>,
    /// Only the jobs still without a result: not done in the database, no result in DIR.
    #[arg(long, requires = "slurm", help_heading = "Slurm")]
    pub missing: bool,
    /// Independent jobs per array task (chains are one task each).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 4,
        requires = "slurm",
        help_heading = "Slurm"
    )]
    pub per_task: usize,
    /// Most array tasks per manifest (Slurm's default MaxArraySize 1001 allows 1000).
    #[arg(long, value_name = "K", default_value_t = crate::slurm::manifest::DEFAULT_MAX_TASKS, requires = "slurm", help_heading = "Slurm")]
    pub max_tasks: usize,
    /// `#SBATCH --partition`.
    #[arg(long, value_name = "NAME", requires = "slurm", help_heading = "Slurm")]
    pub partition: Option<String>,
    /// `#SBATCH --time` of each task (MM, HH:MM:SS, D-HH:MM:SS).
    #[arg(
        long,
        value_name = "LIMIT",
        default_value = "04:00:00",
        requires = "slurm",
        help_heading = "Slurm"
    )]
    pub time: String,
    /// `#SBATCH --cpus-per-task`.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 1,
        requires = "slurm",
        help_heading = "Slurm"
    )]
    pub cpus_per_task: u32,
    /// At most this many tasks at once (`--array=0-(K-1)%M`).
    #[arg(
        long,
        value_name = "M",
        default_value_t = 100,
        requires = "slurm",
        help_heading = "Slurm"
    )]
    pub max_running: usize,
    /// Seconds before the time limit at which a task is told to checkpoint (`--signal=B:TERM@s`).
    #[arg(
        long,
        value_name = "SECS",
        default_value_t = 300,
        requires = "slurm",
        help_heading = "Slurm"
    )]
    pub signal_lead: u64,
    /// Wall-clock seconds between checkpoints of a running job on the cluster (0: only on SIGTERM).
    #[arg(
        long,
        value_name = "SECS",
        default_value_t = 600.0,
        requires = "slurm",
        help_heading = "Slurm",
        value_parser = super::args::seconds
    )]
    pub checkpoint_every: f64,
    /// An extra `#SBATCH` line (repeatable), e.g. `--sbatch '--account=proj42'`.
    #[arg(
        long = "sbatch",
        allow_hyphen_values = true,
        value_name = "LINE",
        requires = "slurm",
        help_heading = "Slurm"
    )]
    pub sbatch_lines: Vec<String>,
    /// The `sweep` binary the compute nodes run [default: this one].
    #[arg(long, value_name = "PATH", requires = "slurm", help_heading = "Slurm")]
    pub sweep_bin: Option<PathBuf>,
    /// `#SBATCH --job-name`.
    #[arg(
        long,
        value_name = "NAME",
        default_value = "sweep",
        requires = "slurm",
        help_heading = "Slurm"
    )]
    pub job_name: String,
}

pub fn run(args: ExportArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let db = args.db.open_read_only()?;
    if let Some(dir) = &args.slurm.slurm {
        return export_slurm(&db, dir, &args.slurm, quiet);
    }
    let sql = match args.what {
        What::Results => "SELECT * FROM results_full ORDER BY job_id",
        What::PhaseDiagram => "SELECT * FROM phase_diagram ORDER BY K, chi, F_r, R",
        What::Hysteresis => "SELECT * FROM hysteresis",
        What::Points => "SELECT * FROM points ORDER BY job_id",
        What::Timings => "SELECT * FROM timings",
        What::Boundaries => crate::refine::store::EXPORT_SQL,
    };
    let table = db.table(sql, &[])?;
    let text = match args.format {
        Format::Csv => to_csv(&table),
        Format::Json if matches!(args.what, What::Boundaries) => boundaries_json(&table),
        Format::Json => to_json(&table),
    };
    match &args.out {
        Some(p) => {
            std::fs::write(p, text).with_context(|| format!("cannot write `{}`", p.display()))?
        }
        None => {
            let mut out = std::io::stdout().lock();
            if let Err(e) = out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
                if e.kind() != std::io::ErrorKind::BrokenPipe {
                    return Err(e).context("cannot write to stdout");
                }
            }
        }
    }
    if !quiet {
        eprintln!("exported {} rows", table.rows.len());
    }
    Ok(ExitCode::SUCCESS)
}

fn export_slurm(
    db: &crate::db::Db,
    dir: &std::path::Path,
    a: &SlurmExportArgs,
    quiet: bool,
) -> anyhow::Result<ExitCode> {
    let sweep_bin = match &a.sweep_bin {
        Some(p) => p.clone(),
        None => std::env::current_exe()
            .context("cannot find this `sweep` binary; give `--sweep-bin`")?,
    };
    let opts = crate::slurm::ExportOptions {
        missing: a.missing,
        per_task: a.per_task,
        max_tasks: a.max_tasks,
        partition: a.partition.clone(),
        time: a.time.clone(),
        cpus_per_task: a.cpus_per_task,
        max_running: Some(a.max_running),
        signal_lead: a.signal_lead,
        checkpoint_every: a.checkpoint_every,
        sbatch_lines: a.sbatch_lines.clone(),
        sweep_bin,
        job_name: a.job_name.clone(),
    };
    let r = crate::slurm::export(db, dir, &opts)?;
    let left_out = format!(
        "left out: {} done in the database, {} with a result waiting in the folder, {} running here",
        r.done, r.in_folder, r.running
    );
    match (&r.manifest, &r.script) {
        (Some(m), Some(s)) => {
            // The script's path on stdout, for `sbatch $(sweep export --slurm DIR)`.
            println!("{}", s.display());
            if !quiet {
                eprintln!(
                    "exported {} jobs in {} array tasks ({} independent jobs per task) to `{}`; {left_out}\nsubmit with `sbatch {}`, then `sweep ingest {}`",
                    r.jobs,
                    r.tasks,
                    r.per_task,
                    m.display(),
                    s.display(),
                    dir.display()
                );
            }
        }
        _ => {
            if !quiet {
                eprintln!("nothing to export: every job has a result ({left_out})");
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn csv_field(v: &Value) -> String {
    match v {
        Value::Null => String::new(),
        Value::Integer(i) => i.to_string(),
        Value::Real(x) => format!("{x:?}"),
        Value::Text(s) if s.contains([',', '"', '\n', '\r']) => {
            format!("\"{}\"", s.replace('"', "\"\""))
        }
        Value::Text(s) => s.clone(),
        Value::Blob(b) => format!("<{} bytes>", b.len()),
    }
}

/// RFC 4180 CSV with a header line; reals at full precision.
pub fn to_csv(t: &Table) -> String {
    let mut s = t.columns.join(",");
    s.push('\n');
    for row in &t.rows {
        s.push_str(&row.iter().map(csv_field).collect::<Vec<_>>().join(","));
        s.push('\n');
    }
    s
}

/// An array of objects, one per row.
pub fn to_json(t: &Table) -> String {
    let rows: Vec<serde_json::Value> = t
        .rows
        .iter()
        .map(|row| {
            let obj = t
                .columns
                .iter()
                .zip(row)
                .map(|(c, v)| {
                    let j = match v {
                        Value::Null => serde_json::Value::Null,
                        Value::Integer(i) => (*i).into(),
                        Value::Real(x) => serde_json::Number::from_f64(*x)
                            .map_or(serde_json::Value::Null, Into::into),
                        Value::Text(s) => s.clone().into(),
                        Value::Blob(b) => format!("<{} bytes>", b.len()).into(),
                    };
                    (c.clone(), j)
                })
                .collect();
            serde_json::Value::Object(obj)
        })
        .collect();
    serde_json::to_string_pretty(&rows).expect("JSON values serialise") + "\n"
}

/// `sweep export --what boundaries --format json`: as `to_json`, with `fixed` (the
/// `across` coordinates) as an object rather than its JSON text.
pub fn boundaries_json(t: &crate::db::Table) -> String {
    let mut v: serde_json::Value = serde_json::from_str(&to_json(t)).expect("to_json writes JSON");
    for row in v.as_array_mut().into_iter().flatten() {
        if let Some(f) = row.get_mut("fixed") {
            if let Some(s) = f.as_str() {
                *f = serde_json::from_str(s).unwrap_or(serde_json::Value::Null);
            }
        }
    }
    serde_json::to_string_pretty(&v).expect("JSON values serialise") + "\n"
}
