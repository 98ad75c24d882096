//! `rolls`: the roll count at a point, the majority over its seeds.

use serde::{Deserialize, Serialize};

use super::{check_point, done, finish, mismatch, Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::engine::Lateral;
use crate::plan::Plan;
use crate::reproduce::expect::{Expect, Expected, PointSel};
use crate::reproduce::lookup::point_jobs;
use crate::reproduce::verdict;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rolls {
    pub point: PointSel,
}

impl Kind for Rolls {
    fn name(&self) -> &'static str {
        "rolls"
    }
    fn accepts(&self, expect: &Expect) -> bool {
        match expect {
            Expect::Equals(Expected::Count(n)) => *n >= 0,
            Expect::AtLeast(n) => *n >= 1,
            Expect::Parity(_) => true,
            _ => false,
        }
    }
    fn takes(&self) -> &'static str {
        "equals a count, at-least a count of 1 or more, or parity"
    }
    fn check(&self, plan: &Plan, expect: &Expect) -> Result<(), KeyError> {
        check_point(plan, &self.point)?;
        let periodic = point_jobs(plan, &self.point, None)?
            .iter()
            .any(|&i| plan.jobs[i].scene.box_.lateral == Lateral::Periodic);
        if periodic && matches!(expect, Expect::Parity(_)) {
            return Err((
                "expect".into(),
                "parity at a point with periodic side walls: the roll counter counts only even \
                 numbers there, so the claim could not fail"
                    .into(),
            ));
        }
        Ok(())
    }
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError> {
        let jobs = cx.point(&self.point, false)?;
        let d = done(&jobs);
        let o = match expect {
            Expect::Equals(Expected::Count(n)) => verdict::rolls(&d, *n),
            Expect::AtLeast(n) => verdict::rolls_at_least(&d, *n),
            Expect::Parity(p) => verdict::rolls_parity(&d, *p),
            _ => mismatch(),
        };
        Ok(finish(o, &jobs))
    }
}
