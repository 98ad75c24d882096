//! `chain-edge`: along one leg of every chain of the sweep (one chain per seed), where the
//! class first changes from `from` to `to`: each chain's bracket of `quantity` ("R", or the
//! chained parameter's name) between the two steps, and the ensemble's 95 % interval for the
//! mean edge (`chain::ensemble`).

use serde::{Deserialize, Serialize};

use super::chain::{self, Leg, LegSteps};
use super::{finish, Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::observe::{Class, Transition};
use crate::plan::Plan;
use crate::reproduce::expect::Expect;
use crate::reproduce::verdict::{self, Outcome, Verdict, MIN_SEEDS};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainEdge {
    pub leg: Leg,
    pub transition: Transition,
    pub from: Class,
    pub to: Class,
    pub quantity: String,
}

impl Kind for ChainEdge {
    fn name(&self) -> &'static str {
        "chain-edge"
    }
    fn accepts(&self, expect: &Expect) -> bool {
        matches!(expect, Expect::Within(_) | Expect::Contains(_))
    }
    fn takes(&self) -> &'static str {
        "within or contains"
    }
    fn check(&self, plan: &Plan, _: &Expect) -> Result<(), KeyError> {
        if self.from == self.to {
            return Err(("measure.to".into(), "the same class as `from`".into()));
        }
        chain::check(plan, &self.quantity)
    }
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError> {
        let (legs, all) = chain::legs(cx, self.leg, &self.quantity)?;
        let e = LegEdge {
            leg: self.leg,
            transition: self.transition,
            from: self.from,
            to: self.to,
        };
        let (brackets, missing) = e.brackets(&legs);
        let what = format!("{} edge ({})", self.leg.name(), e.describe(&self.quantity));
        let o = match decided(&brackets, missing.len(), legs.len()) {
            Err(o) => o.with_measured(format!("{what}: {}", missing.join("; "))),
            Ok((est, ci)) => {
                let mut o =
                    verdict::interval([Some(ci[0]), Some(ci[1])], brackets.len(), expect, "");
                o.value = Some(est);
                o.measured = format!("{what}: {}", show(est, ci, brackets.len(), &missing));
                o
            }
        };
        Ok(finish(o, &all))
    }
}

/// A transition along one leg, as the chain measures name it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegEdge {
    pub leg: Leg,
    pub transition: Transition,
    pub from: Class,
    pub to: Class,
}

impl LegEdge {
    /// Each chain's bracket of the edge; and, for the chains without one, why (by seed).
    pub fn brackets(&self, legs: &[LegSteps]) -> (Vec<[f64; 2]>, Vec<String>) {
        let mut found = Vec::new();
        let mut missing = Vec::new();
        for l in legs {
            match self.bracket(l) {
                Some(b) => found.push(b),
                None => missing.push(format!("seed {}: no change", l.seed)),
            }
        }
        (found, missing)
    }

    /// One chain's bracket of the edge (None: the leg shows no such change).
    pub fn bracket(&self, l: &LegSteps) -> Option<[f64; 2]> {
        let steps: Vec<(f64, Option<Class>)> = l
            .steps
            .iter()
            .map(|s| (s.q, s.class(self.transition)))
            .collect();
        chain::edge(&steps, self.from, self.to)
    }

    pub fn describe(&self, quantity: &str) -> String {
        format!("{} to {} in {quantity}", self.from.name(), self.to.name())
    }
}

/// The ensemble of `brackets`, or the undecided or disagreeing outcome when it rests on too
/// few chains: fewer than `MIN_SEEDS` chains with an edge is undecided, and a majority of
/// chains without one disagrees (the leg shows no such change).
pub fn decided(
    brackets: &[[f64; 2]],
    missing: usize,
    chains: usize,
) -> Result<(f64, [f64; 2]), Outcome> {
    if 2 * missing > chains {
        return Err(Outcome::new(Verdict::Disagrees, String::new(), chains)
            .noted(format!("{missing} of {chains} chains show no such change")));
    }
    if brackets.len() < MIN_SEEDS {
        return Err(
            Outcome::new(Verdict::Undecided, String::new(), chains).noted(format!(
                "{} chain(s) with an edge: an ensemble rests on at least {MIN_SEEDS}",
                brackets.len()
            )),
        );
    }
    chain::ensemble(brackets).ok_or_else(|| Outcome::new(Verdict::Undecided, String::new(), chains))
}

/// An ensemble value in words.
pub fn show(est: f64, ci: [f64; 2], n: usize, missing: &[String]) -> String {
    let d = verdict::decimals(0.5 * (ci[1] - ci[0]).abs().max(1e-12));
    let mut s = format!("{est:.d$} [{:.d$}, {:.d$}] over {n} chains", ci[0], ci[1]);
    if !missing.is_empty() {
        s.push_str(&format!(" ({})", missing.join("; ")));
    }
    s
}
