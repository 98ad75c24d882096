//! `sweep refine` end to end with a test double for the engine (`Threshold`: a gas that
//! convects exactly above a known R_c, undecided in a known band around it unless continued):
//! convergence to the tolerance, the undecided path, the unbracketed error, bad input that
//! writes nothing, resume after an interrupted round, the migration, the export; and one real
//! refinement with short runs.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Duration;

use serde_json::json;
use sweep::config::RunConfig;
use sweep::db::{Db, Finished, ResultFields};
use sweep::orchestrate::{
    EngineRunner, Hooks, JobOutcome, JobStart, LogMonitor, RunOptions, Runner,
};
use sweep::refine::{self, drive, Refinement, Status};

use crate::{sweep, SMALL_VIBRATED_SCENE};

/// A gas that convects (one roll, Phi = -5 +- 0.1) for R >= `r_c` and is still (Phi ~ 0)
/// below; a fresh run within `band` of R_c (in ln R) is undecided (one roll at 3 errors) at
/// `run.t_end`, and decided by a continuation or by running on (`observe.until_decided` with
/// `observe.t_max` beyond `run.t_end`). After `cancel_after` runs it sets `cancel`.
struct Threshold {
    r_c: f64,
    band: f64,
    runs: AtomicUsize,
    /// (R, fresh) of every run, in order.
    log: Mutex<Vec<(f64, bool)>>,
    cancel_after: Option<(usize, &'static AtomicBool)>,
    /// Only this seed is undecided near R_c (None: every seed).
    undecided_seed: Option<u64>,
    /// Seed s has its own threshold, R_c exp(spread (s - 2)).
    spread: f64,
}

impl Threshold {
    fn new(r_c: f64, band: f64) -> Threshold {
        Threshold {
            r_c,
            band,
            runs: AtomicUsize::new(0),
            log: Mutex::new(Vec::new()),
            cancel_after: None,
            undecided_seed: None,
            spread: 0.0,
        }
    }
}

fn big_r(c: &RunConfig) -> f64 {
    let s = &c.scene;
    let nl = sweep::params::layers(s.n() as f64, s.species[0].diameter, s.lx);
    sweep::params::dissipation(s.restitution[0], nl)
}

impl Runner for Threshold {
    fn run(
        &self,
        config: &RunConfig,
        start: JobStart,
        hooks: &mut Hooks<'_>,
    ) -> anyhow::Result<JobOutcome> {
        let r = big_r(config);
        let fresh = matches!(start, JobStart::Fresh);
        let n = self.runs.fetch_add(1, Ordering::SeqCst) + 1;
        self.log.lock().unwrap().push((r, fresh));
        // The run that sets the flag is itself interrupted, as by a signal arriving during it:
        // the driver may not yet have passed the flag on to `hooks.cancel`.
        let mut signalled = false;
        if let Some((after, flag)) = self.cancel_after {
            if n >= after {
                flag.store(true, Ordering::SeqCst);
                signalled = true;
            }
        }
        std::thread::sleep(Duration::from_millis(5));
        let cancelled = signalled || hooks.cancel.load(Ordering::SeqCst);
        if cancelled && !matches!(start, JobStart::Resume(_)) {
            return Ok(JobOutcome::Interrupted {
                time: config.t_end / 2.0,
                checkpoint: vec![1, 2, 3],
            });
        }
        // Tiny deterministic noise from the seed and R.
        let wobble = ((r.to_bits() ^ config.seed.wrapping_mul(0x9e37_79b9)) % 1000) as f64 / 1e4;
        let r_c = self.r_c * (self.spread * (config.seed as f64 - 2.0)).exp();
        let near = (r / r_c).ln().abs() < self.band;
        let this_seed = self.undecided_seed.is_none_or(|s| s == config.seed);
        let runs_on = config.observe.as_ref().is_some_and(|o| {
            o.until_decided.is_some() && o.t_max.is_some_and(|t| t > config.t_end)
        });
        let (phi, rolls) = if fresh && near && this_seed && !runs_on {
            (0.3, 1)
        } else if r >= r_c {
            (-5.0 - wobble, 1)
        } else {
            (0.02 + wobble, 0)
        };
        let summary = json!({
            "phi": phi, "phi_err": 0.1, "phi_abs": phi.abs(), "rolls": rolls,
            "energy": {"kinetic": 1.0}, "collisions": 10, "events": 12, "wall_s": 0.5,
        });
        let sub: Vec<_> = (0..6)
            .map(|i| json!({"t_start": i as f64, "t_end": i as f64 + 1.0, "samples": 10, "phi": phi}))
            .collect();
        let result = ResultFields {
            phi: Some(phi),
            phi_err: Some(0.1),
            phi_abs: Some(phi.abs()),
            rolls: Some(rolls),
            kinetic: Some(1.0),
            collisions: Some(10),
            events: Some(12),
            wall_s: Some(0.5),
            summary_json: summary.to_string(),
            phi_series_json: Some(json!(sub).to_string()),
            ..ResultFields::default()
        };
        Ok(JobOutcome::Finished(Box::new(Finished {
            result,
            final_state: r.to_le_bytes().to_vec(),
            final_time: config.t_end,
        })))
    }
}

const BASE: &str = r#"
gravity = 1.0

[box]
lx = 40.0
lz = 40.0

[base]
amplitude = 0.5
omega = 30.0

[[species]]
count = 400

[restitution]
r11 = 0.9

[run]
t_end = 10.0
epoch = 0.5

[observe]
window = [2.0, 10.0]
grid = [6, 6]
circulation = true
rolls = true
"#;

fn write(dir: &Path, name: &str, refine: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, format!("{BASE}\n[refine]\n{refine}")).unwrap();
    p
}

fn opts(jobs: usize) -> RunOptions {
    RunOptions {
        jobs,
        lease: Duration::from_secs(5),
        heartbeat: Duration::from_millis(50),
        ..RunOptions::default()
    }
}

fn run_refine(db: &Path, r: &Refinement, runner: &dyn Runner, jobs: usize) -> refine::DriveReport {
    let mut db = if db.exists() {
        Db::open(db).unwrap()
    } else {
        Db::create(db).unwrap()
    };
    let cancel = AtomicBool::new(false);
    drive(&mut db, r, runner, &opts(jobs), &cancel, &LogMonitor, false).unwrap()
}

fn count(db: &Path, sql: &str) -> i64 {
    Db::open(db)
        .unwrap()
        .conn()
        .query_row(sql, [], |r| r.get(0))
        .unwrap()
}

const ONSET: &str = r#"
name = "onset"
parameter = "R"
bracket = [1.0, 100.0]
log = true
transition = "onset"
tolerance = 0.1
max_jobs = 30
"#;

