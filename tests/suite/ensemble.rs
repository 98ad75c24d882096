//! The ensemble threshold's statistics on synthetic probes with a known answer (no
//! simulation): the 95 % interval's coverage of the true threshold, and how many probes the
//! placement by information needs against bisection with votes.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sweep::refine::ensemble::{fit, Scale, Trial};
use sweep::refine::{assess, Class, Goal, Outcome, Probe, ProbeStart, Search, Status, Verdict};

/// P(upper) under a logistic with threshold `m` and slope `s` (in u = x, or ln x with `log`).
fn truth(x: f64, m: f64, s: f64, log: bool) -> f64 {
    let u = |v: f64| if log { v.ln() } else { v };
    1.0 / (1.0 + (-s * (u(x) - u(m))).exp())
}

/// How often the 95 % interval holds the true threshold, over `reps` data sets of `seeds`
/// Bernoulli trials at each of `values`, drawn from the curve (m, s).
fn coverage(scale: Scale, values: &[f64], seeds: usize, m: f64, s: f64, reps: usize) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(20_261_218);
    let mut covered = 0;
    for _ in 0..reps {
        let trials: Vec<Trial> = values
            .iter()
            .flat_map(|&x| std::iter::repeat_n(x, seeds))
            .map(|x| Trial {
                x,
                upper: rng.gen::<f64>() < truth(x, m, s, scale.log),
            })
            .collect();
        let Ok(f) = fit(&trials, &scale) else {
            // One class only: no interval, counted as a miss.
            continue;
        };
        if f.ci_lo <= m && m <= f.ci_hi {
            covered += 1;
        }
    }
    covered as f64 / reps as f64
}

/// 1000 repetitions: the binomial standard error of a 95 % coverage is sqrt(0.95 0.05 / 1000)
/// = 0.7 %, so [93 %, 97 %] is the nominal 95 % within about 3 standard errors.
#[test]
fn the_95_percent_interval_covers_the_true_threshold_in_93_to_97_percent() {
    // The fig. 2 onset's shape: threshold 7.4, band [6.2, 8.9] in R (s = ln 9 / 0.18 in ln R),
    // bracket [2, 40] in log, 8 values across the band's neighbourhood, 5 seeds each.
    let scale = Scale {
        lo: 2.0,
        hi: 40.0,
        log: true,
    };
    let values: Vec<f64> = (0..8)
        .map(|i| 5.0 * (2.2f64).powf(i as f64 / 7.0))
        .collect();
    let c = coverage(scale, &values, 5, 7.4, 2.197 / 0.18, 1000);
    eprintln!("log design: coverage {c}");
    assert!((0.93..=0.97).contains(&c), "log design: coverage {c}");
    // A linear parameter with few values and a shallow curve: 6 values, 6 seeds each.
    let scale = Scale {
        lo: 0.0,
        hi: 1.0,
        log: false,
    };
    let values: Vec<f64> = (0..6).map(|i| 0.2 + 0.1 * i as f64).collect();
    let c = coverage(scale, &values, 6, 0.43, 2.197 / 0.12, 1000);
    eprintln!("linear design: coverage {c}");
    assert!((0.93..=0.97).contains(&c), "linear design: coverage {c}");
}

/// The class of realisation (value, seed) of data set `rep`, drawn once from the curve (m, s)
/// in ln x: the same every time it is asked, as a seed's run is.
fn realise(rep: u64, value: f64, seed: u64, m: f64, s: f64) -> Verdict {
    let key = rep.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ value.to_bits() ^ seed.rotate_left(32);
    let mut rng = ChaCha8Rng::seed_from_u64(key);
    Verdict::Class(if rng.gen::<f64>() < truth(value, m, s, true) {
        Class::Convecting
    } else {
        Class::Still
    })
}

/// The jobs a search runs (rounds of `k`) before its ensemble interval is within `target`
/// relative to the estimate; None if it stops first.
fn jobs_to_width(
    s: &Search,
    k: usize,
    rep: u64,
    target: f64,
    (m, slope): (f64, f64),
) -> Option<usize> {
    let mut probes: Vec<Probe> = Vec::new();
    loop {
        let a = assess(s, &probes, probes.len(), k);
        if a.fit.as_ref().is_some_and(|f| f.width(false) <= target) {
            return Some(probes.len());
        }
        if a.status != Status::Running || a.next.is_empty() {
            return None;
        }
        for n in a.next {
            probes.push(Probe {
                value: n.value,
                seed: n.seed,
                segment: n.segment,
                end: n.end,
                outcome: Outcome::Done(realise(rep, n.value, n.seed, m, slope)),
            });
        }
    }
}

fn median(mut v: Vec<usize>) -> usize {
    v.sort_unstable();
    v[v.len() / 2]
}

