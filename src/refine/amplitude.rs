//! The onset from the squared amplitude of the mean flow, extrapolated to zero: near a
//! supercritical onset A^2 = a (x - x_c), so a straight line through the convective side's
//! noise-corrected A^2 against the parameter meets zero at x_c. Pure: no database, no engine;
//! `drive` and the synthetic coverage test call it alike.
//!
//! - **The data.** Each realisation's amplitude `A +- s` (`observe::Strength`: |Phi| over the
//!   thermal speed, and its standard error). A flow-free window still has E[A^2] = s^2, the
//!   noise floor, so `y = A^2 - s^2` is an unbiased estimate of the true A^2 for a Gaussian Phi,
//!   with variance `4 A^2 s^2 + 2 s^4` (evaluated on the fitted line: `fit`).
//! - **The points** (`convective_side`, the stated rule): the realisations decided convecting
//!   with one roll (`Side::Roll`), at the values above the highest value that holds a
//!   lower-class realisation, where no realisation is of the lower class, and at most
//!   `RANGE` times the lowest such value. Below, the band mixes the classes and the noise
//!   rounds the onset; far above, A^2 bends over. Two or more rolls are left out: their
//!   circulations cancel in Phi.
//! - **The fit.** Weighted least squares of y on x (weights 1 / var y), and `x_c = -b0 / b1`.
//!   The realisations scatter about the line by more than their measurement errors (seeds
//!   differ), so the covariance is scaled by the residual chi^2 per degree of freedom and the
//!   interval uses Student's t with n - 2 degrees of freedom: the exact setting of Fieller's
//!   interval when the weights' ratios are right.
//! - **The interval** (Fieller): every x_c with (b0 + x_c b1)^2 <= t^2 var(b0 + x_c b1). It is
//!   a bounded interval only when the slope is significant (g = t^2 var(b1) / b1^2 < 1);
//!   otherwise it is unbounded and no onset is reported.

use thiserror::Error;

use crate::observe::{Class, Verdict};

/// At most this ratio between the highest and the lowest value of the convective side fitted.
pub const RANGE: f64 = 1.5;

/// Which side of the onset a realisation was decided on, for the amplitude's rule.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Convecting with a single roll: its Phi measures the roll.
    Roll,
    /// Convecting with two or more rolls (Phi does not measure them).
    Rolls,
    /// The lower class.
    Still,
    Undecided,
}

impl Side {
    /// The side of a realisation whose verdict (without the strength criterion: the rule does
    /// not depend on `min_amplitude`) is `v`, with `rolls` rolls counted.
    pub fn of(v: &Verdict, rolls: Option<i64>) -> Side {
        match v {
            Verdict::Class(Class::Convecting) if rolls == Some(1) => Side::Roll,
            Verdict::Class(Class::Convecting) => Side::Rolls,
            Verdict::Class(_) => Side::Still,
            Verdict::Undecided(_) => Side::Undecided,
        }
    }
}

/// One realisation: its value, side and amplitude `a +- err`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Realisation {
    pub x: f64,
    pub side: Side,
    pub a: f64,
    pub err: f64,
}

/// The extrapolated onset with its 95 % interval.
#[derive(Clone, Debug, PartialEq)]
pub struct AmplitudeFit {
    pub onset: f64,
    pub ci_lo: f64,
    pub ci_hi: f64,
    /// d(A^2) / dx.
    pub slope: f64,
    /// Realisations fitted, and at how many distinct values, from `x_lo` to `x_hi`.
    pub points: usize,
    pub values: usize,
    pub x_lo: f64,
    pub x_hi: f64,
    /// The residual chi^2 per degree of freedom (1 when the scatter is the measurement error).
    pub chi2_dof: f64,
}

impl AmplitudeFit {
    /// `amplitude: R = .., 95 % [.., ..] (A^2 to zero, slope .., N realisations at M values in
    /// [.., ..], chi^2/dof ..)`.
    pub fn describe(&self, parameter: &str) -> String {
        format!(
            "amplitude: {parameter} = {:.5}, 95 % [{:.5}, {:.5}] (A^2 to zero, slope {:.3e}, {} \
             realisations at {} values in [{:.4}, {:.4}], chi^2/dof {:.2})",
            self.onset,
            self.ci_lo,
            self.ci_hi,
            self.slope,
            self.points,
            self.values,
            self.x_lo,
            self.x_hi,
            self.chi2_dof
        )
    }
}

/// Why there is no extrapolated onset.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum NoAmplitudeFit {
    #[error("{values} values on the convective side ({points} realisations): a line needs 2 values and 3 realisations")]
    TooFew { values: usize, points: usize },
    #[error("A^2 does not rise significantly along the parameter (g = {g:.2} >= 1): the interval is unbounded")]
    Unbounded { g: f64 },
    #[error("A^2 falls along the parameter (slope {slope:.3e}): no onset below it")]
    Falling { slope: f64 },
}

