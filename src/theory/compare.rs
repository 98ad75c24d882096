//! The base state beside a simulation's horizontally averaged fields: theory and MD at the
//! heights of the simulation's grid rows, with their relative deviations.

use serde::Serialize;

use super::{BaseState, Layer};
use crate::observe::RowAverage;

/// One grid row: the MD row average, the theory at the row's centre, and (MD - theory) / theory.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RowComparison {
    pub z: f64,
    pub density_md: f64,
    pub density_md_err: Option<f64>,
    pub density_theory: f64,
    pub density_dev: f64,
    pub temperature_md: Option<f64>,
    pub temperature_md_err: Option<f64>,
    pub temperature_theory: f64,
    pub temperature_dev: Option<f64>,
}

/// The measured base temperature: the temperature of the lowest row that has one.
pub fn floor_temperature(rows: &[RowAverage]) -> Option<f64> {
    rows.iter()
        .find_map(|r| r.temperature)
        .filter(|t| *t > 0.0 && t.is_finite())
}

/// Theory against MD at every row of `rows` (heights in the scene's units).
pub fn against(layer: &Layer, base: &BaseState, rows: &[RowAverage]) -> Vec<RowComparison> {
    rows.iter()
        .map(|r| {
            let (nu, theta) = base.at((r.z / layer.lz).clamp(0.0, f64::MAX));
            let density_theory = nu * layer.n_mean;
            let temperature_theory = theta * layer.t0;
            RowComparison {
                z: r.z,
                density_md: r.density,
                density_md_err: r.density_err,
                density_theory,
                density_dev: (r.density - density_theory) / density_theory,
                temperature_md: r.temperature,
                temperature_md_err: r.temperature_err,
                temperature_theory,
                temperature_dev: r
                    .temperature
                    .map(|t| (t - temperature_theory) / temperature_theory),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::Lateral;
    use crate::theory::{Lid, Method, Resolution};

    /// An elastic layer at F = 1: the barometric state, so MD rows that are exactly barometric
    /// deviate by nothing, and rows 10 % denser by 10 %.
    #[test]
    fn barometric_rows_deviate_by_nothing() {
        let layer = Layer {
            froude: 1.0,
            knudsen: 0.071,
            dissipation: 0.0,
            aspect: 1.0,
            lateral: Lateral::Fixed,
            lid: Lid::Elastic,
            lz: 100.0,
            t0: 50.0,
            n_mean: 0.2,
            mass: 1.0,
            base_model: crate::theory::BaseModel::Thermal,
            transport: crate::theory::Transport::Dilute,
            plate: None,
        };
        let base = layer
            .base_state(Resolution::new(Method::Chebyshev, 32))
            .unwrap();
        // n(z) = <n> F e^(-F z / L_z) / (1 - e^-F), T = T_0.
        let exact = |z: f64| 0.2 * (-z / 100.0f64).exp() / (1.0 - (-1.0f64).exp());
        let rows: Vec<RowAverage> = [5.0, 50.0, 95.0]
            .iter()
            .enumerate()
            .map(|(i, &z)| RowAverage {
                z,
                density: exact(z) * if i == 2 { 1.1 } else { 1.0 },
                density_err: None,
                temperature: (i != 1).then_some(50.0),
                temperature_err: None,
            })
            .collect();
        let c = against(&layer, &base, &rows);
        assert!(c[0].density_dev.abs() < 1e-8, "{:?}", c[0]);
        assert!((c[2].density_dev - 0.1).abs() < 1e-8, "{:?}", c[2]);
        assert!(c[0].temperature_dev.unwrap().abs() < 1e-8);
        assert_eq!(c[1].temperature_dev, None);
        assert_eq!(floor_temperature(&rows[1..]), Some(50.0));
        assert_eq!(floor_temperature(&rows[1..2]), None);
    }
}
