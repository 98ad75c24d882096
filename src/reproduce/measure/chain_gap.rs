//! `chain-gap`: the hysteresis window along chains that go out and back. In each chain (one
//! per seed), the `upper` edge (on one leg) minus the `lower` edge (on the other), paired
//! within the chain; the window exists when the ensemble's 95 % interval for the mean gap is
//! positive. Each chain's gap lies in [a_up - b_lo, b_up - a_lo], its two brackets' far ends,
//! and `chain::ensemble` keeps that width.

use serde::{Deserialize, Serialize};

use super::chain;
use super::chain_edge::{decided, show, LegEdge};
use super::{finish, Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::plan::Plan;
use crate::reproduce::expect::Expect;
use crate::reproduce::verdict::{self, Outcome};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainGap {
    pub upper: LegEdge,
    pub lower: LegEdge,
    pub quantity: String,
}

impl Kind for ChainGap {
    fn name(&self) -> &'static str {
        "chain-gap"
    }
    fn accepts(&self, expect: &Expect) -> bool {
        matches!(expect, Expect::Sign(_))
    }
    fn takes(&self) -> &'static str {
        "sign"
    }
    fn check(&self, plan: &Plan, _: &Expect) -> Result<(), KeyError> {
        for (key, e) in [
            ("measure.upper", &self.upper),
            ("measure.lower", &self.lower),
        ] {
            if e.from == e.to {
                return Err((format!("{key}.to"), "the same class as `from`".into()));
            }
        }
        if self.upper == self.lower {
            return Err(("measure.lower".into(), "the same edge as `upper`".into()));
        }
        chain::check(plan, &self.quantity)
    }
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError> {
        let (legs, all) = chain::legs_each(cx, &[self.upper.leg, self.lower.leg], &self.quantity)?;
        let (up_legs, lo_legs) = (&legs[0], &legs[1]);
        let mut gaps = Vec::new();
        let mut missing = Vec::new();
        let (mut ups, mut los) = (Vec::new(), Vec::new());
        for (u, l) in up_legs.iter().zip(lo_legs) {
            match (self.upper.bracket(u), self.lower.bracket(l)) {
                (Some(a), Some(b)) => {
                    gaps.push([a[0] - b[1], a[1] - b[0]]);
                    ups.push(a);
                    los.push(b);
                }
                (up, _) => missing.push(format!(
                    "seed {}: no {} edge",
                    u.seed,
                    if up.is_none() {
                        self.upper.leg.name()
                    } else {
                        self.lower.leg.name()
                    }
                )),
            }
        }
        let what = |e: &LegEdge| format!("{} leg, {}", e.leg.name(), e.describe(&self.quantity));
        let o = match decided(&gaps, missing.len(), up_legs.len()) {
            Err(o) => o.with_measured(format!("upper - lower edge: {}", missing.join("; "))),
            Ok((est, ci)) => {
                let mut o = gap_outcome(est, ci, gaps.len(), expect);
                let edges =
                    [(&self.upper, &ups), (&self.lower, &los)].map(
                        |(e, b)| match chain::ensemble(b) {
                            Some((x, c)) => format!("{}: {}", what(e), show(x, c, b.len(), &[])),
                            None => format!("{}: -", what(e)),
                        },
                    );
                o.measured = format!(
                    "upper - lower edge: {} (edges {}; {})",
                    show(est, ci, gaps.len(), &missing),
                    edges[0],
                    edges[1]
                );
                o
            }
        };
        Ok(finish(o, &all))
    }
}

/// The gap's sign against `expect`, decided by its interval.
fn gap_outcome(est: f64, ci: [f64; 2], n: usize, expect: &Expect) -> Outcome {
    let within = match expect {
        Expect::Sign(crate::reproduce::expect::Sign::Positive) => [0.0, f64::INFINITY],
        Expect::Sign(crate::reproduce::expect::Sign::Negative) => [f64::NEG_INFINITY, 0.0],
        _ => [f64::NAN, f64::NAN],
    };
    let mut o = verdict::interval([Some(ci[0]), Some(ci[1])], n, &Expect::Within(within), "");
    o.value = Some(est);
    o
}
