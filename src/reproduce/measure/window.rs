//! `window`: along grid axis `along` (the other coordinates in `point`), the interval of its
//! values where the class is `class`, widened to the neighbouring values of another class.

use serde::{Deserialize, Serialize};

use super::{finish, Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::observe::{Class, Transition};
use crate::plan::Plan;
use crate::reproduce::evidence::JobEvidence;
use crate::reproduce::expect::{Expect, PointSel};
use crate::reproduce::lookup::{coordinate, grid_axis, point_jobs};
use crate::reproduce::verdict;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Window {
    pub point: PointSel,
    pub along: String,
    pub transition: Transition,
    pub class: Class,
}

impl Kind for Window {
    fn name(&self) -> &'static str {
        "window"
    }
    fn accepts(&self, expect: &Expect) -> bool {
        // A bracket from one realisation only `within`: with `contains`, an undecided value
        // widens the bracket and the claim gets easier to pass as the data get worse.
        matches!(expect, Expect::Within(_))
    }
    fn takes(&self) -> &'static str {
        "within"
    }
    fn check(&self, plan: &Plan, _: &Expect) -> Result<(), KeyError> {
        grid_axis(plan, &self.along).map_err(|r| ("measure.along".to_string(), r))?;
        if self.point.at.contains_key(&self.along) {
            return Err((
                format!("measure.point.at.{}", self.along),
                "the axis the window runs along is not fixed".into(),
            ));
        }
        point_jobs(plan, &self.point, Some(&self.along)).map(|_| ())
    }
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError> {
        let idx = point_jobs(cx.plan, &self.point, Some(&self.along)).unwrap_or_default();
        let jobs = cx.load(&idx, false)?;
        let (values, seeds) = classes_along(&jobs, cx.plan, &idx, &self.along, self.transition);
        let o = verdict::window_outcome(&values, self.class, expect, seeds);
        Ok(finish(o, &jobs))
    }
}

/// Groups `jobs` (the plan's jobs `idx`) by the value of axis `along` (sorted), each with its
/// majority class; and the fewest seeds of a value.
pub fn classes_along(
    jobs: &[JobEvidence],
    plan: &Plan,
    idx: &[usize],
    along: &str,
    transition: Transition,
) -> (Vec<(f64, Option<Class>)>, usize) {
    let mut groups: Vec<(f64, Vec<Option<Class>>)> = Vec::new();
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
        .map(|(x, votes)| (x, verdict::majority(&votes)))
        .collect();
    (values, seeds)
}
