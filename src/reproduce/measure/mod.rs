//! What a claim measures: one module per measure kind, each behind `Kind`.
//!
//! A kind is a typed `[[claim]] measure` table (its `kind` key names it) that knows three
//! things: the comparisons it can make (`accepts`), what it needs of the plan before anything
//! runs (`check`), and how it reads its evidence into an outcome (`evaluate`). A new kind is
//! one file here, its variant in `Measure` (the registration), and its world in
//! tests/suite/claims.rs (the test that the claim can both agree and disagree).

pub mod boundary;
pub mod boundary_gap;
pub mod boundary_trend;
pub mod chain;
pub mod chain_edge;
pub mod chain_gap;
pub mod class;
pub mod correlation;
pub mod density_ratio;
pub mod effective_onset;
pub mod onset_trend;
pub mod phi;
pub mod point_value;
pub mod roll_change;
pub mod roll_strength;
pub mod rolls;
pub mod species_height;
pub mod switch;
pub mod transient;
pub mod window;

use serde::{Deserialize, Serialize};

use super::evidence::JobEvidence;
use super::verdict::{Outcome, Verdict};
use super::{Records, Refinements};
use crate::db::DbError;
use crate::plan::Plan;
use crate::refine::Refinement;
use crate::reproduce::expect::{Expect, PointSel};
use crate::reproduce::lookup::point_jobs;

pub use super::lookup::KeyError;

/// A claim's outcome, and whether everything it rests on is done.
pub type Evaluated = (Outcome, bool);

/// Where a measure reads its evidence.
pub struct Context<'a> {
    pub records: &'a dyn Records,
    /// The plan of the file that declares the claim.
    pub plan: &'a Plan,
    pub refines: &'a Refinements,
}

/// One kind of measure.
pub trait Kind {
    /// Its `kind`, as written.
    fn name(&self) -> &'static str;
    /// Whether it can be compared by `expect` (the comparison's own bounds are checked apart).
    fn accepts(&self, expect: &Expect) -> bool;
    /// The comparisons it accepts, in words, for the refusal.
    fn takes(&self) -> &'static str;
    /// What it needs of the plan (and of `expect` against it), before anything runs.
    fn check(&self, plan: &Plan, expect: &Expect) -> Result<(), KeyError>;
    /// The refine files it reads (relative to the claim's sweep file).
    fn refines(&self) -> Vec<&str> {
        Vec::new()
    }
    /// The outcome from the evidence.
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError>;
}

/// What a claim measures, as written; each variant a kind of its own module.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Measure {
    Rolls(rolls::Rolls),
    Class(class::ClassAt),
    Phi(phi::Phi),
    Correlation(correlation::Correlation),
    SpeciesHeight(species_height::SpeciesHeight),
    DensityRatio(density_ratio::DensityRatio),
    Transient(transient::Transient),
    Window(window::Window),
    OnsetTrend(onset_trend::OnsetTrend),
    ChainEdge(chain_edge::ChainEdge),
    ChainGap(chain_gap::ChainGap),
    RollStrength(roll_strength::RollStrength),
    RollChange(roll_change::RollChange),
    Switch(switch::Switch),
    Boundary(boundary::Boundary),
    BoundaryGap(boundary_gap::BoundaryGap),
    BoundaryTrend(boundary_trend::BoundaryTrend),
    EffectiveOnset(effective_onset::EffectiveOnset),
}

impl Measure {
    /// The kind behind the table: the one place a new kind is registered.
    pub fn kind(&self) -> &dyn Kind {
        match self {
            Measure::Rolls(m) => m,
            Measure::Class(m) => m,
            Measure::Phi(m) => m,
            Measure::Correlation(m) => m,
            Measure::SpeciesHeight(m) => m,
            Measure::DensityRatio(m) => m,
            Measure::Transient(m) => m,
            Measure::Window(m) => m,
            Measure::OnsetTrend(m) => m,
            Measure::ChainEdge(m) => m,
            Measure::ChainGap(m) => m,
            Measure::RollStrength(m) => m,
            Measure::RollChange(m) => m,
            Measure::Switch(m) => m,
            Measure::Boundary(m) => m,
            Measure::BoundaryGap(m) => m,
            Measure::BoundaryTrend(m) => m,
            Measure::EffectiveOnset(m) => m,
        }
    }
}

impl Context<'_> {
    /// The evidence of the plan's jobs `idx` (their fields too with `fields`).
    pub fn load(&self, idx: &[usize], fields: bool) -> Result<Vec<JobEvidence>, DbError> {
        idx.iter()
            .map(|&i| self.records.job(&self.plan.jobs[i], fields))
            .collect()
    }

    /// The evidence of every seed at `point` (checked at plan time to exist).
    pub fn point(&self, point: &PointSel, fields: bool) -> Result<Vec<JobEvidence>, DbError> {
        let idx = point_jobs(self.plan, point, None).unwrap_or_default();
        self.load(&idx, fields)
    }

    /// The refinement a claim names (relative to its sweep file), or, when it was not run,
    /// the claim's outcome.
    pub fn refinement(&self, rel: &str) -> Result<&Refinement, Evaluated> {
        let path = self.plan.path.parent().unwrap_or(".".as_ref()).join(rel);
        self.refines.get(&path).ok_or_else(|| {
            let mut o = Outcome::new(
                Verdict::Undecided,
                format!("`{}` was not run", path.display()),
                0,
            );
            o.note = Some("refinement not run".into());
            (o, false)
        })
    }
}

/// The jobs that are done.
pub fn done(jobs: &[JobEvidence]) -> Vec<&JobEvidence> {
    jobs.iter().filter(|j| j.done()).collect()
}

/// The outcome, undecided with a note when some of `jobs` are not done.
pub fn finish(mut o: Outcome, jobs: &[JobEvidence]) -> Evaluated {
    let left = jobs.iter().filter(|j| !j.done()).count();
    if left > 0 {
        o.verdict = Verdict::Undecided;
        o.note = Some(format!("{left} of {} jobs not done", jobs.len()));
    }
    (o, left == 0)
}

/// The outcome of a comparison that the checker refuses (never reached for a checked claim).
pub fn mismatch() -> Outcome {
    let mut o = Outcome::new(Verdict::Undecided, "-".into(), 0);
    o.note = Some("the comparison does not fit the measure".into());
    o
}

/// The check of a measure at one point: the point exists.
pub fn check_point(plan: &Plan, point: &PointSel) -> Result<(), KeyError> {
    point_jobs(plan, point, None).map(|_| ())
}
