//! The ensemble threshold of a boundary, from decided probes alone: a two-parameter logistic
//! psychometric curve P(upper class | x) fitted by penalised maximum likelihood, its threshold
//! (P = 1/2) with a 95 % profile-likelihood interval, and the transition band (P = 0.1 to 0.9).
//! Pure: no database, no engine; `search` and the synthetic coverage test call it alike.
//!
//! The model: with u = x (or ln x with `log`), P(upper | u) = 1 / (1 + exp(-s (u - m))), the
//! threshold m and the slope s > 0 (the upper class is the class of the bracket's upper end, so
//! the curve rises by construction). A realisation is one Bernoulli trial.
//!
//! Why penalised: when the two classes do not overlap (every lower-class probe lies below every
//! upper-class probe, which single-seed bisection always produces) the plain likelihood grows
//! without bound as s -> infinity, and m is only known to lie in the gap. Firth's penalty,
//! 1/2 ln det I(theta) (the Jeffreys prior, I the Fisher information of the logistic model), keeps
//! the estimate finite and its profile-likelihood interval well calibrated in small samples (the
//! coverage tests in tests/suite/ensemble.rs and tests/suite/coverage.rs). A fit of separated
//! classes says so (`separated`): its slope comes from the penalty, not from observed mixing, so
//! its band is the penalty's and bounds the transition's width neither way. Where the data do
//! bound the slope, `narrowest_band` gives the narrowest band they allow at 95 %.
//!
//! The interval: every m whose profile penalised log-likelihood max_s L(m, s) lies within
//! chi^2_1(0.95) / 2 = 1.92 of the maximum. It is sought inside the bracket the boundary was
//! given (that the classes of its ends differ does not put the threshold there for a noisy
//! transition; the search's design is that the bracket holds it); a side that does not fall by
//! 1.92 within the bracket is reported open (a bound: the bracket's end), never extrapolated.

/// chi^2 with one degree of freedom at 0.95: the profile likelihood ratio's 95 % cut.
pub const CHI2_1_95: f64 = 3.841_458_820_694_124;

/// ln 9: the logistic's half-width from P = 1/2 to P = 0.9 (and 0.1), in units of 1 / s.
const LN_9: f64 = 2.197_224_577_336_219_6;

/// One realisation's decided class at a value: `upper` is the class of the bracket's upper end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trial {
    pub x: f64,
    pub upper: bool,
}

/// Where a threshold is sought: the bracket [lo, hi], in log when `log`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scale {
    pub lo: f64,
    pub hi: f64,
    pub log: bool,
}

impl Scale {
    fn u(&self, x: f64) -> f64 {
        if self.log {
            x.ln()
        } else {
            x
        }
    }
    fn x(&self, u: f64) -> f64 {
        if self.log {
            u.exp()
        } else {
            u
        }
    }
    /// The centre and width of the bracket in u: the fit works in z = (u - c) / d, so that the
    /// bracket is [-1/2, 1/2] whatever the parameter's units.
    fn frame(&self) -> (f64, f64) {
        let (a, b) = (self.u(self.lo), self.u(self.hi));
        (0.5 * (a + b), b - a)
    }
    /// A value of the parameter from its position z in the bracket.
    pub fn at(&self, z: f64) -> f64 {
        let (c, d) = self.frame();
        self.x(c + z * d)
    }
    /// The position z of a value in the bracket (-1/2 at lo, 1/2 at hi).
    pub fn position(&self, x: f64) -> f64 {
        let (c, d) = self.frame();
        (self.u(x) - c) / d
    }
}

/// The fitted curve and what is read from it, in the parameter's own units.
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    /// Where P = 1/2.
    pub estimate: f64,
    /// The 95 % profile-likelihood interval of `estimate`.
    pub ci_lo: f64,
    pub ci_hi: f64,
    /// The interval reaches the bracket's end on that side without the likelihood falling by
    /// 1.92: that side is the bracket's end, a bound.
    pub open_lo: bool,
    pub open_hi: bool,
    /// Where P = 0.1 and P = 0.9: the spread of single realisations' thresholds.
    pub band_lo: f64,
    pub band_hi: f64,
    /// The slope s in units of 1 / (the bracket's width in u).
    pub slope: f64,
    /// Decided realisations used.
    pub runs: usize,
    /// The classes do not overlap, or meet at one value only (quasi-complete separation): the
    /// slope is set by the penalty, not by observed mixing.
    pub separated: bool,
    /// The lapse rate at the estimate (`fit_with_lapses`; 0 for `fit`).
    pub lapse: f64,
}