/// The realisations the fit uses (the module's rule), in the order given.
pub fn convective_side(rs: &[Realisation]) -> Vec<Realisation> {
    let highest_still = rs
        .iter()
        .filter(|r| r.side == Side::Still)
        .map(|r| r.x)
        .fold(f64::NEG_INFINITY, f64::max);
    let lowest = rs
        .iter()
        .filter(|r| r.side == Side::Roll && r.x > highest_still)
        .map(|r| r.x)
        .fold(f64::INFINITY, f64::min);
    rs.iter()
        .filter(|r| {
            r.side == Side::Roll
                && r.x > highest_still
                && r.x <= RANGE * lowest
                && r.a.is_finite()
                && r.err.is_finite()
                && r.err > 0.0
        })
        .copied()
        .collect()
}

/// The rule and the fit together: the onset from `rs` (every realisation of a boundary).
pub fn onset(rs: &[Realisation]) -> Result<AmplitudeFit, NoAmplitudeFit> {
    fit(&convective_side(rs))
}

/// Fits A^2 - s^2 = b0 + b1 x to `points` (all of them) and extrapolates it to zero.
pub fn fit(points: &[Realisation]) -> Result<AmplitudeFit, NoAmplitudeFit> {
    let mut xs: Vec<f64> = points.iter().map(|p| p.x).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let n = points.len();
    if xs.len() < 2 || n < 3 {
        return Err(NoAmplitudeFit::TooFew {
            values: xs.len(),
            points: n,
        });
    }
    // The variance of y is evaluated at the fitted line, not at each measured A (a weight that
    // grows as A happens to come out low biases the line): weights from the measured A first,
    // then `REWEIGHTS` passes with those of the previous fit.
    let y: Vec<(f64, f64, f64)> = points
        .iter()
        .map(|p| (p.x, p.a * p.a - p.err * p.err, p.err * p.err))
        .collect();
    let weight = |a2: f64, s2: f64| 1.0 / (4.0 * a2.max(0.0) * s2 + 2.0 * s2 * s2);
    let mut w: Vec<f64> = points
        .iter()
        .map(|p| weight(p.a * p.a, p.err * p.err))
        .collect();
    let mut line = Line::of(&y, &w);
    for _ in 0..REWEIGHTS {
        w = y.iter().map(|d| weight(line.at(d.0), d.2)).collect();
        line = Line::of(&y, &w);
    }
    let Line {
        xbar,
        b0,
        b1,
        sw,
        sxx,
        chi2,
    } = line;
    let dof = n - 2;
    let scale = chi2 / dof as f64;
    let (v0, v1) = (scale / sw, scale / sxx);
    if b1 <= 0.0 {
        return Err(NoAmplitudeFit::Falling { slope: b1 });
    }
    let t2 = student_t_975(dof as f64).powi(2);
    // (b0 + d b1)^2 <= t^2 (v0 + d^2 v1), d = x_c - xbar: a d^2 + 2 b d + c <= 0.
    let a = b1 * b1 - t2 * v1;
    let g = t2 * v1 / (b1 * b1);
    if a <= 0.0 {
        return Err(NoAmplitudeFit::Unbounded { g });
    }
    let b = b0 * b1;
    let c = b0 * b0 - t2 * v0;
    let disc = (b * b - a * c).max(0.0).sqrt();
    let (d1, d2) = ((-b - disc) / a, (-b + disc) / a);
    Ok(AmplitudeFit {
        onset: xbar - b0 / b1,
        ci_lo: xbar + d1,
        ci_hi: xbar + d2,
        slope: b1,
        points: n,
        values: xs.len(),
        x_lo: xs[0],
        x_hi: xs[xs.len() - 1],
        chi2_dof: scale,
    })
}

/// Passes of reweighting at the fitted line after the first fit.
const REWEIGHTS: usize = 3;

/// A weighted straight line `y = b0 + b1 (x - xbar)`, centred at the weighted mean of x so
/// that its intercept and slope are uncorrelated.
struct Line {
    xbar: f64,
    b0: f64,
    b1: f64,
    sw: f64,
    sxx: f64,
    chi2: f64,
}

impl Line {
    /// The least-squares line through `(x, y, _)` with weights `w`.
    fn of(data: &[(f64, f64, f64)], w: &[f64]) -> Line {
        let sw: f64 = w.iter().sum();
        let xbar = data.iter().zip(w).map(|(d, w)| w * d.0).sum::<f64>() / sw;
        let ybar = data.iter().zip(w).map(|(d, w)| w * d.1).sum::<f64>() / sw;
        let sxx: f64 = data
            .iter()
            .zip(w)
            .map(|(d, w)| w * (d.0 - xbar).powi(2))
            .sum();
        let sxy: f64 = data
            .iter()
            .zip(w)
            .map(|(d, w)| w * (d.0 - xbar) * (d.1 - ybar))
            .sum();
        let b1 = sxy / sxx;
        let chi2 = data
            .iter()
            .zip(w)
            .map(|(d, w)| w * (d.1 - ybar - b1 * (d.0 - xbar)).powi(2))
            .sum();
        Line {
            xbar,
            b0: ybar,
            b1,
            sw,
            sxx,
            chi2,
        }
    }

