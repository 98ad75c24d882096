//! Standard error of the mean of a short correlated series: restricted maximum likelihood of
//! an AR(1)-plus-white-noise model, for windows too short for blocking to reach its plateau.
//!
//! Blocking ([`super::blocking`]) is right once its blocks outgrow the correlation time; in a
//! window of a few correlation times they never do, and its value is then a lower bound (on
//! the paper's one-roll scene, 1.6 times too small over 50 time units). Here the series is
//! modelled instead: `x_t = mu + a_t + w_t`, with `a_t` a stationary AR(1) process of
//! correlation time `tau` (`a_t = rho a_{t-1} + noise`, `rho = exp(-1/tau)`, in elements of the
//! series) and variance `(1 - f) s2`, and `w_t` white noise of variance `f s2`. The fast
//! fluctuations of a flow field are the white part, the slow wandering of a roll the AR(1) part.
//!
//! Fit: pure white noise (`f = 1`), and each `(tau, f)` on a fixed grid, a scalar Kalman filter gives the exact Gaussian
//! likelihood of the series (run on the series and on a series of ones, so that the unknown
//! mean is profiled by generalised least squares and the restricted likelihood (REML) removes
//! the degree of freedom it uses: a maximum likelihood with the mean estimated from the same
//! short window shrinks the variance, REML does not); `s2` is profiled in closed form. A
//! correlated model is chosen over white noise only when Akaike's criterion prefers it (its
//! log-likelihood higher by 2, for its two more parameters). The error reported is the exact standard error of the *arithmetic* mean of `n` elements under
//! the best `(tau, f)`:
//!
//! `Var(mean) = s2 [ (1 - f) v_n(rho) + f / n ]`,
//! `v_n(rho) = (1/n) [ (1 + rho)/(1 - rho) - 2 rho (1 - rho^n) / (n (1 - rho)^2) ]`.
//!
//! A window cannot tell a correlation time longer than itself from a trend: `tau` is searched
//! up to `n` elements, and when the best fit sits at that end the error is flagged
//! `lower_bound` (the true error may be larger still).
//!
//! Verified on synthetic AR(1) series of known `tau`, from windows of 2 tau to 100 tau: the
//! mean of the estimate over many windows is within [0.8, 1.25] of the exact standard error
//! (`tests::ar1_windows_from_two_to_a_hundred_correlation_times`).

use serde::{Deserialize, Serialize};

/// Correlation times searched, log-spaced from [`TAU_MIN`] to the window's length.
const TAU_POINTS: usize = 40;
/// Shortest correlation time searched, in elements (shorter is white noise to the model).
const TAU_MIN: f64 = 0.3;
/// White-noise fractions `f` of the variance searched.
const WHITE: [f64; 11] = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.97];
/// How much higher the restricted log-likelihood of a correlated model must be than white
/// noise's for it to be chosen: Akaike's criterion for its two more parameters (`tau`, `f`).
// NOTE: without it, a small slow component that a white series happens to fit (a few per cent
// of the variance with `tau` near the window's length) doubled the error at random moments.
const MODEL_PENALTY: f64 = 2.0;
/// Fewest elements for a fit (with fewer, the likelihood has nothing to choose by).
pub const MIN_ELEMENTS: usize = 8;

/// The model's standard error of a series' mean.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CorrelatedError {
    /// Standard error of the arithmetic mean.
    pub std_err: f64,
    /// The fitted correlation time of the AR(1) part, in elements of the series.
    pub tau: f64,
    /// The fitted fraction of the variance that is white noise.
    pub white: f64,
    /// True when the best fit has the longest correlation time searched (the window's length):
    /// the data cannot bound the correlation time, and `std_err` is a lower bound.
    pub lower_bound: bool,
}

/// `n Var(mean of n) / variance` for an AR(1) process of coefficient `rho` (see the module doc).
fn ar1_mean_variance(n: f64, rho: f64) -> f64 {
    if rho == 0.0 {
        return 1.0 / n;
    }
    let one = 1.0 - rho;
    ((1.0 + rho) / one - 2.0 * rho * (1.0 - rho.powf(n)) / (n * one * one)) / n
}

