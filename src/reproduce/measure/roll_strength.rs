//! `roll-strength`: how strong the single roll is where a leg of every chain (one per seed)
//! ends. In each chain, |Phi| at the leg's last step divided by the largest |Phi| of a single
//! roll on that leg (`observe::classify` for the two-rolls transition decides what a single roll
//! is); the ensemble's mean with its standard error over chains, decided at 2 standard errors.
//!
//! A continuous onset has a roll that fades as the onset nears: on a leg that ends next to the
//! onset, the last roll is weak (`below`); a roll that ends at strength (`above`) would be a
//! jump.

use serde::{Deserialize, Serialize};

use super::chain::{self, Leg, LegSteps, Step};
use super::{finish, Context, Evaluated, KeyError, Kind};
use crate::db::DbError;
use crate::observe::{Class, Transition};
use crate::plan::Plan;
use crate::reproduce::expect::Expect;
use crate::reproduce::verdict::{self, Outcome, Verdict, MIN_SEEDS, Z_DECIDE};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RollStrength {
    pub leg: Leg,
}

impl Kind for RollStrength {
    fn name(&self) -> &'static str {
        "roll-strength"
    }
    fn accepts(&self, expect: &Expect) -> bool {
        matches!(expect, Expect::Above(_) | Expect::Below(_))
    }
    fn takes(&self) -> &'static str {
        "above or below"
    }
    fn check(&self, plan: &Plan, _: &Expect) -> Result<(), KeyError> {
        chain::check(plan, "R")
    }
    fn evaluate(&self, cx: &Context, expect: &Expect) -> Result<Evaluated, DbError> {
        let (legs, all) = chain::legs(cx, self.leg, "R")?;
        let mut values = Vec::new();
        let mut shown = Vec::new();
        for l in &legs {
            match strength(l) {
                Ok((s, e, q)) => {
                    shown.push(format!("{s:.2} at R = {q:.1} (seed {})", l.seed));
                    values.push((s, e));
                }
                Err(why) => shown.push(format!("- (seed {}: {why})", l.seed)),
            }
        }
        let what = format!(
            "|Phi| at the last step over the strongest single roll, {} leg",
            self.leg.name()
        );
        let o = decide(&values, legs.len(), expect, &what, &shown);
        Ok(finish(o, &all))
    }
}

/// One chain's strength at the leg's last step: (ratio, its error, R of the step), or why
/// there is none.
pub fn strength(l: &LegSteps) -> Result<(f64, f64, f64), &'static str> {
    let k = l.steps.len().checked_sub(1).ok_or("an empty leg")?;
    if !is_one_roll(&l.steps[k]) {
        return Err("the leg's last step is not a single roll");
    }
    let peak = peak(l).ok_or("no single roll on the leg")?;
    let job = &l.steps[k].job;
    match (job.phi, job.phi_err) {
        (Some(p), Some(e)) => Ok((p.abs() / peak, e / peak, l.steps[k].q)),
        _ => Err("no Phi"),
    }
}

/// Whether a step holds a single roll.
pub fn is_one_roll(s: &Step) -> bool {
    s.class(Transition::TwoRolls) == Some(Class::OneRoll)
}

/// The largest |Phi| of a single roll on the leg (None: no single roll with a Phi).
pub fn peak(l: &LegSteps) -> Option<f64> {
    l.steps
        .iter()
        .filter(|s| is_one_roll(s))
        .filter_map(|s| s.job.phi.map(f64::abs))
        .filter(|p| *p > 0.0)
        .reduce(f64::max)
}

/// The ensemble mean against `above` or `below`, at 2 standard errors.
pub fn decide(
    values: &[(f64, f64)],
    chains: usize,
    expect: &Expect,
    what: &str,
    shown: &[String],
) -> Outcome {
    let measured = |head: String| format!("{what}: {head}; {}", shown.join(", "));
    if values.len() < MIN_SEEDS || 2 * values.len() <= chains {
        return Outcome::new(Verdict::Undecided, measured("-".into()), chains).noted(format!(
            "{} of {chains} chains give a strength: it rests on at least {MIN_SEEDS} and a \
             majority",
            values.len()
        ));
    }
    let (m, e) = verdict::mean_with_error(values).expect("values");
    let (lo, hi) = (m - Z_DECIDE * e, m + Z_DECIDE * e);
    let v = match expect {
        Expect::Above(x) if lo > *x => Verdict::Agrees,
        Expect::Above(x) if hi < *x => Verdict::Disagrees,
        Expect::Below(x) if hi < *x => Verdict::Agrees,
        Expect::Below(x) if lo > *x => Verdict::Disagrees,
        _ => Verdict::Undecided,
    };
    let d = verdict::decimals(e);
    let mut o = Outcome::new(v, measured(format!("{m:.d$} +- {e:.d$}")), values.len());
    o.value = Some(m);
    o.err = Some(e);
    o
}