#[test]
fn onset_converges_to_the_tolerance_around_a_known_threshold() {
    let dir = tempfile::tempdir().unwrap();
    let r = refine::refine_file(&write(dir.path(), "onset.toml", ONSET)).unwrap();
    let toy = Threshold::new(13.7, 0.0);
    let rep = run_refine(&dir.path().join("r.db"), &r, &toy, 2);
    let b = &rep.boundaries[0];
    let a = &b.assessment;
    assert_eq!(a.status, Status::Located, "{a:?}");
    // The realised R of a probe equals the requested one (R moves r at fixed N), so the
    // bracket holds the exact threshold.
    assert!(a.lo < 13.7 && 13.7 <= a.hi, "{a:?}");
    assert!(a.hi - a.lo <= 0.1 * (a.hi + a.lo) / 2.0, "{a:?}");
    assert_eq!(a.lo_class, Some(refine::Class::Still));
    assert_eq!(a.hi_class, Some(refine::Class::Convecting));
    // Trisection: 2 ends, then 2 per round; every job ran once.
    assert_eq!(b.jobs % 2, 0);
    assert_eq!(toy.runs.load(Ordering::SeqCst), b.jobs);
    assert_eq!(
        count(&dir.path().join("r.db"), "SELECT count(*) FROM jobs"),
        b.jobs as i64
    );
    assert_eq!(
        count(&dir.path().join("r.db"), "SELECT max(attempts) FROM jobs"),
        1
    );
    // Running it again plans and runs nothing.
    let toy2 = Threshold::new(13.7, 0.0);
    let again = run_refine(&dir.path().join("r.db"), &r, &toy2, 2);
    assert_eq!(toy2.runs.load(Ordering::SeqCst), 0);
    assert_eq!(again.boundaries[0].assessment, *a);
}

#[test]
fn the_result_does_not_depend_on_the_number_of_workers() {
    let dir = tempfile::tempdir().unwrap();
    let r = refine::refine_file(&write(dir.path(), "onset.toml", ONSET)).unwrap();
    let one = run_refine(
        &dir.path().join("one.db"),
        &r,
        &Threshold::new(13.7, 0.0),
        1,
    );
    let two = run_refine(
        &dir.path().join("two.db"),
        &r,
        &Threshold::new(13.7, 0.0),
        2,
    );
    assert_eq!(one.boundaries[0].assessment, two.boundaries[0].assessment);
}

#[test]
fn undecided_probes_are_continued_from_their_own_final_state() {
    let dir = tempfile::tempdir().unwrap();
    let text = ONSET.replace(
        "max_jobs = 30",
        "max_jobs = 40\nt_max = 20.0\nundecided = \"continue\"",
    );
    let r = refine::refine_file(&write(dir.path(), "onset.toml", &text)).unwrap();
    // Fresh runs within 30 % of R_c are undecided.
    let toy = Threshold::new(13.7, 0.3);
    let db = dir.path().join("r.db");
    let rep = run_refine(&db, &r, &toy, 2);
    let a = &rep.boundaries[0].assessment;
    assert_eq!(a.status, Status::Located, "{a:?}");
    assert!(a.lo < 13.7 && 13.7 <= a.hi, "{a:?}");
    // Continuations: chain steps that start from their own point's final state.
    let continued = count(
        &db,
        "SELECT count(*) FROM boundary_probes p JOIN jobs j ON j.id = p.job_id
         WHERE p.segment = 1 AND j.prev_job_id IS NOT NULL",
    );
    assert!(continued > 0);
    let fresh_near = toy
        .log
        .lock()
        .unwrap()
        .iter()
        .filter(|(r, fresh)| *fresh && (r / 13.7).ln().abs() < 0.3)
        .count() as i64;
    assert_eq!(
        continued, fresh_near,
        "every undecided probe continued once"
    );
    assert_eq!(
        count(&db, "SELECT count(*) FROM jobs WHERE status != 'done'"),
        0
    );
}

#[test]
fn undecided_probes_run_on_in_their_own_job_by_default() {
    let dir = tempfile::tempdir().unwrap();
    let text = ONSET.replace("max_jobs = 30", "max_jobs = 40\nt_max = 20.0");
    let r = refine::refine_file(&write(dir.path(), "onset.toml", &text)).unwrap();
    assert_eq!(r.run_on, Some(20.0));
    assert_eq!(r.boundaries[0].search.max_segments, 1);
    // Fresh runs within 30 % of R_c are undecided at run.t_end, decided by running on.
    let toy = Threshold::new(13.7, 0.3);
    let db = dir.path().join("r.db");
    let rep = run_refine(&db, &r, &toy, 2);
    let b = &rep.boundaries[0];
    assert_eq!(b.assessment.status, Status::Located, "{:?}", b.assessment);
    assert!(b.assessment.lo < 13.7 && 13.7 <= b.assessment.hi);
    // One job per point, none a continuation; every probe's run may go on to t_max until its
    // onset class is decided.
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM jobs WHERE prev_job_id IS NOT NULL"
        ),
        0
    );
    assert_eq!(
        count(&db, "SELECT count(DISTINCT value) FROM boundary_probes"),
        b.jobs as i64
    );
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM jobs WHERE json_extract(config_json, '$.observe.until_decided') = 'onset'
             AND json_extract(config_json, '$.observe.t_max') = 20.0"
        ),
        b.jobs as i64
    );
    let near = toy
        .log
        .lock()
        .unwrap()
        .iter()
        .filter(|(r, _)| (r / 13.7).ln().abs() < 0.3)
        .count();
    assert!(near > 0, "no probe came near R_c");
}

#[test]
fn a_base_scene_with_a_stopping_rule_of_its_own_cannot_run_on() {
    let dir = tempfile::tempdir().unwrap();
    let text = ONSET.replace("max_jobs = 30", "max_jobs = 30\nt_max = 20.0");
    let file = dir.path().join("rule.toml");
    std::fs::write(
        &file,
        format!(
            "{}\n[refine]\n{text}",
            BASE.replace(
                "rolls = true",
                "rolls = true\ntarget_phi_err = 0.1\nt_max = 15.0"
            )
        ),
    )
    .unwrap();
    let msg = refine::refine_file(&file).unwrap_err().to_string();
    assert!(msg.contains("`observe.target_phi_err` = 0.1"), "{msg}");
    assert!(msg.contains("refine.undecided = \"continue\""), "{msg}");
    // Without running on, the base scene's own rule stays.
    std::fs::write(
        &file,
        std::fs::read_to_string(&file)
            .unwrap()
            .replace("t_max = 20.0", "t_max = 20.0\nundecided = \"continue\""),
    )
    .unwrap();
    assert_eq!(refine::refine_file(&file).unwrap().run_on, None);
    // Running on needs what the rule reads.
    std::fs::write(
        &file,
        format!(
            "{}\n[refine]\n{text}",
            BASE.replace("rolls = true", "rolls = false")
        ),
    )
    .unwrap();
    let msg = refine::refine_file(&file).unwrap_err().to_string();
    assert!(msg.contains("`observe.rolls` = false"), "{msg}");
}

#[test]
fn an_undecided_point_without_time_or_seeds_left_stops_the_search_without_a_class() {
    let dir = tempfile::tempdir().unwrap();
    let r = refine::refine_file(&write(dir.path(), "onset.toml", ONSET)).unwrap();
    let toy = Threshold::new(13.7, 0.3);
    let rep = run_refine(&dir.path().join("r.db"), &r, &toy, 1);
    let a = &rep.boundaries[0].assessment;
    assert_eq!(a.status, Status::Budget, "{a:?}");
    assert!(a.note.contains("undecided"), "{}", a.note);
    assert!(a.lo < 13.7 && 13.7 <= a.hi);
}