impl Fit {
    /// P(upper class) at `x` under the fitted curve.
    pub fn probability(&self, scale: &Scale, x: f64) -> f64 {
        let m = scale.position(self.estimate);
        logistic(self.slope * (scale.position(x) - m))
    }

    /// `ensemble: R = 7.41, 95 % [6.9, 8.0], band [6.2, 8.9], 40 decided + 3 undecided`, with
    /// what an open side or separated classes mean.
    pub fn describe(&self, parameter: &str, undecided: usize) -> String {
        let side = |open: bool, v: f64| {
            if open {
                format!("{v:.5} (open: the bracket's end)")
            } else {
                format!("{v:.5}")
            }
        };
        let mut line = format!(
            "ensemble: {parameter} = {:.5}, 95 % [{}, {}], band [{:.5}, {:.5}], {} decided + \
             {undecided} undecided",
            self.estimate,
            side(self.open_lo, self.ci_lo),
            side(self.open_hi, self.ci_hi),
            self.band_lo,
            self.band_hi,
            self.runs,
        );
        if self.separated {
            line.push_str(
                "; the classes do not overlap (or meet at one value only): the slope and the \
                 band come from the Jeffreys penalty, not from observed mixing",
            );
        }
        line
    }

    /// The interval's width as the stopping rule reads it: relative to the estimate, or
    /// absolute. An open interval has no width (infinite).
    pub fn width(&self, absolute: bool) -> f64 {
        if self.open_lo || self.open_hi {
            return f64::INFINITY;
        }
        let w = self.ci_hi - self.ci_lo;
        if absolute {
            w
        } else {
            w / self.estimate.abs()
        }
    }
}

/// Why no curve can be fitted.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum NoFit {
    /// Both classes are needed, at two values at least.
    OneClass,
}

/// The logistic function 1 / (1 + e^-eta), without overflow for either sign of `eta`.
pub(crate) fn logistic(eta: f64) -> f64 {
    if eta >= 0.0 {
        1.0 / (1.0 + (-eta).exp())
    } else {
        let e = eta.exp();
        e / (1.0 + e)
    }
}

/// The trials grouped by value: positions z in the bracket, trials and upper-class counts, and
/// the lapse rates the profile maximises over (`[0.0]`: no lapse).
struct Data {
    z: Vec<f64>,
    n: Vec<f64>,
    k: Vec<f64>,
    lapses: Vec<f64>,
}

/// The lapse rates `fit_with_lapses` profiles over: a realisation read in the wrong class with
/// probability lambda, whatever its value, so that P(upper | u) = lambda + (1 - 2 lambda) F(u).
pub const LAPSES: [f64; 7] = [0.0, 0.01, 0.02, 0.035, 0.05, 0.075, 0.1];

// The slope's search range, in units of 1 / (the bracket's width in u): from a curve 100 times
// wider than the bracket to one 1e-5 of it. Fits never reach either end in practice (the
// penalty bounds s when the classes do not overlap); the range only keeps the search finite.
const LN_S_MIN: f64 = -4.605_170_185_988_091; // ln 0.01
const LN_S_MAX: f64 = 11.512_925_464_970_229; // ln 1e5
const S_GRID: usize = 14;
const M_GRID: usize = 32;

impl Data {
    fn of(trials: &[Trial], scale: &Scale) -> Data {
        let mut by_value: Vec<(f64, bool)> = trials
            .iter()
            .map(|t| (scale.position(t.x), t.upper))
            .collect();
        by_value.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut d = Data {
            z: Vec::new(),
            n: Vec::new(),
            k: Vec::new(),
            lapses: vec![0.0],
        };
        for (z, upper) in by_value {
            if d.z.last() != Some(&z) {
                d.z.push(z);
                d.n.push(0.0);
                d.k.push(0.0);
            }
            *d.n.last_mut().expect("pushed") += 1.0;
            *d.k.last_mut().expect("pushed") += f64::from(u8::from(upper));
        }
        d
    }

