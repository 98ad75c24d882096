//! Real files of the cluster path and of resumption, made by a tiny sweep in process (plan,
//! `slurm::export`, `slurm::run_task` with the engine, a checkpoint of one run): the bases that
//! the structure-aware fuzzer (`fuzz_files.rs`) mutates and the fault tests damage.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::OnceLock;
use std::time::Duration;

use sha2::Digest as _;
use sweep::config::{RunConfig, SceneFile};
use sweep::db::Db;
use sweep::slurm::{self, ExportOptions, Manifest};

/// A sweep whose jobs take milliseconds: 20 disks, t_end = 1. Three grid points and a two-step
/// chain, so that a manifest has independent tasks and a chain task with a `prev_state`-less
/// second step.
pub const TINY: &str = r#"
gravity = 1.0
[sweep]
name = "files"
seeds = [1]
[box]
lx = 12.0
lz = 12.0
[base]
amplitude = 0.5
omega = 20.0
[[species]]
count = 20
[restitution]
r11 = 0.9
[init]
temperature = 10.0
[run]
t_end = 1.0
epoch = 0.25
[observe]
window = [0.5, 1.0]
grid = [4, 4]
dt_sample = 0.05
circulation = true
rolls = true
fields = true
series = true
"#;

/// The grid sweep and the chain sweep of `TINY`.
pub fn sweep_texts() -> [String; 2] {
    [
        format!("{TINY}[grid]\nR = [1.0, 3.0, 8.0]\n"),
        TINY.replace("name = \"files\"", "name = \"files-chain\"")
            + "[chain]\nparameter = \"r\"\nvalues = [0.98, 0.9]\n",
    ]
}

/// Plans the tiny sweeps into a new database at `db`.
pub fn plan_into(db: &Path) -> Db {
    let mut d = Db::create(db).unwrap();
    for (i, text) in sweep_texts().iter().enumerate() {
        let plan = sweep::plan::plan_text(text, Path::new(&format!("tiny-{i}.toml"))).unwrap();
        d.insert_plan(&plan).unwrap();
    }
    d
}

pub fn export_options() -> ExportOptions {
    ExportOptions {
        missing: false,
        per_task: 1,
        max_tasks: 1000,
        partition: None,
        time: "00:10:00".into(),
        cpus_per_task: 1,
        max_running: None,
        signal_lead: 60,
        checkpoint_every: 0.0,
        sbatch_lines: vec![],
        sweep_bin: PathBuf::from(env!("CARGO_BIN_EXE_sweep")),
        job_name: "files".into(),
    }
}

/// Runs every task of the manifest at `manifest` in process, with the engine.
pub fn run_all_tasks(manifest: &Path) {
    let m = Manifest::read(manifest).unwrap();
    let never = AtomicBool::new(false);
    for t in &m.tasks {
        slurm::run_task(
            manifest,
            t.task,
            &sweep::orchestrate::EngineRunner,
            &Default::default(),
            &never,
        )
        .unwrap();
    }
}

/// The files one tiny sweep leaves, made once per test process and held in memory (a folder of
/// a `static` would never be removed: statics are not dropped); `copy_into` writes them out.
pub struct Fixture {
    /// The planned database (nothing ingested) as `planned.db`, and the folder its export and
    /// tasks wrote as `slurm/`, by path relative to the folder they were made in.
    files: Vec<(PathBuf, Vec<u8>)>,
    pub manifest: String,
    /// A grid job's key, its result record and final state.
    pub key: String,
    pub result: String,
    pub state: Vec<u8>,
    /// The chain's second step: its key (its record starts from the first step's state).
    pub chain_second: String,
    /// A failure record (written by the worker for a job whose scene the manifest garbles).
    pub failure: String,
    /// A checkpoint of the grid job's run at its first epoch boundary, and its run's config.
    pub checkpoint: Vec<u8>,
    pub config: RunConfig,
}

