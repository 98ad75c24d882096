//! The theoretical values the validation cases compare with: hard-disk equations of state, Enskog
//! collision rates, Haff's law, the HCS of a binary mixture, the vibrated dilute layer, and the
//! barometric profile with a local equation of state. Units: k_B = 1; T = m <v^2> / 2 in 2D.
//!
//! Each function names its source; the derivations that are ours are written out in
//! docs/VALIDATION.md.

use std::f64::consts::PI;

/// Henderson's hard-disk equation of state Z = (1 + eta^2/8) / (1 - eta)^2
/// (D. Henderson, Mol. Phys. 30, 971 (1975)). Exact B2 and B3 to 0.1%; about 1% high at eta = 0.6.
pub fn henderson_z(eta: f64) -> f64 {
    (1.0 + eta * eta / 8.0) / (1.0 - eta).powi(2)
}

/// Liu's hard-disk equation of state for the stable fluid,
/// Z = (1 + eta^2/8 + eta^3/18 - 4 eta^4/21) / (1 - eta)^2
/// (H. Liu, "Global equation of state and phase transitions of the hard disc systems",
/// arXiv:2010.10624 (2020), eq. 1), fitted to the modern simulation data up to the fluid's
/// stability limit (eta ~ 0.70). It is the reference of the EOS case.
pub fn liu_z(eta: f64) -> f64 {
    let e2 = eta * eta;
    (1.0 + e2 / 8.0 + e2 * eta / 18.0 - 4.0 * e2 * e2 / 21.0) / (1.0 - eta).powi(2)
}

/// Pair correlation at contact from an equation of state: Z = 1 + 2 eta g(sigma) for hard disks.
pub fn g_contact_from_z(eta: f64, z: f64) -> f64 {
    (z - 1.0) / (2.0 * eta)
}

/// g(sigma) of the reference equation of state (Liu 2020).
pub fn g_contact(eta: f64) -> f64 {
    g_contact_from_z(eta, liu_z(eta))
}

/// Area fraction of number density `n` of disks of diameter `sigma`.
pub fn area_fraction(n: f64, sigma: f64) -> f64 {
    n * PI * sigma * sigma / 4.0
}

/// The Enskog collision frequency per disk in 2D, omega_E = 2 sqrt(pi) n sigma g(sigma) sqrt(T/m):
/// a disk sweeps a strip of width 2 sigma at the mean relative speed sqrt(pi T / m).
pub fn enskog_frequency(n: f64, sigma: f64, g: f64, t: f64, m: f64) -> f64 {
    2.0 * PI.sqrt() * n * sigma * g * (t / m).sqrt()
}

/// Collisions per disk per unit time exactly implied by the collision virial of elastic equal
/// hard disks: nu = 4 (Z - 1) sqrt(T / (pi m)) / sigma (derivation in docs/VALIDATION.md).
/// Independent of any approximation for g(sigma); it only needs the Maxwellian at contact.
pub fn collision_rate_from_z(z: f64, t: f64, m: f64, sigma: f64) -> f64 {
    4.0 * (z - 1.0) * (t / (PI * m)).sqrt() / sigma
}

/// The second Sonine coefficient of the homogeneous cooling state in d dimensions
/// (T. P. C. van Noije and M. H. Ernst, Granular Matter 1, 57 (1998), eq. 15):
/// a2 = 16 (1 - r)(1 - 2 r^2) / (9 + 24 d - r (41 - 8 d) + 30 r^2 (1 - r)).
pub fn sonine_a2(r: f64, d: f64) -> f64 {
    16.0 * (1.0 - r) * (1.0 - 2.0 * r * r)
        / (9.0 + 24.0 * d - r * (41.0 - 8.0 * d) + 30.0 * r * r * (1.0 - r))
}

/// Haff's law for monodisperse disks, T(t) = T0 / (1 + t/t0)^2, written as the constant slope
/// d(T^{-1/2})/dt = (1 - r^2) sqrt(pi) n sigma g(sigma) / (2 sqrt(m)) * (1 + 3 a2 / 16).
/// From dT/dt = -zeta T with zeta = (1 - r^2)/2 * omega_E (each collision removes (1 - r^2) T on
/// average; a disk takes part in omega_E / 2 collisions' worth of losses) and the first Sonine
/// correction (van Noije & Ernst 1998). Then 1/t0 = slope * sqrt(T0).
pub fn haff_slope(n: f64, sigma: f64, g: f64, m: f64, r: f64) -> f64 {
    (1.0 - r * r) * PI.sqrt() * n * sigma * g / (2.0 * m.sqrt())
        * (1.0 + 3.0 * sonine_a2(r, 2.0) / 16.0)
}

