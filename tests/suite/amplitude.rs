//! The squared-amplitude extrapolation (refine::amplitude) on synthetic realisations with a
//! known onset (no simulation): its 95 % interval's coverage.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sweep::refine::amplitude::{onset, Realisation, Side};

/// A standard normal deviate by Box-Muller (the crate has no rand_distr).
fn normal(rng: &mut impl Rng) -> f64 {
    let u1: f64 = 1.0 - rng.gen::<f64>();
    let u2: f64 = rng.gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// How often the 95 % interval holds the true onset `x_c`, over `reps` data sets: at each of
/// `values`, `seeds` realisations whose true A^2 is `a (x - x_c)` times a seed factor
/// `1 + spread N(0, 1)` (realisations differ by more than their errors), each measured as
/// |A + err N(0, 1)| with the error `err`, with still realisations at `still` (which the rule
/// must leave out).
fn coverage(
    values: &[f64],
    seeds: usize,
    (x_c, a, err, spread): (f64, f64, f64, f64),
    still: &[f64],
    reps: usize,
) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(20_261_219);
    let mut covered = 0;
    for _ in 0..reps {
        let mut rs: Vec<Realisation> = still
            .iter()
            .map(|&x| Realisation {
                x,
                side: Side::Still,
                a: (err * normal(&mut rng)).abs(),
                err,
            })
            .collect();
        for &x in values {
            for _ in 0..seeds {
                let a2 = a * (x - x_c) * (1.0 + spread * normal(&mut rng)).max(0.0);
                rs.push(Realisation {
                    x,
                    side: Side::Roll,
                    a: (a2.sqrt() + err * normal(&mut rng)).abs(),
                    err,
                });
            }
        }
        // No interval (a slope not significant) counts as a miss.
        if let Ok(f) = onset(&rs) {
            if f.ci_lo <= x_c && x_c <= f.ci_hi {
                covered += 1;
            }
        }
    }
    covered as f64 / reps as f64
}

/// 1000 repetitions: the binomial standard error of a 95 % coverage is 0.7 %, so [93 %, 97 %]
/// is the nominal 95 % within about 3 standard errors.
#[test]
fn the_amplitude_interval_covers_the_true_onset_in_93_to_97_percent() {
    // The fig. 2 scene's numbers: A^2 rising by 0.005 per unit of R from R_c = 7.5, measured to
    // +-0.008, four values of R above the band with four seeds each, still runs below.
    let values = [9.0, 10.0, 11.0, 12.0];
    let c = coverage(&values, 4, (7.5, 0.005, 0.008, 0.0), &[7.0, 8.5], 1000);
    eprintln!("measurement noise alone: coverage {c}");
    assert!(
        (0.93..=0.97).contains(&c),
        "measurement noise alone: coverage {c}"
    );
    // Realisations that differ by 10 % in A^2 besides their errors: the residual scale absorbs
    // it.
    let c = coverage(&values, 4, (7.5, 0.005, 0.008, 0.1), &[7.0, 8.5], 1000);
    eprintln!("with seed-to-seed spread: coverage {c}");
    assert!(
        (0.93..=0.97).contains(&c),
        "with seed-to-seed spread: coverage {c}"
    );
}
