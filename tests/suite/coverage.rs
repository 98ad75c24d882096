//! The boundary interval's coverage under the project's own conditions, on synthetic
//! realisations with a known answer (no simulation): random truths across the bracket,
//! transition bands of 5-30 %, the adaptive search run to its stopping rule through the real
//! `search::assess` (fresh onsets and chain edges, each seed used once in all, as the search
//! places them), with and without misclassified runs (lapses), with per-seed thresholds, and with
//! undecided runs concentrated near the threshold.
//!
//! Each design runs `REPS` = 1000 searches, to `ci = 0.3` (half the cost of the shipped files'
//! 0.2, which the `#[ignore]`d long variants use). The binomial standard error of a coverage p over
//! n searches is sqrt(p (1 - p) / n): 0.69 % at p = 0.95, 0.95 % at p = 0.90. The assertion
//! `coverage >= 0.93` is then 2.9 standard errors below a true 95 % (it passes with probability
//! 0.998) and 3.2 above a true 90 % (that fails with probability 0.999): a test that can fail.
//! `cargo test --release --test suite coverage -- --nocapture` prints every design's line;
//! the 10^4-search variants are `#[ignore]`d (`-- --ignored`).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sweep::refine::ensemble::{fit_with_lapses, Fit, Sensitivity, Trial};
use sweep::refine::{assess, Class, Goal, Outcome, Probe, ProbeStart, Search, Status, Verdict};

/// Searches per design in the default run.
const REPS: u64 = 1000;
/// Searches per design in the `#[ignore]`d long run.
const LONG_REPS: u64 = 10_000;

/// How the synthetic realisations are drawn.
#[derive(Clone, Copy, Debug)]
struct World {
    /// Chain steps from the lower end (else fresh runs).
    chained: bool,
    /// The share of a realisation's threshold that is its seed's own: with probability `rho`
    /// the run at (value, seed) crosses at its seed's threshold (the same at every value),
    /// else at a threshold of its own. Either way P(upper | x) is the same logistic.
    rho: f64,
    /// The probability that a decided run is read in the other class.
    lapse: f64,
    /// Undecided runs near the threshold: the peak probability that a run of the upper class
    /// and one of the lower class come out undecided, falling as a Gaussian of the band's
    /// half-width in u about the threshold.
    undecided: (f64, f64),
}

const PLAIN: World = World {
    chained: false,
    rho: 0.0,
    lapse: 0.0,
    undecided: (0.0, 0.0),
};

/// One data set's truth: the threshold m (P = 1/2) and the slope s in u = ln x.
#[derive(Clone, Copy, Debug)]
struct Truth {
    m: f64,
    s: f64,
}

/// ln 9: the band's half-width from P = 1/2 to P = 0.9 is ln 9 / s.
const LN_9: f64 = 2.197_224_577_336_219_6;

/// A random truth for data set `rep`: ln m uniform over the middle 60 % of the bracket in
/// ln x, the band's relative half-width (P = 0.1 to 0.9) uniform in [5 %, 30 %].
fn draw_truth(s: &Search, rep: u64) -> Truth {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0000 ^ rep);
    let (a, b) = (s.lo.ln(), s.hi.ln());
    let z: f64 = rng.gen_range(-0.3..0.3);
    let half: f64 = rng.gen_range(0.05..0.30);
    Truth {
        m: (0.5 * (a + b) + z * (b - a)).exp(),
        s: LN_9 / half,
    }
}

/// A uniform draw in (0, 1) keyed by the data set, the seed, a value and a purpose: the same
/// each time it is asked, as a seed's run is.
fn draw(rep: u64, seed: u64, value: f64, what: u64) -> f64 {
    let key = rep.wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ seed.wrapping_mul(0xbf58_476d_1ce4_e5b9)
        ^ value.to_bits().rotate_left(29)
        ^ what.wrapping_mul(0x94d0_49bb_1331_11eb);
    ChaCha8Rng::seed_from_u64(key).gen_range(1e-12..1.0 - 1e-12)
}

/// A logistic threshold in u from a uniform draw.
fn logistic_quantile(t: Truth, q: f64) -> f64 {
    t.m.ln() + (q / (1.0 - q)).ln() / t.s
}