pub fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(build)
}

/// The fixture's planned database and Slurm folder, written out in a folder.
pub struct Copy {
    pub db: PathBuf,
    pub dir: PathBuf,
}

impl Fixture {
    /// Writes the planned database and the Slurm folder into `root` (`root/planned.db`,
    /// `root/slurm`).
    pub fn copy_into(&self, root: &Path) -> Copy {
        for (rel, bytes) in &self.files {
            let p = root.join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, bytes).unwrap();
        }
        Copy {
            db: root.join(DB_NAME),
            dir: root.join(SLURM_DIR),
        }
    }

    /// The planned database's bytes (one file: nothing ingested, so no blob folder).
    pub fn planned_db(&self) -> &[u8] {
        &self
            .files
            .iter()
            .find(|(p, _)| p == Path::new(DB_NAME))
            .unwrap()
            .1
    }
}

const DB_NAME: &str = "planned.db";
const SLURM_DIR: &str = "slurm";

/// Every file under `root/rel`, by path relative to `root`.
fn read_tree(root: &Path, rel: &Path, out: &mut Vec<(PathBuf, Vec<u8>)>) {
    let mut entries: Vec<_> = std::fs::read_dir(root.join(rel))
        .unwrap()
        .flatten()
        .collect();
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let r = rel.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            read_tree(root, &r, out);
        } else {
            out.push((r.clone(), std::fs::read(root.join(&r)).unwrap()));
        }
    }
}

fn build() -> Fixture {
    let tmp = memory_tempdir();
    let db_path = tmp.path().join(DB_NAME);
    let db = plan_into(&db_path);
    let dir = tmp.path().join(SLURM_DIR);
    slurm::export(&db, &dir, &export_options()).unwrap();
    drop(db);
    let manifest_path = dir.join("manifest-001.json");
    run_all_tasks(&manifest_path);
    let manifest = std::fs::read_to_string(&manifest_path).unwrap();
    let m: Manifest = serde_json::from_str(&manifest).unwrap();
    let chain = m.tasks.iter().find(|t| t.jobs.len() == 2).unwrap();
    let single = m.tasks.iter().find(|t| t.jobs.len() == 1).unwrap();
    let key = single.jobs[0].key.clone();
    let result = std::fs::read_to_string(slurm::result_path(&dir, &key)).unwrap();
    let state = std::fs::read(slurm::result_state_path(&dir, &key)).unwrap();

    // A failure record: the same job with a scene the worker cannot read, in a folder of its own.
    let fdir = tmp.path().join("failing");
    std::fs::create_dir_all(&fdir).unwrap();
    let mut bad = m.clone();
    bad.tasks = vec![single.clone()];
    bad.tasks[0].task = 0;
    bad.tasks[0].jobs[0].scene = serde_json::json!({ "gravity": "up" });
    let bad_path = fdir.join("manifest-001.json");
    std::fs::write(&bad_path, serde_json::to_string_pretty(&bad).unwrap()).unwrap();
    run_all_tasks(&bad_path);
    let failure = std::fs::read_to_string(slurm::failure_path(&fdir, &key)).unwrap();

    // A checkpoint at the first epoch boundary of the grid job's run.
    let scene: SceneFile = serde_json::from_value(single.jobs[0].scene.clone()).unwrap();
    let config = scene.into_run().unwrap();
    let checkpoint = first_checkpoint(&config);
    assert!(
        !sweep::db::wal_path(&db_path).exists(),
        "the planned database is closed: one file"
    );
    let mut files = vec![(PathBuf::from(DB_NAME), std::fs::read(&db_path).unwrap())];
    read_tree(tmp.path(), Path::new(SLURM_DIR), &mut files);
    // `tmp` is removed here: the fixture leaves no folder behind.
    Fixture {
        files,
        manifest,
        key,
        result,
        state,
        chain_second: chain.jobs[1].key.clone(),
        failure,
        checkpoint,
        config,
    }
}

