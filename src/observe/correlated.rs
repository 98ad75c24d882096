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
//! The AR(2) part is parametrised by its partial autocorrelations: `exp(-1/decay)` at lag one
//! (`decay` is the correlation time of its initial decay, in elements) and `r2` at lag two
//! (`r2 = 0` is AR(1)); every pair with `|r| < 1` is stationary. The correlation time reported
//! is Sokal's integrated autocorrelation time of the fitted model, `tau_int = 1/2 +
//! sum_{k>=1} rho_k` (white part included; `Var(mean) ~ 2 tau_int s2 / n` for long windows, and
//! `tau_int = decay` nearly for a slow AR(1)); windows are counted in it.
//!
//! Fit: for pure white noise, and for each `(decay, r2, f)` on a fixed grid, a two-state Kalman
//! filter gives the exact Gaussian likelihood of the series (run on the series and on a
//! series of ones, so that the unknown mean is profiled by generalised least squares and the
//! restricted likelihood (REML) removes the degree of freedom it uses: a maximum likelihood
//! with the mean estimated from the same short window shrinks the variance, REML does not);
//! `s2` is profiled in closed form. Three nested models compete by Akaike's criterion: white
//! noise, AR(1) plus white noise (two more parameters: `decay`, `f`), AR(2) plus white noise
//! (one more: `r2`); a larger model is chosen only when its log-likelihood is higher by the
//! number of parameters it adds. The best fit's standard error of the *arithmetic* mean of `n`
//! elements is exact under the chosen model:
//!
//! `Var(mean) = s2 [ (1 - f) v_n + f / n ]`, `v_n = (1/n) [1 + 2 sum_{k<n} (1 - k/n) rho_k]`,
//!
//! with `rho_k` the AR(2) part's autocorrelation (`rho_k = phi1 rho_{k-1} + phi2 rho_{k-2}`).
//!
//! The interval. That error is a plug-in: it ignores the uncertainty of the fitted parameters,
//! and a short window fits too short a correlation. The error reported (`std_err`) is the best
//! fit's times `t / 2`, `t` Student's two-sided quantile at the normal's 2-sigma level (0.9545)
//! with `nu = n_eff - 1` degrees of freedom, `n_eff = s2 / Var(mean)` the fit's effective number
//! of independent elements (clamped to [1, n - 1]): +-2 `std_err` is the t-interval of a mean of
//! `n_eff` independent values, and `std_err` stays a standard error in the sense that +-2 of it
//! is the interval. Its coverage on synthetic AR(1)-plus-white and AR(2) series (1000 windows per
//! case; docs/VALIDATION.md, section 10) is 0.92-0.94 at 50 integrated times but 0.87-0.91 at
//! 10, 0.77-0.86 at 5 and 0.58-0.68 at 2: below the goal (0.90 from 5 on, 0.85 at 2-5) in short
//! windows, because there the fitted correlation is often far too short for any factor of the
//! fit's own to repair. An interval over the model's parameters (a quantile of the restricted
//! likelihood's posterior over the grid) meets the goal and was not adopted: it is 1.4-1.7
//! times too wide at 20 integrated times (`tests::explore_posterior_quantile`, docs/VALIDATION.md).
//!
//! A window cannot tell a correlation time longer than itself from a trend: `decay` is searched
//! up to `n` elements. The error is flagged `lower_bound` when the best fit sits at that end, or
//! when the window is shorter than [`SHORTEST_WINDOW`] (2) fitted integrated times; the
//! classifier then decides nothing on Phi's error (`observe::classify`). As the fitted time is
//! itself short in a short window, about half the windows of one true integrated time are
//! flagged, and 16 % of those of two.
//!
//! Verified on synthetic series of known correlation: the coverage above
//! (`tests::intervals_cover_the_mean_of_ar1_plus_white_noise`,
//! `tests::intervals_cover_the_mean_of_ar2_with_a_negative_lobe`), and the best fit's error
//! (without the t factor), whose mean over many windows is within [0.8, 1.25] of the exact
//! standard error from windows of 2 to 100 correlation times of an AR(1) series
//! (`tests::ar1_windows_from_two_to_a_hundred_correlation_times`) and on AR(2) series whose
//! correlation turns negative (`tests::ar2_windows_with_a_negative_lobe`).

