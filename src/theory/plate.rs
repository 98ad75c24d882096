//! The energy a sinusoidally vibrating plate feeds into the gas above it: the flux boundary
//! condition of the base (derivation in docs/THEORY.md, "The vibrating base").
//!
//! A plate moving at V(t) = A omega cos(omega t), hit by disks of the Maxwellian of
//! temperature T and contact density n_w at the plate, with disk-plate restitution e (the normal
//! relative velocity reverses times e; tangential velocity kept), injects per unit time and
//! length, to second order in A omega / (T / m)^(1/2) and averaged over the phase:
//!   J = n_w (T / m)^(1/2) [ C(e) m <V^2> - W(e) T ],   <V^2> = (A omega)^2 / 2,
//!   C(e) = (1 + e)(1 + 3 e) / (2 (2 pi)^(1/2)),        W(e) = (1 - e^2) / (2 pi)^(1/2).
//! Assumptions: A much smaller than the mean free path and the scale heights (the plate sits at
//! z = 0 for the gas, only its velocity matters), A omega << (T / m)^(1/2) (the expansion), a
//! Maxwellian at the plate. For e = 1 this is the power of S. McNamara and S. Luding,
//! Phys. Rev. E 58, 813 (1998) and V. Kumaran, J. Fluid Mech. 364, 163 (1998) in 2D, and the
//! one `validate::theory::vibrated_layer_temperature` checks against MD (docs/VALIDATION.md §5).
//!
//! Without the expansion ([`Injection::Exact`]; docs/THEORY.md, "The vibrating base"): with
//! w = V - u > 0 the approach speed, a collision changes the energy by
//! (m/2)(1 + e)[2 V w - (1 - e) w^2], so that
//!   J = n_w (T / m)^(1/2) T j(tau),  j = (1 + e)/2 < 2 s K_2(s) - (1 - e) K_3(s) >,
//! s = V / (T / m)^(1/2) = (2 / tau)^(1/2) cos(phase), tau = T / T_ref, T_ref = m (A omega)^2 / 2,
//! and K_k(s) = int_0^inf x^k phi(x - s) dx the moments of the Gaussian cut at the plate:
//!   K_1 = phi + s Phi,  K_2 = (1 + s^2) Phi + s phi,  K_3 = (s^2 + 2) phi + (3 s + s^3) Phi
//! (phi, Phi the standard normal density and distribution at s). To second order in s this is
//! C(e) / tau - W(e), the expansion.

/// How the plate's injection is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Injection {
    /// To second order in A omega / (T / m)^(1/2): C(e) / tau - W(e).
    Expansion,
    /// The collision integral over the Maxwellian and the phase, without expansion.
    Exact,
}

/// The plate's constants C(e) and W(e) (see the module's formula), and how its injection is
/// computed.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Plate {
    /// C(e): the gain per unit m <V^2>.
    pub gain: f64,
    /// W(e): the loss of an inelastic plate per unit T.
    pub loss: f64,
    /// e, the disk-plate restitution.
    pub restitution: f64,
    pub injection: Injection,
}

/// Phases of the plate's half period in the exact injection's average (midpoints): the
/// integrand is smooth and periodic, so the rule converges exponentially once it resolves the
/// phases near V = 0 (a width of about 1 / s_max, s_max = A omega / (T / m)^(1/2)), for
/// s_max up to a few tens (test `exact_injection_is_the_collision_integral_at_any_amplitude`
/// checks up to 3).
const PHASES: usize = 256;

impl Plate {
    /// The plate of disk-plate restitution `e` (0 <= e <= 1), with the expansion's injection.
    pub fn new(e: f64) -> Plate {
        let s = (2.0 * std::f64::consts::PI).sqrt();
        Plate {
            gain: (1.0 + e) * (1.0 + 3.0 * e) / (2.0 * s),
            loss: (1.0 - e * e) / s,
            restitution: e,
            injection: Injection::Expansion,
        }
    }

    /// The same plate with the exact injection.
    pub fn exact(self) -> Plate {
        Plate {
            injection: Injection::Exact,
            ..self
        }
    }

