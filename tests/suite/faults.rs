//! Faults under the database and in the cluster's files, in process: an I/O error at every write
//! of an ingest and of a plan (through the failing VFS, `vfs.rs`), a database whose folder is
//! read-only, and result files truncated, duplicated, or written by another version of `sweep`.
//! After each, the database passes `integrity_check`, every job's rows agree with its status,
//! and nothing is lost: what is left is exactly what `export --slurm --missing` exports again.

use std::path::{Path, PathBuf};
use std::time::Duration;

use sweep::db::Db;
use sweep::slurm;

use crate::files::{self, fixture};
use crate::vfs;

/// A copy of the fixture's planned database and its Slurm folder, in a new temporary folder.
struct Copy {
    tmp: tempfile::TempDir,
    db: PathBuf,
    dir: PathBuf,
}

fn copy() -> Copy {
    let tmp = files::memory_tempdir();
    let files::Copy { db, dir } = fixture().copy_into(tmp.path());
    Copy { tmp, db, dir }
}

fn count(db: &Db, sql: &str) -> i64 {
    db.conn().query_row(sql, [], |r| r.get(0)).unwrap()
}

/// The results in the folder, by key.
fn result_keys(dir: &Path) -> Vec<String> {
    let mut keys: Vec<String> = std::fs::read_dir(dir.join(slurm::RESULTS))
        .unwrap()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().to_string();
            name.strip_suffix(".json").map(str::to_string)
        })
        .collect();
    keys.sort();
    keys
}

/// Every done job's final state is the one its result file names.
fn assert_states_are_the_records(db: &Db, dir: &Path) {
    for key in result_keys(dir) {
        let done: Option<String> = db
            .conn()
            .query_row(
                "SELECT s.sha256 FROM jobs j JOIN states s ON s.job_id = j.id AND s.kind = 'final'
                 WHERE j.job_key = ?1 AND j.status = 'done'",
                [&key],
                |r| r.get(0),
            )
            .ok();
        if let Some(sha) = done {
            let rec = slurm::results::read_result(dir, &key).unwrap();
            assert_eq!(sha, rec.final_state_sha256, "job {key}'s final state");
        }
    }
}

/// Opens `path` through the failing VFS (which writes nothing of its own on open).
fn open_faulty(path: &Path) -> Db {
    vfs::register();
    Db::open_vfs(path, false, Duration::from_secs(1), Some(vfs::NAME)).unwrap()
}

/// Runs an ingest of the fixture once for every I/O operation of the kind `arm` counts (writes
/// or reads) that an undisturbed ingest reaches, the `n`th failing once and then from then on;
/// `outcome` checks what each returned (true: it stopped with an error). After each the database
/// is consistent, every done job's state is its record's, and a second ingest adds exactly the
/// rest, blaming no file. Returns the operations counted; asserts that most faults stop the ingest.
fn each_ingest_fault(
    arm: fn(u64, bool),
    outcome: impl Fn(u64, &Copy, i64, anyhow::Result<slurm::IngestReport>) -> bool,
) -> u64 {
    let total = {
        let c = copy();
        let db = open_faulty(&c.db);
        arm(u64::MAX, false);
        let r = slurm::ingest(&db, &c.dir).unwrap();
        let seen = vfs::disarm();
        assert_eq!(r.added, result_keys(&c.dir).len());
        seen
    };
    let mut failed = 0;
    for n in 1..=total {
        for sticky in [false, true] {
            let c = copy();
            let all = result_keys(&c.dir).len() as i64;
            let db = open_faulty(&c.db);
            arm(n, sticky);
            let out = slurm::ingest(&db, &c.dir);
            vfs::disarm();
            drop(db);
            failed += usize::from(outcome(n, &c, all, out));
            let db = Db::open(&c.db).unwrap();
            files::assert_consistent(&db);
            assert_states_are_the_records(&db, &c.dir);
            let before = count(&db, "SELECT count(*) FROM jobs WHERE status = 'done'");
            let again = slurm::ingest(&db, &c.dir).unwrap();
            assert!(again.damaged.is_empty(), "{n}: {:?}", again.damaged);
            assert_eq!(again.added as i64, all - before, "{n}: the rest is added");
            assert_eq!(
                count(&db, "SELECT count(*) FROM jobs WHERE status = 'done'"),
                all
            );
            files::assert_consistent(&db);
            assert_states_are_the_records(&db, &c.dir);
            drop(c.tmp);
        }
    }
    assert!(
        failed as u64 > total,
        "most faults stop the ingest ({failed} of {})",
        2 * total
    );
    total
}

