//! Structure-aware fuzzing of the files `sweep` reads besides scene and sweep files: the cluster
//! path's result and failure records (through `slurm::ingest`) and manifests (through
//! `slurm::run_task` and `slurm::survey`), and the engine's state and checkpoint blobs (decoded,
//! then run for one short epoch). The bases are real files of a tiny sweep (`files.rs`);
//! proptest mutates them by their structure: a JSON value set to an extreme of any type, a key
//! removed or added, the text cut short or doubled; a binary field set to an extreme with its
//! checksums made good again (so that the checks behind the checksum are reached), or not.
//!
//! Every input must end without a panic within `INPUT_LIMIT`; every refusal names the file;
//! a refused result leaves the database as it was (a digest of every row and blob), an accepted
//! one leaves it consistent. The cases per target are `CASES` (10^4 together, a few seconds);
//! `cargo test --release -- --ignored fuzz_files::long` runs 100 times as many (10^6).

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use serde_json::Value;

use sweep::db::{Db, Finished};
use sweep::engine::State;
use sweep::orchestrate::{Hooks, JobOutcome, JobStart, Runner};
use sweep::run::{Checkpoint, RunControl, Start};
use sweep::slurm;

use crate::files::{self, fixture, Fixture};

/// No input may take longer (a hang is caught by the watchdog, which fails the test).
const INPUT_LIMIT: Duration = Duration::from_secs(5);

/// Cases per target in `cargo test`, 10^4 in all, fewer where an input costs more (an ingest
/// about 1 ms, a manifest's tasks 3 ms, a state or checkpoint 0.1 ms).
const CASES: [(&str, u32); 5] = [
    ("result", 2000),
    ("failure", 1000),
    ("manifest", 500),
    ("state", 3500),
    ("checkpoint", 3000),
];

// ---- JSON mutations ---------------------------------------------------------------------------

#[derive(Clone, Debug)]
enum JsonOp {
    /// Sets the value at the `n`th path (mod their number) to a value.
    Set(u32, Value),
    /// Removes the value at the `n`th path from its object or array.
    Remove(u32),
    /// Adds a key to the `n`th path, if it is an object.
    Add(u32, String, Value),
    /// Puts a copy of the `a`th path's value at the `b`th.
    Copy(u32, u32),
}

#[derive(Clone, Debug)]
enum TextOp {
    /// Cut at this fraction (in 1/1000) of the text.
    Truncate(u32),
    /// Two copies of the text, one after the other.
    Double,
    /// One byte xor'ed at this fraction of the text.
    Flip(u32, u8),
    Empty,
}

#[derive(Clone, Debug)]
enum JsonCase {
    Json(Vec<JsonOp>),
    Text(TextOp),
}

fn value() -> impl Strategy<Value = Value> {
    let numbers = prop::sample::select(vec![
        0.0,
        -0.0,
        -1.0,
        1.0,
        0.5,
        2.0,
        1e300,
        -1e300,
        1e-300,
        4294967296.0,
        1.8446744073709552e19,
        1e8,
        1e6,
        1e20,
    ]);
    let strings = prop::sample::select(vec![
        "",
        "../x",
        "../../escape",
        "/dev/zero",
        "/etc/hostname",
        "states/../../x.state",
        "a/b",
        "sweep-slurm-result",
        "sweep-slurm-failure",
        "sweep-slurm-manifest",
        "nan",
        "\u{0}",
        "é∂",
        "0000000000000000000000000000000000000000000000000000000000000000",
    ]);
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        numbers.prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
        any::<f64>().prop_map(Value::from),
        strings.prop_map(Value::from),
        "[a-z0-9_./]{0,70}".prop_map(Value::from),
        Just(Value::Array(vec![])),
        Just(Value::Object(Default::default())),
        prop::collection::vec(any::<i32>(), 0..5).prop_map(Value::from),
    ]
}