#[test]
fn without_continuations_an_undecided_point_gets_the_next_seed() {
    let dir = tempfile::tempdir().unwrap();
    let text = ONSET.replace("max_jobs = 30", "max_jobs = 30\nseeds = [1, 2]");
    let r = refine::refine_file(&write(dir.path(), "onset.toml", &text)).unwrap();
    assert_eq!(r.boundaries[0].search.max_segments, 1);
    // Only seed 1 is undecided near R_c.
    let mut toy = Threshold::new(13.7, 0.3);
    toy.undecided_seed = Some(1);
    let db = dir.path().join("r.db");
    let rep = run_refine(&db, &r, &toy, 2);
    let a = &rep.boundaries[0].assessment;
    assert_eq!(a.status, Status::Located, "{a:?}");
    assert!(a.lo < 13.7 && 13.7 <= a.hi, "{a:?}");
    let reseeded = count(&db, "SELECT count(*) FROM boundary_probes WHERE seed = 2");
    let undecided = toy
        .log
        .lock()
        .unwrap()
        .iter()
        .filter(|(r, _)| (r / 13.7).ln().abs() < 0.3)
        .count() as i64;
    assert!(reseeded > 0);
    // Every point near R_c ran seed 1 (undecided) and seed 2 (decided).
    assert_eq!(2 * reseeded, undecided);
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM jobs WHERE prev_job_id IS NOT NULL"
        ),
        0
    );
}

#[test]
fn three_votes_locate_the_median_seed_threshold() {
    let dir = tempfile::tempdir().unwrap();
    // Seeds 1, 2, 3 convect from R = 10.15, 13.7 and 18.5.
    let mut toy = Threshold::new(13.7, 0.0);
    toy.spread = 0.3;
    let text = ONSET.replace(
        "max_jobs = 30",
        "max_jobs = 60\nseeds = [1, 2, 3]\nvotes = 3",
    );
    let r = refine::refine_file(&write(dir.path(), "votes.toml", &text)).unwrap();
    let db = dir.path().join("v.db");
    let rep = run_refine(&db, &r, &toy, 2);
    let a = &rep.boundaries[0].assessment;
    assert!(a.lo < 13.7 && 13.7 <= a.hi, "{a:?}");
    // The bracket of majorities is narrower than the spread of the seeds' own thresholds: not a
    // location. The ensemble's band holds the three seeds' thresholds, its interval the median.
    assert_eq!(a.status, Status::WithinBand, "{a:?}");
    let f = a.fit.as_ref().unwrap();
    assert!(f.band_lo < 10.15 && 18.5 < f.band_hi, "{f:?}");
    assert!(f.ci_lo < 13.7 && 13.7 < f.ci_hi, "{f:?}");
    assert_eq!(f.runs, rep.boundaries[0].jobs);
    // Every point ran its three seeds.
    assert_eq!(
        count(&db, "SELECT count(*) FROM (SELECT value FROM boundary_probes GROUP BY value HAVING count(DISTINCT seed) != 3)"),
        0
    );
    // One vote follows seed 1 alone.
    let text = ONSET.replace("max_jobs = 30", "max_jobs = 60\nseeds = [1, 2, 3]");
    let r = refine::refine_file(&write(dir.path(), "one.toml", &text)).unwrap();
    let mut toy = Threshold::new(13.7, 0.0);
    toy.spread = 0.3;
    let rep = run_refine(&dir.path().join("one.db"), &r, &toy, 2);
    let a = &rep.boundaries[0].assessment;
    let seed_1 = 13.7 * (-0.3f64).exp();
    assert!(a.lo < seed_1 && seed_1 <= a.hi, "{a:?}");
}

/// Both ends convecting and no island between them: unbracketed once the two ends and the
/// interior scan (`SCAN_POINTS` values, each with the first `SCAN_SEEDS` seeds, or all seeds
/// when the file has fewer) have run, and nothing more.
#[test]
fn same_class_at_both_ends_is_unbracketed_after_the_ends_and_the_scan() {
    let dir = tempfile::tempdir().unwrap();
    let text = ONSET.replace("bracket = [1.0, 100.0]", "bracket = [20.0, 100.0]");
    let file = write(dir.path(), "unbr.toml", &text);
    let r = refine::refine_file(&file).unwrap();
    let toy = Threshold::new(13.7, 0.0);
    let db = dir.path().join("r.db");
    let rep = run_refine(&db, &r, &toy, 2);
    let b = &rep.boundaries[0];
    assert_eq!(b.assessment.status, Status::Unbracketed);
    let seeds = r.boundaries[0]
        .search
        .seeds
        .len()
        .min(sweep::refine::search::SCAN_SEEDS);
    let jobs = 2 + sweep::refine::search::SCAN_POINTS * seeds;
    assert_eq!(toy.runs.load(Ordering::SeqCst), jobs);
    assert_eq!(count(&db, "SELECT count(*) FROM jobs"), jobs as i64);
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM boundaries WHERE status = 'unbracketed'"
        ),
        1
    );
    assert!(b.assessment.note.contains("both ends are convecting"));
}

