//! The files a worker leaves in `DIR/results` and `DIR/failed`: one JSON record per job, with
//! the run's result as the database stores it, its provenance, and the hash of its final state.

use std::path::Path;

use anyhow::Context as _;
use serde::{Deserialize, Serialize};

use super::files::{parse_json, read_checked, read_limited, write_atomically, MAX_RECORD_BYTES};
use crate::db::{Finished, ResultFields};

/// `format` of a result record.
pub const RESULT_FORMAT: &str = "sweep-slurm-result";
/// `format` of a failure record.
pub const FAILURE_FORMAT: &str = "sweep-slurm-failure";
/// The version of both record formats.
pub const RECORD_VERSION: u32 = 1;

/// Where and how a job ran on the cluster.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// `code_version()` of the worker's `sweep`.
    pub code_version: String,
    pub host: String,
    /// `SLURM_ARRAY_JOB_ID` (or `SLURM_JOB_ID` outside an array); None outside Slurm.
    pub slurm_job_id: Option<String>,
    /// `SLURM_ARRAY_TASK_ID`.
    pub slurm_task_id: Option<String>,
    /// The manifest's file name and the task number in it.
    pub manifest: String,
    pub task: usize,
    /// Unix seconds: when this attempt started the job, and when it finished.
    pub started_at: f64,
    pub finished_at: f64,
    /// Wall seconds of the engine run in this attempt (the result's `wall_s`).
    pub wall_s: Option<f64>,
    /// Simulated time of the checkpoint this attempt resumed from (None: from its start).
    pub resumed_from: Option<f64>,
}

/// `DIR/results/KEY.json`: a finished job. Its final state is `KEY.state` beside it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResultRecord {
    pub format: String,
    pub version: u32,
    pub job_key: String,
    pub label: String,
    pub provenance: Provenance,
    pub final_state_sha256: String,
    pub final_time: f64,
    pub result: ResultFields,
}

/// The database's `Finished` from a result file's fields and the final state's bytes.
pub fn into_finished(result: ResultFields, final_state: Vec<u8>, final_time: f64) -> Finished {
    Finished {
        result,
        final_state,
        final_time,
    }
}

/// `DIR/failed/KEY.json`: a job whose run failed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailureRecord {
    pub format: String,
    pub version: u32,
    pub job_key: String,
    pub label: String,
    pub provenance: Provenance,
    pub error: String,
}

/// Writes a finished job: first its state, then the record that names the state's hash, so a
/// record present means a complete result.
pub fn write_result(
    dir: &Path,
    key: &str,
    label: &str,
    provenance: Provenance,
    f: &Finished,
) -> anyhow::Result<()> {
    write_atomically(&super::result_state_path(dir, key), &f.final_state)?;
    let rec = ResultRecord {
        format: RESULT_FORMAT.into(),
        version: RECORD_VERSION,
        job_key: key.into(),
        label: label.into(),
        provenance,
        final_state_sha256: crate::plan::hex_sha256(&f.final_state),
        final_time: f.final_time,
        result: f.result.clone(),
    };
    let text = serde_json::to_string_pretty(&rec).context("serialising a result record")?;
    write_atomically(&super::result_path(dir, key), text.as_bytes())?;
    // A result supersedes an earlier failure of the same job.
    let _ = std::fs::remove_file(super::failure_path(dir, key));
    Ok(())
}

/// Writes a failure record.
pub fn write_failure(
    dir: &Path,
    key: &str,
    label: &str,
    provenance: Provenance,
    error: &str,
) -> anyhow::Result<()> {
    let rec = FailureRecord {
        format: FAILURE_FORMAT.into(),
        version: RECORD_VERSION,
        job_key: key.into(),
        label: label.into(),
        provenance,
        error: error.into(),
    };
    let text = serde_json::to_string_pretty(&rec).context("serialising a failure record")?;
    write_atomically(&super::failure_path(dir, key), text.as_bytes())
}

/// Reads `DIR/results/KEY.json`: every key present and of its type, its format and version
/// this code's, its key `KEY`, and its columns those of its summary. A refusal names the file,
/// the key and the value.
pub fn read_result(dir: &Path, key: &str) -> anyhow::Result<ResultRecord> {
    let p = super::result_path(dir, key);
    let text = read_limited(&p, MAX_RECORD_BYTES)?;
    let v: serde_json::Value = parse_json(&p, "a result record", &text)?;
    check_header(&p, &v, RESULT_FORMAT)?;
    // `ResultFields` reads a missing column as its default; a record must have them all.
    if let Some(missing) = ResultFields::keys()
        .into_iter()
        .find(|k| v.get("result").and_then(|r| r.get(k)).is_none())
    {
        anyhow::bail!(
            "`{}` is not a result record: key `result.{missing}` is missing",
            p.display()
        );
    }
    let rec: ResultRecord = parse_json(&p, "a result record", &text)?;
    check_key(&p, &rec.job_key, key)?;
    if !(rec.final_time.is_finite() && rec.final_time >= 0.0) {
        anyhow::bail!(
            "`{}`: key `final_time` = {} is not a time >= 0",
            p.display(),
            rec.final_time
        );
    }
    rec.result
        .check()
        .map_err(|e| anyhow::anyhow!("`{}`: {e}", p.display()))?;
    Ok(rec)
}

/// The `format` and `version` of a record are this code's (checked before its other keys, so
/// that a record of another version of `sweep` is named as such).
fn check_header(p: &Path, v: &serde_json::Value, format: &str) -> anyhow::Result<()> {
    let found = (v.get("format"), v.get("version"));
    if found.0.and_then(|f| f.as_str()) != Some(format)
        || found.1.and_then(|f| f.as_u64()) != Some(RECORD_VERSION as u64)
    {
        let show =
            |x: Option<&serde_json::Value>| x.map_or("missing".to_string(), |x| x.to_string());
        anyhow::bail!(
            "`{}` has key `format` = {} and `version` = {}: this `sweep` reads `{format}` version \
             {RECORD_VERSION} (a record written by another version of `sweep`: run its job again \
             with this one)",
            p.display(),
            show(found.0),
            show(found.1)
        );
    }
    Ok(())
}

fn check_key(p: &Path, found: &str, key: &str) -> anyhow::Result<()> {
    if found != key {
        anyhow::bail!(
            "`{}`: key `job_key` = `{}` is not `{key}`, the job its name says",
            p.display(),
            found.escape_debug()
        );
    }
    Ok(())
}

/// Reads a result's final state, checking it against the record's hash.
pub fn read_result_state(dir: &Path, rec: &ResultRecord) -> anyhow::Result<Vec<u8>> {
    read_checked(
        &super::result_state_path(dir, &rec.job_key),
        &rec.final_state_sha256,
    )
}

/// Reads `DIR/failed/KEY.json`, checked as `read_result` checks a result record.
pub fn read_failure(dir: &Path, key: &str) -> anyhow::Result<FailureRecord> {
    let p = super::failure_path(dir, key);
    let text = read_limited(&p, MAX_RECORD_BYTES)?;
    let v: serde_json::Value = parse_json(&p, "a failure record", &text)?;
    check_header(&p, &v, FAILURE_FORMAT)?;
    let rec: FailureRecord = parse_json(&p, "a failure record", &text)?;
    check_key(&p, &rec.job_key, key)?;
    Ok(rec)
}