    /// The scaled injection j(tau) = J / (n_w (T / m)^(1/2) T) at tau = T / T_ref, and its
    /// derivative tau dj / dtau (finite for a plate at rest, tau = inf).
    pub fn scaled(&self, tau: f64) -> (f64, f64) {
        match self.injection {
            Injection::Expansion => (self.gain / tau - self.loss, -self.gain / tau),
            Injection::Exact => exact_scaled(self.restitution, tau),
        }
    }

    /// The tau at which j(tau) = `target`, if one does: j falls with tau (test
    /// `the_scaled_injection_falls_with_the_gas_temperature`), from +inf at tau -> 0 to -W(e).
    pub fn tau_for(&self, target: f64) -> Option<f64> {
        match self.injection {
            Injection::Expansion => Some(self.gain / (target + self.loss)).filter(|t| *t > 0.0),
            Injection::Exact => {
                let f = |x: f64| exact_scaled(self.restitution, x.exp()).0 - target;
                let (mut lo, mut hi) = (-60.0f64, 60.0f64);
                if !(f(lo) > 0.0 && f(hi) < 0.0) {
                    return None;
                }
                for _ in 0..64 {
                    let mid = 0.5 * (lo + hi);
                    if f(mid) > 0.0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                Some((0.5 * (lo + hi)).exp())
            }
        }
    }

    /// J per unit length at contact density `n_w` and temperature `t`, for a plate of
    /// velocity amplitude `a_omega` and disks of mass `m`.
    pub fn injection(&self, n_w: f64, t: f64, a_omega: f64, m: f64) -> f64 {
        let t_ref = m * a_omega * a_omega / 2.0;
        n_w * (t / m).sqrt() * t * self.scaled(t / t_ref).0
    }
}

/// The exact j(tau) and tau dj / dtau of restitution `e` (the module's formula).
fn exact_scaled(e: f64, tau: f64) -> (f64, f64) {
    let amplitude = (2.0 / tau).sqrt();
    let (mut j, mut dj) = (0.0, 0.0);
    for k in 0..PHASES {
        let s = amplitude * (std::f64::consts::PI * (k as f64 + 0.5) / PHASES as f64).cos();
        let phi = (-0.5 * s * s).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let cdf = 0.5 * libm::erfc(-s / std::f64::consts::SQRT_2);
        let k1 = phi + s * cdf;
        let k2 = (1.0 + s * s) * cdf + s * phi;
        let k3 = (s * s + 2.0) * phi + (3.0 * s + s * s * s) * cdf;
        j += 2.0 * s * k2 - (1.0 - e) * k3;
        // d/ds of the bracket ((K_3)' = 3 K_2, (K_2)' = 2 K_1), times tau ds/dtau = -s / 2.
        dj += ((3.0 * e - 1.0) * k2 + 4.0 * s * k1) * (-0.5 * s);
    }
    let norm = (1.0 + e) / 2.0 / PHASES as f64;
    (j * norm, dj * norm)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The phase- and flux-averaged energy gain per unit time and length at unit density,
    /// integrated numerically over the Maxwellian and the plate's phase: rate density
    /// n f(u) (V - u) for u < V, energy change m/2 (u'^2 - u^2), u' = (1 + e) V - e u; midpoint
    /// rule in u over [-8c, V] and in the phase.
    fn collision_integral(e: f64, a_omega: f64, t: f64, m: f64) -> f64 {
        let c = (t / m).sqrt();
        let (nu, nph) = (4000, 400);
        let mut sum = 0.0;
        for p in 0..nph {
            let v = a_omega * (2.0 * std::f64::consts::PI * (p as f64 + 0.5) / nph as f64).cos();
            let (lo, hi) = (-8.0 * c, v);
            let du = (hi - lo) / nu as f64;
            for i in 0..nu {
                let u = lo + (i as f64 + 0.5) * du;
                let f = (-u * u / (2.0 * c * c)).exp() / ((2.0 * std::f64::consts::PI).sqrt() * c);
                let up = (1.0 + e) * v - e * u;
                sum += f * (v - u) * 0.5 * m * (up * up - u * u) * du;
            }
        }
        sum / nph as f64
    }

    /// The expansion against the collision integral at small A omega / c: the remainder is
    /// O((A omega / c)^4) relative to the O((A omega / c)^2) gain.
    #[test]
    fn injection_matches_the_collision_integral() {
        let (m, t) = (1.0f64, 1.0f64);
        let c = (t / m).sqrt();
        for e in [1.0, 0.9, 0.5] {
            for a_omega in [0.02, 0.05] {
                let numeric = collision_integral(e, a_omega, t, m);
                let closed = Plate::new(e).injection(1.0, t, a_omega, m);
                let gain = Plate::new(e).gain * m * a_omega * a_omega / 2.0 * c;
                // O((A omega / c)^4) from the expansion, plus the quadrature's ~1e-6 relative.
                let tol = 2.0 * (a_omega / c).powi(2) * gain + 1e-6 * closed.abs();
                assert!(
                    (numeric - closed).abs() < tol,
                    "e={e} A w={a_omega}: {numeric} vs {closed}"
                );
            }
        }
        // An elastic plate: 2 m (A omega)^2 n sqrt(T / (2 pi m)) (docs/VALIDATION.md §5).
        let j = Plate::new(1.0).injection(0.3, 2.0, 0.7, 1.5);
        let vv = 2.0 * 1.5 * 0.49 * 0.3 * (2.0 / (2.0 * std::f64::consts::PI * 1.5)).sqrt();
        assert!((j - vv).abs() < 1e-14 * vv);
    }

    /// The exact injection is the collision integral at every amplitude, from the expansion's
    /// range to a plate three times faster than the gas's thermal speed, where the expansion
    /// is off by a large factor.
    #[test]
    fn exact_injection_is_the_collision_integral_at_any_amplitude() {
        let (m, t) = (1.3f64, 0.7f64);
        let c = (t / m).sqrt();
        for e in [1.0, 0.9, 0.5] {
            for ratio in [0.05, 0.3, 0.66, 1.0, 3.0] {
                let a_omega = ratio * c;
                let numeric = collision_integral(e, a_omega, t, m);
                let exact = Plate::new(e).exact().injection(0.4, t, a_omega, m) / 0.4;
                assert!(
                    (numeric - exact).abs() < 2e-5 * numeric.abs().max(1e-3 * t * c),
                    "e={e} A w / c={ratio}: {numeric} vs {exact}"
                );
            }
        }
        // A plate at rest: only the inelastic plate's loss, - W T n (T / m)^(1/2).
        let p = Plate::new(0.7).exact();
        let still = p.injection(0.5, t, 0.0, m);
        assert!((still + p.loss * t * 0.5 * c).abs() < 1e-14 * p.loss * t * c);
    }

    /// The exact injection tends to the expansion: halving A omega / c divides their
    /// difference by about 16 (fourth order, against the gain's second).
    #[test]
    fn exact_injection_tends_to_the_expansion_at_fourth_order() {
        for e in [1.0, 0.8] {
            let p = Plate::new(e);
            // s = (2 / tau)^(1/2) cos(phase): amplitudes 0.2 and 0.1 at one gas temperature.
            let gap = |a: f64| {
                let tau = 2.0 / (a * a);
                (p.exact().scaled(tau).0 - p.scaled(tau).0).abs()
            };
            let ratio = gap(0.2) / gap(0.1);
            assert!((14.0..18.0).contains(&ratio), "e={e}: {ratio}");
        }
    }

    /// j(tau) falls with tau for either injection, its derivative is the finite difference,
    /// and `tau_for` inverts it.
    #[test]
    fn the_scaled_injection_falls_with_the_gas_temperature() {
        for e in [1.0, 0.9, 0.5, 0.0] {
            for p in [Plate::new(e), Plate::new(e).exact()] {
                let mut last = f64::INFINITY;
                for k in -40..=40 {
                    let tau = (k as f64 * 0.25).exp();
                    let (j, dj) = p.scaled(tau);
                    assert!(j < last, "{p:?} tau={tau}: {j} after {last}");
                    last = j;
                    let h = 1e-5 * tau;
                    let fd = tau * (p.scaled(tau + h).0 - p.scaled(tau - h).0) / (2.0 * h);
                    // Absolute: the difference of two j of order 1 carries their rounding.
                    assert!((dj - fd).abs() < 1e-6 * fd.abs() + 1e-9, "{p:?} tau={tau}");
                    if j > -p.loss {
                        let back = p.tau_for(j).unwrap();
                        assert!((back / tau - 1.0).abs() < 1e-9, "{p:?} tau={tau}: {back}");
                    }
                }
                assert_eq!(p.tau_for(-p.loss - 1e-3), None);
            }
        }
    }
}
