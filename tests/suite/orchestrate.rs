//! The orchestrator end to end with a test double for the engine (`Toy`): every job runs once,
//! chains run in order from their predecessor's state, cancel and kill -9 followed by resume give
//! the same database as an uninterrupted run, failures keep their message, a lost lease writes
//! nothing, and damaged states are handled.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde_json::json;
use sweep::config::RunConfig;
use sweep::db::{Db, Finished, ResultFields};
use sweep::engine::StateError;
use sweep::orchestrate::{Hooks, JobOutcome, JobStart, LogMonitor, RunOptions, Runner};
use sweep::plan::plan_file;

use crate::run_pending_at;

/// A deterministic stand-in for the engine, for these tests only: its state is (epoch, word),
/// the word hashed forward once per epoch; its bytes carry a CRC like the engine's states.
struct Toy {
    epochs: u64,
    epoch_sleep: Duration,
    /// Jobs with this seed fail with an engine-like error.
    fail_seed: Option<u64>,
    /// Jobs with this seed panic.
    panic_seed: Option<u64>,
}

fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

fn encode(k: u64, x: u64) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&k.to_le_bytes());
    b.extend_from_slice(&x.to_le_bytes());
    let crc = crc32fast::hash(&b);
    b.extend_from_slice(&crc.to_le_bytes());
    b
}

fn decode(b: &[u8]) -> Result<(u64, u64), StateError> {
    if b.len() != 20 {
        return Err(StateError::Malformed(format!("{} bytes", b.len())));
    }
    let stored = u32::from_le_bytes(b[16..20].try_into().unwrap());
    let computed = crc32fast::hash(&b[..16]);
    if stored != computed {
        return Err(StateError::Checksum { stored, computed });
    }
    Ok((
        u64::from_le_bytes(b[..8].try_into().unwrap()),
        u64::from_le_bytes(b[8..16].try_into().unwrap()),
    ))
}

/// What distinguishes one job's physics from another's, as a word.
fn physics(c: &RunConfig) -> u64 {
    let s = &c.scene;
    mix(s.restitution[0].to_bits() ^ mix(s.gravity.to_bits()) ^ mix(s.n() as u64) ^ mix(c.seed))
}

impl Runner for Toy {
    fn run(
        &self,
        config: &RunConfig,
        start: JobStart,
        hooks: &mut Hooks<'_>,
    ) -> anyhow::Result<JobOutcome> {
        if Some(config.seed) == self.panic_seed {
            panic!("index out of bounds (toy)");
        }
        if Some(config.seed) == self.fail_seed {
            anyhow::bail!("inelastic collapse: disks [3, 4] collided 1000 times (toy)");
        }
        let (mut k, mut x) = match start {
            JobStart::Fresh => (0, physics(config)),
            JobStart::FromState { state, relabel } => {
                let (_, x) = decode(&state)?;
                (0, mix(x ^ physics(config) ^ relabel.unwrap_or(0) as u64))
            }
            JobStart::Resume(b) => decode(&b)?,
        };
        let dt = config.t_end / self.epochs as f64;
        let wall = Instant::now();
        let mut last = Instant::now();
        while k < self.epochs {
            std::thread::sleep(self.epoch_sleep);
            x = mix(x ^ k);
            k += 1;
            (hooks.on_progress)(&sweep::orchestrate::Progress {
                t: k as f64 * dt,
                t_end: config.t_end,
                events: k,
                events_per_s: 1.0,
            });
            if hooks.cancel.load(Ordering::SeqCst) && k < self.epochs {
                return Ok(JobOutcome::Interrupted {
                    time: k as f64 * dt,
                    checkpoint: encode(k, x),
                });
            }
            if let Some(every) = hooks.checkpoint_every {
                if last.elapsed() >= every {
                    (hooks.on_checkpoint)(k as f64 * dt, &encode(k, x))?;
                    last = Instant::now();
                }
            }
        }
        let wall_s = wall.elapsed().as_secs_f64();
        let kinetic = (x % 97) as f64;
        let summary = json!({"phi": (x % 1000) as f64 / 1000.0 - 0.5, "rolls": x % 3, "k": k});
        let result = ResultFields {
            phi: Some((x % 1000) as f64 / 1000.0 - 0.5),
            phi_err: Some(0.01),
            phi_abs: Some((x % 1000) as f64 / 1000.0),
            rolls: Some((x % 3) as i64),
            convergence_json: Some("[[1.0,0.1],[2.0,0.2]]".into()),
            temperature: Some(kinetic / config.scene.n() as f64),
            kinetic: Some(kinetic),
            potential: Some(1.0),
            injected: Some(2.0),
            dissipated: Some(1.0),
            drift_rel: Some(0.0),
            collisions: Some(k as i64 * 10),
            events: Some(k as i64 * 12),
            collisions_per_s: Some(k as f64 * 10.0 / wall_s),
            wall_s: Some(wall_s),
            max_overlap: None,
            summary_json: summary.to_string(),
            fields_json: Some(json!({"rho": [x % 7]}).to_string()),
            phi_series_json: Some(json!([x % 11]).to_string()),
            series_json: Some(json!({"E": [1, 2]}).to_string()),
            ..ResultFields::default()
        };
        Ok(JobOutcome::Finished(Box::new(Finished {
            result,
            final_state: encode(k, x),
            final_time: config.t_end,
        })))
    }
}

