//! Input: the limits on what scene and sweep files may ask for, the files that cannot be read,
//! flags that mean what they say, output into a closed pipe, the grid axes' one table, r12's
//! default, and job rows filled from the validated configuration.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};

use crate::sweep;

use sweep::config::{read_input, InputError, SceneFile, MAX_INPUT_BYTES};
use sweep::db::Db;
use sweep::plan::{plan_file, plan_text, AxisId, GridSpec, SweepFile, AXES};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A scene of 60 disks that runs in well under a second, observed over [2, 6].
pub const TINY_SCENE: &str = r#"
gravity = 1.0
[box]
lx = 20.0
lz = 20.0
[base]
amplitude = 0.5
omega = 20.0
[[species]]
count = 60
[restitution]
r11 = 0.9
[init]
temperature = 10.0
[run]
t_end = 6.0
epoch = 0.5
[observe]
window = [2.0, 6.0]
grid = [6, 6]
dt_sample = 0.1
circulation = true
"#;

fn refusal(text: &str) -> String {
    match SceneFile::parse(text).unwrap().into_run() {
        Err(e) => e.to_string(),
        Ok(run) => panic!("accepted: {run:?}"),
    }
}

// ----- limits ------------------------------------------------------------------------------------

#[test]
fn a_disk_count_beyond_the_limit_is_refused_before_anything_is_allocated() {
    let text = TINY_SCENE.replace("count = 60", "count = 1000000000000");
    let msg = refusal(&text);
    assert!(
        msg.contains(
            "`species[0].count` = 1000000000000 is out of range: allowed at most 1e8 disks"
        ),
        "{msg}"
    );
}

#[test]
fn a_run_that_would_never_end_is_refused() {
    let forever = TINY_SCENE.replace("t_end = 6.0", "t_end = 1e308");
    let msg = refusal(&forever);
    assert!(msg.contains("`run.t_end` = "), "{msg}");
    assert!(msg.contains("allowed at most 1e6 time units"), "{msg}");
    assert!(msg.contains("--state-in"), "says how to run longer: {msg}");

    let tiny_epochs = TINY_SCENE.replace("epoch = 0.5", "epoch = 1e-300");
    let msg = refusal(&tiny_epochs);
    assert!(
        msg.contains("`run.epoch` = 0.000") && msg.contains("at most 1e7 epochs"),
        "{msg}"
    );

    let t_max = TINY_SCENE.replace("circulation = true", "circulation = true\nt_max = 1e9");
    let msg = refusal(&t_max);
    assert!(
        msg.contains("`observe.t_max` = 1000000000 is out of range: allowed at most 1e6"),
        "{msg}"
    );
    // Up to the limits is allowed (8e6 epochs of 1/8).
    let at_limit = TINY_SCENE
        .replace("t_end = 6.0", "t_end = 1e6")
        .replace("epoch = 0.5", "epoch = 0.125");
    SceneFile::parse(&at_limit).unwrap().into_run().unwrap();
}

#[test]
fn observables_that_would_exhaust_memory_are_refused() {
    let cases = [
        (
            "dt_sample = 0.1",
            "dt_sample = 1e-9",
            "`observe.dt_sample` = 0.000000001 is out of range: allowed >= 4e-7: at most 1e7 \
             snapshots from 2 to 6",
        ),
        (
            "circulation = true",
            "circulation = true\npaths = 1000000000000",
            "`observe.paths` = 1000000000000 is out of range: allowed paths x points_per_circle \
             = 1000000000000 x 64 <= 1e6 points",
        ),
        (
            "circulation = true",
            "circulation = true\nsubwindows = 1000000000000",
            "`observe.subwindows` = 1000000000000 is out of range: allowed at most 10000",
        ),
        (
            "grid = [6, 6]",
            "grid = [6, 100000]",
            "`observe.grid[1]` = 100000 is out of range: allowed 1 to 4096 cells",
        ),
    ];
    for (old, new, expected) in cases {
        let msg = refusal(&TINY_SCENE.replace(old, new));
        assert!(msg.contains(expected), "{new}: {msg}");
    }
    // Within the limits: 8e6 snapshots over [2, 6], and 1e6 path points exactly.
    let at_limit = TINY_SCENE
        .replace("dt_sample = 0.1", "dt_sample = 5e-7")
        .replace("circulation = true", "circulation = true\npaths = 15625");
    SceneFile::parse(&at_limit).unwrap().into_run().unwrap();
}