use serde::{Deserialize, Serialize};

/// Decay times of the starting grid, log-spaced from [`TAU_MIN`] to the window's length.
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

/// Windows shorter than this many integrated correlation times are flagged `lower_bound`.
pub const SHORTEST_WINDOW: f64 = 2.0;

/// The model's standard error of a series' mean.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CorrelatedError {
    /// Standard error of the arithmetic mean: the best fit's times the t factor of its
    /// effective number of elements, so that +-2 `std_err` is the t-interval whose coverage is
    /// tested (module doc).
    pub std_err: f64,
    /// Sokal's integrated autocorrelation time of the fitted model, `1/2 + sum_{k>=1} rho_k`
    /// (white part included), in elements of the series: `Var(mean) ~ 2 tau_int s2 / n` for
    /// long windows; 1/2 for white noise.
    pub tau_int: f64,
    /// The fitted correlation time of the autoregressive part's initial decay (its lag-one
    /// partial autocorrelation is `exp(-1/decay)`), in elements; 0 for white noise.
    pub decay: f64,
    /// The fitted partial autocorrelation of the autoregressive part at lag two (0: AR(1)).
    pub lag_two: f64,
    /// The fitted fraction of the variance that is white noise.
    pub white: f64,
    /// The best fit's standard error of the mean (the plug-in value, no t factor).
    pub std_err_fit: f64,
    /// The effective number of independent elements of the best fit.
    pub elements: f64,
    /// True when the data cannot bound the correlation: the best fit has the longest decay
    /// searched (the window's length), or the window is shorter than [`SHORTEST_WINDOW`]
    /// integrated correlation times. `std_err` is then likely too small.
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

/// The fit at one point: its restricted log-likelihood and the variance of the mean it implies
/// (of the centred, scaled series).
#[derive(Clone, Copy)]
struct Fit {
    ll: f64,
    var: f64,
    /// The profiled variance of the (scaled) series.
    s2: f64,
    point: Point,
}

/// One window's search: the centred, scaled series and the bounds of `ln tau`.
struct Search<'a> {
    x: &'a [f64],
    ln_tau: (f64, f64),
}

/// One model's best fit.
struct ModelFit {
    best: Fit,
}

impl Search<'_> {
    /// The fit at `p`.
    fn evaluate(&self, p: Point) -> Option<Fit> {
        let n = self.x.len();
        let (phi1, phi2) = ar2_coefficients((-1.0 / p.ln_tau.exp()).exp(), p.lag_two);
        let (ll, s2) = restricted_likelihood(self.x, phi1, phi2, p.white)?;
        let v_n = ar2_mean_variance(n, phi1, phi2);
        let var = s2 * ((1.0 - p.white) * v_n + p.white / n as f64);
        Some(Fit {
            ll,
            var,
            s2,
            point: p,
        })
    }

    /// The best fit with the lag-two term free (AR(2)) or zero (AR(1)): the best point of a
    /// starting grid, refined by a pattern search (each round tries one step up and down in
    /// every free coordinate, moves to the best, and halves the steps).
    fn best(&self, lag_two_free: bool) -> Option<ModelFit> {
        let (lo, hi) = self.ln_tau;
        let step = (hi - lo) / (TAU_POINTS - 1) as f64;
        let lag_two: &[f64] = if lag_two_free { &LAG_TWO } else { &[0.0] };
        let mut grid = Vec::with_capacity(TAU_POINTS * lag_two.len() * WHITE.len());
        for i in 0..TAU_POINTS {
            for &r2 in lag_two {
                for &f in &WHITE {
                    let p = Point {
                        ln_tau: lo + step * i as f64,
                        lag_two: r2,
                        white: f,
                    };
                    grid.extend(self.evaluate(p));
                }
            }
        }
        let mut best = *grid.iter().max_by(|a, b| a.ll.total_cmp(&b.ll))?;
        let mut steps = (step / 2.0, 0.2, 0.1);
        for _ in 0..REFINE_ROUNDS {
            let p = best.point;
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
                if let Some(f) = self.evaluate(q) {
                    if f.ll > best.ll {
                        best = f;
                    }
                }
            }
            steps = (steps.0 / 2.0, steps.1 / 2.0, steps.2 / 2.0);
        }
        Some(ModelFit { best })
    }
}

