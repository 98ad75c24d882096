//! The vibrating base z_b(t) = A sin(omega t + phase): its motion, the first contact of a disk's
//! parabola with it, and the collision rule.
//!
//! Contact search. With f(t) = z(t) - a - z_b(t) the gap between the disk's bottom and the base,
//! |f''| <= M = g + A omega^2 everywhere. From a point where f > 0, the parabola
//! f + f' h - M h^2 / 2 is a lower bound of f, so f has no root before the bound's first positive
//! root h*: stepping by h* can never skip a contact (it converges to the first root from the
//! left like a damped Newton iteration). Above the band the base can reach (z - a > A) the flight
//! is jumped over in closed form. Near a tangency the steps shrink; the search stops at a
//! horizon (the disk's next other event) or after `MAX_STEPS` steps, and then asks to be
//! re-run later (`BaseContact::Recheck`), so it never hangs. A gap below `CONTACT_TOL` is a
//! touch; an approaching disk's touch is then refined to the root of the gap, to round-off
//! (`refine_contact`), since at a grazing contact the gap closes slowly and the tolerance is
//! reached well before the root.

use super::flight::time_to_fall;

/// Gap below which the disk touches the base, in units of its radius.
pub const CONTACT_TOL: f64 = 1e-10;
/// Smallest relative speed (in units of A omega) with which a disk leaves a moving base.
pub const MIN_REBOUND: f64 = 1e-6;
/// The search gives up (and asks for a later re-check) after this many safe-advance steps.
pub const MAX_STEPS: usize = 400;
/// Steps allowed to refine a detected contact to the root of the gap (see `refine_contact`).
pub const MAX_REFINE: usize = 100;

/// A sinusoidally moving floor (A may be 0: a fixed floor at z = 0).
#[derive(Clone, Copy, Debug)]
pub struct VibratingBase {
    pub amplitude: f64,
    pub omega: f64,
    /// omega t + phase at the start of the current epoch (t = 0 there).
    pub phase: f64,
    pub restitution: f64,
}

/// Outcome of a contact search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BaseContact {
    /// The disk touches the base at this time, approaching it.
    At(f64),
    /// The search was cut short at this time (a near-tangency): search again from there.
    Recheck(f64),
    /// No contact before the horizon.
    None,
}

impl VibratingBase {
    #[inline]
    pub fn height(&self, t: f64) -> f64 {
        self.amplitude * (self.omega * t + self.phase).sin()
    }

    #[inline]
    pub fn velocity(&self, t: f64) -> f64 {
        self.amplitude * self.omega * (self.omega * t + self.phase).cos()
    }

    fn is_moving(&self) -> bool {
        self.amplitude != 0.0 && self.omega != 0.0
    }

    /// First contact after `t0` of a disk of radius `a` at height `z0` with vertical velocity
    /// `vz0` at `t0`, under gravity `g`, searched up to `horizon`.
    pub fn predict_disk_base(
        &self,
        z0: f64,
        vz0: f64,
        a: f64,
        g: f64,
        t0: f64,
        horizon: f64,
    ) -> BaseContact {
        self.search_disk_base(z0, vz0, a, g, t0, horizon).0
    }

