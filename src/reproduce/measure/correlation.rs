//! `correlation`: the Pearson correlation over grid cells of two fields, the mean over seeds.
//! With `below`, of their horizontal deviations (each cell's value minus its row's mean) in the
//! rows whose centre lies below that height: the lateral structure of a convecting layer,
//! without the vertical stratification that the whole box mixes in.

use serde::{Deserialize, Serialize};

use super::{done, finish, point_value, Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::plan::Plan;
use crate::reproduce::expect::{Expect, FieldName, PointSel};
use crate::reproduce::verdict;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Correlation {
    pub point: PointSel,
    pub fields: [FieldName; 2],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub below: Option<f64>,
}

impl Kind for Correlation {
    fn name(&self) -> &'static str {
        "correlation"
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
        let o = verdict::correlation(&done(&jobs), self.fields, self.below, expect);
        Ok(finish(o, &jobs))
    }
}
