//! Sweep files and planning: a sweep file (`file::SweepFile`, serde) becomes a validated `Plan`,
//! one `PlannedJob` per grid point, seed and chain step, with its dimensionless numbers.
//!
//! How the dimensionless numbers of the paper (section II) become physical parameters, applied
//! in this order after the physical axes and `variants`:
//! - `K` moves N at fixed L_x (and at the base scene's composition): N = round(N_layers L_x /
//!   sigma_1), with N_layers = 2 / (sqrt(pi) K); sigma_1 is the diameter of species 1.
//! - `chi` moves N_2 at fixed N: N_2 = round(chi N), N_1 = N - N_2.
//! - `F_r` moves g at fixed L_z, A, omega: g = F_r (A omega)^2 / (2 L_z).
//! - `R` moves r (= r11) at the realised N_layers: r = 1 - R / (pi N_layers^2); r12 follows when
//!   it is left at its default (r11 + r22) / 2.
//!
//! Every job records the requested numbers and the realised ones (after rounding N and N_2),
//! and for mixtures r_eff (`params::effective_restitution`) and R_eff = pi (1 - r_eff) N_layers^2.
//!
//! A job's identity is the sha256 of its complete scene (seed and observables included, the
//! scene's free-text name excluded) and, in a chain, its predecessor's identity.

pub mod file;

use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;
use sha2::{Digest, Sha256};
use thiserror::Error;

use crate::config::{BaseKind, SceneFile, SpeciesSpec};
use crate::engine::SceneError;
use crate::params;
pub use file::{Axis, ChainSpec, GridSpec, SweepFile, SweepSection};

/// Why a sweep file cannot be planned. Every message names the file, and the key and value.
#[derive(Debug, Error)]
pub enum PlanError {
    #[error("cannot read `{path}`: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("`{path}`: {message}")]
    Syntax { path: PathBuf, message: String },
    #[error("`{path}`: `{key}` = {value}: {reason}")]
    Value {
        path: PathBuf,
        key: String,
        value: String,
        reason: String,
    },
    #[error("`{path}`: point ({point}): {reason}")]
    Point {
        path: PathBuf,
        point: String,
        reason: String,
    },
}

/// The dimensionless numbers of a job as realised (after rounding N and N_2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Numbers {
    #[serde(rename = "R")]
    pub big_r: f64,
    /// None when the base does not vibrate (F_r is infinite) or is not a vibrating base.
    #[serde(rename = "F_r")]
    pub froude: Option<f64>,
    #[serde(rename = "K")]
    pub knudsen: f64,
    pub chi: f64,
    pub n_layers: f64,
    pub r_eff: f64,
    #[serde(rename = "R_eff")]
    pub big_r_eff: f64,
}

/// The dimensionless numbers a grid point asked for (None: not on the grid).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Requested {
    #[serde(rename = "R")]
    pub big_r: Option<f64>,
    #[serde(rename = "F_r")]
    pub froude: Option<f64>,
    #[serde(rename = "K")]
    pub knudsen: Option<f64>,
    pub chi: Option<f64>,
}

/// One job of a plan.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedJob {
    /// sha256 (hex) identity.
    pub key: String,
    pub seed: u64,
    /// The complete scene of this job (its `init.seed` is `seed`).
    pub scene: SceneFile,
    /// Position in its chain: (index into `Plan::chains`, 0-based step).
    pub chain: Option<(usize, usize)>,
    /// Index into `Plan::jobs` of the job whose final state this one starts from.
    pub prev: Option<usize>,
    pub requested: Requested,
    pub numbers: Numbers,
    /// `key = value` of the grid point, for messages and tables.
    pub label: String,
}

/// One hysteresis chain of a plan.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedChain {
    pub key: String,
    pub parameter: String,
    /// Indices into `Plan::jobs`, in order.
    pub jobs: Vec<usize>,
}

/// A validated sweep: every job can be simulated.
#[derive(Clone, Debug)]
pub struct Plan {
    pub name: String,
    pub path: PathBuf,
    /// sha256 of the sweep file's bytes.
    pub content_hash: String,
    pub spec: SweepFile,
    pub jobs: Vec<PlannedJob>,
    pub chains: Vec<PlannedChain>,
}

