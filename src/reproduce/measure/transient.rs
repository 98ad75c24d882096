//! `transient`: the largest departure of a sub-window inside [`from`, `until`] from the later
//! state (the sub-windows that start at or after `until`), in the later state's sub-window
//! standard deviations: how significant a transient roll is, judged by the majority of seeds.

use serde::{Deserialize, Serialize};

use super::{check_point, done, finish, Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::plan::Plan;
use crate::reproduce::expect::{Expect, PointSel};
use crate::reproduce::verdict;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Transient {
    pub point: PointSel,
    #[serde(default)]
    pub from: f64,
    pub until: f64,
}

impl Kind for Transient {
    fn name(&self) -> &'static str {
        "transient"
    }
    fn accepts(&self, expect: &Expect) -> bool {
        matches!(expect, Expect::Above(_))
    }
    fn takes(&self) -> &'static str {
        "above"
    }
    fn check(&self, plan: &Plan, _: &Expect) -> Result<(), KeyError> {
        let (from, until) = (self.from, self.until);
        if !(from.is_finite() && until.is_finite() && from < until) {
            return Err((
                "measure.until".into(),
                format!("from = {from}, until = {until}: allowed finite from < until"),
            ));
        }
        check_point(plan, &self.point)
    }
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError> {
        let jobs = cx.point(&self.point, false)?;
        let threshold = match expect {
            Expect::Above(x) => *x,
            _ => f64::INFINITY,
        };
        let o = verdict::transient(&done(&jobs), self.from, self.until, threshold);
        Ok(finish(o, &jobs))
    }
}
