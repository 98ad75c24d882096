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
//!     |Phi| >= `Z_ROLL` errors whose sense of rotation holds over the second half of the
//!     sub-windows (every sub-window there has the sign of Phi);
//!   - **still** when the roll counter finds no roll, |Phi| < `Z_STILL` errors, and no
//!     sub-window of the second half has |Phi_j| >= `Z_SUB` sub-window errors (the error of a
//!     sub-window holding 1/n of the samples is taken as `phi_err * sqrt(n)`);
//!   - otherwise **undecided** (a weak roll, a flow the roll counter does not pass, a roll that
//!     reverses or appears late).
//!
//!   Every verdict but the roll counter's two or more rolls reads Phi's error, so a run whose
//!   error is flagged as only a lower bound (`Evidence::phi_err_lower_bound`: the window is
//!   shorter than two integrated correlation times of Phi, or the fit cannot bound Phi's
//!   correlation; `observe::correlated`) is **undecided** unless it has two or more rolls:
//!   neither one roll nor still.
//! - `two-rolls` (one roll | two or more): **two-rolls** when the roll counter finds two or
//!   more rolls; **one-roll** under the onset's rule for one roll; otherwise undecided (no roll,
//!   a weak or reversing roll).
//!
//! The strength criterion (`classify_strength`, opt-in by `refine.min_amplitude`, onset only)
//! adds to the rule a minimum of the mean flow's amplitude `A = |Phi| / v_th`, the circulation
//! over the thermal speed `v_th = sqrt(T / m)` (`Strength`). A significant flow must also be
//! strong: **convecting** needs `A >= min_amplitude` besides the rule above (two or more rolls
//! excepted: counter-rotating rolls cancel in Phi, and the roll counter's own test stands);
//! a significant flow (|Phi| >= `Z_STILL` errors) of one roll or none with `A < min_amplitude`
//! is **weak** and counted **still**, the lower class: whether the run convects or not, its
//! flow is below the amplitude that defines convection, and a longer run only makes it more
//! significant, never stronger. Everything else is as without the criterion.

use super::report::MeasurementReport;
pub use super::transition::{Class, Transition};

/// |Phi| / err at or above which a single roll counts as convection.
pub const Z_ROLL: f64 = 4.0;
/// |Phi| / err below which a run without rolls counts as still.
pub const Z_STILL: f64 = 2.0;
/// |Phi_j| / (err sqrt(n)) at or above which one sub-window of a still run is a transient roll.
pub const Z_SUB: f64 = 3.0;
/// Fewest sub-windows for the stability test; with fewer, a probe is undecided.
pub const MIN_SUBWINDOWS: usize = 4;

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

/// The mean flow's dimensionless amplitude, `A = |Phi| / v_th` with its standard error
/// `phi_err / v_th`, `v_th = sqrt(T / m)` the thermal speed of one velocity component (`T` the
/// kinetic energy per disk in 2D, `m` the number-weighted mean mass). Phi is itself a velocity
/// (the mean of `v . t` over circles whose radii scale with the box, eq. (1)), so the box's
/// scale is already in it: a solid-body rotation of angular velocity Omega has
/// `A = Omega mean(r) / v_th`, the rim speed in thermal speeds. The refinement takes T from the
/// run's end (`results.temperature`, one snapshot, mean flow included): its scatter between the
/// runs of one value is about 5 % in the fig. 2 scene, 2.5 % in v_th, and is neglected beside
/// Phi's error (15 % and more near the onset).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Strength {
    pub amplitude: f64,
    pub err: f64,
}

impl Strength {
    /// The strength of `phi +- phi_err` in a gas of temperature `temperature` and mean disk
    /// mass `mass`; None unless all four are finite, the error and mass positive, and the
    /// temperature positive.
    pub fn of(phi: f64, phi_err: f64, temperature: f64, mass: f64) -> Option<Strength> {
        let usable = phi.is_finite()
            && phi_err.is_finite()
            && phi_err > 0.0
            && temperature.is_finite()
            && temperature > 0.0
            && mass.is_finite()
            && mass > 0.0;
        if !usable {
            return None;
        }
        let v_th = (temperature / mass).sqrt();
        Some(Strength {
            amplitude: phi.abs() / v_th,
            err: phi_err / v_th,
        })
    }
}

/// Classifies one probe for the onset with the strength criterion `min_amplitude` (module
/// docs); for `two-rolls` it is `classify`. A probe without a strength (no temperature) is
/// undecided unless the roll counter alone decides it (two or more rolls) or it is still.
pub fn classify_strength(
    transition: Transition,
    e: &Evidence,
    strength: Option<Strength>,
    min_amplitude: f64,
) -> Verdict {
    let plain = classify(transition, e);
    if transition != Transition::Onset || plain == Verdict::Class(Class::Still) {
        return plain;
    }
    if e.rolls.is_some_and(|n| n >= 2) {
        return plain;
    }
    let (Some(phi), Some(err)) = (e.phi, e.phi_err) else {
        return plain;
    };
    let Some(s) = strength else {
        return Verdict::Undecided(
            "no temperature, so no amplitude for the strength criterion".into(),
        );
    };
    let significant = plain == Verdict::Class(Class::Convecting) || phi.abs() >= Z_STILL * err;
    if significant && s.amplitude < min_amplitude {
        return Verdict::Class(Class::Still);
    }
    plain
}

