//! The refine file: its `[refine]` table as written (`RefineSection`), its limits, and the
//! checks that make it a `Refinement`, whose every probe `plan` accepts: the bracket's ends at
//! every `across` point are planned, and chains along the parameter tried, before anything
//! runs. Messages name the file, the key and the value.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use thiserror::Error;

use super::search::{self, Goal, ProbeStart, Search};
use super::{ensemble, Rule};
use crate::config::SceneFile;
use crate::db::DbError;
use crate::observe::Transition;
use crate::plan::{self, Axis, GridSpec, PlanError, SweepFile};

/// The parameters a refinement may bisect (the same names and conversions as `[grid]`).
pub const PARAMETERS: [&str; 6] = ["R", "F_r", "K", "chi", "r", "g"];

/// Why a refinement cannot go on. Messages name the file, the key and the value.
#[derive(Debug, Error)]
pub enum RefineError {
    #[error(transparent)]
    Read(#[from] crate::config::InputError),
    #[error("`{path}`: {message}")]
    Syntax { path: PathBuf, message: String },
    #[error("`{path}`: `{key}` = {value}: {reason}")]
    Value {
        path: PathBuf,
        key: String,
        value: String,
        reason: String,
    },
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error(transparent)]
    Db(#[from] DbError),
    #[error("`{path}`: the refinement stored in the database cannot be read again: {why}")]
    Stored { path: PathBuf, why: String },
}

impl RefineError {
    /// A refusal of `plan`'s: a key and value of the base tables keep their own form.
    pub(super) fn from_plan(e: PlanError) -> RefineError {
        match e {
            PlanError::Value {
                path,
                key,
                value,
                reason,
            } => RefineError::Value {
                path,
                key,
                value,
                reason,
            },
            other => RefineError::Plan(other),
        }
    }
}

/// Most interior probes of one round (`refine.parallel`).
pub const MAX_PARALLEL: usize = 4096;
/// Most jobs of one boundary (`refine.max_jobs`): a sweep file's limit.
pub const MAX_BOUNDARY_JOBS: usize = crate::plan::MAX_JOBS;

/// The `[refine]` table as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RefineSection {
    pub name: String,
    #[serde(default)]
    pub description: Option<String>,
    /// R, F_r, K, chi, r or g.
    pub parameter: String,
    pub bracket: Vec<f64>,
    #[serde(default)]
    pub log: bool,
    pub transition: Transition,
    /// Bracket width at which a boundary is located (bisection): relative to its centre,
    /// absolute for chi.
    #[serde(default)]
    pub tolerance: Option<f64>,
    /// Width of the ensemble threshold's 95 % interval at which a boundary is located, with
    /// probes placed by information: relative to the estimate, absolute for chi.
    #[serde(default)]
    pub ci: Option<f64>,
    /// One boundary per point of these axes (their product).
    #[serde(default)]
    pub across: BTreeMap<String, Axis>,
    /// Seeds in the order a point uses them (default: the base scene's `init.seed`).
    #[serde(default)]
    pub seeds: Option<Vec<u64>>,
    /// Most jobs per boundary, its bracket ends included.
    pub max_jobs: usize,
    /// Longest simulated time of a point (default: `run.t_end`: an undecided probe gets the
    /// next seed at once).
    #[serde(default)]
    pub t_max: Option<f64>,
    /// How an undecided probe uses `t_max`.
    #[serde(default)]
    pub undecided: Undecided,
    /// Seeds run together at every point, of which `votes / 2 + 1` must agree (default 1: a
    /// seed is tried only when the earlier ones ended undecided). `onset` only.
    #[serde(default = "default_votes")]
    pub votes: usize,
    /// Interior probes per round, shared among the boundaries still running (at least one
    /// each): 2 trisects one boundary, or bisects two. The result depends on it and not on
    /// `--jobs`; set it to the number of cores.
    #[serde(default = "default_parallel")]
    pub parallel: usize,
    /// The strength criterion (`onset` only): a significant flow is convecting only when its
    /// amplitude |Phi| / sqrt(T / m) is at least this; a weaker one is counted still. None:
    /// significance alone decides.
    #[serde(default)]
    pub min_amplitude: Option<f64>,
}

