//! The transport closure of the hydrodynamics in the theory's scaled units: pressure,
//! viscosities, heat-flux coefficients and collisional loss at a local (nu, theta), with their
//! partial derivatives, for the dilute gas of `super` or the Enskog gas of `super::enskog`.
//!
//! Scaled as in `super` (n by <n>, T by the base temperature): p = nu theta Z(phi),
//! shear and bulk viscosity theta^(1/2) eta*(phi), theta^(1/2) gamma*(phi) (the prefactor K/4
//! outside), heat flux q = -K [a theta' + b nu'] with a = theta^(1/2) kappa*(phi) and
//! b = theta^(3/2) mu*(phi) / nu, loss K R nu^2 theta^(3/2) chi(phi), and the contact density at
//! a hard wall nu Z(phi) (contact theorem), where phi = phi_mean nu. Dilute: Z = chi = eta* =
//! kappa* = 1, gamma* = mu* = 0.

use serde::Serialize;

use super::enskog;

/// Which transport coefficients the hydrodynamics uses.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Transport {
    /// Dilute elastic-limit Boltzmann coefficients (Khain & Meerson's model).
    Dilute,
    /// Enskog: Henderson's chi, Garzo & Dufty's coefficients at the local area fraction.
    Enskog {
        /// The layer's mean area fraction pi <n> sigma^2 / 4.
        area_fraction: f64,
        /// The disk-disk restitution r.
        restitution: f64,
        /// The factor on the heat-flux coefficients (kappa* and mu*): 1 is Enskog's own. Other
        /// values are a diagnostic (`theory threshold --heat-flux-factor`), not a model: how far
        /// R_c moves with a heat flux as the simulation measures it (docs/THEORY.md).
        #[serde(skip_serializing_if = "is_one")]
        heat_flux: f64,
    },
}

fn is_one(x: &f64) -> bool {
    *x == 1.0
}

impl Transport {
    pub fn name(&self) -> &'static str {
        match self {
            Transport::Dilute => "dilute",
            Transport::Enskog { .. } => "enskog",
        }
    }
}

/// The closure at one point: values and partial derivatives in nu (`_n`) and theta (`_t`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Local {
    pub p: f64,
    pub p_n: f64,
    pub p_t: f64,
    pub shear: f64,
    pub bulk: f64,
    pub a: f64,
    pub a_n: f64,
    pub a_t: f64,
    pub b: f64,
    pub b_n: f64,
    pub b_t: f64,
    /// Loss per unit R: nu^2 theta^(3/2) chi.
    pub loss: f64,
    pub loss_n: f64,
    pub loss_t: f64,
    /// Contact density at a hard wall, nu Z.
    pub wall: f64,
    pub wall_n: f64,
}

/// Step of the central differences in phi for the derivatives of eta*, kappa*, mu*: their
/// error is ~ h^2 |f'''| ~ 1e-10, far below the discretisation's.
const STEP: f64 = 1e-5;

impl Transport {
    /// The closure at (nu, theta); nu, theta > 0.
    pub fn local(&self, nu: f64, theta: f64) -> Local {
        let st = theta.sqrt();
        let t32 = theta * st;
        match *self {
            Transport::Dilute => Local {
                p: nu * theta,
                p_n: theta,
                p_t: nu,
                shear: st,
                bulk: 0.0,
                a: st,
                a_n: 0.0,
                a_t: 0.5 / st,
                b: 0.0,
                b_n: 0.0,
                b_t: 0.0,
                loss: nu * nu * t32,
                loss_n: 2.0 * nu * t32,
                loss_t: 1.5 * nu * nu * st,
                wall: nu,
                wall_n: 1.0,
            },
            Transport::Enskog {
                area_fraction,
                restitution: r,
                heat_flux: g,
            } => {
                let phi = area_fraction * nu;
                let chi = enskog::contact_value(phi);
                let dchi = enskog::contact_value_slope(phi);
                let z = enskog::pressure_factor(phi, r);
                // dZ/dphi = (1 + r)(chi + phi chi').
                let dz = (1.0 + r) * (chi + phi * dchi);
                let c = enskog::transport(phi, r);
                let h = STEP;
                let cp = enskog::transport(phi + h, r);
                let cm = enskog::transport((phi - h).max(0.0), r);
                let span = phi + h - (phi - h).max(0.0);
                let dk = (cp.conductivity - cm.conductivity) / span;
                let dm = (cp.density_heat - cm.density_heat) / span;
                let b = g * t32 * c.density_heat / nu;
                Local {
                    p: nu * theta * z,
                    p_n: theta * (z + phi * dz),
                    p_t: nu * z,
                    shear: st * c.shear,
                    bulk: st * c.bulk,
                    a: g * st * c.conductivity,
                    a_n: g * st * area_fraction * dk,
                    a_t: g * 0.5 * c.conductivity / st,
                    b,
                    b_n: g * t32 * (area_fraction * dm / nu - c.density_heat / (nu * nu)),
                    b_t: 1.5 * b / theta,
                    loss: nu * nu * t32 * chi,
                    loss_n: t32 * (2.0 * nu * chi + nu * nu * area_fraction * dchi),
                    loss_t: 1.5 * nu * nu * st * chi,
                    wall: nu * z,
                    wall_n: z + phi * dz,
                }
            }
        }
    }

