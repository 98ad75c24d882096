//! The engine benchmark behind `sweep bench`: collisions and events per second on fixed cases,
//! as medians over repeats (this machine is shared and noisy; compare ratios within one run).

use std::f64::consts::PI;
use std::time::Instant;

use serde::Serialize;

use crate::engine::queue::{EventQueue, LazyHeap, TournamentTree};
use crate::engine::{self, EventTally, Lateral, NoObserver, Scene};

/// One benchmark case.
#[derive(Clone, Debug)]
pub struct Case {
    pub name: String,
    pub scene: Scene,
    pub temperature: f64,
    /// Seed of the initial placement and velocities.
    pub seed: u64,
    /// Simulated time run before timing starts.
    pub warmup: f64,
    /// Simulated time timed.
    pub timed: f64,
    pub epoch: f64,
}

/// One measured row (the JSON keys are stable for scripts).
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub name: String,
    pub queue: String,
    pub n: usize,
    pub area_fraction: f64,
    pub periodic: bool,
    pub collisions: u64,
    pub events: u64,
    pub wall_s: f64,
    pub collisions_per_s: f64,
    pub events_per_s: f64,
    /// Wall seconds of every repeat (the figures above are from the median one).
    pub repeats_wall_s: Vec<f64>,
    /// The timed interval's events by kind (deterministic: the same in every repeat). None
    /// where the row was timed through `run()`, which does not expose them.
    pub tally: Option<EventTally>,
}

/// Elastic disks in a fully periodic box, no gravity, timed over `timed_collisions_per_disk`
/// collisions per disk after a warm-up of one epoch.
pub fn periodic_case(n: usize, phi: f64, timed_collisions_per_disk: f64) -> Case {
    // At T = 1 the collision rate per disk is about 2 sqrt(pi) n sigma g(sigma) (Enskog);
    // time enough for the requested number of collisions per disk.
    let density = phi * 4.0 / PI;
    let g_contact = (1.0 - 7.0 * phi / 16.0) / (1.0 - phi).powi(2);
    let rate = 2.0 * PI.sqrt() * density * g_contact;
    let per_collision = 2.0 / rate;
    // NOTE: the epoch is the same number of collisions per disk at every N. Each boundary
    // rebuilds everything (about one prediction per disk) and renumbers the disks by cell, so
    // its length trades rebuild cost against memory locality (disks drift from their sorted
    // order); epochs scaled with the timed length, as they once were, gave each N a different
    // mix. Measured trade-off in docs/PERFORMANCE.md (SWEEP_EPOCH_COLLISIONS overrides it).
    let per_epoch = env_override("SWEEP_EPOCH_COLLISIONS").unwrap_or(PERIODIC_EPOCH_COLLISIONS);
    let epoch = per_epoch * per_collision;
    // Whole epochs: the timed interval starts at the end of the warm-up epoch.
    let timed = (timed_collisions_per_disk / per_epoch).ceil().max(1.0) * epoch;
    Case {
        name: format!("periodic-elastic n={n} phi={phi}"),
        scene: Scene::periodic_box(n, phi, 1.0),
        temperature: 1.0,
        seed: 1,
        warmup: epoch,
        timed,
        epoch,
    }
}

/// Epoch length of the periodic cases, in collisions per disk (`per_collision` units).
pub const PERIODIC_EPOCH_COLLISIONS: f64 = 10.0;

/// The paper's driven scene: a box of side `l` on a base with A = 0.5, omega = 50.
pub fn driven_case(name: &str, n: usize, lx: f64, lz: f64, g: f64, r: f64, timed: f64) -> Case {
    Case {
        name: name.to_string(),
        scene: Scene::builder(lx, lz)
            .gravity(g)
            .disks(n)
            .restitution(r)
            .velocity_law()
            .vibrating(0.5, 50.0, 0.0)
            .build(),
        temperature: 50.0,
        seed: 1,
        warmup: 5.0,
        timed,
        epoch: 1.0,
    }
}

/// A scene file's run as a case: its scene, seed and initial temperature, timed from t = 0 to
/// its `run.t_end` in its epochs (what `sweep simulate` runs, without the observables).
pub fn scene_case(config: &crate::config::RunConfig) -> Case {
    Case {
        name: config.name.clone(),
        scene: config.scene.clone(),
        temperature: config.temperature,
        seed: config.seed,
        warmup: 0.0,
        timed: config.t_end,
        epoch: config.epoch,
    }
}