/// Reads and plans a sweep file.
pub fn plan_file(path: &Path) -> Result<Plan, PlanError> {
    let text = std::fs::read_to_string(path).map_err(|source| PlanError::Read {
        path: path.into(),
        source,
    })?;
    plan_text(&text, path)
}

/// Plans a sweep given its text; `path` names it in messages and locates `scene = "..."`.
pub fn plan_text(text: &str, path: &Path) -> Result<Plan, PlanError> {
    let spec: SweepFile = toml::from_str(text).map_err(|e| PlanError::Syntax {
        path: path.into(),
        message: e.to_string(),
    })?;
    let content_hash = hex_sha256(text.as_bytes());
    let base = base_scene(&spec, path)?;
    let mut planner = Planner {
        path,
        spec: &spec,
        jobs: Vec::new(),
        chains: Vec::new(),
        seen: HashSet::new(),
    };
    planner.plan(&base)?;
    let (jobs, chains) = (planner.jobs, planner.chains);
    Ok(Plan {
        name: spec.sweep.name.clone(),
        path: path.into(),
        content_hash,
        spec,
        jobs,
        chains,
    })
}

/// sha256 as lowercase hex.
pub fn hex_sha256(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    let mut s = String::with_capacity(64);
    for b in digest {
        let _ = write!(s, "{b:02x}");
    }
    s
}

fn base_scene(spec: &SweepFile, path: &Path) -> Result<SceneFile, PlanError> {
    let from_file = match &spec.scene {
        Some(rel) => {
            let scene_path = path.parent().unwrap_or(Path::new(".")).join(rel);
            let text = std::fs::read_to_string(&scene_path).map_err(|source| PlanError::Read {
                path: scene_path.clone(),
                source,
            })?;
            Some(SceneFile::parse(&text).map_err(|e| PlanError::Syntax {
                path: scene_path,
                message: e.to_string(),
            })?)
        }
        None => None,
    };
    let missing = |key: &str| PlanError::Value {
        path: path.into(),
        key: key.into(),
        value: "(missing)".into(),
        reason: "required: give it here or in a base scene with `scene = \"path\"`".into(),
    };
    let f = from_file.as_ref();
    Ok(SceneFile {
        name: Some(spec.sweep.name.clone()),
        box_: spec
            .box_
            .clone()
            .or_else(|| f.map(|f| f.box_.clone()))
            .ok_or_else(|| missing("box"))?,
        gravity: spec
            .gravity
            .or(f.map(|f| f.gravity))
            .ok_or_else(|| missing("gravity"))?,
        base: spec
            .base
            .clone()
            .or_else(|| f.map(|f| f.base.clone()))
            .unwrap_or_default(),
        species: spec
            .species
            .clone()
            .or_else(|| f.map(|f| f.species.clone()))
            .ok_or_else(|| missing("species"))?,
        restitution: spec
            .restitution
            .clone()
            .or_else(|| f.map(|f| f.restitution.clone()))
            .ok_or_else(|| missing("restitution"))?,
        init: spec
            .init
            .clone()
            .or_else(|| f.map(|f| f.init.clone()))
            .unwrap_or_default(),
        run: spec
            .run
            .clone()
            .or_else(|| f.map(|f| f.run.clone()))
            .ok_or_else(|| missing("run"))?,
        observe: spec
            .observe
            .clone()
            .or_else(|| f.and_then(|f| f.observe.clone())),
    })
}

/// The parameters an axis can set, in the order they are applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Key {
    Lx,
    Lz,
    N,
    Amplitude,
    Omega,
    G,
    R11,
    R22,
    R12,
    Sigma2,
    Mass2,
    BaseRestitution,
    BaseTemperature,
    TEnd,
    WindowStart,
    WindowEnd,
    Knudsen,
    Chi,
    Froude,
    BigR,
}