    /// The penalised log-likelihood at threshold m, slope s = e^t and lapse rate `lapse`.
    fn objective(&self, m: f64, t: f64, lapse: f64) -> f64 {
        if lapse > 0.0 {
            return self.objective_lapsing(m, t, lapse);
        }
        let s = t.exp();
        let (mut ll, mut w0, mut w1, mut w2) = (0.0, 0.0, 0.0, 0.0);
        for ((&z, &n), &k) in self.z.iter().zip(&self.n).zip(&self.k) {
            let eta = s * (z - m);
            // ln p = -softplus(-eta), ln(1 - p) = -softplus(eta), from one exponential.
            let e = (-eta.abs()).exp();
            let l1p = e.ln_1p();
            let (ln_p, ln_q) = if eta >= 0.0 {
                (-l1p, -eta - l1p)
            } else {
                (eta - l1p, -l1p)
            };
            ll += k * ln_p + (n - k) * ln_q;
            // p (1 - p) = e / (1 + e)^2 whatever the sign of eta.
            let w = n * e / ((1.0 + e) * (1.0 + e));
            w0 += w;
            w1 += w * z;
            w2 += w * z * z;
        }
        // The Fisher information of (intercept, slope) in z: det = w0 w2 - w1^2 (invariant
        // under the shift of z; its scale is a constant of the objective).
        let det = w0 * w2 - w1 * w1;
        if det <= 0.0 {
            return f64::NEG_INFINITY;
        }
        ll + 0.5 * det.ln()
    }

    /// `objective` with a lapse rate: P = lambda + (1 - 2 lambda) F, and the penalty from the
    /// Fisher information of (intercept, slope) at that lambda, whose weight per trial is
    /// (dP / d eta)^2 / (P (1 - P)) with dP / d eta = (1 - 2 lambda) F (1 - F).
    fn objective_lapsing(&self, m: f64, t: f64, lapse: f64) -> f64 {
        let s = t.exp();
        let (mut ll, mut w0, mut w1, mut w2) = (0.0, 0.0, 0.0, 0.0);
        let gain = 1.0 - 2.0 * lapse;
        for ((&z, &n), &k) in self.z.iter().zip(&self.n).zip(&self.k) {
            let f = logistic(s * (z - m));
            let p = lapse + gain * f;
            ll += k * p.ln() + (n - k) * (1.0 - p).ln();
            let d = gain * f * (1.0 - f);
            let w = n * d * d / (p * (1.0 - p));
            w0 += w;
            w1 += w * z;
            w2 += w * z * z;
        }
        let det = w0 * w2 - w1 * w1;
        if det <= 0.0 {
            return f64::NEG_INFINITY;
        }
        ll + 0.5 * det.ln()
    }

    /// max over the slope (and the lapse rates) at threshold m: (the value, the maximising ln s).
    fn profile(&self, m: f64) -> (f64, f64) {
        self.profile_lapse(m).0
    }

    /// `profile` with the maximising lapse rate.
    fn profile_lapse(&self, m: f64) -> ((f64, f64), f64) {
        let at = |lapse: f64| {
            let f = |t: f64| self.objective(m, t, lapse);
            (maximise(f, LN_S_MIN, LN_S_MAX, S_GRID), lapse)
        };
        let mut best = at(self.lapses[0]);
        for &lapse in &self.lapses[1..] {
            let here = at(lapse);
            if here.0 .0 > best.0 .0 {
                best = here;
            }
        }
        best
    }

    /// The plain (unpenalised) log-likelihood at threshold m and slope s = e^t.
    fn log_likelihood(&self, m: f64, t: f64) -> f64 {
        let s = t.exp();
        let mut ll = 0.0;
        for ((&z, &n), &k) in self.z.iter().zip(&self.n).zip(&self.k) {
            let eta = s * (z - m);
            let l1p = (-eta.abs()).exp().ln_1p();
            let (ln_p, ln_q) = if eta >= 0.0 {
                (-l1p, -eta - l1p)
            } else {
                (eta - l1p, -l1p)
            };
            ll += k * ln_p + (n - k) * ln_q;
        }
        ll
    }

    /// max over the threshold (inside the bracket) of the plain log-likelihood at slope e^t.
    fn slope_profile(&self, t: f64) -> f64 {
        maximise(|m| self.log_likelihood(m, t), -0.5, 0.5, M_GRID).0
    }
}