/// The sizes of `sweep bench --scaling`: elastic disks at area fraction 0.3, N from 10^4 to
/// 10^6 (`quick`: up to 10^5, one epoch each).
pub fn scaling_cases(quick: bool) -> Vec<Case> {
    let sizes: &[usize] = if quick {
        &[10_000, 30_000, 100_000]
    } else {
        &[10_000, 30_000, 100_000, 300_000, 1_000_000]
    };
    sizes
        .iter()
        .map(|&n| periodic_case(n, 0.3, if quick { 1.0 } else { 20.0 }))
        .collect()
}

/// One line of the scaling table: the cost per collision at `n` against the smallest size.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScalingRow {
    pub n: usize,
    pub ns_per_collision: f64,
    /// Cost per collision over the cost at the smallest N.
    pub cost_ratio: f64,
    /// ln N / ln N_0: the ratio allowed by a cost that grows as log N.
    pub log_n_ratio: f64,
}

/// The cost per collision of each row, relative to the first (the smallest N).
pub fn scaling_table(rows: &[Row]) -> Vec<ScalingRow> {
    let Some(first) = rows.first() else {
        return vec![];
    };
    let cost = |r: &Row| 1e9 / r.collisions_per_s;
    rows.iter()
        .map(|r| ScalingRow {
            n: r.n,
            ns_per_collision: cost(r),
            cost_ratio: cost(r) / cost(first),
            log_n_ratio: (r.n as f64).ln() / (first.n as f64).ln(),
        })
        .collect()
}

/// The cases of `sweep bench` (`quick` shortens them for a smoke run).
pub fn standard_cases(quick: bool, large: bool) -> Vec<Case> {
    let k = if quick { 0.1 } else { 1.0 };
    let mut cases = vec![
        periodic_case(10_000, 0.3, 100.0 * k),
        periodic_case(10_000, 0.6, 100.0 * k),
        periodic_case(100_000, 0.3, 20.0 * k),
        periodic_case(100_000, 0.6, 20.0 * k),
    ];
    if large {
        cases.push(periodic_case(1_000_000, 0.3, 10.0 * k));
    }
    cases.push(driven_case(
        "paper reference (N=1800, L=113, g=1, r=0.96)",
        1800,
        113.0,
        113.0,
        1.0,
        0.96,
        10.0 * k,
    ));
    cases.push(driven_case(
        "dense high gravity (N=18000, L=375x250, g=28, r=0.991)",
        18_000,
        375.0,
        250.0,
        28.0,
        0.991,
        2.0 * k,
    ));
    cases
}

/// The value of environment variable `name`, for the overrides that measure a choice of the
/// engine; unset or unparsable: None (the default stands).
fn env_override<T: std::str::FromStr>(name: &str) -> Option<T> {
    std::env::var(name).ok().and_then(|s| s.parse().ok())
}

/// What one timed run measured.
#[derive(Clone, Copy)]
struct Timed {
    collisions: u64,
    events: u64,
    wall_s: f64,
    tally: EventTally,
}

fn run_once<Q: EventQueue + 'static>(case: &Case) -> anyhow::Result<Timed> {
    let state = engine::initial_state(&case.scene, case.seed, case.temperature)?;
    // SWEEP_CELL_WIDTH (in diameters) overrides the automatic cell width, to measure its effect.
    let cell_width = env_override("SWEEP_CELL_WIDTH");
    // SWEEP_BRANCH_FREE_BELOW (a number of disks) overrides where the neighbour scan switches
    // to branches (0: branches everywhere), to measure the choice.
    let defaults = engine::EngineOptions::default();
    let branch_free_below =
        env_override("SWEEP_BRANCH_FREE_BELOW").unwrap_or(defaults.branch_free_below);
    // SWEEP_PREFETCH_FROM (a number of disks) overrides where the event loop starts to
    // prefetch the next event's disk.
    let prefetch_from = env_override("SWEEP_PREFETCH_FROM").unwrap_or(defaults.prefetch_from);
    let opts = engine::EngineOptions {
        epoch: case.epoch,
        cell_width,
        branch_free_below,
        prefetch_from,
        ..defaults
    };
    let mut e = engine::build_with_queue::<Q>(&case.scene, state, opts)?;
    e.advance_to(case.warmup, &mut NoObserver)?;
    let (c0, ev0, tally0) = (e.accounts().collisions(), e.events(), *e.tally());
    let t = Instant::now();
    e.advance_to(case.warmup + case.timed, &mut NoObserver)?;
    let wall_s = t.elapsed().as_secs_f64();
    Ok(Timed {
        collisions: e.accounts().collisions() - c0,
        events: e.events() - ev0,
        wall_s,
        tally: e.tally().since(&tally0),
    })
}