    /// `predict_disk_base`, with the number of steps the search took (for the engine's tally).
    pub fn search_disk_base(
        &self,
        z0: f64,
        vz0: f64,
        a: f64,
        g: f64,
        t0: f64,
        horizon: f64,
    ) -> (BaseContact, usize) {
        if !self.is_moving() {
            // A fixed floor at z = 0: the parabola meets the plane in closed form.
            let contact = match time_to_fall(z0 - a, vz0, g) {
                Some(dt) if t0 + dt < horizon => BaseContact::At(t0 + dt),
                _ => BaseContact::None,
            };
            return (contact, 0);
        }
        let amp = self.amplitude.abs();
        let aw2 = amp * self.omega * self.omega;
        let m = g + aw2;
        let tol = CONTACT_TOL * a;
        let band_top = amp + a;
        // Relative speed below which a contact with a base accelerating into the disk counts as
        // one (the disk resting on a rising base).
        let resting = tol * self.omega;
        let mut t = t0;
        for step in 0..MAX_STEPS {
            if t >= horizon {
                return (BaseContact::None, step);
            }
            let dt = t - t0;
            let z = z0 + vz0 * dt - 0.5 * g * dt * dt;
            let vz = vz0 - g * dt;
            if z - band_top > tol {
                // Out of the base's reach: jump to where the flight comes down to the band.
                match time_to_fall(z - band_top, vz, g) {
                    Some(h) => {
                        t += h;
                        continue;
                    }
                    None => return (BaseContact::None, step + 1),
                }
            }
            let (s, c) = (self.omega * t + self.phase).sin_cos();
            let f = z - a - self.amplitude * s;
            let fp = vz - self.amplitude * self.omega * c;
            if f <= tol {
                // Touching: a contact if approaching, or if (nearly) at rest relative to the base
                // while the base accelerates into the disk; touching and separating is none.
                let fpp = -g + self.amplitude * self.omega * self.omega * s;
                if (-resting..=resting).contains(&fp) && fpp < 0.0 {
                    return (BaseContact::At(t), step + 1);
                }
                if fp < -resting {
                    // Approaching: the gap is below the tolerance but not yet zero (at a grazing
                    // contact it closes slowly, and the tolerance is reached well before the
                    // root); refined to round-off.
                    let root = self.refine_contact(t, z0, vz0, a, g, t0, m);
                    let contact = if root < horizon {
                        BaseContact::At(root)
                    } else {
                        BaseContact::None
                    };
                    return (contact, step + 1);
                }
            }
            let f = f.max(0.0);
            let root = (fp * fp + 2.0 * m * f).sqrt();
            let h = if fp > 0.0 {
                (fp + root) / m
            } else {
                2.0 * f / (root - fp)
            };
            // NOTE: at an exact tangency (f = f' = 0) the bound gives h = 0; the minimum step
            // lets the search move on, and over it the gap can shrink by at most
            // M h^2 / 2 ~ 1e-26, far below CONTACT_TOL.
            let h_min = 1e-12 / self.omega;
            t += if h.is_nan() { h_min } else { h.max(h_min) };
        }
        let contact = if t >= horizon {
            BaseContact::None
        } else {
            BaseContact::Recheck(t)
        };
        (contact, MAX_STEPS)
    }

    /// From a time `t` at which the disk approaches the base with a gap below the contact
    /// tolerance, the root of the gap to round-off: safe-advance steps (which never pass the
    /// root) until a step no longer moves the time or the gap is no longer positive. A disk that
    /// passes within the tolerance without reaching the base (its gap turns to opening first)
    /// touches it at the last time it was still approaching.
    // NOTE: safe advance converges like Newton's method at a transversal contact (a step or
    // two from the tolerance) and linearly, by a factor of at most about 0.6 per step, at an
    // exact tangency; `MAX_REFINE` steps reach round-off from the tolerance in every case.
    #[allow(clippy::too_many_arguments)]
    fn refine_contact(&self, t: f64, z0: f64, vz0: f64, a: f64, g: f64, t0: f64, m: f64) -> f64 {
        let gap = |t: f64| {
            let dt = t - t0;
            let z = z0 + vz0 * dt - 0.5 * g * dt * dt;
            let vz = vz0 - g * dt;
            let (s, c) = (self.omega * t + self.phase).sin_cos();
            (
                z - a - self.amplitude * s,
                vz - self.amplitude * self.omega * c,
            )
        };
        let mut t = t;
        let (mut f, mut fp) = gap(t);
        for _ in 0..MAX_REFINE {
            if !(f > 0.0) {
                break;
            }
            let root = (fp * fp + 2.0 * m * f).sqrt();
            let next = t + 2.0 * f / (root - fp);
            if !(next > t) {
                break;
            }
            let (f_next, fp_next) = gap(next);
            if f_next > 0.0 && fp_next >= 0.0 {
                // Closest approach passed without a root: touching at the tolerance.
                break;
            }
            (t, f, fp) = (next, f_next, fp_next);
        }
        t
    }

    /// Vertical velocity after a collision at time `t` of a disk of radius `a` moving at `vz`,
    /// under gravity `g`: the relative velocity reverses (times the restitution) in the base's
    /// frame. The disk always leaves with at least `min_rebound(a, g)` relative speed: a disk
    /// resting on the floor (or on a base accelerating into it) then hops at the contact
    /// tolerance instead of colliding again at the same instant, and a disk settling on a lossy
    /// floor ends in such hops instead of an endless (Zeno) sequence of ever smaller bounces.
    #[inline]
    pub fn collide(&self, t: f64, vz: f64, a: f64, g: f64) -> f64 {
        let vb = self.velocity(t);
        let u = vz - vb;
        let out = if u < 0.0 { -self.restitution * u } else { 0.0 };
        vb + out.max(self.min_rebound(a, g))
    }

