//! Linear stability of the base state: normal modes exp(i k x + lambda t) of the scaled granular
//! Navier-Stokes equations, their growth rates on a collocation grid, and the neutral dissipation
//! R at which the leading mode of a given k stops decaying.
//!
//! Perturbations (scaled as in `super`): density, temperature and vertical velocity ~ cos(k x),
//! horizontal velocity ~ sin(k x), which makes the problem real and fits free-slip side walls at
//! x = 0 and x = L_x (k = m pi L_z / L_x) as well as periodic ones (k = 2 m pi L_z / L_x).
//!   lambda nu1 = -k nu U - (nu w)'
//!   nu lambda U = k p1 + (K/4) [ -k mu (k U - w') + (mu (U' - k w))' ]
//!   nu lambda w = -p1' - F nu1 + (K/4) [ k mu (U' - k w) + (mu (w' - k U))' ]
//!   nu lambda T1 = -nu T' w - nu T (k U + w') + K [ (mu T1)'' - k^2 mu T1
//!                                                   - R (2 nu T^(3/2) nu1 + (3/2) nu^2 mu T1) ]
//! with p1 = nu T1 + T nu1, mu = T^(1/2) (nu, T the base state). Walls: w = 0, U' = 0 (free
//! slip: smooth disks keep their tangential velocity at flat walls); T1 = 0 at the base (it
//! fixes the temperature), T1' = 0 at the lid (no heat flux).

use nalgebra::{Complex, DMatrix};

use super::base::{self, BaseState};
use super::grid::Resolution;
use super::TheoryError;

/// The growth rates of mode k (scaled by sqrt(T_0 / m) / L_z), sorted by decreasing real part.
pub fn growth_rates(
    base: &BaseState,
    knudsen: f64,
    k: f64,
) -> Result<Vec<Complex<f64>>, TheoryError> {
    let (a, b_diag) = operator(base, knudsen, k);
    eigenvalues(&a, &b_diag, base.grid.len())
}

/// The eigenvalues of lambda B x = A x (B diagonal, zero on the wall rows of U, w, T1 at both
/// walls), sorted by decreasing real part: the wall rows are solved for the wall values and
/// substituted, then the real Schur decomposition of the reduced operator.
pub(crate) fn eigenvalues(
    a: &DMatrix<f64>,
    b_diag: &[f64],
    m: usize,
) -> Result<Vec<Complex<f64>>, TheoryError> {
    let top = m - 1;
    let n = 4 * m;
    // Boundary rows are constraints: solve them for the boundary values and substitute.
    let bnd = [m, m + top, 2 * m, 2 * m + top, 3 * m, 3 * m + top];
    let interior: Vec<usize> = (0..n).filter(|i| !bnd.contains(i)).collect();
    let ni = interior.len();
    let abb = DMatrix::from_fn(6, 6, |r, c| a[(bnd[r], bnd[c])]);
    let abi = DMatrix::from_fn(6, ni, |r, c| a[(bnd[r], interior[c])]);
    let x = abb
        .lu()
        .solve(&(-abi))
        .ok_or(TheoryError::Eigen("singular boundary conditions"))?;
    let aib = DMatrix::from_fn(ni, 6, |r, c| a[(interior[r], bnd[c])]);
    let mut mat = DMatrix::from_fn(ni, ni, |r, c| a[(interior[r], interior[c])]) + aib * x;
    for (r, &i) in interior.iter().enumerate() {
        let s = 1.0 / b_diag[i];
        for c in 0..ni {
            mat[(r, c)] *= s;
        }
    }
    if !mat.iter().all(|v| v.is_finite()) {
        return Err(TheoryError::Eigen("non-finite stability operator"));
    }
    let schur = nalgebra::linalg::Schur::try_new(mat, 1e-14, 100_000)
        .ok_or(TheoryError::Eigen("the Schur iteration did not converge"))?;
    let mut ev: Vec<Complex<f64>> = schur.complex_eigenvalues().iter().copied().collect();
    ev.sort_by(|p, q| q.re.total_cmp(&p.re));
    Ok(ev)
}