/// Runs `case` `repeats` times with queue `Q` and reports the median repeat.
pub fn measure<Q: EventQueue + 'static>(
    case: &Case,
    queue: &str,
    repeats: usize,
) -> anyhow::Result<Row> {
    let mut runs = (0..repeats.max(1))
        .map(|_| run_once::<Q>(case))
        .collect::<anyhow::Result<Vec<_>>>()?;
    runs.sort_by(|a, b| a.wall_s.total_cmp(&b.wall_s));
    let walls: Vec<f64> = runs.iter().map(|r| r.wall_s).collect();
    let Timed {
        collisions,
        events,
        wall_s,
        tally,
    } = runs[runs.len() / 2];
    Ok(Row {
        name: case.name.clone(),
        queue: queue.to_string(),
        n: case.scene.n(),
        area_fraction: case.scene.area_fraction(),
        periodic: case.scene.lateral == Lateral::Periodic,
        collisions,
        events,
        wall_s,
        collisions_per_s: collisions as f64 / wall_s,
        events_per_s: events as f64 / wall_s,
        repeats_wall_s: walls,
        tally: Some(tally),
    })
}

/// Measures with the default queue (the 8-ary tournament tree).
pub fn measure_default(case: &Case, repeats: usize) -> anyhow::Result<Row> {
    measure::<TournamentTree<8>>(case, "tournament-8", repeats)
}

/// Measures with the other queues, for `sweep bench --queues`.
pub fn measure_alternatives(case: &Case, repeats: usize) -> anyhow::Result<Vec<Row>> {
    Ok(vec![
        measure::<TournamentTree<2>>(case, "tournament-2", repeats)?,
        measure::<TournamentTree<4>>(case, "tournament-4", repeats)?,
        measure::<TournamentTree<16>>(case, "tournament-16", repeats)?,
        measure::<LazyHeap>(case, "lazy-heap", repeats)?,
    ])
}