fn json_case() -> impl Strategy<Value = JsonCase> {
    let op = prop_oneof![
        4 => (any::<u32>(), value()).prop_map(|(p, v)| JsonOp::Set(p, v)),
        2 => any::<u32>().prop_map(JsonOp::Remove),
        1 => (any::<u32>(), "[a-z_]{1,12}", value()).prop_map(|(p, k, v)| JsonOp::Add(p, k, v)),
        1 => (any::<u32>(), any::<u32>()).prop_map(|(a, b)| JsonOp::Copy(a, b)),
    ];
    let text = prop_oneof![
        (0u32..1000).prop_map(TextOp::Truncate),
        Just(TextOp::Double),
        (0u32..1000, 1u8..=255).prop_map(|(p, x)| TextOp::Flip(p, x)),
        Just(TextOp::Empty),
    ];
    prop_oneof![
        6 => prop::collection::vec(op, 1..4).prop_map(JsonCase::Json),
        1 => text.prop_map(JsonCase::Text),
    ]
}

/// One step of a path into a JSON value.
#[derive(Clone, Debug)]
enum Seg {
    Key(String),
    Index(usize),
}

fn paths(v: &Value, here: &mut Vec<Seg>, out: &mut Vec<Vec<Seg>>) {
    out.push(here.clone());
    match v {
        Value::Object(o) => {
            for (k, x) in o {
                here.push(Seg::Key(k.clone()));
                paths(x, here, out);
                here.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                here.push(Seg::Index(i));
                paths(x, here, out);
                here.pop();
            }
        }
        _ => {}
    }
}

fn at<'a>(v: &'a mut Value, path: &[Seg]) -> Option<&'a mut Value> {
    let mut v = v;
    for s in path {
        v = match (s, v) {
            (Seg::Key(k), Value::Object(o)) => o.get_mut(k)?,
            (Seg::Index(i), Value::Array(a)) => a.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(v)
}

fn apply_json(base: &Value, ops: &[JsonOp]) -> Value {
    let mut v = base.clone();
    for op in ops {
        let mut all = Vec::new();
        paths(&v, &mut Vec::new(), &mut all);
        let pick = |n: u32| all[n as usize % all.len()].clone();
        match op {
            JsonOp::Set(p, x) => {
                if let Some(t) = at(&mut v, &pick(*p)) {
                    *t = x.clone();
                }
            }
            JsonOp::Remove(p) => {
                let path = pick(*p);
                if let Some((last, parent)) = path.split_last() {
                    match (last, at(&mut v, parent)) {
                        (Seg::Key(k), Some(Value::Object(o))) => {
                            o.remove(k);
                        }
                        (Seg::Index(i), Some(Value::Array(a))) if *i < a.len() => {
                            a.remove(*i);
                        }
                        _ => {}
                    }
                }
            }
            JsonOp::Add(p, k, x) => {
                if let Some(Value::Object(o)) = at(&mut v, &pick(*p)) {
                    o.insert(k.clone(), x.clone());
                }
            }
            JsonOp::Copy(a, b) => {
                let src = at(&mut v, &pick(*a)).map(|x| x.clone());
                if let (Some(src), Some(t)) = (src, at(&mut v, &pick(*b))) {
                    *t = src;
                }
            }
        }
    }
    v
}

fn apply_text(text: &str, op: &TextOp) -> Vec<u8> {
    let b = text.as_bytes();
    match op {
        TextOp::Truncate(f) => b[..b.len() * *f as usize / 1000].to_vec(),
        TextOp::Double => [b, b].concat(),
        TextOp::Flip(f, x) => {
            let mut b = b.to_vec();
            let i = (b.len() * *f as usize / 1000).min(b.len() - 1);
            b[i] ^= x;
            b
        }
        TextOp::Empty => vec![],
    }
}

fn mutate_json(text: &str, case: &JsonCase) -> Vec<u8> {
    match case {
        JsonCase::Json(ops) => {
            let base: Value = serde_json::from_str(text).unwrap();
            serde_json::to_vec_pretty(&apply_json(&base, ops)).unwrap()
        }
        JsonCase::Text(op) => apply_text(text, op),
    }
}

// ---- binary mutations -------------------------------------------------------------------------

/// The fields of an encoded state (`engine::State::to_bytes`): (offset, length) of each, for a
/// state of `n` disks: the header, then x, z, vx, vz and last_collision of disks 0, 1 and n - 1,
/// then species.
fn state_fields(n: usize) -> Vec<(usize, usize)> {
    let mut f = vec![
        (4, 2),  // version
        (6, 8),  // n
        (14, 8), // time
        (22, 8), // phase
        (30, 32),
        (62, 8),
        (70, 16),
    ];
    for i in 0..5 {
        f.push((86 + 8 * i, 8)); // the accounts' f64
    }
    for i in 0..7 {
        f.push((126 + 8 * i, 8)); // the accounts' counts
    }
    for a in 0..5 {
        for d in [0, 1, n - 1] {
            f.push((182 + 8 * (a * n + d), 8));
        }
    }
    for d in [0, 1, n - 1] {
        f.push((182 + 40 * n + d, 1));
    }
    f
}

#[derive(Clone, Debug)]
enum BinOp {
    /// The `n`th field (mod their number) set to a float.
    F64(u32, f64),
    /// Set to an integer (little-endian, cut to the field's length).
    Int(u32, u64),
    Truncate(u32),
    Append(Vec<u8>),
    Flip(u32, u8),
}

#[derive(Clone, Debug)]
struct BinCase {
    ops: Vec<BinOp>,
    /// Recompute the checksums after the change (else the change is seen as damage).
    fix: bool,
}

fn extreme_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        prop::sample::select(vec![
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            -1.0,
            1e300,
            -1e300,
            1e-300,
            5e-324,
            1e6,
            -1e6,
            100.0,
            12.0,
            6.0,
            0.25,
            1.0,
        ]),
        any::<f64>(),
    ]
}

