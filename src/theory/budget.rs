//! The model's terms of the energy budget at the measured density and temperature, row by row
//! beside the terms the simulation measured (`observe::EnergyBudgetReport`): the collisional
//! loss, the heat flux through each row edge and the plate's injection.
//!
//! In the scene's units (sigma the diameter, m the mass, r the disk-disk restitution):
//! - loss I = 2 pi^(1/2) (1 - r) sigma n^2 T^(3/2) / m^(1/2) chi(phi) (chi = 1 dilute), the
//!   first order in 1 - r the model keeps (`super` and `transport::Local::loss`);
//! - heat flux q = -(2 / (sigma (pi m)^(1/2))) [a dT/dz + b dn/dz] with the closure's a, b at
//!   (n, T) (dilute: a = T^(1/2), b = 0, that is kappa = (2 / sigma) (T / (pi m))^(1/2)); at an
//!   interior edge from the two neighbouring rows (their mean and difference);
//! - injection J = n_w (T/m)^(1/2) [C(e) m (A omega)^2 / 2 - W(e) T] at the lowest row's n and
//!   T (`plate::Plate::injection`), n_w the contact density n Z (n dilute).

use serde::Serialize;

use super::plate::Plate;
use super::transport::Transport;
use crate::observe::{EnergyBudgetReport, RowAverage};

/// The scene's numbers the terms need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gas {
    pub diameter: f64,
    pub mass: f64,
    pub restitution: f64,
    /// The plate's velocity amplitude A omega and its restitution.
    pub a_omega: f64,
    pub plate: Plate,
    /// Dilute or Enskog (its restitution is the gas's).
    pub enskog: bool,
}

impl Gas {
    /// The closure with nu = n and theta = T (scaled by 1): phi = (pi sigma^2 / 4) n.
    fn closure(&self) -> Transport {
        if self.enskog {
            Transport::Enskog {
                area_fraction: std::f64::consts::PI * self.diameter * self.diameter / 4.0,
                restitution: self.restitution,
                heat_flux: 1.0,
            }
        } else {
            Transport::Dilute
        }
    }

    /// The model's collisional loss per unit area and time at (n, T).
    pub fn loss(&self, n: f64, t: f64) -> f64 {
        let pi = std::f64::consts::PI;
        2.0 * pi.sqrt() * (1.0 - self.restitution) * self.diameter / self.mass.sqrt()
            * self.closure().local(n, t).loss
    }

    /// The model's upward heat flux per unit width and time at (n, T) with gradients.
    pub fn heat_flux(&self, n: f64, t: f64, dn_dz: f64, dt_dz: f64) -> f64 {
        let pi = std::f64::consts::PI;
        let l = self.closure().local(n, t);
        -2.0 / (self.diameter * (pi * self.mass).sqrt()) * (l.a * dt_dz + l.b * dn_dz)
    }

    /// The plate's injection per unit width and time at the floor's (n, T).
    pub fn injection(&self, n: f64, t: f64) -> f64 {
        let wall = self.closure().local(n, t).wall;
        self.plate.injection(wall, t, self.a_omega, self.mass)
    }
}

/// One row: the measured loss with its error beside the model's.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LossRow {
    pub z: f64,
    pub density: f64,
    pub temperature: Option<f64>,
    pub loss_md: f64,
    pub loss_md_err: f64,
    pub loss_model: Option<f64>,
}

/// One interior edge: the measured kinetic and collisional flux beside the model's total.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FluxEdge {
    pub z: f64,
    pub kinetic_md: f64,
    pub collisional_md: f64,
    pub flux_md: f64,
    pub flux_md_err: f64,
    pub flux_model: Option<f64>,
}

/// Every term, measured and modelled.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BudgetComparison {
    pub injection_md: f64,
    pub injection_md_err: f64,
    pub injection_model: Option<f64>,
    pub rows: Vec<LossRow>,
    pub edges: Vec<FluxEdge>,
}

/// The model's terms at the measured rows (`rows`, as `Fields::row_averages`) beside the
/// measured budget.
pub fn compare(gas: &Gas, rows: &[RowAverage], budget: &EnergyBudgetReport) -> BudgetComparison {
    let loss_rows = rows
        .iter()
        .zip(&budget.rows)
        .map(|(r, b)| LossRow {
            z: r.z,
            density: r.density,
            temperature: r.temperature,
            loss_md: b.loss,
            loss_md_err: b.loss_err,
            loss_model: r.temperature.map(|t| gas.loss(r.density, t)),
        })
        .collect();
    let edges = (1..rows.len().min(budget.edges.len().saturating_sub(1)))
        .map(|k| {
            let (lo, hi) = (&rows[k - 1], &rows[k]);
            let e = &budget.edges[k];
            let model = match (lo.temperature, hi.temperature) {
                (Some(t0), Some(t1)) => {
                    let dz = hi.z - lo.z;
                    let (n, t) = (0.5 * (lo.density + hi.density), 0.5 * (t0 + t1));
                    Some(gas.heat_flux(n, t, (hi.density - lo.density) / dz, (t1 - t0) / dz))
                }
                _ => None,
            };
            FluxEdge {
                z: e.z,
                kinetic_md: e.kinetic_flux,
                collisional_md: e.collisional_flux,
                flux_md: e.kinetic_flux + e.collisional_flux,
                flux_md_err: e.kinetic_flux_err.hypot(e.collisional_flux_err),
                flux_model: model,
            }
        })
        .collect();
    let floor = rows.first();
    BudgetComparison {
        injection_md: budget.injection,
        injection_md_err: budget.injection_err,
        injection_model: floor.and_then(|r| r.temperature.map(|t| gas.injection(r.density, t))),
        rows: loss_rows,
        edges,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gas(enskog: bool) -> Gas {
        Gas {
            diameter: 1.0,
            mass: 1.0,
            restitution: 0.99,
            a_omega: 25.0,
            plate: Plate::new(1.0),
            enskog,
        }
    }

    /// The dilute terms are the textbook expressions: I = 2 sqrt(pi) (1 - r) sigma n^2 T^(3/2)
    /// / sqrt(m), kappa = (2 / sigma) (T / (pi m))^(1/2), and the elastic plate's
    /// J = 2 m (A omega)^2 n (T / (2 pi m))^(1/2).
    #[test]
    fn dilute_terms_are_the_closed_forms() {
        let g = gas(false);
        let (n, t): (f64, f64) = (0.12, 9000.0);
        let pi = std::f64::consts::PI;
        let loss = 2.0 * pi.sqrt() * 0.01 * n * n * t.powf(1.5);
        assert!((g.loss(n, t) - loss).abs() < 1e-12 * loss);
        let kappa = 2.0 * (t / pi).sqrt();
        let q = g.heat_flux(n, t, 1e-3, -20.0);
        assert!((q - 20.0 * kappa).abs() < 1e-12 * q.abs(), "{q}");
        let j = 2.0 * 625.0 * n * (t / (2.0 * pi)).sqrt();
        assert!((g.injection(n, t) - j).abs() < 1e-12 * j);
    }

    /// Enskog multiplies the loss by Henderson's chi and the contact density by Z > 1.
    #[test]
    fn enskog_terms_carry_the_dense_gas_factors() {
        let (d, e) = (gas(false), gas(true));
        let (n, t) = (0.14, 9000.0);
        let phi = std::f64::consts::PI / 4.0 * n;
        let chi = crate::theory::enskog::contact_value(phi);
        assert!((e.loss(n, t) / d.loss(n, t) - chi).abs() < 1e-12);
        assert!(e.injection(n, t) > d.injection(n, t));
    }
}
