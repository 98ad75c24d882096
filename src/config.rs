//! Scene files (TOML): the raw, serde-parsed form and its conversion into a validated run.
//!
//! Parse, then validate: `SceneFile` mirrors the file; `SceneFile::into_run` checks every value
//! and builds the engine's `Scene` with the run and observation settings. Errors name the key.
//!
//! The limits on what input may ask for (the disk count, the run's length, the size of a scene
//! or sweep file) live here, each stated in the error that enforces it.

use std::io::Read as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::engine::{Floor, Lateral, RestitutionLaw, Scene, SceneError, Vertical};
use crate::observe::ObservablesSpec;

/// The most disks a scene may hold, over all species.
// NOTE: the engine keeps more than 96 bytes per disk (`Disk` 48, `Book` 32, `Link` 16, then the
// queue), so 1e8 disks ask for over 9.6 GB before the first event.
pub const MAX_DISKS: usize = 100_000_000;

/// The longest run a scene may ask for, in simulated time (`run.t_end`, `observe.t_max`).
/// The sweeps in sweeps/ run to t = 150-1000; a longer run continues from its final state
/// (`sweep simulate --state-in`).
pub const MAX_T_END: f64 = 1e6;

/// The most epochs a run may have (`run.t_end / run.epoch`): every epoch boundary rebuilds the
/// cell lists and the queue.
pub const MAX_EPOCHS: f64 = 1e7;

/// The most snapshots an averaging window may take (`observe.window` / `observe.dt_sample`);
/// each costs a pass over every disk.
pub const MAX_SNAPSHOTS: f64 = 1e7;

/// The most points the circulation's paths may have in all (`observe.paths` x
/// `observe.points_per_circle`), and the most sub-windows (`observe.subwindows`).
pub const MAX_PATH_POINTS: usize = 1_000_000;
pub const MAX_SUBWINDOWS: usize = 10_000;

/// The largest scene or sweep file read, in bytes: they are hand-written TOML of a few kB.
pub const MAX_INPUT_BYTES: u64 = 1 << 20;

/// Why an input file (scene or sweep) cannot be read. Each message names the path.
#[derive(Debug, Error)]
pub enum InputError {
    // NOTE: the io::Error is shown in the message and not chained as a source, so that
    // `{:#}` does not print it twice.
    #[error("cannot read `{path}`: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("cannot read `{path}`: not a regular file (a scene or sweep file is a TOML file)")]
    NotRegular { path: PathBuf },
    #[error(
        "cannot read `{path}`: larger than {limit} bytes (a scene or sweep file is a few kB of \
         TOML; give long lists as ranges `{{ from, to, steps }}` or `replicas`)"
    )]
    TooLarge { path: PathBuf, limit: u64 },
}

