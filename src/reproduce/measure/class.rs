//! `class`: the class of a point for a transition (`observe::classify`), the majority over its
//! seeds.

use serde::{Deserialize, Serialize};

use super::{check_point, done, finish, mismatch, Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::observe::Transition;
use crate::plan::Plan;
use crate::reproduce::expect::{Expect, Expected, PointSel};
use crate::reproduce::verdict;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassAt {
    pub point: PointSel,
    pub transition: Transition,
}

impl Kind for ClassAt {
    fn name(&self) -> &'static str {
        "class"
    }
    fn accepts(&self, expect: &Expect) -> bool {
        matches!(expect, Expect::Equals(Expected::Class(_)))
    }
    fn takes(&self) -> &'static str {
        "equals a class"
    }
    fn check(&self, plan: &Plan, _: &Expect) -> Result<(), KeyError> {
        check_point(plan, &self.point)
    }
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError> {
        let jobs = cx.point(&self.point, false)?;
        let o = match expect {
            Expect::Equals(Expected::Class(k)) => verdict::class(&done(&jobs), self.transition, *k),
            _ => mismatch(),
        };
        Ok(finish(o, &jobs))
    }
}
