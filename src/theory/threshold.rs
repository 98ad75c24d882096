//! The convection threshold of a layer: the neutral R of every lateral mode the box allows, the
//! smallest of them (R_c) and its mode, the number of rolls at onset.

use serde::Serialize;

use super::grid::Resolution;
use super::stability;
use super::{Layer, TheoryError};

/// How the threshold is searched.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// The discretisation: method, grid intervals and cut.
    pub resolution: Resolution,
    /// The largest R searched; a mode still stable there has no onset.
    pub r_max: f64,
    /// The largest lateral mode number tried.
    pub max_mode: usize,
    /// Recompute the critical mode's neutral R at 3/2 the grid intervals, to say whether R_c
    /// has converged in resolution ([`Threshold::converged`]).
    pub check: bool,
}

/// Relative change of R_c between the two resolutions below which it counts as converged: the
/// 0.1 % the threshold is quoted to.
pub const CONVERGED: f64 = 1e-3;

impl Default for Options {
    fn default() -> Self {
        Options {
            resolution: Resolution::default(),
            r_max: 1e4,
            max_mode: 40,
            check: false,
        }
    }
}

/// The neutral R of one lateral mode (None: stable up to `r_max`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Neutral {
    pub mode: usize,
    /// k L_z.
    pub k: f64,
    pub r: Option<f64>,
}

/// The threshold of a layer.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Threshold {
    /// The layer's F: m g L_z / T_0 for a wall at T_0, F_r (at T_ref = m (A omega)^2 / 2)
    /// with the flux base.
    pub froude: f64,
    pub knudsen: f64,
    /// `thermal`, `measured` or `flux`.
    pub base_model: &'static str,
    /// `dilute` or `enskog`.
    pub transport: &'static str,
    /// The base temperature the model used at R_c (the flux base's solved T_b; T_0 otherwise,
    /// also without onset).
    pub t_floor: f64,
    /// R_c: the smallest neutral R over the allowed modes (None: no onset up to `r_max`).
    pub r_c: Option<f64>,
    /// The critical lateral mode m (k = m pi / L_x with fixed walls, 2 m pi / L_x periodic).
    pub mode: Option<usize>,
    /// Convection rolls at onset (m with fixed walls, 2 m periodic).
    pub rolls: Option<usize>,
    /// |Im lambda| of the critical mode at onset: 0 for stationary rolls.
    pub frequency: Option<f64>,
    pub method: &'static str,
    /// Grid intervals.
    pub n: usize,
    /// The critical mode's neutral R at [`Threshold::n_check`] intervals (with `check`).
    pub r_c_check: Option<f64>,
    /// The finer resolution of the check: 3/2 of `n`.
    pub n_check: Option<usize>,
    /// R_c changed by less than [`CONVERGED`] (relative) between `n` and `n_check` (None:
    /// not checked, or no onset).
    pub converged: Option<bool>,
    /// The modes tried, in order.
    pub modes: Vec<Neutral>,
    /// The smallest R at which the base state left the solver's reach (a layer too cold and
    /// dense for the closure, e.g. phi -> 0.9 with Enskog) while a mode's neutral R was sought
    /// above it: that mode counts as stable only up to there. None: the search reached `r_max`
    /// (always so for the thermal-base dilute model, where such a failure is an error).
    pub r_limit: Option<f64>,
}