    fn at(&self, x: f64) -> f64 {
        self.b0 + self.b1 * (x - self.xbar)
    }
}

/// The 0.975 quantile of Student's t with `nu` degrees of freedom: the normal quantile's
/// Cornish-Fisher expansion in 1 / nu (Abramowitz and Stegun 26.7.5), to nu^-4. Within 1e-3 of
/// the tables from nu = 5 on (the unit test); for nu < 5 the tables' values (integer nu).
pub fn student_t_975(nu: f64) -> f64 {
    const TABLE: [f64; 4] = [12.706_204_736, 4.302_652_730, 3.182_446_305, 2.776_445_105];
    if nu < 4.5 {
        return TABLE[(nu.round().max(1.0) as usize).min(4) - 1];
    }
    let z: f64 = 1.959_963_984_540_054;
    let (z3, z5, z7, z9) = (z.powi(3), z.powi(5), z.powi(7), z.powi(9));
    let g1 = (z3 + z) / 4.0;
    let g2 = (5.0 * z5 + 16.0 * z3 + 3.0 * z) / 96.0;
    let g3 = (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / 384.0;
    let g4 = (79.0 * z9 + 776.0 * z7 + 1482.0 * z5 - 1920.0 * z3 - 945.0 * z) / 92160.0;
    z + g1 / nu + g2 / nu.powi(2) + g3 / nu.powi(3) + g4 / nu.powi(4)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn roll(x: f64, a: f64, err: f64) -> Realisation {
        Realisation {
            x,
            side: Side::Roll,
            a,
            err,
        }
    }

    #[test]
    fn student_t_against_the_tables() {
        // t_{0.975}(nu) from the tables, to the digits they give.
        for (nu, t) in [
            (3.0, 3.182_446),
            (4.0, 2.776_445),
            (5.0, 2.570_582),
            (6.0, 2.446_912),
            (10.0, 2.228_139),
            (30.0, 2.042_272),
            (1e9, 1.959_964),
        ] {
            let got = student_t_975(nu);
            assert!((got - t).abs() < 1e-3, "nu = {nu}: {got} against {t}");
        }
    }

    #[test]
    fn exact_line_gives_its_zero() {
        // A^2 - s^2 = 0.005 (x - 7.5) exactly, with small errors and a tiny alternating misfit
        // (a line through every point would leave no scatter to scale the interval by).
        let err = 1e-3;
        let pts: Vec<Realisation> = [8.0, 9.0, 10.0, 11.0, 12.0]
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                let y = 0.005 * (x - 7.5) + if i % 2 == 0 { 1e-7 } else { -1e-7 };
                roll(x, (y + err * err).sqrt(), err)
            })
            .collect();
        let f = fit(&pts).unwrap();
        assert!((f.onset - 7.5).abs() < 1e-3, "{f:?}");
        assert!((f.slope - 0.005).abs() < 1e-6, "{f:?}");
        assert!(f.ci_lo < f.onset && f.onset < f.ci_hi && f.ci_hi - f.ci_lo < 1e-2);
    }

    #[test]
    fn the_rule_keeps_the_convective_side() {
        let still = |x| Realisation {
            x,
            side: Side::Still,
            a: 0.01,
            err: 0.01,
        };
        let rs = vec![
            still(6.0),
            roll(7.0, 0.05, 0.01),
            still(8.0),
            roll(8.0, 0.05, 0.01),
            roll(9.0, 0.07, 0.01),
            Realisation {
                x: 9.5,
                side: Side::Rolls,
                a: 0.001,
                err: 0.01,
            },
            roll(12.0, 0.12, 0.01),
            roll(14.0, 0.15, 0.01),
        ];
        // Above the highest still value (8), up to 1.5 x 9 = 13.5, single rolls only.
        let xs: Vec<f64> = convective_side(&rs).iter().map(|r| r.x).collect();
        assert_eq!(xs, vec![9.0, 12.0]);
        assert_eq!(
            onset(&rs[..5]),
            Err(NoAmplitudeFit::TooFew {
                values: 1,
                points: 1
            })
        );
    }

    #[test]
    fn flat_or_falling_amplitudes_give_no_onset() {
        let flat: Vec<Realisation> = [8.0, 8.0, 9.0, 9.0, 10.0, 10.0]
            .iter()
            .zip([0.05, 0.06, 0.06, 0.05, 0.05, 0.06])
            .map(|(&x, a)| roll(x, a, 0.01))
            .collect();
        assert!(fit(&flat).is_err());
        let falling: Vec<Realisation> = [8.0, 9.0, 10.0]
            .iter()
            .zip([0.09, 0.07, 0.05])
            .map(|(&x, a)| roll(x, a, 0.001))
            .collect();
        assert!(matches!(fit(&falling), Err(NoAmplitudeFit::Falling { .. })));
    }
}
