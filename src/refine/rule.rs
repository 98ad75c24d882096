//! How a refinement classifies its probes: `observe::classify` for its transition, or with
//! `refine.min_amplitude` the strength criterion (`observe::classify_strength`).

use super::search::{Outcome, Probe};
use super::store;
use crate::observe::{classify, classify_strength, Evidence, Strength, Transition, Verdict};

/// How a refinement classifies its probes: the transition, and the strength criterion if any.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rule {
    pub transition: Transition,
    pub min_amplitude: Option<f64>,
}

impl Rule {
    /// The verdict for a probe's evidence and the strength of its flow.
    pub fn verdict(&self, e: &Evidence, strength: Option<Strength>) -> Verdict {
        match self.min_amplitude {
            None => classify(self.transition, e),
            Some(a) => classify_strength(self.transition, e, strength, a),
        }
    }

    /// A stored probe as the search reads it: its job's outcome, classified by this rule.
    pub fn probe(&self, row: &store::ProbeRow) -> Probe {
        classified(row, |r| self.verdict(&r.evidence, r.strength))
    }

    /// Whether the strength criterion made this probe's significant flow the lower class.
    pub fn weak(&self, e: &Evidence, strength: Option<Strength>) -> bool {
        self.min_amplitude
            .is_some_and(|a| crate::observe::is_weak(self.transition, e, strength, a))
    }
}

/// A stored probe as the search reads it, a finished job's class given by `verdict`.
pub fn classified(
    row: &store::ProbeRow,
    verdict: impl FnOnce(&store::ProbeRow) -> Verdict,
) -> Probe {
    Probe {
        value: row.value,
        seed: row.seed,
        segment: row.segment,
        end: row.end,
        outcome: match &row.job {
            store::JobState::Done => Outcome::Done(verdict(row)),
            store::JobState::Failed(e) => Outcome::Failed(e.clone()),
            store::JobState::Unfinished => Outcome::Unfinished,
        },
    }
}

impl From<Transition> for Rule {
    fn from(transition: Transition) -> Rule {
        Rule {
            transition,
            min_amplitude: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(phi: f64, err: f64, rolls: i64) -> Evidence {
        Evidence {
            phi: Some(phi),
            phi_err: Some(err),
            phi_err_lower_bound: false,
            rolls: Some(rolls),
            subwindows: vec![phi; 10],
        }
    }

    fn row(job: store::JobState, e: Evidence) -> store::ProbeRow {
        store::ProbeRow {
            job_id: 1,
            value: 2.5,
            seed: 3,
            segment: 1,
            end: false,
            job,
            evidence: e,
            strength: None,
            wall_s: 0.0,
        }
    }

    #[test]
    fn without_a_strength_criterion_the_rule_is_classify() {
        let rule = Rule::from(Transition::Onset);
        for e in [ev(0.5, 0.01, 1), ev(0.0, 0.05, 0), ev(0.03, 0.02, 1)] {
            assert_eq!(rule.verdict(&e, None), classify(Transition::Onset, &e));
            assert!(!rule.weak(&e, None));
        }
    }

    #[test]
    fn a_significant_but_weak_flow_is_still_under_the_strength_criterion() {
        let e = ev(0.5, 0.01, 1);
        // |Phi| / sqrt(T / m) = 0.5 / 10 = 0.05.
        let s = Strength::of(0.5, 0.01, 100.0, 1.0);
        let strict = Rule {
            transition: Transition::Onset,
            min_amplitude: Some(0.1),
        };
        let loose = Rule {
            min_amplitude: Some(0.01),
            ..strict
        };
        assert_eq!(
            strict.verdict(&e, s),
            classify_strength(Transition::Onset, &e, s, 0.1)
        );
        assert!(strict.weak(&e, s));
        assert!(!loose.weak(&e, s));
        assert_ne!(strict.verdict(&e, s), loose.verdict(&e, s));
    }

    #[test]
    fn a_stored_probe_keeps_its_place_and_its_jobs_outcome() {
        let rule = Rule::from(Transition::Onset);
        let done = rule.probe(&row(store::JobState::Done, ev(0.5, 0.01, 1)));
        assert_eq!(
            (done.value, done.seed, done.segment, done.end),
            (2.5, 3, 1, false)
        );
        assert_eq!(
            done.outcome,
            Outcome::Done(classify(Transition::Onset, &ev(0.5, 0.01, 1)))
        );
        let failed = rule.probe(&row(
            store::JobState::Failed("boom".into()),
            ev(0.0, 0.1, 0),
        ));
        assert_eq!(failed.outcome, Outcome::Failed("boom".into()));
        let open = rule.probe(&row(store::JobState::Unfinished, ev(0.0, 0.1, 0)));
        assert_eq!(open.outcome, Outcome::Unfinished);
    }
}
