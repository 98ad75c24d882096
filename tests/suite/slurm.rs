//! The Slurm path on a real one-node cluster (`scripts/slurm-local.sh start`): export a sweep
//! with a chain, submit it with sbatch, cancel the chain's task mid-run, resubmit with
//! `--missing`, ingest, and compare the database with the one `sweep run` gives locally; a task
//! killed by its time limit; the node drained before the tasks start and while one runs; the
//! array requeued after it ran.
//!
//! The tests take the cluster one at a time (`claim_cluster`: a lock in this process and a file
//! lock between processes), since two of them drain its only node. Without a reachable cluster
//! a test writes `SKIPPED: slurm::NAME: ...` to the terminal (past the test harness's capture,
//! so that a skip is never mistaken for a pass) and returns; under `CI=true` it fails: CI
//! (`.ci/run`) starts the cluster itself.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::{Mutex, MutexGuard};

use crate::sweep;
use std::time::{Duration, Instant};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// Runs `c`, killing it after `limit` (no command of this test may hang it).
fn bounded(mut c: Command, limit: Duration) -> Output {
    let what = format!("{c:?}");
    let mut child: Child = c
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {what}: {e}"));
    let deadline = Instant::now() + limit;
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "{what} did not end within {limit:?}\nstderr: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn ok(c: Command) -> String {
    let what = format!("{c:?}");
    let out = bounded(c, Duration::from_secs(120));
    assert!(
        out.status.success(),
        "{what}: exit {:?}\nstdout: {}\nstderr: {}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap() + &String::from_utf8_lossy(&out.stderr)
}

fn sweep_ok(args: &[&str], db: &Path) -> String {
    let mut c = sweep();
    c.args(args).arg("--db").arg(db);
    ok(c)
}

/// The cluster for the test `name`, held until the guard drops: no other Slurm test of this
/// process or of another `sweep` test process runs meanwhile. None (after a visible `SKIPPED`
/// line) when no cluster is reachable; under `CI=true` that fails the test.
fn claim_cluster(name: &str) -> Option<ClusterGuard> {
    static LOCAL: Mutex<()> = Mutex::new(());
    let local = LOCAL.lock().unwrap_or_else(|e| e.into_inner());
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(std::env::temp_dir().join("sweep-slurm-tests.lock"))
        .and_then(|f| f.lock().map(|()| f))
        .unwrap_or_else(|e| panic!("cannot take the Slurm tests' lock file: {e}"));
    if !cluster_ready(name) {
        return None;
    }
    Some(ClusterGuard {
        _file: file,
        _local: local,
    })
}

/// The Slurm tests' locks (the file's is released when it is closed).
struct ClusterGuard {
    _file: std::fs::File,
    _local: MutexGuard<'static, ()>,
}

/// Whether a Slurm controller answers with a usable node; under `CI=true` its absence fails.
fn cluster_ready(name: &str) -> bool {
    let why = match sinfo_bounded(Duration::from_secs(30)) {
        Err(e) => e,
        Ok(o) if !o.status.success() => format!(
            "`sinfo` failed: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Ok(o) => {
            let states = String::from_utf8_lossy(&o.stdout).to_string();
            if states
                .lines()
                .any(|s| s.starts_with("idle") || s.starts_with("mixed") || s.starts_with("alloc"))
            {
                return true;
            }
            format!("no node is up (sinfo: `{}`)", states.trim())
        }
    };
    if std::env::var("CI").as_deref() == Ok("true") {
        panic!("CI=true but no Slurm cluster is reachable: {why}; `.ci/run` starts one with `scripts/slurm-local.sh start`");
    }
    // Written to the terminal itself: the harness captures `eprintln!` of a passing test.
    use std::io::Write as _;
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED: slurm::{name}: no Slurm cluster: {why}. Start one with `sudo scripts/slurm-local.sh install && sudo scripts/slurm-local.sh start`."
    );
    false
}

/// `sinfo -h -N -o %T`, given up after `limit` (a controller that is down makes it retry).
fn sinfo_bounded(limit: Duration) -> Result<Output, String> {
    let mut child = Command::new("sinfo")
        .args(["-h", "-N", "-o", "%T"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("`sinfo` cannot run ({e})"))?;
    let deadline = Instant::now() + limit;
    while child.try_wait().map_err(|e| e.to_string())?.is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("`sinfo` did not answer within {limit:?}"));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().map_err(|e| e.to_string())
}