fn default_parallel() -> usize {
    2
}

fn default_votes() -> usize {
    1
}

/// How an undecided probe spends the time up to `t_max`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Undecided {
    /// The probe's own run goes on past `run.t_end` until its class is decided, up to `t_max`
    /// (`observe.until_decided`): its window grows, with no second warm-up and no new job.
    #[default]
    RunOn,
    /// A new job continues the probe's final state for another `run.t_end`, with a window of its
    /// own, while `t_max` allows (only along a parameter that can be chained).
    Continue,
}

/// Which boundary of a point a search locates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Edge {
    /// `onset`: fresh runs at every probe.
    Onset,
    /// `two-rolls`, chains from the lower end's state: the edge the state of `lo` survives to.
    FromLo,
    /// `two-rolls`, chains from the upper end's state.
    FromHi,
}

impl Edge {
    pub fn name(self) -> &'static str {
        match self {
            Edge::Onset => "onset",
            Edge::FromLo => "from-lo",
            Edge::FromHi => "from-hi",
        }
    }
    fn start(self) -> ProbeStart {
        match self {
            Edge::Onset => ProbeStart::Fresh,
            Edge::FromLo => ProbeStart::FromLo,
            Edge::FromHi => ProbeStart::FromHi,
        }
    }
}

/// One boundary of a refinement: its edge, the `across` point it is at, and its search.
#[derive(Clone, Debug)]
pub struct BoundarySpec {
    pub edge: Edge,
    /// The `across` coordinates, in the order of the names.
    pub fixed: Vec<(String, f64)>,
    pub search: Search,
}

impl BoundarySpec {
    /// The `across` coordinates as a JSON object (`{}` without `across`).
    pub fn fixed_json(&self) -> String {
        let m: serde_json::Map<String, serde_json::Value> = self
            .fixed
            .iter()
            .map(|(k, v)| (k.clone(), serde_json::json!(v)))
            .collect();
        serde_json::Value::Object(m).to_string()
    }
}

/// A validated refinement: every probe it can plan passes `plan`.
#[derive(Clone, Debug)]
pub struct Refinement {
    pub name: String,
    pub path: PathBuf,
    pub text: String,
    pub content_hash: String,
    pub section: RefineSection,
    /// The base tables as written (everything but `[refine]`): the probes' sweep files.
    pub(super) base_tables: toml::Table,
    /// The same tables, typed, with `[sweep]` named after the refinement.
    pub(super) base_spec: SweepFile,
    /// The base scene every probe sets its point's values in.
    pub(super) base_scene: SceneFile,
    pub transition: Transition,
    /// Simulated time of one segment (`run.t_end` of the base scene).
    pub t_end: f64,
    /// Whether an undecided point can be continued from its own final state (a chain along the
    /// parameter is allowed).
    pub continues: bool,
    /// With `undecided = "run-on"` and `t_max > run.t_end`: the `t_max` every probe's run may
    /// go on to until decided.
    pub run_on: Option<f64>,
    pub boundaries: Vec<BoundarySpec>,
}

/// Reads and validates a refine file.
pub fn refine_file(path: &Path) -> Result<Refinement, RefineError> {
    let text = crate::config::read_input(path)?;
    refine_text(&text, path)
}

/// A `RefineError::Value` for `path`.
pub(super) fn value_err(path: &Path, key: &str, value: String, reason: String) -> RefineError {
    RefineError::Value {
        path: path.into(),
        key: key.into(),
        value,
        reason,
    }
}