/// The realisation at (value, seed) of data set `rep`: upper when u(value) lies above its
/// threshold; then undecided near the threshold and lapses as the world says.
fn realise(w: &World, t: Truth, rep: u64, value: f64, seed: u64) -> Option<bool> {
    let own = logistic_quantile(t, draw(rep, seed, f64::NAN, 1));
    let threshold = if draw(rep, seed, value, 2) < w.rho {
        own
    } else {
        logistic_quantile(t, draw(rep, seed, value, 3))
    };
    let upper = value.ln() > threshold;
    let d = (value.ln() - t.m.ln()) * t.s / LN_9;
    let peak = if upper { w.undecided.0 } else { w.undecided.1 };
    if draw(rep, seed, value, 4) < peak * (-0.5 * d * d).exp() {
        return None;
    }
    Some(upper != (draw(rep, seed, value, 5) < w.lapse))
}

/// The verdict of one job: a fresh run at `value`, or, in a chained world, a bracket end or a
/// chain step from the lower end's state of its seed. The upper end of a chain edge is always
/// in the upper class; its lower end is in the lower class but for its lapses (a seed whose
/// end is misread starts no realisation).
fn verdict(w: &World, t: Truth, s: &Search, rep: u64, value: f64, seed: u64, end: bool) -> Verdict {
    let (lower, upper) = if w.chained {
        (Class::OneRoll, Class::TwoRolls)
    } else {
        (Class::Still, Class::Convecting)
    };
    let class = |u: bool| Verdict::Class(if u { upper } else { lower });
    if w.chained && end {
        return class(value == s.hi || draw(rep, seed, value, 6) < w.lapse);
    }
    match realise(w, t, rep, value, seed) {
        Some(u) => class(u),
        None => Verdict::Undecided("weak".into()),
    }
}

/// What one search ended with: its status, fit and sensitivity to the undecided, the decided
/// realisations of its fit (for the refit with a lapse rate), and the truth.
struct Run {
    status: Status,
    fit: Option<Fit>,
    sensitivity: Option<Sensitivity>,
    trials: Vec<Trial>,
    truth: Truth,
}

/// Runs search `s` on data set `rep` of world `w` to its stopping rule, two probes a round.
fn run(s: &Search, w: &World, rep: u64) -> Run {
    let truth = draw_truth(s, rep);
    let mut probes: Vec<Probe> = Vec::new();
    loop {
        let a = assess(s, &probes, probes.len(), 2);
        if a.status != Status::Running {
            // The fit's realisations: every decided probe of a fresh search (its ends too), a
            // chain edge's chain steps alone; one segment each here.
            let upper = if w.chained {
                Class::TwoRolls
            } else {
                Class::Convecting
            };
            let trials = probes
                .iter()
                .filter(|p| !(w.chained && p.end))
                .filter_map(|p| match &p.outcome {
                    Outcome::Done(Verdict::Class(c)) => Some(Trial {
                        x: p.value,
                        upper: *c == upper,
                    }),
                    _ => None,
                })
                .collect();
            return Run {
                status: a.status,
                fit: a.fit,
                sensitivity: a.sensitivity,
                trials,
                truth,
            };
        }
        assert!(
            !a.next.is_empty(),
            "rep {rep}: a running search asks for nothing"
        );
        for n in a.next {
            let v = verdict(w, truth, s, rep, n.value, n.seed, n.end);
            probes.push(Probe {
                value: n.value,
                seed: n.seed,
                segment: n.segment,
                end: n.end,
                outcome: Outcome::Done(v),
            });
        }
    }
}

/// One reading of the searches' intervals: of those that report one, how many hold the truth.
#[derive(Clone, Copy, Default)]
struct Tally {
    with_interval: u64,
    covered: u64,
}

impl Tally {
    fn add(&mut self, interval: Option<(f64, f64)>, truth: f64) {
        if let Some((lo, hi)) = interval {
            self.with_interval += 1;
            self.covered += u64::from(lo <= truth && truth <= hi);
        }
    }

    fn rate(&self) -> f64 {
        self.covered as f64 / self.with_interval as f64
    }

    /// The binomial standard error of `rate`.
    fn standard_error(&self) -> f64 {
        let p = self.rate();
        (p * (1.0 - p) / self.with_interval as f64).sqrt()
    }

    fn text(&self) -> String {
        format!(
            "{:.4} +- {:.4} ({} of {})",
            self.rate(),
            self.standard_error(),
            self.covered,
            self.with_interval
        )
    }
}

/// A design's measured coverage, three ways: the fit's interval as the search reports it, the
/// refit with a lapse rate (`fit_with_lapses`), and the union of the fit's interval with the
/// readings of the undecided as either class (`Sensitivity::envelope`; the fit's own interval
/// where nothing is undecided). And the searches that ended without a fit or not `located`.
struct Coverage {
    searches: u64,
    plain: Tally,
    lapse: Tally,
    envelope: Tally,
    no_fit: u64,
    not_located: u64,
}