/// Reads a scene or sweep file as text: a regular file of at most `MAX_INPUT_BYTES`.
pub fn read_input(path: &Path) -> Result<String, InputError> {
    let io = |error| InputError::Io {
        path: path.into(),
        error,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(InputError::NotRegular { path: path.into() });
    }
    let too_large = || InputError::TooLarge {
        path: path.into(),
        limit: MAX_INPUT_BYTES,
    };
    if meta.len() > MAX_INPUT_BYTES {
        return Err(too_large());
    }
    // The file may grow after the check: read one byte past the limit at most.
    let mut text = String::new();
    std::fs::File::open(path)
        .map_err(io)?
        .take(MAX_INPUT_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(io)?;
    if text.len() as u64 > MAX_INPUT_BYTES {
        return Err(too_large());
    }
    Ok(text)
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Free text naming the scene.
    #[serde(default)]
    pub name: Option<String>,
    #[serde(rename = "box")]
    pub box_: BoxSpec,
    /// Gravitational acceleration g (along -z).
    pub gravity: f64,
    #[serde(default)]
    pub base: BaseSpec,
    pub species: Vec<SpeciesSpec>,
    pub restitution: RestitutionSpec,
    #[serde(default)]
    pub init: InitSpec,
    pub run: RunSpec,
    #[serde(default)]
    pub observe: Option<ObservablesSpec>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    pub lx: f64,
    pub lz: f64,
    /// "fixed" (elastic side walls, the default) or "periodic".
    #[serde(default = "default_lateral")]
    pub lateral: Lateral,
}

fn default_lateral() -> Lateral {
    Lateral::Fixed
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BaseKind {
    /// A sinusoidally vibrating base (amplitude 0 is a fixed floor).
    Vibrating,
    /// A fixed floor that re-emits disks from a Maxwellian of `temperature`.
    Thermal,
    /// No floor and no lid: periodic in z (needs gravity = 0).
    Periodic,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseSpec {
    #[serde(default = "default_base_kind")]
    pub kind: BaseKind,
    #[serde(default)]
    pub amplitude: f64,
    #[serde(default)]
    pub omega: f64,
    #[serde(default)]
    pub phase: f64,
    /// Restitution of disk-base collisions in the base's frame.
    #[serde(default = "one")]
    pub restitution: f64,
    /// Temperature of a thermal base.
    #[serde(default)]
    pub temperature: Option<f64>,
}

impl Default for BaseSpec {
    fn default() -> Self {
        BaseSpec {
            kind: BaseKind::Vibrating,
            amplitude: 0.0,
            omega: 0.0,
            phase: 0.0,
            restitution: 1.0,
            temperature: None,
        }
    }
}

fn default_base_kind() -> BaseKind {
    BaseKind::Vibrating
}
fn one() -> f64 {
    1.0
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeciesSpec {
    #[serde(default = "one")]
    pub diameter: f64,
    #[serde(default = "one")]
    pub mass: f64,
    pub count: usize,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LawKind {
    /// alpha(V_n) = 1 - (1 - r)(|V_n|/v0)^(3/4) below v0 (the paper's law; the default).
    Velocity,
    /// alpha = r.
    Constant,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RestitutionSpec {
    pub r11: f64,
    #[serde(default)]
    pub r22: Option<f64>,
    /// Defaults to (r11 + r22) / 2.
    #[serde(default)]
    pub r12: Option<f64>,
    #[serde(default = "default_law")]
    pub law: LawKind,
    /// v0 of the velocity-dependent law; default sqrt(g sigma_ij).
    #[serde(default)]
    pub v0: Option<f64>,
    /// TC cut-off time; absent disables it.
    #[serde(default)]
    pub tc: Option<f64>,
}

impl RestitutionSpec {
    /// r12 of a mixture: as given, or (r11 + r22) / 2 by default. None without `r22`.
    pub fn cross(&self) -> Option<f64> {
        self.r22
            .map(|r22| self.r12.unwrap_or((self.r11 + r22) / 2.0))
    }
}

fn default_law() -> LawKind {
    LawKind::Velocity
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitSpec {
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Temperature of the initial Maxwellian (per species, T = m <v^2>/2 in 2D).
    #[serde(default = "one")]
    pub temperature: f64,
}

impl Default for InitSpec {
    fn default() -> Self {
        InitSpec {
            seed: default_seed(),
            temperature: 1.0,
        }
    }
}

fn default_seed() -> u64 {
    1
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// Simulated time to run.
    pub t_end: f64,
    /// Length of an epoch (all disks synchronised and the queue rebuilt at each boundary).
    #[serde(default = "one")]
    pub epoch: f64,
    /// Verify after every event that no overlap exceeds the tolerance (slow).
    #[serde(default)]
    pub check: bool,
}

/// Checks a run's length `t_end`: finite, >= 0 and at most `MAX_T_END`; the error says what is
/// allowed.
pub fn check_run_length(t_end: f64) -> Result<(), String> {
    if !(t_end.is_finite() && t_end >= 0.0) {
        return Err("a finite number >= 0".into());
    }
    if t_end > MAX_T_END {
        return Err(format!(
            "at most {MAX_T_END:e} time units (1000 times the longest run in sweeps/); continue \
             a longer run from its final state with `sweep simulate --state-in`"
        ));
    }
    Ok(())
}

/// Refuses observables whose sizes would exhaust memory or time (after `validate_spec` has
/// checked each value on its own).
fn check_observe_size(obs: &ObservablesSpec) -> Result<(), SceneError> {
    let oor = |key: &str, value: f64, allowed: String| SceneError::OutOfRange {
        key: format!("observe.{key}"),
        value,
        allowed,
    };
    let [t1, t2] = obs.window;
    let t_last = obs.t_max.unwrap_or(t2).max(t2);
    if (t_last - t1) / obs.dt_sample > MAX_SNAPSHOTS {
        return Err(oor(
            "dt_sample",
            obs.dt_sample,
            format!(
                ">= {}: at most {MAX_SNAPSHOTS:e} snapshots from {t1} to {t_last}",
                show_number((t_last - t1) / MAX_SNAPSHOTS)
            ),
        ));
    }
    if obs.paths.saturating_mul(obs.points_per_circle) > MAX_PATH_POINTS {
        return Err(oor(
            "paths",
            obs.paths as f64,
            format!(
                "paths x points_per_circle = {} x {} <= {MAX_PATH_POINTS:e} points",
                obs.paths, obs.points_per_circle
            ),
        ));
    }
    if obs.subwindows > MAX_SUBWINDOWS {
        return Err(oor(
            "subwindows",
            obs.subwindows as f64,
            format!("at most {MAX_SUBWINDOWS}"),
        ));
    }
    Ok(())
}

/// Refuses a disk count the engine could not allocate, before anything is allocated.
pub(crate) fn check_counts(species: &[SpeciesSpec]) -> Result<(), SceneError> {
    let mut total: usize = 0;
    for (k, s) in species.iter().enumerate() {
        total = total.saturating_add(s.count);
        if total > MAX_DISKS {
            return Err(SceneError::OutOfRange {
                key: format!("species[{k}].count"),
                value: s.count as f64,
                allowed: format!("at most {MAX_DISKS:e} disks in all species together"),
            });
        }
    }
    Ok(())
}

/// A number as a user would write it: 1e308 rather than its 309 digits.
pub fn show_number(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        x.to_string()
    }
}

/// A scene file checked and turned into what a run needs.
#[derive(Clone, Debug, PartialEq)]
pub struct RunConfig {
    pub name: String,
    pub scene: Scene,
    pub seed: u64,
    pub temperature: f64,
    pub t_end: f64,
    pub epoch: f64,
    pub check: bool,
    pub observe: Option<ObservablesSpec>,
}

impl SceneFile {
    /// Parses TOML text; errors carry line and column.
    pub fn parse(text: &str) -> Result<SceneFile, toml::de::Error> {
        toml::from_str(text)
    }

    /// Builds the engine scene from the file's values (without run settings).
    pub fn scene(&self) -> Result<Scene, SceneError> {
        let ns = self.species.len();
        if ns == 0 || ns > 2 {
            return Err(SceneError::Invalid(format!(
                "[[species]] must appear once or twice, not {ns} times"
            )));
        }
        let r11 = self.restitution.r11;
        let restitution = if ns == 1 {
            if self.restitution.r22.is_some() || self.restitution.r12.is_some() {
                return Err(SceneError::Invalid(
                    "`restitution.r22` and `r12` need a second [[species]]".into(),
                ));
            }
            vec![r11]
        } else {
            let (Some(r22), Some(r12)) = (self.restitution.r22, self.restitution.cross()) else {
                return Err(SceneError::Invalid(
                    "`restitution.r22` is required with two species".into(),
                ));
            };
            vec![r11, r12, r12, r22]
        };
        check_counts(&self.species)?;
        let vertical = match self.base.kind {
            BaseKind::Periodic => Vertical::Periodic,
            BaseKind::Vibrating => Vertical::Walled {
                floor: Floor::Vibrating {
                    amplitude: self.base.amplitude,
                    omega: self.base.omega,
                    phase: self.base.phase,
                    restitution: self.base.restitution,
                },
            },
            BaseKind::Thermal => Vertical::Walled {
                floor: Floor::Thermal {
                    temperature: self.base.temperature.ok_or_else(|| {
                        SceneError::Invalid(
                            "`base.temperature` is required for a thermal base".into(),
                        )
                    })?,
                },
            },
        };
        let species = self.species.iter();
        let scene = species
            .fold(Scene::builder(self.box_.lx, self.box_.lz), |b, s| {
                b.species(s.diameter, s.mass, s.count)
            })
            .gravity(self.gravity)
            .restitution_table(restitution)
            .law(match self.restitution.law {
                LawKind::Constant => RestitutionLaw::Constant,
                LawKind::Velocity => RestitutionLaw::VelocityDependent {
                    v0: self.restitution.v0,
                },
            })
            .tc(self.restitution.tc)
            .lateral(self.box_.lateral)
            .vertical(vertical)
            .build();
        scene.validate()?;
        Ok(scene)
    }

    /// Checks everything and returns the run configuration.
    pub fn into_run(self) -> Result<RunConfig, SceneError> {
        let scene = self.scene()?;
        let oor = |key: &str, value: f64, allowed: &str| SceneError::OutOfRange {
            key: key.into(),
            value,
            allowed: allowed.into(),
        };
        let t_end = self.run.t_end;
        check_run_length(t_end).map_err(|allowed| oor("run.t_end", t_end, &allowed))?;
        if let Some(t_max) = self.observe.as_ref().and_then(|o| o.t_max) {
            if t_max > MAX_T_END {
                return Err(oor(
                    "observe.t_max",
                    t_max,
                    &check_run_length(t_max).unwrap_err(),
                ));
            }
        }
        let epoch = self.run.epoch;
        if !(epoch.is_finite() && epoch > 0.0) {
            return Err(oor("run.epoch", epoch, "a finite number > 0"));
        }
        let t_last = self
            .observe
            .as_ref()
            .and_then(|o| o.t_max)
            .unwrap_or(t_end)
            .max(t_end);
        if t_last / epoch > MAX_EPOCHS {
            return Err(oor(
                "run.epoch",
                epoch,
                &format!(
                    ">= {:e}: at most {MAX_EPOCHS:e} epochs of the run's {t_last} time units",
                    t_last / MAX_EPOCHS
                ),
            ));
        }
        if !(self.init.temperature.is_finite() && self.init.temperature >= 0.0) {
            return Err(oor(
                "init.temperature",
                self.init.temperature,
                "a finite number >= 0",
            ));
        }
        if let Some(obs) = &self.observe {
            crate::observe::validate_spec(obs, self.run.t_end)?;
            check_observe_size(obs)?;
        }
        Ok(RunConfig {
            name: self.name.clone().unwrap_or_else(|| "scene".into()),
            scene,
            seed: self.init.seed,
            temperature: self.init.temperature,
            t_end: self.run.t_end,
            epoch: self.run.epoch,
            check: self.run.check,
            observe: self.observe,
        })
    }
}
