//! `effective-onset`: a mixture's threshold against the pure gas's, through the effective
//! restitution. For each `across` point of the mixture's refinement (`mixture`, a threshold in
//! chi), the R_eff that the mixture's 95 % interval in chi spans (`plan`'s R_eff = pi (1 - r_eff)
//! N_layers^2, r_eff the composition-weighted mean of the restitutions), over the pure gas's
//! onset R_c at the same point (`pure`, a threshold in R of the same scene): the ratio's interval
//! from the two intervals' far ends. The effective-restitution picture holds where the ratio's
//! interval holds 1 (`contains = 1`) at every point.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{mismatch, Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::plan::Plan;
use crate::refine::Refinement;
use crate::reproduce::evidence::BoundaryInterval;
use crate::reproduce::expect::Expect;
use crate::reproduce::lookup::{boundary_index, read_refine};
use crate::reproduce::verdict::{self, Outcome, Verdict};

/// One boundary of a refine file: its path (relative to the claim's file) and edge.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Edge {
    pub refine: String,
    pub edge: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EffectiveOnset {
    pub mixture: Edge,
    pub pure: Edge,
}

impl Kind for EffectiveOnset {
    fn name(&self) -> &'static str {
        "effective-onset"
    }
    fn accepts(&self, expect: &Expect) -> bool {
        matches!(expect, Expect::Contains(_))
    }
    fn takes(&self) -> &'static str {
        "contains"
    }
    fn refines(&self) -> Vec<&str> {
        vec![&self.mixture.refine, &self.pure.refine]
    }
    fn check(&self, plan: &Plan, _: &Expect) -> Result<(), KeyError> {
        let m = read_refine(plan, &self.mixture.refine)
            .map_err(|(_, r)| ("measure.mixture.refine".to_string(), r))?;
        let p = read_refine(plan, &self.pure.refine)
            .map_err(|(_, r)| ("measure.pure.refine".to_string(), r))?;
        for (key, r, want) in [("measure.mixture", &m, "chi"), ("measure.pure", &p, "R")] {
            if r.section.parameter != want {
                return Err((
                    format!("{key}.refine"),
                    format!(
                        "`{}` searches `{}`: the {} threshold is searched in `{want}`",
                        r.path.display(),
                        r.section.parameter,
                        if want == "chi" {
                            "mixture's"
                        } else {
                            "pure gas's"
                        }
                    ),
                ));
            }
        }
        let mut points = 0;
        for b in m
            .boundaries
            .iter()
            .filter(|b| b.edge.name() == self.mixture.edge)
        {
            points += 1;
            boundary_index(&p, &self.pure.edge, &fixed(&b.fixed))
                .map_err(|r| ("measure.pure.edge".to_string(), r))?;
            m.plan_probe(&b.fixed, b.search.lo, None, &[])
                .map_err(|e| ("measure.mixture.refine".to_string(), e.to_string()))?;
        }
        if points == 0 {
            return Err((
                "measure.mixture.edge".into(),
                format!(
                    "`{}` has no boundary of edge \"{}\"",
                    m.path.display(),
                    self.mixture.edge
                ),
            ));
        }
        Ok(())
    }
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError> {
        let Expect::Contains(want) = expect else {
            return Ok((mismatch(), true));
        };
        let (m, p) = match (
            cx.refinement(&self.mixture.refine),
            cx.refinement(&self.pure.refine),
        ) {
            (Ok(m), Ok(p)) => (m, p),
            (Err(not_run), _) | (_, Err(not_run)) => return Ok(not_run),
        };
        let mut evaluated = true;
        let mut shown = Vec::new();
        let mut verdicts = Vec::new();
        for (i, b) in m.boundaries.iter().enumerate() {
            if b.edge.name() != self.mixture.edge {
                continue;
            }
            let j = boundary_index(p, &self.pure.edge, &fixed(&b.fixed)).unwrap_or(usize::MAX);
            let (mb, pb) = (cx.records.boundary(m, i)?, cx.records.boundary(p, j)?);
            evaluated &= mb.settled() && pb.settled();
            let at = b.fixed_json();
            let (Some(chi), Some(rc)) = (closed(&mb.interval), closed(&pb.interval)) else {
                shown.push(format!("{at}: no closed interval"));
                verdicts.push(Verdict::Undecided);
                continue;
            };
            let r_eff = [chi[0], chi[1]].map(|x| big_r_eff(m, &b.fixed, x));
            let (lo, hi) = (r_eff[0].min(r_eff[1]), r_eff[0].max(r_eff[1]));
            let ratio = [lo / rc[1], hi / rc[0]];
            let inside = ratio[0] <= *want && *want <= ratio[1];
            verdicts.push(if inside {
                Verdict::Agrees
            } else {
                Verdict::Disagrees
            });
            let d = verdict::decimals(0.5 * (hi - lo).max(1e-9));
            shown.push(format!(
                "{at}: R_eff [{lo:.d$}, {hi:.d$}] at chi [{:.3}, {:.3}], R_c [{:.d$}, {:.d$}], ratio [{:.2}, {:.2}]",
                chi[0], chi[1], rc[0], rc[1], ratio[0], ratio[1]
            ));
        }
        let v = if verdicts.contains(&Verdict::Disagrees) {
            Verdict::Disagrees
        } else if verdicts.is_empty() || verdicts.contains(&Verdict::Undecided) {
            Verdict::Undecided
        } else {
            Verdict::Agrees
        };
        let o = Outcome::new(v, shown.join("; "), verdicts.len());
        Ok((o, evaluated))
    }
}

/// An `across` point as `boundary_index` takes it.
fn fixed(f: &[(String, f64)]) -> BTreeMap<String, f64> {
    f.iter().cloned().collect()
}

/// A boundary's 95 % interval when both its ends are known.
fn closed(i: &BoundaryInterval) -> Option<[f64; 2]> {
    match i {
        BoundaryInterval::Ensemble { ci, .. } => Some(*ci),
        _ => None,
    }
}

/// The R_eff of the mixture's scene at `chi` (the plan's own number).
fn big_r_eff(m: &Refinement, fixed: &[(String, f64)], chi: f64) -> f64 {
    m.plan_probe(fixed, chi.clamp(0.0, 1.0), None, &[])
        .ok()
        .and_then(|p| p.jobs.last().map(|j| j.numbers.big_r_eff))
        .unwrap_or(f64::NAN)
}