/// The box side above which the transverse (shear) mode of the HCS is unstable and vortices and
/// clusters grow: L_c = 2 pi / k_perp, k_perp^2 = zeta / (2 nu_kin) = pi (1 - r^2) n^2 sigma^2 g,
/// with the dilute 2D shear viscosity eta_0 = sqrt(m T / pi) / (2 sigma) (nu_kin = eta_0 / (n m))
/// and zeta of `haff_slope`. In mean free paths l = 1 / (2 sqrt(2) n sigma g):
/// L_c = 2 pi l sqrt(8 g / (pi (1 - r^2))).
pub fn shear_critical_length(n: f64, sigma: f64, g: f64, r: f64) -> f64 {
    2.0 * PI / (PI.sqrt() * n * sigma * ((1.0 - r * r) * g).sqrt())
}

/// Pair correlation at contact in a 2D binary mixture of total area fraction `eta`
/// (J. T. Jenkins and F. Mancini, J. Appl. Mech. 54, 27 (1987)):
/// chi_ij = 1/(1 - eta) + (9/8) eta/(1 - eta)^2 * sigma_i sigma_j / (sigma_i + sigma_j)
///          * sum_k n_k sigma_k / sum_k n_k sigma_k^2.
/// It reduces to Henderson's (1 - 7 eta/16)/(1 - eta)^2 for equal disks.
pub fn chi_mixture(eta: f64, si: f64, sj: f64, n: [f64; 2], s: [f64; 2]) -> f64 {
    let m1 = n[0] * s[0] + n[1] * s[1];
    let m2 = n[0] * s[0] * s[0] + n[1] * s[1] * s[1];
    1.0 / (1.0 - eta) + 9.0 / 8.0 * eta / (1.0 - eta).powi(2) * si * sj / (si + sj) * m1 / m2
}

/// A two-species granular gas: number densities, diameters, masses, restitution r_ij, chi_ij.
#[derive(Clone, Debug)]
pub struct Mixture {
    pub n: [f64; 2],
    pub sigma: [f64; 2],
    pub m: [f64; 2],
    /// Row major r_ij.
    pub r: [f64; 4],
    pub chi: [f64; 4],
}

impl Mixture {
    /// Partial cooling rate zeta_i (d(n_i T_i)/dt = -zeta_i n_i T_i) with both species Maxwellian
    /// at temperatures t[0], t[1]: the Maxwellian approximation of V. Garzo and J. W. Dufty,
    /// Phys. Rev. E 60, 5706 (1999), here in d = 2 (derived in docs/VALIDATION.md):
    /// zeta_i = -(1/T_i) sum_j n_j chi_ij sigma_ij 2 sqrt(2 pi) s^3 C_ij, s^2 = T_i/m_i + T_j/m_j,
    /// C_ij = -m_i mu_ji (1 + r_ij) [(T_i - T_j)/(M s^2) + mu_ji] + m_i mu_ji^2 (1 + r_ij)^2 / 2,
    /// mu_ji = m_j / M, M = m_i + m_j.
    pub fn cooling_rate(&self, i: usize, t: [f64; 2]) -> f64 {
        let mut sum = 0.0;
        for j in 0..2 {
            let big_m = self.m[i] + self.m[j];
            let mu = self.m[j] / big_m;
            let s2 = t[i] / self.m[i] + t[j] / self.m[j];
            let a = 1.0 + self.r[i * 2 + j];
            let c = -self.m[i] * mu * a * ((t[i] - t[j]) / (big_m * s2) + mu)
                + 0.5 * self.m[i] * mu * mu * a * a;
            let sigma_ij = 0.5 * (self.sigma[i] + self.sigma[j]);
            sum += self.n[j]
                * self.chi[i * 2 + j]
                * sigma_ij
                * 2.0
                * (2.0 * PI).sqrt()
                * s2.powf(1.5)
                * c;
        }
        -sum / t[i]
    }

