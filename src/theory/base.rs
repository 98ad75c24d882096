//! The static, laterally uniform base state of the layer: hydrostatic balance and heat balance
//! of dilute inelastic hard disks, solved by Newton's method on a collocation grid.
//!
//! Scaled as in `super` (z by L_z, T by T_0, n by N / (L_x L_z)):
//!   (nu theta)' = -F nu,    (theta^(1/2) theta')' = R nu^2 theta^(3/2),
//!   theta(0) = 1,  theta'(h) = 0,  int_0^h nu dz = 1,
//! with w = (2/3) theta^(3/2) and s = ln(nu theta) as unknowns, so that the heat equation reads
//! w'' = R e^(2s) theta^(-1/2) and the hydrostatic one s' = -F / theta.

use nalgebra::{DMatrix, DVector};

use super::grid::{Grid, Method, Resolution};
use super::transport::Transport;
use super::TheoryError;

/// The base state on its grid (scaled units).
#[derive(Clone, Debug)]
pub struct BaseState {
    pub grid: Grid,
    /// Height of the top boundary h (1 with the lid at L_z).
    pub height: f64,
    /// nu(z) = n / <n>.
    pub density: Vec<f64>,
    /// theta(z) = T / T_0.
    pub temperature: Vec<f64>,
    pub froude: f64,
    pub dissipation: f64,
    /// Newton iterations used (summed over the continuation steps).
    pub iterations: usize,
    /// The transport closure the state was solved with.
    pub transport: Transport,
}

impl BaseState {
    /// p = nu theta.
    pub fn pressure(&self) -> Vec<f64> {
        self.density
            .iter()
            .zip(&self.temperature)
            .map(|(n, t)| n * t)
            .collect()
    }

    /// d theta / dz at the nodes.
    pub fn temperature_gradient(&self) -> Vec<f64> {
        let t = DVector::from_column_slice(&self.temperature);
        (&self.grid.d1 * t).iter().copied().collect()
    }

    /// Upward heat flux through the base, divided by K: -theta^(1/2) theta' at z = 0 (dilute),
    /// -(a theta' + b nu') with the closure's coefficients (`super::transport`).
    pub fn base_heat_flux(&self) -> f64 {
        if self.transport != Transport::Dilute {
            let l = self.transport.local(self.density[0], self.temperature[0]);
            let n = DVector::from_column_slice(&self.density);
            let dn = (&self.grid.d1 * n)[0];
            return -(l.a * self.temperature_gradient()[0] + l.b * dn);
        }
        -self.temperature[0].sqrt() * self.temperature_gradient()[0]
    }

    /// Energy dissipated by collisions in the whole layer, divided by K: R int nu^2 theta^(3/2)
    /// (times chi with the Enskog closure).
    pub fn dissipation_rate(&self) -> f64 {
        if self.transport != Transport::Dilute {
            let f: Vec<f64> = (0..self.grid.len())
                .map(|i| {
                    self.transport
                        .local(self.density[i], self.temperature[i])
                        .loss
                })
                .collect();
            return self.dissipation * self.grid.integrate(&f);
        }
        let f: Vec<f64> = self
            .density
            .iter()
            .zip(&self.temperature)
            .map(|(n, t)| n * n * t.powf(1.5))
            .collect();
        self.dissipation * self.grid.integrate(&f)
    }

    /// (nu, theta) at height z by the grid's interpolant; above h (a layer truncated where the
    /// gas has thinned out, see `super::Lid`) the barometric continuation at the top temperature.
    pub fn at(&self, z: f64) -> (f64, f64) {
        let top = self.grid.top();
        if z > self.height {
            let t = self.temperature[top];
            let n = self.density[top] * (-self.froude * (z - self.height) / t).exp();
            return (n, t);
        }
        (
            self.grid.interpolate(&self.density, z),
            self.grid.interpolate(&self.temperature, z),
        )
    }
}

// NOTE: Newton converges quadratically: a step below 1e-10 leaves an error near 1e-20, far
// below the discretisation's; a tighter test only chases round-off on fine grids.
const TOLERANCE: f64 = 1e-10;
const MAX_ITERATIONS: usize = 60;
const MAX_HALVINGS: usize = 14;