/// The fig. 2 onset's shape again (threshold 7.4, band [6.2, 8.9], bracket [2, 40] in log),
/// two probes per round, to the goal of +-10 % (a relative width of 0.2). Bisection
/// with three votes (seeds 1-3, tolerance 0.1 %, so that it bisects on until the width is
/// reached or the bracket closes) against placement by information (seeds 1-300, each used once). Over 20 data
/// sets, a search that stops before the width counts as never reaching it; the placement needs
/// fewer jobs in the median, and reaches the width in every data set.
#[test]
fn placement_by_information_reaches_the_width_with_fewer_jobs_than_bisection_with_votes() {
    let curve = (7.4, 2.197 / 0.18);
    let base = Search {
        lo: 2.0,
        hi: 40.0,
        log: true,
        goal: Goal::Bracket(1e-3),
        absolute: false,
        seeds: vec![1, 2, 3],
        votes: 3,
        max_segments: 1,
        max_jobs: 300,
        start: ProbeStart::Fresh,
    };
    let informed = Search {
        goal: Goal::Interval(0.2),
        seeds: (1..=300).collect(),
        votes: 1,
        ..base.clone()
    };
    let (mut bisection, mut placement) = (Vec::new(), Vec::new());
    for rep in 0..20 {
        bisection.push(jobs_to_width(&base, 2, rep, 0.2, curve).unwrap_or(usize::MAX));
        placement.push(jobs_to_width(&informed, 2, rep, 0.2, curve).unwrap_or(usize::MAX));
    }
    eprintln!("jobs to +-10 %: bisection with votes {bisection:?}, placement {placement:?}");
    assert!(placement.iter().all(|&n| n < usize::MAX), "{placement:?}");
    assert!(median(placement) < median(bisection));
}

/// A chain edge's realisation: seed `seed`'s end state (a fresh run at the bracket's lower end)
/// carried to `value`. Every seed's state has its own edge t_s, drawn once per data set `rep`
/// from the logistic (m, s) in ln x, so that P(the state has changed class at x) is that curve
/// and the ensemble edge is m. One seed in ten ends in the other class at the lower end.
fn chain_step(rep: u64, value: f64, seed: u64, end: bool, (m, s): (f64, f64)) -> Verdict {
    let (lo, hi) = (32.0, 120.0);
    if end && value == hi {
        return Verdict::Class(Class::TwoRolls);
    }
    if end && value == lo {
        return Verdict::Class(if seed % 10 == 3 {
            Class::TwoRolls
        } else {
            Class::OneRoll
        });
    }
    let key = rep.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ seed.rotate_left(17);
    let u: f64 = ChaCha8Rng::seed_from_u64(key).gen_range(1e-9..1.0 - 1e-9);
    let edge = (m.ln() + (u / (1.0 - u)).ln() / s).exp();
    Verdict::Class(if value > edge {
        Class::TwoRolls
    } else {
        Class::OneRoll
    })
}

/// Runs a `ci` search to its end on data set `rep`; returns whether its interval holds `m`,
/// and its jobs. Every chain step (`ProbeStart::FromLo`) is checked to start from its own
/// seed's end state, that end decided in the lower class, and no end state to start two.
fn adaptive_run(s: &Search, rep: u64, curve: (f64, f64)) -> (bool, usize) {
    let chained = s.start != ProbeStart::Fresh;
    let mut probes: Vec<Probe> = Vec::new();
    let a = loop {
        let a = assess(s, &probes, probes.len(), 2);
        if a.status != Status::Running {
            break a;
        }
        assert!(!a.next.is_empty(), "{a:?}");
        for n in a.next {
            if chained && !n.end {
                assert_eq!(n.from, Some((s.lo, 1)), "a chain step starts from its end");
                let own_end = probes
                    .iter()
                    .find(|p| p.end && p.value == s.lo && p.seed == n.seed);
                assert_eq!(
                    own_end.map(|p| &p.outcome),
                    Some(&Outcome::Done(Verdict::Class(Class::OneRoll))),
                    "seed {}",
                    n.seed
                );
                assert!(
                    !probes.iter().any(|p| !p.end && p.seed == n.seed),
                    "seed {} starts two realisations",
                    n.seed
                );
            }
            let outcome = if chained {
                chain_step(rep, n.value, n.seed, n.end, curve)
            } else {
                realise(rep, n.value, n.seed, curve.0, curve.1)
            };
            probes.push(Probe {
                value: n.value,
                seed: n.seed,
                segment: n.segment,
                end: n.end,
                outcome: Outcome::Done(outcome),
            });
        }
    };
    assert_eq!(a.status, Status::Located, "rep {rep}: {a:?}");
    let f = a.fit.expect("a located boundary has a fit");
    if chained {
        // The fit is of chain steps alone: one trial per interior probe.
        assert_eq!(f.runs, probes.iter().filter(|p| !p.end).count());
    }
    (f.ci_lo <= curve.0 && curve.0 <= f.ci_hi, probes.len())
}

/// The adaptive searches run to their stopping rule (`ci = 0.2`, two probes a round) end
/// `located`, every chain step from its own seed's end state (`adaptive_run` checks each), the
/// fit of a chain edge of its chain steps alone. Their coverage over random truths, lapses,
/// undecided runs and per-seed thresholds is tests/suite/coverage.rs.
#[test]
fn adaptive_searches_end_located_and_chain_steps_start_from_their_own_end_states() {
    let fresh = Search {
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
    };
    let chain = Search {
        lo: 32.0,
        hi: 120.0,
        seeds: (1..=120).collect(),
        start: ProbeStart::FromLo,
        ..fresh.clone()
    };
    for (s, curve) in [
        (&fresh, (7.4, 2.197 / 0.18)),
        (&chain, (78.0, 2.197 / 0.18)),
    ] {
        let covered = (0..40).filter(|&rep| adaptive_run(s, rep, curve).0).count();
        // 40 searches: a 95 % interval misses 2 on average; 8 misses (a coverage of 80 %) would
        // be 4 standard deviations out.
        assert!(covered >= 32, "{covered} of 40");
    }
}