impl Coverage {
    fn of(s: &Search, w: &World, reps: std::ops::Range<u64>, with_lapse: bool) -> Coverage {
        let mut c = Coverage {
            searches: 0,
            plain: Tally::default(),
            lapse: Tally::default(),
            envelope: Tally::default(),
            no_fit: 0,
            not_located: 0,
        };
        for rep in reps {
            let r = run(s, w, rep);
            c.searches += 1;
            c.not_located += u64::from(r.status != Status::Located);
            let m = r.truth.m;
            let Some(f) = &r.fit else {
                c.no_fit += 1;
                continue;
            };
            c.plain.add(Some((f.ci_lo, f.ci_hi)), m);
            let envelope = r
                .sensitivity
                .as_ref()
                .map_or((f.ci_lo, f.ci_hi), |sens| sens.envelope(f));
            c.envelope.add(Some(envelope), m);
            if with_lapse {
                let g = fit_with_lapses(&r.trials, &s.scale()).ok();
                c.lapse.add(g.map(|g| (g.ci_lo, g.ci_hi)), m);
            }
        }
        c
    }

    fn line(&self, name: &str) -> String {
        let mut line = format!(
            "{name}: coverage {} ({} searches, {} without a fit, {} not located)",
            self.plain.text(),
            self.searches,
            self.no_fit,
            self.not_located
        );
        if self.lapse.with_interval > 0 {
            line.push_str(&format!("; with the lapse rate {}", self.lapse.text()));
        }
        if self.envelope.covered != self.plain.covered {
            line.push_str(&format!(
                "; the undecided read either way {}",
                self.envelope.text()
            ));
        }
        line
    }
}

/// The fresh onset search as the project runs it (bracket [2, 40] in log, each seed once in
/// all), to the interval width `ci`.
fn fresh(ci: f64) -> Search {
    Search {
        lo: 2.0,
        hi: 40.0,
        log: true,
        goal: Goal::Interval(ci),
        absolute: false,
        seeds: (1..=60).collect(),
        votes: 1,
        max_segments: 1,
        max_jobs: 300,
        start: ProbeStart::Fresh,
    }
}

/// A chain edge: chain steps from the end states at R = 32, bracket [32, 120] in log.
fn chain(ci: f64) -> Search {
    Search {
        lo: 32.0,
        hi: 120.0,
        seeds: (1..=150).collect(),
        start: ProbeStart::FromLo,
        ..fresh(ci)
    }
}

/// Which readings a design asserts, each at least 0.93.
#[derive(Clone, Copy, PartialEq)]
enum Reading {
    /// The fit as the search reports it.
    Plain,
    /// The fit, and the refit with a lapse rate.
    PlainAndLapse,
    /// The union with the undecided read either way.
    Envelope,
}

/// Runs a design over `reps` searches: the asserted readings at least 0.93, and at most
/// `no_fit` of the searches without a fit (an end misread makes both ends one class: no
/// interval is reported, which is not a wrong one).
fn check(name: &str, s: &Search, w: &World, reps: u64, reading: Reading, no_fit: f64) {
    let c = Coverage::of(s, w, 0..reps, reading == Reading::PlainAndLapse);
    let line = c.line(name);
    eprintln!("{line}");
    assert!(c.no_fit as f64 <= no_fit * reps as f64, "{line}");
    match reading {
        Reading::Plain => assert!(c.plain.rate() >= 0.93, "{line}"),
        Reading::PlainAndLapse => {
            assert!(c.plain.rate() >= 0.93, "{line}");
            assert!(c.lapse.rate() >= 0.93, "{line}");
        }
        Reading::Envelope => assert!(c.envelope.rate() >= 0.93, "{line}"),
    }
}

const UNDECIDED: World = World {
    undecided: (0.5, 0.2),
    ..PLAIN
};
const CHAINED: World = World {
    chained: true,
    ..PLAIN
};

#[test]
fn fresh_onsets_cover_the_threshold() {
    check(
        "fresh onset",
        &fresh(0.3),
        &PLAIN,
        REPS,
        Reading::Plain,
        0.0,
    );
}

/// 3 % of the chain steps read in the wrong class, at every value (and 3 % of the lower end's
/// runs, which then start no realisation): the plain fit and the fit with a lapse rate. The
/// fresh onset with 2 % and 5 % lapses is in `long`.
#[test]
fn chain_edges_with_lapses_cover_the_threshold() {
    let w = World {
        lapse: 0.03,
        ..CHAINED
    };
    check(
        "chain edge, 3 % lapses",
        &chain(0.3),
        &w,
        REPS,
        Reading::PlainAndLapse,
        0.06,
    );
}