fn toy() -> Toy {
    Toy {
        epochs: 8,
        epoch_sleep: Duration::from_millis(2),
        fail_seed: None,
        panic_seed: None,
    }
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn opts(jobs: usize, owner: &str) -> RunOptions {
    RunOptions {
        jobs,
        owner: owner.into(),
        lease: Duration::from_secs(5),
        heartbeat: Duration::from_millis(50),
        checkpoint_every: Some(Duration::from_millis(20)),
        ..RunOptions::default()
    }
}

fn planned(dir: &Path, sweeps: &[&str]) -> PathBuf {
    let path = dir.join("sweep.db");
    let mut db = Db::create(&path).unwrap();
    for s in sweeps {
        db.insert_plan(&plan_file(&data(s)).unwrap()).unwrap();
    }
    path
}

fn count(path: &Path, sql: &str) -> i64 {
    Db::open(path)
        .unwrap()
        .conn()
        .query_row(sql, [], |r| r.get(0))
        .unwrap()
}

/// Every result and final state, keyed by job, without the wall-clock fields.
fn snapshot(path: &Path) -> Vec<(String, String, Vec<u8>)> {
    let db = Db::open(path).unwrap();
    let mut st = db
        .conn()
        .prepare(
            "SELECT j.job_key, r.summary_json, s.bytes, j.status FROM jobs j
             LEFT JOIN results r ON r.job_id = j.id LEFT JOIN states s ON s.job_id = j.id AND s.kind = 'final'
             ORDER BY j.job_key",
        )
        .unwrap();
    let rows = st
        .query_map([], |r| {
            let key: String = r.get(0)?;
            let summary: Option<String> = r.get(1)?;
            let bytes: Option<Vec<u8>> = r.get(2)?;
            let status: String = r.get(3)?;
            let mut v: serde_json::Value =
                serde_json::from_str(summary.as_deref().unwrap_or("null")).unwrap();
            if let Some(o) = v.as_object_mut() {
                o.remove("wall_s");
                o.remove("collisions_per_s");
            }
            Ok((key, format!("{status} {v}"), bytes.unwrap_or_default()))
        })
        .unwrap();
    rows.map(|r| r.unwrap()).collect()
}

fn reference(sweeps: &[&str]) -> (tempfile::TempDir, Vec<(String, String, Vec<u8>)>) {
    let dir = tempfile::tempdir().unwrap();
    let path = planned(dir.path(), sweeps);
    run_pending_at(
        &path,
        &toy(),
        &opts(2, "ref:1"),
        &AtomicBool::new(false),
        &LogMonitor,
    )
    .unwrap();
    let snap = snapshot(&path);
    (dir, snap)
}

#[test]
fn every_job_runs_once_and_its_result_is_stored() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned(dir.path(), &["mono.toml"]);
    let stats = run_pending_at(
        &path,
        &toy(),
        &opts(2, "a:1"),
        &AtomicBool::new(false),
        &LogMonitor,
    )
    .unwrap();
    assert_eq!(
        (stats.done, stats.failed, stats.interrupted, stats.lost),
        (12, 0, 0, 0)
    );
    assert_eq!(
        count(
            &path,
            "SELECT count(*) FROM jobs WHERE status = 'done' AND attempts = 1"
        ),
        12
    );
    assert_eq!(count(&path, "SELECT count(*) FROM results"), 12);
    assert_eq!(
        count(
            &path,
            "SELECT count(*) FROM measurements WHERE fields_json IS NOT NULL"
        ),
        12
    );
    assert_eq!(
        count(&path, "SELECT count(*) FROM states WHERE kind = 'final'"),
        12
    );
    assert_eq!(
        count(
            &path,
            "SELECT count(*) FROM states WHERE kind = 'checkpoint'"
        ),
        0
    );
    assert_eq!(
        count(&path, "SELECT count(*) FROM jobs WHERE owner IS NOT NULL"),
        0
    );
    // A second run finds nothing to do.
    let again = run_pending_at(
        &path,
        &toy(),
        &opts(2, "a:1"),
        &AtomicBool::new(false),
        &LogMonitor,
    )
    .unwrap();
    assert_eq!(again.done, 0);
}

#[test]
fn results_are_the_same_bits_on_every_run() {
    let (_a, a) = reference(&["mono.toml", "chain.toml"]);
    let (_b, b) = reference(&["mono.toml", "chain.toml"]);
    assert_eq!(a.len(), 22);
    assert_eq!(a, b);
}

#[test]
fn two_runners_on_one_database_never_run_a_job_twice() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned(dir.path(), &["mono.toml", "chain.toml"]);
    let slow = Toy {
        epoch_sleep: Duration::from_millis(5),
        ..toy()
    };
    std::thread::scope(|s| {
        for owner in ["p:1", "p:2"] {
            let (path, slow) = (&path, &slow);
            s.spawn(move || {
                run_pending_at(
                    path,
                    slow,
                    &opts(2, owner),
                    &AtomicBool::new(false),
                    &LogMonitor,
                )
                .unwrap()
            });
        }
    });
    assert_eq!(
        count(
            &path,
            "SELECT count(*) FROM jobs WHERE status = 'done' AND attempts = 1"
        ),
        22
    );
    let (_r, reference) = reference(&["mono.toml", "chain.toml"]);
    assert_eq!(snapshot(&path), reference);
}

#[test]
fn chain_steps_run_in_order_each_from_the_previous_final_state() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned(dir.path(), &["chain.toml"]);
    run_pending_at(
        &path,
        &toy(),
        &opts(2, "a:1"),
        &AtomicBool::new(false),
        &LogMonitor,
    )
    .unwrap();
    let db = Db::open(&path).unwrap();
    let t = db
        .table(
            "SELECT j.chain_id, j.chain_pos, j.started_at, p.finished_at FROM jobs j JOIN jobs p ON p.id = j.prev_job_id",
            &[],
        )
        .unwrap();
    assert_eq!(t.rows.len(), 8);
    for row in &t.rows {
        let (rusqlite::types::Value::Real(started), rusqlite::types::Value::Real(prev_done)) =
            (&row[2], &row[3])
        else {
            panic!("{row:?}")
        };
        assert!(
            started >= prev_done,
            "a step starts after its predecessor finished"
        );
    }
    // The hysteresis view lists each chain's r values down and back up.
    let h = db
        .table("SELECT value FROM hysteresis WHERE chain_id = 1", &[])
        .unwrap();
    let values: Vec<f64> = h
        .rows
        .iter()
        .map(|r| {
            if let rusqlite::types::Value::Real(v) = r[0] {
                v
            } else {
                panic!()
            }
        })
        .collect();
    assert_eq!(values, vec![0.99, 0.95, 0.9, 0.95, 0.99]);
}

