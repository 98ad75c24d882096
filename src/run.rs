//! One run of one scene: engine plus measurements, epoch by epoch, with checkpoints, cancellation
//! and progress; the summary that `sweep simulate` prints and the orchestrator stores.
//!
//! Determinism: the same `RunConfig` and `Start` give the same bits in `RunReport` (wall-clock
//! fields excepted), and a run resumed from a `Checkpoint` gives the same bits as one that was
//! never interrupted, because checkpoints are taken only at epoch boundaries and carry the
//! measurement accumulators with the engine state.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use serde::{Deserialize, Serialize};

use crate::config::RunConfig;
use crate::engine::{
    self, impulse_rate, virial_pressure, Accounts, Dynamics, EngineOptions, Lateral, NoObserver,
    Observer, Scene, State, StateError, Vertical,
};
use crate::observe::{BoxGeometry, Measurement, MeasurementReport};
use crate::params::Dimensionless;

/// Where a run starts.
pub enum Start {
    /// From the scene's seeded initial state.
    Fresh,
    /// From another run's final state (a chain step); the clock restarts at 0.
    FromState(State),
    /// From a checkpoint of this same run.
    Resume(Checkpoint),
}

/// Bookkeeping of a run that a checkpoint must carry besides the engine state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Ledger {
    /// Accounts and total energy when the run started.
    accounts0: Accounts,
    energy0: f64,
    /// Events of the run up to the checkpoint.
    events_before: u64,
    /// Wall seconds of earlier legs.
    wall_before: f64,
    /// Largest overlap of earlier legs.
    overlap_before: f64,
}

/// A run interrupted at an epoch boundary: enough to finish it exactly.
#[derive(Clone, Debug)]
pub struct Checkpoint {
    state: State,
    ledger: Ledger,
    measurement: Option<Measurement>,
}

const CHECKPOINT_MAGIC: &[u8; 4] = b"SWCK";

impl Checkpoint {
    /// Simulated time of the checkpoint.
    pub fn time(&self) -> f64 {
        self.state.time
    }

    pub fn state(&self) -> &State {
        &self.state
    }

    /// Layout: magic, u64 length of the state blob, the state blob (itself checksummed), then
    /// the JSON of the ledger and measurement, then a CRC32 of everything before it.
    pub fn to_bytes(&self) -> Vec<u8> {
        let state = self.state.to_bytes();
        let rest =
            serde_json::to_vec(&(&self.ledger, &self.measurement)).expect("checkpoint serialises");
        let mut b = Vec::with_capacity(16 + state.len() + rest.len());
        b.extend_from_slice(CHECKPOINT_MAGIC);
        b.extend_from_slice(&(state.len() as u64).to_le_bytes());
        b.extend_from_slice(&state);
        b.extend_from_slice(&rest);
        let crc = crc32fast::hash(&b);
        b.extend_from_slice(&crc.to_le_bytes());
        b
    }

    pub fn from_bytes(b: &[u8]) -> Result<Checkpoint, StateError> {
        if b.len() < 16 || &b[..4] != CHECKPOINT_MAGIC {
            return Err(StateError::BadMagic);
        }
        let (body, tail) = b.split_at(b.len() - 4);
        let stored = u32::from_le_bytes(tail.try_into().unwrap());
        let computed = crc32fast::hash(body);
        if stored != computed {
            return Err(StateError::Checksum { stored, computed });
        }
        let len = u64::from_le_bytes(body[4..12].try_into().unwrap());
        let end = usize::try_from(len)
            .ok()
            .and_then(|l| l.checked_add(12))
            .filter(|&e| e <= body.len())
            .ok_or_else(|| {
                StateError::Malformed(format!(
                    "checkpoint truncated: its state of {len} bytes is longer than the {} bytes \
                     that follow",
                    body.len() - 12
                ))
            })?;
        let state = State::from_bytes(&body[12..end])?;
        let (ledger, measurement): (Ledger, Option<Measurement>) =
            serde_json::from_slice(&body[end..])
                .map_err(|e| StateError::Malformed(format!("checkpoint bookkeeping: {e}")))?;
        Ok(Checkpoint {
            state,
            ledger,
            measurement,
        })
    }
}

/// What a running job reports now and then.
#[derive(Clone, Debug)]
pub struct Progress {
    pub t: f64,
    pub t_end: f64,
    pub events: u64,
    pub events_per_s: f64,
}

