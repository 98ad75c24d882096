//! `sweep export`: writes results joined with their parameters (or any view) as CSV or JSON.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Args, ValueEnum};
use rusqlite::types::Value;

use super::run::DbArgs;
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
}

/// Export results joined with their parameters as CSV or JSON (to stdout, or --out).
#[derive(Args, Debug)]
pub struct ExportArgs {
    #[arg(long, value_enum, default_value = "csv")]
    pub format: Format,
    #[arg(long, value_enum, default_value = "results")]
    pub what: What,
    /// Write here instead of stdout.
    #[arg(long, short, value_name = "PATH")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub db: DbArgs,
}

pub fn run(args: ExportArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let db = args.db.open()?;
    let sql = match args.what {
        What::Results => "SELECT * FROM results_full ORDER BY job_id",
        What::PhaseDiagram => "SELECT * FROM phase_diagram ORDER BY K, chi, F_r, R",
        What::Hysteresis => "SELECT * FROM hysteresis",
        What::Points => "SELECT * FROM points ORDER BY job_id",
        What::Timings => "SELECT * FROM timings",
    };
    let table = db.table(sql, &[])?;
    let text = match args.format {
        Format::Csv => to_csv(&table),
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
