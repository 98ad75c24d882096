//! `boundary-gap`: two boundaries of one refine file, `upper` minus `lower` (their estimates),
//! with the interval from their 95 % intervals' far ends. A window between two edges exists
//! when it is positive.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::plan::Plan;
use crate::reproduce::evidence::BoundaryEvidence;
use crate::reproduce::expect::Expect;
use crate::reproduce::lookup::{boundary_index, read_refine};
use crate::reproduce::verdict;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundaryGap {
    pub refine: String,
    pub lower: String,
    pub upper: String,
}

impl Kind for BoundaryGap {
    fn name(&self) -> &'static str {
        "boundary-gap"
    }
    fn accepts(&self, expect: &Expect) -> bool {
        matches!(expect, Expect::Sign(_))
    }
    fn takes(&self) -> &'static str {
        "sign"
    }
    fn refines(&self) -> Vec<&str> {
        vec![&self.refine]
    }
    fn check(&self, plan: &Plan, _: &Expect) -> Result<(), KeyError> {
        let r = read_refine(plan, &self.refine)?;
        for (key, edge) in [
            ("measure.lower", &self.lower),
            ("measure.upper", &self.upper),
        ] {
            boundary_index(&r, edge, &BTreeMap::new()).map_err(|reason| (key.into(), reason))?;
        }
        if self.lower == self.upper {
            return Err(("measure.upper".into(), "the same edge as `lower`".into()));
        }
        Ok(())
    }
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError> {
        let r = match cx.refinement(&self.refine) {
            Ok(r) => r,
            Err(not_run) => return Ok(not_run),
        };
        let none = BTreeMap::new();
        let mut ends = Vec::new();
        for edge in [&self.lower, &self.upper] {
            let i = boundary_index(r, edge, &none).unwrap_or(usize::MAX);
            ends.push(cx.records.boundary(r, i)?);
        }
        let evaluated = ends.iter().all(BoundaryEvidence::settled);
        let mut o = verdict::gap(&ends[0].interval, &ends[1].interval, expect);
        o.measured = format!("{} - {}: {}", self.upper, self.lower, o.measured);
        Ok((o, evaluated))
    }
}
