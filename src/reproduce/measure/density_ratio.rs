//! `density-ratio`: gamma - 1, gamma = n_2 / n_1 the ratio of the species' numbers in the rows
//! whose centre lies below `below` (the paper's density ratio near the base), the mean over
//! seeds.

use serde::{Deserialize, Serialize};

use super::{done, finish, point_value, Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::plan::Plan;
use crate::reproduce::expect::{Expect, PointSel};
use crate::reproduce::verdict;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DensityRatio {
    pub point: PointSel,
    pub below: f64,
}

impl Kind for DensityRatio {
    fn name(&self) -> &'static str {
        "density-ratio"
    }
    fn accepts(&self, expect: &Expect) -> bool {
        point_value::accepts(expect)
    }
    fn takes(&self) -> &'static str {
        point_value::TAKES
    }
    fn check(&self, plan: &Plan, _: &Expect) -> Result<(), KeyError> {
        point_value::check(plan, &self.point)
    }
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError> {
        let jobs = cx.point(&self.point, true)?;
        let o = verdict::density_ratio(&done(&jobs), self.below, expect);
        Ok(finish(o, &jobs))
    }
}
