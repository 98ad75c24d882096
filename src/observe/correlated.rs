//! Standard error of the mean of a short correlated series: restricted maximum likelihood of
//! an autoregressive-plus-white-noise model, for windows too short for blocking to reach its
//! plateau.
//!
//! Blocking ([`super::blocking`]) is right once its blocks outgrow the correlation time; in a
//! window of a few correlation times they never do, and its value is then a lower bound (on
//! the paper's one-roll scene, 1.6 times too small over 50 time units). Here the series is
//! modelled instead: `x_t = mu + a_t + w_t`, with `a_t` a stationary AR(2) process of variance
//! `(1 - f) s2` and `w_t` white noise of variance `f s2`. The fast fluctuations of a flow field
//! are the white part, the slow wandering of a roll the autoregressive part. AR(2) is the
//! smallest model whose correlation can decay and then turn negative: the circulation of a roll
//! relaxes back after an excursion (on the one-roll scene its autocorrelation falls to -0.1 at
//! 20 time units), and an AR(1) model, which cannot turn negative, then overstates the error of
//! a 50-time-unit mean by 1.3-1.6 times.
//!
//! The AR(2) part is parametrised by its partial autocorrelations: `exp(-1/tau)` at lag one
//! (`tau` is the correlation time of its initial decay, in elements) and `r2` at lag two
//! (`r2 = 0` is AR(1)); every pair with `|r| < 1` is stationary.
//!
//! Fit: for pure white noise, and for each `(tau, r2, f)` on a fixed grid, a two-state Kalman
//! filter gives the exact Gaussian likelihood of the series (run on the series and on a
//! series of ones, so that the unknown mean is profiled by generalised least squares and the
//! restricted likelihood (REML) removes the degree of freedom it uses: a maximum likelihood
//! with the mean estimated from the same short window shrinks the variance, REML does not);
//! `s2` is profiled in closed form. Three nested models compete by Akaike's criterion: white
//! noise, AR(1) plus white noise (two more parameters: `tau`, `f`), AR(2) plus white noise
//! (one more: `r2`); a larger model is chosen only when its log-likelihood is higher by the
//! number of parameters it adds. The error reported is the exact standard error of the
//! *arithmetic* mean of `n` elements under the chosen model:
//!
//! `Var(mean) = s2 [ (1 - f) v_n + f / n ]`, `v_n = (1/n) [1 + 2 sum_{k<n} (1 - k/n) rho_k]`,
//!
//! with `rho_k` the AR(2) part's autocorrelation (`rho_k = phi1 rho_{k-1} + phi2 rho_{k-2}`).
//!
//! A window cannot tell a correlation time longer than itself from a trend: `tau` is searched
//! up to `n` elements, and when the best fit sits at that end the error is flagged
//! `lower_bound` (the true error may be larger still).
//!
//! Verified on synthetic AR(1) series of known `tau`, from windows of 2 tau to 100 tau: the
//! mean of the estimate over many windows is within [0.8, 1.25] of the exact standard error
//! (`tests::ar1_windows_from_two_to_a_hundred_correlation_times`), and on AR(2) series whose
//! correlation turns negative (`tests::ar2_windows_with_a_negative_lobe`).

use serde::{Deserialize, Serialize};

/// Correlation times of the starting grid, log-spaced from [`TAU_MIN`] to the window's length.
const TAU_POINTS: usize = 20;
/// Shortest correlation time searched, in elements (shorter is white noise to the model).
const TAU_MIN: f64 = 0.3;
/// Partial autocorrelations at lag two of the starting grid (0 is the AR(1) model), and the
/// bound of the search.
const LAG_TWO: [f64; 5] = [-0.8, -0.4, 0.0, 0.4, 0.8];
const LAG_TWO_MAX: f64 = 0.9;
/// White-noise fractions `f` of the variance of the starting grid, and the bound of the search.
const WHITE: [f64; 6] = [0.0, 0.2, 0.4, 0.6, 0.8, 0.95];
const WHITE_MAX: f64 = 0.97;
/// Rounds of the pattern search that refines the best grid point, each halving its steps.
const REFINE_ROUNDS: usize = 4;
/// Fewest elements for a fit (with fewer, the likelihood has nothing to choose by).
pub const MIN_ELEMENTS: usize = 8;

