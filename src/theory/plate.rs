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

/// The plate's constants C(e) and W(e) (see the module's formula).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Plate {
    /// C(e): the gain per unit m <V^2>.
    pub gain: f64,
    /// W(e): the loss of an inelastic plate per unit T.
    pub loss: f64,
}

impl Plate {
    /// The plate of disk-plate restitution `e` (0 <= e <= 1).
    pub fn new(e: f64) -> Plate {
        let s = (2.0 * std::f64::consts::PI).sqrt();
        Plate {
            gain: (1.0 + e) * (1.0 + 3.0 * e) / (2.0 * s),
            loss: (1.0 - e * e) / s,
        }
    }

    /// J per unit length at contact density `n_w` and temperature `t`, for a plate of
    /// velocity amplitude `a_omega` and disks of mass `m`.
    pub fn injection(&self, n_w: f64, t: f64, a_omega: f64, m: f64) -> f64 {
        n_w * (t / m).sqrt() * (self.gain * m * a_omega * a_omega / 2.0 - self.loss * t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The phase- and flux-averaged energy gain per collision, integrated numerically over
    /// the Maxwellian and the plate's phase, against the closed form at small A omega / c:
    /// the remainder is O((A omega / c)^4) relative to the O((A omega / c)^2) gain.
    #[test]
    fn injection_matches_the_collision_integral() {
        let (m, t) = (1.0f64, 1.0f64);
        let c = (t / m).sqrt();
        for e in [1.0, 0.9, 0.5] {
            for a_omega in [0.02, 0.05] {
                // Rate density n f(u) (V - u) for u < V, energy change m/2 (u'^2 - u^2),
                // u' = (1 + e) V - e u; midpoint rule in u over [-8c, V] and 400 phases.
                let (nu, nph) = (4000, 400);
                let mut sum = 0.0;
                for p in 0..nph {
                    let v = a_omega
                        * (2.0 * std::f64::consts::PI * (p as f64 + 0.5) / nph as f64).cos();
                    let (lo, hi) = (-8.0 * c, v);
                    let du = (hi - lo) / nu as f64;
                    for i in 0..nu {
                        let u = lo + (i as f64 + 0.5) * du;
                        let f = (-u * u / (2.0 * c * c)).exp()
                            / ((2.0 * std::f64::consts::PI).sqrt() * c);
                        let up = (1.0 + e) * v - e * u;
                        sum += f * (v - u) * 0.5 * m * (up * up - u * u) * du;
                    }
                }
                let numeric = sum / nph as f64;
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
}
