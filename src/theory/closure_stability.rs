//! Linear stability for any transport closure (`super::transport`) and either base condition:
//! a fixed temperature, or the vibrating plate's energy flux (`super::plate`) perturbed with the
//! gas at the plate.
//!
//! Normal modes as in `super::stability` (nu1, T1, w ~ cos kx, U ~ sin kx), scaled likewise:
//!   lambda nu1 = -k nu U - (nu w)'
//!   nu lambda U = k p1 + (K/4) [ -k E (k U - w') + (E (U' - k w))' - k G (k U + w') ]
//!   nu lambda w = -p1' - F nu1 + (K/4) [ k E (U' - k w) + (E (w' - k U))' + (G (k U + w'))' ]
//!   nu lambda T1 = -nu T' w - p (k U + w') - q1' - k^2 K (a T1 + b nu1) - K R loss1
//! with p1 = p_n nu1 + p_t T1, E and G the shear and bulk viscosity profiles, the vertical heat
//! flux perturbation q1 = -K [a T1' + b nu1' + (a_n T' + b_n nu') nu1 + (a_t T' + b_t nu') T1]
//! and loss1 = loss_n nu1 + loss_t T1. Walls: w = 0, U' = 0; q1 = 0 at the lid; at the base
//! T1 = 0 (a thermal wall) or q1 = j_n nu1 + j_t T1, the perturbed injection of the plate
//! j = nu_w theta^(1/2) (c - W theta), c = C(e) m <V^2> / T_base (with the expansion; exact:
//! nu_w theta^(3/2) j(tau theta), `super::plate`).

use nalgebra::{Complex, DMatrix, DVector};

use super::base::BaseState;
use super::plate::Plate;
use super::TheoryError;

/// What the base imposes on the gas, in the scaled units of the base state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BaseCondition {
    /// theta = 1 at z = 0: a wall at the base temperature.
    Temperature,
    /// The plate's energy flux under a floor at `tau` = T_base / T_ref, T_ref = m (A omega)^2 / 2.
    Flux { tau: f64, plate: Plate },
}

impl BaseCondition {
    /// Scaled injection j(nu, theta) and its partial derivatives (zero for a thermal wall):
    /// nu_w theta^(3/2) j(tau theta) with the plate's j (`Plate::scaled`); with the expansion
    /// nu_w theta^(1/2) (c - W theta), c = C(e) / tau.
    pub fn injection(&self, wall: f64, wall_n: f64, theta: f64) -> (f64, f64, f64) {
        match *self {
            BaseCondition::Temperature => (0.0, 0.0, 0.0),
            BaseCondition::Flux { tau, plate } => {
                // d/dtheta of theta^(3/2) j(tau theta) = theta^(1/2) (3/2 j + tau' j'),
                // tau' = tau theta, and `scaled` gives tau' j'.
                let (j, dj) = plate.scaled(tau * theta);
                let st = theta.sqrt();
                (
                    wall * st * theta * j,
                    wall_n * st * theta * j,
                    wall * st * (1.5 * j + dj),
                )
            }
        }
    }
}

/// The growth rates of mode k, sorted by decreasing real part.
pub fn growth_rates(
    base: &BaseState,
    knudsen: f64,
    k: f64,
    bc: BaseCondition,
) -> Result<Vec<Complex<f64>>, TheoryError> {
    let (a, b) = operator(base, knudsen, k, bc);
    super::stability::eigenvalues(&a, &b, base.grid.len())
}