/// The model's standard error of a series' mean.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CorrelatedError {
    /// Standard error of the arithmetic mean.
    pub std_err: f64,
    /// The fitted correlation time of the autoregressive part's initial decay (its lag-one
    /// correlation is `exp(-1/tau)`), in elements of the series; 0 for white noise.
    pub tau: f64,
    /// The fitted partial autocorrelation of the autoregressive part at lag two (0: AR(1)).
    pub lag_two: f64,
    /// The fitted fraction of the variance that is white noise.
    pub white: f64,
    /// True when the best fit has the longest correlation time searched (the window's length):
    /// the data cannot bound the correlation time, and `std_err` is a lower bound.
    pub lower_bound: bool,
}

/// The coefficients `(phi1, phi2)` of the AR(2) process with partial autocorrelations `r1`
/// (lag one) and `r2` (lag two).
fn ar2_coefficients(r1: f64, r2: f64) -> (f64, f64) {
    (r1 * (1.0 - r2), r2)
}

/// `n Var(mean of n) / variance` for an AR(2) process of coefficients `(phi1, phi2)`, summed
/// from its autocorrelation (see the module doc).
fn ar2_mean_variance(n: usize, phi1: f64, phi2: f64) -> f64 {
    let nf = n as f64;
    let (mut before, mut last) = (1.0, phi1 / (1.0 - phi2));
    let mut sum = 0.0;
    for k in 1..n {
        sum += (1.0 - k as f64 / nf) * last;
        (before, last) = (last, phi1 * last + phi2 * before);
    }
    (1.0 + 2.0 * sum) / nf
}

/// The restricted log-likelihood (up to a constant) of `x` for the AR(2) coefficients
/// `(phi1, phi2)` and white fraction `f`, and the profiled `s2`.
fn restricted_likelihood(x: &[f64], phi1: f64, phi2: f64, f: f64) -> Option<(f64, f64)> {
    let n = x.len();
    // The AR(2) part's variance, lag-one covariance and innovation variance.
    let g0 = 1.0 - f;
    let rho1 = phi1 / (1.0 - phi2);
    let rho2 = phi1 * rho1 + phi2;
    let innovation = g0 * (1.0 - phi1 * rho1 - phi2 * rho2);
    // State (a_t, a_{t-1}) predicted from the data and from a series of ones, and its common
    // covariance (symmetric: p00, p01, p11; it does not depend on the data).
    let (mut a, mut b) = ((0.0, 0.0), (0.0, 0.0));
    let (mut p00, mut p01, mut p11) = (g0, g0 * rho1, g0);
    let (mut ln_f, mut s11, mut s1x, mut sxx) = (0.0, 0.0, 0.0, 0.0);
    for &xt in x {
        let var = p00 + f;
        if !(var > 0.0) {
            return None;
        }
        let (vx, v1) = (xt - a.0, 1.0 - b.0);
        let (k0, k1) = (p00 / var, p01 / var);
        ln_f += var.ln();
        s11 += v1 * v1 / var;
        s1x += v1 * vx / var;
        sxx += vx * vx / var;
        // Update with the observation, then predict the next state.
        let (u0, u1) = (a.0 + k0 * vx, a.1 + k1 * vx);
        a = (phi1 * u0 + phi2 * u1, u0);
        let (w0, w1) = (b.0 + k0 * v1, b.1 + k1 * v1);
        b = (phi1 * w0 + phi2 * w1, w0);
        let (u00, u01, u11) = (p00 - k0 * p00, p01 - k0 * p01, p11 - k1 * p01);
        p00 = phi1 * phi1 * u00 + 2.0 * phi1 * phi2 * u01 + phi2 * phi2 * u11 + innovation;
        p01 = phi1 * u00 + phi2 * u01;
        p11 = u00;
    }
    let s2 = (sxx - s1x * s1x / s11) / (n - 1) as f64;
    if !(s2 > 0.0 && s2.is_finite()) {
        return None;
    }
    Some((-0.5 * (ln_f + (n - 1) as f64 * s2.ln() + s11.ln()), s2))
}

/// A point of the search: `ln tau`, the lag-two partial autocorrelation and the white fraction.
#[derive(Clone, Copy)]
struct Point {
    ln_tau: f64,
    lag_two: f64,
    white: f64,
}