#[test]
fn cancel_checkpoints_running_jobs_and_resume_gives_the_same_bits() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned(dir.path(), &["mono.toml", "chain.toml"]);
    let slow = Toy {
        epochs: 40,
        epoch_sleep: Duration::from_millis(5),
        ..toy()
    };
    let cancel = AtomicBool::new(false);
    let stats = std::thread::scope(|s| {
        let h = s
            .spawn(|| run_pending_at(&path, &slow, &opts(2, "a:1"), &cancel, &LogMonitor).unwrap());
        while count(&path, "SELECT count(*) FROM jobs WHERE status = 'done'") < 3 {
            std::thread::sleep(Duration::from_millis(5));
        }
        cancel.store(true, Ordering::SeqCst);
        h.join().unwrap()
    });
    // Each of the two running jobs was checkpointed, unless it reached its end first.
    assert!(
        stats.interrupted >= 1 && stats.interrupted + stats.done >= 4,
        "{stats:?}"
    );
    let interrupted = count(
        &path,
        "SELECT count(*) FROM jobs WHERE status = 'interrupted' AND checkpoint_id IS NOT NULL",
    );
    assert_eq!(interrupted as usize, stats.interrupted);
    assert_eq!(
        count(&path, "SELECT count(*) FROM jobs WHERE status = 'running'"),
        0
    );
    let done_before = count(&path, "SELECT count(*) FROM jobs WHERE status = 'done'");
    // Resume: interrupted jobs go back to pending with their checkpoints.
    let rep = Db::open(&path).unwrap().reclaim(false).unwrap();
    assert_eq!(rep.interrupted, stats.interrupted);
    let stats = run_pending_at(
        &path,
        &slow,
        &opts(2, "a:2"),
        &AtomicBool::new(false),
        &LogMonitor,
    )
    .unwrap();
    assert_eq!(stats.done as i64, 22 - done_before);
    let reference = {
        let d = tempfile::tempdir().unwrap();
        let p = planned(d.path(), &["mono.toml", "chain.toml"]);
        run_pending_at(
            &p,
            &slow,
            &opts(2, "ref:1"),
            &AtomicBool::new(false),
            &LogMonitor,
        )
        .unwrap();
        snapshot(&p)
    };
    assert_eq!(snapshot(&path), reference);
}

/// The child half of `kill_9_then_resume_gives_the_database_of_an_uninterrupted_run`: a no-op
/// unless the parent starts this test binary with `SWEEP_TEST_CHILD_DB` set.
#[test]
fn child_worker() {
    let Ok(db) = std::env::var("SWEEP_TEST_CHILD_DB") else {
        return;
    };
    let slow = Toy {
        epochs: 40,
        epoch_sleep: Duration::from_millis(5),
        ..toy()
    };
    run_pending_at(
        Path::new(&db),
        &slow,
        &opts(2, &sweep::db::this_owner()),
        &AtomicBool::new(false),
        &LogMonitor,
    )
    .unwrap();
}

#[test]
fn kill_9_then_resume_gives_the_database_of_an_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned(dir.path(), &["mono.toml", "chain.toml"]);
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "orchestrate::child_worker",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("SWEEP_TEST_CHILD_DB", &path)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let done = count(&path, "SELECT count(*) FROM jobs WHERE status = 'done'");
        let ckpt = count(
            &path,
            "SELECT count(*) FROM jobs WHERE status = 'running' AND checkpoint_id IS NOT NULL",
        );
        if done >= 3 && ckpt >= 1 {
            break;
        }
        assert!(Instant::now() < deadline, "the child made no progress");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let done_before: Vec<(String, String, Vec<u8>)> = snapshot(&path)
        .into_iter()
        .filter(|(_, s, _)| s.starts_with("done"))
        .collect();
    assert!(count(&path, "SELECT count(*) FROM jobs WHERE status = 'running'") >= 1);
    // `sweep resume`: the dead owner's jobs go back to pending with their checkpoints.
    let rep = Db::open(&path).unwrap().reclaim(false).unwrap();
    assert!(rep.dead_owner >= 1, "{rep:?}");
    let slow = Toy {
        epochs: 40,
        epoch_sleep: Duration::from_millis(5),
        ..toy()
    };
    run_pending_at(
        &path,
        &slow,
        &opts(2, "resumer:1"),
        &AtomicBool::new(false),
        &LogMonitor,
    )
    .unwrap();
    let reference = {
        let d = tempfile::tempdir().unwrap();
        let p = planned(d.path(), &["mono.toml", "chain.toml"]);
        run_pending_at(
            &p,
            &slow,
            &opts(2, "ref:1"),
            &AtomicBool::new(false),
            &LogMonitor,
        )
        .unwrap();
        snapshot(&p)
    };
    let after = snapshot(&path);
    assert_eq!(after, reference);
    // Jobs finished before the kill were not run again.
    for (key, _, _) in &done_before {
        let attempts = count(
            &path,
            &format!("SELECT attempts FROM jobs WHERE job_key = '{key}'"),
        );
        assert_eq!(attempts, 1, "job {key} ran twice");
    }
    // At least one job continued from its checkpoint rather than from scratch.
    assert!(count(&path, "SELECT count(*) FROM jobs WHERE attempts = 2") >= 1);
}

#[test]
fn a_failed_job_keeps_its_message_until_retried() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned(dir.path(), &["mono.toml"]);
    let failing = Toy {
        fail_seed: Some(2),
        ..toy()
    };
    let stats = run_pending_at(
        &path,
        &failing,
        &opts(2, "a:1"),
        &AtomicBool::new(false),
        &LogMonitor,
    )
    .unwrap();
    assert_eq!((stats.done, stats.failed), (6, 6));
    let db = Db::open(&path).unwrap();
    let st = db.status().unwrap();
    assert_eq!(st.failed.len(), 6);
    assert!(
        st.failed[0].error.contains("inelastic collapse"),
        "{}",
        st.failed[0].error
    );
    assert_eq!(count(&path, "SELECT count(*) FROM results"), 6);
    // Without --retry-failed nothing happens; with it the jobs run again.
    let mut db = Db::open(&path).unwrap();
    assert_eq!(db.reclaim(false).unwrap().failed, 0);
    assert_eq!(
        run_pending_at(
            &path,
            &toy(),
            &opts(2, "a:1"),
            &AtomicBool::new(false),
            &LogMonitor
        )
        .unwrap()
        .done,
        0
    );
    assert_eq!(db.reclaim(true).unwrap().failed, 6);
    assert_eq!(
        run_pending_at(
            &path,
            &toy(),
            &opts(2, "a:1"),
            &AtomicBool::new(false),
            &LogMonitor
        )
        .unwrap()
        .done,
        6
    );
    assert_eq!(
        count(&path, "SELECT count(*) FROM jobs WHERE error IS NOT NULL"),
        0
    );
}

