//! The paper's dimensionless numbers (section II): Froude F_r, Knudsen K, layers N_layers,
//! dissipation R and composition chi, and the effective restitution of a mixture.

use std::f64::consts::PI;

/// F_r = 2 g L_z / (A omega)^2 (eq. 2). Infinite for a base that does not move.
pub fn froude(g: f64, lz: f64, amplitude: f64, omega: f64) -> f64 {
    2.0 * g * lz / (amplitude * omega).powi(2)
}

/// N_layers = N sigma / L_x: the number of filled layers at rest.
pub fn layers(n: f64, sigma: f64, lx: f64) -> f64 {
    n * sigma / lx
}

/// K = 2 / (sqrt(pi) N_layers).
pub fn knudsen(n_layers: f64) -> f64 {
    2.0 / (PI.sqrt() * n_layers)
}

/// N_layers from K (inverse of `knudsen`).
pub fn layers_from_knudsen(k: f64) -> f64 {
    2.0 / (PI.sqrt() * k)
}

/// R = pi (1 - r) N_layers^2.
pub fn dissipation(r: f64, n_layers: f64) -> f64 {
    PI * (1.0 - r) * n_layers * n_layers
}

/// r from R at given N_layers (inverse of `dissipation`).
pub fn restitution_from_dissipation(big_r: f64, n_layers: f64) -> f64 {
    1.0 - big_r / (PI * n_layers * n_layers)
}

/// Composition-weighted restitution of a binary mixture with fraction chi of species 2:
/// r_eff = (1 - chi)^2 r11 + 2 chi (1 - chi) r12 + chi^2 r22, the mean over random pairs.
pub fn effective_restitution(r11: f64, r22: f64, r12: f64, chi: f64) -> f64 {
    let x1 = 1.0 - chi;
    x1 * x1 * r11 + 2.0 * chi * x1 * r12 + chi * chi * r22
}

/// The dimensionless numbers of a scene, as the paper defines them (sigma: species 1's diameter;
/// for mixtures R is computed with the effective restitution).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Dimensionless {
    /// F_r (None without a vibrating base).
    pub froude: Option<f64>,
    pub n_layers: f64,
    pub knudsen: f64,
    /// R = pi (1 - r_eff) N_layers^2.
    pub dissipation: f64,
    /// chi = N_2 / N.
    pub chi: f64,
    /// Composition-weighted restitution (r11 for one species).
    pub r_eff: f64,
    /// Gamma = A omega^2 / g (None without a vibrating base or gravity).
    pub gamma: Option<f64>,
}

impl Dimensionless {
    pub fn of(scene: &crate::engine::Scene) -> Dimensionless {
        use crate::engine::{Floor, Vertical};
        let n = scene.n() as f64;
        let sigma = scene.species[0].diameter;
        let nl = layers(n, sigma, scene.lx);
        let chi = if scene.species.len() == 2 {
            scene.counts[1] as f64 / n
        } else {
            0.0
        };
        let r_eff = if scene.species.len() == 2 {
            effective_restitution(scene.r(0, 0), scene.r(1, 1), scene.r(0, 1), chi)
        } else {
            scene.r(0, 0)
        };
        let (froude, gamma) = match &scene.vertical {
            Vertical::Walled {
                floor: Floor::Vibrating {
                    amplitude, omega, ..
                },
            } if *amplitude > 0.0 && *omega > 0.0 => (
                Some(froude(scene.gravity, scene.lz, *amplitude, *omega)),
                (scene.gravity > 0.0).then(|| amplitude * omega * omega / scene.gravity),
            ),
            _ => (None, None),
        };
        Dimensionless {
            froude,
            n_layers: nl,
            knudsen: knudsen(nl),
            dissipation: dissipation(r_eff, nl),
            chi,
            r_eff,
            gamma,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_reference_scene_numbers() {
        // Fig. 2 of the paper: N = 1800, L = 113, g = 1, A = 0.5, omega = 50.
        let fr = froude(1.0, 113.0, 0.5, 50.0);
        assert!((fr - 0.3616).abs() < 1e-3, "F_r = {fr}");
        let nl = layers(1800.0, 1.0, 113.0);
        let k = knudsen(nl);
        assert!((k - 0.0708).abs() < 1e-3, "K = {k}");
        for (r, expected) in [(0.9992, 0.64), (0.96, 32.0), (0.80, 159.0)] {
            let big_r = dissipation(r, nl);
            assert!(
                (big_r - expected).abs() / expected < 0.01,
                "R({r}) = {big_r}"
            );
        }
    }

    #[test]
    fn inverses_round_trip() {
        let nl = layers_from_knudsen(knudsen(15.9));
        assert!((nl - 15.9).abs() < 1e-12);
        let r = restitution_from_dissipation(dissipation(0.97, nl), nl);
        assert!((r - 0.97).abs() < 1e-12);
    }

    #[test]
    fn effective_restitution_limits() {
        assert_eq!(effective_restitution(0.9, 0.6, 0.75, 0.0), 0.9);
        assert_eq!(effective_restitution(0.9, 0.6, 0.75, 1.0), 0.6);
        // With r12 the mean of r11 and r22, r_eff is linear in chi.
        let r = effective_restitution(0.96, 0.9992, 0.9796, 0.12);
        assert!((r - (0.88 * 0.96 + 0.12 * 0.9992)).abs() < 1e-12);
    }
}
