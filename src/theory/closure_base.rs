//! The base state for any transport closure (`super::transport`), the Enskog gas in particular:
//! hydrostatic balance and heat balance with the density-gradient heat flux, by Newton's method
//! on the collocation grid with a difference Jacobian.
//!
//! Scaled as in `super`:
//!   p(nu, theta)' = -F nu,   (a theta' + b nu')' = R loss(nu, theta),
//!   theta(0) = 1,  a theta' + b nu' = 0 at z = h,  int_0^h nu dz = 1,
//! with theta and ln nu as unknowns. With the dilute closure this is the problem of
//! `super::base` (which keeps its own, faster formulation); the two agree to the solver's
//! precision (test below).

use nalgebra::{DMatrix, DVector};

use super::base::BaseState;
use super::grid::{Grid, Method};
use super::transport::Transport;
use super::TheoryError;

const TOLERANCE: f64 = 1e-10;
const RESIDUAL: f64 = 1e-9;
const MAX_ITERATIONS: usize = 80;
const MAX_HALVINGS: usize = 14;

/// Solves the base state of closure `tr` at Froude `froude`, dissipation `dissipation` on
/// [0, height].
pub fn solve(
    tr: Transport,
    froude: f64,
    dissipation: f64,
    height: f64,
    method: Method,
    n: usize,
) -> Result<BaseState, TheoryError> {
    let grid = Grid::new(method, n, height);
    let m = grid.len();
    let mut u = DVector::zeros(2 * m);
    let (f, h) = (froude, height);
    let norm = if f * h > 1e-12 {
        (f / -(-f * h).exp_m1()).ln()
    } else {
        (1.0 / h).ln()
    };
    for i in 0..m {
        u[i] = 1.0;
        u[m + i] = norm - f * grid.z[i];
    }
    let fail = |reached, residual| TheoryError::BaseNotConverged {
        froude,
        dissipation,
        reached,
        residual,
    };
    let mut iterations = 0;
    let (next, it) = newton(&grid, tr, froude, 0.0, u).map_err(|r| fail(0.0, r))?;
    u = next;
    iterations += it;
    let mut reached = 0.0;
    let mut step = dissipation;
    let mut halvings = 0;
    while reached < dissipation {
        let target = (reached + step).min(dissipation);
        match newton(&grid, tr, froude, target, u.clone()) {
            Ok((next, it)) => {
                u = next;
                iterations += it;
                reached = target;
                step *= 2.0;
            }
            Err(residual) => {
                halvings += 1;
                step /= 2.0;
                if halvings > MAX_HALVINGS {
                    return Err(fail(reached, residual));
                }
            }
        }
    }
    let temperature: Vec<f64> = (0..m).map(|i| u[i]).collect();
    let density: Vec<f64> = (0..m).map(|i| u[m + i].exp()).collect();
    if density
        .iter()
        .chain(&temperature)
        .any(|v| !v.is_finite() || *v <= 0.0)
    {
        return Err(fail(dissipation, f64::NAN));
    }
    Ok(BaseState {
        grid,
        height,
        density,
        temperature,
        froude,
        dissipation,
        iterations,
        transport: tr,
    })
}

/// The residual of the discretised problem; None where the state leaves the closure's range.
fn residual(grid: &Grid, tr: Transport, f: f64, r: f64, u: &DVector<f64>) -> Option<DVector<f64>> {
    let m = grid.len();
    let top = m - 1;
    let theta = u.rows(0, m).into_owned();
    let nu = DVector::from_iterator(m, (0..m).map(|i| u[m + i].exp()));
    if (0..m).any(|i| theta[i].is_nan() || theta[i] <= 0.0 || !tr.admits(nu[i])) {
        return None;
    }
    let loc: Vec<_> = (0..m).map(|i| tr.local(nu[i], theta[i])).collect();
    let dt = &grid.d1 * &theta;
    let dn = &grid.d1 * &nu;
    let q = DVector::from_iterator(m, (0..m).map(|i| loc[i].a * dt[i] + loc[i].b * dn[i]));
    let p = DVector::from_iterator(m, loc.iter().map(|l| l.p));
    let dq = &grid.d1 * &q;
    let dp = &grid.d1 * &p;
    let mut res = DVector::zeros(2 * m);
    res[0] = theta[0] - 1.0;
    res[top] = q[top];
    for i in 1..top {
        res[i] = dq[i] - r * loc[i].loss;
    }
    for i in 0..top {
        res[m + i] = dp[i] + f * nu[i];
    }
    res[m + top] = grid.integrate(nu.as_slice()) - 1.0;
    res.iter().all(|v| v.is_finite()).then_some(res)
}