/// The base state on [0, height], cut lower where the gas has thinned out: where nu drops below
/// `res.cut` times its maximum, the top moves down to that height (no flux through it) and the
/// state is solved again, up to three times.
// NOTE: a cold top layer of a dissipative gas thins out far faster than the barometric e^-F z;
// left in the grid, its near-vacuum (K / nu ~ 1e10) gives spurious long-wave growth rates that
// change with the resolution (measured at F = 48: R_c 1.82, 1.74, 1.66 at N = 24, 40, 60).
pub fn solve_trimmed(
    froude: f64,
    dissipation: f64,
    height: f64,
    res: Resolution,
) -> Result<BaseState, TheoryError> {
    let (method, n) = (res.method, res.n);
    trimmed(height, res, |h| solve(froude, dissipation, h, method, n))
}

/// The trimming of [`solve_trimmed`] around any base-state solver `solve(height)`.
pub fn trimmed(
    height: f64,
    res: Resolution,
    solve: impl Fn(f64) -> Result<BaseState, TheoryError>,
) -> Result<BaseState, TheoryError> {
    let thin = res.cut;
    let mut b = solve(height)?;
    for _ in 0..3 {
        let max = b.density.iter().copied().fold(0.0, f64::max);
        let Some(i) = (0..b.grid.len()).position(|i| {
            b.density[i] < thin * max && b.density[i..].iter().all(|&v| v < thin * max)
        }) else {
            break;
        };
        let cut = b.grid.z[i.max(1)];
        if cut > 0.95 * b.height {
            break;
        }
        b = solve(cut)?;
    }
    Ok(b)
}

/// Solves the base state at Froude `froude`, dissipation `dissipation`, on [0, height].
pub fn solve(
    froude: f64,
    dissipation: f64,
    height: f64,
    method: Method,
    n: usize,
) -> Result<BaseState, TheoryError> {
    let grid = Grid::new(method, n, height);
    let mut u = elastic_guess(&grid, froude, height);
    let mut iterations = 0;
    // Continuation in R: when Newton fails from the current guess, reach R through halfway
    // points (R/2, 3R/4, ...), each starting from the previous solution.
    let mut reached = 0.0;
    let mut step = dissipation;
    let mut halvings = 0;
    while reached < dissipation {
        let target = (reached + step).min(dissipation);
        match newton(&grid, froude, target, u.clone()) {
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
                    return Err(TheoryError::BaseNotConverged {
                        froude,
                        dissipation,
                        reached,
                        residual,
                    });
                }
            }
        }
    }
    if dissipation == 0.0 {
        let (next, it) =
            newton(&grid, froude, 0.0, u).map_err(|residual| TheoryError::BaseNotConverged {
                froude,
                dissipation,
                reached: 0.0,
                residual,
            })?;
        u = next;
        iterations += it;
    }
    let m = grid.len();
    let temperature: Vec<f64> = (0..m).map(|i| theta_of(u[i])).collect();
    let density: Vec<f64> = (0..m).map(|i| u[m + i].exp() / temperature[i]).collect();
    if density
        .iter()
        .chain(&temperature)
        .any(|v| !v.is_finite() || *v <= 0.0)
    {
        return Err(TheoryError::BaseNotConverged {
            froude,
            dissipation,
            reached: dissipation,
            residual: f64::NAN,
        });
    }
    Ok(BaseState {
        grid,
        height,
        density,
        temperature,
        froude,
        dissipation,
        iterations,
        transport: Transport::Dilute,
    })
}

fn theta_of(w: f64) -> f64 {
    (1.5 * w).powf(2.0 / 3.0)
}

/// The elastic, isothermal solution: theta = 1, nu = F e^(-F z) / (1 - e^(-F h)).
fn elastic_guess(grid: &Grid, f: f64, h: f64) -> DVector<f64> {
    let m = grid.len();
    let mut u = DVector::zeros(2 * m);
    let norm = if f * h > 1e-12 {
        (f / -(-f * h).exp_m1()).ln()
    } else {
        (1.0 / h).ln()
    };
    for i in 0..m {
        u[i] = 2.0 / 3.0;
        u[m + i] = norm - f * grid.z[i];
    }
    u
}