#[test]
fn bad_refine_files_name_the_key_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let cases: &[(&str, &str, &str)] = &[
        // (what replaces what in ONSET, the expected message)
        (
            "parameter = \"R\"",
            "parameter = \"N\"",
            "`refine.parameter` = \"N\": allowed: R, F_r, K, chi, r, g",
        ),
        (
            "bracket = [1.0, 100.0]",
            "bracket = [100.0, 1.0]",
            "`refine.bracket` = [100.0, 1.0]: allowed: [lo, hi]",
        ),
        (
            "bracket = [1.0, 100.0]",
            "bracket = [0.0, 100.0]",
            "with `log = true` both ends must be > 0",
        ),
        (
            "tolerance = 0.1",
            "tolerance = 1e-8",
            "to this width takes at least",
        ),
        (
            "parameter = \"R\"",
            "parameter = \"K\"\nacross = { N = [300] }",
            "`refine.across.N`",
        ),
        (
            "bracket = [1.0, 100.0]",
            "bracket = [1.0, 1000.0]",
            "`refine.bracket`",
        ),
        (
            "name = \"onset\"",
            "name = \"onset\"\nacross = { Fr = [1.0] }",
            "`refine.across.Fr`",
        ),
        (
            "max_jobs = 30",
            "max_jobs = 30\nt_max = 5.0",
            "`refine.t_max` = 5: allowed: >= run.t_end = 10",
        ),
        (
            "max_jobs = 30",
            "max_jobs = 30\nundecided = \"wait\"",
            "unknown variant `wait`, expected `run-on` or `continue`",
        ),
        (
            "max_jobs = 30",
            "max_jobs = 30\nseeds = [1, 2]\nvotes = 3",
            "`refine.votes` = 3: allowed: 1 to the number of seeds (2 in `refine.seeds`)",
        ),
        (
            "transition = \"onset\"",
            "transition = \"two-rolls\"\nseeds = [1, 2, 3]\nvotes = 3",
            "votes need `transition = \"onset\"`",
        ),
        (
            "max_jobs = 30",
            "max_jobs = 12\nseeds = [1, 2, 3]\nvotes = 3",
            "to this width takes at least",
        ),
        (
            "max_jobs = 30",
            "max_jobs = 30\nparallel = 4294967296",
            "`refine.parallel` = 4294967296: allowed: 1 to 4096",
        ),
        (
            "max_jobs = 30",
            "max_jobs = 100000000",
            "`refine.max_jobs` = 100000000: allowed: at most 100000",
        ),
        (
            "max_jobs = 30",
            "max_jobs = 30\nmin_amplitude = 0.0",
            "`refine.min_amplitude` = 0: allowed: 0 < min_amplitude < 1",
        ),
        (
            "max_jobs = 30",
            "max_jobs = 30\nmin_amplitude = 1.5",
            "`refine.min_amplitude` = 1.5: allowed: 0 < min_amplitude < 1",
        ),
        (
            "transition = \"onset\"",
            "transition = \"two-rolls\"\nmin_amplitude = 0.04",
            "`refine.min_amplitude` = 0.04: the strength criterion is for `transition = \"onset\"`",
        ),
    ];
    for (from, to, expected) in cases {
        let text = ONSET.replace(from, to);
        assert_ne!(text, ONSET, "{from}");
        let file = write(dir.path(), "bad.toml", &text);
        let db = dir.path().join("bad.db");
        let out = sweep()
            .args([
                "refine",
                file.to_str().unwrap(),
                "--db",
                db.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{to}: {err}");
        assert!(
            err.contains(expected),
            "{to}: expected `{expected}` in:\n{err}"
        );
        assert!(err.contains("bad.toml"), "{err}");
        assert!(!db.exists(), "{to}: the database was created");
    }
}

#[test]
fn two_rolls_along_a_forbidden_parameter_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let text = ONSET
        .replace("parameter = \"R\"", "parameter = \"K\"")
        .replace("bracket = [1.0, 100.0]", "bracket = [0.05, 0.2]")
        .replace("transition = \"onset\"", "transition = \"two-rolls\"");
    let e = refine::refine_file(&write(dir.path(), "k.toml", &text)).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("`refine.parameter` = \"K\""), "{msg}");
    assert!(msg.contains("never N or the box"), "{msg}");
    // The onset along K is allowed, without continuations.
    let text = text.replace("transition = \"two-rolls\"", "transition = \"onset\"");
    let r = refine::refine_file(&write(dir.path(), "k.toml", &text)).unwrap();
    assert!(!r.continues);
}

/// A hysteretic toy's run: two rolls (Phi = 0.1) or one (Phi = -5), each +- 0.1 with six
/// steady sub-windows, and its final state (1 or 2, the roll count) for the next chain step.
fn loop_run(two: bool, t_end: f64) -> anyhow::Result<JobOutcome> {
    let (phi, rolls) = if two { (0.1, 2) } else { (-5.0, 1) };
    let summary = json!({"phi": phi, "phi_err": 0.1, "rolls": rolls, "wall_s": 1.0});
    let sub: Vec<_> = (0..6)
        .map(|_| json!({"t_start": 0.0, "t_end": 1.0, "samples": 1, "phi": phi}))
        .collect();
    let result = ResultFields {
        phi: Some(phi),
        phi_err: Some(0.1),
        rolls: Some(rolls),
        wall_s: Some(1.0),
        summary_json: summary.to_string(),
        phi_series_json: Some(json!(sub).to_string()),
        ..ResultFields::default()
    };
    Ok(JobOutcome::Finished(Box::new(Finished {
        result,
        final_state: vec![if two { 2 } else { 1 }],
        final_time: t_end,
    })))
}

#[test]
fn two_rolls_are_located_along_chains_from_both_ends() {
    // A hysteretic toy: from a one-roll state, one roll survives up to R = 60; from a two-roll
    // state, two rolls survive down to R = 40; fresh runs give one roll below 50, two above.
    struct Loop;
    impl Runner for Loop {
        fn run(
            &self,
            config: &RunConfig,
            start: JobStart,
            _hooks: &mut Hooks<'_>,
        ) -> anyhow::Result<JobOutcome> {
            let r = big_r(config);
            let two = match &start {
                JobStart::FromState { state, .. } if state[0] == 2 => r > 40.0,
                JobStart::FromState { .. } => r > 60.0,
                _ => r > 50.0,
            };
            loop_run(two, config.t_end)
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let text = ONSET
        .replace("bracket = [1.0, 100.0]", "bracket = [20.0, 80.0]")
        .replace("transition = \"onset\"", "transition = \"two-rolls\"");
    let r = refine::refine_file(&write(dir.path(), "loop.toml", &text)).unwrap();
    let db = dir.path().join("r.db");
    let rep = run_refine(&db, &r, &Loop, 2);
    let edges: Vec<_> = rep
        .boundaries
        .iter()
        .map(|b| (b.spec.edge, &b.assessment))
        .collect();
    assert_eq!(edges.len(), 2);
    for (edge, a) in edges {
        assert_eq!(a.status, Status::Located, "{edge:?} {a:?}");
        let edge_r = if edge == refine::Edge::FromLo {
            60.0
        } else {
            40.0
        };
        assert!(a.lo < edge_r && edge_r <= a.hi, "{edge:?} {a:?}");
        assert_eq!(a.lo_class, Some(refine::Class::OneRoll));
        assert_eq!(a.hi_class, Some(refine::Class::TwoRolls));
    }
    // The two ends are shared: 2 fresh jobs in all.
    assert_eq!(
        count(&db, "SELECT count(*) FROM jobs WHERE prev_job_id IS NULL"),
        2
    );
}

/// A hysteretic toy whose end states differ by seed: from seed s's one-roll state one roll
/// survives up to R = 60 + d(s), from its two-roll state two rolls down to 40 + d(s), d(s) in
/// {-4, -2, 0, 2, 4}; fresh runs give one roll below 50, two above, except that seed 3's fresh
/// run is two rolls at every R (its one-roll end does not exist).
struct SeededLoop;

impl Runner for SeededLoop {
    fn run(
        &self,
        config: &RunConfig,
        start: JobStart,
        _hooks: &mut Hooks<'_>,
    ) -> anyhow::Result<JobOutcome> {
        let r = big_r(config);
        let d = 2.0 * (config.seed % 5) as f64 - 4.0;
        let two = match &start {
            JobStart::FromState { state, .. } if state[0] == 2 => r > 40.0 + d,
            JobStart::FromState { .. } => r > 60.0 + d,
            _ => r > 50.0 || config.seed == 3,
        };
        loop_run(two, config.t_end)
    }
}

#[test]
fn two_roll_edges_by_ci_chain_every_probe_from_its_own_seeds_end() {
    let dir = tempfile::tempdir().unwrap();
    let seeds: Vec<String> = (1..=60).map(|s| s.to_string()).collect();
    let text = ONSET
        .replace("bracket = [1.0, 100.0]", "bracket = [20.0, 80.0]")
        .replace("transition = \"onset\"", "transition = \"two-rolls\"")
        .replace(
            "tolerance = 0.1\nmax_jobs = 30",
            &format!("ci = 0.2\nmax_jobs = 300\nseeds = [{}]", seeds.join(", ")),
        );
    let r = refine::refine_file(&write(dir.path(), "loop.toml", &text)).unwrap();
    let db = dir.path().join("r.db");
    let rep = run_refine(&db, &r, &SeededLoop, 2);
    for b in &rep.boundaries {
        let a = &b.assessment;
        assert_eq!(a.status, Status::Located, "{:?} {a:?}", b.spec.edge);
        let f = a.fit.as_ref().unwrap();
        // The ensemble edge lies among the seeds' edges, and the interval holds the median.
        let median = if b.spec.edge == refine::Edge::FromLo {
            60.0
        } else {
            40.0
        };
        assert!(
            f.ci_lo <= median && median <= f.ci_hi,
            "{:?} {f:?}",
            b.spec.edge
        );
        assert!(f.width(false) <= 0.2, "{f:?}");
    }
    let d = Db::open(&db).unwrap();
    // Every chain step: its chain begins with a fresh run of its own seed at its edge's end,
    // and that run is one of the boundary's ends; no seed starts two chain steps.
    let rows: Vec<(i64, i64, i64, f64, i64)> = {
        let mut st = d
            .conn()
            .prepare(
                "WITH RECURSIVE up(probe, id, prev) AS (
                     SELECT p.job_id, j.id, j.prev_job_id FROM boundary_probes p
                     JOIN jobs j ON j.id = p.job_id WHERE p.is_end = 0
                     UNION ALL
                     SELECT up.probe, j.id, j.prev_job_id FROM up JOIN jobs j ON j.id = up.prev)
                 SELECT p.boundary_id, p.job_id, p.seed, e.value, e.job_id
                 FROM boundary_probes p JOIN up ON up.probe = p.job_id AND up.prev IS NULL
                 JOIN jobs root ON root.id = up.id
                 JOIN boundary_probes e ON e.job_id = root.id AND e.is_end = 1
                      AND e.boundary_id = p.boundary_id
                 WHERE p.is_end = 0 AND root.seed = p.seed",
            )
            .unwrap();
        st.query_map([], |r| {
            Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?))
        })
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap()
    };
    let steps = count(&db, "SELECT count(*) FROM boundary_probes WHERE is_end = 0");
    assert!(steps > 10, "{steps}");
    assert_eq!(
        rows.len() as i64,
        steps,
        "every chain step starts from its own seed's end"
    );
    for (boundary, _, seed, end, _) in &rows {
        let b = &rep.boundaries[(*boundary - rep.boundaries[0].id) as usize];
        let expected = if b.spec.edge == refine::Edge::FromLo {
            20.0
        } else {
            80.0
        };
        assert_eq!(*end, expected, "seed {seed}");
        if *end == 20.0 {
            assert_ne!(
                *seed, 3,
                "seed 3 has no one-roll end: it starts nothing from R = 20"
            );
        }
        let twice = rows
            .iter()
            .filter(|r| r.0 == *boundary && r.2 == *seed)
            .count();
        assert_eq!(twice, 1, "seed {seed} starts {twice} chain steps");
    }
    let from_lo = &rep.boundaries[0];
    assert_eq!(from_lo.spec.edge, refine::Edge::FromLo);
    assert!(
        from_lo.assessment.note.contains("seed 3 two-rolls"),
        "{}",
        from_lo.assessment.note
    );
}