    /// T_1 / T_2 in the homogeneous cooling state: the root of zeta_1 = zeta_2 (Garzo & Dufty
    /// 1999, eq. 2.20 with the Maxwellian cooling rates), by bisection on [1e-3, 1e3].
    pub fn hcs_temperature_ratio(&self) -> f64 {
        let f = |gamma: f64| {
            let t = [gamma, 1.0];
            self.cooling_rate(0, t) - self.cooling_rate(1, t)
        };
        let (mut lo, mut hi) = (1e-3f64, 1e3f64);
        let flo = f(lo);
        for _ in 0..200 {
            let mid = (lo * hi).sqrt();
            if (f(mid) > 0.0) == (flo > 0.0) {
                lo = mid
            } else {
                hi = mid
            }
        }
        (lo * hi).sqrt()
    }
}

/// Granular temperature of a dilute vibrated layer from the energy balance (docs/VALIDATION.md):
/// T = (2 sqrt(2) / pi) m (A omega)^2 / (N_layers (1 - r^2)), with N_layers = N sigma / L_x.
/// Leading order in A omega / sqrt(T/m), A / h and N_layers (1 - r^2) (an isothermal, dilute,
/// Maxwellian atmosphere of scale height h = T / (m g)); the power injected by an elastic
/// sinusoidal base, 2 m (A omega)^2 n_0 sqrt(T / (2 pi m)) per unit length, equals the collisional
/// loss sqrt(pi) (1 - r^2) sigma sqrt(T^3/m) integral n^2 dz. The same scaling as S. McNamara
/// and S. Luding, Phys. Rev. E 58, 813 (1998) and V. Kumaran, J. Fluid Mech. 364, 163 (1998).
pub fn vibrated_layer_temperature(a_omega: f64, n_layers: f64, r: f64, m: f64) -> f64 {
    2.0 * 2f64.sqrt() / PI * m * a_omega * a_omega / (n_layers * (1.0 - r * r))
}

/// The same energy balance with the density corrections of Enskog theory on the local-density
/// profile of `barometric_profile` at temperature T: the base is hit by the contact density
/// n(a) Z(eta(a)) (contact theorem) instead of n(a), and the collisional loss carries g(sigma)
/// of the local area fraction: 2 m (A omega)^2 n(a) Z sqrt(T/(2 pi m)) =
/// sqrt(pi) (1 - r^2) sigma sqrt(T^3/m) integral n^2 g dz. Solved for T by bisection.
/// Still isothermal, Maxwellian and first order in A omega / sqrt(T/m).
pub fn vibrated_layer_temperature_enskog(
    a_omega: f64,
    m: f64,
    g: f64,
    sigma: f64,
    per_length: f64,
    r: f64,
    lz: f64,
) -> f64 {
    let balance = |t: f64| {
        let p = barometric_profile(
            t,
            m,
            g,
            sigma,
            per_length,
            0.5 * sigma,
            lz - 0.5 * sigma,
            2001,
        );
        let n_a = p[0].1;
        let contact = n_a * liu_z(area_fraction(n_a, sigma));
        let input = 2.0 * m * a_omega * a_omega * contact * (t / (2.0 * PI * m)).sqrt();
        let n2g: Vec<(f64, f64)> = p
            .iter()
            .map(|&(z, n)| (z, n * n * g_contact(area_fraction(n, sigma).max(1e-12))))
            .collect();
        let loss = PI.sqrt() * (1.0 - r * r) * sigma * (t * t * t / m).sqrt() * trapezoid(&n2g);
        input - loss
    };
    let t0 = vibrated_layer_temperature(a_omega, per_length * sigma, r, m);
    let (mut lo, mut hi) = (0.2 * t0, 5.0 * t0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if balance(mid) > 0.0 {
            lo = mid
        } else {
            hi = mid
        }
    }
    0.5 * (lo + hi)
}

/// The equilibrium density of disk centres in an elastic gas under gravity, in the local density
/// approximation: hydrostatic balance dP/dz = -m g n with the hard-disk pressure P = n T Z(eta)
/// (Liu 2020), between the floor contact z_lo and the lid contact z_hi, holding `per_length` disks
/// per unit width. Returns (z, n(z)) on `points` points from z_lo to z_hi.
pub fn barometric_profile(
    t: f64,
    m: f64,
    g: f64,
    sigma: f64,
    per_length: f64,
    z_lo: f64,
    z_hi: f64,
    points: usize,
) -> Vec<(f64, f64)> {
    let dz = (z_hi - z_lo) / (points - 1) as f64;
    // d ln n / dz = -m g / (T d(n Z)/dn).
    let dlog = |n: f64| {
        let eta = area_fraction(n, sigma);
        let h = 1e-6 * eta.max(1e-9);
        let d = ((eta + h) * liu_z(eta + h) - (eta - h).max(0.0) * liu_z((eta - h).max(0.0)))
            / (eta + h - (eta - h).max(0.0));
        -m * g / (t * d)
    };
    let profile = |n0: f64| {
        let mut out = Vec::with_capacity(points);
        let mut n = n0;
        for k in 0..points {
            out.push((z_lo + k as f64 * dz, n));
            // Midpoint (RK2) step in ln n.
            let half = n * (0.5 * dz * dlog(n)).exp();
            n *= (dz * dlog(half)).exp();
        }
        out
    };
    let total = |p: &[(f64, f64)]| trapezoid(p);
    let (mut lo, mut hi) = (0.0, 1.15 / sigma / sigma);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if total(&profile(mid)) < per_length {
            lo = mid
        } else {
            hi = mid
        }
    }
    profile(0.5 * (lo + hi))
}