/// A box far taller or wider than its disks need is planned, not allocated cell by cell: the
/// placement's hash grid widens its cells instead (regression: L_z = 1e8 aborted on a 266 GB
/// allocation, L_x = 1e6 took minutes).
#[test]
fn a_box_far_larger_than_its_disks_is_placed_without_a_grid_per_diameter() {
    for (old, new) in [("lz = 20.0", "lz = 1e8"), ("lx = 20.0", "lx = 1e6")] {
        let text = TINY_SCENE.replace(old, new);
        assert_ne!(text, TINY_SCENE, "{old}");
        let run = SceneFile::parse(&text).unwrap().into_run().unwrap();
        let state = sweep::engine::initial_state(&run.scene, run.seed, run.temperature).unwrap();
        assert_eq!(state.n(), 60);
    }
}

/// A grid at fixed K over a very wide box plans at once although each point holds 1.6e7 disks:
/// a large dilute scene always places, so planning does not place it (regression: L_x = 1e6 at
/// K = 0.071 took seconds a point, a grid of them minutes).
#[test]
fn a_large_dilute_grid_is_planned_without_placing_its_disks() {
    let text = r#"
gravity = 1.0
[sweep]
name = "wide"
[box]
lx = 1e6
lz = 113.0
[[species]]
count = 1800
[restitution]
r11 = 0.96
[run]
t_end = 10.0
[grid]
K = 0.071
R = [1.0, 10.0, 100.0]
"#;
    let plan = sweep::plan::plan_text(text, Path::new("wide.toml")).unwrap();
    assert_eq!(plan.jobs.len(), 3);
    assert!(plan.jobs.iter().all(|j| j.run.scene.n() > 10_000_000));
}

/// A box that cannot hold its disks is refused before any disk is placed (regression: 1e8 disks
/// in the fig. 2 box tried random insertion for minutes before the lattice fallback refused them).
#[test]
fn disks_beyond_the_densest_packing_are_refused_before_placement() {
    let text = TINY_SCENE.replace("count = 60", "count = 100000000");
    let run = SceneFile::parse(&text).unwrap().into_run().unwrap();
    let e = sweep::engine::initial_state(&run.scene, run.seed, run.temperature)
        .expect_err("refused")
        .to_string();
    assert!(
        e.contains("cannot place 100000000 disks") && e.contains("at most 0.9069"),
        "{e}"
    );
}

// ----- files that cannot be read ----------------------------------------------------------------