#[test]
fn a_damaged_checkpoint_restarts_the_job_with_the_same_result() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned(dir.path(), &["mono.toml"]);
    let slow = Toy {
        epochs: 40,
        epoch_sleep: Duration::from_millis(5),
        ..toy()
    };
    let one = RunOptions {
        max_jobs: Some(1),
        ..opts(1, "a:1")
    };
    let cancel = AtomicBool::new(false);
    std::thread::scope(|s| {
        let h = s.spawn(|| run_pending_at(&path, &slow, &one, &cancel, &LogMonitor).unwrap());
        while count(
            &path,
            "SELECT count(*) FROM states WHERE kind = 'checkpoint'",
        ) < 1
        {
            std::thread::sleep(Duration::from_millis(2));
        }
        cancel.store(true, Ordering::SeqCst);
        h.join().unwrap();
    });
    let mut db = Db::open(&path).unwrap();
    let ck: i64 = db
        .conn()
        .query_row(
            "SELECT checkpoint_id FROM jobs WHERE status = 'interrupted'",
            [],
            |r| r.get(0),
        )
        .unwrap();
    db.damage_state(ck).unwrap();
    db.reclaim(false).unwrap();
    run_pending_at(
        &path,
        &slow,
        &opts(2, "a:2"),
        &AtomicBool::new(false),
        &LogMonitor,
    )
    .unwrap();
    let reference = {
        let d = tempfile::tempdir().unwrap();
        let p = planned(d.path(), &["mono.toml"]);
        run_pending_at(
            &p,
            &slow,
            &opts(2, "ref:1"),
            &AtomicBool::new(false),
            &LogMonitor,
        )
        .unwrap();
        snapshot(&p)
    };
    assert_eq!(snapshot(&path), reference);
}

#[test]
fn a_damaged_final_state_fails_the_next_chain_step_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned(dir.path(), &["chain.toml"]);
    let one = RunOptions {
        max_jobs: Some(2),
        ..opts(2, "a:1")
    };
    run_pending_at(&path, &toy(), &one, &AtomicBool::new(false), &LogMonitor).unwrap();
    let db = Db::open(&path).unwrap();
    let first: i64 = db
        .conn()
        .query_row(
            "SELECT id FROM states WHERE kind = 'final' ORDER BY id LIMIT 1",
            [],
            |r| r.get(0),
        )
        .unwrap();
    db.damage_state(first).unwrap();
    run_pending_at(
        &path,
        &toy(),
        &opts(2, "a:1"),
        &AtomicBool::new(false),
        &LogMonitor,
    )
    .unwrap();
    let st = Db::open(&path).unwrap().status().unwrap();
    assert_eq!(st.failed.len(), 1, "{:?}", st.failed);
    assert!(
        st.failed[0].error.contains("is damaged: sha256 mismatch"),
        "{}",
        st.failed[0].error
    );
    // The other chain ran to its end; this one stops at the failed step.
    assert_eq!(
        count(&path, "SELECT count(*) FROM jobs WHERE status = 'done'"),
        6
    );
    assert_eq!(st.stuck, 3, "the failed step's successors wait for a retry");
}

#[test]
fn a_job_whose_lease_is_taken_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned(dir.path(), &["mono.toml"]);
    let slow = Toy {
        epochs: 200,
        epoch_sleep: Duration::from_millis(5),
        ..toy()
    };
    let one = RunOptions {
        max_jobs: Some(1),
        checkpoint_every: None,
        ..opts(1, "a:1")
    };
    let stats = std::thread::scope(|s| {
        let h = s.spawn(|| {
            run_pending_at(&path, &slow, &one, &AtomicBool::new(false), &LogMonitor).unwrap()
        });
        while count(&path, "SELECT count(*) FROM jobs WHERE status = 'running'") < 1 {
            std::thread::sleep(Duration::from_millis(2));
        }
        // Another process reclaimed it after an expired lease and now owns it.
        Db::open(&path)
            .unwrap()
            .conn()
            .execute(
                "UPDATE jobs SET owner = 'thief:9' WHERE status = 'running'",
                [],
            )
            .unwrap();
        h.join().unwrap()
    });
    assert_eq!(stats.lost, 1);
    assert_eq!(count(&path, "SELECT count(*) FROM results"), 0);
    assert_eq!(count(&path, "SELECT count(*) FROM states"), 0);
    assert_eq!(
        count(
            &path,
            "SELECT count(*) FROM jobs WHERE status = 'running' AND owner = 'thief:9'"
        ),
        1
    );
}

#[test]
fn a_panicking_run_fails_its_job_and_the_others_go_on() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned(dir.path(), &["mono.toml"]);
    let panicky = Toy {
        panic_seed: Some(1),
        ..toy()
    };
    let stats = run_pending_at(
        &path,
        &panicky,
        &opts(2, "a:1"),
        &AtomicBool::new(false),
        &LogMonitor,
    )
    .unwrap();
    assert_eq!((stats.done, stats.failed), (6, 6));
    let st = Db::open(&path).unwrap().status().unwrap();
    assert!(
        st.failed[0]
            .error
            .contains("the run panicked: index out of bounds (toy)"),
        "{}",
        st.failed[0].error
    );
    assert_eq!(
        count(&path, "SELECT count(*) FROM jobs WHERE status = 'running'"),
        0
    );
}

/// Counts the leases a heartbeat reported lost.
#[derive(Default)]
struct LeaseWatch {
    lost: std::sync::atomic::AtomicUsize,
}

impl sweep::orchestrate::Monitor for LeaseWatch {
    fn lease_lost(&self, _job_id: i64) {
        self.lost.fetch_add(1, Ordering::SeqCst);
    }
}

