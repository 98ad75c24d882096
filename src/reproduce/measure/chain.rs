//! What the chain measures share: a sweep's hysteresis chains (one per seed), each cut into
//! its two legs at the turning point, and the ensemble of a per-chain quantity with its 95 %
//! interval. Chains of different seeds are independent realisations; the steps of one chain
//! are not (each starts from the one before), so a chain gives one value, never one per step.

use serde::{Deserialize, Serialize};

use super::{Context, KeyError};
use crate::db::DbError;
use crate::observe::{Class, Transition};
use crate::plan::Plan;
use crate::refine::amplitude::student_t_975;
use crate::reproduce::evidence::JobEvidence;
use crate::reproduce::lookup::coordinate;
use crate::reproduce::verdict;

/// Which leg of a chain that goes out and back (the turning point is where the chained
/// parameter reverses).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Leg {
    Out,
    Back,
}

impl Leg {
    pub fn name(self) -> &'static str {
        match self {
            Leg::Out => "out",
            Leg::Back => "back",
        }
    }
}

/// One step of a leg: its `quantity` and what is recorded of it.
pub struct Step {
    pub q: f64,
    pub job: JobEvidence,
}

impl Step {
    pub fn class(&self, transition: Transition) -> Option<Class> {
        verdict::class_of(&self.job, transition)
    }
}

/// One chain's leg, and the chain's seed.
pub struct LegSteps {
    pub seed: u64,
    pub steps: Vec<Step>,
}

/// The plan-time check shared by the chain measures: the sweep has chains, and `quantity` is
/// "R" or the chained parameter.
pub fn check(plan: &Plan, quantity: &str) -> Result<(), KeyError> {
    let Some(first) = plan.chains.first() else {
        return Err(("measure".into(), "the sweep has no chain".into()));
    };
    let param = &first.parameter;
    if quantity != "R" && quantity != param {
        return Err((
            "measure.quantity".into(),
            format!("\"{quantity}\": allowed \"R\" or the chained \"{param}\""),
        ));
    }
    Ok(())
}

/// Every chain's `leg`, in `quantity`; and every job the chains hold (for `finish`).
pub fn legs(
    cx: &Context,
    leg: Leg,
    quantity: &str,
) -> Result<(Vec<LegSteps>, Vec<JobEvidence>), DbError> {
    let (mut each, all) = legs_each(cx, &[leg], quantity)?;
    Ok((each.remove(0), all))
}

/// `legs` for several legs at once, from one load of every chain's jobs: the legs of each in
/// the order of `legs`, and every chain job.
pub fn legs_each(
    cx: &Context,
    legs: &[Leg],
    quantity: &str,
) -> Result<(Vec<Vec<LegSteps>>, Vec<JobEvidence>), DbError> {
    let mut out: Vec<Vec<LegSteps>> = legs.iter().map(|_| Vec::new()).collect();
    let mut all = Vec::new();
    for ch in &cx.plan.chains {
        let jobs = cx.load(&ch.jobs, false)?;
        let param: Vec<f64> = ch
            .jobs
            .iter()
            .map(|&i| coordinate(&cx.plan.jobs[i], &ch.parameter).unwrap_or(f64::NAN))
            .collect();
        let turn = turning_point(&param);
        for (leg, out) in legs.iter().zip(&mut out) {
            let range = match leg {
                Leg::Out => 0..turn + 1,
                Leg::Back => turn..param.len(),
            };
            let steps = range
                .map(|k| Step {
                    q: if quantity == "R" {
                        jobs[k].big_r
                    } else {
                        param[k]
                    },
                    job: jobs[k].clone(),
                })
                .collect();
            out.push(LegSteps {
                seed: cx.plan.jobs[ch.jobs[0]].seed,
                steps,
            });
        }
        all.extend(jobs);
    }
    Ok((out, all))
}