impl Key {
    fn name(self) -> &'static str {
        match self {
            Key::Lx => "L_x",
            Key::Lz => "L_z",
            Key::N => "N",
            Key::Amplitude => "A",
            Key::Omega => "omega",
            Key::G => "g",
            Key::R11 => "r",
            Key::R22 => "r22",
            Key::R12 => "r12",
            Key::Sigma2 => "sigma2",
            Key::Mass2 => "mass2",
            Key::BaseRestitution => "base_restitution",
            Key::BaseTemperature => "T_base",
            Key::TEnd => "t_end",
            Key::WindowStart => "window_start",
            Key::WindowEnd => "window_end",
            Key::Knudsen => "K",
            Key::Chi => "chi",
            Key::Froude => "F_r",
            Key::BigR => "R",
        }
    }

    fn from_chain_name(name: &str) -> Option<Key> {
        match name {
            "r" => Some(Key::R11),
            "g" => Some(Key::G),
            "chi" => Some(Key::Chi),
            "R" => Some(Key::BigR),
            "F_r" => Some(Key::Froude),
            _ => None,
        }
    }

    /// The physical parameter this key moves (keys sharing one conflict).
    fn target(self) -> &'static str {
        match self {
            Key::BigR | Key::R11 => "r11",
            Key::Froude | Key::G => "gravity",
            Key::Knudsen | Key::N => "N",
            k => k.name(),
        }
    }
}

fn grid_axes(g: &GridSpec) -> Vec<(Key, &Axis)> {
    let all = [
        (Key::Lx, &g.lx),
        (Key::Lz, &g.lz),
        (Key::N, &g.n),
        (Key::Amplitude, &g.amplitude),
        (Key::Omega, &g.omega),
        (Key::G, &g.g),
        (Key::R11, &g.r),
        (Key::R22, &g.r22),
        (Key::R12, &g.r12),
        (Key::Sigma2, &g.sigma2),
        (Key::Mass2, &g.mass2),
        (Key::BaseRestitution, &g.base_restitution),
        (Key::BaseTemperature, &g.base_temperature),
        (Key::TEnd, &g.t_end),
        (Key::WindowStart, &g.window_start),
        (Key::WindowEnd, &g.window_end),
        (Key::Knudsen, &g.knudsen),
        (Key::Chi, &g.chi),
        (Key::Froude, &g.froude),
        (Key::BigR, &g.big_r),
    ];
    all.into_iter()
        .filter_map(|(k, a)| a.as_ref().map(|a| (k, a)))
        .collect()
}

struct Planner<'a> {
    path: &'a Path,
    spec: &'a SweepFile,
    jobs: Vec<PlannedJob>,
    chains: Vec<PlannedChain>,
    seen: HashSet<String>,
}

/// A failure at one point: the key it concerns, its value, and why.
struct PointError {
    key: String,
    value: String,
    reason: String,
}

