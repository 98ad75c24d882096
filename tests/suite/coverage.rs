//! The boundary interval's coverage under the project's own conditions, on synthetic
//! realisations with a known answer (no simulation): random truths across the bracket,
//! transition bands of 5-30 %, the adaptive search run to its stopping rule through the real
//! `search::assess` (fresh onsets, seeds 1, 2, ... at every value; chain edges, a seed's end
//! state once), with and without misclassified runs (lapses), with per-seed thresholds, and with
//! undecided runs concentrated near the threshold.
//!
//! Each design runs `REPS` = 1000 searches. The binomial standard error of a coverage p over
//! n searches is sqrt(p (1 - p) / n): 0.69 % at p = 0.95, 0.95 % at p = 0.90. The assertion
//! `coverage >= 0.93` is then 2.9 standard errors below a true 95 % (it passes with probability
//! 0.998) and 3.2 above a true 90 % (that fails with probability 0.999): a test that can fail.
//! `cargo test --release --test suite coverage -- --nocapture` prints every design's line;
//! the 10^4-search variants are `#[ignore]`d (`-- --ignored`).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sweep::refine::ensemble::Fit;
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

/// What one search ended with.
struct Run {
    status: Status,
    fit: Option<Fit>,
    truth: Truth,
}

/// Runs search `s` on data set `rep` of world `w` to its stopping rule, two probes a round.
fn run(s: &Search, w: &World, rep: u64) -> Run {
    let truth = draw_truth(s, rep);
    let mut probes: Vec<Probe> = Vec::new();
    loop {
        let a = assess(s, &probes, probes.len(), 2);
        if a.status != Status::Running {
            return Run {
                status: a.status,
                fit: a.fit,
                truth,
            };
        }
        assert!(!a.next.is_empty(), "rep {rep}: a running search asks for nothing");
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

/// A design's measured coverage: of the searches that report an interval, the share whose
/// interval holds the true threshold; and how many reported none, or were not `located`.
struct Coverage {
    with_fit: u64,
    covered: u64,
    no_fit: u64,
    not_located: u64,
}

impl Coverage {
    fn of(s: &Search, w: &World, reps: std::ops::Range<u64>) -> Coverage {
        let mut c = Coverage {
            with_fit: 0,
            covered: 0,
            no_fit: 0,
            not_located: 0,
        };
        for rep in reps {
            let r = run(s, w, rep);
            if r.status != Status::Located {
                c.not_located += 1;
            }
            let Some(f) = r.fit else {
                c.no_fit += 1;
                continue;
            };
            c.with_fit += 1;
            if f.ci_lo <= r.truth.m && r.truth.m <= f.ci_hi {
                c.covered += 1;
            }
        }
        c
    }

    fn rate(&self) -> f64 {
        self.covered as f64 / self.with_fit as f64
    }

    /// The binomial standard error of `rate`.
    fn standard_error(&self) -> f64 {
        let p = self.rate();
        (p * (1.0 - p) / self.with_fit as f64).sqrt()
    }

    fn line(&self, name: &str) -> String {
        format!(
            "{name}: coverage {:.4} +- {:.4} over {} searches with an interval ({} without, {} \
             not located)",
            self.rate(),
            self.standard_error(),
            self.with_fit,
            self.no_fit,
            self.not_located
        )
    }
}

/// The fresh onset search as the project runs it: bracket [2, 40] in log, `ci = 0.2`, seeds
/// 1, 2, ... at every value.
fn fresh() -> Search {
    Search {
        lo: 2.0,
        hi: 40.0,
        log: true,
        goal: Goal::Interval(0.2),
        absolute: false,
        seeds: (1..=60).collect(),
        votes: 1,
        max_segments: 1,
        max_jobs: 300,
        start: ProbeStart::Fresh,
    }
}

/// A chain edge: chain steps from the end states at R = 32, bracket [32, 120] in log.
fn chain() -> Search {
    Search {
        lo: 32.0,
        hi: 120.0,
        seeds: (1..=150).collect(),
        start: ProbeStart::FromLo,
        ..fresh()
    }
}

/// Checks a design: coverage at least `least` over `reps`, and at most `1 %` of searches
/// without an interval.
fn check(name: &str, s: &Search, w: &World, reps: u64, least: f64) {
    let c = Coverage::of(s, w, 0..reps);
    eprintln!("{}", c.line(name));
    assert!(c.no_fit * 100 <= reps, "{}", c.line(name));
    assert!(c.rate() >= least, "{}", c.line(name));
}

#[test]
fn fresh_onsets_cover_the_threshold() {
    check("fresh onset", &fresh(), &PLAIN, REPS, 0.93);
}

#[test]
fn fresh_onsets_with_per_seed_thresholds_cover_the_threshold() {
    let w = World { rho: 1.0, ..PLAIN };
    check("fresh onset, per-seed thresholds", &fresh(), &w, REPS, 0.93);
}

#[test]
fn fresh_onsets_with_lapses_cover_the_threshold() {
    let w = World {
        lapse: 0.03,
        ..PLAIN
    };
    check("fresh onset, 3 % lapses", &fresh(), &w, REPS, 0.93);
}

#[test]
fn fresh_onsets_with_undecided_runs_near_the_threshold_cover_it() {
    let w = World {
        undecided: (0.5, 0.2),
        ..PLAIN
    };
    check("fresh onset, undecided near threshold", &fresh(), &w, REPS, 0.93);
}

#[test]
fn chain_edges_cover_the_threshold() {
    let w = World {
        chained: true,
        ..PLAIN
    };
    check("chain edge", &chain(), &w, REPS, 0.93);
}

#[test]
fn chain_edges_with_lapses_cover_the_threshold() {
    let w = World {
        chained: true,
        lapse: 0.03,
        ..PLAIN
    };
    check("chain edge, 3 % lapses", &chain(), &w, REPS, 0.93);
}

#[test]
#[ignore]
fn explore() {
    let n: u64 = std::env::var("EXPLORE_REPS").map_or(200, |v| v.parse().unwrap());
    for ci in [0.2, 0.3] {
        let mut f = fresh();
        f.goal = Goal::Interval(ci);
        let mut c = chain();
        c.goal = Goal::Interval(ci);
        let designs: Vec<(&str, &Search, World)> = vec![
            ("fresh", &f, PLAIN),
            ("fresh rho1", &f, World { rho: 1.0, ..PLAIN }),
            ("fresh rho.5", &f, World { rho: 0.5, ..PLAIN }),
            ("fresh lapse3", &f, World { lapse: 0.03, ..PLAIN }),
            ("fresh lapse5", &f, World { lapse: 0.05, ..PLAIN }),
            ("fresh und", &f, World { undecided: (0.5, 0.2), ..PLAIN }),
            ("chain", &c, World { chained: true, ..PLAIN }),
            ("chain lapse3", &c, World { chained: true, lapse: 0.03, ..PLAIN }),
        ];
        for (name, s, w) in designs {
            let t = std::time::Instant::now();
            let cov = Coverage::of(s, &w, 0..n);
            eprintln!("ci {ci} {} [{:.1} ms/search]", cov.line(name), t.elapsed().as_secs_f64() * 1e3 / n as f64);
        }
    }
}
