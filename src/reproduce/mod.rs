//! `sweep reproduce`: the paper's claims, declared beside the sweeps that test them, evaluated
//! from the database.
//!
//! - `claims`: the `[[claim]]` tables (typed measures and comparisons) and their check against
//!   a plan, at plan time;
//! - `evidence`: what the database holds for a claim (the one reader of the database here);
//! - `verdict`: the verdict from the evidence, a pure function;
//! - `report`: `report.md` and `claims.json`;
//! - `record`: the quick subset's recorded verdicts and values, and how a run differs;
//! - `pipeline`: the whole reproduction as one call (`run`).

pub mod claims;
pub mod evidence;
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
use claims::{coordinate, point_jobs, ClaimSpec, Expect, Expected, Leg, Measure, Source};
use evidence::{BoundaryEvidence, JobEvidence};
use verdict::{Outcome, Verdict};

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

fn needs_fields(m: &Measure) -> bool {
    matches!(
        m,
        Measure::Correlation { .. } | Measure::SpeciesHeight { .. } | Measure::DensityRatio { .. }
    )
}

fn load(
    db: &dyn Records,
    plan: &Plan,
    idx: &[usize],
    fields: bool,
) -> Result<Vec<JobEvidence>, DbError> {
    idx.iter().map(|&i| db.job(&plan.jobs[i], fields)).collect()
}

/// The part of a claim's jobs that are not done, as a note (None when all are).
fn unfinished(jobs: &[JobEvidence]) -> Option<String> {
    let left = jobs.iter().filter(|j| !j.done()).count();
    (left > 0).then(|| format!("{left} of {} jobs not done", jobs.len()))
}