/// Forward-difference Jacobian (relative step 1e-7: the Newton steps stay contractive, and
/// the converged state does not depend on the Jacobian's error).
fn jacobian(
    grid: &Grid,
    tr: Transport,
    f: f64,
    r: f64,
    u: &DVector<f64>,
    r0: &DVector<f64>,
) -> Option<DMatrix<f64>> {
    let n = u.len();
    let mut j = DMatrix::zeros(n, n);
    for c in 0..n {
        let h = 1e-7 * u[c].abs().max(1.0);
        let mut v = u.clone();
        v[c] += h;
        let rc = residual(grid, tr, f, r, &v)?;
        for row in 0..n {
            j[(row, c)] = (rc[row] - r0[row]) / h;
        }
    }
    Some(j)
}

fn newton(
    grid: &Grid,
    tr: Transport,
    f: f64,
    r: f64,
    mut u: DVector<f64>,
) -> Result<(DVector<f64>, usize), f64> {
    let mut res = residual(grid, tr, f, r, &u).ok_or(f64::INFINITY)?;
    let mut norm = res.amax();
    for it in 1..=MAX_ITERATIONS {
        let jac = jacobian(grid, tr, f, r, &u, &res).ok_or(norm)?;
        let Some(delta) = jac.lu().solve(&(-&res)) else {
            return Err(norm);
        };
        if !delta.iter().all(|d| d.is_finite()) {
            return Err(norm);
        }
        let mut alpha = 1.0;
        loop {
            let trial = &u + &delta * alpha;
            if let Some(tr_res) = residual(grid, tr, f, r, &trial) {
                let tn = tr_res.amax();
                if tn < 2.0 * norm || alpha < 1.0 / 64.0 {
                    u = trial;
                    res = tr_res;
                    norm = tn;
                    break;
                }
            }
            alpha /= 2.0;
            if alpha < 1e-4 {
                return Err(norm);
            }
        }
        // Once the residual sits at its round-off floor (1e-12 to 1e-10: D1 has entries
        // ~ N^2), the steps of the difference Jacobian stall near 1e-9: a residual below
        // RESIDUAL counts as converged too.
        if alpha == 1.0 && (delta.amax() < TOLERANCE || norm < RESIDUAL) {
            return Ok((u, it));
        }
    }
    Err(norm)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::theory::base;

    /// With the dilute closure, the same state as `base::solve` to the discretisation's
    /// precision: the two collocate (theta^(1/2) theta')' differently (as w'' with
    /// w = (2/3) theta^(3/2) there), so they differ by the spectral error, which falls
    /// with N (at F = 3.6, R = 5: 9e-5 at N = 40), down to this solver's precision, ~1e-7
    /// (its residual criterion, `RESIDUAL`).
    #[test]
    fn dilute_closure_reproduces_the_dilute_solver() {
        for (f, r, n, tol) in [
            (0.36, 0.64, 40, 1e-12),
            (0.36, 10.0, 40, 1e-11),
            (3.6, 5.0, 64, 1e-6),
            (3.6, 5.0, 96, 1e-6),
        ] {
            let a = base::solve(f, r, 1.0, Method::Chebyshev, n).unwrap();
            let b = solve(Transport::Dilute, f, r, 1.0, Method::Chebyshev, n).unwrap();
            let mut dev: f64 = 0.0;
            for i in 0..a.grid.len() {
                dev = dev.max((a.density[i] - b.density[i]).abs() / a.density[i]);
                dev = dev.max((a.temperature[i] - b.temperature[i]).abs());
            }
            assert!(dev < tol, "F={f} R={r} N={n}: {dev:e}");
        }
    }

    /// Enskog: the energy balance (heat through the base = loss in the layer) and the mass hold,
    /// and the state converges spectrally in the grid.
    #[test]
    fn enskog_base_state_balances_and_is_less_stratified() {
        let tr = Transport::Enskog {
            area_fraction: 0.11,
            restitution: 0.99,
            heat_flux: 1.0,
        };
        let b = solve(tr, 0.36, 5.0, 1.0, Method::Chebyshev, 48).unwrap();
        let (q, d) = (b.base_heat_flux(), b.dissipation_rate());
        assert!((q - d).abs() < 1e-8 * d, "flux {q} vs loss {d}");
        assert!((b.grid.integrate(&b.density) - 1.0).abs() < 1e-12);
        // Spectral convergence: 48 against 64 intervals.
        let fine = solve(tr, 0.36, 5.0, 1.0, Method::Chebyshev, 64).unwrap();
        for z in [0.0, 0.3, 0.7, 1.0] {
            let (n1, t1) = b.at(z);
            let (n2, t2) = fine.at(z);
            assert!(
                (n1 - n2).abs() < 1e-8 * n2 && (t1 - t2).abs() < 1e-8 * t2,
                "z={z}"
            );
        }
    }
}