/// The narrowest transition band the decided realisations allow at 95 %: the band [P = 0.1,
/// P = 0.9] about `fit`'s estimate at the slope where the plain likelihood's profile over the
/// threshold falls by chi^2_1(0.95) / 2 below its value at the fit, in the parameter's units.
/// None when the data do not bound the slope (separated classes, complete or quasi-complete,
/// or too little mixing: the likelihood does not fall by 1.92 up to a curve 1e-5 of the
/// bracket wide): the band is then the penalty's, and nothing bounds the transition's width
/// from below.
///
/// The reference is the likelihood at the penalised fit, which lies at or below the plain
/// maximum: the cut is therefore lower than the exact one, and the slope limit found at or
/// above the exact one. Both errors make the band narrower, so that a bracket compared with it
/// is called narrower than the band less often, never more.
pub fn narrowest_band(trials: &[Trial], scale: &Scale, fit: &Fit) -> Option<(f64, f64)> {
    if fit.separated {
        return None;
    }
    let data = Data::of(trials, scale);
    let m_hat = scale.position(fit.estimate);
    let t_hat = fit.slope.ln();
    let cut = data.log_likelihood(m_hat, t_hat) - 0.5 * CHI2_1_95;
    if data.slope_profile(LN_S_MAX) >= cut {
        return None;
    }
    let (mut inside, mut outside) = (t_hat, LN_S_MAX);
    for _ in 0..30 {
        let mid = 0.5 * (inside + outside);
        if data.slope_profile(mid) < cut {
            outside = mid;
        } else {
            inside = mid;
        }
    }
    let s_up = outside.exp();
    Some((scale.at(m_hat - LN_9 / s_up), scale.at(m_hat + LN_9 / s_up)))
}