/// The full operator A and the diagonal of B in lambda B x = A x, unknowns (nu1, U, w, T1)
/// at every node; boundary rows hold the wall conditions (B = 0 there).
fn operator(base: &BaseState, kn: f64, k: f64) -> (DMatrix<f64>, Vec<f64>) {
    let g = &base.grid;
    let m = g.len();
    let top = m - 1;
    let d = &g.d1;
    let nu = &base.density;
    let t = &base.temperature;
    let dt = base.temperature_gradient();
    let mu: Vec<f64> = t.iter().map(|t| t.sqrt()).collect();
    let f = base.froude;
    let r = base.dissipation;
    let diag = |v: &[f64]| DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(v));
    let (dnu, dt0, dmu) = (diag(nu), diag(t), diag(&mu));
    let eye = DMatrix::<f64>::identity(m, m);
    let visc = kn / 4.0;
    // (mu X')' and the cross terms of the viscous stress.
    let lap_mu = d * &dmu * d - &dmu * (k * k);
    let cross = (&dmu * d - d * &dmu) * k;

    let mut a = DMatrix::<f64>::zeros(4 * m, 4 * m);
    let mut put = |bi: usize, bj: usize, blk: &DMatrix<f64>| {
        a.view_mut((bi * m, bj * m), (m, m)).copy_from(blk);
    };
    // Continuity.
    put(0, 1, &(&dnu * -k));
    put(0, 2, &-(d * &dnu));
    // Horizontal momentum.
    put(1, 0, &(&dt0 * k));
    put(1, 3, &(&dnu * k));
    put(1, 1, &(&lap_mu * visc));
    put(1, 2, &(&cross * visc));
    // Vertical momentum.
    put(2, 0, &(-(d * &dt0) - &eye * f));
    put(2, 3, &-(d * &dnu));
    put(2, 1, &(&cross * visc));
    put(2, 2, &(&lap_mu * visc));
    // Heat.
    let nu_t32: Vec<f64> = (0..m).map(|i| nu[i] * t[i].powf(1.5)).collect();
    let nu_t: Vec<f64> = (0..m).map(|i| nu[i] * t[i]).collect();
    let nu_dt: Vec<f64> = (0..m).map(|i| nu[i] * dt[i]).collect();
    let loss: Vec<f64> = (0..m).map(|i| 1.5 * r * nu[i] * nu[i] * mu[i]).collect();
    put(3, 0, &(diag(&nu_t32) * (-2.0 * kn * r)));
    put(3, 1, &(diag(&nu_t) * -k));
    put(3, 2, &(-diag(&nu_dt) - diag(&nu_t) * d));
    put(3, 3, &((&g.d2 * &dmu - &dmu * (k * k) - diag(&loss)) * kn));

    let mut b = vec![1.0; 4 * m];
    for blk in 1..4 {
        for i in 0..m {
            b[blk * m + i] = nu[i];
        }
    }
    // Wall conditions.
    let mut set_row = |row: usize, block: usize, coef: &dyn Fn(usize) -> f64| {
        for c in 0..4 * m {
            a[(row, c)] = 0.0;
        }
        for c in 0..m {
            a[(row, block * m + c)] = coef(c);
        }
    };
    for node in [0, top] {
        set_row(m + node, 1, &|c| d[(node, c)]);
        set_row(2 * m + node, 2, &|c| if c == node { 1.0 } else { 0.0 });
    }
    set_row(3 * m, 3, &|c| if c == 0 { 1.0 } else { 0.0 });
    set_row(3 * m + top, 3, &|c| d[(top, c)]);
    for i in [m, m + top, 2 * m, 2 * m + top, 3 * m, 3 * m + top] {
        b[i] = 0.0;
    }
    (a, b)
}

/// The leading growth rate of mode k at dissipation R.
pub fn leading(
    froude: f64,
    knudsen: f64,
    dissipation: f64,
    height: f64,
    k: f64,
    res: Resolution,
) -> Result<Complex<f64>, TheoryError> {
    let b = base::solve_trimmed(froude, dissipation, height, res)?;
    Ok(growth_rates(&b, knudsen, k)?[0])
}

/// The neutral R of mode k: Re lambda_max(R) = 0, or None when the mode stays stable up to
/// `r_max`. `guess` starts the bracket search.
#[allow(clippy::too_many_arguments)]
pub fn neutral_dissipation(
    froude: f64,
    knudsen: f64,
    height: f64,
    k: f64,
    res: Resolution,
    guess: f64,
    r_max: f64,
) -> Result<Option<f64>, TheoryError> {
    let growth = |r: f64| leading(froude, knudsen, r, height, k, res).map(|l| l.re);
    neutral_by(growth, guess, r_max, || TheoryError::UnstableElastic {
        froude,
        knudsen,
        k,
    })
}

/// The root in R of `growth` (a leading growth rate's real part): bracketed from `guess`
/// (doubling up to `r_max`, halving down to 1e-6, where `unstable` is the error), then Illinois
/// regula falsi to 1e-9 relative. None when growth stays negative up to `r_max`.
pub fn neutral_by(
    growth: impl Fn(f64) -> Result<f64, TheoryError>,
    guess: f64,
    r_max: f64,
    unstable: impl Fn() -> TheoryError,
) -> Result<Option<f64>, TheoryError> {
    // Bracket [lo, hi] with growth(lo) < 0 <= growth(hi).
    let mut hi = guess.clamp(1e-3, r_max);
    let mut g_hi = growth(hi)?;
    let (mut lo, mut g_lo);
    if g_hi < 0.0 {
        loop {
            lo = hi;
            g_lo = g_hi;
            if hi >= r_max {
                return Ok(None);
            }
            hi = (hi * 2.0).min(r_max);
            g_hi = growth(hi)?;
            if g_hi >= 0.0 {
                break;
            }
        }
    } else {
        loop {
            lo = hi / 2.0;
            g_lo = growth(lo)?;
            if g_lo < 0.0 {
                break;
            }
            hi = lo;
            g_hi = g_lo;
            if lo < 1e-6 {
                return Err(unstable());
            }
        }
    }
    // Illinois regula falsi in R, to 1e-9 relative.
    let mut side = 0;
    for _ in 0..200 {
        let x = (lo * g_hi - hi * g_lo) / (g_hi - g_lo);
        let x = if x.is_finite() && x > lo && x < hi {
            x
        } else {
            0.5 * (lo + hi)
        };
        let gx = growth(x)?;
        if gx < 0.0 {
            lo = x;
            g_lo = gx;
            if side == -1 {
                g_hi /= 2.0;
            }
            side = -1;
        } else {
            hi = x;
            g_hi = gx;
            if side == 1 {
                g_lo /= 2.0;
            }
            side = 1;
        }
        if hi - lo < 1e-9 * hi {
            break;
        }
    }
    Ok(Some(0.5 * (lo + hi)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::theory::Method;

    /// An elastic layer is stable: every mode decays (or is neutral) at R = 0.
    #[test]
    fn elastic_layer_is_stable() {
        let b = base::solve(1.0, 0.0, 1.0, Method::Chebyshev, 32).unwrap();
        for k in [std::f64::consts::PI, 3.0 * std::f64::consts::PI] {
            let ev = growth_rates(&b, 0.071, k).unwrap();
            assert!(ev[0].re < 0.0, "k={k}: leading {}", ev[0]);
        }
    }
}
