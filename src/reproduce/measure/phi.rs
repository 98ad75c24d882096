//! `phi`: the circulation Phi at a point, the mean over its seeds with its standard error.

use serde::{Deserialize, Serialize};

use super::{done, finish, point_value, Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::plan::Plan;
use crate::reproduce::expect::{Expect, PointSel};
use crate::reproduce::verdict;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Phi {
    pub point: PointSel,
}

impl Kind for Phi {
    fn name(&self) -> &'static str {
        "phi"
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
        let jobs = cx.point(&self.point, false)?;
        Ok(finish(verdict::phi(&done(&jobs), expect), &jobs))
    }
}