#[test]
fn files_that_are_not_regular_or_too_large_are_refused_by_path() {
    for path in ["/dev/zero", "/tmp"] {
        let err = read_input(Path::new(path)).unwrap_err();
        assert!(
            matches!(err, InputError::NotRegular { .. }),
            "{path}: {err}"
        );
        assert!(
            err.to_string()
                .starts_with(&format!("cannot read `{path}`: not a regular file")),
            "{err}"
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.toml");
    let mut f = std::fs::File::create(&big).unwrap();
    f.write_all(&vec![b'#'; MAX_INPUT_BYTES as usize + 1])
        .unwrap();
    drop(f);
    let err = read_input(&big).unwrap_err().to_string();
    assert!(
        err.contains(&format!("`{}`: larger than 1048576 bytes", big.display())),
        "{err}"
    );
    // Exactly at the limit is read.
    std::fs::write(&big, vec![b'#'; MAX_INPUT_BYTES as usize]).unwrap();
    assert_eq!(read_input(&big).unwrap().len(), MAX_INPUT_BYTES as usize);
}

#[test]
fn an_unreadable_file_states_its_cause_once() {
    let missing = Path::new("/nonexistent/sweep.toml");
    let err = anyhow::Error::from(plan_file(missing).unwrap_err());
    let chain = format!("{err:#}");
    assert_eq!(
        chain.matches("No such file or directory").count(),
        1,
        "{chain}"
    );
    assert!(chain.contains("`/nonexistent/sweep.toml`"), "{chain}");

    let out = sweep()
        .args(["plan", "--dry-run", "/tmp"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let msg = stderr(&out);
    assert_eq!(
        msg.trim(),
        "error: cannot read `/tmp`: not a regular file (a scene or sweep file is a TOML file)"
    );
}

// ----- flags -------------------------------------------------------------------------------------

fn tiny_scene_file(dir: &Path) -> PathBuf {
    let p = dir.join("tiny-scene.toml");
    std::fs::write(&p, TINY_SCENE).unwrap();
    p
}

/// The number of snapshots in the averaging window, from the summary's last convergence row.
fn window_samples(summary: &[u8]) -> u64 {
    let v: serde_json::Value = serde_json::from_slice(summary).unwrap();
    let rows = v["convergence"].as_array().expect("convergence rows");
    rows.last().unwrap()["samples"].as_u64().unwrap()
}

#[test]
fn t_end_moves_the_end_of_the_averaging_window() {
    let dir = tempfile::tempdir().unwrap();
    let scene = tiny_scene_file(dir.path());
    let run = |extra: &[&str]| {
        let out = sweep()
            .arg("simulate")
            .arg(&scene)
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
        window_samples(&out.stdout)
    };
    // Snapshots every dt = 0.1 over [2, 6], both ends included: 41; with --t-end 10, over
    // [2, 10]: 81. Before, the window stayed [2, 6] whatever --t-end said.
    let (as_written, longer) = (run(&[]), run(&["--t-end", "10"]));
    assert_eq!(as_written, 41, "window [2, 6]");
    assert_eq!(longer, 81, "window [2, 10]");
}

#[test]
fn an_error_caused_by_a_flag_names_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let scene = tiny_scene_file(dir.path());
    let refused = |t_end: &str| {
        let out = sweep()
            .arg("simulate")
            .arg(&scene)
            .args(["--t-end", t_end])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "--t-end {t_end}");
        stderr(&out)
    };
    // Before the window's start: the flag is to blame, not the file.
    let msg = refused("1.5");
    assert!(msg.starts_with("error: `--t-end` = 1.5: "), "{msg}");
    assert!(!msg.contains("in scene file"), "{msg}");
    assert!(msg.contains("must come after its start 2"), "{msg}");
    let msg = refused("1e308");
    assert!(
        msg.starts_with("error: `--t-end` = 1e308: allowed at most 1e6 time units"),
        "{msg}"
    );
    let msg = refused("nan");
    assert!(
        msg.starts_with("error: `--t-end` = NaN: allowed a finite number >= 0"),
        "{msg}"
    );
    // The file's own error blames the file, whatever the flags.
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, TINY_SCENE.replace("r11 = 0.9", "r11 = 1.5")).unwrap();
    let out = sweep()
        .arg("simulate")
        .arg(&bad)
        .args(["--t-end", "10"])
        .output()
        .unwrap();
    let msg = stderr(&out);
    assert!(
        msg.starts_with(&format!(
            "error: in scene file `{}`: `r11` = 1.5",
            bad.display()
        )),
        "{msg}"
    );
}

#[test]
fn a_state_that_is_not_a_file_is_refused_by_its_flag() {
    let dir = tempfile::tempdir().unwrap();
    let scene = tiny_scene_file(dir.path());
    let out = sweep()
        .arg("simulate")
        .arg(&scene)
        .args(["--state-in", "/dev/zero"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        stderr(&out).trim(),
        "error: `--state-in` `/dev/zero`: not a regular file (give a state written by --state-out)"
    );
}

// ----- a closed pipe -----------------------------------------------------------------------------

/// Runs `sweep ARGS` with its stdout a pipe whose reader is already gone, as `| head` leaves it.
fn into_closed_pipe(args: &[&std::ffi::OsStr]) -> Output {
    let mut child = sweep()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    child.wait_with_output().unwrap()
}

#[test]
fn output_into_a_closed_pipe_ends_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let scene = tiny_scene_file(dir.path());
    let sweep_file = data("mono.toml");
    let cases: [Vec<&std::ffi::OsStr>; 2] = [
        vec!["simulate".as_ref(), scene.as_os_str()],
        vec![
            "plan".as_ref(),
            "--dry-run".as_ref(),
            sweep_file.as_os_str(),
        ],
    ];
    for args in cases {
        let out = into_closed_pipe(&args);
        let msg = stderr(&out);
        assert!(!msg.contains("panicked"), "{args:?}: {msg}");
        assert_eq!(out.status.code(), Some(0), "{args:?}: {msg}");
    }
}

// ----- the grid axes' one table ------------------------------------------------------------------

#[test]
fn every_grid_axis_is_named_by_the_one_table() {
    // Every axis of the table parses under its name, and serialises back under it.
    let mut text = String::from("[grid]\n");
    for a in AXES {
        text.push_str(&format!("{} = [1.0]\n", a.name));
    }
    #[derive(serde::Deserialize, serde::Serialize)]
    struct Only {
        grid: GridSpec,
    }
    let parsed: Only = toml::from_str(&text).unwrap();
    assert_eq!(parsed.grid.axes.len(), AXES.len());
    for (i, (id, _)) in parsed.grid.axes.iter().enumerate() {
        assert_eq!(id.name(), AXES[i].name, "in the table's order");
    }
    let json = serde_json::to_value(&parsed.grid).unwrap();
    for a in AXES {
        assert_eq!(json[a.name], serde_json::json!([1.0]), "{}", a.name);
    }
    // An unknown key lists the table's names.
    let err = toml::from_str::<Only>("[grid]\nFr = [1.0]\n")
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("unknown field `Fr`, expected one of `L_x`, `L_z`, `N`"),
        "{err}"
    );
    assert!(err.contains("`R`, `variants`"), "{err}");
    assert_eq!(AxisId::by_name("R").unwrap().name(), "R");

    // `sweep plan --help` lists every axis with its line from the table.
    let out = sweep().args(["plan", "--help"]).output().unwrap();
    let help = String::from_utf8(out.stdout).unwrap();
    for a in AXES {
        assert!(help.contains(a.doc), "--help misses `{}`:\n{help}", a.name);
    }
}

