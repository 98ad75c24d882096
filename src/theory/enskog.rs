//! Dense-gas (Enskog) ingredients for smooth inelastic hard disks (d = 2): the pair correlation
//! at contact, the equation of state, the cooling-rate factor and the Navier-Stokes transport
//! coefficients, each relative to its dilute elastic value. Pure functions of the local area
//! fraction phi = pi n sigma^2 / 4 and the restitution r; sources in docs/THEORY.md.
//!
//! Transport: V. Garzo and J. W. Dufty, "Dense fluid transport for inelastic hard spheres",
//! Phys. Rev. E 59, 5895 (1999), standard first Sonine approximation in d dimensions, here at
//! d = 2 and with the fourth cumulant a2 of the homogeneous cooling state set to 0 (the
//! Maxwellian reference; |a2| < 0.02 for r > 0.95, van Noije & Ernst 1998). Its dilute limit
//! is Brey, Dufty, Kim and Santos, Phys. Rev. E 58, 4638 (1998); its elastic limit is the
//! Enskog theory of the hard-disk fluid (D. M. Gass, J. Chem. Phys. 54, 1898 (1971)).
//!
//! Units: eta_0 = (1 / (2 sigma)) (m T / pi)^(1/2) and kappa_0 = (2 / sigma) (T / (pi m))^(1/2)
//! (the dilute elastic disks' values, those of `super`); mu is given as n mu / (T kappa_0).
//! The cooling-rate reference is nu_0 = n T / eta_0 = 2 sqrt(pi) n sigma (T / m)^(1/2).

use std::f64::consts::PI;

/// Henderson's pair correlation at contact for hard disks, chi = (1 - 7 phi / 16) / (1 - phi)^2
/// (D. Henderson, Mol. Phys. 30, 971 (1975); it follows from his equation of state
/// Z = (1 + phi^2 / 8) / (1 - phi)^2 through Z = 1 + 2 phi chi). Its virial series
/// 1 + (25/16) phi + ... has the exact second and third virial coefficients of disks to 0.2 %.
pub fn contact_value(phi: f64) -> f64 {
    (1.0 - 7.0 * phi / 16.0) / ((1.0 - phi) * (1.0 - phi))
}

/// d chi / d phi of [`contact_value`]: (25/16 - 7 phi / 16) / (1 - phi)^3.
pub fn contact_value_slope(phi: f64) -> f64 {
    (25.0 - 7.0 * phi) / (16.0 * (1.0 - phi).powi(3))
}

/// The Enskog equation of state of inelastic disks, p = n T Z with Z = 1 + (1 + r) phi chi
/// (Garzo & Dufty 1999, eq. 3.12 at d = 2: the collisional transfer of momentum carries the
/// factor (1 + r) / 2 of the elastic virial 2 phi chi).
pub fn pressure_factor(phi: f64, r: f64) -> f64 {
    1.0 + (1.0 + r) * phi * contact_value(phi)
}

/// The dimensionless cooling rate zeta* = zeta / nu_0 = (1 - r^2) chi / 2 (d = 2, a2 = 0):
/// the dilute rate times chi. (The theory's loss keeps the dilute model's first order in
/// 1 - r, see `super`; the factor chi is what the dense gas adds.)
pub fn cooling_rate(phi: f64, r: f64) -> f64 {
    (1.0 - r * r) * contact_value(phi) / 2.0
}

/// The transport coefficients at (phi, r), each relative to its dilute elastic value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coefficients {
    /// eta / eta_0, shear viscosity (kinetic and collisional transfer).
    pub shear: f64,
    /// gamma / eta_0, bulk viscosity (collisional only; 0 in the dilute limit).
    pub bulk: f64,
    /// kappa / kappa_0, heat conductivity.
    pub conductivity: f64,
    /// n mu / (T kappa_0), the coefficient of the density gradient in the heat flux
    /// q = -kappa grad T - mu grad n (0 for elastic disks).
    pub density_heat: f64,
}