/// D5: a heartbeat that took its list of running jobs just before a job's result was stored
/// found the job `done` and called its lease lost. Short jobs and a heartbeat every millisecond
/// make the race common (before the fix: lost leases reported in every round here).
#[test]
fn a_heartbeat_racing_the_finish_of_a_job_reports_no_lost_lease() {
    let quick = Toy {
        epochs: 1,
        epoch_sleep: Duration::ZERO,
        ..toy()
    };
    let racing = RunOptions {
        heartbeat: Duration::from_millis(1),
        checkpoint_every: None,
        ..opts(2, "a:1")
    };
    for _ in 0..3 {
        let dir = tempfile::tempdir().unwrap();
        let path = planned(dir.path(), &["mono.toml", "chain.toml"]);
        let watch = LeaseWatch::default();
        let stats =
            run_pending_at(&path, &quick, &racing, &AtomicBool::new(false), &watch).unwrap();
        assert_eq!((stats.done, stats.lost), (22, 0));
        assert_eq!(watch.lost.load(Ordering::SeqCst), 0, "no lease was lost");
    }
}

/// A lease really taken by another process is still reported (the fix above hides nothing).
#[test]
fn a_lease_taken_by_another_process_is_reported_by_the_heartbeat() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned(dir.path(), &["mono.toml"]);
    let slow = Toy {
        epochs: 200,
        epoch_sleep: Duration::from_millis(5),
        ..toy()
    };
    let one = RunOptions {
        max_jobs: Some(1),
        checkpoint_every: None,
        ..opts(1, "a:1")
    };
    let watch = LeaseWatch::default();
    std::thread::scope(|s| {
        let h = s.spawn(|| run_pending_at(&path, &slow, &one, &AtomicBool::new(false), &watch));
        while count(&path, "SELECT count(*) FROM jobs WHERE status = 'running'") < 1 {
            std::thread::sleep(Duration::from_millis(2));
        }
        Db::open(&path)
            .unwrap()
            .conn()
            .execute(
                "UPDATE jobs SET owner = 'thief:9' WHERE status = 'running'",
                [],
            )
            .unwrap();
        assert_eq!(h.join().unwrap().unwrap().lost, 1);
    });
    assert!(watch.lost.load(Ordering::SeqCst) >= 1);
}

/// D3: what is left after a run, and why: a job running under an owner whose pid is gone, the
/// chain steps behind it, a job of a live owner elsewhere, and a failed job.
#[test]
fn what_is_left_names_dead_owners_live_owners_and_failures() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned(dir.path(), &["mono.toml", "chain.toml"]);
    let host = sweep::db::hostname();
    let dead = {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        format!("{host}:{pid}")
    };
    {
        let mut db = Db::open(&path).unwrap();
        // The first step of each chain is claimed by a process that then died (kill -9), ...
        let a = db.claim(&dead, Duration::from_secs(600)).unwrap().unwrap();
        let b = db.claim(&dead, Duration::from_secs(600)).unwrap().unwrap();
        assert_eq!((a.prev_job_id, b.prev_job_id), (None, None));
        // ... and one independent job by a live process on another host.
        db.conn()
            .execute(
                "UPDATE jobs SET status = 'running', owner = 'elsewhere:1', lease_until = ?1
                 WHERE id = (SELECT max(id) FROM jobs WHERE chain_id IS NULL)",
                [sweep::db::now() + 600.0],
            )
            .unwrap();
    }
    let failing = Toy {
        fail_seed: Some(2),
        ..toy()
    };
    let stats = run_pending_at(
        &path,
        &failing,
        &opts(2, "a:1"),
        &AtomicBool::new(false),
        &LogMonitor,
    )
    .unwrap();
    let left = Db::open(&path).unwrap().outstanding(None).unwrap();
    let mono = |sql: &str| count(&path, sql) as usize;
    assert_eq!(left.jobs, 22);
    assert_eq!(left.dead_owner, 2);
    assert_eq!(left.waiting, 8, "the 4 later steps of each chain wait");
    assert_eq!(
        (left.elsewhere, left.owners.clone()),
        (1, vec!["elsewhere:1".to_string()])
    );
    assert_eq!(left.failed, stats.failed);
    assert_eq!(
        left.failed,
        mono("SELECT count(*) FROM jobs WHERE status = 'failed'")
    );
    assert_eq!(
        left.done,
        mono("SELECT count(*) FROM jobs WHERE status = 'done'")
    );
    assert_eq!(left.done + left.failed + 2 + 8 + 1, 22);
    assert!(!left.complete());
    // Only the chain sweep: its 10 jobs (none ran: their first steps belong to the dead owner).
    let chain = Db::open(&path)
        .unwrap()
        .outstanding(Some(&["chain".to_string()]))
        .unwrap();
    assert_eq!(chain.jobs, 10);
    assert_eq!(
        (chain.dead_owner, chain.waiting, chain.elsewhere),
        (2, 8, 0)
    );
}

/// The typed path: a real run's `Summary` fills the result columns (no lookup by string key
/// that could fall back), and the stored summary reads back as the same `Summary`.
#[test]
fn a_real_run_stores_its_typed_summary_column_by_column() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned(dir.path(), &["tiny.toml"]);
    let one = RunOptions {
        max_jobs: Some(1),
        ..opts(1, "a:1")
    };
    let stats = run_pending_at(
        &path,
        &sweep::orchestrate::EngineRunner,
        &one,
        &AtomicBool::new(false),
        &LogMonitor,
    )
    .unwrap();
    assert_eq!(stats.done, 1);
    let db = Db::open(&path).unwrap();
    type Row = (
        String,
        i64,
        Option<f64>,
        Option<f64>,
        f64,
        f64,
        i64,
        i64,
        Option<i64>,
    );
    let (json, n, phi, temperature, kinetic, injected, collisions, events, rolls): Row = db
        .conn()
        .query_row(
            "SELECT r.summary_json, j.n, r.phi, r.temperature, r.kinetic, r.injected, r.collisions,
                r.events, r.rolls FROM results r JOIN jobs j ON j.id = r.job_id",
            [],
            |r| {
                Ok((
                    r.get(0)?,
                    r.get(1)?,
                    r.get(2)?,
                    r.get(3)?,
                    r.get(4)?,
                    r.get(5)?,
                    r.get(6)?,
                    r.get(7)?,
                    r.get(8)?,
                ))
            },
        )
        .unwrap();
    let s: sweep::run::Summary = serde_json::from_str(&json).unwrap();
    assert_eq!(n, 60);
    assert_eq!(phi, s.phi);
    assert!(s.phi.is_some(), "tiny.toml observes the circulation");
    assert_eq!(rolls, s.rolls.map(|r| r as i64));
    assert_eq!(kinetic, s.energy.kinetic);
    assert_eq!(injected, s.energy.injected);
    // 2D: T is the mean kinetic energy per disk.
    assert_eq!(temperature, Some(s.energy.kinetic / 60.0));
    assert_eq!((collisions, events), (s.collisions as i64, s.events as i64));
    assert_eq!(
        ResultFields::from_run(&s, None).summary_json,
        json,
        "the stored summary is the Summary's JSON"
    );
}

