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

pub mod axes;
pub mod file;
pub mod point;

use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;
use sha2::{Digest, Sha256};
use thiserror::Error;

use crate::config::{read_input, show_number, InputError, RunConfig, SceneFile};
use crate::engine::SceneError;
use crate::params::{self, Dimensionless};
pub use axes::{AxisDef, AxisId, AXES};
pub use file::{Axis, ChainSpec, GridSpec, SweepFile, SweepSection, MAX_AXIS_POINTS};
pub use point::{plan_point, AtPoint, KeyRefusal, PlannedPoint, Point, Refusal};

/// The most jobs one sweep file may plan (grid points x variants x seeds x chain steps),
/// checked before any point is computed.
pub const MAX_JOBS: usize = 100_000;

/// Why a sweep file cannot be planned. Every message names the file, and the key and value.
#[derive(Debug, Error)]
pub enum PlanError {
    #[error(transparent)]
    Read(#[from] InputError),
    #[error("`{path}`: {message}")]
    Syntax { path: PathBuf, message: String },
    #[error("`{path}`: `{key}` = {value}: {reason}")]
    Value {
        path: PathBuf,
        key: String,
        value: String,
        reason: String,
    },
    #[error(
        "`{path}`: {breakdown} = {jobs} jobs: allowed at most {limit} in one sweep file (split \
         it into several files, each planned on its own)"
    )]
    TooManyJobs {
        path: PathBuf,
        /// The factors, e.g. `grid.R (100) x grid.K (100) x seeds (20)`.
        breakdown: String,
        jobs: u128,
        limit: usize,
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
    /// The complete scene of this job (its `init.seed` is `seed`), as a scene file.
    pub scene: SceneFile,
    /// The same scene, validated: what the run will simulate.
    pub run: RunConfig,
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
    plan_text(&read_input(path)?, path)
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
    let plan = Plan {
        name: spec.sweep.name.clone(),
        path: path.into(),
        content_hash,
        spec,
        jobs,
        chains,
    };
    Ok(plan)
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

/// The base scene of a sweep file: its own scene tables over those of `scene = "..."` (read
/// relative to `path`), named after the sweep.
pub fn base_scene(spec: &SweepFile, path: &Path) -> Result<SceneFile, PlanError> {
    let from_file = match &spec.scene {
        Some(rel) => {
            let scene_path = path.parent().unwrap_or(Path::new(".")).join(rel);
            let text = read_input(&scene_path).map_err(|e| PlanError::Value {
                path: path.into(),
                key: "scene".into(),
                value: format!("\"{rel}\""),
                reason: e.to_string(),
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

struct Planner<'a> {
    path: &'a Path,
    spec: &'a SweepFile,
    jobs: Vec<PlannedJob>,
    chains: Vec<PlannedChain>,
    seen: HashSet<String>,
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
        let mut axes: Vec<(AxisId, Vec<f64>)> = Vec::new();
        for (key, axis) in &spec.grid.axes {
            let name = format!("grid.{}", key.name());
            let values = axis
                .values()
                .map_err(|why| self.value_error(&name, axis, why))?;
            let moves = key.def().moves;
            if let Some((other, _)) = axes.iter().find(|(k, _)| k.def().moves == moves) {
                return Err(self.value_error(
                    &name,
                    format!("{values:?}"),
                    format!(
                        "`grid.{}` already moves `{moves}`; keep one of the two",
                        other.name()
                    ),
                ));
            }
            axes.push((*key, values));
        }
        let variants: Vec<Option<&toml::Table>> = match &spec.grid.variants {
            Some(v) if v.is_empty() => {
                return Err(self.value_error("grid.variants", "[]", "an empty list"))
            }
            Some(v) => v.iter().map(Some).collect(),
            None => vec![None],
        };
        self.check_size(&axes, variants.len())?;
        self.check_base(base, &axes)?;
        let seeds = self.seeds(base)?;
        let chain = self.chain_steps(&axes)?;

        // The grid: variants outermost, then the axes in the order above, the last fastest.
        let mut index = vec![0usize; axes.len()];
        let total: usize = axes.iter().map(|(_, v)| v.len()).product();
        for variant in &variants {
            for _ in 0..total {
                let point: Vec<(AxisId, f64)> = axes
                    .iter()
                    .zip(&index)
                    .map(|((k, v), &i)| (*k, v[i]))
                    .collect();
                for &seed in &seeds {
                    match &chain {
                        None => {
                            let job = self.job(base, *variant, &point, seed)?;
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

    /// Refuses a sweep of more than `MAX_JOBS` jobs before any point is computed.
    fn check_size(&self, axes: &[(AxisId, Vec<f64>)], variants: usize) -> Result<(), PlanError> {
        let mut factors: Vec<(String, usize)> = axes
            .iter()
            .map(|(k, v)| (format!("grid.{}", k.name()), v.len()))
            .collect();
        if variants > 1 {
            factors.push(("grid.variants".into(), variants));
        }
        let s = &self.spec.sweep;
        let seeds = match (&s.seeds, s.replicas) {
            (Some(v), _) => v.len(),
            (None, Some(n)) => usize::try_from(n).unwrap_or(usize::MAX),
            (None, None) => 1,
        };
        if seeds > 1 {
            factors.push(("seeds".into(), seeds));
        }
        if let Some(c) = &self.spec.chain {
            let n = c.values.points();
            let steps = if c.both_directions && n > 1 {
                2 * n - 1
            } else {
                n
            };
            factors.push(("chain steps".into(), steps));
        }
        let jobs = factors
            .iter()
            .fold(1u128, |acc, (_, n)| acc.saturating_mul(*n as u128));
        if jobs <= MAX_JOBS as u128 {
            return Ok(());
        }
        let breakdown: Vec<String> = factors
            .iter()
            .filter(|(_, n)| *n > 1)
            .map(|(name, n)| format!("{name} ({n})"))
            .collect();
        Err(PlanError::TooManyJobs {
            path: self.path.into(),
            breakdown: breakdown.join(" x "),
            jobs,
            limit: MAX_JOBS,
        })
    }

    /// Refuses, by name, base-scene values the grid's conversions divide by or allocate for
    /// (`point::check_base`).
    fn check_base(&self, base: &SceneFile, axes: &[(AxisId, Vec<f64>)]) -> Result<(), PlanError> {
        let ids: Vec<AxisId> = axes.iter().map(|(k, _)| *k).collect();
        point::check_base(base, &ids).map_err(|e| self.value_error(&e.key, e.value, e.reason))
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
    fn chain_steps(
        &self,
        axes: &[(AxisId, Vec<f64>)],
    ) -> Result<Option<(AxisId, Vec<f64>)>, PlanError> {
        let Some(c) = &self.spec.chain else {
            return Ok(None);
        };
        let key = AxisId::by_name(&c.parameter)
            .filter(|k| k.def().chain)
            .ok_or_else(|| {
                self.value_error(
                    "chain.parameter",
                    format!("\"{}\"", c.parameter),
                    format!(
                        "a chain may step {}, never N or the box: each step starts from the \
                         previous final state",
                        axes::chain_names()
                    ),
                )
            })?;
        let moves = key.def().moves;
        if let Some((other, _)) = axes.iter().find(|(k, _)| k.def().moves == moves) {
            return Err(self.value_error(
                "chain.parameter",
                format!("\"{}\"", c.parameter),
                format!(
                    "`grid.{}` also moves `{moves}`; a parameter is either a grid axis or the chain",
                    other.name(),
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
        point: &[(AxisId, f64)],
        seed: u64,
        param: AxisId,
        steps: &[f64],
    ) -> Result<(), PlanError> {
        // A variant that does not merge is named at the chain's first step.
        let mut first = point.to_vec();
        first.extend(steps.first().map(|&v| (param, v)));
        first.sort_by_key(|(k, _)| *k);
        let scene = self.variant_scene(base, variant, &first, seed)?;
        let at = (self.chains.len(), self.jobs.len());
        let (jobs, chain) = point::chain(&scene, point, seed, variant, (param, steps), at)
            .map_err(|r| self.refusal(r))?;
        for job in jobs {
            self.seen.insert(job.key.clone());
            self.jobs.push(job);
        }
        self.chains.push(chain);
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
        point: &[(AxisId, f64)],
        seed: u64,
    ) -> Result<PlannedJob, PlanError> {
        let scene = self.variant_scene(base, variant, point, seed)?;
        let label = point::label(point, variant, seed);
        point::job(scene, point, seed, None, label).map_err(|r| self.refusal(r))
    }

    /// The base scene with `variant` merged in (the point and seed name a failure).
    fn variant_scene(
        &self,
        base: &SceneFile,
        variant: Option<&toml::Table>,
        point: &[(AxisId, f64)],
        seed: u64,
    ) -> Result<SceneFile, PlanError> {
        match variant {
            None => Ok(base.clone()),
            Some(v) => merge_variant(base, v).map_err(|e| PlanError::Point {
                path: self.path.into(),
                point: point::label(point, variant, seed),
                reason: format!("`{}` = {}: {}", e.key, e.value, e.reason),
            }),
        }
    }

    /// A refusal at a point, named by the sweep file's keys.
    fn refusal(&self, r: Refusal) -> PlanError {
        let Refusal::At { label, why } = r else {
            unreachable!("the sweep file's own checks come first: {r:?}")
        };
        let reason = match why {
            AtPoint::Axis {
                axis,
                value,
                reason,
            } => format!("`grid.{}` = {}: {reason}", axis.name(), show_number(value)),
            AtPoint::Scene(e) => format!("`{}` = {}: {}", e.key, e.value, e.reason),
            AtPoint::ChainChangesScene => {
                "a chain step changes N or the box, which a chain may not do".into()
            }
        };
        PlanError::Point {
            path: self.path.into(),
            point: label,
            reason,
        }
    }
}

/// Merges a partial scene (a `grid.variants` entry) into `scene`, table by table.
fn merge_variant(scene: &SceneFile, variant: &toml::Table) -> Result<SceneFile, KeyRefusal> {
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
    let err = |reason: String| KeyRefusal {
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

/// N over all species (saturating: the count is checked against `config::MAX_DISKS` later).
fn total_count(scene: &SceneFile) -> usize {
    scene
        .species
        .iter()
        .fold(0, |n: usize, s| n.saturating_add(s.count))
}

fn layers_of(scene: &SceneFile) -> f64 {
    params::layers(
        total_count(scene) as f64,
        scene.species[0].diameter,
        scene.box_.lx,
    )
}

/// The realised dimensionless numbers of a validated scene (`params::Dimensionless`), with R
/// also from r11 alone.
pub fn numbers(run: &RunConfig) -> Numbers {
    let d = Dimensionless::of(&run.scene);
    Numbers {
        big_r: params::dissipation(run.scene.r(0, 0), d.n_layers),
        froude: d.froude,
        knudsen: d.knudsen,
        chi: d.chi,
        n_layers: d.n_layers,
        r_eff: d.r_eff,
        big_r_eff: d.dissipation,
    }
}

/// Validates a planned scene as the run will: `SceneFile::into_run`, then the engine's own
/// initial placement, so a point too dense to place is refused now rather than at run time.
// NOTE: placement costs ~1 ms per 1000 disks, negligible at plan time for the paper's scenes,
// but seconds a point for 10^7 disks (a grid at fixed K over a wide box). A large scene that
// is dilute (packing below `SURE_PACKING`, far below random insertion's jamming at about 0.55 and
// the lattice fallback's 0.9) always places, so only its engine-side checks run here.
fn check_scene(scene: &SceneFile) -> Result<RunConfig, KeyRefusal> {
    let run = scene.clone().into_run().map_err(scene_error)?;
    if run.scene.n() >= LARGE_SCENE && run.scene.area_fraction() < SURE_PACKING {
        run.scene.validate().map_err(scene_error)?;
    } else {
        crate::engine::initial_state(&run.scene, run.seed, run.temperature).map_err(scene_error)?;
    }
    Ok(run)
}

/// Disks from which a dilute scene's placement is not tried at plan time (`check_scene`).
const LARGE_SCENE: usize = 100_000;
/// Packing fraction below which a large scene always places.
const SURE_PACKING: f64 = 0.4;

fn scene_error(e: SceneError) -> KeyRefusal {
    match e {
        SceneError::OutOfRange {
            key,
            value,
            allowed,
        } => KeyRefusal {
            key,
            value: show_number(value),
            reason: format!("out of range: allowed {allowed}"),
        },
        SceneError::TooDense { n, .. } => KeyRefusal {
            key: "N".into(),
            value: n.to_string(),
            reason: format!("packing too dense to place: {e}"),
        },
        SceneError::Invalid(why) => KeyRefusal {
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