/// How the caller steers a run.
pub struct RunControl<'a> {
    /// Wall-clock interval between checkpoints (None: no checkpoints).
    pub checkpoint_every: Option<Duration>,
    pub on_checkpoint: &'a mut dyn FnMut(&Checkpoint) -> anyhow::Result<()>,
    /// Checked at every epoch boundary; when set the run stops with a checkpoint.
    pub cancel: &'a AtomicBool,
    pub on_progress: &'a mut dyn FnMut(&Progress),
}

impl RunControl<'_> {
    /// Runs to the end with no checkpoints, cancellation or progress.
    pub fn unattended<T>(f: impl FnOnce(&mut RunControl<'_>) -> T) -> T {
        let never = AtomicBool::new(false);
        let mut ck = |_: &Checkpoint| Ok(());
        let mut pr = |_: &Progress| {};
        let mut c = RunControl {
            checkpoint_every: None,
            on_checkpoint: &mut ck,
            cancel: &never,
            on_progress: &mut pr,
        };
        f(&mut c)
    }
}

pub enum RunOutcome {
    Finished(Box<RunReport>),
    Interrupted(Checkpoint),
}

/// Energies at the end of a run and what crossed the system's boundary during it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnergyAccount {
    pub kinetic: f64,
    pub potential: f64,
    /// Energy given by the floor during the run.
    pub injected: f64,
    /// Energy lost in collisions during the run.
    pub dissipated: f64,
    /// (E_end - E_start - injected + dissipated) / (|E_start| + injected + dissipated): zero up to
    /// round-off when every joule is accounted for.
    pub drift_rel: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollisionCounts {
    pub pair: u64,
    pub floor: u64,
    pub wall: u64,
    pub lid: u64,
    pub tc_elastic: u64,
}

/// The physical and dimensionless parameters of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Params {
    pub name: String,
    pub scene: Scene,
    pub seed: u64,
    pub t_end: f64,
    pub epoch: f64,
    #[serde(flatten)]
    pub dimensionless: Dimensionless,
}

/// The JSON summary of a run. Keys are stable for scripts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub params: Params,
    pub phi: Option<f64>,
    /// Phi's standard error (`observe::Estimate::err`): blocking's, or the correlated-series
    /// model's where that is larger.
    pub phi_err: Option<f64>,
    /// Whether `phi_err` is only a lower bound (the window is no longer than Phi's correlation
    /// time, or too short for any estimate but blocking's).
    #[serde(default)]
    pub phi_err_lower_bound: Option<bool>,
    /// Block averaging's error alone, its plateau verdict and its number of blocks: without a
    /// plateau it is a lower bound.
    #[serde(default)]
    pub phi_err_blocking: Option<f64>,
    #[serde(default)]
    pub phi_err_plateau: Option<bool>,
    #[serde(default)]
    pub phi_err_blocks: Option<u64>,
    /// Phi's integrated autocorrelation time (Sokal's, `1/2 + sum_{k>=1} rho_k`) as the model
    /// fitted it, in simulated time.
    #[serde(default)]
    pub phi_tau: Option<f64>,
    pub phi_abs: Option<f64>,
    pub rolls: Option<usize>,
    pub convergence: Vec<crate::observe::ConvergenceRow>,
    pub energy: EnergyAccount,
    /// Collisions of every kind during the run.
    pub collisions: u64,
    pub collisions_by_kind: CollisionCounts,
    pub events: u64,
    pub collisions_per_s: f64,
    pub events_per_s: f64,
    pub wall_s: f64,
    pub max_overlap: f64,
    /// Simulated time reached (t_end, or earlier when the stopping rule was met).
    pub t_reached: f64,
    /// The collision virial of the run: the sum of sigma_ij |J| over its pair collisions.
    pub virial: f64,
    /// The pressure P = (N T + W / (2 t)) / A over the run (`engine::virial_pressure`), where it
    /// is defined: a fully periodic box of elastic disks (no walls, and a constant kinetic
    /// energy N T). None otherwise.
    pub pressure: Option<f64>,
    /// Upward impulse the floor gave to the disks per unit of time over the run (0 without a
    /// floor); with the disks at rest on average, their weight.
    pub floor_impulse_rate: f64,
    /// Downward impulse the lid gave to the disks per unit of time over the run (0 without a lid).
    pub lid_impulse_rate: f64,
}

