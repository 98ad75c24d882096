//! The class definition as a systematic: where a boundary's ensemble threshold lies when its
//! probes are read by each definition of "convecting" the project offers, beside the interval
//! the refinement's own definition gives.
//!
//! The definitions, for the onset (for the second transition read "two rolls" for a roll):
//! - `flow`: a significant, stable flow or a counted roll pair (`observe::classify`): what a
//!   refinement uses unless its file sets `min_amplitude`;
//! - `counted roll`: the roll counter alone, a roll (two for the second transition) or none,
//!   with no significance test: a weak roll counts, a strong flow the counter misses does not;
//! - `strength above A_min`: `flow`, and a single roll only if its amplitude is at least
//!   `A_min` (`observe::classify_strength`); onsets only.
//!
//! The amplitude onset (`amplitude.rs`, where A^2 extrapolates to zero) does not depend on
//! a class at all; it is reported beside these by the caller.
//!
//! Pure: the probes as stored in, the estimates out. The probes were placed by the
//! refinement's own definition, so another definition's fit rests on a design that was not
//! built for it (its interval may be wider); where a definition leaves one class empty on the
//! probes there is no estimate.

use super::rule::{classified, Rule};
use super::search::{assess, Probe, Search};
use super::store::ProbeRow;
use crate::observe::{Transition, Verdict};

/// The amplitude of the strength criterion where a refinement sets none: the one the shipped
/// `refine/onset_R_fig2_strong*.toml` files set.
pub const DEFAULT_MIN_AMPLITUDE: f64 = 0.04;

/// A class definition the project offers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Definition {
    Flow,
    CountedRoll,
    Strength(f64),
}

impl Definition {
    pub fn name(self) -> String {
        match self {
            Definition::Flow => "flow".into(),
            Definition::CountedRoll => "counted roll".into(),
            Definition::Strength(a) => format!("strength above A_min = {a}"),
        }
    }

    /// A finished probe's class under this definition.
    pub fn verdict(self, transition: Transition, row: &ProbeRow) -> Verdict {
        let e = &row.evidence;
        let rule = |min_amplitude| Rule {
            transition,
            min_amplitude,
        };
        match self {
            Definition::Flow => rule(None).verdict(e, row.strength),
            Definition::Strength(a) => rule(Some(a)).verdict(e, row.strength),
            Definition::CountedRoll => {
                let needed = match transition {
                    Transition::Onset => 1,
                    Transition::TwoRolls => 2,
                };
                match e.rolls {
                    Some(n) if n >= needed => Verdict::Class(transition.upper()),
                    // Below the second transition's count, a still layer is not its lower class.
                    Some(0) if transition == Transition::TwoRolls => {
                        Verdict::Undecided("no roll".into())
                    }
                    Some(_) => Verdict::Class(transition.lower()),
                    None => Verdict::Undecided("no roll count".into()),
                }
            }
        }
    }
}

/// The threshold under one definition.
#[derive(Clone, Debug, PartialEq)]
pub struct Reading {
    pub definition: Definition,
    /// The estimate and its 95 % interval (None: no fit, one class empty).
    pub estimate: Option<(f64, [f64; 2])>,
    /// Realisations decided under it.
    pub runs: usize,
}

/// Every definition's reading of one boundary's probes, and how far the estimates spread.
#[derive(Clone, Debug, PartialEq)]
pub struct Systematic {
    pub readings: Vec<Reading>,
    /// The largest estimate minus the smallest (None with fewer than two estimates).
    pub spread: Option<f64>,
}

/// The definitions that apply to `transition`: the strength criterion at `min_amplitude`
/// only at the onset.
pub fn definitions(transition: Transition, min_amplitude: f64) -> Vec<Definition> {
    let mut d = vec![Definition::Flow, Definition::CountedRoll];
    if transition == Transition::Onset {
        d.push(Definition::Strength(min_amplitude));
    }
    d
}

impl Systematic {
    /// One line: each definition's estimate and interval, and the spread.
    pub fn describe(&self, digits: usize) -> String {
        let f = |x: f64| crate::plot::ticks::format_significant(x, digits);
        let parts: Vec<String> = self
            .readings
            .iter()
            .map(|r| match r.estimate {
                Some((e, [lo, hi])) => {
                    format!("{} {} [{}, {}]", r.definition.name(), f(e), f(lo), f(hi))
                }
                None => format!("{} no fit", r.definition.name()),
            })
            .collect();
        format!(
            "class definitions: {}; spread {}",
            parts.join(", "),
            self.spread.map_or("-".into(), f)
        )
    }
}