fn bin_case() -> impl Strategy<Value = BinCase> {
    let op = prop_oneof![
        4 => (any::<u32>(), extreme_f64()).prop_map(|(i, x)| BinOp::F64(i, x)),
        2 => (any::<u32>(), prop_oneof![
            prop::sample::select(vec![0u64, 1, 2, 3, 19, 21, 255, 1 << 32, u64::MAX, u64::MAX / 41, 1 << 60]),
            any::<u64>()
        ]).prop_map(|(i, x)| BinOp::Int(i, x)),
        1 => (0u32..1000).prop_map(BinOp::Truncate),
        1 => prop::collection::vec(any::<u8>(), 1..64).prop_map(BinOp::Append),
        1 => (0u32..1000, 1u8..=255).prop_map(|(p, x)| BinOp::Flip(p, x)),
    ];
    (prop::collection::vec(op, 1..4), prop::bool::weighted(0.85))
        .prop_map(|(ops, fix)| BinCase { ops, fix })
}

fn apply_bin(bytes: &mut Vec<u8>, fields: &[(usize, usize)], ops: &[BinOp]) {
    for op in ops {
        let field = |i: u32| fields[i as usize % fields.len()];
        match op {
            BinOp::F64(i, x) => {
                let (o, l) = field(*i);
                if l == 8 && o + 8 <= bytes.len() {
                    bytes[o..o + 8].copy_from_slice(&x.to_le_bytes());
                }
            }
            BinOp::Int(i, x) => {
                let (o, l) = field(*i);
                if o + l <= bytes.len() {
                    let le = x.to_le_bytes();
                    for k in 0..l {
                        bytes[o + k] = le.get(k).copied().unwrap_or(0);
                    }
                }
            }
            BinOp::Truncate(f) => bytes.truncate(bytes.len() * *f as usize / 1000),
            BinOp::Append(b) => {
                // Before the checksum, where a longer state would carry its extra bytes.
                let at = bytes.len().saturating_sub(4);
                bytes.splice(at..at, b.iter().copied());
            }
            BinOp::Flip(f, x) => {
                if !bytes.is_empty() {
                    let i = (bytes.len() * *f as usize / 1000).min(bytes.len() - 1);
                    bytes[i] ^= x;
                }
            }
        }
    }
}