/// The `sweep` binary with the real engine: plan, run, status, export, SIGINT and kill -9.
mod cli {
    use std::path::{Path, PathBuf};
    use std::process::{Command, Output, Stdio};

    use crate::sweep;
    use std::sync::OnceLock;
    use std::time::{Duration, Instant};

    use super::{count, data};

    fn ok(out: Output) -> String {
        assert!(
            out.status.success(),
            "exit {:?}\nstderr: {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    }

    fn db_in(dir: &Path) -> PathBuf {
        dir.join("sweep.db")
    }

    fn plan(db: &Path, files: &[&str]) {
        let mut c = sweep();
        c.arg("plan").arg("--db").arg(db);
        for f in files {
            c.arg(data(f));
        }
        ok(c.output().unwrap());
    }

    /// Results, measurements and final states by job, without wall-clock fields.
    fn snapshot(db: &Path) -> Snapshot {
        let db = sweep::db::Db::open(db).unwrap();
        let mut st = db
            .conn()
            .prepare(
                "SELECT j.job_key, j.status, r.summary_json, '[' || coalesce(m.fields_json, 'null') || ',' || coalesce(m.phi_series_json, 'null') || ',' || coalesce(m.series_json, 'null') || ']', s.bytes
                 FROM jobs j LEFT JOIN results r ON r.job_id = j.id LEFT JOIN measurements m ON m.job_id = j.id
                 LEFT JOIN states s ON s.job_id = j.id AND s.kind = 'final' ORDER BY j.job_key",
            )
            .unwrap();
        let rows = st
            .query_map([], |r| {
                let summary: Option<String> = r.get(2)?;
                let mut v: serde_json::Value =
                    serde_json::from_str(summary.as_deref().unwrap_or("null")).unwrap();
                strip_wall_clock(&mut v);
                let measurement: Option<String> = r.get(3)?;
                let measurement = measurement.map(|m| {
                    let mut m: serde_json::Value = serde_json::from_str(&m).unwrap();
                    strip_wall_clock(&mut m);
                    m.to_string()
                });
                Ok((
                    r.get::<_, String>(0)?,
                    format!("{} {v}", r.get::<_, String>(1)?),
                    measurement,
                    r.get::<_, Option<Vec<u8>>>(4)?.unwrap_or_default(),
                ))
            })
            .unwrap();
        rows.map(|r| r.unwrap()).collect()
    }

    /// Removes the wall-clock fields, at any depth (the convergence rows carry them too).
    fn strip_wall_clock(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(o) => {
                for k in ["wall_s", "collisions_per_s", "events_per_s"] {
                    o.remove(k);
                }
                o.values_mut().for_each(strip_wall_clock);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip_wall_clock),
            _ => {}
        }
    }

    type Snapshot = Vec<(String, String, Option<String>, Vec<u8>)>;

    /// The JSON path of the first difference between two values.
    fn first_diff(a: &serde_json::Value, b: &serde_json::Value, path: &str) -> String {
        use serde_json::Value::{Array, Object};
        match (a, b) {
            (Object(p), Object(q)) => {
                for (k, v) in p {
                    match q.get(k) {
                        Some(w) if w == v => {}
                        Some(w) => return first_diff(v, w, &format!("{path}.{k}")),
                        None => return format!("{path}.{k} (missing on the right)"),
                    }
                }
                format!("{path} (keys)")
            }
            (Array(p), Array(q)) if p.len() == q.len() => {
                let i = p.iter().zip(q).position(|(v, w)| v != w).unwrap();
                first_diff(&p[i], &q[i], &format!("{path}[{i}]"))
            }
            _ => format!(
                "{path}: {} vs {}",
                a.to_string().chars().take(200).collect::<String>(),
                b.to_string().chars().take(200).collect::<String>()
            ),
        }
    }

    /// Compares two snapshots job by job, naming the first difference (not printing megabytes).
    fn assert_same(a: &Snapshot, b: &Snapshot) {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert_eq!(x.0, y.0, "the same jobs");
            if x.1 != y.1 {
                let (p, q) = (x.1.as_bytes(), y.1.as_bytes());
                let i = p
                    .iter()
                    .zip(q)
                    .position(|(u, v)| u != v)
                    .unwrap_or(p.len().min(q.len()));
                let lo = i.saturating_sub(120);
                panic!(
                    "job {}: summaries differ at byte {i}:\n  {}\n  {}",
                    x.0,
                    &x.1[lo..(i + 80).min(x.1.len())],
                    &y.1[lo..(i + 80).min(y.1.len())]
                );
            }
            if x.2 != y.2 {
                let parse = |m: &Option<String>| -> serde_json::Value {
                    m.as_deref().map_or(serde_json::Value::Null, |m| {
                        serde_json::from_str(m).unwrap()
                    })
                };
                panic!(
                    "job {}: measurements differ at {}",
                    x.0,
                    first_diff(&parse(&x.2), &parse(&y.2), "$")
                );
            }
            assert!(
                x.3 == y.3,
                "job {}: final states differ ({} and {} bytes)",
                x.0,
                x.3.len(),
                y.3.len()
            );
        }
    }

    const SWEEPS: [&str; 2] = ["small.toml", "small_chain.toml"];