/// One window's search: the centred, scaled series and the bounds of `ln tau`.
struct Search<'a> {
    x: &'a [f64],
    scale: f64,
    ln_tau: (f64, f64),
}

impl Search<'_> {
    /// The restricted log-likelihood at `p`, and the error of the mean it implies.
    fn evaluate(&self, p: Point) -> Option<(f64, CorrelatedError)> {
        let n = self.x.len();
        let tau = p.ln_tau.exp();
        let (phi1, phi2) = ar2_coefficients((-1.0 / tau).exp(), p.lag_two);
        let (ll, s2) = restricted_likelihood(self.x, phi1, phi2, p.white)?;
        let v_n = ar2_mean_variance(n, phi1, phi2);
        let var = s2 * ((1.0 - p.white) * v_n + p.white / n as f64);
        Some((
            ll,
            CorrelatedError {
                std_err: var.sqrt() * self.scale,
                tau,
                lag_two: p.lag_two,
                white: p.white,
                lower_bound: p.ln_tau >= self.ln_tau.1 - 1e-9,
            },
        ))
    }

    /// The best fit with the lag-two term free (AR(2)) or zero (AR(1)): the best point of a
    /// starting grid, refined by a pattern search (each round tries one step up and down in
    /// every free coordinate, moves to the best, and halves the steps).
    fn best(&self, lag_two_free: bool) -> Option<(f64, CorrelatedError)> {
        let (lo, hi) = self.ln_tau;
        let step = (hi - lo) / (TAU_POINTS - 1) as f64;
        let lag_two: &[f64] = if lag_two_free { &LAG_TWO } else { &[0.0] };
        let mut best: Option<(f64, CorrelatedError, Point)> = None;
        for i in 0..TAU_POINTS {
            for &r2 in lag_two {
                for &f in &WHITE {
                    let p = Point {
                        ln_tau: lo + step * i as f64,
                        lag_two: r2,
                        white: f,
                    };
                    if let Some((ll, e)) = self.evaluate(p) {
                        if best.as_ref().map_or(true, |b| ll > b.0) {
                            best = Some((ll, e, p));
                        }
                    }
                }
            }
        }
        let (mut ll, mut e, mut p) = best?;
        let mut steps = (step / 2.0, 0.2, 0.1);
        for _ in 0..REFINE_ROUNDS {
            let mut trials = Vec::with_capacity(6);
            for sign in [-1.0, 1.0] {
                let mut q = p;
                q.ln_tau = (p.ln_tau + sign * steps.0).clamp(lo, hi);
                trials.push(q);
                let mut q = p;
                q.white = (p.white + sign * steps.2).clamp(0.0, WHITE_MAX);
                trials.push(q);
                if lag_two_free {
                    let mut q = p;
                    q.lag_two = (p.lag_two + sign * steps.1).clamp(-LAG_TWO_MAX, LAG_TWO_MAX);
                    trials.push(q);
                }
            }
            for q in trials {
                if let Some((l, f)) = self.evaluate(q) {
                    if l > ll {
                        (ll, e, p) = (l, f, q);
                    }
                }
            }
            steps = (steps.0 / 2.0, steps.1 / 2.0, steps.2 / 2.0);
        }
        Some((ll, e))
    }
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
    let (ll_white, s2_white) = restricted_likelihood(&x, 0.0, 0.0, 1.0)?;
    let white = CorrelatedError {
        std_err: (s2_white / n as f64).sqrt() * scale,
        tau: 0.0,
        lag_two: 0.0,
        white: 1.0,
        lower_bound: false,
    };
    let search = Search {
        x: &x,
        scale,
        ln_tau: (TAU_MIN.ln(), (n as f64).ln()),
    };
    // Akaike's criterion: the model of the highest log-likelihood less the number of
    // parameters it adds to white noise (AR(1) plus white noise adds `tau` and `f`, AR(2)
    // `r2` besides); a tie keeps the smaller model.
    // NOTE: without the penalty, a small slow component that a white series happens to fit (a
    // few per cent of the variance with `tau` near the window's length) doubled the error at
    // random moments.
    let mut chosen = (ll_white, white);
    for (best, added) in [(search.best(false), 2.0), (search.best(true), 3.0)] {
        if let Some((ll, e)) = best {
            if ll - added > chosen.0 - parameters(&chosen.1) {
                chosen = (ll, e);
            }
        }
    }
    Some(chosen.1)
}