/// The index of the step where a chain's parameter reverses (the last step for a chain that
/// goes one way).
pub fn turning_point(values: &[f64]) -> usize {
    if values.len() < 3 {
        return values.len().saturating_sub(1);
    }
    let dir = (values[1] - values[0]).signum();
    (1..values.len() - 1)
        .find(|&k| (values[k + 1] - values[k]).signum() != dir)
        .unwrap_or(values.len() - 1)
}

/// Along a leg of (quantity, class) steps: the first change from `from` to `to`, as the bracket
/// between the last `from` step before it and the first `to` step.
pub fn edge(steps: &[(f64, Option<Class>)], from: Class, to: Class) -> Option<[f64; 2]> {
    let mut last_from = None;
    for &(q, c) in steps {
        match c {
            Some(c) if c == from => last_from = Some(q),
            Some(c) if c == to => {
                if let Some(f) = last_from {
                    return Some(if f <= q { [f, q] } else { [q, f] });
                }
            }
            _ => {}
        }
    }
    None
}

/// An ensemble of per-chain brackets [a_i, b_i] of one quantity (each chain's value lies in its
/// bracket): the estimate (the mean of the midpoints) and a 95 % interval for the mean value,
/// from the mean of the low ends minus its Student-t error to the mean of the high ends plus
/// its own. The bracket's width stays in the interval even when every chain gives the same
/// bracket. None with fewer than two chains.
pub fn ensemble(brackets: &[[f64; 2]]) -> Option<(f64, [f64; 2])> {
    let n = brackets.len();
    if n < 2 {
        return None;
    }
    let t = student_t_975((n - 1) as f64);
    let side = |k: usize| {
        let x: Vec<f64> = brackets.iter().map(|b| b[k]).collect();
        let mean = x.iter().sum::<f64>() / n as f64;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        (mean, (var / n as f64).sqrt())
    };
    let ((lo, se_lo), (hi, se_hi)) = (side(0), side(1));
    Some((0.5 * (lo + hi), [lo - t * se_lo, hi + t * se_hi]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chain_turns_where_its_parameter_reverses() {
        assert_eq!(turning_point(&[0.99, 0.9, 0.8, 0.9, 0.99]), 2);
        assert_eq!(turning_point(&[0.0, 0.2]), 1);
        assert_eq!(turning_point(&[1.0, 2.0, 3.0]), 2);
    }

    #[test]
    fn an_edge_is_bracketed_by_the_steps_either_side() {
        let s = |c| Some(c);
        let steps = [
            (1.0, s(Class::OneRoll)),
            (2.0, None),
            (3.0, s(Class::OneRoll)),
            (4.0, s(Class::TwoRolls)),
            (5.0, s(Class::OneRoll)),
        ];
        assert_eq!(
            edge(&steps, Class::OneRoll, Class::TwoRolls),
            Some([3.0, 4.0])
        );
        assert_eq!(
            edge(&steps, Class::TwoRolls, Class::OneRoll),
            Some([4.0, 5.0])
        );
        assert_eq!(edge(&steps[..3], Class::OneRoll, Class::TwoRolls), None);
    }

    #[test]
    fn the_ensemble_keeps_the_brackets_width() {
        // Every chain in [80, 88]: the mean lies there, and the interval is the bracket.
        let (est, ci) = ensemble(&[[80.0, 88.0]; 8]).unwrap();
        assert_eq!(est, 84.0);
        assert_eq!(ci, [80.0, 88.0]);
        // Scatter widens it by t * s / sqrt(n) on each side (t(1) = 12.706).
        let (est, ci) = ensemble(&[[80.0, 88.0], [88.0, 96.0]]).unwrap();
        assert_eq!(est, 88.0);
        let half = 12.706 * 4.0;
        assert!((ci[0] - (84.0 - half)).abs() < 0.01 && (ci[1] - (92.0 + half)).abs() < 0.01);
        assert!(ensemble(&[[1.0, 2.0]]).is_none());
    }
}