pub struct RunReport {
    pub summary: Summary,
    pub final_state: State,
    pub measurement: Option<MeasurementReport>,
}

fn engine_options(config: &RunConfig) -> EngineOptions {
    EngineOptions {
        epoch: config.epoch,
        check: config.check,
        ..EngineOptions::default()
    }
}

fn total_energy(e: &dyn Dynamics) -> f64 {
    let en = e.energies();
    en.kinetic + en.potential
}

/// The fastest disk a start state may hold, in units of the scene's speed scale
/// `1 + sqrt(g L_z) + |A omega|`: a real run's disks stay far below it, and a faster one (a
/// damaged state) would need more events per epoch than the engine's budget.
pub const MAX_START_SPEED: f64 = 1e6;

/// What a state from outside the run (a previous chain step's final state, a checkpoint) must
/// be before the engine sees it: at a finite time >= 0 and base phase in [0, 2 pi], every disk
/// inside the box with a finite velocity below `MAX_START_SPEED` scales, every last collision
/// in the past. (The engine checks the disks' number and species.) Refusals name the disk.
pub fn check_start(scene: &Scene, state: &State) -> Result<(), StateError> {
    let unfit = |m: String| Err(StateError::Unfit(m));
    if !(state.time.is_finite() && state.time >= 0.0) {
        return unfit(format!("its time {} is not a finite time >= 0", state.time));
    }
    // NOTE: inclusive of 2 pi: `rem_euclid` of a tiny negative phase rounds to it.
    if !(state.phase.is_finite() && (0.0..=std::f64::consts::TAU).contains(&state.phase)) {
        return unfit(format!(
            "its base phase {} is not in [0, 2 pi]",
            state.phase
        ));
    }
    let (amplitude, omega) = match &scene.vertical {
        engine::Vertical::Walled {
            floor: engine::Floor::Vibrating {
                amplitude, omega, ..
            },
        } => (amplitude.abs(), omega.abs()),
        _ => (0.0, 0.0),
    };
    let z_min = match scene.vertical {
        engine::Vertical::Periodic => 0.0,
        engine::Vertical::Walled { .. } => -amplitude,
    };
    let scale = 1.0 + (scene.gravity.abs() * scene.lz).sqrt() + amplitude * omega;
    let v_max = MAX_START_SPEED * scale;
    for i in 0..state.n() {
        let (x, z, vx, vz) = (state.x[i], state.z[i], state.vx[i], state.vz[i]);
        if !(0.0..=scene.lx).contains(&x) || !(z_min..=scene.lz).contains(&z) {
            return unfit(format!(
                "disk {i} at (x, z) = ({x}, {z}) is outside the box [0, {}] x [{z_min}, {}]",
                scene.lx, scene.lz
            ));
        }
        if !(vx.hypot(vz) <= v_max) {
            return unfit(format!(
                "disk {i} has velocity ({vx}, {vz}), not finite or faster than {v_max:e} \
                 ({MAX_START_SPEED:e} times the scene's speed scale)"
            ));
        }
        let last = state.last_collision[i];
        if !(last <= 0.0) {
            return unfit(format!(
                "disk {i}'s last collision {last} is not in the past (<= 0)"
            ));
        }
    }
    Ok(())
}

/// A checkpoint's measurement is one the run's scene would make, with accumulators of its shapes.
fn check_measurement(config: &RunConfig, m: &Option<Measurement>) -> Result<(), StateError> {
    let unfit = |m: String| StateError::Unfit(format!("its measurement: {m}"));
    match (m, &config.observe) {
        (None, None) => Ok(()),
        (Some(m), Some(spec)) => {
            let fresh = Measurement::new(
                spec,
                BoxGeometry::of_scene(&config.scene),
                &config.scene.species,
                0.0,
            )
            .map_err(|e| unfit(e.to_string()))?;
            m.check_resumable(&fresh).map_err(unfit)
        }
        (Some(_), None) => Err(unfit("the scene observes nothing".into())),
        (None, Some(_)) => Err(unfit("missing, and the scene observes".into())),
    }
}