/// Replaces the trailing CRC32 of `bytes` by that of what precedes it.
fn fix_crc(bytes: &mut [u8]) {
    if bytes.len() >= 4 {
        let n = bytes.len() - 4;
        let crc = crc32fast::hash(&bytes[..n]);
        bytes[n..].copy_from_slice(&crc.to_le_bytes());
    }
}

fn mutate_state(base: &[u8], case: &BinCase) -> Vec<u8> {
    let n = State::from_bytes(base).unwrap().n();
    let mut b = base.to_vec();
    apply_bin(&mut b, &state_fields(n), &case.ops);
    if case.fix {
        fix_crc(&mut b);
    }
    b
}

#[derive(Clone, Debug)]
enum CheckpointCase {
    /// The checkpoint's state, mutated as a state is.
    State(BinCase),
    /// Its bookkeeping JSON (ledger and measurement), mutated as a record is.
    Json(JsonCase),
    /// Its header's state length set to this.
    Length(u64),
}

fn checkpoint_case() -> impl Strategy<Value = (CheckpointCase, bool)> {
    (
        prop_oneof![
            3 => bin_case().prop_map(CheckpointCase::State),
            3 => json_case().prop_map(CheckpointCase::Json),
            1 => prop_oneof![
                prop::sample::select(vec![0u64, 1, 6, u64::MAX, u64::MAX - 11, 1 << 40]),
                any::<u64>()
            ].prop_map(CheckpointCase::Length),
        ],
        prop::bool::weighted(0.9),
    )
}

/// A checkpoint (`run::Checkpoint::to_bytes`: magic, state length, state, JSON, CRC) mutated;
/// `fix` recomputes the outer CRC.
fn mutate_checkpoint(base: &[u8], case: &CheckpointCase, fix: bool) -> Vec<u8> {
    let len = u64::from_le_bytes(base[4..12].try_into().unwrap()) as usize;
    let state = &base[12..12 + len];
    let json = std::str::from_utf8(&base[12 + len..base.len() - 4]).unwrap();
    let (state, json, len_field) = match case {
        CheckpointCase::State(c) => {
            let s = mutate_state(state, c);
            let l = s.len() as u64;
            (s, json.as_bytes().to_vec(), l)
        }
        CheckpointCase::Json(c) => (state.to_vec(), mutate_json(json, c), len as u64),
        CheckpointCase::Length(l) => (state.to_vec(), json.as_bytes().to_vec(), *l),
    };
    let mut b = base[..4].to_vec();
    b.extend_from_slice(&len_field.to_le_bytes());
    b.extend_from_slice(&state);
    b.extend_from_slice(&json);
    b.extend_from_slice(&[0; 4]);
    if fix {
        fix_crc(&mut b);
    }
    b
}

// ---- the targets ------------------------------------------------------------------------------

/// A runner without physics: it decodes the start as the engine does and returns the
/// fixture's result (for manifests, whose jobs are not what is tested).
struct NoPhysics(Finished);

impl Runner for NoPhysics {
    fn run(
        &self,
        _config: &sweep::config::RunConfig,
        start: JobStart,
        _hooks: &mut Hooks<'_>,
    ) -> anyhow::Result<JobOutcome> {
        match start {
            JobStart::Fresh => {}
            JobStart::FromState { state, .. } => {
                State::from_bytes(&state)?;
            }
            JobStart::Resume(b) => {
                Checkpoint::from_bytes(&b)?;
            }
        }
        Ok(JobOutcome::Finished(Box::new(self.0.clone())))
    }
}

/// Runs `config` from `start` for what is left of it (a few events), no checkpoints.
fn run_briefly(config: &sweep::config::RunConfig, start: Start) -> anyhow::Result<()> {
    RunControl::unattended(|c| sweep::run::run(config, start, c)).map(|_| ())
}

/// A folder for one input's files, emptied before each use.
struct Scratch(PathBuf);