/// `sweep refine --verdicts`' table: every job with its verdict under the refinement's rule;
/// the fit of the decided jobs inside the bracket, the undecided counted, a job outside the
/// bracket listed but not fitted.
#[test]
fn verdicts_read_a_sweeps_jobs_with_the_refinements_rule() {
    let dir = tempfile::tempdir().unwrap();
    let r = refine::refine_file(&write(dir.path(), "onset.toml", ONSET)).unwrap();
    let job = |id: i64, big_r: f64, seed: u64, phi: f64, rolls: i64| refine::store::SweepJob {
        id,
        point: [big_r, 0.36, 0.071, 0.0],
        seed,
        evidence: refine::Evidence {
            phi: Some(phi),
            phi_err: Some(0.1),
            phi_err_lower_bound: false,
            rolls: Some(rolls),
            subwindows: vec![phi; 6],
        },
        strength: None,
    };
    let jobs = vec![
        job(1, 5.0, 1, 0.01, 0),
        job(2, 10.0, 1, 0.02, 0),
        job(3, 12.0, 2, -5.0, 1),
        job(4, 15.0, 1, -0.2, 1),
        job(5, 20.0, 1, -5.0, 1),
        job(6, 50.0, 2, -5.0, 1),
        job(7, 200.0, 1, -5.0, 1),
    ];
    let text = refine::verdicts::table(&jobs, &r);
    let lines: Vec<&str> = text.lines().collect();
    // The header, one line a job, the fit, the fit with the undecided read as either class,
    // and the amplitude onset (none: no strengths).
    assert_eq!(lines.len(), 1 + jobs.len() + 3, "{text}");
    assert!(lines[10].starts_with("amplitude: no onset"), "{text}");
    // The undecided run at 15, read as convecting, moves the threshold down; read as still, up.
    let sens = lines[9];
    let after = |key: &str| -> f64 {
        sens.split(key)
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    assert!(sens.starts_with("undecided (1) as still: R = "), "{sens}");
    assert!(
        after("as convecting: R = ") < after("as still: R = "),
        "{sens}"
    );
    // Five decided jobs in [1, 100], one undecided, R = 200 outside: a fit of separated classes
    // between 10 and 12.
    let fit = lines[8];
    assert!(fit.starts_with("ensemble: R = "), "{fit}");
    assert!(fit.contains("5 decided + 1 undecided"), "{fit}");
    let estimate: f64 = fit["ensemble: R = ".len()..]
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((10.0..12.0).contains(&estimate), "{fit}");
}

#[test]
fn a_refinement_interrupted_mid_round_continues_and_repeats_no_finished_probe() {
    static CANCEL: AtomicBool = AtomicBool::new(false);
    let dir = tempfile::tempdir().unwrap();
    let r = refine::refine_file(&write(dir.path(), "onset.toml", ONSET)).unwrap();
    let reference = run_refine(
        &dir.path().join("ref.db"),
        &r,
        &Threshold::new(13.7, 0.0),
        2,
    );
    let db = dir.path().join("r.db");
    Db::create(&db).unwrap();
    let mut toy = Threshold::new(13.7, 0.0);
    toy.cancel_after = Some((5, &CANCEL));
    let first = drive(
        &mut Db::open(&db).unwrap(),
        &r,
        &toy,
        &opts(2),
        &CANCEL,
        &LogMonitor,
        false,
    )
    .unwrap();
    assert!(first.cancelled);
    assert_eq!(first.boundaries[0].assessment.status, Status::Running);
    let done_before: Vec<i64> = {
        let d = Db::open(&db).unwrap();
        let mut st = d
            .conn()
            .prepare("SELECT id FROM jobs WHERE status = 'done'")
            .unwrap();
        st.query_map([], |r| r.get(0))
            .unwrap()
            .map(|x| x.unwrap())
            .collect()
    };
    assert!(!done_before.is_empty());
    assert!(
        count(
            &db,
            "SELECT count(*) FROM jobs WHERE status = 'interrupted'"
        ) > 0
    );
    // As `sweep refine` does on start: interrupted jobs back to pending.
    Db::open(&db).unwrap().reclaim(false).unwrap();
    let toy2 = Threshold::new(13.7, 0.0);
    let second = run_refine(&db, &r, &toy2, 2);
    assert_eq!(
        second.boundaries[0].assessment,
        reference.boundaries[0].assessment
    );
    assert_eq!(second.boundaries[0].jobs, reference.boundaries[0].jobs);
    for id in done_before {
        let attempts = count(&db, &format!("SELECT attempts FROM jobs WHERE id = {id}"));
        assert_eq!(attempts, 1, "finished job {id} ran again");
    }
}

#[test]
fn plan_round_adds_the_next_jobs_without_running_them() {
    let dir = tempfile::tempdir().unwrap();
    let r = refine::refine_file(&write(dir.path(), "onset.toml", ONSET)).unwrap();
    let db = dir.path().join("r.db");
    Db::create(&db).unwrap();
    let toy = Threshold::new(13.7, 0.0);
    let cancel = AtomicBool::new(false);
    let plan_one_round = || {
        let mut handle = Db::open(&db).unwrap();
        drive(&mut handle, &r, &toy, &opts(2), &cancel, &LogMonitor, true).unwrap()
    };
    assert_eq!(plan_one_round().planned, 2);
    assert_eq!(toy.runs.load(Ordering::SeqCst), 0);
    assert_eq!(
        count(&db, "SELECT count(*) FROM jobs WHERE status = 'pending'"),
        2
    );
    // Planning again before they ran adds nothing.
    assert_eq!(plan_one_round().planned, 0);
}

/// Reads the boundary's `jobs` from the database at the start of every run, then runs `inner`.
struct Watching<'a> {
    inner: &'a Threshold,
    db: PathBuf,
    seen: Mutex<Vec<i64>>,
}