    /// Whether nu keeps the gas below close packing (phi < 0.9; the theory's range).
    pub fn admits(&self, nu: f64) -> bool {
        match *self {
            Transport::Dilute => nu.is_finite() && nu > 0.0,
            Transport::Enskog { area_fraction, .. } => {
                nu.is_finite() && nu > 0.0 && area_fraction * nu < 0.9
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Enskog at zero area fraction and r = 1 is the dilute closure, bit for bit where the
    /// formulas reduce algebraically (all but the central differences, which vanish to 1e-10).
    #[test]
    fn enskog_at_zero_density_is_the_dilute_closure() {
        let e = Transport::Enskog {
            area_fraction: 0.0,
            restitution: 1.0,
            heat_flux: 1.0,
        };
        for (nu, th) in [(1.0, 1.0), (0.3, 2.5), (2.0, 0.4)] {
            let (a, b) = (e.local(nu, th), Transport::Dilute.local(nu, th));
            assert_eq!((a.p, a.p_n, a.p_t), (b.p, b.p_n, b.p_t));
            assert_eq!((a.shear, a.bulk, a.a, a.a_t), (b.shear, b.bulk, b.a, b.a_t));
            assert_eq!((a.loss, a.loss_t, a.wall), (b.loss, b.loss_t, b.wall));
            assert_eq!((a.b, a.b_t), (b.b, b.b_t));
            assert!(a.a_n.abs() < 1e-9 && a.b_n.abs() < 1e-9);
        }
    }

    /// The partial derivatives against central differences of the values (step 1e-6:
    /// truncation ~ 1e-12, round-off ~ 1e-10 relative).
    #[test]
    fn derivatives_match_differences() {
        let e = Transport::Enskog {
            area_fraction: 0.15,
            restitution: 0.9,
            heat_flux: 1.0,
        };
        let (nu, th) = (1.7, 0.8);
        let d = 1e-6;
        let (hi, lo) = (e.local(nu + d, th), e.local(nu - d, th));
        let (up, dn) = (e.local(nu, th + d), e.local(nu, th - d));
        let l = e.local(nu, th);
        let close = |x: f64, y: f64| (x - y).abs() < 1e-6 * (x.abs() + y.abs() + 1e-3);
        assert!(close(l.p_n, (hi.p - lo.p) / (2.0 * d)));
        assert!(close(l.p_t, (up.p - dn.p) / (2.0 * d)));
        assert!(close(l.a_n, (hi.a - lo.a) / (2.0 * d)));
        assert!(close(l.a_t, (up.a - dn.a) / (2.0 * d)));
        assert!(close(l.b_n, (hi.b - lo.b) / (2.0 * d)));
        assert!(close(l.b_t, (up.b - dn.b) / (2.0 * d)));
        assert!(close(l.loss_n, (hi.loss - lo.loss) / (2.0 * d)));
        assert!(close(l.loss_t, (up.loss - dn.loss) / (2.0 * d)));
        assert!(close(l.wall_n, (hi.wall - lo.wall) / (2.0 * d)));
    }

    /// The heat-flux factor scales the heat flux's coefficients and their derivatives, and
    /// nothing else.
    #[test]
    fn the_heat_flux_factor_scales_the_heat_flux_alone() {
        let at = |g: f64| {
            Transport::Enskog {
                area_fraction: 0.15,
                restitution: 0.95,
                heat_flux: g,
            }
            .local(1.3, 0.7)
        };
        let (one, g) = (at(1.0), at(1.16));
        let heat = |l: &Local| [l.a, l.a_n, l.a_t, l.b, l.b_n, l.b_t];
        for (x, y) in heat(&g).iter().zip(heat(&one)) {
            assert!(
                (x - 1.16 * y).abs() <= 1e-12 * y.abs(),
                "{x} against 1.16 x {y}"
            );
        }
        let rest = |l: &Local| {
            [
                l.p, l.p_n, l.p_t, l.shear, l.bulk, l.loss, l.loss_n, l.loss_t, l.wall, l.wall_n,
            ]
        };
        assert_eq!(rest(&g), rest(&one));
    }
}