/// How the measurement layer costs: the same scene run by the bare engine, through `run::run`
/// with no observables, and through `run::run` with every observable on.
pub fn overhead_rows(repeats: usize, quick: bool) -> anyhow::Result<Vec<Row>> {
    use crate::config::RunConfig;
    use crate::observe::ObservablesSpec;
    use crate::run::{run, RunControl, RunOutcome, Start};
    let t = if quick { 2.0 } else { 100.0 };
    let case = driven_case(
        "paper reference, bare engine",
        1800,
        113.0,
        113.0,
        1.0,
        0.96,
        t,
    );
    let bare = measure_default(
        &Case {
            warmup: 0.0,
            ..case.clone()
        },
        repeats,
    )?;
    let spec = |on: bool| -> ObservablesSpec {
        let text = format!(
            "window = [0.0, {t}]\nfields = {on}\ncirculation = {on}\nrolls = {on}\nseries = {on}\n"
        );
        toml::from_str(&text).expect("a valid [observe] table")
    };
    let mut rows = vec![bare];
    for (name, observe) in [
        ("paper reference, run() with no observables", None),
        (
            "paper reference, run() with all observables",
            Some(spec(true)),
        ),
    ] {
        let config = RunConfig {
            name: name.into(),
            scene: case.scene.clone(),
            seed: 1,
            temperature: case.temperature,
            t_end: t,
            epoch: case.epoch,
            check: false,
            observe,
        };
        let mut runs = vec![];
        for _ in 0..repeats.max(1) {
            let started = Instant::now();
            let out = RunControl::unattended(|c| run(&config, Start::Fresh, c))?;
            let wall = started.elapsed().as_secs_f64();
            let RunOutcome::Finished(r) = out else {
                anyhow::bail!("interrupted")
            };
            runs.push((r.summary.collisions, r.summary.events, wall));
        }
        runs.sort_by(|a, b| a.2.total_cmp(&b.2));
        let (collisions, events, wall_s) = runs[runs.len() / 2];
        rows.push(Row {
            name: name.into(),
            queue: "tournament-8".into(),
            n: case.scene.n(),
            area_fraction: case.scene.area_fraction(),
            periodic: false,
            collisions,
            events,
            wall_s,
            collisions_per_s: collisions as f64 / wall_s,
            events_per_s: events as f64 / wall_s,
            repeats_wall_s: runs.iter().map(|r| r.2).collect(),
            tally: None,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(n: usize, collisions_per_s: f64) -> Row {
        Row {
            name: format!("n={n}"),
            queue: "tournament-8".into(),
            n,
            area_fraction: 0.3,
            periodic: true,
            collisions: 1000,
            events: 2000,
            wall_s: 1000.0 / collisions_per_s,
            collisions_per_s,
            events_per_s: 2.0 * collisions_per_s,
            repeats_wall_s: vec![],
            tally: None,
        }
    }

    #[test]
    fn scaling_is_relative_to_the_smallest_size() {
        let t = scaling_table(&[row(10_000, 2e6), row(100_000, 1e6), row(1_000_000, 5e5)]);
        assert_eq!(t.len(), 3);
        assert_eq!(t[0].ns_per_collision, 500.0);
        assert_eq!(t[0].cost_ratio, 1.0);
        assert_eq!(t[0].log_n_ratio, 1.0);
        assert_eq!(t[1].cost_ratio, 2.0);
        assert!((t[1].log_n_ratio - 1.25).abs() < 1e-12);
        assert_eq!(t[2].cost_ratio, 4.0);
        assert!((t[2].log_n_ratio - 1.5).abs() < 1e-12);
        assert!(scaling_table(&[]).is_empty());
    }

    #[test]
    fn a_scene_file_is_timed_from_its_start_with_its_events_by_kind() {
        let text = "gravity = 1.0\n[box]\nlx = 30.0\nlz = 40.0\nlateral = \"fixed\"\n\
                    [base]\nkind = \"vibrating\"\namplitude = 0.5\nomega = 50.0\n\
                    [[species]]\ndiameter = 1.0\nmass = 1.0\ncount = 150\n\
                    [restitution]\nr11 = 0.9\n[init]\nseed = 4\ntemperature = 20.0\n\
                    [run]\nt_end = 3.0\nepoch = 0.5\n";
        let config = crate::config::SceneFile::parse(text)
            .unwrap()
            .into_run()
            .unwrap();
        let case = scene_case(&config);
        assert_eq!(
            (
                case.seed,
                case.temperature,
                case.warmup,
                case.timed,
                case.epoch
            ),
            (4, 20.0, 0.0, 3.0, 0.5)
        );
        let r = measure_default(&case, 1).unwrap();
        let t = r.tally.expect("an engine row has its tally");
        // Every event is counted once by kind, and the collisions are the row's.
        assert_eq!(t.events(), r.events);
        assert_eq!(t.pair + t.floor + t.wall + t.lid, r.collisions);
        assert!(t.floor > 0 && t.crossing > 0, "{t:?}");
        // The boundaries at 0.5, 1, ..., 3 (the build's own predictions precede the timing).
        assert_eq!(t.rebuild_predictions, 6 * 150);
        assert!(serde_json::to_value(&r).unwrap()["tally"]["crossing"].is_u64());
    }

    #[test]
    fn a_measured_case_counts_its_collisions_and_keeps_the_json_keys() {
        let case = periodic_case(400, 0.3, 2.0);
        let r = measure_default(&case, 1).unwrap();
        // Two collisions per disk are requested (rounded up to whole epochs of ten):
        // about 400 * 10 / 2 pair collisions, each involving two disks.
        assert!(
            r.collisions > 1000 && r.collisions < 4000,
            "{}",
            r.collisions
        );
        assert!(r.events >= r.collisions);
        assert_eq!((r.n, r.periodic), (400, true));
        assert!((r.area_fraction - 0.3).abs() < 1e-12);
        let json = serde_json::to_value(&r).unwrap();
        for key in [
            "name",
            "n",
            "area_fraction",
            "periodic",
            "collisions",
            "events",
            "wall_s",
            "collisions_per_s",
            "events_per_s",
        ] {
            assert!(json.get(key).is_some(), "missing `{key}`");
        }
    }
}