/// An I/O error at each write (and fsync, and truncate) of an ingest in turn, once or from then
/// on: the ingest stops with an error naming the database, what it committed before is intact,
/// and an ingest afterwards adds exactly the rest.
#[test]
fn an_io_error_at_any_write_of_an_ingest_loses_nothing_and_half_writes_nothing() {
    let total = each_ingest_fault(vfs::arm, |n, c, all, out| match out {
        Ok(r) => {
            assert_eq!(r.added as i64, all, "write {n}: no error, all added");
            false
        }
        Err(e) => {
            let msg = format!("{e:#}");
            assert!(
                msg.contains(&*c.db.to_string_lossy()) && msg.contains("I/O error"),
                "write {n}: the error names the database and the fault: {msg}"
            );
            true
        }
    });
    assert!(total > 10, "the ingest writes ({total} writes and syncs)");
    eprintln!(
        "ingest: {} faults at {total} writes, none lost or half-written",
        2 * total
    );
}

/// The same for planning: a fault at any write leaves the plan whole or absent.
#[test]
fn an_io_error_at_any_write_of_a_plan_leaves_it_whole_or_absent() {
    let texts = files::sweep_texts();
    let plans: Vec<_> = texts
        .iter()
        .map(|t| sweep::plan::plan_text(t, Path::new("tiny.toml")).unwrap())
        .collect();
    let jobs: Vec<i64> = plans.iter().map(|p| p.jobs.len() as i64).collect();
    let empty = {
        let tmp = files::memory_tempdir();
        let p = tmp.path().join("empty.db");
        Db::create(&p).unwrap();
        std::fs::read(&p).unwrap()
    };
    let run = |n: u64, sticky: bool| {
        let tmp = files::memory_tempdir();
        let p = tmp.path().join("sweep.db");
        std::fs::write(&p, &empty).unwrap();
        let mut db = open_faulty(&p);
        vfs::arm(n, sticky);
        let out: Vec<_> = plans.iter().map(|plan| db.insert_plan(plan)).collect();
        let seen = vfs::disarm();
        drop(db);
        let db = Db::open(&p).unwrap();
        files::assert_consistent(&db);
        // Each sweep's jobs are all there or none: one transaction each.
        let have = count(&db, "SELECT count(*) FROM jobs");
        let whole = [0, jobs[0], jobs[1], jobs[0] + jobs[1]];
        assert!(
            whole.contains(&have),
            "write {n}: {have} jobs, not a whole plan"
        );
        for r in &out {
            if let Err(e) = r {
                let msg = e.to_string();
                assert!(msg.contains(&*p.to_string_lossy()), "{msg}");
            }
        }
        (seen, out.iter().all(|r| r.is_ok()))
    };
    let (total, ok) = run(u64::MAX, false);
    assert!(ok && total > 5);
    let mut failed = 0;
    for n in 1..=total {
        for sticky in [false, true] {
            failed += usize::from(!run(n, sticky).1);
        }
    }
    assert!(
        failed as u64 > total,
        "most faults stop the plan ({failed} of {})",
        2 * total
    );
}

/// Makes a path unwritable, even for root (by the immutable attribute), for the guard's life.
struct Unwritable(PathBuf, bool);

impl Unwritable {
    fn new(p: &Path) -> Unwritable {
        let mut perms = std::fs::metadata(p).unwrap().permissions();
        perms.set_readonly(true);
        std::fs::set_permissions(p, perms).unwrap();
        let probe = p.join(".probe");
        let writable = if p.is_dir() {
            let w = std::fs::write(&probe, b"x").is_ok();
            let _ = std::fs::remove_file(&probe);
            w
        } else {
            std::fs::OpenOptions::new().append(true).open(p).is_ok()
        };
        if !writable {
            return Unwritable(p.into(), false);
        }
        // Root ignores permissions; the immutable attribute binds root too.
        let ok = std::process::Command::new("chattr")
            .arg("+i")
            .arg(p)
            .status()
            .is_ok_and(|s| s.success());
        assert!(
            ok,
            "cannot make `{}` read-only for this user (root needs `chattr`)",
            p.display()
        );
        Unwritable(p.into(), true)
    }
}