/// The maximum of `f` on [a, b]: the best of `n + 1` grid points, then golden-section search
/// in the grid cells on either side of it. Deterministic (a fixed sequence of evaluations).
fn maximise(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> (f64, f64) {
    let h = (b - a) / n as f64;
    let grid: Vec<(f64, f64)> = (0..=n)
        .map(|i| {
            let x = a + h * i as f64;
            (x, f(x))
        })
        .collect();
    refine_maximum(f, &grid, h, a, b)
}

/// The golden-section step of `maximise`, from `f` already evaluated on a grid of step `h`.
fn refine_maximum(
    f: impl Fn(f64) -> f64,
    grid: &[(f64, f64)],
    h: f64,
    a: f64,
    b: f64,
) -> (f64, f64) {
    let (mut best, mut at) = (f64::NEG_INFINITY, a);
    for &(x, v) in grid {
        if v > best {
            (best, at) = (v, x);
        }
    }
    let (mut lo, mut hi) = ((at - h).max(a), (at + h).min(b));
    const R: f64 = 0.618_033_988_749_894_9;
    let (mut x1, mut x2) = (hi - R * (hi - lo), lo + R * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..18 {
        if f1 >= f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - R * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + R * (hi - lo);
            f2 = f(x2);
        }
    }
    for (x, v) in [(x1, f1), (x2, f2)] {
        if v > best {
            (best, at) = (v, x);
        }
    }
    (best, at)
}

/// Fits the curve to `trials` (their `x` inside `scale`'s bracket).
pub fn fit(trials: &[Trial], scale: &Scale) -> Result<Fit, NoFit> {
    fit_data(Data::of(trials, scale), trials.len(), scale)
}

/// Fits the curve with a lapse rate as a nuisance parameter: P(upper | u) = lambda + (1 - 2
/// lambda) F(u), the profile maximised over lambda in `LAPSES` as well as over the slope (the
/// interval is then the threshold's profile over both). The threshold is F's, where P = 1/2
/// whatever lambda; the band is F's too, the spread of the realisations that are read right.
pub fn fit_with_lapses(trials: &[Trial], scale: &Scale) -> Result<Fit, NoFit> {
    let mut data = Data::of(trials, scale);
    data.lapses = LAPSES.to_vec();
    fit_data(data, trials.len(), scale)
}

fn fit_data(data: Data, runs: usize, scale: &Scale) -> Result<Fit, NoFit> {
    let trials_len = runs;
    let upper: f64 = data.k.iter().sum();
    if upper == 0.0 || upper == trials_len as f64 || data.z.len() < 2 {
        return Err(NoFit::OneClass);
    }
    let highest_lower = (0..data.z.len())
        .filter(|&i| data.k[i] < data.n[i])
        .map(|i| data.z[i])
        .fold(f64::NEG_INFINITY, f64::max);
    let lowest_upper = (0..data.z.len())
        .filter(|&i| data.k[i] > 0.0)
        .map(|i| data.z[i])
        .fold(f64::INFINITY, f64::min);
    // Complete separation (every lower-class value below every upper-class one) or
    // quasi-complete (the classes meet at one value only): either way the likelihood alone
    // does not bound the slope, and the penalty sets the band.
    let separated = highest_lower <= lowest_upper;
    // The profile on a grid over the bracket, then its maximum between grid points.
    let (a, b) = (-0.5, 0.5);
    let h = (b - a) / M_GRID as f64;
    let grid: Vec<(f64, f64)> = (0..=M_GRID)
        .map(|i| {
            let m = a + h * i as f64;
            (m, data.profile(m).0)
        })
        .collect();
    let (best, m_hat) = refine_maximum(|m| data.profile(m).0, &grid, h, a, b);
    let ((_, t_hat), lapse) = data.profile_lapse(m_hat);
    let cut = best - 0.5 * CHI2_1_95;
    // The interval's ends: the first grid point on each side below the cut, then bisection in
    // that cell.
    let crossing = |outer: f64, inner: f64| -> f64 {
        let (mut out, mut inn) = (outer, inner);
        for _ in 0..22 {
            let mid = 0.5 * (out + inn);
            if data.profile(mid).0 < cut {
                out = mid;
            } else {
                inn = mid;
            }
        }
        0.5 * (out + inn)
    };
    let below = grid.iter().rev().find(|(m, v)| *m < m_hat && *v < cut);
    let (ci_lo, open_lo) = match below {
        Some(&(m, _)) => (crossing(m, (m + h).min(m_hat)), false),
        None => (a, true),
    };
    let above = grid.iter().find(|(m, v)| *m > m_hat && *v < cut);
    let (ci_hi, open_hi) = match above {
        Some(&(m, _)) => (crossing(m, (m - h).max(m_hat)), false),
        None => (b, true),
    };
    let s = t_hat.exp();
    Ok(Fit {
        estimate: scale.at(m_hat),
        ci_lo: scale.at(ci_lo),
        ci_hi: scale.at(ci_hi),
        open_lo,
        open_hi,
        band_lo: scale.at(m_hat - LN_9 / s),
        band_hi: scale.at(m_hat + LN_9 / s),
        slope: s,
        runs,
        separated,
        lapse,
    })
}

/// How the estimate moves with the undecided realisations: the fit with every undecided
/// realisation counted in the lower class, and with every one counted in the upper. The fit
/// proper leaves them out, which is unbiased only if a run's chance of coming out undecided
/// does not depend on the class it would have had; the two readings are the extremes of that
/// dependence, and their intervals' union (`envelope`) holds every threshold some reading of
/// the undecided allows.
#[derive(Clone, Debug, PartialEq)]
pub struct Sensitivity {
    /// Realisations left undecided.
    pub undecided: usize,
    /// The fit with the undecided counted in the lower class (None: one class only).
    pub as_lower: Option<Fit>,
    /// The fit with the undecided counted in the upper class.
    pub as_upper: Option<Fit>,
}

/// The sensitivity of the fit of `trials` to the realisations left undecided at `undecided`
/// (their values); None when there are none.
pub fn sensitivity(trials: &[Trial], undecided: &[f64], scale: &Scale) -> Option<Sensitivity> {
    if undecided.is_empty() {
        return None;
    }
    let read_as = |upper: bool| {
        let mut t = trials.to_vec();
        t.extend(undecided.iter().map(|&x| Trial { x, upper }));
        fit(&t, scale).ok()
    };
    Some(Sensitivity {
        undecided: undecided.len(),
        as_lower: read_as(false),
        as_upper: read_as(true),
    })
}

impl Sensitivity {
    /// `undecided (3) as still: R = 7.62 [6.9, 8.3]; as convecting: R = 7.31 [6.7, 7.9]`.
    pub fn describe(&self, parameter: &str, lower: &str, upper: &str) -> String {
        let one = |f: &Option<Fit>| match f {
            Some(f) => format!(
                "{parameter} = {:.5} [{:.5}{}, {:.5}{}]",
                f.estimate,
                f.ci_lo,
                if f.open_lo { " (open)" } else { "" },
                f.ci_hi,
                if f.open_hi { " (open)" } else { "" },
            ),
            None => "no fit (one class)".to_string(),
        };
        format!(
            "undecided ({}) as {lower}: {}; as {upper}: {}",
            self.undecided,
            one(&self.as_lower),
            one(&self.as_upper)
        )
    }

    /// The union of `fit`'s interval and the two readings' intervals.
    pub fn envelope(&self, fit: &Fit) -> (f64, f64) {
        [&self.as_lower, &self.as_upper]
            .into_iter()
            .flatten()
            .fold((fit.ci_lo, fit.ci_hi), |(lo, hi), f| {
                (lo.min(f.ci_lo), hi.max(f.ci_hi))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trials(pairs: &[(f64, bool)]) -> Vec<Trial> {
        pairs.iter().map(|&(x, upper)| Trial { x, upper }).collect()
    }

    const LINEAR: Scale = Scale {
        lo: 0.0,
        hi: 10.0,
        log: false,
    };

    /// A design symmetric about x = 5 (a trial at 5 - d of one class for each at 5 + d of the
    /// other) has its penalised maximum at m = 5 exactly, and a symmetric interval and band;
    /// the golden search resolves m to ~1e-6 of the bracket.
    #[test]
    fn a_symmetric_design_gives_the_centre_and_a_symmetric_interval() {
        let once = trials(&[
            (2.0, false),
            (3.0, false),
            (4.0, false),
            (4.0, true),
            (6.0, false),
            (6.0, true),
            (7.0, true),
            (8.0, true),
        ]);
        let t: Vec<Trial> = once.iter().cycle().take(3 * once.len()).copied().collect();
        let f = fit(&t, &LINEAR).unwrap();
        assert!((f.estimate - 5.0).abs() < 1e-4, "{f:?}");
        assert!(((5.0 - f.ci_lo) - (f.ci_hi - 5.0)).abs() < 1e-3, "{f:?}");
        assert!(
            ((5.0 - f.band_lo) - (f.band_hi - 5.0)).abs() < 1e-3,
            "{f:?}"
        );
        assert!(
            f.ci_lo < 5.0 && f.ci_hi > 5.0 && !f.open_lo && !f.open_hi,
            "{f:?}"
        );
        assert!(!f.separated && f.runs == 24);
    }

    /// Many trials at the exact probabilities of a known curve (threshold 6, slope such that
    /// the band is [5, 7]): the fit recovers the curve. The binomial counts are rounded from
    /// 400 trials per value, so the recovered threshold and band are exact to ~1 % of their
    /// scale, and the interval is narrow (~0.1).
    #[test]
    fn many_trials_at_known_probabilities_recover_the_curve() {
        let (m, s) = (6.0, LN_9);
        let mut t = Vec::new();
        for i in 0..=20 {
            let x = 2.0 + 0.4 * i as f64;
            let p = logistic(s * (x - m));
            let k = (400.0 * p).round() as usize;
            t.extend((0..400).map(|j| Trial { x, upper: j < k }));
        }
        let f = fit(&t, &LINEAR).unwrap();
        assert!((f.estimate - 6.0).abs() < 0.02, "{f:?}");
        assert!(
            (f.band_lo - 5.0).abs() < 0.05 && (f.band_hi - 7.0).abs() < 0.05,
            "{f:?}"
        );
        assert!(f.ci_hi - f.ci_lo < 0.15, "{f:?}");
        assert!((f.probability(&LINEAR, 7.0) - 0.9).abs() < 0.01);
    }

    /// Separated classes: a finite estimate in the gap, the flag set, and an interval that
    /// holds the gap (any threshold in it explains the data equally well without the penalty).
    #[test]
    fn separated_classes_give_a_finite_flagged_fit() {
        let t = trials(&[(0.0, false), (4.0, false), (5.0, true), (10.0, true)]);
        let f = fit(&t, &LINEAR).unwrap();
        assert!(f.separated);
        assert!(f.estimate > 4.0 && f.estimate < 5.0, "{f:?}");
        assert!(f.ci_lo <= 4.0 && f.ci_hi >= 5.0, "{f:?}");
        // The penalty, not the data, sets the slope: two more realisations on each side, still
        // separated, leave the band wide, where observed mixing would narrow it.
        let more = trials(&[
            (0.0, false),
            (3.0, false),
            (4.0, false),
            (5.0, true),
            (6.0, true),
            (10.0, true),
        ]);
        let g = fit(&more, &LINEAR).unwrap();
        assert!(g.separated);
        assert!(g.band_hi - g.band_lo > 1.0, "{g:?}");
    }

    /// Quasi-complete separation: the classes mix at one value only (4 holds both), all lower
    /// values below it and all upper ones above; flagged as separated like complete separation.
    /// One more mixed value makes the overlap real.
    #[test]
    fn classes_that_meet_at_one_value_only_are_flagged_separated() {
        let quasi = trials(&[(0.0, false), (4.0, false), (4.0, true), (10.0, true)]);
        assert!(fit(&quasi, &LINEAR).unwrap().separated);
        let mixed = trials(&[
            (0.0, false),
            (4.0, false),
            (4.0, true),
            (6.0, false),
            (6.0, true),
            (10.0, true),
        ]);
        assert!(!fit(&mixed, &LINEAR).unwrap().separated);
    }

    /// In log, a design symmetric in ln x about ln 10 gives 10, with the interval and band
    /// symmetric as ratios.
    #[test]
    fn in_log_the_symmetry_is_in_ratios() {
        let scale = Scale {
            lo: 1.0,
            hi: 100.0,
            log: true,
        };
        let t = trials(&[
            (2.5, false),
            (5.0, false),
            (5.0, true),
            (20.0, false),
            (20.0, true),
            (40.0, true),
        ]);
        let f = fit(&t, &scale).unwrap();
        assert!((f.estimate - 10.0).abs() < 1e-3, "{f:?}");
        assert!((10.0 / f.ci_lo - f.ci_hi / 10.0).abs() < 1e-2, "{f:?}");
        assert!((10.0 / f.band_lo - f.band_hi / 10.0).abs() < 1e-2, "{f:?}");
    }

    /// Few trials, far from the threshold on one side: the interval reaches the bracket's end
    /// and says it is open there.
    #[test]
    fn an_interval_the_bracket_cuts_is_open() {
        let t = trials(&[(0.0, false), (9.9, true), (10.0, true)]);
        let f = fit(&t, &LINEAR).unwrap();
        assert!(f.open_lo && f.ci_lo == 0.0, "{f:?}");
        assert_eq!(f.width(true), f64::INFINITY);
    }

    /// The narrowest band the data allow: none for separated classes (complete or
    /// quasi-complete: the penalty sets their band); for the known curve of `many_trials_at_known_probabilities_recover_the_curve`
    /// (band [5, 7]) a band inside the fitted one and close to it (8400 trials).
    #[test]
    fn the_narrowest_band_is_given_only_where_the_data_bound_the_slope() {
        for pairs in [
            vec![(0.0, false), (4.0, false), (5.0, true), (10.0, true)],
            vec![(0.0, false), (4.0, false), (4.0, true), (10.0, true)],
        ] {
            let t = trials(&pairs);
            let f = fit(&t, &LINEAR).unwrap();
            assert_eq!(narrowest_band(&t, &LINEAR, &f), None, "{pairs:?}: {f:?}");
        }
        let (m, s) = (6.0, LN_9);
        let mut t = Vec::new();
        for i in 0..=20 {
            let x = 2.0 + 0.4 * i as f64;
            let k = (400.0 * logistic(s * (x - m))).round() as usize;
            t.extend((0..400).map(|j| Trial { x, upper: j < k }));
        }
        let f = fit(&t, &LINEAR).unwrap();
        let (lo, hi) = narrowest_band(&t, &LINEAR, &f).expect("the slope is bounded");
        assert!(f.band_lo < lo && hi < f.band_hi, "{f:?}: [{lo}, {hi}]");
        assert!(
            hi - lo > 0.9 * (f.band_hi - f.band_lo),
            "{f:?}: [{lo}, {hi}]"
        );
    }

    #[test]
    fn one_class_has_no_fit() {
        let t = trials(&[(1.0, true), (2.0, true)]);
        assert_eq!(fit(&t, &LINEAR), Err(NoFit::OneClass));
        let t = trials(&[(1.0, true), (1.0, false)]);
        assert_eq!(fit(&t, &LINEAR), Err(NoFit::OneClass));
    }
}
