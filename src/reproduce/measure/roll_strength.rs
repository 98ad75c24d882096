//! `roll-strength`: how strong a single roll is where it ends along one leg of every chain
//! (one per seed). In each chain, |Phi| at the leg's `end` step divided by the largest |Phi| of
//! a single roll on that leg (`observe::classify` for the two-rolls transition decides what a
//! single roll is); the ensemble's mean with its standard error over chains.
//!
//! A continuous onset has a roll that fades as the onset nears: at the leg's step nearest the
//! onset the roll is weak (`end = "end-of-leg"`, with `below`). A discontinuous transition has
//! a roll that ends at strength: the last single-roll step before two rolls still carries most
//! of the roll (`end = "before-two-rolls"`, with `above`). Both are decided at 2 standard
//! errors.

use serde::{Deserialize, Serialize};

use super::chain::{self, Leg, LegSteps};
use super::{finish, Context, Evaluated, Kind, KeyError};
use crate::db::DbError;
use crate::observe::{Class, Transition};
use crate::plan::Plan;
use crate::reproduce::claims::Expect;
use crate::reproduce::verdict::{self, Outcome, Verdict, MIN_SEEDS, Z_DECIDE};

/// Which step of the leg the strength is read at.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum End {
    /// The leg's last step (it must hold a single roll).
    EndOfLeg,
    /// The last single-roll step before the leg's first two-roll step.
    BeforeTwoRolls,
}

impl End {
    fn name(self) -> &'static str {
        match self {
            End::EndOfLeg => "the leg's last step",
            End::BeforeTwoRolls => "the last single roll before two rolls",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RollStrength {
    pub leg: Leg,
    pub end: End,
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
            match strength(l, self.end) {
                Ok((s, e, q)) => {
                    shown.push(format!("{s:.2} at R = {q:.1} (seed {})", l.seed));
                    values.push((s, e));
                }
                Err(why) => shown.push(format!("- (seed {}: {why})", l.seed)),
            }
        }
        let what = format!(
            "|Phi| at {} over the leg's strongest single roll, {} leg",
            self.end.name(),
            self.leg.name()
        );
        let o = decide(&values, legs.len(), expect, &what, &shown);
        Ok(finish(o, &all))
    }
}

/// One chain's strength at `end`: (ratio, its error, R of the step), or why there is none.
pub fn strength(l: &LegSteps, end: End) -> Result<(f64, f64, f64), &'static str> {
    let one = |k: usize| l.steps[k].class(Transition::TwoRolls) == Some(Class::OneRoll);
    let k = match end {
        End::EndOfLeg => {
            let k = l.steps.len().checked_sub(1).ok_or("an empty leg")?;
            if !one(k) {
                return Err("the leg's last step is not a single roll");
            }
            k
        }
        End::BeforeTwoRolls => {
            let first_two = (0..l.steps.len())
                .find(|&k| l.steps[k].class(Transition::TwoRolls) == Some(Class::TwoRolls))
                .ok_or("no two-roll step")?;
            (0..first_two)
                .rev()
                .find(|&k| one(k))
                .ok_or("no single roll before two rolls")?
        }
    };
    let peak = (0..l.steps.len())
        .filter(|&k| one(k))
        .filter_map(|k| l.steps[k].job.phi.map(f64::abs))
        .fold(0.0, f64::max);
    let job = &l.steps[k].job;
    match (job.phi, job.phi_err) {
        (Some(p), Some(e)) if peak > 0.0 => Ok((p.abs() / peak, e / peak, l.steps[k].q)),
        _ => Err("no Phi"),
    }
}

/// The ensemble mean against `above` or `below`, at 2 standard errors.
fn decide(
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
