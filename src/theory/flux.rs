//! The self-consistent base state over a vibrating plate: the floor temperature T_b at which
//! the plate's injection (`super::plate`) equals the heat the layer dissipates.
//!
//! The hard-disk hydrodynamics has no energy scale of its own: scaled by T_b, the base state
//! depends on F = m g L_z / T_b (and R, K, the closure) only. With T_ref = m (A omega)^2 / 2,
//! tau = T_b / T_ref and F = F_r / tau, the balance at the base reads (scaled by
//! <n> T_b^(3/2) / m^(1/2))
//!   K D(F_r / tau) = nu_w(0) j(tau),   j(tau) = C(e) / tau - W(e) to second order (`Plate::scaled`),
//! D the layer's loss per K (`BaseState::dissipation_rate`, equal to the conducted flux through
//! the base) and nu_w(0) the contact density at the plate. Solved for ln tau by a fixed-point
//! start and the secant method; no parameter is fitted.

use super::base::{self, BaseState};
use super::closure_base;
use super::grid::Resolution;
use super::plate::Plate;
use super::transport::Transport;
use super::{FloorFailure, TheoryError};

/// The solved floor: tau = T_b / T_ref and the base state scaled by T_b.
#[derive(Clone, Debug)]
pub struct Floor {
    pub tau: f64,
    pub state: BaseState,
}

/// What the balance needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FluxProblem {
    /// F_r = m g L_z / T_ref.
    pub froude_ref: f64,
    pub knudsen: f64,
    pub dissipation: f64,
    pub transport: Transport,
    pub plate: Plate,
    /// Whether the layer has a lid at L_z (height min(1, 16 / F)) or is cut at 16 / F.
    pub lidded: bool,
}

impl FluxProblem {
    /// Height of the computed layer at Froude number `f` (as `Layer::height`).
    pub fn height(&self, f: f64) -> f64 {
        if self.lidded {
            (16.0 / f).min(1.0)
        } else {
            16.0 / f
        }
    }

    /// The base state scaled by T_b = tau T_ref.
    pub fn state(&self, tau: f64, res: Resolution) -> Result<BaseState, TheoryError> {
        let f = self.froude_ref / tau;
        let (r, h) = (self.dissipation, self.height(f));
        match self.transport {
            Transport::Dilute => base::solve_trimmed(f, r, h, res),
            tr => base::trimmed(h, res, |h| {
                closure_base::solve(tr, f, r, h, res.method, res.n)
            }),
        }
    }

    /// The contact density nu_w at the plate of a state.
    fn wall(&self, s: &BaseState) -> f64 {
        self.transport.local(s.density[0], s.temperature[0]).wall
    }

    /// tau implied by the balance for the state at tau: the plate's j(tau) = K D / nu_w (with
    /// the expansion, C nu_w / (K D + W nu_w)); NaN where no tau gives it.
    fn implied(&self, s: &BaseState) -> f64 {
        let target = self.knudsen * s.dissipation_rate() / self.wall(s);
        self.plate.tau_for(target).unwrap_or(f64::NAN)
    }

    /// The injection minus the loss, both scaled as in the module's balance.
    pub fn imbalance(&self, tau: f64, s: &BaseState) -> f64 {
        self.wall(s) * self.plate.scaled(tau).0 - self.knudsen * s.dissipation_rate()
    }