/// Validates a refine file's text; `path` names it and locates `scene = "..."`.
pub fn refine_text(text: &str, path: &Path) -> Result<Refinement, RefineError> {
    let (base, section) = split_tables(text, path)?;
    let (lo, hi) = check_section(&section, path)?;
    let points = across_points(&section, path)?;
    let (base_spec, base_scene) = typed_base(&base, &section.name, path)?;
    let mut r = Refinement {
        name: section.name.clone(),
        path: path.into(),
        text: text.into(),
        content_hash: plan::hex_sha256(text.as_bytes()),
        transition: section.transition,
        section,
        base_tables: base,
        base_spec,
        base_scene,
        t_end: 0.0,
        continues: false,
        run_on: None,
        boundaries: Vec::new(),
    };
    let seeds = r.plan_ends(&points, lo, hi)?;
    r.check_votes(&seeds)?;
    r.check_chains(&points[0], lo, seeds[0])?;
    let max_segments = r.segments_per_seed()?;
    if let (Undecided::RunOn, Some(t_max)) = (r.section.undecided, r.section.t_max) {
        if t_max > r.t_end {
            r.enable_run_on(&points[0], lo, seeds[0], t_max)?;
        }
    }
    r.add_boundaries(&points, lo, hi, &seeds, max_segments)?;
    r.warn_unchainable();
    Ok(r)
}

/// The base tables and the `[refine]` table of a refine file.
fn split_tables(text: &str, path: &Path) -> Result<(toml::Table, RefineSection), RefineError> {
    let syntax = |message: String| RefineError::Syntax {
        path: path.into(),
        message,
    };
    let mut base: toml::Table = toml::from_str(text).map_err(|e| syntax(e.to_string()))?;
    for key in ["sweep", "grid", "chain"] {
        if base.contains_key(key) {
            return Err(value_err(
                path,
                key,
                "(a table)".into(),
                "a refine file has no `[sweep]`, `[grid]` or `[chain]`: `[refine]` plans its \
                 probes (use `refine.name`, `refine.seeds` and `refine.across`)"
                    .into(),
            ));
        }
    }
    let section: RefineSection = match base.remove("refine") {
        Some(toml::Value::Table(t)) => t
            .try_into()
            .map_err(|e: toml::de::Error| syntax(format!("[refine]: {}", e.message().trim())))?,
        Some(other) => {
            return Err(value_err(
                path,
                "refine",
                other.to_string(),
                "must be a table `[refine]`".into(),
            ))
        }
        None => {
            return Err(value_err(
                path,
                "refine",
                "(missing)".into(),
                "a refine file needs a `[refine]` table".into(),
            ))
        }
    };
    Ok((base, section))
}

/// The base tables as a sweep file's (with `[sweep]` named `name`) and their base scene.
fn typed_base(
    base: &toml::Table,
    name: &str,
    path: &Path,
) -> Result<(SweepFile, SceneFile), RefineError> {
    let mut t = base.clone();
    let mut sweep = toml::Table::new();
    sweep.insert("name".into(), name.into());
    t.insert("sweep".into(), toml::Value::Table(sweep));
    let spec: SweepFile = t
        .try_into()
        .map_err(|e: toml::de::Error| RefineError::Syntax {
            path: path.into(),
            message: e.message().trim().to_string(),
        })?;
    let scene = plan::base_scene(&spec, path).map_err(RefineError::from_plan)?;
    Ok((spec, scene))
}

