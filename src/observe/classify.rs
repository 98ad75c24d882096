//! Which side of a transition one run is on, from its measurement alone: Phi against its error
//! (`Estimate::err`: blocking's at a plateau, else the larger of blocking's and the
//! correlated-series model's, so that a short window is not passed as significant on a lower
//! bound), the roll count, and Phi's stability over the second half of the sub-windows; or
//! undecided, with the reason. Nothing here is ever forced into a class.
//!
//! The rule (thresholds below):
//! - `onset` (no convection | one or more rolls):
//!   - **convecting** when the roll counter finds two or more rolls (its own significance test,
//!     `observe::rolls::ROLL_THRESHOLD` standard errors of Psi), or one roll with
//!     |Phi| >= `Z_ROLL` errors, the error not only a lower bound, whose sense of rotation
//!     holds over the second half of the sub-windows (every sub-window there has the sign of
//!     Phi);
//!   - **still** when the roll counter finds no roll, |Phi| < `Z_STILL` errors, and no
//!     sub-window of the second half has |Phi_j| >= `Z_SUB` sub-window errors (the error of a
//!     sub-window holding 1/n of the samples is taken as `phi_err * sqrt(n)`);
//!   - otherwise **undecided** (a weak roll, a flow the roll counter does not pass, a roll that
//!     reverses or appears late).
//! - `two-rolls` (one roll | two or more): **two-rolls** when the roll counter finds two or
//!   more rolls; **one-roll** under the onset's rule for one roll; otherwise undecided (no roll,
//!   a weak or reversing roll).

use serde::{Deserialize, Serialize};

use super::report::MeasurementReport;

/// |Phi| / err at or above which a single roll counts as convection.
pub const Z_ROLL: f64 = 4.0;
/// |Phi| / err below which a run without rolls counts as still.
pub const Z_STILL: f64 = 2.0;
/// |Phi_j| / (err sqrt(n)) at or above which one sub-window of a still run is a transient roll.
pub const Z_SUB: f64 = 3.0;
/// Fewest sub-windows for the stability test; with fewer, a probe is undecided.
pub const MIN_SUBWINDOWS: usize = 4;

/// The transition a refinement locates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Transition {
    /// No convection | one or more rolls.
    Onset,
    /// One roll | two or more rolls (located along chains, from both ends).
    TwoRolls,
}

impl Transition {
    pub fn name(self) -> &'static str {
        match self {
            Transition::Onset => "onset",
            Transition::TwoRolls => "two-rolls",
        }
    }

    /// The transition called `name` (as `name` spells it).
    pub fn from_name(name: &str) -> Option<Transition> {
        [Transition::Onset, Transition::TwoRolls]
            .into_iter()
            .find(|t| t.name() == name)
    }
}

/// The side of a transition a probe is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Class {
    Still,
    Convecting,
    OneRoll,
    TwoRolls,
}

impl Class {
    pub fn name(self) -> &'static str {
        match self {
            Class::Still => "still",
            Class::Convecting => "convecting",
            Class::OneRoll => "one-roll",
            Class::TwoRolls => "two-rolls",
        }
    }
}

/// A probe's class, or why it has none.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    Class(Class),
    Undecided(String),
}

/// What a finished probe measured.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Evidence {
    pub phi: Option<f64>,
    pub phi_err: Option<f64>,
    /// Whether `phi_err` is only a lower bound (`Estimate::lower_bound`).
    pub phi_err_lower_bound: bool,
    pub rolls: Option<i64>,
    /// Phi of each sub-window, in time order.
    pub subwindows: Vec<f64>,
}

impl Evidence {
    /// The evidence a measurement's report holds.
    pub fn of_report(r: &MeasurementReport) -> Evidence {
        Evidence {
            phi: r.phi,
            phi_err: r.phi_err,
            phi_err_lower_bound: r.phi_estimate.as_ref().is_some_and(|e| e.lower_bound),
            rolls: r.rolls.map(|n| n as i64),
            subwindows: r.phi_series.iter().flatten().map(|w| w.phi).collect(),
        }
    }

    /// `Phi = .. +- .., rolls = ..`, for tables and notes.
    pub fn describe(&self) -> String {
        let f = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:+.3}"));
        format!(
            "Phi = {} +- {}, rolls = {}",
            f(self.phi),
            self.phi_err.map_or("-".to_string(), |x| format!("{x:.3}")),
            self.rolls.map_or("-".to_string(), |r| r.to_string())
        )
    }
}