fn residual(grid: &Grid, f: f64, r: f64, u: &DVector<f64>) -> DVector<f64> {
    let m = grid.len();
    let top = m - 1;
    let w = u.rows(0, m);
    let s = u.rows(m, m);
    let d2w = &grid.d2 * w;
    let d1w = &grid.d1 * w;
    let d1s = &grid.d1 * s;
    let mut res = DVector::zeros(2 * m);
    res[0] = w[0] - 2.0 / 3.0;
    res[top] = d1w[top];
    for i in 1..top {
        res[i] = d2w[i] - r * (2.0 * s[i]).exp() * (1.5 * w[i]).powf(-1.0 / 3.0);
    }
    for i in 0..top {
        res[m + i] = d1s[i] + f * (1.5 * w[i]).powf(-2.0 / 3.0);
    }
    let mass: f64 = (0..m)
        .map(|j| grid.weights[j] * s[j].exp() * (1.5 * w[j]).powf(-2.0 / 3.0))
        .sum();
    res[m + top] = mass - 1.0;
    res
}

fn jacobian(grid: &Grid, f: f64, r: f64, u: &DVector<f64>) -> DMatrix<f64> {
    let m = grid.len();
    let top = m - 1;
    let mut j = DMatrix::zeros(2 * m, 2 * m);
    j[(0, 0)] = 1.0;
    for c in 0..m {
        j[(top, c)] = grid.d1[(top, c)];
    }
    for i in 1..top {
        for c in 0..m {
            j[(i, c)] = grid.d2[(i, c)];
        }
        let e = (2.0 * u[m + i]).exp();
        let x = 1.5 * u[i];
        j[(i, i)] += r * e * 0.5 * x.powf(-4.0 / 3.0);
        j[(i, m + i)] = -2.0 * r * e * x.powf(-1.0 / 3.0);
    }
    for i in 0..top {
        for c in 0..m {
            j[(m + i, m + c)] = grid.d1[(i, c)];
        }
        j[(m + i, i)] = -f * (1.5 * u[i]).powf(-5.0 / 3.0);
    }
    for c in 0..m {
        let e = u[m + c].exp();
        let x = 1.5 * u[c];
        j[(m + top, m + c)] = grid.weights[c] * e * x.powf(-2.0 / 3.0);
        j[(m + top, c)] = -grid.weights[c] * e * x.powf(-5.0 / 3.0);
    }
    j
}