    /// The uninterrupted run every interrupted one is compared with (computed once).
    fn reference() -> &'static Snapshot {
        static REF: OnceLock<(tempfile::TempDir, Snapshot)> = OnceLock::new();
        &REF.get_or_init(|| {
            let dir = tempfile::tempdir().unwrap();
            let db = db_in(dir.path());
            plan(&db, &SWEEPS);
            ok(sweep()
                .args(["run", "--jobs", "2", "-q", "--db"])
                .arg(&db)
                .output()
                .unwrap());
            let snap = snapshot(&db);
            assert_eq!(snap.len(), 7);
            assert!(snap
                .iter()
                .all(|(_, s, _, b)| s.starts_with("done") && !b.is_empty()));
            (dir, snap)
        })
        .1
    }

    /// Starts `sweep run` and waits until at least one job is done and one running job has a
    /// checkpoint: the middle of a sweep.
    fn start_and_wait_for_the_middle(db: &Path) -> std::process::Child {
        let mut child = sweep()
            .args([
                "run",
                "--jobs",
                "2",
                "--checkpoint-every",
                "0.05",
                "-q",
                "--db",
            ])
            .arg(db)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(300);
        loop {
            let done = count(db, "SELECT count(*) FROM jobs WHERE status = 'done'");
            let ckpt = count(
                db,
                "SELECT count(*) FROM jobs WHERE status = 'running' AND checkpoint_id IS NOT NULL",
            );
            if done >= 1 && ckpt >= 1 {
                return child;
            }
            if let Some(status) = child.try_wait().unwrap() {
                panic!("`sweep run` ended ({status}) before the middle of the sweep");
            }
            if Instant::now() > deadline {
                child.kill().unwrap();
                child.wait().unwrap();
                panic!("no progress");
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    #[test]
    fn kill_9_mid_sweep_then_resume_gives_the_database_of_an_uninterrupted_run() {
        let dir = tempfile::tempdir().unwrap();
        let db = db_in(dir.path());
        plan(&db, &SWEEPS);
        let mut child = start_and_wait_for_the_middle(&db);
        child.kill().unwrap();
        child.wait().unwrap();
        let done_before: Vec<String> = snapshot(&db)
            .into_iter()
            .filter(|r| r.1.starts_with("done"))
            .map(|r| r.0)
            .collect();
        assert!(count(&db, "SELECT count(*) FROM jobs WHERE status = 'running'") >= 1);
        let out = sweep()
            .args(["resume", "--jobs", "2", "--db"])
            .arg(&db)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).to_string();
        ok(out);
        assert!(stderr.contains("jobs of dead owners"), "{stderr}");
        assert_same(&snapshot(&db), reference());
        for key in done_before {
            assert_eq!(
                count(
                    &db,
                    &format!("SELECT attempts FROM jobs WHERE job_key = '{key}'")
                ),
                1,
                "{key} ran twice"
            );
        }
        // A job resumed from its checkpoint: a second attempt with the same result.
        assert!(count(&db, "SELECT count(*) FROM jobs WHERE attempts = 2") >= 1);
    }

    /// D3: after a kill -9, `sweep run` does not call the sweep finished: it names the jobs left
    /// under the dead owner and the chain steps behind them, and exits 4; `sweep status` marks
    /// the owner dead instead of showing its lease; `sweep resume` ends with every job done.
    #[test]
    fn after_kill_9_run_exits_4_naming_the_dead_owner_and_resume_finishes() {
        let dir = tempfile::tempdir().unwrap();
        let db = db_in(dir.path());
        plan(&db, &SWEEPS);
        let mut child = start_and_wait_for_the_middle(&db);
        child.kill().unwrap();
        child.wait().unwrap();
        let running = count(&db, "SELECT count(*) FROM jobs WHERE status = 'running'");
        assert!(running >= 1);
        let status = ok(sweep().args(["status", "--db"]).arg(&db).output().unwrap());
        assert!(status.contains("(dead)"), "{status}");
        assert!(status.contains("the owner no longer runs"), "{status}");
        assert!(!status.contains(" s left"), "{status}");
        let out = sweep()
            .args(["run", "--jobs", "2", "--db"])
            .arg(&db)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).to_string();
        assert_eq!(out.status.code(), Some(4), "{stderr}");
        let done_before = count(&db, "SELECT count(*) FROM jobs WHERE status = 'done'");
        assert!(
            stderr.contains(&format!(
                "{running} running under an owner that no longer runs (`sweep resume` takes them)"
            )),
            "{stderr}"
        );
        let out = sweep()
            .args(["resume", "--jobs", "2", "--db"])
            .arg(&db)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).to_string();
        let table = ok(out);
        assert!(stderr.contains("all 7 jobs asked for are done"), "{stderr}");
        // The results table of the jobs resume ran: a header and one line each.
        assert_eq!(table.lines().count() as i64, 1 + 7 - done_before, "{table}");
        assert_same(&snapshot(&db), reference());
    }

    /// D8: a signal while `sweep run FILES` plans exits 130 and leaves no database file.
    #[test]
    fn a_signal_while_planning_exits_130_and_creates_no_database() {
        let dir = tempfile::tempdir().unwrap();
        let db = db_in(dir.path());
        // A sweep that takes seconds to plan (every point's placement is checked): 40 000 jobs,
        // with each axis within the planner's limit on the points of one axis.
        let slow = dir.path().join("slow.toml");
        let tiny = std::fs::read_to_string(data("tiny.toml")).unwrap();
        std::fs::write(
            &slow,
            tiny.replace(
                "R = [1.0, 8.0]",
                "R = { from = 1.0, to = 8.0, steps = 10000 }\nF_r = [0.5, 1.0]",
            ),
        )
        .unwrap();
        let child = sweep()
            .args(["run", "--db"])
            .arg(&db)
            .arg(&slow)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(300));
        let sent = Command::new("kill")
            .arg("-TERM")
            .arg(child.id().to_string())
            .status()
            .unwrap();
        assert!(sent.success());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(130), "{stderr}");
        assert!(
            stderr.contains("interrupted while planning: nothing was written"),
            "{stderr}"
        );
        assert!(!db.exists(), "no database file was created");
    }

    /// D9: `sweep status` on a 0-byte file refuses it (exit 1) and leaves it at 0 bytes.
    #[test]
    fn status_refuses_an_empty_database_file_and_leaves_it_empty() {
        let dir = tempfile::tempdir().unwrap();
        let db = db_in(dir.path());
        std::fs::write(&db, b"").unwrap();
        for cmd in ["status", "export", "resume"] {
            let out = sweep().args([cmd, "--db"]).arg(&db).output().unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(1), "{cmd}: {stderr}");
            assert!(
                stderr.contains(&format!(
                    "database `{}` is an empty file (0 bytes), not a sweep database",
                    db.display()
                )),
                "{cmd}: {stderr}"
            );
            assert_eq!(std::fs::metadata(&db).unwrap().len(), 0, "{cmd}");
        }
    }

    #[test]
    fn sigint_checkpoints_running_jobs_and_exits_130_then_resume_finishes_them() {
        let dir = tempfile::tempdir().unwrap();
        let db = db_in(dir.path());
        plan(&db, &SWEEPS);
        let mut child = start_and_wait_for_the_middle(&db);
        let sent = Command::new("kill")
            .arg("-INT")
            .arg(child.id().to_string())
            .status()
            .unwrap();
        assert!(sent.success());
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(130));
        assert_eq!(
            count(&db, "SELECT count(*) FROM jobs WHERE status = 'running'"),
            0
        );
        let interrupted = count(
            &db,
            "SELECT count(*) FROM jobs WHERE status = 'interrupted' AND checkpoint_id IS NOT NULL",
        );
        assert!(interrupted >= 1);
        // `sweep run` leaves interrupted jobs alone; `sweep resume` continues them.
        let st = ok(sweep().args(["status", "--db"]).arg(&db).output().unwrap());
        assert!(st.contains(&format!("{interrupted} interrupted")), "{st}");
        ok(sweep()
            .args(["resume", "--jobs", "2", "-q", "--db"])
            .arg(&db)
            .output()
            .unwrap());
        assert_same(&snapshot(&db), reference());
    }

    #[test]
    fn plan_dry_run_prints_the_table_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let db = db_in(dir.path());
        let out = ok(sweep()
            .args(["plan", "--dry-run", "--db"])
            .arg(&db)
            .arg(data("chain.toml"))
            .output()
            .unwrap());
        assert_eq!(
            out.lines().filter(|l| !l.starts_with('#')).count(),
            11,
            "header and 10 jobs:\n{out}"
        );
        assert!(!db.exists());
    }

    #[test]
    fn run_then_status_and_export() {
        let dir = tempfile::tempdir().unwrap();
        let db = db_in(dir.path());
        let out = sweep()
            .args(["run", "--jobs", "2", "--db"])
            .arg(&db)
            .arg(data("tiny.toml"))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).to_string();
        let table = ok(out);
        assert!(
            stderr.contains("4 jobs, 4 new, 0 already planned"),
            "{stderr}"
        );
        assert_eq!(
            table.lines().count(),
            5,
            "the points table ends the run:\n{table}"
        );
        // Re-planning adds nothing; a second run has nothing to do.
        let out = sweep()
            .args(["plan", "--db"])
            .arg(&db)
            .arg(data("tiny.toml"))
            .output()
            .unwrap();
        assert!(String::from_utf8_lossy(&out.stderr).contains("0 new, 4 already planned"));
        let status = ok(sweep().args(["status", "--db"]).arg(&db).output().unwrap());
        assert!(status.starts_with("jobs: 4 done"), "{status}");
        let csv = ok(sweep()
            .args(["export", "--format", "csv", "--db"])
            .arg(&db)
            .output()
            .unwrap());
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        for col in [
            "R", "F_r", "K", "chi", "phi", "phi_err", "phi_abs", "rolls", "r11", "n", "seed",
        ] {
            assert!(header.contains(&col), "no `{col}` in {header:?}");
        }
        let finished = header.iter().position(|c| *c == "finished_at").unwrap();
        let unix = header
            .iter()
            .position(|c| *c == "finished_at_unix")
            .unwrap();
        let version = header.iter().position(|c| *c == "code_version").unwrap();
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert_eq!(rows.len(), 4);
        for row in &rows {
            // ISO 8601 in UTC, e.g. 2026-01-02T03:04:05.678Z, and the same instant in seconds.
            let iso = row[finished];
            assert!(
                iso.len() == 24 && iso.as_bytes()[10] == b'T' && iso.ends_with('Z'),
                "{iso}"
            );
            let secs: f64 = row[unix].parse().unwrap();
            assert!(secs > 1.7e9, "{secs}");
            assert_eq!(row[version], sweep::db::code_version());
        }
        let json = ok(sweep()
            .args([
                "export",
                "--format",
                "json",
                "--what",
                "phase-diagram",
                "--db",
            ])
            .arg(&db)
            .output()
            .unwrap());
        let rows: Vec<serde_json::Value> = serde_json::from_str(&json).unwrap();
        assert_eq!(rows.len(), 2, "two R values, two seeds each");
        assert_eq!(rows[0]["runs"], 2);
        assert!(rows[0]["phi_err"].as_f64().unwrap() > 0.0);
    }

    /// `(arguments, expected fragment of stderr)`: each exits 1 with its message.
    #[test]
    fn bad_input_exits_1_with_a_clear_message() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("missing.db");
        let bad_toml = data("bad/syntax.toml");
        let cases: Vec<(Vec<&std::ffi::OsStr>, String)> = vec![
            (
                vec!["status".as_ref(), "--db".as_ref(), missing.as_os_str()],
                format!("database `{}` does not exist", missing.display()),
            ),
            (
                vec!["run".as_ref(), "--db".as_ref(), missing.as_os_str()],
                "does not exist".into(),
            ),
            (
                vec!["resume".as_ref(), "--db".as_ref(), missing.as_os_str()],
                "does not exist".into(),
            ),
            (
                vec!["export".as_ref(), "--db".as_ref(), missing.as_os_str()],
                "does not exist".into(),
            ),
            (
                vec!["plan".as_ref(), "--dry-run".as_ref(), bad_toml.as_os_str()],
                "line 5, column".into(),
            ),
        ];
        for (args, expected) in cases {
            let out = sweep().args(&args).output().unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
            assert!(
                stderr.contains(&expected),
                "{args:?}:\n  stderr: {stderr}\n  expected: {expected}"
            );
        }
        assert!(!missing.exists(), "no command created the missing database");
        // A database from a newer sweep.
        let newer = dir.path().join("newer.db");
        let conn = rusqlite::Connection::open(&newer).unwrap();
        conn.pragma_update(None, "user_version", sweep::db::schema::VERSION + 1)
            .unwrap();
        drop(conn);
        let out = sweep()
            .args(["status", "--db"])
            .arg(&newer)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1));
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("newer than this `sweep` understands")
        );
    }
}