impl Scratch {
    fn fresh(&self) -> &Path {
        let _ = std::fs::remove_dir_all(&self.0);
        std::fs::create_dir_all(&self.0).unwrap();
        &self.0
    }
}

/// The database, opened once, and its pristine digest; `restore` undoes an accepted ingest.
struct Ledger {
    db: Db,
    pristine: String,
    jobs: Vec<Vec<rusqlite::types::Value>>,
}

impl Ledger {
    fn open(path: &Path) -> Ledger {
        let db = Db::open(path).unwrap();
        let jobs = rows(&db, "SELECT * FROM jobs ORDER BY id");
        Ledger {
            pristine: files::digest(&db),
            db,
            jobs,
        }
    }

    /// Puts the jobs back as planned and removes every result, measurement and state.
    fn restore(&self) {
        let c = self.db.conn();
        c.execute_batch(
            "BEGIN; DELETE FROM measurements; DELETE FROM results; DELETE FROM states;",
        )
        .unwrap();
        let names: Vec<String> = {
            let st = c.prepare("SELECT * FROM jobs").unwrap();
            st.column_names().iter().map(|s| s.to_string()).collect()
        };
        let set = names
            .iter()
            .enumerate()
            .map(|(i, n)| format!("\"{n}\" = ?{}", i + 1))
            .collect::<Vec<_>>()
            .join(", ");
        let sql = format!("UPDATE jobs SET {set} WHERE id = ?{}", names.len() + 1);
        for row in &self.jobs {
            let mut params: Vec<&dyn rusqlite::ToSql> =
                row.iter().map(|v| v as &dyn rusqlite::ToSql).collect();
            params.push(&row[0]);
            c.execute(&sql, params.as_slice()).unwrap();
        }
        c.execute_batch("COMMIT").unwrap();
        let _ = std::fs::remove_dir_all(self.db.blob_dir());
        assert_eq!(files::digest(&self.db), self.pristine, "restore is exact");
    }
}

fn rows(db: &Db, sql: &str) -> Vec<Vec<rusqlite::types::Value>> {
    let mut st = db.conn().prepare(sql).unwrap();
    let n = st.column_count();
    st.query_map([], |r| (0..n).map(|i| r.get(i)).collect())
        .unwrap()
        .map(|r| r.unwrap())
        .collect()
}

/// The outcome of one input, for the counts the test prints.
#[derive(Default, Debug)]
struct Counts {
    accepted: u64,
    refused: u64,
}

/// What every input is checked for: no panic (proptest turns one into a failure), within
/// `INPUT_LIMIT`; `watch` holds the input being tried, for the watchdog.
fn fuzz<S: Strategy>(
    target: &str,
    cases: u32,
    strategy: S,
    watch: &Arc<Mutex<(Instant, String)>>,
    one: impl FnMut(&S::Value, &mut Counts) -> Result<(), TestCaseError>,
) -> Counts
where
    S::Value: std::fmt::Debug,
{
    let config = Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 2000,
        max_shrink_time: 60_000,
        ..Config::default()
    };
    let seed: [u8; 32] = sha2_seed(target);
    let mut runner =
        TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &seed));
    // proptest's runner takes a `Fn`: the counts and the target live in cells.
    let counts = std::cell::RefCell::new(Counts::default());
    let one = std::cell::RefCell::new(one);
    let result = runner.run(&strategy, |input| {
        *watch.lock().unwrap() = (Instant::now(), format!("{target}: {input:?}"));
        let t0 = Instant::now();
        (one.borrow_mut())(&input, &mut counts.borrow_mut())?;
        let took = t0.elapsed();
        prop_assert!(took < INPUT_LIMIT, "{target}: took {took:?}");
        Ok(())
    });
    if let Err(e) = result {
        panic!("{target}: {e}");
    }
    counts.into_inner()
}

fn sha2_seed(target: &str) -> [u8; 32] {
    use sha2::Digest as _;
    let seed = std::env::var("SWEEP_FUZZ_SEED").unwrap_or_default();
    sha2::Sha256::digest(format!("{target}{seed}").as_bytes()).into()
}