/// The checks of `[refine]` that need no planning; returns the bracket.
fn check_section(s: &RefineSection, path: &Path) -> Result<(f64, f64), RefineError> {
    let err = |key: &str, value: String, reason: &str| value_err(path, key, value, reason.into());
    if !PARAMETERS.contains(&s.parameter.as_str()) {
        return Err(err(
            "refine.parameter",
            format!("\"{}\"", s.parameter),
            &format!("allowed: {}", PARAMETERS.join(", ")),
        ));
    }
    let bracket_str = format!("{:?}", s.bracket);
    let (lo, hi) = match s.bracket[..] {
        [lo, hi] if lo.is_finite() && hi.is_finite() && lo < hi => (lo, hi),
        _ => {
            return Err(err(
                "refine.bracket",
                bracket_str,
                "allowed: [lo, hi], two finite numbers with lo < hi",
            ))
        }
    };
    if s.log && lo <= 0.0 {
        return Err(err(
            "refine.bracket",
            bracket_str,
            "with `log = true` both ends must be > 0",
        ));
    }
    match (s.tolerance, s.ci) {
        (Some(_), Some(_)) => {
            return Err(err(
                "refine.ci",
                s.ci.unwrap_or_default().to_string(),
                "give `refine.tolerance` (a bracket, by bisection) or `refine.ci` (the \
                 ensemble threshold's interval, probes placed by information), not both",
            ))
        }
        (None, None) => {
            return Err(err(
                "refine.tolerance",
                "(missing)".into(),
                "give `refine.tolerance` (a bracket, by bisection) or `refine.ci` (the \
                 ensemble threshold's interval, probes placed by information)",
            ))
        }
        (Some(t), None) | (None, Some(t)) if !(t.is_finite() && t > 0.0) => {
            let key = if s.ci.is_some() {
                "refine.ci"
            } else {
                "refine.tolerance"
            };
            return Err(err(key, t.to_string(), "allowed: > 0"));
        }
        _ => {}
    }
    if s.max_jobs < 2 {
        return Err(err(
            "refine.max_jobs",
            s.max_jobs.to_string(),
            "allowed: >= 2 (the two bracket ends)",
        ));
    }
    if s.max_jobs > MAX_BOUNDARY_JOBS {
        return Err(err(
            "refine.max_jobs",
            s.max_jobs.to_string(),
            &format!("allowed: at most {MAX_BOUNDARY_JOBS} per boundary"),
        ));
    }
    if s.parallel == 0 || s.parallel > MAX_PARALLEL {
        return Err(err(
            "refine.parallel",
            s.parallel.to_string(),
            &format!("allowed: 1 to {MAX_PARALLEL} probes per round (set it to the cores)"),
        ));
    }
    if let Some(a) = s.min_amplitude {
        if !(a.is_finite() && a > 0.0 && a < 1.0) {
            return Err(err(
                "refine.min_amplitude",
                a.to_string(),
                "allowed: 0 < min_amplitude < 1 (|Phi| over the thermal speed; docs/REFINE.md \
                 gives the fig. 2 scene's choice, 0.04)",
            ));
        }
        if s.transition != Transition::Onset {
            return Err(err(
                "refine.min_amplitude",
                a.to_string(),
                "the strength criterion is for `transition = \"onset\"` (two rolls are told \
                 apart by the roll counter)",
            ));
        }
    }
    if let Some(seeds) = &s.seeds {
        if seeds.is_empty() {
            return Err(err("refine.seeds", "[]".into(), "an empty list"));
        }
        for (i, x) in seeds.iter().enumerate() {
            if seeds[..i].contains(x) {
                return Err(err("refine.seeds", x.to_string(), "appears twice"));
            }
        }
    }
    Ok((lo, hi))
}

/// The points of `across` (the product of its axes, each a grid axis name with its values).
fn across_points(s: &RefineSection, path: &Path) -> Result<Vec<Vec<(String, f64)>>, RefineError> {
    let mut across: Vec<(String, Vec<f64>)> = Vec::new();
    for (name, axis) in &s.across {
        let key = format!("refine.across.{name}");
        let mut probe = toml::Table::new();
        probe.insert(name.clone(), toml::Value::Float(1.0));
        if let Err(e) = probe.try_into::<GridSpec>() {
            return Err(value_err(
                path,
                &key,
                axis.to_string(),
                format!("not a grid axis: {}", e.message().trim()),
            ));
        }
        if *name == s.parameter {
            return Err(value_err(
                path,
                &key,
                axis.to_string(),
                "is the refined parameter".into(),
            ));
        }
        let values = axis
            .values()
            .map_err(|why| value_err(path, &key, axis.to_string(), why))?;
        across.push((name.clone(), values));
    }
    let mut points: Vec<Vec<(String, f64)>> = vec![Vec::new()];
    for (name, values) in &across {
        points = points
            .into_iter()
            .flat_map(|p| {
                values.iter().map(move |v| {
                    let mut q = p.clone();
                    q.push((name.clone(), *v));
                    q
                })
            })
            .collect();
    }
    Ok(points)
}

/// Interior probes per boundary when `running` boundaries share `parallel`.
pub fn per_boundary(parallel: usize, running: usize) -> usize {
    parallel.div_ceil(running.max(1)).max(1)
}

impl Refinement {
    /// How this refinement classifies its probes.
    pub fn rule(&self) -> Rule {
        Rule {
            transition: self.transition,
            min_amplitude: self.section.min_amplitude,
        }
    }