/// Sokal's integrated autocorrelation time `1/2 + sum_{k>=1} rho_k` of the series (white part
/// included), in elements, for the AR(2) coefficients `(phi1, phi2)` and white fraction `f`:
/// the autoregressive part's `1 + 2 sum rho_k` is its spectrum at zero over its variance,
/// `(1 + phi2) ((1 - phi2)^2 - phi1^2) / ((1 - phi2) (1 - phi1 - phi2)^2)`, and the white part
/// scales its correlations by `1 - f`.
fn integrated_time(phi1: f64, phi2: f64, f: f64) -> f64 {
    let ar = (1.0 + phi2) * ((1.0 - phi2).powi(2) - phi1 * phi1)
        / ((1.0 - phi2) * (1.0 - phi1 - phi2).powi(2));
    0.5 * (f + (1.0 - f) * ar)
}

/// The two-sided quantile of Student's t with `nu` (>= 1) degrees of freedom that holds the
/// probability `level`: with `x = sqrt(nu) tan(theta)` the density is proportional to
/// `cos(theta)^(nu - 1)` on [0, pi/2), integrated here by the trapezoidal rule on 4096
/// intervals (bounded for `nu >= 1`: exact for `nu = 1`, the Cauchy case). `nu` above 1000
/// is taken as 1000, within 0.1 % of the normal quantile (the unit test).
pub fn student_t_two_sided(nu: f64, level: f64) -> f64 {
    const STEPS: usize = 4096;
    let nu = nu.clamp(1.0, 1000.0);
    let h = std::f64::consts::FRAC_PI_2 / STEPS as f64;
    let density = |k: usize| (k as f64 * h).cos().max(0.0).powf(nu - 1.0);
    let mut cumulative = Vec::with_capacity(STEPS + 1);
    cumulative.push(0.0);
    for k in 1..=STEPS {
        let last = cumulative[k - 1];
        cumulative.push(last + 0.5 * h * (density(k - 1) + density(k)));
    }
    let target = level * cumulative[STEPS];
    let k = cumulative.partition_point(|&c| c < target).clamp(1, STEPS);
    let (c0, c1) = (cumulative[k - 1], cumulative[k]);
    let theta = h * ((k - 1) as f64 + (target - c0) / (c1 - c0));
    nu.sqrt() * theta.tan()
}

/// The effective number of independent elements of a fit: the series' variance over the
/// variance of its mean (`n` for white noise, fewer the longer the correlation).
fn fit_elements(fit: &Fit, n: f64) -> f64 {
    (fit.s2 / fit.var).min(n)
}

/// The probability that a normal deviate lies within 2 standard deviations, erf(sqrt(2)).
pub const TWO_SIGMA: f64 = 0.954_499_736_103_641_6;