/// Runs `body` on its own thread; fails if any one input (as `watch` tells) runs past the limit.
fn with_watchdog(body: impl FnOnce(Arc<Mutex<(Instant, String)>>) + Send + 'static) {
    let watch = Arc::new(Mutex::new((Instant::now(), String::from("setup"))));
    let w = watch.clone();
    let handle = std::thread::spawn(move || body(w));
    loop {
        if handle.is_finished() {
            if let Err(p) = handle.join() {
                std::panic::resume_unwind(p);
            }
            return;
        }
        {
            let (since, what) = &*watch.lock().unwrap();
            // Setup (the fixture's tiny sweep) gets a minute; inputs get the limit and a margin.
            let limit = if what == "setup" {
                Duration::from_secs(60)
            } else {
                INPUT_LIMIT * 4
            };
            if since.elapsed() > limit {
                panic!("hang: no end after {:?} of {what}", since.elapsed());
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// A message must name the file it refuses.
fn names_file(msg: &str, file: &Path) -> Result<(), TestCaseError> {
    let name = file.file_name().unwrap().to_string_lossy();
    prop_assert!(
        msg.contains(&*name),
        "the refusal does not name `{}`: {msg}",
        file.display()
    );
    Ok(())
}

fn results_target(
    f: &Fixture,
    cases: u32,
    watch: &Arc<Mutex<(Instant, String)>>,
    scratch: &Scratch,
) -> Counts {
    let ledger = Ledger::open(&copy_db(f, &scratch.0.with_extension("db")));
    let strategy = prop_oneof![
        3 => json_case().prop_map(|c| (Some(c), None)),
        1 => bin_case().prop_map(|c| (None, Some(c))),
    ];
    fuzz("result", cases, strategy, watch, |(json, bin), counts| {
        let dir = scratch.fresh();
        let mut record = f.result.clone().into_bytes();
        let mut state = f.state.clone();
        if let Some(c) = json {
            record = mutate_json(&f.result, c);
        }
        if let Some(c) = bin {
            state = mutate_state(&f.state, c);
            // Structure-aware: the record names the damaged state's hash, so the checks behind
            // the hash see it.
            let mut v: Value = serde_json::from_str(&f.result).unwrap();
            v["final_state_sha256"] = Value::from(sweep::plan::hex_sha256(&state));
            record = serde_json::to_vec_pretty(&v).unwrap();
        }
        let rec_path = slurm::result_path(dir, &f.key);
        std::fs::create_dir_all(rec_path.parent().unwrap()).unwrap();
        std::fs::write(&rec_path, &record).unwrap();
        std::fs::write(slurm::result_state_path(dir, &f.key), &state).unwrap();
        let r =
            slurm::ingest(&ledger.db, dir).map_err(|e| TestCaseError::fail(format!("{e:#}")))?;
        if r.added == 1 {
            counts.accepted += 1;
            files::assert_consistent(&ledger.db);
            ledger.restore();
        } else {
            counts.refused += 1;
            prop_assert_eq!(
                files::digest(&ledger.db),
                ledger.pristine.clone(),
                "a refused result changed the database"
            );
            prop_assert!(
                r.damaged.len() == 1 || r.unknown == 1,
                "neither added nor refused: {:?}",
                r
            );
            for d in &r.damaged {
                prop_assert!(
                    d.contains(&*rec_path.to_string_lossy())
                        || d.contains(&*slurm::result_state_path(dir, &f.key).to_string_lossy()),
                    "the refusal names neither the record nor its state: {}",
                    d
                );
            }
        }
        Ok(())
    })
}

fn failures_target(
    f: &Fixture,
    cases: u32,
    watch: &Arc<Mutex<(Instant, String)>>,
    scratch: &Scratch,
) -> Counts {
    let ledger = Ledger::open(&copy_db(f, &scratch.0.with_extension("db")));
    fuzz("failure", cases, json_case(), watch, |case, counts| {
        let dir = scratch.fresh();
        let p = slurm::failure_path(dir, &f.key);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, mutate_json(&f.failure, case)).unwrap();
        let r =
            slurm::ingest(&ledger.db, dir).map_err(|e| TestCaseError::fail(format!("{e:#}")))?;
        if r.failed == 1 {
            counts.accepted += 1;
            files::assert_consistent(&ledger.db);
            ledger.restore();
        } else {
            counts.refused += 1;
            prop_assert_eq!(files::digest(&ledger.db), ledger.pristine.clone());
            for d in &r.damaged {
                names_file(d, &p)?;
            }
        }
        Ok(())
    })
}

fn manifests_target(
    f: &Fixture,
    cases: u32,
    watch: &Arc<Mutex<(Instant, String)>>,
    scratch: &Scratch,
) -> Counts {
    let db = Db::open(&copy_db(f, &scratch.0.with_extension("db"))).unwrap();
    let src = files::memory_tempdir();
    let fdir = f.copy_into(src.path()).dir;
    let rec = slurm::results::read_result(&fdir, &f.key).unwrap();
    let canned = NoPhysics(slurm::results::into_finished(
        rec.result,
        f.state.clone(),
        rec.final_time,
    ));
    let outside = scratch.0.parent().unwrap().to_path_buf();
    let before = listing(&outside);
    let never = AtomicBool::new(false);
    let tasks = serde_json::from_str::<slurm::Manifest>(&f.manifest)
        .unwrap()
        .tasks
        .len();
    let counts = fuzz("manifest", cases, json_case(), watch, |case, counts| {
        let dir = scratch.fresh();
        let p = dir.join("manifest-001.json");
        std::fs::write(&p, mutate_json(&f.manifest, case)).unwrap();
        // The chain's second step starts from its first step's result, which is in the folder.
        let first = slurm::result_path(&fdir, &chain_first(f));
        std::fs::create_dir_all(dir.join(slurm::RESULTS)).unwrap();
        for (from, to) in [
            (first.clone(), slurm::result_path(dir, &chain_first(f))),
            (
                first.with_extension("state"),
                slurm::result_state_path(dir, &chain_first(f)),
            ),
        ] {
            std::fs::copy(from, to).unwrap();
        }
        match slurm::survey(&db, dir) {
            Ok(_) => {}
            Err(e) => names_file(&format!("{e:#}"), &p)?,
        }
        let mut refused = false;
        for task in 0..tasks {
            match slurm::run_task(&p, task, &canned, &Default::default(), &never) {
                Ok(_) => {}
                Err(e) => {
                    refused = true;
                    names_file(&format!("{e:#}"), &p)?;
                }
            }
        }
        if refused {
            counts.refused += 1;
        } else {
            counts.accepted += 1;
        }
        Ok(())
    });
    // No manifest made a worker write outside its folder.
    prop_assert_eq_outside(&before, &listing(&outside));
    counts
}

fn prop_assert_eq_outside(before: &[PathBuf], after: &[PathBuf]) {
    let stray: Vec<_> = after
        .iter()
        .filter(|p| !before.contains(p) && !p.to_string_lossy().contains("scratch"))
        .collect();
    assert!(
        stray.is_empty(),
        "workers wrote outside their folder: {stray:?}"
    );
}

fn listing(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        if let Ok(rd) = std::fs::read_dir(&d) {
            for e in rd.flatten() {
                let p = e.path();
                if p.is_dir() && !p.to_string_lossy().contains("scratch") {
                    stack.push(p.clone());
                }
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

fn chain_first(f: &Fixture) -> String {
    let m: slurm::Manifest = serde_json::from_str(&f.manifest).unwrap();
    m.tasks
        .iter()
        .find(|t| t.jobs.len() == 2)
        .map(|t| t.jobs[0].key.clone())
        .unwrap()
}

fn states_target(f: &Fixture, cases: u32, watch: &Arc<Mutex<(Instant, String)>>) -> Counts {
    // One short epoch from the state: what a chain step does first.
    let mut config = f.config.clone();
    config.t_end = 0.05;
    config.epoch = 0.05;
    config.observe = None;
    fuzz("state", cases, bin_case(), watch, |case, counts| {
        let bytes = mutate_state(&f.state, case);
        decode_and_run(State::from_bytes(&bytes), counts, |s| {
            run_briefly(&config, Start::FromState(s))
        })
    })
}

/// A mutated blob decoded: refused with a reason, or run from; a run refused with a reason, or
/// accepted.
fn decode_and_run<T, E: std::fmt::Display>(
    decoded: Result<T, E>,
    counts: &mut Counts,
    run: impl FnOnce(T) -> anyhow::Result<()>,
) -> Result<(), TestCaseError> {
    match decoded {
        Err(e) => {
            counts.refused += 1;
            prop_assert!(e.to_string().len() > 10, "refused without a reason: {e}");
        }
        Ok(s) => match run(s) {
            Ok(()) => counts.accepted += 1,
            Err(e) => {
                counts.refused += 1;
                let msg = format!("{e:#}");
                prop_assert!(msg.len() > 10, "refused without a reason: {}", msg);
            }
        },
    }
    Ok(())
}

fn checkpoints_target(f: &Fixture, cases: u32, watch: &Arc<Mutex<(Instant, String)>>) -> Counts {
    // The rest of the run from the checkpoint (t = 0.25) to 0.5: one epoch, measured.
    let mut config = f.config.clone();
    config.t_end = 0.5;
    fuzz(
        "checkpoint",
        cases,
        checkpoint_case(),
        watch,
        |(case, fix), counts| {
            let bytes = mutate_checkpoint(&f.checkpoint, case, *fix);
            decode_and_run(Checkpoint::from_bytes(&bytes), counts, |c| {
                run_briefly(&config, Start::Resume(c))
            })
        },
    )
}

/// A copy of the fixture's planned database (nothing ingested), at `to`.
fn copy_db(f: &Fixture, to: &Path) -> PathBuf {
    let shm = PathBuf::from(format!("{}-shm", to.display()));
    for p in [to.to_path_buf(), sweep::db::wal_path(to), shm] {
        let _ = std::fs::remove_file(p);
    }
    std::fs::write(to, f.planned_db()).unwrap();
    to.to_path_buf()
}

/// Runs every target `per_target(name, default)` times and prints what each gave.
fn run_targets(per_target: impl Fn(&str, u32) -> u32 + Send + 'static) {
    with_watchdog(move |watch| {
        let f = fixture();
        let tmp = files::memory_tempdir();
        let scratch = Scratch(tmp.path().join("scratch"));
        let mut total = 0;
        let t0 = Instant::now();
        for (name, default) in CASES {
            let n = per_target(name, default);
            let t = Instant::now();
            let c = match name {
                "result" => results_target(f, n, &watch, &scratch),
                "failure" => failures_target(f, n, &watch, &scratch),
                "manifest" => manifests_target(f, n, &watch, &scratch),
                "state" => states_target(f, n, &watch),
                _ => checkpoints_target(f, n, &watch),
            };
            total += n as u64;
            eprintln!(
                "fuzz {name}: {n} inputs, {} accepted, {} refused, {:.2} s",
                c.accepted,
                c.refused,
                t.elapsed().as_secs_f64()
            );
            assert!(
                c.accepted > 0 && c.refused > 0,
                "{name}: both outcomes occur ({c:?})"
            );
        }
        eprintln!(
            "fuzz files: {total} inputs in {:.1} s",
            t0.elapsed().as_secs_f64()
        );
    });
}

#[test]
fn mutated_records_manifests_states_and_checkpoints_give_no_panic_or_hang_and_refusals_touch_nothing(
) {
    run_targets(|_, n| n);
}

/// The long run: `SWEEP_FUZZ_SCALE` times the inputs of `cargo test` (default 100: 10^6 inputs;
/// docs/INPUT.md has its measured time).
#[test]
#[ignore]
fn long() {
    let scale: u32 = std::env::var("SWEEP_FUZZ_SCALE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(100);
    run_targets(move |_, n| n * scale);
}