    /// The smallest relative speed with which a disk leaves the floor: `MIN_REBOUND` A omega,
    /// or the speed of a hop to the contact tolerance, sqrt(2 g CONTACT_TOL a), if larger.
    pub fn min_rebound(&self, a: f64, g: f64) -> f64 {
        let moving = if self.is_moving() {
            MIN_REBOUND * self.amplitude.abs() * self.omega
        } else {
            0.0
        };
        moving.max((2.0 * g * CONTACT_TOL * a).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first contact by brute force: march in tiny steps and bisect the first sign change.
    fn brute_force(
        b: &VibratingBase,
        z0: f64,
        vz0: f64,
        a: f64,
        g: f64,
        t_end: f64,
    ) -> Option<f64> {
        let gap = |t: f64| z0 + vz0 * t - 0.5 * g * t * t - a - b.height(t);
        let n = 2_000_000;
        let dt = t_end / n as f64;
        let mut prev = gap(0.0);
        for k in 1..=n {
            let t = k as f64 * dt;
            let cur = gap(t);
            if prev > 0.0 && cur <= 0.0 {
                let (mut lo, mut hi) = (t - dt, t);
                for _ in 0..80 {
                    let mid = 0.5 * (lo + hi);
                    if gap(mid) > 0.0 {
                        lo = mid
                    } else {
                        hi = mid
                    }
                }
                return Some(lo);
            }
            prev = cur;
        }
        None
    }

    fn base() -> VibratingBase {
        VibratingBase {
            amplitude: 0.5,
            omega: 50.0,
            phase: 0.3,
            restitution: 1.0,
        }
    }

    fn contact(b: &VibratingBase, z0: f64, vz0: f64, g: f64) -> Option<f64> {
        match b.predict_disk_base(z0, vz0, 0.5, g, 0.0, 10.0) {
            BaseContact::At(t) => Some(t),
            BaseContact::Recheck(t) => panic!("recheck at {t}"),
            BaseContact::None => None,
        }
    }

    #[test]
    fn drop_onto_moving_base_matches_brute_force() {
        let b = base();
        for &(z0, vz0, g) in &[
            (5.0, 0.0, 1.0),
            (3.0, 4.0, 1.0),
            (1.2, -0.3, 1.0),
            (20.0, -10.0, 28.0),
            (2.0, 0.0, 300.0),
            (1.01, 0.1, 1.0),
        ] {
            let exact = brute_force(&b, z0, vz0, 0.5, g, 10.0).unwrap();
            let t = contact(&b, z0, vz0, g).unwrap();
            // Bisection of the same gap to round-off: a refined contact agrees to 1e-12.
            assert!(
                (t - exact).abs() < 1e-12,
                "z0={z0} vz0={vz0} g={g}: {t} vs brute force {exact}"
            );
        }
    }

    #[test]
    fn never_skips_an_early_shallow_contact() {
        // A disk skimming just above the crest: brute force finds the first touch; the search
        // must find the same one and not a later, deeper one.
        let b = VibratingBase {
            amplitude: 0.5,
            omega: 50.0,
            phase: 0.0,
            restitution: 1.0,
        };
        // Crest at t = pi/100: base height 0.5. The disk's bottom passes 1e-6 below the crest.
        let tc = std::f64::consts::PI / 100.0;
        let (g, vz_at) = (1.0, 0.0);
        let z_at = 0.5 + 0.5 - 1e-6;
        let z0 = z_at - vz_at * tc - 0.5 * g * tc * tc;
        let vz0 = vz_at + g * tc;
        let exact = brute_force(&b, z0, vz0, 0.5, g, 1.0).unwrap();
        let t = contact(&b, z0, vz0, g).unwrap();
        assert!((t - exact).abs() < 1e-9, "{t} vs {exact}");
        assert!(t < tc + 0.01);
    }

    /// A disk whose apex (at the crest's instant) passes `depth` below the crest of the base
    /// (A = 0.5, omega = 50, phase 0, g = 1, radius 0.5): its start (z0, vz0) at t = 0, and the
    /// first root of the gap to ~1e-20 from the series of the gap about the crest.
    fn under_the_crest(depth: f64) -> (f64, f64, f64) {
        let (amp, omega, g) = (0.5, 50.0, 1.0);
        // The crest (and the apex) at t_c = pi / (2 omega); g = 1 makes vz0 = g t_c exact.
        let tc = std::f64::consts::PI / 100.0;
        let vz0 = g * tc;
        let z0 = 1.0 - depth - 0.5 * tc * tc;
        // The depth the disk really passes at (z0 rounded): 1 - z0 - t_c^2 / 2, with t_c^2 as
        // an exact sum of two doubles (Sterbenz: 1 - z0 and its difference with t_c^2 / 2 are
        // exact).
        let p = tc * tc;
        let e = tc.mul_add(tc, -p);
        let delta = ((1.0 - z0) - 0.5 * p) - 0.5 * e;
        // The gap at s = t - t_c: -delta + c s^2 - d s^4 + O(A omega^6 s^6) (~1e-29 here), with
        // c = (A omega^2 - g) / 2 and d = A omega^4 / 24; its smaller root in s^2, stably.
        let c = 0.5 * (amp * omega * omega - g);
        let d = amp * omega.powi(4) / 24.0;
        let x = 2.0 * delta / (c + (c * c - 4.0 * d * delta).sqrt());
        (z0, vz0, tc - x.sqrt())
    }

    #[test]
    fn grazing_contact_under_the_crest_is_refined_to_round_off() {
        // The case of a disk whose apex is 1e-10 below the crest: the gap falls below the
        // contact tolerance ~1e-7 before the root; refined, the contact is the root to 1e-12.
        let b = VibratingBase {
            amplitude: 0.5,
            omega: 50.0,
            phase: 0.0,
            restitution: 1.0,
        };
        for depth in [1e-10, 3e-10, 1e-9, 1e-8] {
            let (z0, vz0, exact) = under_the_crest(depth);
            let t = contact(&b, z0, vz0, 1.0).unwrap();
            assert!(
                (t - exact).abs() < 1e-12,
                "depth {depth:e}: {t} vs the series' root {exact}, off by {:e}",
                t - exact
            );
        }
    }

    #[test]
    fn passing_within_the_tolerance_above_the_crest_touches_at_closest_approach() {
        // Apex 1e-11 above the crest: the gap never reaches 0 but stays below the tolerance
        // (5e-11 for a radius of 0.5) near the crest: a touch, at most a step past the crest.
        let b = VibratingBase {
            amplitude: 0.5,
            omega: 50.0,
            phase: 0.0,
            restitution: 1.0,
        };
        let (z0, vz0, _) = under_the_crest(-1e-11);
        let tc = std::f64::consts::PI / 100.0;
        let t = contact(&b, z0, vz0, 1.0).unwrap();
        assert!((t - tc).abs() < 1e-6, "{t} vs the crest at {tc}");
    }

    #[test]
    fn grazing_the_crest_from_above_is_no_contact() {
        // Apex 1e-10 above the crest at the crest's instant, the disk then falls away slower
        // than the base: the first contact is much later, on the base's next rise.
        let b = VibratingBase {
            amplitude: 0.5,
            omega: 50.0,
            phase: 0.0,
            restitution: 1.0,
        };
        let tc = std::f64::consts::PI / 100.0;
        let g = 1.0;
        let z_apex = 0.5 + 0.5 + 1e-10;
        let z0 = z_apex - 0.5 * g * tc * tc;
        let vz0 = g * tc;
        let exact = brute_force(&b, z0, vz0, 0.5, g, 2.0);
        let t = contact(&b, z0, vz0, g);
        assert!(t.unwrap() > tc + 0.05, "no contact at the crest");
        assert!((t.unwrap() - exact.unwrap()).abs() < 1e-8);
    }

    #[test]
    fn disk_resting_on_rising_base_is_hit_now() {
        let b = VibratingBase {
            amplitude: 0.5,
            omega: 50.0,
            phase: 0.0,
            restitution: 1.0,
        };
        // Base at z = 0 moving up at A omega = 25; disk at rest on it.
        assert_eq!(contact(&b, 0.5, 0.0, 1.0), Some(0.0));
        // Elastic in the base frame: the disk leaves at 2 v_b.
        assert!((b.collide(0.0, 0.0, 0.5, 1.0) - 50.0).abs() < 1e-12);
    }

    #[test]
    fn disk_on_the_crest_of_a_falling_base_is_left_behind() {
        // At the crest the base has zero velocity and accelerates down at A omega^2 >> g.
        let b = VibratingBase {
            amplitude: 0.5,
            omega: 50.0,
            phase: std::f64::consts::FRAC_PI_2,
            restitution: 1.0,
        };
        let t = contact(&b, 1.0, 0.0, 1.0).unwrap();
        let exact = brute_force(&b, 1.0 + 1e-13, 0.0, 0.5, 1.0, 3.0).unwrap();
        assert!(t > 0.05 && (t - exact).abs() < 1e-7, "{t} vs {exact}");
    }

    #[test]
    fn fixed_floor_is_closed_form() {
        let b = VibratingBase {
            amplitude: 0.0,
            omega: 0.0,
            phase: 0.0,
            restitution: 1.0,
        };
        assert_eq!(
            b.predict_disk_base(2.5, 0.0, 0.5, 2.0, 1.0, 10.0),
            BaseContact::At(1.0 + 2.0f64.sqrt())
        );
        assert_eq!(
            b.predict_disk_base(2.5, 0.0, 0.5, 0.0, 1.0, 10.0),
            BaseContact::None
        );
    }

    #[test]
    fn horizon_cuts_the_search() {
        let b = base();
        assert_eq!(
            b.predict_disk_base(50.0, 0.0, 0.5, 1.0, 0.0, 1.0),
            BaseContact::None
        );
    }
}