impl Drop for Unwritable {
    fn drop(&mut self) {
        if self.1 {
            let _ = std::process::Command::new("chattr")
                .arg("-i")
                .arg(&self.0)
                .status();
        }
        if let Ok(m) = std::fs::metadata(&self.0) {
            let mut perms = m.permissions();
            #[allow(clippy::permissions_set_readonly_false)]
            perms.set_readonly(false);
            let _ = std::fs::set_permissions(&self.0, perms);
        }
    }
}

/// A database whose folder is read-only (SQLite cannot create its write-ahead log there): `sweep
/// ingest` exits 1 naming the database, and the database and the folder are as they were.
#[test]
fn a_database_in_a_read_only_folder_is_refused_by_name_and_left_as_it_was() {
    let c = copy();
    let home = c.tmp.path().join("ro");
    std::fs::create_dir_all(&home).unwrap();
    let db_path = home.join("sweep.db");
    std::fs::rename(&c.db, &db_path).unwrap();
    let before = std::fs::read(&db_path).unwrap();
    let listing = |d: &Path| {
        let mut v: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .collect();
        v.sort();
        v
    };
    let files_before = listing(&home);
    let guard = Unwritable::new(&home);
    let out = crate::sweep()
        .args([
            "ingest",
            c.dir.to_str().unwrap(),
            "--db",
            db_path.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&*db_path.to_string_lossy()) && err.contains("read-only"),
        "the error names the database and says why: {err}"
    );
    drop(guard);
    assert_eq!(std::fs::read(&db_path).unwrap(), before, "no byte changed");
    assert_eq!(listing(&home), files_before, "no file left beside it");
    let db = Db::open(&db_path).unwrap();
    assert_eq!(
        count(&db, "SELECT count(*) FROM jobs WHERE status = 'done'"),
        0
    );
    // Writable again, the same ingest adds everything.
    let r = slurm::ingest(&db, &c.dir).unwrap();
    assert_eq!(r.added, result_keys(&c.dir).len());
    files::assert_consistent(&db);
}

/// A database file made read-only: the ingest is refused by name, exit code 1, nothing changed.
#[test]
fn a_read_only_database_file_is_refused_by_name_by_ingest() {
    let c = copy();
    let before = std::fs::read(&c.db).unwrap();
    let guard = Unwritable::new(&c.db);
    let out = crate::sweep()
        .args([
            "ingest",
            c.dir.to_str().unwrap(),
            "--db",
            c.db.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&*c.db.to_string_lossy()) && err.contains("read-only"),
        "{err}"
    );
    drop(guard);
    assert_eq!(std::fs::read(&c.db).unwrap(), before);
}