/// Cancels the Slurm job on drop, so a failing test leaves no tasks behind.
struct Submitted(String);
impl Drop for Submitted {
    fn drop(&mut self) {
        let _ = Command::new("scancel").arg(&self.0).output();
    }
}

fn sbatch(script: &Path) -> Submitted {
    let mut c = Command::new("sbatch");
    c.arg("--parsable").arg(script);
    let out = ok(c);
    let id = out
        .lines()
        .next()
        .unwrap()
        .split(';')
        .next()
        .unwrap()
        .trim()
        .to_string();
    assert!(
        id.chars().all(|c| c.is_ascii_digit()),
        "sbatch printed `{out}`"
    );
    Submitted(id)
}

/// Waits until no task of `job` is queued or running.
fn wait_gone(job: &Submitted, limit: Duration, dir: &Path) {
    let deadline = Instant::now() + limit;
    loop {
        let out = Command::new("squeue")
            .args(["-h", "-j", &job.0, "-o", "%i %T"])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        if out.status.success() && text.trim().is_empty() {
            return;
        }
        if Instant::now() > deadline {
            panic!(
                "Slurm job {} still has tasks after {limit:?}:\n{text}\nlogs:\n{}",
                job.0,
                logs(dir)
            );
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn logs(dir: &Path) -> String {
    let mut s = String::new();
    if let Ok(rd) = std::fs::read_dir(dir.join("logs")) {
        for e in rd.flatten() {
            s += &format!(
                "== {}\n{}\n",
                e.path().display(),
                std::fs::read_to_string(e.path()).unwrap_or_default()
            );
        }
    }
    s
}

/// Results (without wall-clock fields), measurements and final states by job key.
type Snapshot = Vec<(String, String, String, Vec<u8>)>;

fn snapshot(db: &Path) -> Snapshot {
    let db = sweep::db::Db::open(db).unwrap();
    let mut st = db
        .conn()
        .prepare(
            "SELECT j.job_key, j.status, r.summary_json, r.convergence_json,
                    printf('%!.17g %!.17g %!.17g %d %!.17g %!.17g %!.17g %!.17g %!.17g %!.17g %d %d %!.17g',
                           r.phi, r.phi_err, r.phi_abs, r.rolls, r.temperature, r.kinetic, r.potential,
                           r.injected, r.dissipated, r.drift_rel, r.collisions, r.events, r.max_overlap),
                    '[' || coalesce(m.fields_json, 'null') || ',' || coalesce(m.phi_series_json, 'null') || ',' || coalesce(m.series_json, 'null') || ']',
                    s.bytes
             FROM jobs j LEFT JOIN results r ON r.job_id = j.id LEFT JOIN measurements m ON m.job_id = j.id
             LEFT JOIN states s ON s.job_id = j.id AND s.kind = 'final' ORDER BY j.job_key",
        )
        .unwrap();
    let json = |s: Option<String>| {
        let mut v: serde_json::Value =
            serde_json::from_str(s.as_deref().unwrap_or("null")).unwrap();
        strip_wall_clock(&mut v);
        v.to_string()
    };
    st.query_map([], |r| {
        Ok((
            r.get::<_, String>(0)?,
            format!(
                "{} {} {} {}",
                r.get::<_, String>(1)?,
                r.get::<_, Option<String>>(4)?.unwrap_or_default(),
                json(r.get(2)?),
                json(r.get(3)?)
            ),
            json(r.get(5)?),
            r.get::<_, Option<Vec<u8>>>(6)?.unwrap_or_default(),
        ))
    })
    .unwrap()
    .map(|r| r.unwrap())
    .collect()
}

/// Removes the wall-clock fields at any depth (the convergence rows carry them too).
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

fn assert_same(a: &Snapshot, b: &Snapshot) {
    assert_eq!(a.len(), b.len(), "the same number of jobs");
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x.0, y.0, "the same jobs");
        let cut = |s: &str| s.chars().take(300).collect::<String>();
        assert!(
            x.1 == y.1,
            "job {}: results differ:\n  {}\n  {}",
            x.0,
            cut(&x.1),
            cut(&y.1)
        );
        assert!(x.2 == y.2, "job {}: measurements differ", x.0);
        assert!(
            x.3 == y.3,
            "job {}: final states differ ({} and {} bytes)",
            x.0,
            x.3.len(),
            y.3.len()
        );
    }
}

const SWEEPS: [&str; 2] = ["tiny.toml", "slurm_chain.toml"];

fn planned(dir: &Path) -> PathBuf {
    let db = dir.join("sweep.db");
    let mut c = sweep();
    c.arg("plan").arg("--db").arg(&db);
    for f in SWEEPS {
        c.arg(data(f));
    }
    ok(c);
    db
}

fn wait_for(what: &str, limit: Duration, dir: &Path, mut cond: impl FnMut() -> bool) {
    let deadline = Instant::now() + limit;
    while !cond() {
        if Instant::now() > deadline {
            panic!("waited {limit:?} for {what}\nlogs:\n{}", logs(dir));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_sweep_on_slurm_cancelled_and_resubmitted_gives_the_database_of_a_local_run() {
    let Some(_cluster) = claim_cluster("a_sweep_on_slurm_cancelled_and_resubmitted") else {
        return;
    };
    let t0 = Instant::now();
    let tmp = tempfile::tempdir().unwrap();
    let db = planned(tmp.path());
    let dir = tmp.path().join("slurm");
    let dir_s = dir.to_str().unwrap();

    // Export: 4 independent jobs 2 to a task, and the 3-step chain as one task: 3 tasks.
    let out = sweep_ok(
        &[
            "export",
            "--slurm",
            dir_s,
            "--per-task",
            "2",
            "--time",
            "00:10:00",
            "--signal-lead",
            "60",
            "--checkpoint-every",
            "0.05",
            "--max-running",
            "3",
            "--job-name",
            "sweep-test",
        ],
        &db,
    );
    let script = dir.join("sweep-001.sbatch");
    assert!(out.starts_with(script.to_str().unwrap()), "{out}");
    let text = std::fs::read_to_string(&script).unwrap();
    for line in [
        "#SBATCH --array=0-2%3",
        "#SBATCH --time=00:10:00",
        "#SBATCH --signal=B:TERM@60",
    ] {
        assert!(text.contains(line), "no `{line}` in\n{text}");
    }
    let m = sweep::slurm::Manifest::read(&dir.join("manifest-001.json")).unwrap();
    assert_eq!(m.tasks.len(), 3);
    let chain = &m.tasks[0].jobs;
    assert_eq!(
        chain.len(),
        3,
        "the chain is the first task, all its steps in order"
    );
    assert!(chain[0].prev.is_none() && chain[1..].iter().all(|j| j.prev.is_some()));
    assert!(m.tasks[1..].iter().all(|t| t.jobs.len() == 2));

    // Submit, and cancel the chain's task once its second step has a checkpoint.
    let job = sbatch(&script);
    let (step0, step1) = (&chain[0].key, &chain[1].key);
    wait_for(
        "the chain's first result and its second step's checkpoint",
        Duration::from_secs(90),
        &dir,
        || {
            sweep::slurm::result_path(&dir, step0).exists()
                && sweep::slurm::checkpoint_path(&dir, step1).exists()
        },
    );
    ok({
        let mut c = Command::new("scancel");
        c.arg(format!("{}_0", job.0));
        c
    });
    wait_gone(&job, Duration::from_secs(120), &dir);
    let chain_missing: Vec<&str> = chain
        .iter()
        .map(|j| j.key.as_str())
        .filter(|k| !sweep::slurm::result_path(&dir, k).exists())
        .collect();
    assert!(
        !chain_missing.is_empty() && chain_missing[0] == step1.as_str(),
        "the cancelled task stopped in its second step\nlogs:\n{}",
        logs(&dir)
    );
    assert!(sweep::slurm::checkpoint_path(&dir, step1).exists());

    // Ingest what is there; status names the missing steps.
    let out = sweep_ok(&["ingest", dir_s], &db);
    assert!(
        out.contains(&format!("{} results added", 7 - chain_missing.len())),
        "{out}"
    );
    let out = sweep_ok(&["status", "--slurm", dir_s, "--missing"], &db);
    assert!(out.contains("7 jobs exported"), "{out}");
    assert!(
        out.contains(&format!(
            "missing   {:>6}  (1 with a checkpoint",
            chain_missing.len()
        )),
        "{out}"
    );

    // Resubmit only the missing steps: one task, resuming at the checkpoint.
    let out = sweep_ok(
        &[
            "export",
            "--slurm",
            dir_s,
            "--missing",
            "--time",
            "00:10:00",
            "--signal-lead",
            "60",
        ],
        &db,
    );
    assert!(out.contains("sweep-002.sbatch"), "{out}");
    let m2 = sweep::slurm::Manifest::read(&dir.join("manifest-002.json")).unwrap();
    assert_eq!(m2.tasks.len(), 1);
    let keys: Vec<&str> = m2.keys().collect();
    assert_eq!(keys, chain_missing);
    assert!(
        m2.tasks[0].jobs[0].prev_state.is_some(),
        "starts from the ingested step's state"
    );
    let job2 = sbatch(&dir.join("sweep-002.sbatch"));
    wait_gone(&job2, Duration::from_secs(120), &dir);
    let resumed = sweep::slurm::results::read_result(&dir, step1).unwrap();
    assert_eq!(resumed.provenance.manifest, "manifest-002");
    assert_eq!(
        resumed.provenance.slurm_job_id.as_deref(),
        Some(job2.0.as_str())
    );
    assert!(
        resumed.provenance.resumed_from.is_some_and(|t| t > 0.0),
        "the resubmitted step resumed from its checkpoint: {:?}",
        resumed.provenance
    );

    // Ingest is idempotent; nothing is missing any more.
    let out = sweep_ok(&["ingest", dir_s], &db);
    assert!(
        out.contains(&format!("{} results added", chain_missing.len())),
        "{out}"
    );
    let out = sweep_ok(&["ingest", dir_s], &db);
    assert!(
        out.contains("0 results added, 7 already in the database"),
        "{out}"
    );
    let out = sweep_ok(&["status", "--slurm", dir_s], &db);
    assert!(
        out.contains("ingested       7") && out.contains("missing        0"),
        "{out}"
    );
    let out = sweep_ok(&["export", "--slurm", dir_s, "--missing"], &db);
    assert!(out.contains("nothing to export"), "{out}");
    let slurm_s = t0.elapsed();

    // The same sweep run locally gives the same database, bit for bit.
    let local = tempfile::tempdir().unwrap();
    let local_db = planned(local.path());
    sweep_ok(&["run", "--jobs", "2", "-q"], &local_db);
    let (a, b) = (snapshot(&db), snapshot(&local_db));
    assert_eq!(a.len(), 7);
    assert!(a.iter().all(|r| r.1.starts_with("done") && !r.3.is_empty()));
    assert_same(&a, &b);
    eprintln!(
        "slurm part {:.1} s, whole test {:.1} s",
        slurm_s.as_secs_f64(),
        t0.elapsed().as_secs_f64()
    );
}

/// `scontrol`, bounded.
fn scontrol(args: &[&str]) -> String {
    let mut c = Command::new("scontrol");
    c.args(args);
    ok(c)
}

fn node_name() -> String {
    let mut c = Command::new("sinfo");
    c.args(["-h", "-N", "-o", "%N"]);
    ok(c).lines().next().unwrap().trim().to_string()
}

/// Resumes the node on drop, so a failing test leaves the cluster usable.
struct Drained(String);
impl Drop for Drained {
    fn drop(&mut self) {
        let _ = Command::new("scontrol")
            .args(["update", &format!("nodename={}", self.0), "state=resume"])
            .output();
    }
}

/// The keys of the newest manifest in `dir`, sorted.
fn newest_manifest_keys(dir: &Path) -> Vec<String> {
    let newest = sweep::slurm::manifests_in(dir).unwrap().pop().unwrap();
    let m = sweep::slurm::Manifest::read(&newest).unwrap();
    let mut keys: Vec<String> = m.keys().map(str::to_string).collect();
    keys.sort();
    keys
}

/// A drained node under a submitted array, then the array requeued after it ran, so that every
/// task runs twice: while drained nothing runs and `export --missing` exports every job again;
/// after the node is back and the requeued tasks ran again (skipping the jobs with a result),
/// `ingest` takes each job's result exactly once and nothing is left to export.
#[test]
fn a_drained_node_and_a_requeued_array_give_each_result_exactly_once() {
    let Some(_cluster) = claim_cluster("a_drained_node_and_a_requeued_array") else {
        return;
    };
    let t0 = Instant::now();
    let tmp = tempfile::tempdir().unwrap();
    let db = tmp.path().join("sweep.db");
    let mut c = sweep();
    c.arg("plan").arg("--db").arg(&db);
    for (i, text) in crate::files::sweep_texts().iter().enumerate() {
        let p = tmp.path().join(format!("tiny-{i}.toml"));
        std::fs::write(&p, text).unwrap();
        c.arg(p);
    }
    ok(c);
    let dir = tmp.path().join("slurm");
    let dir_s = dir.to_str().unwrap();
    let exported = |out: &str| {
        assert!(out.contains("sbatch"), "{out}");
    };
    exported(&sweep_ok(
        &[
            "export",
            "--slurm",
            dir_s,
            "--time",
            "00:05:00",
            "--signal-lead",
            "10",
        ],
        &db,
    ));
    let all = newest_manifest_keys(&dir);

    // Drained before the tasks start: they wait, nothing runs.
    let node = node_name();
    scontrol(&[
        "update",
        &format!("nodename={node}"),
        "state=drain",
        "reason=sweep-test",
    ]);
    let drained = Drained(node.clone());
    let job = sbatch(&dir.join("sweep-001.sbatch"));
    std::thread::sleep(Duration::from_secs(2));
    assert!(
        !dir.join(sweep::slurm::RESULTS).exists()
            || std::fs::read_dir(dir.join(sweep::slurm::RESULTS))
                .unwrap()
                .count()
                == 0,
        "nothing ran on a drained node\nlogs:\n{}",
        logs(&dir)
    );
    let out = sweep_ok(&["ingest", dir_s], &db);
    assert!(out.contains("0 results added"), "{out}");
    // Everything is still missing; `--missing` exports it all again (into manifest-002).
    sweep_ok(&["export", "--slurm", dir_s, "--missing"], &db);
    assert_eq!(newest_manifest_keys(&dir), all);

    // The node back: the first array runs.
    drop(drained);
    wait_gone(&job, Duration::from_secs(120), &dir);
    let results = || {
        std::fs::read_dir(dir.join(sweep::slurm::RESULTS))
            .map(|rd| {
                rd.flatten()
                    .filter(|e| e.path().extension().is_some_and(|x| x == "json"))
                    .count()
            })
            .unwrap_or(0)
    };
    assert_eq!(results(), all.len(), "logs:\n{}", logs(&dir));
    let first: Vec<_> = all
        .iter()
        .map(|k| std::fs::read(sweep::slurm::result_path(&dir, k)).unwrap())
        .collect();

    // Requeued after it ran: every task runs a second time, and finds its results.
    scontrol(&["requeue", &job.0]);
    // Slurm holds a requeued job back (reason `BeginTime`, about two minutes): start it now.
    std::thread::sleep(Duration::from_millis(500));
    let _ = Command::new("scontrol")
        .args(["update", &format!("jobid={}", job.0), "StartTime=now"])
        .output();
    wait_gone(&job, Duration::from_secs(120), &dir);
    let again: Vec<_> = all
        .iter()
        .map(|k| std::fs::read(sweep::slurm::result_path(&dir, k)).unwrap())
        .collect();
    assert_eq!(
        first, again,
        "the second run skipped the jobs with a result"
    );
    // Each task's log (appended to) has its second run: nothing done, its jobs already done.
    let second_runs = std::fs::read_dir(dir.join(sweep::slurm::LOGS))
        .unwrap()
        .flatten()
        .filter(|e| {
            std::fs::read_to_string(e.path())
                .unwrap_or_default()
                .lines()
                .any(|l| {
                    l.contains(": 0 done, ")
                        && l.contains(" already done")
                        && !l.contains(", 0 already done")
                })
        })
        .count();
    let tasks = sweep::slurm::Manifest::read(&dir.join("manifest-001.json"))
        .unwrap()
        .tasks
        .len();
    assert_eq!(
        second_runs,
        tasks,
        "every requeued task ran again and skipped:\n{}",
        logs(&dir)
    );

    // Each result once: the ingest adds them all, a second adds none, nothing is missing.
    ingest_twice(dir_s, &db, all.len(), 0);
    nothing_missing(dir_s, &db, all.len());
    eprintln!("drain and requeue: {:.1} s", t0.elapsed().as_secs_f64());
}

/// Plans the tiny sweeps of `files.rs` and `tests/data/slurm_chain.toml` (a 3-step chain of
/// 1-3 s steps) into `dir/sweep.db`.
fn planned_with_chain(dir: &Path) -> PathBuf {
    let db = dir.join("sweep.db");
    let mut c = sweep();
    c.arg("plan")
        .arg("--db")
        .arg(&db)
        .arg(data("slurm_chain.toml"));
    for (i, text) in crate::files::sweep_texts().iter().enumerate() {
        let p = dir.join(format!("tiny-{i}.toml"));
        std::fs::write(&p, text).unwrap();
        c.arg(p);
    }
    ok(c);
    db
}

/// Ingests `dir_s` twice: the first adds `added` results beside `already` ones, the second adds
/// none (each result is ingested once).
fn ingest_twice(dir_s: &str, db: &Path, added: usize, already: usize) {
    let out = sweep_ok(&["ingest", dir_s], db);
    assert!(
        out.contains(&format!("{added} results added, {already} already")),
        "{out}"
    );
    let out = sweep_ok(&["ingest", dir_s], db);
    assert!(
        out.contains(&format!("0 results added, {} already", added + already)),
        "{out}"
    );
}

/// Nothing is left to export, the database is consistent and holds `results` results.
fn nothing_missing(dir_s: &str, db: &Path, results: usize) {
    let out = sweep_ok(&["export", "--slurm", dir_s, "--missing"], db);
    assert!(out.contains("nothing to export"), "{out}");
    let d = sweep::db::Db::open(db).unwrap();
    crate::files::assert_consistent(&d);
    let n: i64 = d
        .conn()
        .query_row("SELECT count(*) FROM results", [], |r| r.get(0))
        .unwrap();
    assert_eq!(n as usize, results);
}

/// The keys of the results in `dir`, sorted.
fn result_keys(dir: &Path) -> Vec<String> {
    let mut keys: Vec<String> = std::fs::read_dir(dir.join(sweep::slurm::RESULTS))
        .map(|rd| {
            rd.flatten()
                .filter_map(|e| {
                    let name = e.file_name().to_string_lossy().to_string();
                    name.strip_suffix(".json").map(str::to_string)
                })
                .collect()
        })
        .unwrap_or_default();
    keys.sort();
    keys
}

/// The pid of the worker running task `task` of the manifest `manifest` (the batch script
/// `exec`s it), found by its command line.
fn worker_pid(manifest: &Path, task: usize) -> Option<u32> {
    let want = manifest.to_str().unwrap();
    std::fs::read_dir("/proc").ok()?.flatten().find_map(|e| {
        let pid: u32 = e.file_name().to_str()?.parse().ok()?;
        let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
        let args: Vec<&[u8]> = cmd.split(|b| *b == 0).collect();
        let at = args.iter().position(|a| *a == b"worker")?;
        let rest = &args[at..];
        (rest.len() >= 5
            && rest[1] == b"--manifest"
            && rest[2] == want.as_bytes()
            && rest[3] == b"--task"
            && rest[4] == task.to_string().as_bytes())
        .then_some(pid)
    })
}

/// `JobState` of one array task, as `scontrol show job` gives it (kept for `MinJobAge` after it
/// ended).
fn task_state(job: &Submitted, task: usize) -> String {
    let out = scontrol(&["show", "job", &format!("{}_{task}", job.0)]);
    out.split_whitespace()
        .find_map(|w| w.strip_prefix("JobState="))
        .unwrap_or_else(|| panic!("no JobState in `scontrol show job`:\n{out}"))
        .to_string()
}

/// An array task killed by its time limit (Slurm's TIMEOUT) in the middle of a chain's second
/// step, the other tasks completing: `ingest` takes each finished job's result once, `export
/// --missing` exports exactly the timed-out task's unfinished steps (from the first step's
/// ingested state), and the resubmitted array completes them from the checkpoint.
///
/// Slurm's time limits are whole minutes, so the task has to run for one: once the second step
/// has a checkpoint its worker is paused (SIGSTOP) and the task's limit lowered to one minute;
/// at the limit Slurm sends it SIGCONT and SIGTERM, and SIGKILL `KillWait` later. The array is
/// submitted from a copy of the script without its warning signal (`#SBATCH --signal=B:TERM@60`:
/// Slurm sends a warning with a SIGCONT, and the worker would stop cleanly before the limit, the
/// cancelled case), and the worker is paused again should anything continue it while the task
/// runs: the task gets no warning, as one does whose lead is too short for its job.
#[test]
fn a_task_past_its_time_limit_is_exported_again_and_completed_each_result_once() {
    let Some(_cluster) = claim_cluster("a_task_past_its_time_limit") else {
        return;
    };
    let t0 = Instant::now();
    let tmp = tempfile::tempdir().unwrap();
    let db = planned_with_chain(tmp.path());
    let dir = tmp.path().join("slurm");
    let dir_s = dir.to_str().unwrap();
    sweep_ok(
        &[
            "export",
            "--slurm",
            dir_s,
            "--time",
            "00:10:00",
            "--signal-lead",
            "60",
            "--checkpoint-every",
            "0.05",
            "--job-name",
            "sweep-test",
        ],
        &db,
    );
    let manifest = dir.join("manifest-001.json");
    let m = sweep::slurm::Manifest::read(&manifest).unwrap();
    let all: Vec<String> = {
        let mut k: Vec<String> = m.keys().map(str::to_string).collect();
        k.sort();
        k
    };
    let (task, chain) = m
        .tasks
        .iter()
        .find(|t| t.jobs.len() == 3)
        .map(|t| (t.task, t.jobs.clone()))
        .expect("the 3-step chain is one task");
    let script = std::fs::read_to_string(dir.join("sweep-001.sbatch")).unwrap();
    let unwarned: String = script
        .lines()
        .filter(|l| !l.starts_with("#SBATCH --signal="))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_eq!(unwarned.lines().count() + 1, script.lines().count());
    std::fs::write(dir.join("unwarned.sbatch"), unwarned).unwrap();
    let job = sbatch(&dir.join("unwarned.sbatch"));

    // The chain's task paused in its second step, its limit lowered to one minute.
    wait_for(
        "the chain's first result and its second step's checkpoint",
        Duration::from_secs(120),
        &dir,
        || {
            sweep::slurm::result_path(&dir, &chain[0].key).exists()
                && sweep::slurm::checkpoint_path(&dir, &chain[1].key).exists()
        },
    );
    let pid = worker_pid(&manifest, task).expect("the chain's worker is running");
    let pause = || {
        let _ = Command::new("kill")
            .args(["-STOP", &pid.to_string()])
            .output();
    };
    pause();
    scontrol(&["update", &format!("JobId={}_{task}", job.0), "TimeLimit=1"]);
    assert!(
        !sweep::slurm::result_path(&dir, &chain[1].key).exists(),
        "paused before its second step ended"
    );
    // Paused until Slurm ends the task at its limit (it is then no longer RUNNING).
    wait_for("the time limit", Duration::from_secs(240), &dir, || {
        let running = task_state(&job, task) == "RUNNING";
        if running {
            pause();
            std::thread::sleep(Duration::from_millis(300));
        }
        !running
    });
    wait_gone(&job, Duration::from_secs(120), &dir);
    let limit_s = t0.elapsed();
    assert_eq!(task_state(&job, task), "TIMEOUT", "logs:\n{}", logs(&dir));
    for t in m.tasks.iter().filter(|t| t.task != task) {
        assert_eq!(task_state(&job, t.task), "COMPLETED", "task {}", t.task);
    }
    let finished = result_keys(&dir);
    let unfinished: Vec<String> = chain[1..].iter().map(|j| j.key.clone()).collect();
    let mut expected: Vec<String> = all
        .iter()
        .filter(|k| !unfinished.contains(k))
        .cloned()
        .collect();
    expected.sort();
    assert_eq!(
        finished, expected,
        "every job but the timed-out steps has its result"
    );

    // Each finished result once; `--missing` exports exactly the timed-out steps.
    ingest_twice(dir_s, &db, finished.len(), 0);
    sweep_ok(
        &[
            "export",
            "--slurm",
            dir_s,
            "--missing",
            "--time",
            "00:10:00",
            "--signal-lead",
            "60",
        ],
        &db,
    );
    let m2 = sweep::slurm::Manifest::read(&dir.join("manifest-002.json")).unwrap();
    let keys: Vec<&str> = m2.keys().collect();
    assert_eq!(keys, unfinished, "exactly the timed-out steps, in order");
    assert!(
        m2.tasks[0].jobs[0].prev_state.is_some(),
        "from the ingested first step's state"
    );

    // Resubmitted: the second step resumes from its checkpoint, and the chain completes.
    let job2 = sbatch(&dir.join("sweep-002.sbatch"));
    wait_gone(&job2, Duration::from_secs(180), &dir);
    assert_eq!(task_state(&job2, 0), "COMPLETED", "logs:\n{}", logs(&dir));
    let resumed = sweep::slurm::results::read_result(&dir, &chain[1].key).unwrap();
    assert!(
        resumed.provenance.resumed_from.is_some_and(|t| t > 0.0),
        "the timed-out step resumed from its checkpoint: {:?}",
        resumed.provenance
    );
    let out = sweep_ok(&["ingest", dir_s], &db);
    assert!(
        out.contains(&format!(
            "{} results added, {} already",
            unfinished.len(),
            finished.len()
        )),
        "{out}"
    );
    let out = sweep_ok(&["export", "--slurm", dir_s, "--missing"], &db);
    assert!(out.contains("nothing to export"), "{out}");
    let d = sweep::db::Db::open(&db).unwrap();
    crate::files::assert_consistent(&d);
    let n: i64 = d
        .conn()
        .query_row(
            "SELECT count(*) FROM results r JOIN jobs j ON j.id = r.job_id AND j.status = 'done'",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(n as usize, all.len(), "each job's result once");
    eprintln!(
        "timeout: {:.1} s to the time limit's end, {:.1} s in all",
        limit_s.as_secs_f64(),
        t0.elapsed().as_secs_f64()
    );
}

/// The node drained while a task runs (the chain's, in its second step; one task at a time):
/// the running task finishes, the pending ones wait and `ingest` takes exactly the finished
/// results; once the node is back every task runs, and each result is ingested once. The node
/// is resumed however the test ends (`Drained`).
#[test]
fn a_node_drained_while_a_task_runs_finishes_it_holds_the_rest_and_loses_nothing() {
    let Some(_cluster) = claim_cluster("a_node_drained_while_a_task_runs") else {
        return;
    };
    let t0 = Instant::now();
    let tmp = tempfile::tempdir().unwrap();
    let db = planned_with_chain(tmp.path());
    let dir = tmp.path().join("slurm");
    let dir_s = dir.to_str().unwrap();
    sweep_ok(
        &[
            "export",
            "--slurm",
            dir_s,
            "--time",
            "00:05:00",
            "--signal-lead",
            "10",
            "--checkpoint-every",
            "0.05",
            "--max-running",
            "1",
            "--job-name",
            "sweep-test",
        ],
        &db,
    );
    let m = sweep::slurm::Manifest::read(&dir.join("manifest-001.json")).unwrap();
    let all = newest_manifest_keys(&dir);
    let chain_task = m.tasks.iter().find(|t| t.jobs.len() == 3).unwrap();
    assert_eq!(chain_task.task, 0, "the chain's task runs first");
    let chain: Vec<String> = chain_task.jobs.iter().map(|j| j.key.clone()).collect();
    let job = sbatch(&dir.join("sweep-001.sbatch"));

    // Drained in the chain's second step.
    wait_for(
        "the chain's second step's checkpoint",
        Duration::from_secs(120),
        &dir,
        || sweep::slurm::checkpoint_path(&dir, &chain[1]).exists(),
    );
    let node = node_name();
    scontrol(&[
        "update",
        &format!("nodename={node}"),
        "state=drain",
        "reason=sweep-test",
    ]);
    let drained = Drained(node.clone());
    assert!(
        !sweep::slurm::result_path(&dir, &chain[2]).exists(),
        "drained while the chain's task was still running"
    );
    let state = {
        let mut c = Command::new("sinfo");
        c.args(["-h", "-N", "-o", "%T", "-n", &node]);
        ok(c)
    };
    assert!(
        state.trim().starts_with("draining"),
        "a node drained under a running task is `draining`: {state}"
    );

    // The running task finishes; the node is then drained and nothing else starts.
    wait_for(
        "the chain's task to finish on the draining node",
        Duration::from_secs(120),
        &dir,
        || {
            chain
                .iter()
                .all(|k| sweep::slurm::result_path(&dir, k).exists())
        },
    );
    wait_for(
        "the node to be drained",
        Duration::from_secs(60),
        &dir,
        || {
            let mut c = Command::new("sinfo");
            c.args(["-h", "-N", "-o", "%T", "-n", &node]);
            ok(c).trim() == "drained"
        },
    );
    std::thread::sleep(Duration::from_secs(3));
    let mut chain_sorted = chain.clone();
    chain_sorted.sort();
    assert_eq!(
        result_keys(&dir),
        chain_sorted,
        "only the running task's jobs ran\nlogs:\n{}",
        logs(&dir)
    );
    let pending = {
        let mut c = Command::new("squeue");
        c.args(["-h", "-r", "-j", &job.0, "-o", "%T"]);
        ok(c)
    };
    assert!(
        pending.lines().count() == m.tasks.len() - 1
            && pending.lines().all(|l| l.trim() == "PENDING"),
        "the other tasks wait: {pending}"
    );
    let out = sweep_ok(&["ingest", dir_s], &db);
    assert!(
        out.contains(&format!("{} results added, 0 already", chain.len())),
        "{out}"
    );
    let out = sweep_ok(&["status", "--slurm", dir_s], &db);
    assert!(
        out.contains(&format!("missing   {:>6}", all.len() - chain.len())),
        "{out}"
    );

    // The node back: the rest runs; each result is ingested once.
    drop(drained);
    wait_gone(&job, Duration::from_secs(180), &dir);
    assert_eq!(result_keys(&dir), all, "logs:\n{}", logs(&dir));
    ingest_twice(dir_s, &db, all.len() - chain.len(), chain.len());
    nothing_missing(dir_s, &db, all.len());
    eprintln!("drain while running: {:.1} s", t0.elapsed().as_secs_f64());
}