/// A checkpoint's bookkeeping holds finite, non-negative sums.
fn check_ledger(l: &Ledger) -> Result<(), StateError> {
    for (what, v) in [
        ("wall_before", l.wall_before),
        ("overlap_before", l.overlap_before),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(StateError::Unfit(format!(
                "the checkpoint's `{what}` = {v} is not a finite number >= 0"
            )));
        }
    }
    if !l.energy0.is_finite() {
        return Err(StateError::Unfit(format!(
            "the checkpoint's `energy0` = {} is not finite",
            l.energy0
        )));
    }
    Ok(())
}

/// Runs `config` from `start` until its end, the stopping rule, or cancellation.
pub fn run(
    config: &RunConfig,
    start: Start,
    control: &mut RunControl<'_>,
) -> anyhow::Result<RunOutcome> {
    let (state, ledger, measurement) = match start {
        Start::Fresh => {
            let s = engine::initial_state(&config.scene, config.seed, config.temperature)
                .with_context(|| format!("placing the disks of `{}`", config.name))?;
            (s, None, None)
        }
        Start::FromState(mut s) => {
            s.restart_clock();
            check_start(&config.scene, &s).with_context(|| {
                format!("the previous chain step's final state of `{}`", config.name)
            })?;
            (s, None, None)
        }
        Start::Resume(c) => {
            check_start(&config.scene, &c.state)
                .and_then(|()| check_ledger(&c.ledger))
                .and_then(|()| check_measurement(config, &c.measurement))
                .with_context(|| format!("the checkpoint of `{}`", config.name))?;
            (c.state, Some(c.ledger), c.measurement)
        }
    };
    let mut measurement = match (measurement, &config.observe) {
        (Some(m), _) => Some(m),
        (None, Some(spec)) => Some(
            Measurement::new(
                spec,
                BoxGeometry::of_scene(&config.scene),
                &config.scene.species,
                0.0,
            )
            .with_context(|| format!("setting up the measurements of `{}`", config.name))?,
        ),
        (None, None) => None,
    };
    let options = EngineOptions {
        energy_rows: measurement
            .as_mut()
            .and_then(|m| m.energy_rows(config.scene.gravity)),
        ..engine_options(config)
    };
    let mut engine = engine::build(&config.scene, state, options)?;
    if let Some(l) = &ledger {
        // Snapshots (and so the measurement) see the events of the whole run, not of this leg.
        engine.continue_event_count(l.events_before);
    }
    let ledger = ledger.unwrap_or_else(|| Ledger {
        accounts0: engine.accounts().clone(),
        energy0: total_energy(engine.as_ref()),
        events_before: 0,
        wall_before: 0.0,
        overlap_before: 0.0,
    });
    let t_end = match &config.observe {
        Some(spec) => spec.t_max.unwrap_or(config.t_end).max(config.t_end),
        None => config.t_end,
    };
    let started = Instant::now();
    let mut last_checkpoint = Instant::now();
    let mut last_progress = Instant::now();
    loop {
        let t = engine.time();
        if t >= t_end {
            break;
        }
        if let Some(m) = &measurement {
            if m.target_reached() {
                break;
            }
        }
        let next = (t + config.epoch).min(t_end);
        match measurement.as_mut() {
            Some(m) => engine.advance_to(next, m as &mut dyn Observer),
            None => engine.advance_to(next, &mut NoObserver),
        }
        .with_context(|| format!("simulating `{}` near t = {}", config.name, engine.time()))?;
        let checkpoint = |engine: &dyn Dynamics, measurement: &Option<Measurement>| Checkpoint {
            state: engine.state(),
            ledger: Ledger {
                events_before: engine.events(),
                wall_before: ledger.wall_before + started.elapsed().as_secs_f64(),
                overlap_before: ledger.overlap_before.max(engine.max_overlap()),
                ..ledger.clone()
            },
            measurement: measurement.clone(),
        };
        if engine.at_epoch_boundary() && engine.time() < t_end {
            if control.cancel.load(Ordering::Relaxed) {
                return Ok(RunOutcome::Interrupted(checkpoint(
                    engine.as_ref(),
                    &measurement,
                )));
            }
            if let Some(every) = control.checkpoint_every {
                if last_checkpoint.elapsed() >= every {
                    (control.on_checkpoint)(&checkpoint(engine.as_ref(), &measurement))?;
                    last_checkpoint = Instant::now();
                }
            }
        }
        if last_progress.elapsed() >= Duration::from_millis(200) || engine.time() >= t_end {
            let wall = started.elapsed().as_secs_f64();
            (control.on_progress)(&Progress {
                t: engine.time(),
                t_end,
                events: engine.events(),
                events_per_s: (engine.events() - ledger.events_before) as f64 / wall.max(1e-9),
            });
            last_progress = Instant::now();
        }
    }
    let wall_s = ledger.wall_before + started.elapsed().as_secs_f64();
    let report = measurement.map(|m| m.finish());
    let summary = summarise(config, engine.as_ref(), &ledger, report.as_ref(), wall_s);
    if !summary.energy.drift_rel.is_finite() {
        bail!("the energy account of `{}` is not finite", config.name);
    }
    Ok(RunOutcome::Finished(Box::new(RunReport {
        summary,
        final_state: engine.state(),
        measurement: report,
    })))
}