#[test]
fn a_sweep_files_grid_round_trips_through_its_stored_json() {
    let text = std::fs::read_to_string(data("mono.toml")).unwrap();
    let spec: SweepFile = toml::from_str(&text).unwrap();
    let json = serde_json::to_string(&spec).unwrap();
    let back: SweepFile = serde_json::from_str(&json).unwrap();
    assert_eq!(back, spec);
    assert!(!spec.grid.axes.is_empty());
}

// ----- r12's default and the job rows ------------------------------------------------------------

const MIXTURE_SWEEP: &str = r#"
gravity = 1.0
[sweep]
name = "mixture-columns"
[box]
lx = 40.0
lz = 40.0
[base]
amplitude = 0.5
omega = 50.0
[[species]]
count = 80
[[species]]
diameter = 0.5
count = 20
[restitution]
r11 = 0.9
r22 = 0.7
law = "constant"
v0 = 3.0
[run]
t_end = 1.0
[grid]
r = [0.9, 0.95]
"#;

#[test]
fn r12_defaults_to_the_mean_of_r11_and_r22() {
    let scene: SceneFile = toml::from_str(
        &MIXTURE_SWEEP
            .replace("[sweep]\nname = \"mixture-columns\"\n", "")
            .replace("[grid]\nr = [0.9, 0.95]\n", ""),
    )
    .unwrap();
    assert_eq!(scene.restitution.cross(), Some((0.9 + 0.7) / 2.0));
    let run = scene.clone().into_run().unwrap();
    assert_eq!(run.scene.r(0, 1), (0.9 + 0.7) / 2.0);
    let mut given = scene.restitution.clone();
    given.r12 = Some(0.75);
    assert_eq!(given.cross(), Some(0.75));
    given.r22 = None;
    assert_eq!(given.cross(), None, "no r12 without a second species' r22");
}

fn columns(db: &Db, sql: &str) -> Vec<Vec<rusqlite::types::Value>> {
    let mut st = db.conn().prepare(sql).unwrap();
    let n = st.column_count();
    st.query_map([], |r| (0..n).map(|i| r.get(i)).collect())
        .unwrap()
        .map(|r| r.unwrap())
        .collect()
}

#[test]
fn job_rows_hold_the_validated_configuration() {
    use rusqlite::types::Value::{Null, Real};
    let dir = tempfile::tempdir().unwrap();
    let plan = plan_text(MIXTURE_SWEEP, &dir.path().join("mixture.toml")).unwrap();
    let mut db = Db::create(&dir.path().join("sweep.db")).unwrap();
    db.insert_plan(&plan).unwrap();
    let rows = columns(&db, "SELECT r11, r22, r12, v0, law FROM jobs ORDER BY id");
    // r12 follows r11 at its default (r11 + r22) / 2, as the engine's scene has it; v0 is
    // not part of a constant law.
    let text = |s: &str| rusqlite::types::Value::Text(s.into());
    assert_eq!(
        rows,
        vec![
            vec![
                Real(0.9),
                Real(0.7),
                Real((0.9 + 0.7) / 2.0),
                Null,
                text("constant")
            ],
            vec![
                Real(0.95),
                Real(0.7),
                Real((0.95 + 0.7) / 2.0),
                Null,
                text("constant")
            ],
        ]
    );

    // A thermal floor does not vibrate: F_r is infinite, as the schema says, and the row is
    // written (it failed on the NOT NULL F_r before).
    let thermal = MIXTURE_SWEEP.replace(
        "[base]\namplitude = 0.5\nomega = 50.0",
        "[base]\nkind = \"thermal\"\ntemperature = 2.0\namplitude = 0.5\nomega = 50.0",
    );
    let plan = plan_text(&thermal, &dir.path().join("thermal.toml")).unwrap();
    db.insert_plan(&plan).unwrap();
    let rows = columns(
        &db,
        "SELECT F_r, amplitude, omega, base_temperature FROM jobs WHERE base_kind = 'thermal'",
    );
    assert_eq!(rows.len(), 2);
    for r in rows {
        assert_eq!(
            r,
            vec![Real(f64::INFINITY), Real(0.0), Real(0.0), Real(2.0)]
        );
    }
}