/// The restricted log-likelihood (up to a constant) of `x` for `(rho, f)`, and the profiled `s2`.
fn restricted_likelihood(x: &[f64], rho: f64, f: f64) -> Option<(f64, f64)> {
    let n = x.len();
    let q = (1.0 - f) * (1.0 - rho * rho);
    // State estimates of the AR(1) part from the data and from a series of ones, and their
    // common variance (it does not depend on the data).
    let (mut a, mut a1, mut p) = (0.0, 0.0, 1.0 - f);
    let (mut ln_f, mut s11, mut s1x, mut sxx) = (0.0, 0.0, 0.0, 0.0);
    for &xt in x {
        let var = p + f;
        if var <= 0.0 {
            return None;
        }
        let (vx, v1) = (xt - a, 1.0 - a1);
        let gain = p / var;
        ln_f += var.ln();
        s11 += v1 * v1 / var;
        s1x += v1 * vx / var;
        sxx += vx * vx / var;
        a = rho * (a + gain * vx);
        a1 = rho * (a1 + gain * v1);
        p = rho * rho * p * (1.0 - gain) + q;
    }
    let s2 = (sxx - s1x * s1x / s11) / (n - 1) as f64;
    if !(s2 > 0.0 && s2.is_finite()) {
        return None;
    }
    Some((-0.5 * (ln_f + (n - 1) as f64 * s2.ln() + s11.ln()), s2))
}

