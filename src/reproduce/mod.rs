//! `sweep reproduce`: the paper's claims, declared beside the sweeps that test them, evaluated
//! from the database.
//!
//! - `claims`: the `[[claim]]` tables (typed measures and comparisons) and their check against
//!   a plan, at plan time;
//! - `expect`: the comparison vocabulary (`Expect`, `PointSel`), which claims, measures and
//!   verdicts share and which knows none of them;
//! - `lookup`: what a claim names, looked up in a plan (a point's jobs, a refine file and its
//!   boundary);
//! - `measure`: one module per kind of measure (`measure::Kind`): what it checks at plan time
//!   and how it reads its evidence into an outcome;
//! - `evidence`: what the database holds for a claim (the one reader of the database here);
//! - `verdict`: the verdict from the evidence, a pure function;
//! - `report`: `report.md` and `claims.json`;
//! - `record`: the quick subset's recorded verdicts and values, and how a run differs;
//! - `pipeline`: the whole reproduction as one call (`run`).

pub mod claims;
pub mod evidence;
pub mod expect;
pub mod lookup;
pub mod measure;
pub mod pipeline;
pub mod record;
pub mod report;
pub mod verdict;

pub use pipeline::{run, Done, Options};

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::db::{Db, DbError};
use crate::plan::Plan;
use crate::refine::Refinement;
use claims::{ClaimSpec, Expect, Source};
use evidence::{BoundaryEvidence, JobEvidence};
use verdict::Outcome;

/// One claim with its outcome.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClaimResult {
    pub id: String,
    pub figure: String,
    /// The sweep file that declares it.
    pub file: String,
    pub statement: String,
    /// The paper's words the claim tests.
    pub quote: String,
    pub source: Source,
    /// How this project's protocol or measure differs from the paper's, where it does.
    pub difference: Option<String>,
    pub expect: Expect,
    pub outcome: Outcome,
    /// Whether every job the claim rests on is done (or its boundary no longer running).
    pub evaluated: bool,
}

/// A sweep file with its claims, read and checked.
#[derive(Clone, Debug)]
pub struct ClaimedPlan {
    pub plan: Plan,
    pub claims: Vec<ClaimSpec>,
}

impl ClaimedPlan {
    /// Plans a sweep file and reads its claims.
    pub fn read(path: &std::path::Path) -> Result<ClaimedPlan, ReadError> {
        let plan = crate::plan::plan_file(path)?;
        let claims = claims::parse(&plan)?;
        Ok(ClaimedPlan { plan, claims })
    }
}

/// Why a sweep file with claims cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error(transparent)]
    Plan(#[from] crate::plan::PlanError),
    #[error(transparent)]
    Claim(#[from] claims::ClaimError),
}

/// The refinements that a set of plans' claims name, keyed by path as the claims resolve it.
pub type Refinements = BTreeMap<std::path::PathBuf, Refinement>;

/// Where a claim's evidence is read from: the database, or (in tests) a world made up to agree
/// or to disagree with the claim.
pub trait Records {
    /// What is recorded of `job` (its fields too with `with_fields`).
    fn job(&self, job: &crate::plan::PlannedJob, with_fields: bool)
        -> Result<JobEvidence, DbError>;
    /// What is recorded of boundary `index` of `r`.
    fn boundary(&self, r: &Refinement, index: usize) -> Result<BoundaryEvidence, DbError>;
}

impl Records for Db {
    fn job(
        &self,
        job: &crate::plan::PlannedJob,
        with_fields: bool,
    ) -> Result<JobEvidence, DbError> {
        evidence::job(self, job, with_fields)
    }
    fn boundary(&self, r: &Refinement, index: usize) -> Result<BoundaryEvidence, DbError> {
        evidence::boundary(self, r, index)
    }
}

/// Evaluates `claims` (those of `plan`'s file) from `records`.
pub fn evaluate(
    records: &dyn Records,
    plan: &Plan,
    claims: &[ClaimSpec],
    refines: &Refinements,
) -> Result<Vec<ClaimResult>, DbError> {
    claims
        .iter()
        .map(|c| evaluate_claim(records, plan, refines, c))
        .collect()
}

fn evaluate_claim(
    db: &dyn Records,
    plan: &Plan,
    refines: &Refinements,
    c: &ClaimSpec,
) -> Result<ClaimResult, DbError> {
    let cx = measure::Context {
        records: db,
        plan,
        refines,
    };
    let (outcome, evaluated) = c.measure.kind().evaluate(&cx, &c.expect)?;
    Ok(ClaimResult {
        id: c.id.clone(),
        figure: c.figure.clone(),
        file: plan.path.display().to_string(),
        statement: c.statement.clone(),
        quote: claims::normalise(&c.quote),
        source: c.source,
        difference: c.difference.clone(),
        expect: c.expect.clone(),
        outcome,
        evaluated,
    })
}