    /// The bracket as the ensemble fit sees it (checked: lo < hi, both > 0 with `log`).
    pub fn scale(&self) -> ensemble::Scale {
        ensemble::Scale {
            lo: self.section.bracket[0],
            hi: self.section.bracket[1],
            log: self.section.log,
        }
    }

    pub(super) fn err(&self, key: &str, value: String, reason: String) -> RefineError {
        value_err(&self.path, key, value, reason)
    }

    /// Plans every point's two ends (they must plan); sets `t_end`, and returns the seeds (the
    /// base scene's `init.seed` without `refine.seeds`).
    fn plan_ends(
        &mut self,
        points: &[Vec<(String, f64)>],
        lo: f64,
        hi: f64,
    ) -> Result<Vec<u64>, RefineError> {
        let mut seeds = self.section.seeds.clone();
        for fixed in points {
            for v in [lo, hi] {
                let seed = seeds.as_ref().map(|s| s[0]);
                let p = self.plan_probe(fixed, v, seed, &[])?;
                let job = p.jobs.last().expect("a plan with a job");
                self.t_end = job.scene.run.t_end;
                seeds.get_or_insert_with(|| vec![job.seed]);
            }
        }
        Ok(seeds.expect("set by the ends"))
    }

    fn check_votes(&self, seeds: &[u64]) -> Result<(), RefineError> {
        let s = &self.section;
        if s.votes == 0 || s.votes > seeds.len() {
            return Err(self.err(
                "refine.votes",
                s.votes.to_string(),
                format!(
                    "allowed: 1 to the number of seeds ({} in `refine.seeds`)",
                    seeds.len()
                ),
            ));
        }
        if s.votes > 1 && s.transition == Transition::TwoRolls {
            return Err(self.err(
                "refine.votes",
                s.votes.to_string(),
                "`two-rolls` probes are chain steps from one end's final state, of one seed: \
                 votes need `transition = \"onset\"`"
                    .into(),
            ));
        }
        Ok(())
    }

    /// Continuations and two-roll chains are chains along the parameter: `plan` decides whether
    /// one is allowed (`continues`); a two-roll refinement needs them.
    fn check_chains(
        &mut self,
        fixed: &[(String, f64)],
        lo: f64,
        seed: u64,
    ) -> Result<(), RefineError> {
        match (
            self.transition,
            self.plan_probe(fixed, lo, Some(seed), &[lo]),
        ) {
            (_, Ok(_)) => self.continues = true,
            (Transition::Onset, Err(_)) => self.continues = false,
            (Transition::TwoRolls, Err(e)) => return Err(e),
        }
        Ok(())
    }

    /// The segments a seed may run: `t_max / t_end` with continuations, else 1.
    fn segments_per_seed(&self) -> Result<usize, RefineError> {
        let s = &self.section;
        let max_segments = match s.t_max {
            None => 1,
            Some(t) if t.is_finite() && t >= self.t_end => {
                ((t / self.t_end) * (1.0 + 1e-12)).floor() as usize
            }
            Some(t) => {
                return Err(self.err(
                    "refine.t_max",
                    t.to_string(),
                    format!("allowed: >= run.t_end = {}", self.t_end),
                ))
            }
        };
        Ok(if self.continues && s.undecided == Undecided::Continue {
            max_segments
        } else {
            1
        })
    }