/// Reads one boundary's probes by each of `definitions`.
pub fn systematic(
    search: &Search,
    transition: Transition,
    rows: &[ProbeRow],
    definitions: &[Definition],
) -> Systematic {
    let readings: Vec<Reading> = definitions
        .iter()
        .map(|&d| {
            let probes: Vec<Probe> = rows
                .iter()
                .map(|r| classified(r, |r| d.verdict(transition, r)))
                .collect();
            let a = assess(search, &probes, rows.len(), 1);
            Reading {
                definition: d,
                estimate: a.fit.as_ref().map(|f| (f.estimate, [f.ci_lo, f.ci_hi])),
                runs: a.fit.as_ref().map_or(0, |f| f.runs),
            }
        })
        .collect();
    let estimates: Vec<f64> = readings
        .iter()
        .filter_map(|r| r.estimate.map(|e| e.0))
        .collect();
    let spread = (estimates.len() >= 2).then(|| {
        estimates.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - estimates.iter().copied().fold(f64::INFINITY, f64::min)
    });
    Systematic { readings, spread }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::{Class, Evidence};
    use crate::refine::search::{Goal, ProbeStart};
    use crate::refine::store::JobState;

    fn row(value: f64, seed: u64, phi: f64, rolls: i64) -> ProbeRow {
        ProbeRow {
            job_id: seed as i64,
            value,
            seed,
            segment: 0,
            // The bracket's ends, 1 and 20 (the fit needs both ends' classes).
            end: value == 1.0 || value == 20.0,
            job: JobState::Done,
            evidence: Evidence {
                phi: Some(phi),
                phi_err: Some(0.1),
                phi_err_lower_bound: false,
                rolls: Some(rolls),
                subwindows: vec![phi; 6],
            },
            strength: None,
            wall_s: 1.0,
        }
    }

    fn search() -> Search {
        Search {
            lo: 1.0,
            hi: 20.0,
            log: false,
            goal: Goal::Bracket(0.1),
            absolute: true,
            seeds: (1..=40).collect(),
            votes: 1,
            max_segments: 1,
            max_jobs: 100,
            start: ProbeStart::Fresh,
        }
    }

    /// Still below 8, a strong roll from `strong` up, and between them a roll the counter
    /// sees whose Phi is 1 error (undecided for `flow`).
    fn rows(strong: f64) -> Vec<ProbeRow> {
        (1..=20)
            .map(|i| {
                // One realisation per value: seed 1 (the seed an end is decided by).
                let x = i as f64;
                match x {
                    x if x < 8.0 => row(x, 1, 0.01, 0),
                    x if x < strong => row(x, 1, -0.1, 1),
                    x => row(x, 1, -5.0, 1),
                }
            })
            .collect()
    }

    #[test]
    fn the_counted_roll_reads_the_counter_alone() {
        let on = Transition::Onset;
        let two = Transition::TwoRolls;
        let weak = row(10.0, 1, -0.1, 1);
        assert_eq!(
            Definition::CountedRoll.verdict(on, &weak),
            Verdict::Class(Class::Convecting)
        );
        assert!(matches!(
            Definition::Flow.verdict(on, &weak),
            Verdict::Undecided(_)
        ));
        assert_eq!(
            Definition::CountedRoll.verdict(on, &row(3.0, 1, 0.4, 0)),
            Verdict::Class(Class::Still)
        );
        assert_eq!(
            Definition::CountedRoll.verdict(two, &row(3.0, 1, 0.0, 2)),
            Verdict::Class(Class::TwoRolls)
        );
        assert_eq!(
            Definition::CountedRoll.verdict(two, &weak),
            Verdict::Class(Class::OneRoll)
        );
        assert!(matches!(
            Definition::CountedRoll.verdict(two, &row(3.0, 1, 0.0, 0)),
            Verdict::Undecided(_)
        ));
        let mut unknown = weak.clone();
        unknown.evidence.rolls = None;
        assert!(matches!(
            Definition::CountedRoll.verdict(on, &unknown),
            Verdict::Undecided(_)
        ));
    }

    #[test]
    fn definitions_that_class_alike_give_one_estimate() {
        let s = systematic(
            &search(),
            Transition::Onset,
            &rows(8.0),
            &[Definition::Flow, Definition::CountedRoll],
        );
        assert_eq!(s.readings.len(), 2);
        let (a, b) = (
            s.readings[0].estimate.unwrap(),
            s.readings[1].estimate.unwrap(),
        );
        assert_eq!(a, b);
        assert_eq!(s.spread, Some(0.0));
    }

    #[test]
    fn a_weak_counted_roll_moves_the_counted_estimate_below_the_flows() {
        let s = systematic(
            &search(),
            Transition::Onset,
            &rows(12.0),
            &[Definition::Flow, Definition::CountedRoll],
        );
        let flow = s.readings[0].estimate.unwrap().0;
        let counted = s.readings[1].estimate.unwrap().0;
        // Flow: still up to 7, convecting from 12 (8-11 undecided, out of the fit).
        assert!((7.0..12.0).contains(&flow), "{flow}");
        // Counted roll: still up to 7, convecting from 8.
        assert!((7.0..8.0).contains(&counted), "{counted}");
        assert!(s.readings[1].runs > s.readings[0].runs);
        let spread = s.spread.unwrap();
        assert!(
            (spread - (flow - counted)).abs() < 1e-12 && spread > 0.5,
            "{spread}"
        );
    }

    #[test]
    fn no_estimate_where_a_definition_leaves_one_class_empty() {
        let all_still: Vec<ProbeRow> = (1..=20).map(|i| row(i as f64, 1, 0.01, 0)).collect();
        let s = systematic(
            &search(),
            Transition::Onset,
            &all_still,
            &[Definition::Flow, Definition::CountedRoll],
        );
        assert!(s.readings.iter().all(|r| r.estimate.is_none()));
        assert_eq!(s.spread, None);
    }
}