#[allow(clippy::needless_range_loop)] // node indices run over several arrays at once
fn operator(base: &BaseState, kn: f64, k: f64, bc: BaseCondition) -> (DMatrix<f64>, Vec<f64>) {
    let g = &base.grid;
    let m = g.len();
    let top = m - 1;
    let d = &g.d1;
    let nu = &base.density;
    let t = &base.temperature;
    let tr = base.transport;
    let dt = base.temperature_gradient();
    let dn: Vec<f64> = (d * DVector::from_column_slice(nu))
        .iter()
        .copied()
        .collect();
    let loc: Vec<_> = (0..m).map(|i| tr.local(nu[i], t[i])).collect();
    let f = base.froude;
    let r = base.dissipation;
    let col = |h: &dyn Fn(usize) -> f64| (0..m).map(h).collect::<Vec<f64>>();
    let diag = |v: &[f64]| DMatrix::from_diagonal(&DVector::from_column_slice(v));
    let eye = DMatrix::<f64>::identity(m, m);
    let e = diag(&col(&|i| loc[i].shear));
    let gb = diag(&col(&|i| loc[i].bulk));
    let visc = kn / 4.0;

    // The heat-flux perturbation's bracket: q1 = -K (QT T1 + QN nu1).
    let qt =
        diag(&col(&|i| loc[i].a)) * d + diag(&col(&|i| loc[i].a_t * dt[i] + loc[i].b_t * dn[i]));
    let qn =
        diag(&col(&|i| loc[i].b)) * d + diag(&col(&|i| loc[i].a_n * dt[i] + loc[i].b_n * dn[i]));

    let mut a = DMatrix::<f64>::zeros(4 * m, 4 * m);
    let mut put = |bi: usize, bj: usize, blk: &DMatrix<f64>| {
        a.view_mut((bi * m, bj * m), (m, m)).copy_from(blk);
    };
    let (pn, pt) = (diag(&col(&|i| loc[i].p_n)), diag(&col(&|i| loc[i].p_t)));
    // Continuity.
    put(0, 1, &(diag(nu) * -k));
    put(0, 2, &-(d * diag(nu)));
    // Horizontal momentum.
    put(1, 0, &(&pn * k));
    put(1, 3, &(&pt * k));
    put(1, 1, &((d * &e * d - &e * (k * k) - &gb * (k * k)) * visc));
    put(1, 2, &((&e * d - d * &e - &gb * d) * (k * visc)));
    // Vertical momentum.
    put(2, 0, &(-(d * &pn) - &eye * f));
    put(2, 3, &-(d * &pt));
    put(2, 1, &((&e * d - d * &e + d * &gb) * (k * visc)));
    put(2, 2, &((d * (&e + &gb) * d - &e * (k * k)) * visc));
    // Heat.
    let p = diag(&col(&|i| loc[i].p));
    let nu_dt = diag(&col(&|i| nu[i] * dt[i]));
    put(3, 1, &(&p * -k));
    put(3, 2, &(-nu_dt - &p * d));
    let lt = diag(&col(&|i| r * loc[i].loss_t));
    let ln = diag(&col(&|i| r * loc[i].loss_n));
    let a_d = diag(&col(&|i| loc[i].a));
    let b_d = diag(&col(&|i| loc[i].b));
    put(3, 3, &((d * &qt - &a_d * (k * k) - lt) * kn));
    put(3, 0, &((d * &qn - &b_d * (k * k) - ln) * kn));

    let mut b = vec![1.0; 4 * m];
    for blk in 1..4 {
        for i in 0..m {
            b[blk * m + i] = nu[i];
        }
    }
    let clear = |a: &mut DMatrix<f64>, row: usize| {
        for c in 0..4 * m {
            a[(row, c)] = 0.0;
        }
    };
    for node in [0, top] {
        clear(&mut a, m + node);
        clear(&mut a, 2 * m + node);
        for c in 0..m {
            a[(m + node, m + c)] = d[(node, c)];
        }
        a[(2 * m + node, 2 * m + node)] = 1.0;
    }
    // Heat at the lid: q1 = 0.
    clear(&mut a, 3 * m + top);
    for c in 0..m {
        a[(3 * m + top, 3 * m + c)] = qt[(top, c)];
        a[(3 * m + top, c)] = qn[(top, c)];
    }
    // Heat at the base.
    clear(&mut a, 3 * m);
    match bc {
        BaseCondition::Temperature => a[(3 * m, 3 * m)] = 1.0,
        BaseCondition::Flux { .. } => {
            // K (QT T1 + QN nu1) + j_n nu1 + j_t T1 = 0 at z = 0.
            let (_, jn, jt) = bc.injection(loc[0].wall, loc[0].wall_n, t[0]);
            for c in 0..m {
                a[(3 * m, 3 * m + c)] = kn * qt[(0, c)];
                a[(3 * m, c)] = kn * qn[(0, c)];
            }
            a[(3 * m, 3 * m)] += jt;
            a[(3 * m, 0)] += jn;
        }
    }
    for i in [m, m + top, 2 * m, 2 * m + top, 3 * m, 3 * m + top] {
        b[i] = 0.0;
    }
    (a, b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::theory::grid::Method;
    use crate::theory::transport::Transport;
    use crate::theory::{base, closure_base, stability};

    /// Dilute closure, thermal base: the growth rates of `super::stability` to the
    /// discretisation's precision: the two differ only in how (T^(1/2) T1)'' is collocated.
    /// Checked: the leading (physical, near-neutral) mode at k = pi and the first sound pair at
    /// k = pi, 2 pi. (Both operators also carry a real mode that tends to 0- as N^-2 with the
    /// grid, -0.134, -0.052, -0.023 at N = 40, 64, 96 for k = 2 pi; it never grows, and there
    /// the two differ at its own discretisation error, so it is left out.)
    #[test]
    fn dilute_thermal_reproduces_the_dilute_operator() {
        let b = base::solve(0.36, 2.2, 1.0, Method::Chebyshev, 40).unwrap();
        for k in [std::f64::consts::PI, 2.0 * std::f64::consts::PI] {
            let old = stability::growth_rates(&b, 0.071, k).unwrap();
            let new = growth_rates(&b, 0.071, k, BaseCondition::Temperature).unwrap();
            let sound = |ev: &[Complex<f64>]| *ev.iter().find(|l| l.im > 1e-6).unwrap();
            let (a, c) = (sound(&old), sound(&new));
            assert!((a - c).norm() < 1e-9 * a.norm(), "k={k}: sound {a} vs {c}");
            if k < 4.0 {
                assert!(
                    (old[0] - new[0]).norm() < 1e-9,
                    "k={k}: {} vs {}",
                    old[0],
                    new[0]
                );
                assert!(old[0].re > 0.0 && old[0].im == 0.0);
            }
        }
    }

    /// The flux condition's derivative in theta is the finite difference of its value, for
    /// either injection, and its derivative in nu is wall_n / wall times the value; far from
    /// the plate's speed (large tau) the two injections agree.
    #[test]
    fn the_flux_condition_differentiates_its_injection() {
        let (wall, wall_n) = (0.3, 0.7);
        for e in [1.0, 0.8] {
            for tau in [0.5, 3.0, 40.0] {
                for plate in [Plate::new(e), Plate::new(e).exact()] {
                    let bc = BaseCondition::Flux { tau, plate };
                    for theta in [0.6, 1.0, 1.7] {
                        let (j, j_n, j_t) = bc.injection(wall, wall_n, theta);
                        let h = 1e-6 * theta;
                        let fd = (bc.injection(wall, wall_n, theta + h).0
                            - bc.injection(wall, wall_n, theta - h).0)
                            / (2.0 * h);
                        assert!(
                            (j_t - fd).abs() < 1e-6 * fd.abs().max(1e-3),
                            "{plate:?} {tau} {theta}"
                        );
                        assert!((j_n - j * wall_n / wall).abs() < 1e-12 * j.abs().max(1.0));
                    }
                }
                if tau == 40.0 {
                    let value = |p: Plate| {
                        BaseCondition::Flux { tau, plate: p }
                            .injection(wall, wall_n, 1.0)
                            .0
                    };
                    let (a, b) = (value(Plate::new(e)), value(Plate::new(e).exact()));
                    assert!((a - b).abs() < 0.05 * a.abs(), "e={e}: {a} vs {b}");
                }
            }
        }
    }

    /// An elastic Enskog layer is stable, on a thermal wall and on an adiabatic one (the flux
    /// condition of an elastic plate at rest, either injection).
    #[test]
    fn elastic_enskog_layer_is_stable() {
        let tr = Transport::Enskog {
            area_fraction: 0.11,
            restitution: 1.0,
            heat_flux: 1.0,
        };
        let b = closure_base::solve(tr, 0.5, 0.0, 1.0, Method::Chebyshev, 32).unwrap();
        let at_rest = |plate| BaseCondition::Flux {
            tau: f64::INFINITY,
            plate,
        };
        for bc in [
            BaseCondition::Temperature,
            at_rest(Plate::new(1.0)),
            at_rest(Plate::new(1.0).exact()),
        ] {
            let ev = growth_rates(&b, 0.071, std::f64::consts::PI, bc).unwrap();
            assert!(ev[0].re < 1e-9, "{bc:?}: {}", ev[0]);
        }
    }
}