/// Result files truncated, duplicated (two records in one file), written by another version of
/// `sweep`, or whose state is cut short: `ingest` takes every other result once, names each damaged
/// file and exits 1; `export --slurm --missing` exports exactly the damaged ones; once they are
/// removed and their jobs run again, everything is in, each result once.
#[test]
fn damaged_result_files_are_refused_by_name_and_exported_again_exactly() {
    let c = copy();
    let f = fixture();
    let keys = result_keys(&c.dir);
    assert!(keys.len() >= 4, "{keys:?}");
    // The chain's second step is left alone: it needs the first one's state.
    let mut damaged: Vec<&String> = keys.iter().filter(|k| **k != f.chain_second).collect();
    damaged.truncate(4);
    let rec = |k: &str| slurm::result_path(&c.dir, k);
    let text = std::fs::read_to_string(rec(damaged[0])).unwrap();
    std::fs::write(rec(damaged[0]), &text[..text.len() / 2]).unwrap();
    let text = std::fs::read_to_string(rec(damaged[1])).unwrap();
    std::fs::write(rec(damaged[1]), format!("{text}\n{text}")).unwrap();
    let text = std::fs::read_to_string(rec(damaged[2])).unwrap();
    std::fs::write(
        rec(damaged[2]),
        text.replace("\"version\": 1", "\"version\": 0"),
    )
    .unwrap();
    let state = slurm::result_state_path(&c.dir, damaged[3]);
    let bytes = std::fs::read(&state).unwrap();
    std::fs::write(&state, &bytes[..bytes.len() - 100]).unwrap();

    let ingest = || {
        crate::sweep()
            .args([
                "ingest",
                c.dir.to_str().unwrap(),
                "--db",
                c.db.to_str().unwrap(),
            ])
            .output()
            .unwrap()
    };
    let out = ingest();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(
        out.status.code(),
        Some(1),
        "damaged files fail the ingest: {err}"
    );
    let good = keys.len() - damaged.len();
    assert!(err.contains(&format!("{good} results added")), "{err}");
    for (k, why) in damaged.iter().zip([
        "EOF while parsing",
        "trailing characters",
        "`version` = 0",
        "is damaged",
    ]) {
        let file = if why == "is damaged" {
            state.clone()
        } else {
            rec(k)
        };
        let line = err
            .lines()
            .find(|l| l.starts_with("damaged:") && l.contains(&*file.to_string_lossy()))
            .unwrap_or_else(|| panic!("no line names `{}`:\n{err}", file.display()));
        assert!(line.contains(why), "{line}");
    }
    let db = Db::open(&c.db).unwrap();
    files::assert_consistent(&db);
    assert_eq!(
        count(&db, "SELECT count(*) FROM jobs WHERE status = 'done'"),
        good as i64
    );
    assert_eq!(count(&db, "SELECT count(*) FROM results"), good as i64);
    drop(db);
    // A second ingest adds nothing and still names them.
    let out = ingest();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(
        err.contains(&format!("0 results added, {good} already")),
        "{err}"
    );

    // What is missing is exactly the damaged ones.
    let missing = |dir: &Path| {
        let mut c2 = crate::sweep();
        c2.args([
            "export",
            "--slurm",
            dir.to_str().unwrap(),
            "--missing",
            "--db",
        ])
        .arg(&c.db);
        let out = c2.output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let newest = slurm::manifests_in(dir).unwrap().pop().unwrap();
        let m = slurm::Manifest::read(&newest).unwrap();
        let mut keys: Vec<String> = m.keys().map(str::to_string).collect();
        keys.sort();
        (keys, newest)
    };
    // `--missing` leaves out the jobs whose (damaged) files are still there: remove them first,
    // as the message says.
    for k in &damaged {
        std::fs::remove_file(rec(k)).unwrap();
        let _ = std::fs::remove_file(slurm::result_state_path(&c.dir, k));
    }
    let (exported, manifest) = missing(&c.dir);
    let mut want: Vec<String> = damaged.iter().map(|k| k.to_string()).collect();
    want.sort();
    assert_eq!(
        exported, want,
        "exactly the damaged jobs are exported again"
    );
    files::run_all_tasks(&manifest);
    let out = ingest();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains(&format!("{} results added, {good} already", damaged.len())),
        "{err}"
    );
    let db = Db::open(&c.db).unwrap();
    files::assert_consistent(&db);
    assert_eq!(
        count(&db, "SELECT count(*) FROM results"),
        keys.len() as i64
    );
    assert_states_are_the_records(&db, &c.dir);
}

/// The owner of the faulted run: this host and a process that has exited, so that `reclaim`
/// returns the jobs it left running to pending at once, as `sweep resume` does after a crash.
fn dead_owner() -> String {
    let owner = sweep::db::this_owner();
    let host = owner.rsplit_once(':').unwrap().0;
    let mut child = std::process::Command::new("true").spawn().unwrap();
    let pid = child.id();
    child.wait().unwrap();
    format!("{host}:{pid}")
}

/// Every done job's result and final state, by key: what a later run must leave as it was.
fn done_rows(db: &Db) -> Vec<(String, String, String)> {
    db.conn()
        .prepare(
            "SELECT j.job_key, r.summary_json, s.sha256 FROM jobs j
             JOIN results r ON r.job_id = j.id
             JOIN states s ON s.job_id = j.id AND s.kind = 'final'
             WHERE j.status = 'done' ORDER BY j.job_key",
        )
        .unwrap()
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
        .unwrap()
        .map(|r| r.unwrap())
        .collect()
}