/// `series` centred and scaled to unit variance, so that the likelihood's sums are of order
/// one, with the scale (the standard deviation); None for a constant series.
fn standardised(series: &[f64]) -> Option<(f64, Vec<f64>)> {
    let n = series.len() as f64;
    let mean = series.iter().sum::<f64>() / n;
    let scale = (series.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt();
    if !(scale > 0.0) {
        return None;
    }
    Some((scale, series.iter().map(|v| (v - mean) / scale).collect()))
}

/// The model's standard error of the mean of `series`; None for fewer than [`MIN_ELEMENTS`]
/// elements, non-finite values or a constant series.
pub fn correlated_mean_error(series: &[f64]) -> Option<CorrelatedError> {
    let n = series.len();
    if n < MIN_ELEMENTS || !series.iter().all(|v| v.is_finite()) {
        return None;
    }
    let nf = n as f64;
    let (scale, x) = standardised(series)?;
    let (ll_white, s2_white) = restricted_likelihood(&x, 0.0, 0.0, 1.0)?;
    let search = Search {
        x: &x,
        ln_tau: (TAU_MIN.ln(), nf.ln()),
    };
    // Akaike's criterion: the model of the highest log-likelihood less the number of
    // parameters it adds to white noise (AR(1) plus white noise adds `tau` and `f`, AR(2)
    // `r2` besides); a tie keeps the smaller model.
    // NOTE: without the penalty, a small slow component that a white series happens to fit (a
    // few per cent of the variance with `tau` near the window's length) doubled the error at
    // random moments.
    let mut chosen: Option<ModelFit> = None;
    let mut score = ll_white;
    for (fit, added) in [(search.best(false), 2.0), (search.best(true), 3.0)] {
        if let Some(m) = fit {
            if m.best.ll - added > score {
                score = m.best.ll - added;
                chosen = Some(m);
            }
        }
    }
    let Some(m) = chosen else {
        let fit = (s2_white / nf).sqrt() * scale;
        return Some(CorrelatedError {
            std_err: fit * student_t_two_sided(nf - 1.0, TWO_SIGMA) / 2.0,
            std_err_fit: fit,
            elements: nf,
            tau_int: 0.5,
            decay: 0.0,
            lag_two: 0.0,
            white: 1.0,
            lower_bound: false,
        });
    };
    let p = m.best.point;
    let decay = p.ln_tau.exp();
    let (phi1, phi2) = ar2_coefficients((-1.0 / decay).exp(), p.lag_two);
    let tau_int = integrated_time(phi1, phi2, p.white);
    let elements = fit_elements(&m.best, nf);
    let dof = (elements - 1.0).clamp(1.0, nf - 1.0);
    let factor = student_t_two_sided(dof, TWO_SIGMA) / 2.0;
    Some(CorrelatedError {
        std_err: m.best.var.sqrt() * factor * scale,
        std_err_fit: m.best.var.sqrt() * scale,
        elements,
        tau_int,
        decay,
        lag_two: p.lag_two,
        white: p.white,
        lower_bound: p.ln_tau >= search.ln_tau.1 - 1e-9 || nf < SHORTEST_WINDOW * tau_int,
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
        let mut x = [0.0, 1.0].repeat(10);
        x[3] = f64::NAN;
        assert!(correlated_mean_error(&x).is_none());
    }

    #[test]
    fn a_trend_is_flagged_as_a_lower_bound() {
        // A linear drift is correlated over the whole window: no correlation time fits inside.
        let x: Vec<f64> = (0..200).map(|i| i as f64).collect();
        assert!(correlated_mean_error(&x).unwrap().lower_bound);
    }

    /// A stationary AR(2)-plus-white series of unit variance: `sqrt(1 - f)` times [`ar2`] plus
    /// `sqrt(f)` times independent deviates.
    fn ar2_white(rng: &mut ChaCha8Rng, n: usize, tau: f64, r2: f64, f: f64) -> Vec<f64> {
        let a = ar2(rng, n, tau, r2);
        a.into_iter()
            .map(|v| (1.0 - f).sqrt() * v + f.sqrt() * normal(rng))
            .collect()
    }

    /// What `reps` independent windows of one truth gave.
    #[derive(Debug)]
    struct Coverage {
        /// Elements per window.
        n: usize,
        /// Fraction of the windows whose mean is within 2 printed errors of the truth (0).
        all: f64,
        /// The same over the windows not flagged `lower_bound`, and how many those are.
        unflagged: f64,
        unflagged_count: usize,
        /// Mean printed error over the exact standard error.
        mean_ratio: f64,
    }

    /// Windows of `windows` integrated correlation times of the AR(2)-plus-white truth
    /// `(tau, r2, f)`.
    fn coverage(
        rng: &mut ChaCha8Rng,
        windows: f64,
        (tau, r2, f): (f64, f64, f64),
        reps: usize,
    ) -> Coverage {
        let (phi1, phi2) = ar2_coefficients((-1.0 / tau).exp(), r2);
        let n = (windows * integrated_time(phi1, phi2, f)).round() as usize;
        if n < MIN_ELEMENTS {
            return Coverage {
                n,
                all: f64::NAN,
                unflagged: f64::NAN,
                unflagged_count: 0,
                mean_ratio: f64::NAN,
            };
        }
        let exact = ((1.0 - f) * ar2_mean_variance(n, phi1, phi2) + f / n as f64).sqrt();
        let (mut all, mut unflagged, mut count, mut ratio) = (0, 0, 0, 0.0);
        for _ in 0..reps {
            let x = ar2_white(rng, n, tau, r2, f);
            let mean = x.iter().sum::<f64>() / n as f64;
            let e = correlated_mean_error(&x).unwrap();
            let inside = mean.abs() <= 2.0 * e.std_err;
            all += inside as usize;
            if !e.lower_bound {
                count += 1;
                unflagged += inside as usize;
            }
            ratio += e.std_err / exact;
        }
        let r = reps as f64;
        Coverage {
            n,
            all: all as f64 / r,
            unflagged: unflagged as f64 / count.max(1) as f64,
            unflagged_count: count,
            mean_ratio: ratio / r,
        }
    }

    #[test]
    #[ignore = "prints the coverage of every truth and window length, ~1 min"]
    fn explore_coverage() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let truths = [
            ("ar1+white", AR1_WHITE),
            ("ar1+white fast", AR1_WHITE_FAST),
            ("ar2", ar2_lobe()),
            ("ar2 fast", ar2_lobe_fast()),
            ("ar1", (20.0, 0.0, 0.0)),
        ];
        for (name, truth) in truths {
            for w in [1.0, 2.0, 3.0, 5.0, 10.0, 50.0] {
                if name.ends_with("fast") && w < 10.0 || !name.ends_with("fast") && w > 10.0 {
                    continue;
                }
                let t = std::time::Instant::now();
                let c = coverage(&mut rng, w, truth, 1000);
                println!("{name} W={w}: {c:?} {:?}", t.elapsed());
            }
        }
    }

    /// The truths of the coverage tests, as `(tau, r2, f)`: AR(1) plus 30 % white noise
    /// (integrated time 7.2 elements), and an AR(2) whose correlation turns negative (lag-one
    /// partial 0.99, lag-two -0.85: 0.99, 0.97, 0.92, ..., below zero from lag 11 to a least
    /// -0.11 near lag 16; integrated time 8.1 elements). For windows of 50 integrated times, a
    /// faster process of each kind (2.3 and 3.2 elements) keeps the windows short.
    const AR1_WHITE: (f64, f64, f64) = (10.0, 0.0, 0.3);
    const AR1_WHITE_FAST: (f64, f64, f64) = (3.0, 0.0, 0.3);
    fn ar2_lobe() -> (f64, f64, f64) {
        (-1.0 / 0.94f64.ln(), -0.6, 0.0)
    }
    fn ar2_lobe_fast() -> (f64, f64, f64) {
        (-1.0 / 0.9f64.ln(), -0.5, 0.0)
    }

    /// Asserts the coverage of +-2 printed errors over 1000 windows of each length, against
    /// floors set 3-4 binomial standard errors (~1.5 % each at 1000 windows) below what the
    /// t-interval measured (docs/VALIDATION.md, section 10): 0.52 at 2 integrated times, 0.72
    /// at 5, 0.80 at 10 (the unflagged windows 0.77, at least 850 of them) and 0.90 at 50, and
    /// at most 0.99 at 50 (an interval that is merely wide does not pass). The goal, 0.90 from 5
    /// integrated times on and 0.85 at 2-5, is met only at 50: short windows undercover (their
    /// fitted correlation is too short), and these floors hold what the t factor gains.
    fn assert_coverage(rng: &mut ChaCha8Rng, slow: (f64, f64, f64), fast: (f64, f64, f64)) {
        for (windows, least) in [(2.0, 0.52), (5.0, 0.72), (10.0, 0.80), (50.0, 0.90)] {
            let truth = if windows > 10.0 { fast } else { slow };
            let c = coverage(rng, windows, truth, 1000);
            println!(
                "{truth:?}, windows of {windows} integrated times ({} elements): coverage {:.3}, \
                 unflagged {:.3} of {}, mean printed error / exact {:.2}",
                c.n, c.all, c.unflagged, c.unflagged_count, c.mean_ratio
            );
            assert!(c.all >= least, "{windows}: {c:?}");
            if windows >= 10.0 {
                assert!(
                    c.unflagged >= least - 0.03 && c.unflagged_count >= 850,
                    "{windows}: {c:?}"
                );
            }
            if windows >= 50.0 {
                assert!(c.all <= 0.99, "{windows}: {c:?}");
            }
        }
    }

    #[test]
    fn intervals_cover_the_mean_of_ar1_plus_white_noise() {
        assert_coverage(
            &mut ChaCha8Rng::seed_from_u64(31),
            AR1_WHITE,
            AR1_WHITE_FAST,
        );
    }

    #[test]
    fn intervals_cover_the_mean_of_ar2_with_a_negative_lobe() {
        assert_coverage(
            &mut ChaCha8Rng::seed_from_u64(32),
            ar2_lobe(),
            ar2_lobe_fast(),
        );
    }

    #[test]
    fn windows_shorter_than_two_integrated_times_are_flagged() {
        // The flag reads the fitted integrated time, which a short window underestimates: at
        // one integrated time most windows are flagged, at 50 almost none.
        let mut rng = ChaCha8Rng::seed_from_u64(33);
        let (tau, r2, f) = (20.0, 0.0, 0.0);
        let flagged = |rng: &mut ChaCha8Rng, n: usize| {
            (0..300)
                .filter(|_| {
                    correlated_mean_error(&ar2_white(rng, n, tau, r2, f))
                        .unwrap()
                        .lower_bound
                })
                .count()
        };
        let short = flagged(&mut rng, 20);
        let long = flagged(&mut rng, 1000);
        println!("flagged: {short} of 300 windows of 1 integrated time, {long} of 50");
        assert!(short >= 100, "{short}");
        assert!(long <= 6, "{long}");
    }

    #[test]
    fn student_t_quantiles_are_the_tables() {
        // t_{0.975}(nu) from the tables (two-sided 0.95), and the normal limit.
        for (nu, t) in [
            (1.0, 12.706_205),
            (2.0, 4.302_653),
            (5.0, 2.570_582),
            (10.0, 2.228_139),
            (30.0, 2.042_272),
        ] {
            let q = student_t_two_sided(nu, 0.95);
            assert!((q / t - 1.0).abs() < 2e-4, "{nu}: {q} {t}");
        }
        assert!((student_t_two_sided(1e5, TWO_SIGMA) - 2.0).abs() < 3e-3);
    }

    #[test]
    fn the_integrated_time_is_the_sum_of_the_autocorrelation() {
        // Sokal's convention, 1/2 + sum_{k>=1} rho_k, against the direct sum; AR(1) of lag-one
        // correlation rho has (1 + rho) / (2 (1 - rho)); white noise 1/2.
        for (r1, r2, f) in [
            (0.9, 0.0, 0.0),
            (0.99, -0.85, 0.0),
            (0.9, -0.5, 0.3),
            (0.5, 0.6, 0.5),
        ] {
            let (phi1, phi2) = ar2_coefficients(r1, r2);
            let direct = 0.5 + (1.0 - f) * acf(20000, phi1, phi2)[1..].iter().sum::<f64>();
            let t = integrated_time(phi1, phi2, f);
            assert!(
                (t - direct).abs() < 1e-9 * direct,
                "{r1} {r2} {f}: {t} {direct}"
            );
        }
        assert!((integrated_time(0.9, 0.0, 0.0) - 9.5).abs() < 1e-12);
        assert_eq!(integrated_time(0.0, 0.0, 1.0), 0.5);
    }

    /// Over `reps` independent windows of `n` elements of the AR(2) series `(tau, r2)`: the
    /// mean estimated error against the exact standard error, and how many were lower bounds.
    fn mean_ratio(rng: &mut ChaCha8Rng, n: usize, tau: f64, r2: f64, reps: usize) -> (f64, usize) {
        let (phi1, phi2) = ar2_coefficients((-1.0 / tau).exp(), r2);
        let exact = ar2_mean_variance(n, phi1, phi2).sqrt();
        let (mut sum, mut bounds) = (0.0, 0);
        for _ in 0..reps {
            let e = correlated_mean_error(&ar2(rng, n, tau, r2)).unwrap();
            sum += e.std_err_fit / exact;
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

    #[test]
    fn the_restricted_likelihood_falls_slowly_toward_long_decays() {
        // Why an interval over the model's parameters comes out wide (docs/VALIDATION.md,
        // section 10): ten times the true decay costs little likelihood and multiplies the
        // error, a tenth of it costs much.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let x = ar2_white(&mut rng, 200, 20.0, 0.0, 0.0);
        let search = Search {
            x: &x,
            ln_tau: (TAU_MIN.ln(), 200f64.ln()),
        };
        let at = |decay: f64| {
            let p = Point {
                ln_tau: decay.ln(),
                lag_two: 0.0,
                white: 0.0,
            };
            search.evaluate(p).unwrap()
        };
        let (short, truth, long) = (at(2.0), at(20.0), at(200.0));
        println!(
            "log-likelihood below the truth's and error over the truth's: decay 2: {:.1}, {:.2}; \
             decay 200: {:.1}, {:.2}",
            truth.ll - short.ll,
            (short.var / truth.var).sqrt(),
            truth.ll - long.ll,
            (long.var / truth.var).sqrt()
        );
        assert!(truth.ll - long.ll < 4.0 && long.var > 16.0 * truth.var);
        assert!(truth.ll - short.ll > 20.0);
    }

    /// The decay (in elements) of the AR(2)-plus-white truth `(r2, f)` whose integrated time
    /// is `tau_int`, by bisection in `ln decay`.
    fn decay_for(tau_int: f64, r2: f64, f: f64) -> f64 {
        let (mut lo, mut hi) = (0.05f64.ln(), 1e5f64.ln());
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            let (phi1, phi2) = ar2_coefficients((-1.0 / mid.exp()).exp(), r2);
            if integrated_time(phi1, phi2, f) < tau_int {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo.exp()
    }

    /// An interval explored and not adopted (docs/VALIDATION.md, section 10): the restricted
    /// likelihood on a grid of 30 decays (log-spaced from [`TAU_MIN`] to 8 `n`), 9 lag-two
    /// partials (-0.8 to 0.8) and 10 white fractions (0 to 0.9), flat in each, over the models
    /// whose integrated time is at most `n / 2` (shorter windows are flagged anyway); the
    /// variance of the mean at the posterior's quantile `q`, with the t factor of its effective
    /// elements.
    fn posterior_quantile_error(series: &[f64], q: f64) -> f64 {
        let nf = series.len() as f64;
        let (scale, x) = standardised(series).unwrap();
        let search = Search {
            x: &x,
            ln_tau: (TAU_MIN.ln(), (8.0 * nf).ln()),
        };
        let (lo, hi) = search.ln_tau;
        let mut fits = Vec::new();
        for i in 0..30 {
            for r2 in (-4..=4).map(|k| k as f64 * 0.2) {
                for white in (0..10).map(|k| k as f64 * 0.1) {
                    let p = Point {
                        ln_tau: lo + (hi - lo) * i as f64 / 29.0,
                        lag_two: r2,
                        white,
                    };
                    let (phi1, phi2) = ar2_coefficients((-1.0 / p.ln_tau.exp()).exp(), r2);
                    if integrated_time(phi1, phi2, white) <= nf / 2.0 {
                        fits.extend(search.evaluate(p));
                    }
                }
            }
        }
        let top = fits.iter().map(|f| f.ll).fold(f64::NEG_INFINITY, f64::max);
        fits.sort_by(|a, b| a.var.total_cmp(&b.var));
        let weights: Vec<f64> = fits.iter().map(|f| (f.ll - top).exp()).collect();
        let total: f64 = weights.iter().sum();
        let mut below = 0.0;
        let at = fits
            .iter()
            .zip(&weights)
            .find(|(_, w)| {
                below += *w / total;
                below >= q
            })
            .map_or(fits[fits.len() - 1], |(f, _)| *f);
        let dof = ((at.s2 / at.var).min(nf) - 1.0).clamp(1.0, nf - 1.0);
        at.var.sqrt() * scale * student_t_two_sided(dof, TWO_SIGMA) / 2.0
    }

    #[test]
    #[ignore = "prints the coverage of the posterior-quantile intervals beside the t-interval, ~5 min"]
    fn explore_posterior_quantile() {
        // Windows of 128 and 256 elements, as Phi's per-block series has (128-256 blocks), and
        // 2-100 integrated times: each truth's decay is set from the window.
        let mut rng = ChaCha8Rng::seed_from_u64(34);
        let reps = 400;
        for n in [128usize, 256] {
            for (name, r2, f) in [
                ("AR(1) + 30 % white", 0.0, 0.3),
                ("AR(2), lag two -0.6", -0.6, 0.0),
                ("AR(2), lag two -0.3, + 20 % white", -0.3, 0.2),
            ] {
                for windows in [2.0, 5.0, 20.0, 100.0] {
                    let tau = decay_for(n as f64 / windows, r2, f);
                    let (phi1, phi2) = ar2_coefficients((-1.0 / tau).exp(), r2);
                    let exact =
                        ((1.0 - f) * ar2_mean_variance(n, phi1, phi2) + f / n as f64).sqrt();
                    let mut inside = [0usize; 4];
                    let mut ratios: Vec<Vec<f64>> =
                        (0..4).map(|_| Vec::with_capacity(reps)).collect();
                    for _ in 0..reps {
                        let x = ar2_white(&mut rng, n, tau, r2, f);
                        let mean = x.iter().sum::<f64>() / n as f64;
                        let fit = correlated_mean_error(&x).unwrap();
                        let q7 = posterior_quantile_error(&x, 0.7);
                        // The wider of the two only where the fit's own window is short.
                        let short = fit.tau_int > n as f64 / 20.0;
                        let errors = [
                            fit.std_err,
                            posterior_quantile_error(&x, 0.6),
                            q7,
                            if short {
                                fit.std_err.max(q7)
                            } else {
                                fit.std_err
                            },
                        ];
                        for (k, e) in errors.iter().enumerate() {
                            inside[k] += (mean.abs() <= 2.0 * e) as usize;
                            ratios[k].push(e / exact);
                        }
                    }
                    let mut line = format!("n = {n}, {name}, {windows} integrated times:");
                    let labels = ["t", "q = 0.6", "q = 0.7", "q = 0.7 where tau_int > n / 20"];
                    for (k, label) in labels.iter().enumerate() {
                        ratios[k].sort_by(f64::total_cmp);
                        line += &format!(
                            " {label} {:.3} (median error / exact {:.2})",
                            inside[k] as f64 / reps as f64,
                            ratios[k][reps / 2]
                        );
                    }
                    println!("{line}");
                }
            }
        }
    }
}