impl Runner for Watching<'_> {
    fn run(
        &self,
        config: &RunConfig,
        start: JobStart,
        hooks: &mut Hooks<'_>,
    ) -> anyhow::Result<JobOutcome> {
        let jobs = count(&self.db, "SELECT jobs FROM boundaries");
        self.seen.lock().unwrap().push(jobs);
        self.inner.run(config, start, hooks)
    }
}

#[test]
fn the_boundary_row_counts_the_probes_of_the_round_it_is_running() {
    let dir = tempfile::tempdir().unwrap();
    let r = refine::refine_file(&write(dir.path(), "onset.toml", ONSET)).unwrap();
    let db = dir.path().join("r.db");
    let toy = Threshold::new(13.7, 0.0);
    let watch = Watching {
        inner: &toy,
        db: db.clone(),
        seen: Mutex::new(Vec::new()),
    };
    let rep = run_refine(&db, &r, &watch, 1);
    let seen = watch.seen.lock().unwrap();
    assert_eq!(seen.len(), rep.boundaries[0].jobs);
    // Run i (from 0) belongs to a round whose probes are all counted: at least i + 1 jobs.
    for (i, &jobs) in seen.iter().enumerate() {
        assert!(jobs > i as i64, "run {i} saw jobs = {jobs}: {seen:?}");
    }
}

/// A boundary whose stored status a newer build wrote is read with that status's name: the
/// figures print it, and a claim's evidence refuses it by name.
#[test]
fn a_status_this_build_does_not_know_is_read_by_its_stored_name() {
    let dir = tempfile::tempdir().unwrap();
    let r = refine::refine_file(&write(dir.path(), "onset.toml", ONSET)).unwrap();
    let db = dir.path().join("r.db");
    let toy = Threshold::new(13.7, 0.0);
    run_refine(&db, &r, &toy, 1);
    let handle = Db::open(&db).unwrap();
    // This build's schema allows only the statuses it knows; a newer one's would allow more.
    handle
        .conn()
        .execute_batch(
            "PRAGMA ignore_check_constraints = ON;
             UPDATE boundaries SET status = 'reconsidered';
             PRAGMA ignore_check_constraints = OFF;",
        )
        .unwrap();
    let rows = refine::store::latest_boundaries(&handle).unwrap();
    assert_eq!(rows[0].status, Err("reconsidered".to_string()));
    let err = sweep::reproduce::evidence::boundary(&handle, &r, 0).unwrap_err();
    assert!(err.to_string().contains("`reconsidered`"), "{err}");
}

#[test]
fn a_version_1_database_is_migrated_to_hold_boundaries() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v1.db");
    // The schema of version 1, as the first release wrote it.
    let v1 = include_str!("../data/schema-v1.sql");
    {
        let mut conn = rusqlite::Connection::open(&path).unwrap();
        sweep::db::schema::migrate_with(&mut conn, &path, v1, &[]).unwrap();
        let v: i64 = conn
            .query_row("PRAGMA user_version", [], |r| r.get(0))
            .unwrap();
        assert_eq!(v, 1);
    }
    let db = Db::open(&path).unwrap();
    let n: i64 = db
        .conn()
        .query_row("SELECT count(*) FROM boundary_intervals", [], |r| r.get(0))
        .unwrap();
    assert_eq!(n, 0);
    let v: i64 = db
        .conn()
        .query_row("PRAGMA user_version", [], |r| r.get(0))
        .unwrap();
    assert_eq!(v, sweep::db::schema::VERSION);
}

