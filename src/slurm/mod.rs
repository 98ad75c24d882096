//! Sweeps on a Slurm cluster: a read-only manifest and an sbatch array script (`manifest`), the
//! compute-node worker that runs one array task into a results folder (`worker`), the result
//! files it writes (`results`), and the single writer that loads them into the database
//! (`ingest`).
//!
//! Compute nodes never open the database: SQLite's locking and WAL do not work over a network
//! filesystem. They read the manifest and write files, each by temporary file and rename.
//!
//! The folder `DIR` given to `sweep export --slurm DIR`:
//!
//! ```text
//! DIR/manifest-001.json    which jobs each array task runs, with their scenes (read-only)
//! DIR/sweep-001.sbatch     the array script that runs `sweep worker` on manifest-001.json
//! DIR/states/KEY.state     final states of chain steps already done in the database, that a
//!                          manifest's first step of a chain starts from (read-only)
//! DIR/results/KEY.json     a finished job: result, provenance, final state's hash
//! DIR/results/KEY.state    its final state
//! DIR/failed/KEY.json      a job whose run failed, with the message
//! DIR/checkpoints/KEY.ckpt the latest checkpoint of an unfinished job
//! DIR/logs/JOB_TASK.out    Slurm's output of each task
//! ```
//!
//! `KEY` is the job's identity (`jobs.job_key`), so a result is found by its physics, whatever
//! manifest or task produced it.

mod files;
pub mod ingest;
pub mod manifest;
pub mod results;
pub mod survey;
pub mod worker;

pub use ingest::{ingest, IngestReport};
pub use manifest::{export, ExportOptions, ExportReport, Manifest, ManifestJob, Task};
pub use results::{FailureRecord, Provenance, ResultRecord};
pub use survey::{survey, Survey};
pub use worker::{run_task, TaskReport, WorkerOptions};

use std::path::{Path, PathBuf};

/// The folders inside `DIR`.
pub const RESULTS: &str = "results";
pub const FAILED: &str = "failed";
pub const CHECKPOINTS: &str = "checkpoints";
pub const STATES: &str = "states";
pub const LOGS: &str = "logs";

/// `DIR/results/KEY.json`.
pub fn result_path(dir: &Path, key: &str) -> PathBuf {
    dir.join(RESULTS).join(format!("{key}.json"))
}

/// `DIR/results/KEY.state`.
pub fn result_state_path(dir: &Path, key: &str) -> PathBuf {
    dir.join(RESULTS).join(format!("{key}.state"))
}

/// `DIR/failed/KEY.json`.
pub fn failure_path(dir: &Path, key: &str) -> PathBuf {
    dir.join(FAILED).join(format!("{key}.json"))
}

/// `DIR/checkpoints/KEY.ckpt`.
pub fn checkpoint_path(dir: &Path, key: &str) -> PathBuf {
    dir.join(CHECKPOINTS).join(format!("{key}.ckpt"))
}

/// The manifests in `dir`, in the order they were written (`manifest-001.json`, ...).
pub fn manifests_in(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut found = Vec::new();
    if !dir.exists() {
        return Ok(found);
    }
    for entry in std::fs::read_dir(dir)? {
        let p = entry?.path();
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if name.starts_with("manifest-") && name.ends_with(".json") {
            found.push(p);
        }
    }
    found.sort();
    Ok(found)
}

/// The job keys of the files `DIR/<sub>/*.<ext>`, sorted.
pub(crate) fn keys_in(dir: &Path, sub: &str, ext: &str) -> std::io::Result<Vec<String>> {
    let d = dir.join(sub);
    let mut keys = Vec::new();
    if !d.exists() {
        return Ok(keys);
    }
    for entry in std::fs::read_dir(&d)? {
        let p = entry?.path();
        if p.extension().and_then(|e| e.to_str()) != Some(ext) {
            continue;
        }
        if let Some(stem) = p.file_stem().and_then(|s| s.to_str()) {
            // Temporary files are `.NAME.tmp.PID`: hidden, never a key.
            if !stem.starts_with('.') {
                keys.push(stem.to_string());
            }
        }
    }
    keys.sort();
    Ok(keys)
}