/// R_c of `layer` (its own R is ignored): modes m = 1, 2, ... until the neutral R has risen
/// for two modes past the lowest (the neutral curve R(k) has one minimum) or `max_mode`.
pub fn threshold(layer: &Layer, opts: Options) -> Result<Threshold, TheoryError> {
    layer.check()?;
    let res = opts.resolution;
    let h = layer.height();
    let mut modes = Vec::new();
    let mut best: Option<(usize, f64)> = None;
    let mut guess = 10.0;
    let limit = std::cell::Cell::new(None);
    let neutral = |k: f64, res: Resolution, guess: f64| {
        if layer.is_khain_meerson() {
            return stability::neutral_dissipation(
                layer.froude,
                layer.knudsen,
                h,
                k,
                res,
                guess,
                opts.r_max,
            );
        }
        let growth = |r: f64| layer.growth(r, k, res).map(|(l, _)| l.re);
        let search = |guess: f64| {
            stability::neutral_by(growth, guess, opts.r_max, || TheoryError::UnstableElastic {
                froude: layer.froude,
                knudsen: layer.knudsen,
                k,
            })
        };
        // A base state out of reach (its solve or the plate's balance failed) at the guess
        // itself: start lower (twice, by 4).
        let mut start = guess;
        let mut found = search(start);
        for lower in [guess / 4.0, guess / 16.0] {
            match found.as_ref().map_err(TheoryError::out_of_reach_at) {
                Err(Some((r, _))) if r <= start => {
                    start = lower;
                    found = search(start);
                }
                _ => break,
            }
        }
        let out_of_reach = |r: f64| {
            limit.set(Some(limit.get().map_or(r, |l: f64| l.min(r))));
            Ok(None)
        };
        match found.as_ref().map_err(TheoryError::out_of_reach_at) {
            // Out of reach above the start (where the mode was still stable): no onset found
            // below the R reached.
            Err(Some((r, _))) if r > start => out_of_reach(r),
            // Out of reach even at the lowest start: no onset found, and the base state only
            // reaches the R its continuation got to (0 where no base state exists at all, e.g.
            // an Enskog floor past close packing).
            Err(Some((_, reached))) => out_of_reach(reached),
            _ => found,
        }
    };
    for mode in 1..=opts.max_mode {
        let k = layer.wavenumber(mode);
        let r = neutral(k, res, guess)?;
        modes.push(Neutral { mode, k, r });
        if let Some(r) = r {
            guess = r;
            if best.is_none_or(|(_, b)| r < b) {
                best = Some((mode, r));
            }
        }
        match best {
            Some((bm, _)) if mode >= bm + 2 => break,
            None if mode >= 3 && r.is_none() => break,
            _ => {}
        }
    }
    let mut t_floor = layer.t0;
    let (mode, r_c, frequency) = match best {
        Some((m, r)) => {
            let lead = if layer.is_khain_meerson() {
                stability::leading(layer.froude, layer.knudsen, r, h, layer.wavenumber(m), res)?
            } else {
                let (lead, t) = layer.growth(r, layer.wavenumber(m), res)?;
                t_floor = t;
                lead
            };
            (Some(m), Some(r), Some(lead.im.abs()))
        }
        None => (None, None, None),
    };
    let (mut r_c_check, mut n_check, mut converged) = (None, None, None);
    if let (true, Some(m), Some(r)) = (opts.check, mode, r_c) {
        let fine = Resolution {
            n: res.n + res.n / 2,
            ..res
        };
        let r2 = neutral(layer.wavenumber(m), fine, r)?;
        n_check = Some(fine.n);
        r_c_check = r2;
        converged = Some(r2.is_some_and(|r2| (r2 - r).abs() <= CONVERGED * r));
    }
    Ok(Threshold {
        froude: layer.froude,
        knudsen: layer.knudsen,
        base_model: layer.base_model.name(),
        transport: layer.transport.name(),
        t_floor,
        r_c,
        mode,
        rolls: mode.map(|m| layer.rolls(m)),
        frequency,
        method: res.method.name(),
        n: res.n,
        r_c_check,
        n_check,
        converged,
        modes,
        r_limit: limit.get(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::Lateral;
    use crate::theory::{stability, Lid, Method, DEFAULT_CUT};

    /// The paper's fig. 2 box (L_x = L_z, fixed side walls) at F and K.
    fn layer(froude: f64, knudsen: f64) -> Layer {
        Layer {
            froude,
            knudsen,
            dissipation: 0.0,
            aspect: 1.0,
            lateral: Lateral::Fixed,
            lid: Lid::Elastic,
            lz: 113.0,
            t0: 312.5,
            n_mean: 1800.0 / (113.0 * 113.0),
            mass: 1.0,
            base_model: crate::theory::BaseModel::Thermal,
            transport: crate::theory::Transport::Dilute,
            plate: Some(crate::theory::Plate::new(1.0)),
        }
    }

    fn r_c(froude: f64, knudsen: f64, n: usize) -> (f64, usize) {
        let opts = Options {
            resolution: Resolution {
                n,
                ..Resolution::default()
            },
            ..Options::default()
        };
        let t = threshold(&layer(froude, knudsen), opts).unwrap();
        (t.r_c.unwrap(), t.mode.unwrap())
    }

    /// R_c at two resolutions agrees to 0.1 % (Chebyshev, N = 32 and 48).
    #[test]
    fn threshold_converges_in_resolution() {
        for f in [0.36, 1.6] {
            let (a, ma) = r_c(f, 0.071, 32);
            let (b, mb) = r_c(f, 0.071, 48);
            assert_eq!(ma, mb);
            assert!(
                (a - b).abs() < 1e-3 * b,
                "F={f}: R_c {a} (N=32) vs {b} (N=48)"
            );
        }
    }

    /// The resolution check: R_c holds at 3/2 the intervals at the paper's fig. 2 scene and at
    /// F = 48 with the default cut; cut at 1e-8 instead, the thin cold top that remains needs
    /// more than 40 intervals, and the check says so.
    #[test]
    fn resolution_check_tells_converged_from_not() {
        let opts = Options {
            check: true,
            ..Options::default()
        };
        for f in [0.36, 48.0] {
            let t = threshold(&layer(f, 0.071), opts).unwrap();
            assert_eq!((t.n_check, t.converged), (Some(60), Some(true)), "F = {f}");
            let (a, b) = (t.r_c.unwrap(), t.r_c_check.unwrap());
            assert!((a - b).abs() <= CONVERGED * a, "F = {f}: {a} vs {b}");
        }
        let deep = Options {
            resolution: Resolution {
                cut: 1e-8,
                ..opts.resolution
            },
            ..opts
        };
        let t = threshold(&layer(48.0, 0.071), deep).unwrap();
        assert_eq!(t.converged, Some(false), "{:?} vs {:?}", t.r_c, t.r_c_check);
    }

    /// At large F the layer is cut where it has thinned out; where exactly changes R_c by less
    /// than 1 % (cuts at 1e-4 and 1e-6 of the maximum density, F = 48: 5.24 and 5.26).
    #[test]
    fn threshold_at_large_froude_barely_depends_on_the_cut() {
        let at = |cut| {
            let opts = Options {
                resolution: Resolution {
                    cut,
                    ..Resolution::default()
                },
                ..Options::default()
            };
            threshold(&layer(48.0, 0.071), opts).unwrap().r_c.unwrap()
        };
        let (a, b) = (at(1e-4), at(DEFAULT_CUT));
        assert!((a - b).abs() < 0.01 * b, "R_c {a} (cut 1e-4) vs {b} (1e-6)");
    }

    /// A second discretisation (fourth-order finite differences, 200 intervals) gives the
    /// neutral R of the critical mode to 1 %.
    #[test]
    fn finite_differences_confirm_the_threshold() {
        let l = layer(0.36, 0.071);
        let k = l.wavenumber(1);
        let neutral = |method, n| {
            let res = Resolution::new(method, n);
            stability::neutral_dissipation(0.36, 0.071, 1.0, k, res, 2.0, 1e3)
                .unwrap()
                .unwrap()
        };
        let cheb = neutral(Method::Chebyshev, 40);
        let fd = neutral(Method::FiniteDifference, 200);
        assert!(
            (cheb - fd).abs() < 0.01 * cheb,
            "Chebyshev {cheb} vs finite differences {fd}"
        );
    }

    /// The leading growth rate is negative just below R_c and positive just above it.
    #[test]
    fn growth_rate_changes_sign_at_the_threshold() {
        let l = layer(0.36, 0.071);
        let t = threshold(&l, Options::default()).unwrap();
        let (rc, k) = (t.r_c.unwrap(), l.wavenumber(t.mode.unwrap()));
        let res = Resolution::default();
        let below = stability::leading(0.36, 0.071, 0.95 * rc, 1.0, k, res).unwrap();
        let above = stability::leading(0.36, 0.071, 1.05 * rc, 1.0, k, res).unwrap();
        assert!(
            below.re < 0.0 && above.re > 0.0,
            "{below} at 0.95 R_c, {above} at 1.05 R_c"
        );
        // Exchange of stabilities: the onset is stationary (real lambda).
        assert_eq!(t.frequency, Some(0.0));
    }

    /// Khain & Meerson's small-F limit: R_c rises again as F -> 0 and the critical mode is the
    /// longest the box allows (the convection turns into the long-wave phase separation).
    #[test]
    fn small_froude_raises_the_threshold_at_the_longest_mode() {
        let (r001, m001) = r_c(0.01, 0.071, 40);
        let (r01, _) = r_c(0.1, 0.071, 40);
        let (r04, _) = r_c(0.4, 0.071, 40);
        assert!(
            r001 > r01 && r01 > r04,
            "R_c: {r001} (F=0.01), {r01} (0.1), {r04} (0.4)"
        );
        assert_eq!(m001, 1);
    }

    /// R_c grows with the Knudsen number (heat conduction and viscosity grow with K).
    #[test]
    fn threshold_grows_with_knudsen() {
        let (a, _) = r_c(0.36, 0.05, 40);
        let (b, _) = r_c(0.36, 0.071, 40);
        let (c, _) = r_c(0.36, 0.14, 40);
        assert!(a < b && b < c, "R_c: {a} (K=0.05), {b} (0.071), {c} (0.14)");
    }

    /// An elastic layer has no onset: with r_max below R_c the search reports none.
    #[test]
    fn no_onset_below_r_max() {
        let opts = Options {
            r_max: 1.0,
            ..Options::default()
        };
        let t = threshold(&layer(0.36, 0.071), opts).unwrap();
        assert_eq!((t.r_c, t.mode), (None, None));
    }
}