/// The step that adds the ensemble's columns rebuilds `boundaries` (its status CHECK changes)
/// with `boundary_probes`: rows, ids and the probes' reference to their boundary survive it.
#[test]
fn the_ensemble_migration_keeps_boundaries_and_their_probes() {
    use sweep::db::schema::{migrate_with, MIGRATIONS};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("old.db");
    let rebuild = MIGRATIONS
        .iter()
        .position(|m| m.contains("CREATE TABLE boundaries_new"))
        .unwrap();
    {
        let mut conn = rusqlite::Connection::open(&path).unwrap();
        migrate_with(&mut conn, &path, include_str!("../data/schema-v1.sql"), &[]).unwrap();
        migrate_with(&mut conn, &path, "unused", &MIGRATIONS[..rebuild]).unwrap();
        // Two jobs with placeholder values in every required column (only their ids matter).
        conn.execute_batch(
            "INSERT INTO jobs (id, job_key, seed, n, n1, n2, lx, lz, lateral, gravity, base_kind, amplitude, omega, phase, base_restitution, sigma1, mass1, r11, law, temperature0, t_end, epoch, R, F_r, K, chi, n_layers, restitution_eff, R_eff, config_json, created_at)
               VALUES (11, 'a', 1, 1, 1, 1, 1, 1, 'x', 1, 'x', 1, 1, 1, 1, 1, 1, 1, 'x', 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 'x', 1), (12, 'b', 1, 1, 1, 1, 1, 1, 'x', 1, 'x', 1, 1, 1, 1, 1, 1, 1, 'x', 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 'x', 1);
             INSERT INTO refinements (id, name, path, content_hash, text, planned_at)
               VALUES (3, 'old', 'old.toml', 'h', 't', 0);
             INSERT INTO boundaries (id, refinement_id, parameter, transition, edge, fixed_json,
                                     lo, hi, status, jobs, updated_at)
               VALUES (5, 3, 'R', 'onset', 'onset', '{}', 6.1, 7.4, 'located', 2, 0);
             INSERT INTO boundary_probes VALUES (5, 11, 6.1, 1, 0, 0), (5, 12, 7.4, 1, 0, 0);",
        )
        .unwrap();
    }
    let db = Db::open(&path).unwrap();
    let c = db.conn();
    let row: (f64, f64, String, Option<f64>, i64) = c
        .query_row(
            "SELECT lo, hi, status, estimate, runs FROM boundaries WHERE id = 5",
            [],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?)),
        )
        .unwrap();
    assert_eq!(row, (6.1, 7.4, "located".to_string(), None, 0));
    let probes: i64 = c
        .query_row(
            "SELECT count(*) FROM boundary_points WHERE boundary_id = 5",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(probes, 2);
    // The probes reference `boundaries` (not the table it was rebuilt as), and every one resolves.
    let parents: Vec<String> = c
        .prepare("SELECT \"table\" FROM pragma_foreign_key_list('boundary_probes')")
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert!(parents.contains(&"boundaries".to_string()), "{parents:?}");
    assert!(!parents.iter().any(|p| p.ends_with("_new")), "{parents:?}");
    let dangling: i64 = c
        .query_row(
            "SELECT count(*) FROM pragma_foreign_key_check('boundary_probes') WHERE parent = 'boundaries'",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(dangling, 0);
    // The new status is allowed, and the view has the ensemble's keys.
    c.execute(
        "UPDATE boundaries SET status = 'within-band', estimate = 7.0 WHERE id = 5",
        [],
    )
    .unwrap();
    let estimate: f64 = c
        .query_row(
            "SELECT estimate FROM boundary_intervals WHERE boundary_id = 5",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(estimate, 7.0);
}

#[test]
fn export_writes_the_boundaries_with_fixed_as_an_object() {
    let dir = tempfile::tempdir().unwrap();
    let text = ONSET.replace(
        "name = \"onset\"",
        "name = \"onset\"\nacross = { F_r = [0.36, 1.0] }",
    );
    let r = refine::refine_file(&write(dir.path(), "onset.toml", &text)).unwrap();
    let db = dir.path().join("r.db");
    run_refine(&db, &r, &Threshold::new(13.7, 0.0), 2);
    let out = sweep()
        .args([
            "export",
            "--what",
            "boundaries",
            "--format",
            "json",
            "--db",
            db.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (row, fr) in rows.iter().zip([0.36, 1.0]) {
        assert_eq!(row["refine"], "onset");
        assert_eq!(row["parameter"], "R");
        assert_eq!(row["transition"], "onset");
        assert_eq!(row["fixed"]["F_r"], fr);
        assert_eq!(row["status"], "located");
        assert_eq!(row["lo_class"], "still");
        assert_eq!(row["hi_class"], "convecting");
        assert!(row["lo"].as_f64().unwrap() < 13.7 && 13.7 <= row["hi"].as_f64().unwrap());
        assert!(row["jobs"].as_i64().unwrap() >= 4);
        assert!(row["cpu_s"].as_f64().unwrap() > 0.0);
    }
    let out = sweep()
        .args([
            "export",
            "--what",
            "boundaries",
            "--db",
            db.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let csv = String::from_utf8_lossy(&out.stdout);
    assert!(
        csv.starts_with(
            "refine,parameter,transition,edge,fixed,lo,hi,lo_class,hi_class,status,jobs,cpu_s"
        ),
        "{csv}"
    );
}

/// A real refinement: the onset in R of a small vibrated gas (N = 400, L = 40, F_r = 0.36) with
/// runs of 100 time units, to a loose tolerance (a factor of about 1.5). A few seconds here.
#[test]
fn a_real_onset_refinement_with_short_runs() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("real.toml");
    std::fs::write(
        &file,
        format!(
            r#"{SMALL_VIBRATED_SCENE}[refine]
name = "real-onset"
parameter = "R"
bracket = [0.5, 20.0]
log = true
transition = "onset"
tolerance = 1.0
max_jobs = 12
t_max = 200.0
"#
        ),
    )
    .unwrap();
    let r = refine::refine_file(&file).unwrap();
    let db = dir.path().join("real.db");
    let rep = run_refine(&db, &r, &EngineRunner, 2);
    let b = &rep.boundaries[0];
    let a = &b.assessment;
    // The ends are on either side: a still gas at R = 0.5, convection at R = 20.
    assert_eq!(a.lo_class, Some(refine::Class::Still), "{a:?}");
    assert_eq!(a.hi_class, Some(refine::Class::Convecting), "{a:?}");
    assert!(
        matches!(a.status, Status::Located | Status::Budget),
        "{a:?}"
    );
    assert_eq!(a.status, Status::Located, "{a:?}");
    assert!(a.lo >= 0.5 && a.hi <= 20.0 && a.lo < a.hi);
    assert_eq!(
        count(&db, "SELECT count(*) FROM jobs WHERE status != 'done'"),
        0
    );
    assert_eq!(b.jobs as i64, count(&db, "SELECT count(*) FROM jobs"));
}

#[test]
fn plot_draws_each_bracket_and_the_boundaries_across() {
    let dir = tempfile::tempdir().unwrap();
    let text = ONSET.replace(
        "name = \"onset\"",
        "name = \"onset\"\nacross = { F_r = [0.36, 1.0] }",
    );
    let r = refine::refine_file(&write(dir.path(), "onset.toml", &text)).unwrap();
    let db = dir.path().join("r.db");
    run_refine(&db, &r, &Threshold::new(13.7, 0.0), 2);
    let out_dir = dir.path().join("fig");
    plot_svg(&db, &out_dir);
    let refine_dir = out_dir.join("refine-onset");
    let mut names: Vec<String> = std::fs::read_dir(&refine_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["boundaries.svg", "bracket-1.svg", "bracket-2.svg"]);
    let svg = std::fs::read_to_string(refine_dir.join("bracket-1.svg")).unwrap();
    assert!(svg.contains("bracket [lo, hi]"));
    assert!(svg.contains("located"));
    // Each probe is drawn under its verdict: the toy's are still below R_c, convecting above.
    for verdict in ["still", "convecting"] {
        assert!(
            svg.contains(&format!(">{verdict}<")),
            "no `{verdict}` in the legend"
        );
    }
    assert!(!svg.contains(">undecided<"));
    // Across F_r: each boundary's ensemble estimate with its interval, not the bracket.
    let across = std::fs::read_to_string(refine_dir.join("boundaries.svg")).unwrap();
    assert!(across.contains("onset: 95 % interval"), "{across}");
    assert!(across.contains("onset: estimate (P = 1/2)"));
    assert!(!across.contains("bracket [lo, hi]"));
}

#[test]
fn continuations_of_one_probe_are_not_drawn_as_hysteresis() {
    let dir = tempfile::tempdir().unwrap();
    let text = ONSET.replace(
        "max_jobs = 30",
        "max_jobs = 40\nt_max = 20.0\nundecided = \"continue\"",
    );
    let r = refine::refine_file(&write(dir.path(), "onset.toml", &text)).unwrap();
    let db = dir.path().join("r.db");
    run_refine(&db, &r, &Threshold::new(13.7, 0.3), 2);
    assert!(
        count(
            &db,
            "SELECT count(*) FROM jobs WHERE prev_job_id IS NOT NULL"
        ) > 0
    );
    let out_dir = dir.path().join("fig");
    plot_svg(&db, &out_dir);
    let files = walkdir(&out_dir);
    assert!(files.iter().any(|f| f.contains("bracket-")), "{files:?}");
    assert!(!files.iter().any(|f| f.contains("hysteresis")), "{files:?}");
}

/// `sweep plot` of the refinement figures of `db`, as SVG, into `out_dir`.
fn plot_svg(db: &Path, out_dir: &Path) {
    let out = sweep()
        .args([
            "plot",
            "--db",
            db.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ])
        .args(["--no-job-figures", "--format", "svg"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Every file under `dir`, as paths relative to it.
fn walkdir(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_string_lossy().into_owned());
            }
        }
    }
    out
}

/// Every refine file shipped in sweeps/refine/ validates (its probes plan, its budget can reach
/// its tolerance).
#[test]
fn shipped_refine_files_validate() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps");
    let mut checked = 0;
    for dir in [root.join("refine"), root.join("studies")] {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap();
            if text.contains("\n[refine]") {
                refine::refine_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                checked += 1;
            }
        }
    }
    assert!(
        checked >= 6,
        "only {checked} refine files under {}",
        root.display()
    );
}

#[test]
fn refinements_driven_together_end_as_each_alone_with_their_rounds_overlapped() {
    let dir = tempfile::tempdir().unwrap();
    let a = refine::refine_file(&write(dir.path(), "a.toml", ONSET)).unwrap();
    let b_text = ONSET
        .replace("name = \"onset\"", "name = \"onset-b\"")
        .replace("bracket = [1.0, 100.0]", "bracket = [2.0, 60.0]");
    let b = refine::refine_file(&write(dir.path(), "b.toml", &b_text)).unwrap();
    let toy = Threshold::new(13.7, 0.05);
    let alone_a = run_refine(&dir.path().join("a.db"), &a, &toy, 2);
    let alone_b = run_refine(&dir.path().join("b.db"), &b, &toy, 2);
    let db = dir.path().join("both.db");
    Db::create(&db).unwrap();
    let cancel = AtomicBool::new(false);
    let (stats, both) = refine::drive_all(
        &mut Db::open(&db).unwrap(),
        &[&a, &b],
        &toy,
        &opts(2),
        &cancel,
        &LogMonitor,
    )
    .unwrap();
    for (alone, together) in [(&alone_a, &both[0]), (&alone_b, &both[1])] {
        assert_eq!(
            together.boundaries[0].assessment,
            alone.boundaries[0].assessment
        );
        assert_eq!(together.boundaries[0].jobs, alone.boundaries[0].jobs);
        assert_eq!(together.rounds, alone.rounds);
        assert_eq!(together.planned, alone.planned);
        assert!(!together.stalled && !together.cancelled);
    }
    assert_eq!(
        stats.done,
        alone_a.stats.done + alone_b.stats.done,
        "every probe of both ran once"
    );
    assert!(
        alone_a.rounds >= 3,
        "a search of several rounds: {}",
        alone_a.rounds
    );
    // The rounds overlapped: some job of `b` started before the last job of `a` ended.
    let overlap = count(
        &db,
        "SELECT count(*) FROM jobs jb JOIN boundary_probes pb ON pb.job_id = jb.id
         JOIN boundaries bb ON bb.id = pb.boundary_id JOIN refinements fb ON fb.id = bb.refinement_id
         WHERE fb.name = 'onset-b' AND jb.started_at < (
             SELECT max(ja.finished_at) FROM jobs ja JOIN boundary_probes pa ON pa.job_id = ja.id
             JOIN boundaries ba ON ba.id = pa.boundary_id
             JOIN refinements fa ON fa.id = ba.refinement_id WHERE fa.name = 'onset')",
    );
    assert!(overlap > 0, "the two refinements ran one after the other");
}

#[test]
fn a_refinements_probes_are_claimed_before_a_sweeps_older_jobs() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("r.db");
    Db::create(&db).unwrap();
    // A plain sweep first (lower job ids), then one planning step of a refinement.
    let sweep_file = dir.path().join("plain.toml");
    std::fs::write(
        &sweep_file,
        format!("{BASE}\n[sweep]\nname = \"plain\"\nseeds = [1, 2, 3]\n"),
    )
    .unwrap();
    let plan = sweep::plan::plan_file(&sweep_file).unwrap();
    Db::open(&db).unwrap().insert_plan(&plan).unwrap();
    let r = refine::refine_file(&write(dir.path(), "onset.toml", ONSET)).unwrap();
    let toy = Threshold::new(13.7, 0.0);
    let cancel = AtomicBool::new(false);
    drive(
        &mut Db::open(&db).unwrap(),
        &r,
        &toy,
        &opts(1),
        &cancel,
        &LogMonitor,
        true,
    )
    .unwrap();
    let mut d = Db::open(&db).unwrap();
    let oldest_probe = count(&db, "SELECT min(job_id) FROM boundary_probes");
    assert!(oldest_probe > 3, "the sweep's jobs come first by id");
    for _ in 0..2 {
        let job = d.claim("test:1", Duration::from_secs(60)).unwrap().unwrap();
        let is_probe = count(
            &db,
            &format!(
                "SELECT count(*) FROM boundary_probes WHERE job_id = {}",
                job.id
            ),
        );
        assert_eq!(is_probe, 1, "job {} claimed before the probes", job.id);
    }
    let job = d.claim("test:1", Duration::from_secs(60)).unwrap().unwrap();
    assert_eq!(job.id, 1, "then the sweep's jobs, in order");
}

/// A refinement whose probes all ran already, under an earlier version of its file (an edit
/// that moves no probe, here of `max_jobs`, registers a new refinement with the same jobs), ends
/// where the earlier one ended and runs nothing: each round's probes are found done and the
/// next round is planned at once, though no job ends to ask for it.
#[test]
fn a_refinement_whose_probes_ran_already_ends_without_running_them() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("r.db");
    let a = refine::refine_file(&write(dir.path(), "a.toml", ONSET)).unwrap();
    let first = run_refine(&db, &a, &Threshold::new(13.7, 0.0), 2);
    let edited = ONSET.replace("max_jobs = 30", "max_jobs = 31");
    let b = refine::refine_file(&write(dir.path(), "a.toml", &edited)).unwrap();
    let toy = Threshold::new(13.7, 0.0);
    let cancel = AtomicBool::new(false);
    let (stats, reports) = refine::drive_all(
        &mut Db::open(&db).unwrap(),
        &[&b],
        &toy,
        &opts(2),
        &cancel,
        &LogMonitor,
    )
    .unwrap();
    assert_eq!(toy.runs.load(Ordering::SeqCst), 0);
    assert_eq!(stats.done, 0);
    let (was, now) = (&first.boundaries[0], &reports[0].boundaries[0]);
    assert!(!reports[0].stalled, "{:?}", now.assessment);
    assert_eq!(now.assessment.status, Status::Located);
    assert_eq!(
        (now.assessment.lo, now.assessment.hi, now.jobs),
        (was.assessment.lo, was.assessment.hi, was.jobs)
    );
    assert!(reports[0].rounds >= 2, "rounds: {}", reports[0].rounds);
}