/// Undecided runs near the threshold, more often on the upper side (peak 50 % of the upper
/// class's runs, 20 % of the lower's): the fit of the decided alone is biased; the union with
/// the undecided read either way covers.
#[test]
fn fresh_onsets_with_undecided_runs_near_the_threshold_are_covered_by_the_sensitivity() {
    check(
        "fresh onset, undecided near threshold",
        &fresh(0.3),
        &UNDECIDED,
        REPS,
        Reading::Envelope,
        0.0,
    );
}

#[test]
fn chain_edges_cover_the_threshold() {
    check(
        "chain edge",
        &chain(0.3),
        &CHAINED,
        REPS,
        Reading::Plain,
        0.0,
    );
}

/// Per-seed thresholds: a seed crosses at its own threshold at every value (share `rho` of
/// its runs). A search that gave seeds 1, 2, ... to every value failed here (89.6 % at rho = 1:
/// most realisations shared a few seeds' fates); the search uses each seed once in all, so
/// its realisations are independent whatever a seed carries.
#[test]
fn fresh_onsets_with_per_seed_thresholds_cover_the_threshold() {
    for rho in [0.5, 1.0] {
        let w = World { rho, ..PLAIN };
        let name = format!("fresh onset, per-seed share {rho}");
        check(&name, &fresh(0.3), &w, REPS, Reading::Plain, 0.0);
    }
}

/// The long variants: the shipped files' `ci = 0.2`, 10^4 searches a design (the binomial
/// standard error 0.22 %), or `SWEEP_COVERAGE_REPS` when it is set. `cargo test --release
/// --test suite coverage::long -- --ignored --nocapture`.
mod long {
    use super::*;

    fn reps() -> u64 {
        std::env::var("SWEEP_COVERAGE_REPS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(LONG_REPS)
    }

    #[test]
    #[ignore = "long: 10^4 searches"]
    fn long_fresh_onsets() {
        check(
            "fresh onset, ci 0.2",
            &fresh(0.2),
            &PLAIN,
            reps(),
            Reading::Plain,
            0.0,
        );
    }

    #[test]
    #[ignore = "long: 10^4 searches"]
    fn long_fresh_onsets_with_lapses() {
        for lapse in [0.02, 0.05] {
            let w = World { lapse, ..PLAIN };
            let name = format!("fresh onset, ci 0.2, {:.0} % lapses", lapse * 100.0);
            check(
                &name,
                &fresh(0.2),
                &w,
                reps(),
                Reading::PlainAndLapse,
                3.0 * lapse,
            );
        }
    }

    #[test]
    #[ignore = "long: 10^4 searches"]
    fn long_fresh_onsets_with_undecided_runs() {
        check(
            "fresh onset, ci 0.2, undecided near threshold",
            &fresh(0.2),
            &UNDECIDED,
            reps(),
            Reading::Envelope,
            0.0,
        );
    }

    #[test]
    #[ignore = "long: 10^4 searches"]
    fn long_chain_edges() {
        check(
            "chain edge, ci 0.2",
            &chain(0.2),
            &CHAINED,
            reps(),
            Reading::Plain,
            0.0,
        );
        let w = World {
            lapse: 0.03,
            ..CHAINED
        };
        let name = "chain edge, ci 0.2, 3 % lapses";
        check(name, &chain(0.2), &w, reps(), Reading::PlainAndLapse, 0.09);
    }

    /// The fresh onset with lapses at the default's `ci = 0.3`, 10^3 searches each.
    #[test]
    #[ignore = "long: 3 x 10^3 searches of 2, 3 and 5 % lapses"]
    fn long_fresh_onsets_with_lapses_at_ci_0_3() {
        for lapse in [0.02, 0.03, 0.05] {
            let w = World { lapse, ..PLAIN };
            let name = format!("fresh onset, ci 0.3, {:.0} % lapses", lapse * 100.0);
            check(
                &name,
                &fresh(0.3),
                &w,
                REPS,
                Reading::PlainAndLapse,
                3.0 * lapse,
            );
        }
    }

    #[test]
    #[ignore = "long: 10^4 searches at each of two per-seed shares"]
    fn long_fresh_onsets_with_per_seed_thresholds() {
        for rho in [0.5, 1.0] {
            let w = World { rho, ..PLAIN };
            let name = format!("fresh onset, ci 0.2, per-seed share {rho}");
            check(&name, &fresh(0.2), &w, reps(), Reading::Plain, 0.0);
        }
    }
}
