//! `switch`: how abruptly a transition happens along one leg of every chain (one per seed). In
//! each chain, the two steps that bracket the leg's edge (the last `from` step and the first
//! `to` step, `chain-edge`) are joined in time order, and their sub-window Phi series is cut
//! where the means on either side differ most (at least `MIN_SIDE` sub-windows each side):
//! that largest change, over the leg's strongest single roll, is the chain's switch. The
//! ensemble's mean with its standard error over chains, decided at 2 standard errors.
//!
//! A discontinuous transition jumps between two states, within one run (a run that switches
//! in mid-window) or from one step to the next: either way a change of the order of the roll
//! itself (`above`). A continuous one moves by small amounts from step to step, each run
//! stationary, and no cut finds more than a step's share of the roll.

use serde::{Deserialize, Serialize};

use super::chain::{self, Leg, LegSteps};
use super::chain_edge::LegEdge;
use super::roll_strength::{decide, peak};
use super::{finish, Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::observe::{Class, Transition};
use crate::plan::Plan;
use crate::reproduce::expect::Expect;

/// The fewest sub-windows on each side of a cut.
pub const MIN_SIDE: usize = 2;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Switch {
    pub leg: Leg,
    pub transition: Transition,
    pub from: Class,
    pub to: Class,
}

impl Switch {
    fn edge(&self) -> LegEdge {
        LegEdge {
            leg: self.leg,
            transition: self.transition,
            from: self.from,
            to: self.to,
        }
    }
}

impl Kind for Switch {
    fn name(&self) -> &'static str {
        "switch"
    }
    fn accepts(&self, expect: &Expect) -> bool {
        matches!(expect, Expect::Above(_) | Expect::Below(_))
    }
    fn takes(&self) -> &'static str {
        "above or below"
    }
    fn check(&self, plan: &Plan, _: &Expect) -> Result<(), KeyError> {
        if self.from == self.to {
            return Err(("measure.to".into(), "the same class as `from`".into()));
        }
        chain::check(plan, "R")
    }
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError> {
        let edge = self.edge();
        let (legs, all) = chain::legs(cx, self.leg, "R")?;
        let mut values = Vec::new();
        let mut shown = Vec::new();
        for l in &legs {
            match switch(l, &edge) {
                Ok((s, e, q)) => {
                    shown.push(format!("{s:.2} at R = {q:.1} (seed {})", l.seed));
                    values.push((s, e));
                }
                Err(why) => shown.push(format!("- (seed {}: {why})", l.seed)),
            }
        }
        let what = format!(
            "largest change of Phi across the edge ({}) over the strongest single roll, {} leg",
            edge.describe("R"),
            self.leg.name()
        );
        Ok(finish(
            decide(&values, legs.len(), expect, &what, &shown),
            &all,
        ))
    }
}

/// One chain's switch: (change over the peak, its error, R of the `to` step), or why none.
pub fn switch(l: &LegSteps, edge: &LegEdge) -> Result<(f64, f64, f64), &'static str> {
    let classes: Vec<(f64, Option<Class>)> = l
        .steps
        .iter()
        .map(|s| (s.q, s.class(edge.transition)))
        .collect();
    let [a, b] = chain::edge(&classes, edge.from, edge.to).ok_or("no edge on the leg")?;
    // The bracket's two steps, in the leg's order.
    let at = |q: f64| l.steps.iter().position(|s| s.q == q);
    let (i, j) = (at(a).ok_or("no step")?, at(b).ok_or("no step")?);
    let (i, j) = (i.min(j), i.max(j));
    let series: Vec<f64> = [i, j]
        .iter()
        .flat_map(|&k| l.steps[k].job.subwindows.iter().map(|w| w.phi))
        .collect();
    let (change, err) = largest_change(&series).ok_or("too few sub-windows")?;
    let peak = peak(l).ok_or("no single roll on the leg")?;
    Ok((change / peak, err / peak, l.steps[j].q))
}

/// The largest |mean(left) - mean(right)| over the cuts of `x` with at least `MIN_SIDE` values
/// on each side, and its standard error from the scatter about the two means.
pub fn largest_change(x: &[f64]) -> Option<(f64, f64)> {
    let n = x.len();
    if n < 2 * MIN_SIDE {
        return None;
    }
    let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    let (k, d) = (MIN_SIDE..=n - MIN_SIDE)
        .map(|k| (k, (mean(&x[..k]) - mean(&x[k..])).abs()))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    let (l, r) = (&x[..k], &x[k..]);
    let ss = |s: &[f64]| {
        let m = mean(s);
        s.iter().map(|v| (v - m).powi(2)).sum::<f64>()
    };
    let var = (ss(l) + ss(r)) / (n - 2) as f64;
    Some((
        d,
        (var * (1.0 / l.len() as f64 + 1.0 / r.len() as f64)).sqrt(),
    ))
}

#[cfg(test)]
mod tests {
    use super::largest_change;

    #[test]
    fn the_cut_finds_a_switch_and_not_a_drift() {
        // A switch from 5 to 0 after four sub-windows: the whole change, at the switch.
        let x = [5.0, 5.0, 5.0, 5.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(largest_change(&x).unwrap().0, 5.0);
        // A steady series has no change; a slow drift from 1 to 2 changes by less than 1.
        assert_eq!(largest_change(&[3.0; 6]).unwrap(), (0.0, 0.0));
        let drift: Vec<f64> = (0..10).map(|k| 1.0 + k as f64 / 9.0).collect();
        let (d, _) = largest_change(&drift).unwrap();
        assert!(d > 0.4 && d < 0.6, "{d}");
        assert!(largest_change(&[1.0, 2.0, 3.0]).is_none());
    }
}