    /// Solves the balance for tau, to 1e-12 in ln tau.
    pub fn solve(&self, res: Resolution) -> Result<Floor, TheoryError> {
        let fail = |tau: f64, cause| TheoryError::NoFloorBalance {
            froude: self.froude_ref,
            dissipation: self.dissipation,
            tau,
            cause,
        };
        if self.dissipation == 0.0 && self.plate.loss == 0.0 {
            return Err(fail(f64::INFINITY, FloorFailure::Unbounded));
        }
        // G(x) = x - ln tau_implied(e^x); its root is the balance.
        let g = |x: f64| -> Result<(f64, BaseState), TheoryError> {
            let s = self.state(x.exp(), res)?;
            let t = self.implied(&s);
            if !(t > 0.0 && t.is_finite()) {
                return Err(fail(x.exp(), FloorFailure::NoImpliedFloor));
            }
            Ok((x - t.ln(), s))
        };
        // Start from the isothermal dilute layer at large F (nu = F e^(-F z): loss K R F / 2,
        // contact density F): tau = C / (K R / 2 + W). Starting at T_ref instead would put a
        // dense layer's floor past close packing at large F_r.
        let mut x0 =
            (self.plate.gain / (self.knudsen * self.dissipation / 2.0 + self.plate.loss)).ln();
        let (mut g0, s0) = g(x0)?;
        let mut x1 = x0 - g0;
        let (mut g1, mut s1) = g(x1)?;
        for _ in 0..60 {
            if g1 == 0.0 || (x1 - x0).abs() < 1e-12 {
                return Ok(Floor {
                    tau: x1.exp(),
                    state: s1,
                });
            }
            let slope = (g1 - g0) / (x1 - x0);
            let step = if slope.is_finite() && slope.abs() > 1e-3 {
                -g1 / slope
            } else {
                -g1
            };
            // Steps of at most a factor e^2 in tau.
            let x2 = x1 + step.clamp(-2.0, 2.0);
            let (g2, s2) = g(x2)?;
            (x0, g0) = (x1, g1);
            (x1, g1, s1) = (x2, g2, s2);
        }
        let _ = s0;
        Err(fail(x1.exp(), FloorFailure::Unsettled))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::theory::grid::Method;

    fn problem(transport: Transport) -> FluxProblem {
        FluxProblem {
            froude_ref: 0.3616,
            knudsen: 0.0708,
            dissipation: 0.64,
            transport,
            plate: Plate::new(1.0),
            lidded: true,
        }
    }

    /// The energy balance of the self-consistent state: the plate's injection, the heat
    /// conducted through the base (-kappa T' there) and the layer's integrated loss agree to the
    /// solvers' precision (Newton 1e-10, the secant 1e-12 in ln tau).
    #[test]
    fn injection_equals_conducted_flux_equals_loss() {
        for tr in [
            Transport::Dilute,
            Transport::Enskog {
                area_fraction: 0.11,
                restitution: 0.9992,
                heat_flux: 1.0,
            },
        ] {
            for plate in [Plate::new(1.0), Plate::new(0.8).exact()] {
                let p = FluxProblem {
                    plate,
                    ..problem(tr)
                };
                let fl = p.solve(Resolution::default()).unwrap();
                let s = &fl.state;
                let w = p.transport.local(s.density[0], 1.0).wall;
                let injected = w * p.plate.scaled(fl.tau).0;
                let conducted = p.knudsen * s.base_heat_flux();
                let lost = p.knudsen * s.dissipation_rate();
                assert!(
                    (injected - lost).abs() < 1e-10 * lost,
                    "{tr:?} {plate:?}: {injected} vs {lost}"
                );
                assert!(
                    (conducted - lost).abs() < 1e-8 * lost,
                    "{tr:?} {plate:?}: {conducted} vs {lost}"
                );
                // The floor is far hotter than m (A omega)^2 / 2 in this nearly elastic layer.
                assert!(fl.tau > 2.0, "tau = {}", fl.tau);
            }
        }
    }

    /// tau converges under refinement of the collocation grid: 24, 32, 48 intervals agree to
    /// 1e-6 and the differences shrink.
    #[test]
    fn floor_temperature_converges_with_the_grid() {
        let tr = Transport::Enskog {
            area_fraction: 0.11,
            restitution: 0.99,
            heat_flux: 1.0,
        };
        let p = FluxProblem {
            dissipation: 5.0,
            froude_ref: 3.6,
            ..problem(tr)
        };
        let tau = |n| p.solve(Resolution::new(Method::Chebyshev, n)).unwrap().tau;
        let (a, b, c) = (tau(16), tau(24), tau(48));
        assert!((b - c).abs() < 1e-6 * c, "{a} {b} {c}");
        assert!((b - c).abs() <= (a - c).abs(), "{a} {b} {c}");
    }

    /// An elastic gas on an elastic plate has no balance: a clear error.
    #[test]
    fn elastic_gas_on_an_elastic_plate_is_an_error() {
        let p = FluxProblem {
            dissipation: 0.0,
            ..problem(Transport::Dilute)
        };
        let e = p.solve(Resolution::default()).unwrap_err();
        assert!(
            matches!(
                e,
                TheoryError::NoFloorBalance {
                    cause: FloorFailure::Unbounded,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("heats without bound"), "{e}");
    }
}