    /// One boundary per point and edge, each with its search; a tolerance that `max_jobs`
    /// cannot reach even in the luckiest case is refused.
    fn add_boundaries(
        &mut self,
        points: &[Vec<(String, f64)>],
        lo: f64,
        hi: f64,
        seeds: &[u64],
        max_segments: usize,
    ) -> Result<(), RefineError> {
        let s = &self.section;
        let edges: &[Edge] = match s.transition {
            Transition::Onset => &[Edge::Onset],
            Transition::TwoRolls => &[Edge::FromLo, Edge::FromHi],
        };
        let running = points.len() * edges.len();
        let goal = match (s.tolerance, s.ci) {
            (_, Some(ci)) => Goal::Interval(ci),
            (Some(t), None) => Goal::Bracket(t),
            (None, None) => unreachable!("checked by check_section"),
        };
        let mut boundaries = Vec::new();
        for fixed in points {
            for &edge in edges {
                let search = Search {
                    lo,
                    hi,
                    log: s.log,
                    goal,
                    absolute: s.parameter == "chi",
                    seeds: seeds.to_vec(),
                    votes: s.votes,
                    max_segments,
                    max_jobs: s.max_jobs,
                    start: edge.start(),
                };
                let k = per_boundary(s.parallel, running);
                let fewest = search::fewest_jobs(&search, k);
                if fewest > s.max_jobs {
                    let (key, value) = match goal {
                        Goal::Bracket(t) => ("refine.tolerance", t),
                        Goal::Interval(ci) => ("refine.ci", ci),
                    };
                    return Err(self.err(
                        key,
                        value.to_string(),
                        format!(
                            "locating a boundary in {:?} to this width takes at least {} \
                             jobs ({k} per round), more than `refine.max_jobs` = {}: raise \
                             `max_jobs` or `{key}`",
                            s.bracket,
                            if fewest == usize::MAX {
                                "unbounded".to_string()
                            } else {
                                fewest.to_string()
                            },
                            s.max_jobs
                        ),
                    ));
                }
                boundaries.push(BoundarySpec {
                    edge,
                    fixed: fixed.clone(),
                    search,
                });
            }
        }
        self.boundaries = boundaries;
        Ok(())
    }

    fn warn_unchainable(&self) {
        let s = &self.section;
        if let Some(t) = s.t_max {
            if !self.continues && t > self.t_end && s.undecided == Undecided::Continue {
                tracing::warn!(
                    "`{}`: `refine.t_max` = {t}: `{}` cannot be chained, so undecided probes \
                     get another seed instead of a continuation (`refine.undecided = \
                     \"run-on\"` lets their runs go on instead)",
                    self.path.display(),
                    s.parameter
                );
            }
        }
    }

    /// Lets every probe's run go on to `t_max` until decided, after checking that the base
    /// scene measures what the rule reads and has no stopping rule of its own; the bracket's
    /// lower end is planned again to check the probes' scenes.
    fn enable_run_on(
        &mut self,
        fixed: &[(String, f64)],
        lo: f64,
        seed: u64,
        t_max: f64,
    ) -> Result<(), RefineError> {
        let plan = self.plan_probe(fixed, lo, Some(seed), &[])?;
        let observe = plan.jobs.last().and_then(|j| j.scene.observe.clone());
        let err = |key: &str, value: String, reason: &str| RefineError::Value {
            path: self.path.clone(),
            key: key.into(),
            value,
            reason: format!(
                "{reason}; with `refine.undecided = \"run-on\"` (the default) and \
                 `refine.t_max` = {t_max}, refine sets each probe's `observe.t_max` and \
                 `observe.until_decided`"
            ),
        };
        let Some(o) = observe else {
            return Err(err(
                "observe",
                "(missing)".into(),
                "a probe is classified by Phi and the roll count: give `[observe]` with \
                 `circulation = true` and `rolls = true`",
            ));
        };
        if !(o.circulation && o.rolls) {
            return Err(err(
                if o.circulation {
                    "observe.rolls"
                } else {
                    "observe.circulation"
                },
                "false".into(),
                "a probe is classified by Phi and the roll count: set `observe.circulation = \
                 true` and `observe.rolls = true`",
            ));
        }
        let conflicts = [
            (
                "observe.target_phi_err",
                o.target_phi_err.map(|x| x.to_string()),
            ),
            ("observe.t_max", o.t_max.map(|x| x.to_string())),
            (
                "observe.until_decided",
                o.until_decided.map(|t| format!("\"{}\"", t.name())),
            ),
        ];
        if let Some((key, Some(value))) = conflicts.into_iter().find(|(_, v)| v.is_some()) {
            return Err(err(
                key,
                value,
                "a stopping rule of the base scene's own: remove it, or set \
                 `refine.undecided = \"continue\"`",
            ));
        }
        self.run_on = Some(t_max);
        self.plan_probe(fixed, lo, Some(seed), &[])?;
        Ok(())
    }
}
