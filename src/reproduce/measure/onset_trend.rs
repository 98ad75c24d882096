//! `onset-trend`: for each value of grid axis `along`, the onset's bracket along axis `over`
//! (the highest still value below the lowest convecting one; majority over seeds), and the
//! shape of that sequence.

use serde::{Deserialize, Serialize};

use super::window::classes_along;
use super::{finish, mismatch, Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::observe::Transition;
use crate::plan::Plan;
use crate::reproduce::evidence::JobEvidence;
use crate::reproduce::expect::Expect;
use crate::reproduce::lookup::{coordinate, grid_axis};
use crate::reproduce::verdict::{self, Verdict};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OnsetTrend {
    pub along: String,
    pub over: String,
}

impl Kind for OnsetTrend {
    fn name(&self) -> &'static str {
        "onset-trend"
    }
    fn accepts(&self, expect: &Expect) -> bool {
        matches!(expect, Expect::Trend(_))
    }
    fn takes(&self) -> &'static str {
        "trend"
    }
    fn check(&self, plan: &Plan, _: &Expect) -> Result<(), KeyError> {
        grid_axis(plan, &self.along).map_err(|r| ("measure.along".to_string(), r))?;
        grid_axis(plan, &self.over).map_err(|r| ("measure.over".to_string(), r))?;
        if self.along == self.over {
            return Err(("measure.over".into(), "the same axis as `along`".into()));
        }
        Ok(())
    }
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError> {
        let Expect::Trend(t) = expect else {
            return Ok((mismatch(), true));
        };
        let plan = cx.plan;
        let all: Vec<usize> = (0..plan.jobs.len()).collect();
        let jobs = cx.load(&all, false)?;
        let mut along_values: Vec<f64> = all
            .iter()
            .filter_map(|&i| coordinate(&plan.jobs[i], &self.along))
            .collect();
        along_values.sort_by(f64::total_cmp);
        along_values.dedup();
        let mut seq = Vec::new();
        let mut seeds = usize::MAX;
        for a in along_values {
            let idx: Vec<usize> = all
                .iter()
                .copied()
                .filter(|&i| coordinate(&plan.jobs[i], &self.along) == Some(a))
                .collect();
            let sub: Vec<JobEvidence> = idx.iter().map(|&i| jobs[i].clone()).collect();
            let (values, s) = classes_along(&sub, plan, &idx, &self.over, Transition::Onset);
            seeds = seeds.min(s);
            seq.push((a, verdict::onset_bracket(&values).unwrap_or([None, None])));
        }
        let what = format!("onset bracket in {} against {}", self.over, self.along);
        let mut o = verdict::trend_outcome(&seq, *t, &what);
        if seeds < verdict::MIN_SEEDS {
            o.verdict = Verdict::Undecided;
            o.note = Some(format!(
                "{seeds} seed(s) per point: a class rests on at least {}",
                verdict::MIN_SEEDS
            ));
        }
        Ok(finish(o, &jobs))
    }
}
