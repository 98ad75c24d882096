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
        Probe {
            value: row.value,
            seed: row.seed,
            segment: row.segment,
            end: row.end,
            outcome: match &row.job {
                store::JobState::Done => Outcome::Done(self.verdict(&row.evidence, row.strength)),
                store::JobState::Failed(e) => Outcome::Failed(e.clone()),
                store::JobState::Unfinished => Outcome::Unfinished,
            },
        }
    }

    /// Whether the strength criterion made this probe's significant flow the lower class.
    pub fn weak(&self, e: &Evidence, strength: Option<Strength>) -> bool {
        self.min_amplitude
            .is_some_and(|a| crate::observe::is_weak(self.transition, e, strength, a))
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