fn summarise(
    config: &RunConfig,
    engine: &dyn Dynamics,
    ledger: &Ledger,
    m: Option<&MeasurementReport>,
    wall_s: f64,
) -> Summary {
    let a = engine.accounts();
    let a0 = &ledger.accounts0;
    let en = engine.energies();
    let injected = a.injected - a0.injected;
    let dissipated = a.dissipated - a0.dissipated;
    let e_end = en.kinetic + en.potential;
    let scale = ledger.energy0.abs() + injected.abs() + dissipated;
    let drift_rel = if scale > 0.0 {
        (e_end - ledger.energy0 - injected + dissipated) / scale
    } else {
        0.0
    };
    let by_kind = CollisionCounts {
        pair: a.pair_collisions - a0.pair_collisions,
        floor: a.floor_collisions - a0.floor_collisions,
        wall: a.wall_collisions - a0.wall_collisions,
        lid: a.lid_collisions - a0.lid_collisions,
        tc_elastic: a.tc_elastic - a0.tc_elastic,
    };
    let collisions = by_kind.pair + by_kind.floor + by_kind.wall + by_kind.lid;
    let events = engine.events();
    let phi_estimate = m.and_then(|m| m.phi_estimate.as_ref());
    let dt_sample = config.observe.as_ref().map(|o| o.dt_sample);
    // Runs start at t = 0 (a chain step's clock restarts), so the run lasted t_reached.
    let duration = engine.time();
    let virial = a.virial - a0.virial;
    let rate = |now: f64, then: f64| {
        if duration > 0.0 {
            impulse_rate(now - then, duration)
        } else {
            0.0
        }
    };
    let pressure = (has_virial_pressure(&config.scene) && duration > 0.0).then(|| {
        let sc = &config.scene;
        virial_pressure(en.kinetic, virial, duration, sc.lx * sc.lz)
    });
    Summary {
        params: Params {
            name: config.name.clone(),
            scene: config.scene.clone(),
            seed: config.seed,
            t_end: config.t_end,
            epoch: config.epoch,
            dimensionless: Dimensionless::of(&config.scene),
        },
        phi: m.and_then(|m| m.phi),
        phi_err: m.and_then(|m| m.phi_err),
        phi_err_lower_bound: phi_estimate.map(|e| e.lower_bound),
        phi_err_blocking: phi_estimate.map(|e| e.err_blocking),
        phi_err_plateau: phi_estimate.map(|e| e.plateau),
        phi_err_blocks: phi_estimate.map(|e| e.blocks),
        phi_tau: phi_estimate
            .and_then(|e| e.tau_samples)
            .zip(dt_sample)
            .map(|(t, dt)| t * dt),
        phi_abs: m.and_then(|m| m.phi_abs),
        rolls: m.and_then(|m| m.rolls),
        convergence: m.and_then(|m| m.convergence.clone()).unwrap_or_default(),
        energy: EnergyAccount {
            kinetic: en.kinetic,
            potential: en.potential,
            injected,
            dissipated,
            drift_rel,
        },
        collisions,
        collisions_by_kind: by_kind,
        events,
        collisions_per_s: collisions as f64 / wall_s.max(1e-9),
        events_per_s: events as f64 / wall_s.max(1e-9),
        wall_s,
        max_overlap: ledger.overlap_before.max(engine.max_overlap()),
        t_reached: engine.time(),
        virial,
        pressure,
        floor_impulse_rate: rate(a.floor_impulse, a0.floor_impulse),
        lid_impulse_rate: rate(a.lid_impulse, a0.lid_impulse),
    }
}

