//! `roll-change`: how a change of the scene changes the roll count, seed by seed. The count at
//! `point` minus the count at `reference.point` of the sweep file `reference.file` (relative to
//! the claim's file), paired by seed; the majority of the seeds' changes. "Unaltered" is a
//! change of 0.

use serde::{Deserialize, Serialize};

use super::{check_point, done, finish, mismatch, Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::plan::Plan;
use crate::reproduce::expect::{Expect, Expected, PointSel};
use crate::reproduce::lookup::point_jobs;
use crate::reproduce::verdict;

/// The point a change is taken from, in another sweep file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    pub file: String,
    pub point: PointSel,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RollChange {
    pub point: PointSel,
    pub reference: Reference,
    /// The reference sweep file's plan, planned once per claim (at its check or first
    /// evaluation).
    #[serde(skip)]
    planned: Planned,
}

/// A plan made once, or its refusal. Not part of a claim's identity: equal to every other.
#[derive(Clone, Debug, Default)]
struct Planned(std::sync::OnceLock<Result<Plan, KeyError>>);

impl PartialEq for Planned {
    fn eq(&self, _: &Planned) -> bool {
        true
    }
}

impl RollChange {
    /// The reference sweep file (relative to the claim's `plan`), planned once.
    fn reference_plan(&self, plan: &Plan) -> Result<&Plan, KeyError> {
        self.planned
            .0
            .get_or_init(|| {
                let path = plan
                    .path
                    .parent()
                    .unwrap_or(".".as_ref())
                    .join(&self.reference.file);
                crate::plan::plan_file(&path)
                    .map_err(|e| ("measure.reference.file".into(), e.to_string()))
            })
            .as_ref()
            .map_err(Clone::clone)
    }
}

impl Kind for RollChange {
    fn name(&self) -> &'static str {
        "roll-change"
    }
    fn accepts(&self, expect: &Expect) -> bool {
        matches!(expect, Expect::Equals(Expected::Count(_)))
    }
    fn takes(&self) -> &'static str {
        "equals a change of the count"
    }
    fn check(&self, plan: &Plan, _: &Expect) -> Result<(), KeyError> {
        check_point(plan, &self.point)?;
        let reference = self.reference_plan(plan)?;
        let seeds = |p: &Plan, at: &PointSel| -> Result<Vec<u64>, KeyError> {
            Ok(point_jobs(p, at, None)?
                .iter()
                .map(|&i| p.jobs[i].seed)
                .collect())
        };
        let ours = seeds(plan, &self.point)?;
        let theirs = seeds(reference, &self.reference.point)
            .map_err(|(k, r)| (k.replace("measure.", "measure.reference."), r))?;
        if let Some(s) = ours.iter().find(|s| !theirs.contains(s)) {
            return Err((
                "measure.reference.point".into(),
                format!("seed {s} is not run at the reference point: a change is paired by seed"),
            ));
        }
        Ok(())
    }
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError> {
        let Expect::Equals(Expected::Count(want)) = expect else {
            return Ok((mismatch(), true));
        };
        let Ok(reference) = self.reference_plan(cx.plan) else {
            return Ok((mismatch(), false));
        };
        let jobs = cx.point(&self.point, false)?;
        let idx = point_jobs(reference, &self.reference.point, None).unwrap_or_default();
        let refs: Vec<_> = idx
            .iter()
            .map(|&i| cx.records.job(&reference.jobs[i], false))
            .collect::<Result<_, _>>()?;
        let ours = done(&jobs);
        let mut votes = Vec::new();
        let mut shown = Vec::new();
        for j in &ours {
            let r = refs.iter().find(|r| r.seed == j.seed && r.done());
            let change = match (j.rolls, r.and_then(|r| r.rolls)) {
                (Some(a), Some(b)) => Some(a - b),
                _ => None,
            };
            shown.push(format!(
                "{} from {} (seed {})",
                j.rolls.map_or("-".into(), |n| n.to_string()),
                r.and_then(|r| r.rolls)
                    .map_or("-".into(), |n| n.to_string()),
                j.seed
            ));
            votes.push(change);
        }
        let o = verdict::on_majority(&votes, *want, format!("rolls {}", shown.join(", ")));
        let mut all = jobs.clone();
        all.extend(refs);
        Ok(finish(o, &all))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_is_planned_once() {
        let m: RollChange = toml::from_str(
            "point = { at = { R = 1.0 } }\nreference = { file = \"no-such-sweep.toml\", point = { at = { R = 1.0 } } }",
        )
        .expect("a roll change");
        let plan = crate::plan::plan_text(
            include_str!("../../../sweeps/paper/fig2_rolls.toml"),
            std::path::Path::new("sweeps/paper/fig2_rolls.toml"),
        )
        .expect("the demo plans");
        let first = m.reference_plan(&plan).unwrap_err();
        assert_eq!(first.0, "measure.reference.file");
        assert!(m.planned.0.get().is_some());
        assert_eq!(m.reference_plan(&plan).unwrap_err(), first);
        assert_eq!(m, m.clone());
    }
}