/// The first checkpoint `run::run` offers for `config` (checkpoints due at every boundary).
pub fn first_checkpoint(config: &RunConfig) -> Vec<u8> {
    let mut first: Option<Vec<u8>> = None;
    let never = AtomicBool::new(false);
    let mut on_checkpoint = |c: &sweep::run::Checkpoint| {
        if first.is_none() {
            first = Some(c.to_bytes());
        }
        Ok(())
    };
    let mut on_progress = |_: &sweep::run::Progress| {};
    let mut control = sweep::run::RunControl {
        checkpoint_every: Some(Duration::ZERO),
        on_checkpoint: &mut on_checkpoint,
        cancel: &never,
        on_progress: &mut on_progress,
    };
    sweep::run::run(config, sweep::run::Start::Fresh, &mut control).unwrap();
    first.expect("a checkpoint at the first epoch boundary")
}

/// A digest of every row of every table of the database (in rowid order), and of the files of
/// its blob folder: equal digests mean nothing in the database changed.
pub fn digest(db: &Db) -> String {
    let conn = db.conn();
    let mut h = sha2::Sha256::new();
    let tables: Vec<String> = conn
        .prepare("SELECT name FROM sqlite_schema WHERE type = 'table' ORDER BY name")
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    for t in tables {
        h.update(t.as_bytes());
        let mut st = conn.prepare(&format!("SELECT * FROM \"{t}\"")).unwrap();
        let n = st.column_count();
        let mut rows = st.query([]).unwrap();
        while let Some(row) = rows.next().unwrap() {
            for i in 0..n {
                let v: rusqlite::types::Value = row.get(i).unwrap();
                h.update(format!("{v:?}\u{1}").as_bytes());
            }
            h.update(b"\n");
        }
    }
    if let Ok(rd) = std::fs::read_dir(db.blob_dir()) {
        let mut names: Vec<_> = rd.flatten().map(|e| e.path()).collect();
        names.sort();
        for p in names {
            h.update(p.to_string_lossy().as_bytes());
            h.update(std::fs::read(&p).unwrap_or_default());
        }
    }
    format!("{:x}", h.finalize())
}

/// `PRAGMA integrity_check` gives `ok`, and every job's rows agree with its status: a done job
/// has one result and one final state, a job that is not done has neither.
pub fn assert_consistent(db: &Db) {
    let conn = db.conn();
    let check: String = conn
        .query_row("PRAGMA integrity_check", [], |r| r.get(0))
        .unwrap();
    assert_eq!(check, "ok", "integrity_check");
    let bad: Vec<(String, String, i64, i64)> = conn
        .prepare(
            "SELECT j.job_key, j.status,
                    (SELECT count(*) FROM results r WHERE r.job_id = j.id),
                    (SELECT count(*) FROM states s WHERE s.job_id = j.id AND s.kind = 'final')
             FROM jobs j",
        )
        .unwrap()
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))
        .unwrap()
        .map(|r| r.unwrap())
        .filter(|(_, status, results, finals)| {
            let done = status == "done";
            (*results == 1 && *finals == 1) != done || *results > 1 || *finals > 1
        })
        .collect();
    assert!(
        bad.is_empty(),
        "jobs whose rows disagree with their status: {bad:?}"
    );
}

/// A temporary folder in memory where Linux has one (`/dev/shm`): the worker and SQLite sync
/// every file they write, and an fsync on disk costs milliseconds, which thousands of inputs or
/// faults would pay many times.
pub fn memory_tempdir() -> tempfile::TempDir {
    let shm = Path::new("/dev/shm");
    if shm.is_dir() {
        if let Ok(t) = tempfile::Builder::new()
            .prefix("sweep-test")
            .tempdir_in(shm)
        {
            return t;
        }
    }
    tempfile::tempdir().unwrap()
}