fn evaluate_claim(
    db: &dyn Records,
    plan: &Plan,
    refines: &Refinements,
    c: &ClaimSpec,
) -> Result<ClaimResult, DbError> {
    let (outcome, evaluated) = measure(db, plan, refines, c)?;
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

/// Groups jobs by the value of axis `along` (sorted), each with its majority class.
fn classes_along(
    jobs: &[JobEvidence],
    plan: &Plan,
    idx: &[usize],
    along: &str,
    transition: crate::observe::Transition,
) -> (Vec<(f64, Option<crate::observe::Class>)>, usize) {
    let mut groups: Vec<(f64, Vec<Option<crate::observe::Class>>)> = Vec::new();
    for (j, &i) in jobs.iter().zip(idx) {
        let Some(x) = coordinate(&plan.jobs[i], along) else {
            continue;
        };
        let c = verdict::class_of(j, transition);
        match groups.iter_mut().find(|g| g.0 == x) {
            Some(g) => g.1.push(c),
            None => groups.push((x, vec![c])),
        }
    }
    groups.sort_by(|a, b| a.0.total_cmp(&b.0));
    let seeds = groups.iter().map(|g| g.1.len()).min().unwrap_or(0);
    let values = groups
        .into_iter()
        .map(|(x, votes)| {
            let n = votes.len();
            let c = votes.iter().flatten().find_map(|v| {
                (2 * votes.iter().filter(|w| **w == Some(*v)).count() > n).then_some(*v)
            });
            (x, c)
        })
        .collect();
    (values, seeds)
}

fn measure(
    db: &dyn Records,
    plan: &Plan,
    refines: &Refinements,
    c: &ClaimSpec,
) -> Result<(Outcome, bool), DbError> {
    let point = |p| point_jobs(plan, p, None).unwrap_or_default();
    let finish = |mut o: Outcome, jobs: &[JobEvidence]| {
        let left = unfinished(jobs);
        if let Some(n) = &left {
            o.verdict = Verdict::Undecided;
            o.note = Some(n.clone());
        }
        (o, left.is_none())
    };
    let done = |jobs: &[JobEvidence]| -> Vec<JobEvidence> {
        jobs.iter().filter(|j| j.done()).cloned().collect()
    };
    let fields = needs_fields(&c.measure);
    Ok(match &c.measure {
        Measure::Rolls { point: p } => {
            let jobs = load(db, plan, &point(p), fields)?;
            let d = done(&jobs);
            let refs: Vec<&JobEvidence> = d.iter().collect();
            let o = match c.expect {
                Expect::Equals(Expected::Count(n)) => verdict::rolls(&refs, n),
                Expect::AtLeast(n) => verdict::rolls_at_least(&refs, n),
                Expect::Parity(p) => verdict::rolls_parity(&refs, p),
                _ => unreachable_outcome(),
            };
            finish(o, &jobs)
        }
        Measure::Class {
            point: p,
            transition,
        } => {
            let jobs = load(db, plan, &point(p), fields)?;
            let d = done(&jobs);
            let refs: Vec<&JobEvidence> = d.iter().collect();
            let o = match c.expect {
                Expect::Equals(Expected::Class(k)) => verdict::class(&refs, *transition, k),
                _ => unreachable_outcome(),
            };
            finish(o, &jobs)
        }
        Measure::Phi { point: p } => {
            let jobs = load(db, plan, &point(p), fields)?;
            let d = done(&jobs);
            let refs: Vec<&JobEvidence> = d.iter().collect();
            finish(verdict::phi(&refs, &c.expect), &jobs)
        }
        Measure::Correlation {
            point: p,
            fields: f,
            below,
        } => {
            let jobs = load(db, plan, &point(p), fields)?;
            let d = done(&jobs);
            let refs: Vec<&JobEvidence> = d.iter().collect();
            finish(verdict::correlation(&refs, *f, *below, &c.expect), &jobs)
        }
        Measure::SpeciesHeight { point: p } => {
            let jobs = load(db, plan, &point(p), fields)?;
            let d = done(&jobs);
            let refs: Vec<&JobEvidence> = d.iter().collect();
            finish(verdict::height_difference(&refs, &c.expect), &jobs)
        }
        Measure::DensityRatio { point: p, below } => {
            let jobs = load(db, plan, &point(p), fields)?;
            let d = done(&jobs);
            let refs: Vec<&JobEvidence> = d.iter().collect();
            finish(verdict::density_ratio(&refs, *below, &c.expect), &jobs)
        }
        Measure::Transient {
            point: p,
            from,
            until,
        } => {
            let jobs = load(db, plan, &point(p), fields)?;
            let d = done(&jobs);
            let refs: Vec<&JobEvidence> = d.iter().collect();
            let threshold = match c.expect {
                Expect::Above(x) => x,
                _ => f64::INFINITY,
            };
            finish(verdict::transient(&refs, *from, *until, threshold), &jobs)
        }
        Measure::Window {
            point: p,
            along,
            transition,
            class,
        } => {
            let idx = point_jobs(plan, p, Some(along)).unwrap_or_default();
            let jobs = load(db, plan, &idx, false)?;
            let (values, seeds) = classes_along(&jobs, plan, &idx, along, *transition);
            finish(
                verdict::window_outcome(&values, *class, &c.expect, seeds),
                &jobs,
            )
        }
        Measure::ChainEdge {
            chain,
            leg,
            transition,
            from,
            to,
            quantity,
        } => {
            let ch = &plan.chains[*chain];
            let jobs = load(db, plan, &ch.jobs, false)?;
            let param: Vec<f64> = ch
                .jobs
                .iter()
                .map(|&i| coordinate(&plan.jobs[i], &ch.parameter).unwrap_or(f64::NAN))
                .collect();
            let turn = turning_point(&param);
            let range = match leg {
                Leg::Out => 0..turn + 1,
                Leg::Back => turn..param.len(),
            };
            let steps: Vec<(f64, Option<crate::observe::Class>)> = range
                .map(|k| {
                    let q = if quantity == "R" {
                        jobs[k].big_r
                    } else {
                        param[k]
                    };
                    (q, verdict::class_of(&jobs[k], *transition))
                })
                .collect();
            let o = match verdict::chain_edge(&steps, *from, *to) {
                Some([a, b]) => {
                    let mut o = verdict::interval(
                        [Some(a), Some(b)],
                        1,
                        &c.expect,
                        &format!("{} to {} between {quantity}", from.name(), to.name()),
                    );
                    o.note = Some("one chain".into());
                    o
                }
                None => {
                    let shown: Vec<String> = steps
                        .iter()
                        .map(|(q, k)| format!("{q:.1}: {}", k.map_or("undecided", |k| k.name())))
                        .collect();
                    let undecided = steps.iter().any(|s| s.1.is_none());
                    Outcome {
                        verdict: if undecided {
                            Verdict::Undecided
                        } else {
                            Verdict::Disagrees
                        },
                        measured: format!(
                            "no change from {} to {} along the leg: {}",
                            from.name(),
                            to.name(),
                            shown.join(", ")
                        ),
                        value: None,
                        err: None,
                        interval: None,
                        seeds: 1,
                        note: Some("one chain".into()),
                        split: false,
                    }
                }
            };
            finish(o, &jobs)
        }
        Measure::OnsetTrend { along, over } => {
            let all: Vec<usize> = (0..plan.jobs.len()).collect();
            let jobs = load(db, plan, &all, false)?;
            let mut along_values: Vec<f64> = all
                .iter()
                .filter_map(|&i| coordinate(&plan.jobs[i], along))
                .collect();
            along_values.sort_by(f64::total_cmp);
            along_values.dedup();
            let mut seq = Vec::new();
            let mut seeds = usize::MAX;
            for a in along_values {
                let idx: Vec<usize> = all
                    .iter()
                    .copied()
                    .filter(|&i| coordinate(&plan.jobs[i], along) == Some(a))
                    .collect();
                let sub: Vec<JobEvidence> = idx.iter().map(|&i| jobs[i].clone()).collect();
                let (values, s) =
                    classes_along(&sub, plan, &idx, over, crate::observe::Transition::Onset);
                seeds = seeds.min(s);
                seq.push((a, verdict::onset_bracket(&values).unwrap_or([None, None])));
            }
            let mut o = verdict::trend_outcome(
                &seq,
                match c.expect {
                    Expect::Trend(t) => t,
                    _ => claims::Trend::NonMonotone,
                },
                &format!("onset bracket in {over} against {along}"),
            );
            if seeds < verdict::MIN_SEEDS {
                o.verdict = Verdict::Undecided;
                o.note = Some(format!(
                    "{seeds} seed(s) per point: a class rests on at least {}",
                    verdict::MIN_SEEDS
                ));
            }
            finish(o, &jobs)
        }
        Measure::Boundary { refine, edge, at } => {
            let r = match named_refinement(plan, refines, refine) {
                Ok(r) => r,
                Err(not_run) => return Ok((not_run, false)),
            };
            let i = claims::boundary_index(r, edge, at).unwrap_or(usize::MAX);
            let b = db.boundary(r, i)?;
            let mut o = verdict::boundary(&b.interval, &c.expect);
            o.measured = format!(
                "{} ({}; {} jobs, {:.0} CPU-s)",
                o.measured,
                b.status.map_or("not registered", |s| s.name()),
                b.jobs,
                b.cpu_s
            );
            let evaluated = b.settled();
            (o, evaluated)
        }
        Measure::BoundaryGap {
            refine,
            lower,
            upper,
        } => {
            let r = match named_refinement(plan, refines, refine) {
                Ok(r) => r,
                Err(not_run) => return Ok((not_run, false)),
            };
            let none = std::collections::BTreeMap::new();
            let mut ends = Vec::new();
            for edge in [lower, upper] {
                let i = claims::boundary_index(r, edge, &none).unwrap_or(usize::MAX);
                ends.push(db.boundary(r, i)?);
            }
            let evaluated = ends.iter().all(BoundaryEvidence::settled);
            let mut o = verdict::gap(&ends[0].interval, &ends[1].interval, &c.expect);
            o.measured = format!("{upper} - {lower}: {}", o.measured);
            (o, evaluated)
        }
        Measure::BoundaryTrend {
            refine,
            edge,
            along,
        } => {
            let r = match named_refinement(plan, refines, refine) {
                Ok(r) => r,
                Err(not_run) => return Ok((not_run, false)),
            };
            let mut seq = Vec::new();
            let mut bracket_only = false;
            let mut evaluated = true;
            for (i, b) in r.boundaries.iter().enumerate() {
                if b.edge.name() != edge {
                    continue;
                }
                let Some(x) = b.fixed.iter().find(|(k, _)| k == along).map(|p| p.1) else {
                    continue;
                };
                let ev = db.boundary(r, i)?;
                evaluated &= ev.settled();
                let iv = match ev.interval {
                    evidence::BoundaryInterval::Ensemble { ci, .. } => [Some(ci[0]), Some(ci[1])],
                    // The open side unbounded: a trend rests on the closed side alone.
                    evidence::BoundaryInterval::Bound { ci, .. } => ci,
                    evidence::BoundaryInterval::Bracket([lo, hi]) => {
                        bracket_only = true;
                        [Some(lo), Some(hi)]
                    }
                    evidence::BoundaryInterval::None => [None, None],
                };
                seq.push((x, iv));
            }
            seq.sort_by(|a, b| a.0.total_cmp(&b.0));
            let t = match c.expect {
                Expect::Trend(t) => t,
                _ => claims::Trend::NonMonotone,
            };
            let mut o = verdict::trend_outcome(&seq, t, &format!("threshold against {along}"));
            if bracket_only {
                o.verdict = Verdict::Undecided;
                o.note = Some("bracket only".into());
            }
            (o, evaluated)
        }
    })
}

/// The refinement a claim names (relative to its sweep file), or, when it was not run, the
/// claim's outcome.
fn named_refinement<'a>(
    plan: &Plan,
    refines: &'a Refinements,
    rel: &str,
) -> Result<&'a Refinement, Outcome> {
    let path = plan.path.parent().unwrap_or(".".as_ref()).join(rel);
    refines.get(&path).ok_or_else(|| missing_refinement(&path))
}