/// The model's standard error of the mean of `series`; None for fewer than [`MIN_ELEMENTS`]
/// elements, non-finite values or a constant series.
pub fn correlated_mean_error(series: &[f64]) -> Option<CorrelatedError> {
    let n = series.len();
    if n < MIN_ELEMENTS || !series.iter().all(|v| v.is_finite()) {
        return None;
    }
    // Centre and scale first, so that the likelihood's sums are of order one.
    let mean = series.iter().sum::<f64>() / n as f64;
    let scale = (series.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n as f64).sqrt();
    if !(scale > 0.0) {
        return None;
    }
    let x: Vec<f64> = series.iter().map(|v| (v - mean) / scale).collect();
    let tau_max = n as f64;
    let step = (tau_max / TAU_MIN).ln() / (TAU_POINTS - 1) as f64;
    // Pure white noise first: a correlated model must beat it by `MODEL_PENALTY`.
    let (ll_white, s2_white) = restricted_likelihood(&x, 0.0, 1.0)?;
    let white = CorrelatedError {
        std_err: (s2_white / n as f64).sqrt() * scale,
        tau: 0.0,
        white: 1.0,
        lower_bound: false,
    };
    let mut best: Option<(f64, CorrelatedError)> = None;
    for i in 0..TAU_POINTS {
        let tau = TAU_MIN * (step * i as f64).exp();
        let rho = (-1.0 / tau).exp();
        for &f in &WHITE {
            let Some((ll, s2)) = restricted_likelihood(&x, rho, f) else {
                continue;
            };
            if best.as_ref().is_some_and(|(b, _)| ll <= *b) {
                continue;
            }
            let var = s2 * ((1.0 - f) * ar1_mean_variance(n as f64, rho) + f / n as f64);
            best = Some((
                ll,
                CorrelatedError {
                    std_err: var.sqrt() * scale,
                    tau,
                    white: f,
                    lower_bound: i == TAU_POINTS - 1,
                },
            ));
        }
    }
    Some(match best {
        Some((ll, e)) if ll > ll_white + MODEL_PENALTY => e,
        _ => white,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::gaussian_pair;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn normal(rng: &mut ChaCha8Rng) -> f64 {
        gaussian_pair(rng).0
    }

    /// A stationary AR(1) series of unit variance and correlation time `tau`.
    fn ar1(rng: &mut ChaCha8Rng, n: usize, tau: f64) -> Vec<f64> {
        let rho = (-1.0 / tau).exp();
        let s = (1.0 - rho * rho).sqrt();
        let mut x = Vec::with_capacity(n);
        let mut a = normal(rng);
        for _ in 0..n {
            x.push(a);
            a = rho * a + s * normal(rng);
        }
        x
    }

    #[test]
    fn the_ar1_mean_variance_is_the_direct_sum() {
        // n Var(mean) = 1 + 2 sum_{k<n} (1 - k/n) rho^k, summed term by term.
        for (n, rho) in [(1usize, 0.5f64), (7, 0.3), (50, 0.95), (400, 0.999)] {
            let direct: f64 = 1.0
                + 2.0
                    * (1..n)
                        .map(|k| (1.0 - k as f64 / n as f64) * rho.powi(k as i32))
                        .sum::<f64>();
            let closed = ar1_mean_variance(n as f64, rho) * n as f64;
            assert!(
                (closed - direct).abs() < 1e-9 * direct,
                "{n} {rho}: {closed} {direct}"
            );
        }
        assert_eq!(ar1_mean_variance(10.0, 0.0), 0.1);
    }

    #[test]
    fn white_noise_gives_the_textbook_error() {
        // Independent deviates: the error of the mean is sigma / sqrt(n) (sigma = 1 here),
        // within the scatter of a variance estimated from 4000 values (~2 %), and the fit
        // finds no correlation time worth the name.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let x: Vec<f64> = (0..4000).map(|_| normal(&mut rng)).collect();
        let e = correlated_mean_error(&x).unwrap();
        let exact = 1.0 / (4000f64).sqrt();
        assert!((e.std_err / exact - 1.0).abs() < 0.08, "{e:?}");
        assert!(!e.lower_bound);
    }

    #[test]
    fn degenerate_series_have_no_estimate() {
        assert!(correlated_mean_error(&[1.0; 3]).is_none());
        assert!(correlated_mean_error(&[2.0; 100]).is_none());
        let mut x = vec![0.0, 1.0].repeat(10);
        x[3] = f64::NAN;
        assert!(correlated_mean_error(&x).is_none());
    }

    #[test]
    fn a_trend_is_flagged_as_a_lower_bound() {
        // A linear drift is correlated over the whole window: no correlation time fits inside.
        let x: Vec<f64> = (0..200).map(|i| i as f64).collect();
        assert!(correlated_mean_error(&x).unwrap().lower_bound);
    }

    #[test]
    fn ar1_windows_from_two_to_a_hundred_correlation_times() {
        // 300 independent windows of an AR(1) series of correlation time 20 elements at each
        // length: the mean estimated error over the windows, against the exact standard error
        // of the mean of that many elements, must lie in [0.8, 1.25] (the goal), and the
        // blocking lower bound must not (it is the reason for this estimator). With 300
        // windows the mean ratio is known to ~3 % at long windows and ~6 % at 2 tau (its
        // scatter between windows is ~0.5-1 of itself there), well inside the band.
        let tau = 20.0;
        let rho = (-1.0f64 / tau).exp();
        let mut rng = ChaCha8Rng::seed_from_u64(2026);
        for windows in [2.0, 3.0, 5.0, 10.0, 30.0, 100.0] {
            let n = (windows * tau) as usize;
            let exact = ar1_mean_variance(n as f64, rho).sqrt();
            let reps = 300;
            let (mut sum, mut bounds) = (0.0, 0);
            for _ in 0..reps {
                let e = correlated_mean_error(&ar1(&mut rng, n, tau)).unwrap();
                sum += e.std_err / exact;
                bounds += e.lower_bound as usize;
            }
            let mean = sum / reps as f64;
            println!("AR(1), window of {windows} tau: mean error / exact {mean:.3}, {bounds} of {reps} lower bounds");
            assert!(
                (0.8..=1.25).contains(&mean),
                "window of {windows} tau: mean estimated error / exact = {mean:.3}"
            );
            if windows >= 10.0 {
                assert!(bounds <= reps / 20, "{windows} tau: {bounds} lower bounds");
            }
        }
    }
}