/// Garzo & Dufty's first Sonine coefficients at d = 2, a2 = 0:
///   nu_eta* = chi (7 - 3 r)(1 + r) / 8,   nu_kappa* = chi (1 + r) [1/2 + (15/8)(1 - r)] / 2,
///   eta_k* = [1 - (1 + r)(1 - 3 r) phi chi / 4] / (nu_eta* - zeta*/2),
///   eta*   = eta_k* [1 + (1 + r) phi chi / 2] + gamma* / 2,   gamma* = (8/pi) (1 + r) phi^2 chi,
///   kappa_k* = [1 + (3/8)(1 + r)^2 (2 r - 1) phi chi] / (2 (nu_kappa* - 2 zeta*)),
///   kappa* = kappa_k* [1 + (3/4)(1 + r) phi chi] + (2/pi)(1 + r) phi^2 chi,
///   mu_k* = 2 [zeta* kappa_k* (1 + phi dln chi) - (3/8) r (1 - r^2) phi chi (1 + phi dln chi / 2)]
///           / (2 nu_kappa* - 3 zeta*),
///   mu*    = mu_k* [1 + (3/4)(1 + r) phi chi],
/// with dln chi = d ln chi / d phi. Elastic (r = 1): Gass's 1/chi + 2 phi + (1 + 8/pi) phi^2 chi
/// and 1/chi + 3 phi + (9/4 + 4/pi) phi^2 chi, mu = 0; dilute (phi = 0): BDKS's
/// 1 / (nu_eta* - zeta*/2), (1/2) / (nu_kappa* - 2 zeta*) and 2 zeta* kappa* / (2 nu_kappa* - 3 zeta*).
pub fn transport(phi: f64, r: f64) -> Coefficients {
    let chi = contact_value(phi);
    let dln = contact_value_slope(phi) / chi;
    let pc = phi * chi;
    let zeta = cooling_rate(phi, r);
    let nu_eta = chi * (7.0 - 3.0 * r) * (1.0 + r) / 8.0;
    let nu_kappa = chi * (1.0 + r) * (0.5 + 15.0 / 8.0 * (1.0 - r)) / 2.0;
    let eta_k = (1.0 - (1.0 + r) * (1.0 - 3.0 * r) * pc / 4.0) / (nu_eta - zeta / 2.0);
    let bulk = 8.0 / PI * (1.0 + r) * phi * pc;
    let shear = eta_k * (1.0 + (1.0 + r) * pc / 2.0) + bulk / 2.0;
    let kappa_k = (1.0 + 3.0 / 8.0 * (1.0 + r).powi(2) * (2.0 * r - 1.0) * pc)
        / (2.0 * (nu_kappa - 2.0 * zeta));
    let transfer = 1.0 + 0.75 * (1.0 + r) * pc;
    let conductivity = kappa_k * transfer + 2.0 / PI * (1.0 + r) * phi * pc;
    let mu_k = 2.0
        * (zeta * kappa_k * (1.0 + phi * dln)
            - 3.0 / 8.0 * r * (1.0 - r * r) * pc * (1.0 + phi * dln / 2.0))
        / (2.0 * nu_kappa - 3.0 * zeta);
    Coefficients {
        shear,
        bulk,
        conductivity,
        density_heat: mu_k * transfer,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dilute elastic limit is the present model's, bit for bit: eta = eta_0, kappa =
    /// kappa_0, no bulk viscosity, no mu, chi = 1, Z = 1.
    #[test]
    fn dilute_elastic_limit_is_exact() {
        let c = transport(0.0, 1.0);
        assert_eq!(
            c,
            Coefficients {
                shear: 1.0,
                bulk: 0.0,
                conductivity: 1.0,
                density_heat: 0.0
            }
        );
        assert_eq!(contact_value(0.0), 1.0);
        assert_eq!(pressure_factor(0.0, 0.9), 1.0);
        assert_eq!(cooling_rate(0.0, 1.0), 0.0);
    }

    /// Henderson's chi against the exact virial coefficients of hard disks: Z = 1 + 2 phi chi
    /// = 1 + 2 phi + 4 (B3/B2^2) phi^2 + 8 (B4/B2^3) phi^3 + ..., with B3/B2^2 = 4/3 - sqrt(3)/pi
    /// and B4/B2^3 = 2 - 9 sqrt(3) / (2 pi) + 10 / pi^2 (Rowlinson; Hemmer 1964). Henderson's
    /// series 1 + 2 phi + (25/8) phi^2 + (17/4) phi^3 is within 0.1 % and 0.2 % of them.
    #[test]
    fn henderson_matches_the_exact_virial_coefficients() {
        let b3 = 4.0 / 3.0 - 3.0f64.sqrt() / PI;
        let b4 = 2.0 - 4.5 * 3f64.sqrt() / PI + 10.0 / (PI * PI);
        // Taylor coefficients of chi by finite differences at phi = 0 (exact polynomial
        // identity: chi = 1 + (25/16) phi + (17/8) phi^2 + O(phi^3)).
        let c1 = contact_value_slope(0.0);
        assert_eq!(c1, 25.0 / 16.0);
        let z2 = 2.0 * c1; // phi^2 coefficient of Z
        assert!(
            (z2 - 4.0 * b3).abs() < 1.5e-3 * 4.0 * b3,
            "{z2} vs {}",
            4.0 * b3
        );
        let h = 1e-3;
        let c2 = (contact_value(h) - 2.0 * contact_value(0.0) + contact_value(-h)) / (2.0 * h * h);
        let z3 = 2.0 * c2;
        assert!(
            (z3 - 8.0 * b4).abs() < 2.5e-3 * 8.0 * b4,
            "{z3} vs {}",
            8.0 * b4
        );
        // The slope formula against a central difference (error ~ h^2 chi''' / 6).
        for phi in [0.1, 0.3, 0.6] {
            let fd = (contact_value(phi + 1e-6) - contact_value(phi - 1e-6)) / 2e-6;
            assert!((fd - contact_value_slope(phi)).abs() < 1e-7 * fd);
        }
    }

    /// The elastic limit is Gass's Enskog theory of hard disks (1971): viscosity
    /// 1/chi + 2 phi + (1 + 8/pi) phi^2 chi, conductivity 1/chi + 3 phi + (9/4 + 4/pi) phi^2 chi,
    /// bulk viscosity (16/pi) phi^2 chi (all relative to the dilute values), mu = 0.
    #[test]
    fn elastic_limit_is_gass_enskog_theory_of_disks() {
        for phi in [0.05, 0.2, 0.4, 0.6] {
            let chi = contact_value(phi);
            let c = transport(phi, 1.0);
            let eta = 1.0 / chi + 2.0 * phi + (1.0 + 8.0 / PI) * phi * phi * chi;
            let kappa = 1.0 / chi + 3.0 * phi + (2.25 + 4.0 / PI) * phi * phi * chi;
            // Round-off only: the two forms are algebraically equal.
            assert!((c.shear - eta).abs() < 1e-13 * eta, "phi={phi}");
            assert!((c.conductivity - kappa).abs() < 1e-13 * kappa, "phi={phi}");
            assert!((c.bulk - 16.0 / PI * phi * phi * chi).abs() < 1e-13 * c.bulk);
            assert_eq!(c.density_heat, 0.0);
            assert_eq!(pressure_factor(phi, 1.0), 1.0 + 2.0 * phi * chi);
        }
    }

    /// The dilute limit is BDKS's first Sonine approximation at d = 2 (a2 = 0):
    /// eta* = 8 / ((7 - 3 r)(1 + r) - 2 (1 - r^2)), kappa* = 1/2 / (nu_kappa* - 2 zeta*) and
    /// mu* = 2 zeta* kappa* / (2 nu_kappa* - 3 zeta*), written out independently here; mu > 0
    /// for r < 1 and vanishes linearly in 1 - r.
    #[test]
    fn dilute_limit_is_the_boltzmann_first_sonine_result() {
        for r in [0.99, 0.9, 0.7, 0.5] {
            let c = transport(0.0, r);
            let zeta = (1.0 - r * r) / 2.0;
            let eta = 1.0 / ((7.0 - 3.0 * r) * (1.0 + r) / 8.0 - zeta / 2.0);
            let nu_k = (1.0 + r) / 2.0 * (0.5 + 15.0 / 8.0 * (1.0 - r));
            let kappa = 0.5 / (nu_k - 2.0 * zeta);
            let mu = 2.0 * zeta * kappa / (2.0 * nu_k - 3.0 * zeta);
            assert!((c.shear - eta).abs() < 1e-14 * eta, "r={r}");
            assert!((c.conductivity - kappa).abs() < 1e-14 * kappa, "r={r}");
            assert!((c.density_heat - mu).abs() < 1e-14 * mu, "r={r}");
            assert_eq!(c.bulk, 0.0);
            assert!(c.density_heat > 0.0);
        }
        // Quasi-elastic: mu* = 2 (1 - r) + O((1 - r)^2) (zeta* ~ 1 - r, kappa* ~ 1,
        // 2 nu_kappa* ~ 1).
        let e = 1e-6;
        let mu = transport(0.0, 1.0 - e).density_heat;
        assert!((mu / e - 2.0).abs() < 1e-4, "mu*/(1-r) = {}", mu / e);
        // Inelasticity raises the conductivity: kappa*(0.9) > 1.
        assert!(transport(0.0, 0.9).conductivity > 1.0);
    }
}