fn missing_refinement(path: &std::path::Path) -> Outcome {
    Outcome {
        verdict: Verdict::Undecided,
        measured: format!("`{}` was not run", path.display()),
        value: None,
        err: None,
        interval: None,
        seeds: 0,
        note: Some("refinement not run".into()),
        split: false,
    }
}

fn unreachable_outcome() -> Outcome {
    Outcome {
        verdict: Verdict::Undecided,
        measured: "-".into(),
        value: None,
        err: None,
        interval: None,
        seeds: 0,
        note: Some("the comparison does not fit the measure".into()),
        split: false,
    }
}

/// The index of the step where a chain's parameter reverses (the last step for a chain that
/// goes one way).
pub fn turning_point(values: &[f64]) -> usize {
    if values.len() < 3 {
        return values.len().saturating_sub(1);
    }
    let dir = (values[1] - values[0]).signum();
    (1..values.len() - 1)
        .find(|&k| (values[k + 1] - values[k]).signum() != dir)
        .unwrap_or(values.len() - 1)
}

#[cfg(test)]
mod tests {
    use super::turning_point;

    #[test]
    fn a_chain_turns_where_its_parameter_reverses() {
        assert_eq!(turning_point(&[0.99, 0.9, 0.8, 0.9, 0.99]), 2);
        assert_eq!(turning_point(&[0.0, 0.2]), 1);
        assert_eq!(turning_point(&[1.0, 2.0, 3.0]), 2);
    }
}