impl Planner<'_> {
    fn value_error(&self, key: &str, value: impl ToString, reason: impl Into<String>) -> PlanError {
        PlanError::Value {
            path: self.path.into(),
            key: key.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    fn plan(&mut self, base: &SceneFile) -> Result<(), PlanError> {
        let spec = self.spec;
        // Axes, each with its values; conflicts between axes moving one parameter are refused.
        let mut axes: Vec<(Key, Vec<f64>)> = Vec::new();
        for (key, axis) in grid_axes(&spec.grid) {
            let values = axis
                .values()
                .map_err(|why| self.value_error(&format!("grid.{}", key.name()), axis, why))?;
            if let Some((other, _)) = axes.iter().find(|(k, _)| k.target() == key.target()) {
                return Err(self.value_error(
                    &format!("grid.{}", key.name()),
                    format!("{values:?}"),
                    format!(
                        "`grid.{}` already moves `{}`; keep one of the two",
                        other.name(),
                        key.target()
                    ),
                ));
            }
            axes.push((key, values));
        }
        let variants: Vec<Option<&toml::Table>> = match &spec.grid.variants {
            Some(v) if v.is_empty() => {
                return Err(self.value_error("grid.variants", "[]", "an empty list"))
            }
            Some(v) => v.iter().map(Some).collect(),
            None => vec![None],
        };
        let seeds = self.seeds(base)?;
        let chain = self.chain_steps(&axes)?;

        // The grid: variants outermost, then the axes in the order above, the last fastest.
        let mut index = vec![0usize; axes.len()];
        let total: usize = axes.iter().map(|(_, v)| v.len()).product();
        for variant in &variants {
            for _ in 0..total {
                let point: Vec<(Key, f64)> = axes
                    .iter()
                    .zip(&index)
                    .map(|((k, v), &i)| (*k, v[i]))
                    .collect();
                for &seed in &seeds {
                    match &chain {
                        None => {
                            let job = self.job(base, *variant, &point, seed, None)?;
                            self.push(job);
                        }
                        Some((param, steps)) => {
                            self.chain(base, *variant, &point, seed, *param, steps)?
                        }
                    }
                }
                // Advance the odometer.
                for d in (0..axes.len()).rev() {
                    index[d] += 1;
                    if index[d] < axes[d].1.len() {
                        break;
                    }
                    index[d] = 0;
                }
            }
        }
        Ok(())
    }

    fn seeds(&self, base: &SceneFile) -> Result<Vec<u64>, PlanError> {
        let s = &self.spec.sweep;
        match (&s.seeds, s.replicas) {
            (Some(_), Some(n)) => {
                Err(self.value_error("sweep.replicas", n, "give `seeds` or `replicas`, not both"))
            }
            (Some(v), None) if v.is_empty() => {
                Err(self.value_error("sweep.seeds", "[]", "an empty list"))
            }
            (Some(v), None) => {
                let mut seen = HashSet::new();
                for &x in v {
                    if !seen.insert(x) {
                        return Err(self.value_error("sweep.seeds", x, "appears twice"));
                    }
                }
                Ok(v.clone())
            }
            (None, Some(0)) => Err(self.value_error("sweep.replicas", 0, "allowed: >= 1")),
            (None, Some(n)) => Ok((0..n).map(|k| base.init.seed.wrapping_add(k)).collect()),
            (None, None) => Ok(vec![base.init.seed]),
        }
    }

    /// The chain's parameter and its sequence of values, checked.
    fn chain_steps(&self, axes: &[(Key, Vec<f64>)]) -> Result<Option<(Key, Vec<f64>)>, PlanError> {
        let Some(c) = &self.spec.chain else {
            return Ok(None);
        };
        let key = Key::from_chain_name(&c.parameter).ok_or_else(|| {
            self.value_error(
                "chain.parameter",
                format!("\"{}\"", c.parameter),
                "a chain may change `r`, `g` or `chi` (or `R`, `F_r`, which move r and g), \
                 never N or the box: each step starts from the previous final state",
            )
        })?;
        if let Some((other, _)) = axes.iter().find(|(k, _)| k.target() == key.target()) {
            return Err(self.value_error(
                "chain.parameter",
                format!("\"{}\"", c.parameter),
                format!(
                    "`grid.{}` also moves `{}`; a parameter is either a grid axis or the chain",
                    other.name(),
                    key.target()
                ),
            ));
        }
        let mut values = c
            .values
            .values()
            .map_err(|why| self.value_error("chain.values", &c.values, why))?;
        if c.both_directions && values.len() > 1 {
            let back: Vec<f64> = values.iter().rev().skip(1).copied().collect();
            values.extend(back);
        }
        Ok(Some((key, values)))
    }

    fn chain(
        &mut self,
        base: &SceneFile,
        variant: Option<&toml::Table>,
        point: &[(Key, f64)],
        seed: u64,
        param: Key,
        steps: &[f64],
    ) -> Result<(), PlanError> {
        let chain_index = self.chains.len();
        let mut indices = Vec::with_capacity(steps.len());
        let mut prev: Option<usize> = None;
        for (pos, &v) in steps.iter().enumerate() {
            let mut p = point.to_vec();
            // The chained key is applied with the others, in its place in the order.
            p.push((param, v));
            p.sort_by_key(|(k, _)| *k as usize);
            let mut job = self.job(
                base,
                variant,
                &p,
                seed,
                prev.map(|i| self.jobs[i].key.as_str()),
            )?;
            if let Some(i) = prev {
                let (a, b) = (&self.jobs[i].scene, &job.scene);
                let n = |s: &SceneFile| s.species.iter().map(|s| s.count).sum::<usize>();
                if n(a) != n(b) || a.box_ != b.box_ {
                    return Err(PlanError::Point {
                        path: self.path.into(),
                        point: job.label.clone(),
                        reason: "a chain step changes N or the box, which a chain may not do"
                            .into(),
                    });
                }
            }
            job.chain = Some((chain_index, pos));
            job.prev = prev;
            let index = self.jobs.len();
            self.seen.insert(job.key.clone());
            self.jobs.push(job);
            indices.push(index);
            prev = Some(index);
        }
        let mut keys = String::new();
        for &i in &indices {
            keys.push_str(&self.jobs[i].key);
        }
        self.chains.push(PlannedChain {
            key: hex_sha256(keys.as_bytes()),
            parameter: self
                .spec
                .chain
                .as_ref()
                .map(|c| c.parameter.clone())
                .unwrap_or_default(),
            jobs: indices,
        });
        Ok(())
    }

    /// Adds an independent job unless an identical one is already planned.
    fn push(&mut self, job: PlannedJob) {
        if self.seen.insert(job.key.clone()) {
            self.jobs.push(job);
        }
    }

    fn job(
        &self,
        base: &SceneFile,
        variant: Option<&toml::Table>,
        point: &[(Key, f64)],
        seed: u64,
        prev_key: Option<&str>,
    ) -> Result<PlannedJob, PlanError> {
        let mut label: Vec<String> = point
            .iter()
            .map(|(k, v)| format!("{} = {v}", k.name()))
            .collect();
        if let Some(v) = variant {
            label.push(format!("variant = {}", toml::Value::Table(v.clone())));
        }
        label.push(format!("seed = {seed}"));
        let label = label.join(", ");
        let point_err = |e: PointError| PlanError::Point {
            path: self.path.into(),
            point: label.clone(),
            reason: format!("`{}` = {}: {}", e.key, e.value, e.reason),
        };
        let mut scene = base.clone();
        if let Some(v) = variant {
            scene = merge_variant(&scene, v).map_err(point_err)?;
        }
        scene.init.seed = seed;
        let mut requested = Requested::default();
        for &(key, value) in point {
            apply(&mut scene, key, value, &mut requested).map_err(point_err)?;
        }
        let numbers = numbers(&scene);
        check_scene(&scene).map_err(point_err)?;
        let key = job_key(&scene, prev_key);
        Ok(PlannedJob {
            key,
            seed,
            scene,
            chain: None,
            prev: None,
            requested,
            numbers,
            label,
        })
    }
}

/// Merges a partial scene (a `grid.variants` entry) into `scene`, table by table.
fn merge_variant(scene: &SceneFile, variant: &toml::Table) -> Result<SceneFile, PointError> {
    fn merge(into: &mut toml::Table, from: &toml::Table) {
        for (k, v) in from {
            match (into.get_mut(k), v) {
                (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
                _ => {
                    into.insert(k.clone(), v.clone());
                }
            }
        }
    }
    let err = |reason: String| PointError {
        key: "grid.variants".into(),
        value: toml::Value::Table(variant.clone()).to_string(),
        reason,
    };
    let mut table = toml::Table::try_from(scene).map_err(|e| err(e.to_string()))?;
    merge(&mut table, variant);
    table
        .try_into::<SceneFile>()
        .map_err(|e| err(e.to_string().trim().to_string()))
}

fn apply(
    scene: &mut SceneFile,
    key: Key,
    v: f64,
    requested: &mut Requested,
) -> Result<(), PointError> {
    let err = |reason: String| PointError {
        key: format!("grid.{}", key.name()),
        value: v.to_string(),
        reason,
    };
    fn second(scene: &mut SceneFile, key: Key, v: f64) -> Result<&mut SpeciesSpec, PointError> {
        scene.species.get_mut(1).ok_or_else(|| PointError {
            key: format!("grid.{}", key.name()),
            value: v.to_string(),
            reason: "needs a second `[[species]]` in the base scene".into(),
        })
    }
    match key {
        Key::Lx => scene.box_.lx = v,
        Key::Lz => scene.box_.lz = v,
        Key::N => set_total(scene, count(v).map_err(err)?),
        Key::Amplitude => scene.base.amplitude = v,
        Key::Omega => scene.base.omega = v,
        Key::G => scene.gravity = v,
        Key::R11 => scene.restitution.r11 = v,
        Key::R22 => scene.restitution.r22 = Some(v),
        Key::R12 => scene.restitution.r12 = Some(v),
        Key::Sigma2 => second(scene, key, v)?.diameter = v,
        Key::Mass2 => second(scene, key, v)?.mass = v,
        Key::BaseRestitution => scene.base.restitution = v,
        Key::BaseTemperature => scene.base.temperature = Some(v),
        Key::TEnd => scene.run.t_end = v,
        Key::WindowStart | Key::WindowEnd => {
            let obs = scene
                .observe
                .as_mut()
                .ok_or_else(|| err("needs an `[observe]` table".into()))?;
            obs.window[if key == Key::WindowStart { 0 } else { 1 }] = v;
        }
        Key::Knudsen => {
            requested.knudsen = Some(v);
            if !(v.is_finite() && v > 0.0) {
                return Err(err("allowed: K > 0".into()));
            }
            let n = params::layers_from_knudsen(v) * scene.box_.lx / scene.species[0].diameter;
            set_total(
                scene,
                count(n).map_err(|why| err(format!("gives N = {n}: {why}")))?,
            );
        }
        Key::Chi => {
            requested.chi = Some(v);
            if !(0.0..=1.0).contains(&v) {
                return Err(err("allowed: 0 <= chi <= 1".into()));
            }
            let n: usize = scene.species.iter().map(|s| s.count).sum();
            let n2 = (v * n as f64).round() as usize;
            second(scene, key, v)?.count = n2;
            scene.species[0].count = n - n2;
        }
        Key::Froude => {
            requested.froude = Some(v);
            if !(v.is_finite() && v > 0.0) {
                return Err(err("allowed: F_r > 0".into()));
            }
            let aw = scene.base.amplitude * scene.base.omega;
            if scene.base.kind != BaseKind::Vibrating || aw == 0.0 {
                return Err(err(
                    "F_r = 2 g L_z / (A omega)^2 needs a vibrating base with A omega > 0".into(),
                ));
            }
            scene.gravity = v * aw * aw / (2.0 * scene.box_.lz);
        }
        Key::BigR => {
            requested.big_r = Some(v);
            let nl = layers_of(scene);
            let r = params::restitution_from_dissipation(v, nl);
            if !(r > 0.0 && r <= 1.0) {
                return Err(err(format!(
                    "gives r = 1 - R / (pi N_layers^2) = {r} at N_layers = {nl:.4}: allowed 0 < r <= 1, \
                     i.e. 0 <= R < {:.4}",
                    params::dissipation(0.0, nl)
                )));
            }
            scene.restitution.r11 = r;
        }
    }
    Ok(())
}

/// A disk count from a real number: rounded, and at least 1.
fn count(n: f64) -> Result<usize, String> {
    if !n.is_finite() || n.round() < 1.0 || n > 1e8 {
        return Err("allowed: 1 <= N <= 1e8 disks".into());
    }
    Ok(n.round() as usize)
}

/// Sets the total number of disks, keeping the composition N_2 / N.
fn set_total(scene: &mut SceneFile, n: usize) {
    let old: usize = scene.species.iter().map(|s| s.count).sum();
    if scene.species.len() == 2 && old > 0 {
        let n2 = ((n as f64) * scene.species[1].count as f64 / old as f64).round() as usize;
        scene.species[1].count = n2.min(n);
        scene.species[0].count = n - n2.min(n);
    } else {
        scene.species[0].count = n;
    }
}

fn layers_of(scene: &SceneFile) -> f64 {
    let n: usize = scene.species.iter().map(|s| s.count).sum();
    params::layers(n as f64, scene.species[0].diameter, scene.box_.lx)
}

/// The realised dimensionless numbers of a scene.
pub fn numbers(scene: &SceneFile) -> Numbers {
    let n: usize = scene.species.iter().map(|s| s.count).sum();
    let n2 = scene.species.get(1).map_or(0, |s| s.count);
    let nl = layers_of(scene);
    let chi = if n > 0 { n2 as f64 / n as f64 } else { 0.0 };
    let r11 = scene.restitution.r11;
    let r_eff = match scene.restitution.r22 {
        Some(r22) if scene.species.len() == 2 => params::effective_restitution(
            r11,
            r22,
            scene.restitution.r12.unwrap_or((r11 + r22) / 2.0),
            chi,
        ),
        _ => r11,
    };
    let fr = params::froude(
        scene.gravity,
        scene.box_.lz,
        scene.base.amplitude,
        scene.base.omega,
    );
    Numbers {
        big_r: params::dissipation(r11, nl),
        froude: (scene.base.kind == BaseKind::Vibrating && fr.is_finite()).then_some(fr),
        knudsen: params::knudsen(nl),
        chi,
        n_layers: nl,
        r_eff,
        big_r_eff: params::dissipation(r_eff, nl),
    }
}

/// Validates a planned scene as the run will: `SceneFile::into_run`, then the engine's own
/// initial placement, so a point too dense to place is refused now rather than at run time.
// NOTE: placement costs ~1 ms per 1000 disks, negligible at plan time.
fn check_scene(scene: &SceneFile) -> Result<(), PointError> {
    let run = scene.clone().into_run().map_err(scene_error)?;
    crate::engine::initial_state(&run.scene, run.seed, run.temperature).map_err(scene_error)?;
    Ok(())
}

fn scene_error(e: SceneError) -> PointError {
    match e {
        SceneError::OutOfRange {
            key,
            value,
            allowed,
        } => PointError {
            key,
            value: value.to_string(),
            reason: format!("out of range: allowed {allowed}"),
        },
        SceneError::TooDense { n, .. } => PointError {
            key: "N".into(),
            value: n.to_string(),
            reason: format!("packing too dense to place: {e}"),
        },
        SceneError::Invalid(why) => PointError {
            key: "scene".into(),
            value: "-".into(),
            reason: why,
        },
    }
}

/// The identity of a job: sha256 of its scene (without the free-text name) and predecessor.
pub fn job_key(scene: &SceneFile, prev_key: Option<&str>) -> String {
    #[derive(Serialize)]
    struct Identity<'a> {
        format: u32,
        scene: &'a SceneFile,
        prev: Option<&'a str>,
    }
    let mut s = scene.clone();
    s.name = None;
    let json = serde_json::to_string(&Identity {
        format: 1,
        scene: &s,
        prev: prev_key,
    })
    .expect("a scene serialises");
    hex_sha256(json.as_bytes())
}

impl Plan {
    /// The job table `sweep plan --dry-run` prints: one line per job.
    pub fn table(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{:>4} {:>8} {:>6} {:>7} {:>6} {:>5} {:>7} {:>7} {:>9} {:>8} {:>9} {:>9} {:>8} {:>8} {:>6} {:>8} {:>8}  requested",
            "#", "key", "seed", "chain", "N", "N2", "L_x", "L_z", "g", "A", "omega", "r", "R", "F_r", "K", "chi", "R_eff"
        );
        for (i, j) in self.jobs.iter().enumerate() {
            let s = &j.scene;
            let n: usize = s.species.iter().map(|s| s.count).sum();
            let n2 = s.species.get(1).map_or(0, |s| s.count);
            let chain = j.chain.map_or("-".to_string(), |(c, p)| format!("{c}:{p}"));
            let fr = j
                .numbers
                .froude
                .map_or("inf".to_string(), |f| format!("{f:.4}"));
            let req = &j.requested;
            let mut asked = Vec::new();
            for (name, v) in [
                ("R", req.big_r),
                ("F_r", req.froude),
                ("K", req.knudsen),
                ("chi", req.chi),
            ] {
                if let Some(v) = v {
                    asked.push(format!("{name}={v}"));
                }
            }
            let _ = writeln!(
                out,
                "{:>4} {:>8} {:>6} {:>7} {:>6} {:>5} {:>7} {:>7} {:>9.5} {:>8} {:>9} {:>9.6} {:>8.3} {:>8} {:>6.4} {:>8.4} {:>8.3}  {}",
                i,
                &j.key[..8],
                j.seed,
                chain,
                n,
                n2,
                s.box_.lx,
                s.box_.lz,
                s.gravity,
                s.base.amplitude,
                s.base.omega,
                s.restitution.r11,
                j.numbers.big_r,
                fr,
                j.numbers.knudsen,
                j.numbers.chi,
                j.numbers.big_r_eff,
                asked.join(" ")
            );
        }
        out
    }
}