/// Damped Newton iteration; Err carries the last residual norm.
fn newton(grid: &Grid, f: f64, r: f64, mut u: DVector<f64>) -> Result<(DVector<f64>, usize), f64> {
    let m = grid.len();
    let mut res = residual(grid, f, r, &u);
    let mut norm = res.amax();
    for it in 1..=MAX_ITERATIONS {
        let jac = jacobian(grid, f, r, &u);
        let Some(delta) = jac.lu().solve(&(-&res)) else {
            return Err(norm);
        };
        if !delta.iter().all(|d| d.is_finite()) {
            return Err(norm);
        }
        // Backtracking: keep w > 0 (a positive temperature) and do not let the residual grow
        // by more than a factor 2 (Newton may pass through a larger residual near a solution).
        let mut alpha = 1.0;
        loop {
            let trial = &u + &delta * alpha;
            let positive = (0..m).all(|i| trial[i] > 0.0);
            if positive {
                let tr = residual(grid, f, r, &trial);
                let tn = tr.amax();
                if tn.is_finite() && (tn < 2.0 * norm || alpha < 1.0 / 64.0) {
                    u = trial;
                    res = tr;
                    norm = tn;
                    break;
                }
            }
            alpha /= 2.0;
            if alpha < 1e-4 {
                return Err(norm);
            }
        }
        if alpha == 1.0 && delta.amax() < TOLERANCE {
            return Ok((u, it));
        }
    }
    Err(norm)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// R = 0: isothermal, barometric nu = F e^(-F z) / (1 - e^(-F)), to 1e-8.
    #[test]
    fn elastic_limit_is_barometric() {
        // Spectral: 1e-8; fourth-order differences on 200 intervals: 1e-6 (error ~ (F dz)^4).
        for (method, n, tol) in [
            (Method::Chebyshev, 40, 1e-8),
            (Method::FiniteDifference, 200, 1e-6),
        ] {
            for f in [0.1, 1.0, 3.6, 10.0] {
                let b = solve(f, 0.0, 1.0, method, n).unwrap();
                for (i, z) in b.grid.z.iter().enumerate() {
                    let exact = f * (-f * z).exp() / -(-f).exp_m1();
                    assert!((b.temperature[i] - 1.0).abs() < tol, "{method:?} F={f} T");
                    assert!(
                        (b.density[i] - exact).abs() < tol * exact,
                        "{method:?} F={f} z={z}: {} vs {exact}",
                        b.density[i]
                    );
                }
            }
        }
    }

    /// Energy balance: the heat that enters through the base is dissipated in the layer.
    #[test]
    fn base_heat_flux_equals_total_dissipation() {
        for (f, r) in [(0.36, 0.64), (0.36, 10.0), (1.6, 5.0), (3.6, 10.0)] {
            let b = solve(f, r, 1.0, Method::Chebyshev, 128).unwrap();
            let (q, d) = (b.base_heat_flux(), b.dissipation_rate());
            assert!(q > 0.0);
            assert!(
                (q - d).abs() < 1e-8 * d,
                "F={f} R={r}: flux {q} vs dissipation {d}"
            );
        }
    }

    /// Mass constraint and hydrostatic balance p' = -F nu hold on the solution.
    #[test]
    fn mass_and_hydrostatics_hold() {
        let b = solve(0.36, 10.0, 1.0, Method::Chebyshev, 64).unwrap();
        assert!((b.grid.integrate(&b.density) - 1.0).abs() < 1e-12);
        let p = DVector::from_column_slice(&b.pressure());
        let dp = &b.grid.d1 * p;
        for i in 0..b.grid.len() {
            let res = dp[i] + 0.36 * b.density[i];
            assert!(res.abs() < 1e-8, "node {i}: p' + F nu = {res}");
        }
        // Inelastic collisions cool the gas with height.
        let t = &b.temperature;
        assert!(t.windows(2).all(|w| w[1] < w[0] + 1e-12));
        assert!(t[t.len() - 1] < 0.9);
    }

    /// The two discretisations give the same profile.
    #[test]
    fn chebyshev_and_finite_differences_agree() {
        let c = solve(0.36, 10.0, 1.0, Method::Chebyshev, 64).unwrap();
        let d = solve(0.36, 10.0, 1.0, Method::FiniteDifference, 200).unwrap();
        for z in [0.0, 0.1, 0.5, 0.9, 1.0] {
            let (nc, tc) = c.at(z);
            let (nd, td) = d.at(z);
            assert!((nc - nd).abs() < 1e-5 * nc, "z={z}: n {nc} vs {nd}");
            assert!((tc - td).abs() < 1e-5 * tc, "z={z}: T {tc} vs {td}");
        }
    }

    /// Too coarse a grid for the cold, dense layer of a strongly dissipative gas: a clear error,
    /// not a profile.
    #[test]
    fn unresolved_base_state_is_an_error() {
        match solve(0.36, 32.0, 1.0, Method::Chebyshev, 16) {
            Err(TheoryError::BaseNotConverged {
                froude,
                dissipation,
                ..
            }) => {
                assert_eq!((froude, dissipation), (0.36, 32.0));
            }
            other => panic!("expected BaseNotConverged, got {other:?}"),
        }
    }

    /// Khain & Meerson's large-F limit for the base state: lengths in units of the barometric
    /// height T_0 / (m g) (z' = F z, nu' = nu / F), the profile no longer depends on F once the
    /// lid is many barometric heights up.
    #[test]
    fn froude_drops_out_of_the_base_state_at_large_froude() {
        let res = Resolution::new(Method::Chebyshev, 48);
        let a = solve_trimmed(20.0, 3.0, 0.8, res).unwrap();
        let b = solve_trimmed(40.0, 3.0, 0.4, res).unwrap();
        for zp in [0.0, 0.5, 1.0, 2.0, 4.0] {
            let (na, ta) = a.at(zp / 20.0);
            let (nb, tb) = b.at(zp / 40.0);
            assert!(
                (na / 20.0 - nb / 40.0).abs() < 1e-6 * na / 20.0,
                "z'={zp}: nu'"
            );
            assert!((ta - tb).abs() < 1e-6 * ta, "z'={zp}: T {ta} vs {tb}");
        }
    }
}