/// `sweep run` in process (`orchestrate::run_pending`, two worker threads, the engine on the
/// tiny sweep, a checkpoint at every epoch boundary) with an I/O error at a random write, sync or
/// truncate of the database's files, once or from then on, from whichever thread makes it: the
/// run stops with an error naming the database, the database is whole and every job's rows agree
/// with its status, and a resume (reclaim, run) completes exactly the jobs that were not done,
/// leaving the done ones as they were. The worker threads open their own connections; the
/// failing VFS reaches them as SQLite's default VFS (`vfs::make_default`), armed for this
/// database's path only.
#[test]
fn an_io_error_at_a_random_write_of_a_run_stops_it_by_name_and_a_resume_completes_the_rest() {
    use crate::run_pending_at;
    use sweep::orchestrate::{EngineRunner, LogMonitor, RunOptions};
    vfs::make_default();
    let never = std::sync::atomic::AtomicBool::new(false);
    let opts = |owner: String| RunOptions {
        jobs: 2,
        owner,
        // No heartbeat in the run (its failure would only be a warning): every write is a job's.
        lease: Duration::from_secs(3600),
        heartbeat: Duration::from_secs(3600),
        checkpoint_every: Some(Duration::ZERO),
        busy_timeout: Duration::from_secs(10),
        max_jobs: None,
    };
    let planned = || {
        let tmp = files::memory_tempdir();
        let p = tmp.path().join("sweep.db");
        drop(files::plan_into(&p));
        (tmp, p)
    };
    let (jobs, total) = {
        let (_tmp, p) = planned();
        let counting = vfs::arm_path(&p, u64::MAX, false);
        let stats =
            run_pending_at(&p, &EngineRunner, &opts(dead_owner()), &never, &LogMonitor).unwrap();
        let total = counting.seen();
        drop(counting);
        (stats.done, total)
    };
    assert_eq!(jobs, 5, "the tiny sweep's jobs");
    assert!(
        total > 20,
        "the run writes ({total} writes, syncs and truncates)"
    );
    // Random writes (a fixed seed: the same cases every time), the first and the last.
    let mut x = 0x5eed_u64;
    let mut at: Vec<u64> = vec![1, total];
    for _ in 0..10 {
        x = x
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        at.push(1 + (x >> 33) % total);
    }
    let mut stopped = 0;
    for &n in &at {
        for sticky in [false, true] {
            let (tmp, p) = planned();
            let fault = vfs::arm_path(&p, n, sticky);
            let out = run_pending_at(&p, &EngineRunner, &opts(dead_owner()), &never, &LogMonitor);
            drop(fault);
            let mut db = Db::open(&p).unwrap();
            files::assert_consistent(&db);
            let done = done_rows(&db);
            match out {
                Ok(stats) => assert_eq!(
                    (stats.done, done.len()),
                    (jobs, jobs),
                    "write {n}: no error, every job done"
                ),
                Err(e) => {
                    stopped += 1;
                    let msg = format!("{e:#}");
                    assert!(
                        msg.contains(&*p.to_string_lossy()) && msg.contains("I/O error"),
                        "write {n}: the error names the database and the fault: {msg}"
                    );
                }
            }
            assert_eq!(
                count(&db, "SELECT count(*) FROM jobs WHERE status = 'failed'"),
                0,
                "write {n}: a fault of the database fails no job"
            );
            db.reclaim(false).unwrap();
            drop(db);
            let again = run_pending_at(
                &p,
                &EngineRunner,
                &opts(sweep::db::this_owner()),
                &never,
                &LogMonitor,
            )
            .unwrap();
            assert_eq!(
                again.done,
                jobs - done.len(),
                "write {n}: the resume runs exactly the jobs that were not done"
            );
            let db = Db::open(&p).unwrap();
            files::assert_consistent(&db);
            let after = done_rows(&db);
            assert_eq!(after.len(), jobs, "write {n}: every job done");
            for row in &done {
                assert!(
                    after.contains(row),
                    "write {n}: job {} kept its result",
                    row.0
                );
            }
            drop(db);
            drop(tmp);
        }
    }
    assert!(
        stopped > at.len(),
        "most faults stop the run ({stopped} of {})",
        2 * at.len()
    );
    eprintln!(
        "run: {} faults among {total} writes, none lost or half-written",
        2 * at.len()
    );
}

/// An I/O error at each read of the database during an ingest in turn (the scene check's among
/// them), once or from then on: the ingest stops with an error naming the database, and never
/// reports a result file as damaged for it; an ingest afterwards adds exactly the rest.
#[test]
fn an_io_error_at_any_read_of_an_ingest_is_the_databases_and_blames_no_file() {
    let total = each_ingest_fault(vfs::arm_reads, |n, c, all, out| match out {
        Ok(r) => {
            assert!(
                r.damaged.is_empty(),
                "read {n}: no result file is blamed: {:?}",
                r.damaged
            );
            assert_eq!(r.added as i64, all, "read {n}: no error, all added");
            false
        }
        Err(e) => {
            let msg = format!("{e:#}");
            assert!(
                msg.contains(&format!("database `{}`", c.db.display()))
                    && msg.contains("I/O error")
                    && !msg.contains(slurm::RESULTS),
                "read {n}: the error is the database's, naming it: {msg}"
            );
            true
        }
    });
    assert!(total > 5, "the ingest reads ({total} reads)");
    eprintln!(
        "ingest: {} read faults among {total} reads, no file blamed",
        2 * total
    );
}