/// Parameters a fit adds to white noise, for Akaike's criterion.
fn parameters(e: &CorrelatedError) -> f64 {
    if e.white >= 1.0 {
        0.0
    } else if e.lag_two == 0.0 {
        2.0
    } else {
        3.0
    }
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

    /// A stationary AR(2) series of unit variance with partial autocorrelations
    /// `exp(-1/tau)` and `r2` (`r2 = 0`: AR(1) of correlation time `tau`).
    fn ar2(rng: &mut ChaCha8Rng, n: usize, tau: f64, r2: f64) -> Vec<f64> {
        let (phi1, phi2) = ar2_coefficients((-1.0 / tau).exp(), r2);
        let rho1 = phi1 / (1.0 - phi2);
        let innovation = (1.0 - phi1 * rho1 - phi2 * (phi1 * rho1 + phi2)).sqrt();
        // The first two from their stationary joint distribution, then the recursion.
        let first = normal(rng);
        let mut x = vec![
            first,
            rho1 * first + (1.0 - rho1 * rho1).sqrt() * normal(rng),
        ];
        while x.len() < n {
            let k = x.len();
            x.push(phi1 * x[k - 1] + phi2 * x[k - 2] + innovation * normal(rng));
        }
        x.truncate(n);
        x
    }

    /// Autocorrelation of the AR(2) process to lag `n - 1`.
    fn acf(n: usize, phi1: f64, phi2: f64) -> Vec<f64> {
        let mut r = vec![1.0, phi1 / (1.0 - phi2)];
        while r.len() < n {
            let k = r.len();
            r.push(phi1 * r[k - 1] + phi2 * r[k - 2]);
        }
        r.truncate(n);
        r
    }

    #[test]
    fn the_mean_variance_is_the_closed_form_and_the_direct_sum() {
        // AR(1): n Var(mean) = [(1 + rho)/(1 - rho) - 2 rho (1 - rho^n) / (n (1 - rho)^2)].
        for (n, rho) in [(1usize, 0.5f64), (7, 0.3), (50, 0.95), (400, 0.999)] {
            let one = 1.0 - rho;
            let closed =
                (1.0 + rho) / one - 2.0 * rho * (1.0 - rho.powi(n as i32)) / (n as f64 * one * one);
            let sum = ar2_mean_variance(n, rho, 0.0) * n as f64;
            assert!(
                (sum - closed).abs() < 1e-9 * closed,
                "{n} {rho}: {sum} {closed}"
            );
        }
        assert_eq!(ar2_mean_variance(10, 0.0, 0.0), 0.1);
        // AR(2): the double sum of the autocorrelation matrix, element by element.
        let (phi1, phi2) = ar2_coefficients(0.9, -0.5);
        let n = 30;
        let r = acf(n, phi1, phi2);
        let direct: f64 = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|(i, j)| r[i.abs_diff(j)])
            .sum::<f64>()
            / (n * n) as f64;
        let v = ar2_mean_variance(n, phi1, phi2);
        assert!((v - direct).abs() < 1e-12, "{v} {direct}");
    }

    #[test]
    fn the_filter_is_the_dense_restricted_likelihood() {
        // For a short series, the Kalman filter's restricted log-likelihood and profiled
        // variance against the same computed from the dense covariance V = (1 - f) R + f I by
        // Cholesky: ln det V + (n - 1) ln s2 + ln(1' V^-1 1), with
        // s2 = [x'V^-1 x - (1'V^-1 x)^2 / 1'V^-1 1] / (n - 1). Equal to rounding.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = 12;
        let x = ar2(&mut rng, n, 3.0, -0.4);
        for (r1, r2, f) in [(0.8, -0.4, 0.3), (0.95, 0.5, 0.0), (0.5, 0.0, 0.7)] {
            let (phi1, phi2) = ar2_coefficients(r1, r2);
            let r = acf(n, phi1, phi2);
            let mut v: Vec<Vec<f64>> = (0..n)
                .map(|i| {
                    (0..n)
                        .map(|j| (1.0 - f) * r[i.abs_diff(j)] + if i == j { f } else { 0.0 })
                        .collect()
                })
                .collect();
            // In-place Cholesky, V = L L'.
            for j in 0..n {
                for k in 0..j {
                    let l = v[j][k];
                    for i in j..n {
                        v[i][j] -= v[i][k] * l;
                    }
                }
                let d = v[j][j].sqrt();
                for i in j..n {
                    v[i][j] /= d;
                }
            }
            let solve = |b: &[f64]| -> Vec<f64> {
                let mut y = b.to_vec();
                for i in 0..n {
                    for k in 0..i {
                        y[i] -= v[i][k] * y[k];
                    }
                    y[i] /= v[i][i];
                }
                y
            };
            let (lx, l1) = (solve(&x), solve(&vec![1.0; n]));
            let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
            let ln_det: f64 = (0..n).map(|i| 2.0 * v[i][i].ln()).sum();
            let s2 = (dot(&lx, &lx) - dot(&l1, &lx).powi(2) / dot(&l1, &l1)) / (n - 1) as f64;
            let ll = -0.5 * (ln_det + (n - 1) as f64 * s2.ln() + dot(&l1, &l1).ln());
            let (ll_k, s2_k) = restricted_likelihood(&x, phi1, phi2, f).unwrap();
            assert!((ll_k - ll).abs() < 1e-10, "{r1} {r2} {f}: {ll_k} {ll}");
            assert!(
                (s2_k / s2 - 1.0).abs() < 1e-12,
                "{r1} {r2} {f}: {s2_k} {s2}"
            );
        }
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

    /// Over `reps` independent windows of `n` elements of the AR(2) series `(tau, r2)`: the
    /// mean estimated error against the exact standard error, and how many were lower bounds.
    fn mean_ratio(rng: &mut ChaCha8Rng, n: usize, tau: f64, r2: f64, reps: usize) -> (f64, usize) {
        let (phi1, phi2) = ar2_coefficients((-1.0 / tau).exp(), r2);
        let exact = ar2_mean_variance(n, phi1, phi2).sqrt();
        let (mut sum, mut bounds) = (0.0, 0);
        for _ in 0..reps {
            let e = correlated_mean_error(&ar2(rng, n, tau, r2)).unwrap();
            sum += e.std_err / exact;
            bounds += e.lower_bound as usize;
        }
        (sum / reps as f64, bounds)
    }

    #[test]
    fn ar1_windows_from_two_to_a_hundred_correlation_times() {
        // 300 independent windows of an AR(1) series at each length (correlation time 20
        // elements up to windows of 10 tau, 5 beyond, so that no window exceeds 500 elements):
        // the mean estimated error over the windows, against the exact standard error of the
        // mean of that many elements, must lie in [0.8, 1.25] (the goal). With 300 windows the
        // mean ratio is known to ~3 % at long windows and ~6 % at 2 tau (its scatter between
        // windows is ~0.5-1 of itself there), well inside the band.
        let mut rng = ChaCha8Rng::seed_from_u64(2026);
        for windows in [2.0, 3.0, 5.0, 10.0, 30.0, 100.0] {
            let tau = if windows > 10.0 { 5.0 } else { 20.0 };
            let reps = 300;
            let (mean, bounds) = mean_ratio(&mut rng, (windows * tau) as usize, tau, 0.0, reps);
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

    #[test]
    fn ar2_windows_with_a_negative_lobe() {
        // A correlation that decays and turns negative (lag-one 0.9, lag-two partial -0.5: the
        // autocorrelation is 0.9, 0.72, 0.52, ... and below zero from lag 8, so that
        // 1 + 2 sum rho_k = 6.3 elements against AR(1)'s 19 for the same lag-one value): 300
        // windows each of 30 to 300 elements; the mean estimate within [0.8, 1.25] of the
        // exact error.
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        let tau = -1.0 / 0.9f64.ln();
        for n in [30, 100, 300] {
            let (mean, _) = mean_ratio(&mut rng, n, tau, -0.5, 300);
            println!("AR(2) with a negative lobe, {n} elements: mean error / exact {mean:.3}");
            assert!((0.8..=1.25).contains(&mean), "{n} elements: {mean:.3}");
        }
    }
}