/// Whether the virial theorem gives the pressure of `scene` from its accounts: a fully periodic
/// box (no wall takes a share of the momentum flux) of elastic disks (the kinetic energy is
/// constant, so its value at the end is its mean over the run).
pub fn has_virial_pressure(scene: &Scene) -> bool {
    scene.lateral == Lateral::Periodic
        && scene.vertical == Vertical::Periodic
        && scene.restitution.iter().all(|&r| r == 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::initial_state;

    fn finished(config: &RunConfig, start: Start) -> RunReport {
        match RunControl::unattended(|c| run(config, start, c)).unwrap() {
            RunOutcome::Finished(r) => *r,
            RunOutcome::Interrupted(_) => panic!("interrupted"),
        }
    }

    fn config(scene: Scene, t_end: f64) -> RunConfig {
        RunConfig {
            name: "test".into(),
            scene,
            seed: 3,
            temperature: 4.0,
            t_end,
            epoch: 1.0,
            check: false,
            observe: None,
        }
    }

    #[test]
    fn pressure_of_two_disks_bouncing_in_a_periodic_box_is_exact() {
        // Two unit disks on a line in a 10 x 10 periodic box, at x = 2 and 4 with vx = +1 and -1:
        // head-on collisions at t = 0.5, 4.5 and 8.5 before t = 10, each with |J| = 2 mu v = 2
        // and sigma = 1, so W = 6; K = 1. P = (K + W / (2 t)) / A = (1 + 0.3) / 100.
        let scene = Scene::builder(10.0, 10.0)
            .disks(2)
            .restitution(1.0)
            .periodic_x()
            .periodic_z()
            .build();
        let state = State::from_disks(
            vec![2.0, 4.0],
            vec![5.0, 5.0],
            vec![1.0, -1.0],
            vec![0.0, 0.0],
            vec![0, 0],
            0.0,
            1,
        );
        let s = finished(&config(scene, 10.0), Start::FromState(state)).summary;
        assert_eq!(s.collisions_by_kind.pair, 3);
        assert!((s.virial - 6.0).abs() < 1e-12, "virial {}", s.virial);
        let p = s.pressure.expect("a periodic elastic box has a pressure");
        assert!((p - 0.013).abs() < 1e-14, "pressure {p}");
        assert_eq!((s.floor_impulse_rate, s.lid_impulse_rate), (0.0, 0.0));
    }

    #[test]
    fn floor_and_lid_impulse_rates_balance_weight_and_momentum_exactly() {
        // Momentum along z: (floor - lid impulse) - M g t = P_z(end) - P_z(start), exactly but
        // for round-off, whatever the state of the gas.
        let scene = Scene::builder(20.0, 12.0)
            .gravity(2.0)
            .species(1.0, 1.0, 40)
            .species(0.7, 0.4, 20)
            .restitution_table(vec![0.9, 0.85, 0.85, 0.8])
            .vibrating(0.3, 20.0, 0.0)
            .build();
        let cfg = config(scene.clone(), 20.0);
        let start = initial_state(&scene, 3, 4.0).unwrap();
        let pz = |s: &State| -> f64 {
            s.vz.iter()
                .zip(&s.species)
                .map(|(v, &k)| v * scene.species[k as usize].mass)
                .sum()
        };
        let p0 = pz(&start);
        let report = finished(&cfg, Start::Fresh);
        let s = &report.summary;
        let t = s.t_reached;
        let weight = (40.0 * 1.0 + 20.0 * 0.4) * 2.0;
        let balance = (s.floor_impulse_rate - s.lid_impulse_rate) * t - weight * t;
        let change = pz(&report.final_state) - p0;
        assert!(s.lid_impulse_rate > 0.0 && s.floor_impulse_rate > weight * 0.5);
        assert!(
            (balance - change).abs() < 1e-9 * weight * t,
            "impulse {balance} vs momentum change {change}"
        );
        assert_eq!(s.pressure, None, "no pressure in a box with walls");
    }

    #[test]
    fn pressure_is_defined_for_periodic_elastic_boxes_only() {
        assert!(has_virial_pressure(&Scene::periodic_box(100, 0.2, 1.0)));
        assert!(!has_virial_pressure(&Scene::periodic_box(100, 0.2, 0.9)));
        let mut walls = Scene::periodic_box(100, 0.2, 1.0);
        walls.lateral = Lateral::Fixed;
        assert!(!has_virial_pressure(&walls));
    }
}
