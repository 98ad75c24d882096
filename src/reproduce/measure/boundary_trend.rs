//! `boundary-trend`: the boundaries of a refine file along its `across` axis `along`, for one
//! edge, and the shape of that sequence.

use serde::{Deserialize, Serialize};

use super::{mismatch, Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::plan::Plan;
use crate::plot::ticks::format_significant;
use crate::reproduce::evidence::BoundaryInterval;
use crate::reproduce::expect::Expect;
use crate::reproduce::lookup::read_refine;
use crate::reproduce::verdict;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundaryTrend {
    pub refine: String,
    pub edge: String,
    pub along: String,
}

impl Kind for BoundaryTrend {
    fn name(&self) -> &'static str {
        "boundary-trend"
    }
    fn accepts(&self, expect: &Expect) -> bool {
        matches!(expect, Expect::Trend(_) | Expect::Changes(_))
    }
    fn takes(&self) -> &'static str {
        "trend or changes"
    }
    fn refines(&self) -> Vec<&str> {
        vec![&self.refine]
    }
    fn check(&self, plan: &Plan, expect: &Expect) -> Result<(), KeyError> {
        // A trend needs three points to be told from its opposite; a change, two.
        let least = if matches!(expect, Expect::Changes(_)) {
            2
        } else {
            3
        };
        let r = read_refine(plan, &self.refine)?;
        let n = r
            .boundaries
            .iter()
            .filter(|b| b.edge.name() == self.edge && b.fixed.iter().any(|(k, _)| *k == self.along))
            .count();
        if n < least {
            return Err((
                "measure.along".into(),
                format!(
                    "\"{}\": `{}` has {n} boundaries of edge \"{}\" across it; `{}` needs \
                     {least} or more",
                    self.along,
                    r.path.display(),
                    self.edge,
                    crate::reproduce::expect::expect_name(expect),
                ),
            ));
        }
        Ok(())
    }
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError> {
        if !self.accepts(expect) {
            return Ok((mismatch(), true));
        }
        let r = match cx.refinement(&self.refine) {
            Ok(r) => r,
            Err(not_run) => return Ok(not_run),
        };
        // (value along the axis, the interval shown, the interval the verdict uses)
        let mut seq = Vec::new();
        let mut evaluated = true;
        for (i, b) in r.boundaries.iter().enumerate() {
            if b.edge.name() != self.edge {
                continue;
            }
            let Some(x) = b.fixed.iter().find(|(k, _)| *k == self.along).map(|p| p.1) else {
                continue;
            };
            let ev = cx.records.boundary(r, i)?;
            evaluated &= ev.settled();
            let (shown, used) = match ev.interval {
                BoundaryInterval::Ensemble { ci, .. } => {
                    let iv = [Some(ci[0]), Some(ci[1])];
                    (iv, iv)
                }
                // The open side unbounded: a trend rests on the closed side alone.
                BoundaryInterval::Bound { ci, .. } => (ci, ci),
                // A bracket is no interval of the threshold: the point is unknown, and only
                // a verdict that no value of it could overturn stands (`verdict::trend`).
                BoundaryInterval::Bracket([lo, hi]) => ([Some(lo), Some(hi)], [None, None]),
                BoundaryInterval::None => ([None, None], [None, None]),
            };
            seq.push((
                x,
                shown,
                used,
                matches!(ev.interval, BoundaryInterval::Bracket(_)),
            ));
        }
        seq.sort_by(|a, b| a.0.total_cmp(&b.0));
        let what = format!("threshold against {}", self.along);
        let intervals: Vec<_> = seq.iter().map(|s| s.2).collect();
        let v = match expect {
            Expect::Trend(t) => verdict::trend(&intervals, *t),
            Expect::Changes(span) => verdict::changes(&intervals, *span),
            _ => unreachable!("accepted above"),
        };
        let shown: Vec<_> = seq.iter().map(|s| (s.0, s.1)).collect();
        let mut o = verdict::sequence_outcome(&shown, v, &what);
        let bracketed: Vec<String> = seq
            .iter()
            .filter(|s| s.3)
            .map(|s| format_significant(s.0, 3))
            .collect();
        if !bracketed.is_empty() {
            let unused = format!(
                "bracket only at {} = {}, not used",
                self.along,
                bracketed.join(", ")
            );
            o.note = Some(match o.note {
                Some(n) => format!("{unused}; {n}"),
                None => unused,
            });
        }
        Ok((o, evaluated))
    }
}