/// Whether the strength criterion turned a significant flow into the lower class: the flow is
/// weak (for tables and notes).
pub fn is_weak(
    transition: Transition,
    e: &Evidence,
    strength: Option<Strength>,
    min_amplitude: f64,
) -> bool {
    classify(transition, e) != Verdict::Class(Class::Still)
        && classify_strength(transition, e, strength, min_amplitude) == Verdict::Class(Class::Still)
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
        return Verdict::Class(transition.upper());
    }
    let n = e.subwindows.len();
    if n < MIN_SUBWINDOWS {
        return undecided(format!(
            "{n} sub-windows (the stability test needs {MIN_SUBWINDOWS})"
        ));
    }
    let z = phi.abs() / err;
    if e.phi_err_lower_bound {
        return undecided(format!(
            "|Phi| = {z:.1} errors, but the error is only a lower bound (the window is shorter \
             than two integrated correlation times of Phi, or cannot bound its correlation)"
        ));
    }
    let second_half = &e.subwindows[n / 2..];
    if rolls == 1 {
        if z < Z_ROLL {
            return undecided(format!("one roll but |Phi| = {z:.1} errors (< {Z_ROLL})"));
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
        // A clear roll whose error is only a lower bound is not passed on it, nor is a still
        // run; two rolls are the roll counter's, whatever Phi's error.
        let bounded = |mut e: Evidence| {
            e.phi_err_lower_bound = true;
            e
        };
        check(O, bounded(ev(-5.34, 0.16, 1, &STEADY)), None);
        let still = ev(0.14, 0.40, 0, &[0.3, -0.5, 0.2, 0.1, -0.4, 0.6]);
        check(O, still.clone(), Some(Class::Still));
        check(O, bounded(still), None);
        check(
            O,
            bounded(ev(1.15, 0.19, 2, &[1.0; 6])),
            Some(Class::Convecting),
        );
        check(
            Transition::TwoRolls,
            bounded(ev(-5.34, 0.16, 1, &STEADY)),
            None,
        );
        // Too few sub-windows, missing numbers.
        check(O, ev(-5.0, 0.1, 1, &[-5.0; 3]), None);
        check(O, Evidence::default(), None);
        check(O, ev(f64::NAN, 0.1, 0, &[0.0; 6]), None);
    }

    #[test]
    fn strength_of_a_solid_body_rotation() {
        // Phi of a rotation Omega at mean radius r is Omega r (observe::circulation); with
        // T = 400 and m = 1, v_th = 20 exactly, so A = 0.5 * 40 / 20 = 1, err = 0.2 / 20.
        let (omega, r) = (0.5, 40.0);
        let s = Strength::of(-omega * r, 0.2, 400.0, 1.0).unwrap();
        assert_eq!(s.amplitude, 1.0);
        assert_eq!(s.err, 0.01);
        // Heavier disks at the same T are slower: m = 4 halves v_th and doubles A.
        assert_eq!(
            Strength::of(omega * r, 0.2, 400.0, 4.0).unwrap().amplitude,
            2.0
        );
        assert_eq!(Strength::of(1.0, 0.1, 0.0, 1.0), None);
        assert_eq!(Strength::of(1.0, 0.0, 400.0, 1.0), None);
        assert_eq!(Strength::of(f64::NAN, 0.1, 400.0, 1.0), None);
    }

    #[test]
    fn strength_cases_at_the_boundary() {
        use Transition::Onset as O;
        let a_min = 0.04;
        // v_th = 25 (T = 625, m = 1): A_min is |Phi| = 1.0.
        let st = |e: &Evidence| Strength::of(e.phi.unwrap(), e.phi_err.unwrap(), 625.0, 1.0);
        let check_s = |e: Evidence, expected: Option<Class>, weak: bool| {
            let v = classify_strength(O, &e, st(&e), a_min);
            match (expected, &v) {
                (Some(c), Verdict::Class(got)) => assert_eq!(*got, c, "{e:?}"),
                (None, Verdict::Undecided(_)) => {}
                _ => panic!("{e:?}: expected {expected:?}, got {v:?}"),
            }
            assert_eq!(is_weak(O, &e, st(&e), a_min), weak, "{e:?}");
        };
        // A steady roll of 10 errors exactly at A_min: convecting; just below it: weak.
        check_s(ev(-1.0, 0.1, 1, &[-1.0; 6]), Some(Class::Convecting), false);
        check_s(ev(-0.999, 0.1, 1, &[-1.0; 6]), Some(Class::Still), true);
        // A significant flow without a counted roll, below A_min: weak (undecided without it).
        check(O, ev(0.5, 0.2, 0, &[0.5; 6]), None);
        check_s(ev(0.5, 0.2, 0, &[0.5; 6]), Some(Class::Still), true);
        // The same flow at A >= A_min: still undecided (the roll counter does not pass it).
        check_s(ev(1.5, 0.2, 0, &[1.5; 6]), None, false);
        // A weak roll below Z_ROLL but above Z_STILL errors and below A_min: weak.
        check_s(ev(0.39, 0.1, 1, &[0.4; 6]), Some(Class::Still), true);
        // Below Z_STILL errors: not significant, so not weak; undecided as before (one roll).
        check_s(ev(0.19, 0.1, 1, &[0.2; 6]), None, false);
        // A plain still run stays still and is not called weak.
        check_s(
            ev(0.14, 0.40, 0, &[0.3, -0.5, 0.2, 0.1, -0.4, 0.6]),
            Some(Class::Still),
            false,
        );
        // Two rolls: the roll counter decides, whatever Phi (counter-rotating rolls cancel).
        check_s(ev(0.05, 0.19, 2, &[0.0; 6]), Some(Class::Convecting), false);
        // No temperature: a roll is not passed, a still run stays still.
        let roll = ev(-5.34, 0.16, 1, &STEADY);
        assert!(matches!(
            classify_strength(O, &roll, None, a_min),
            Verdict::Undecided(_)
        ));
        // Two-rolls refinements ignore the criterion.
        let v = classify_strength(Transition::TwoRolls, &roll, st(&roll), 10.0);
        assert_eq!(v, Verdict::Class(Class::OneRoll));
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