/// Trapezoidal integral of a sampled function.
pub fn trapezoid(p: &[(f64, f64)]) -> f64 {
    p.windows(2)
        .map(|w| 0.5 * (w[1].0 - w[0].0) * (w[0].1 + w[1].1))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equations_of_state_have_the_exact_low_density_expansion() {
        // Z = 1 + 2 eta + 3.12802 eta^2 + 4.25785 eta^3 + ... (Clisby & McCoy 2006).
        let eta: f64 = 1e-3;
        let series = 1.0 + 2.0 * eta + 3.128018 * eta * eta;
        assert!((liu_z(eta) - series).abs() < 1e-8);
        assert!((henderson_z(eta) - series).abs() < 1e-8);
        // Henderson's g(sigma) is (1 - 7 eta/16)/(1 - eta)^2, and so is the mixture chi for one size.
        let e: f64 = 0.3;
        let g_h = (1.0 - 7.0 * e / 16.0) / (1.0 - e).powi(2);
        assert!((g_contact_from_z(e, henderson_z(e)) - g_h).abs() < 1e-14);
        let n = e * 4.0 / PI;
        assert!((chi_mixture(e, 1.0, 1.0, [n / 2.0, n / 2.0], [1.0, 1.0]) - g_h).abs() < 1e-14);
    }

    #[test]
    fn collision_rate_from_z_is_the_enskog_rate() {
        let (eta, t, m) = (0.4, 2.0, 1.5);
        let n = eta * 4.0 / PI;
        let g = g_contact(eta);
        let nu = collision_rate_from_z(liu_z(eta), t, m, 1.0);
        assert!((nu - enskog_frequency(n, 1.0, g, t, m)).abs() < 1e-12 * nu);
    }

    #[test]
    fn mixture_cooling_reduces_to_haff_for_identical_species() {
        let (n, r) = (0.1, 0.8);
        let mix = Mixture {
            n: [n / 2.0, n / 2.0],
            sigma: [1.0, 1.0],
            m: [1.0, 1.0],
            r: [r; 4],
            chi: [1.0; 4],
        };
        let t = 2.0;
        let zeta = mix.cooling_rate(0, [t, t]);
        // zeta = (1 - r^2)/2 * omega_E.
        let expected = 0.5 * (1.0 - r * r) * enskog_frequency(n, 1.0, 1.0, t, 1.0);
        assert!(
            (zeta - expected).abs() < 1e-12 * expected,
            "{zeta} vs {expected}"
        );
        assert!((mix.hcs_temperature_ratio() - 1.0).abs() < 1e-9);
        // Elastic: energy flows from hot to cold and the total is conserved.
        let el = Mixture { r: [1.0; 4], ..mix };
        let (z1, z2) = (
            el.cooling_rate(0, [2.0, 1.0]),
            el.cooling_rate(1, [2.0, 1.0]),
        );
        assert!(z1 > 0.0 && z2 < 0.0);
        assert!((z1 * 2.0 + z2 * 1.0).abs() < 1e-12);
    }

    #[test]
    fn barometric_profile_is_exponential_when_dilute() {
        let p = barometric_profile(1.0, 1.0, 0.1, 1e-3, 0.01, 0.0, 100.0, 2001);
        assert!((trapezoid(&p) - 0.01).abs() < 1e-9);
        let h = 10.0;
        let n0 = 0.01 / (h * (1.0 - (-10.0f64).exp()));
        // The trapezoidal normalisation errs by ~dz^2 / (12 h^2) = 2e-6 at dz = 0.05.
        assert!((p[0].1 - n0).abs() < 1e-5 * n0, "{} vs {n0}", p[0].1);
    }
}