/// Classifies one probe for `transition` (see the module docs for the rule).
pub fn classify(transition: Transition, e: &Evidence) -> Verdict {
    let undecided = |why: String| Verdict::Undecided(why);
    let (Some(phi), Some(err), Some(rolls)) = (e.phi, e.phi_err, e.rolls) else {
        return undecided(
            "no Phi, error or roll count (the measurement needs `circulation` and `rolls` \
             and at least two blocks of snapshots)"
                .into(),
        );
    };
    if !(phi.is_finite() && err.is_finite() && err > 0.0) {
        return undecided(format!("Phi = {phi} +- {err} is not a usable estimate"));
    }
    if rolls >= 2 {
        return Verdict::Class(match transition {
            Transition::Onset => Class::Convecting,
            Transition::TwoRolls => Class::TwoRolls,
        });
    }
    let n = e.subwindows.len();
    if n < MIN_SUBWINDOWS {
        return undecided(format!(
            "{n} sub-windows (the stability test needs {MIN_SUBWINDOWS})"
        ));
    }
    let z = phi.abs() / err;
    let second_half = &e.subwindows[n / 2..];
    if rolls == 1 {
        if z < Z_ROLL {
            return undecided(format!("one roll but |Phi| = {z:.1} errors (< {Z_ROLL})"));
        }
        if e.phi_err_lower_bound {
            return undecided(format!(
                "one roll at |Phi| = {z:.1} errors, but the error is only a lower bound (the \
                 window is no longer than Phi's correlation time)"
            ));
        }
        if let Some(j) = second_half.iter().position(|p| p.signum() != phi.signum()) {
            return undecided(format!(
                "one roll that reverses: sub-window {} of {n} has Phi = {:+.3} against Phi = {phi:+.3}",
                n / 2 + j + 1,
                second_half[j]
            ));
        }
        return Verdict::Class(match transition {
            Transition::Onset => Class::Convecting,
            Transition::TwoRolls => Class::OneRoll,
        });
    }
    // No roll.
    if transition == Transition::TwoRolls {
        return undecided("no roll (neither one roll nor two)".into());
    }
    if z >= Z_STILL {
        return undecided(format!(
            "no roll counted but |Phi| = {z:.1} errors (>= {Z_STILL})"
        ));
    }
    let sub_err = err * (n as f64).sqrt();
    if let Some(j) = second_half.iter().position(|p| p.abs() >= Z_SUB * sub_err) {
        return undecided(format!(
            "no roll, but sub-window {} of {n} has |Phi| = {:.1} sub-window errors (>= {Z_SUB})",
            n / 2 + j + 1,
            second_half[j].abs() / sub_err
        ));
    }
    Verdict::Class(Class::Still)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(phi: f64, err: f64, rolls: i64, sub: &[f64]) -> Evidence {
        Evidence {
            phi: Some(phi),
            phi_err: Some(err),
            phi_err_lower_bound: false,
            rolls: Some(rolls),
            subwindows: sub.to_vec(),
        }
    }

    fn check(t: Transition, e: Evidence, expected: Option<Class>) {
        let v = classify(t, &e);
        match (expected, &v) {
            (Some(c), Verdict::Class(got)) => assert_eq!(*got, c, "{e:?}"),
            (None, Verdict::Undecided(_)) => {}
            _ => panic!("{e:?}: expected {expected:?}, got {v:?}"),
        }
    }

    const STEADY: [f64; 6] = [-5.0, -5.2, -5.1, -4.9, -5.3, -5.0];

    #[test]
    fn onset_cases() {
        use Transition::Onset as O;
        // The fig. 2 table: one roll -5.34 +- 0.16; two rolls +1.15 +- 0.19; none +0.14 +- 0.40.
        check(O, ev(-5.34, 0.16, 1, &STEADY), Some(Class::Convecting));
        check(O, ev(1.15, 0.19, 2, &[1.0; 6]), Some(Class::Convecting));
        check(
            O,
            ev(0.14, 0.40, 0, &[0.3, -0.5, 0.2, 0.1, -0.4, 0.6]),
            Some(Class::Still),
        );
        // The phase diagram's (F_r = 6.3, R = 2.8): a flow of -1.40 +- 0.44 without a roll.
        check(O, ev(-1.40, 0.44, 0, &[-1.0; 6]), None);
        // A weak roll: 3.9 errors.
        check(O, ev(0.39, 0.1, 1, &[0.4; 6]), None);
        // A roll that reverses in the second half.
        check(
            O,
            ev(-2.0, 0.1, 1, &[-5.0, -5.0, -5.0, -3.0, 2.0, -4.0]),
            None,
        );
        // A late transient roll in a still-looking window: 1.2 errors overall, but the last
        // sub-window is at 0.9 / (0.1 sqrt(6)) = 3.7 sub-window errors.
        check(O, ev(0.12, 0.1, 0, &[0.0, 0.0, 0.0, 0.0, 0.0, 0.9]), None);
        // A clear roll whose error is only a lower bound is not passed on it.
        let mut bound = ev(-5.34, 0.16, 1, &STEADY);
        bound.phi_err_lower_bound = true;
        check(O, bound, None);
        // Too few sub-windows, missing numbers.
        check(O, ev(-5.0, 0.1, 1, &[-5.0; 3]), None);
        check(O, Evidence::default(), None);
        check(O, ev(f64::NAN, 0.1, 0, &[0.0; 6]), None);
    }

    #[test]
    fn two_roll_cases() {
        use Transition::TwoRolls as T;
        check(T, ev(-5.34, 0.16, 1, &STEADY), Some(Class::OneRoll));
        check(T, ev(-0.01, 0.18, 2, &[0.1; 6]), Some(Class::TwoRolls));
        check(T, ev(0.0, 0.1, 0, &[0.0; 6]), None);
        check(T, ev(-1.0, 0.3, 1, &[-1.0; 6]), None);
    }
}
