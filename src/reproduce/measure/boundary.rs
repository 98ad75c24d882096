//! `boundary`: a boundary of a refine file (path relative to the claim's sweep file), its
//! `edge` at its `across` point `at`: the ensemble interval, a one-sided bound or a bracket.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::plan::Plan;
use crate::reproduce::expect::Expect;
use crate::reproduce::lookup::{boundary_index, read_refine};
use crate::reproduce::verdict;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Boundary {
    pub refine: String,
    pub edge: String,
    #[serde(default)]
    pub at: BTreeMap<String, f64>,
}

impl Kind for Boundary {
    fn name(&self) -> &'static str {
        "boundary"
    }
    fn accepts(&self, expect: &Expect) -> bool {
        matches!(expect, Expect::Contains(_) | Expect::Within(_))
    }
    fn takes(&self) -> &'static str {
        "contains or within"
    }
    fn refines(&self) -> Vec<&str> {
        vec![&self.refine]
    }
    fn check(&self, plan: &Plan, expect: &Expect) -> Result<(), KeyError> {
        let r = read_refine(plan, &self.refine)?;
        let i = boundary_index(&r, &self.edge, &self.at)
            .map_err(|reason| ("measure.at".to_string(), reason))?;
        let s = &r.boundaries[i].search;
        let (lo, hi) = (s.lo.min(s.hi), s.lo.max(s.hi));
        let reachable = match expect {
            Expect::Within([a, b]) => *b > lo && *a < hi,
            Expect::Contains(x) => (lo..=hi).contains(x),
            _ => true,
        };
        if !reachable {
            return Err((
                "expect".into(),
                format!(
                    "the boundary is searched in [{lo}, {hi}] (`{}`): an interval there could \
                     never agree",
                    r.path.display()
                ),
            ));
        }
        Ok(())
    }
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError> {
        let r = match cx.refinement(&self.refine) {
            Ok(r) => r,
            Err(not_run) => return Ok(not_run),
        };
        let i = boundary_index(r, &self.edge, &self.at).unwrap_or(usize::MAX);
        let b = cx.records.boundary(r, i)?;
        let mut o = verdict::boundary(&b.interval, expect);
        o.measured = format!(
            "{} ({}; {} jobs, {:.0} CPU-s)",
            o.measured,
            b.status.map_or("not registered", |s| s.name()),
            b.jobs,
            b.cpu_s
        );
        // What counts as convection, as a systematic beside the statistical interval.
        if let Some(s) = &b.systematic {
            o.measured = format!("{}; {}", o.measured, s.describe(3));
        }
        Ok((o, b.settled()))
    }
}
