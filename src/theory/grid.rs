//! Discretisations of the layer's height [0, h]: Chebyshev collocation (the spectral method) and
//! fourth-order finite differences (the independent check), each with its derivative matrices and
//! quadrature weights.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// How the height is discretised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Chebyshev-Gauss-Lobatto collocation with Clenshaw-Curtis quadrature (spectral accuracy).
    Chebyshev,
    /// Uniform grid, fourth-order finite differences and composite Simpson quadrature.
    FiniteDifference,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Chebyshev => "chebyshev",
            Method::FiniteDifference => "finite-difference",
        }
    }

    /// Grid intervals used unless told otherwise: where R_c at the paper's fig. 2 scene has
    /// converged to 0.1 % (docs/THEORY.md).
    pub fn default_intervals(self) -> usize {
        match self {
            Method::Chebyshev => 40,
            Method::FiniteDifference => 200,
        }
    }
}

/// How the layer is discretised: the method, its grid intervals and where a thinned-out top
/// is cut (`base::solve_trimmed`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resolution {
    pub method: Method,
    /// Grid intervals.
    pub n: usize,
    /// Density contrast nu / max nu below which the top of the layer is cut.
    pub cut: f64,
}

/// The default cut: the gas above holds about a millionth of the floor's density.
pub const DEFAULT_CUT: f64 = 1e-6;

impl Default for Resolution {
    /// Chebyshev at its default intervals, the default cut.
    fn default() -> Self {
        Resolution::new(Method::Chebyshev, Method::Chebyshev.default_intervals())
    }
}

impl Resolution {
    /// `n` intervals of `method`, the default cut.
    pub fn new(method: Method, n: usize) -> Resolution {
        Resolution {
            method,
            n,
            cut: DEFAULT_CUT,
        }
    }
}

/// Nodes z_0 = 0 < ... < z_n = h, first and second derivative matrices, quadrature weights.
#[derive(Clone, Debug)]
pub struct Grid {
    pub method: Method,
    pub z: Vec<f64>,
    pub d1: DMatrix<f64>,
    pub d2: DMatrix<f64>,
    pub weights: Vec<f64>,
}

impl Grid {
    /// `n` intervals (n + 1 nodes) on [0, h].
    pub fn new(method: Method, n: usize, h: f64) -> Grid {
        match method {
            Method::Chebyshev => chebyshev(n, h),
            Method::FiniteDifference => finite_difference(n, h),
        }
    }

    pub fn len(&self) -> usize {
        self.z.len()
    }

    pub fn is_empty(&self) -> bool {
        self.z.is_empty()
    }

    /// Index of the top node.
    pub fn top(&self) -> usize {
        self.z.len() - 1
    }

    /// The integral of nodal values over [0, h].
    pub fn integrate(&self, f: &[f64]) -> f64 {
        self.weights.iter().zip(f).map(|(w, f)| w * f).sum()
    }

    /// The interpolant of nodal values `f` at height `z` (clamped to [0, h]): barycentric
    /// (exact for the Chebyshev polynomial interpolant) or piecewise cubic Lagrange.
    #[allow(clippy::needless_range_loop)] // node indices run over several arrays at once
    pub fn interpolate(&self, f: &[f64], z: f64) -> f64 {
        let n = self.len();
        let z = z.clamp(self.z[0], self.z[n - 1]);
        match self.method {
            Method::Chebyshev => {
                let (mut num, mut den) = (0.0, 0.0);
                for j in 0..n {
                    let d = z - self.z[j];
                    if d == 0.0 {
                        return f[j];
                    }
                    let sign = if j % 2 == 0 { 1.0 } else { -1.0 };
                    let w = if j == 0 || j == n - 1 {
                        0.5 * sign
                    } else {
                        sign
                    } / d;
                    num += w * f[j];
                    den += w;
                }
                num / den
            }
            Method::FiniteDifference => {
                let dz = self.z[1] - self.z[0];
                let i = ((z / dz).floor() as usize).clamp(1, n - 3) - 1;
                let mut sum = 0.0;
                for a in i..i + 4 {
                    let mut l = 1.0;
                    for b in i..i + 4 {
                        if a != b {
                            l *= (z - self.z[b]) / (self.z[a] - self.z[b]);
                        }
                    }
                    sum += l * f[a];
                }
                sum
            }
        }
    }

    /// The running integral F(z_i) = int_0^{z_i} f, by the same rule on each node's sub-interval
    /// (Chebyshev: the spectral integration matrix; finite differences: cumulative trapezoid with
    /// end corrections of fourth order).
    pub fn cumulative(&self, f: &[f64]) -> Vec<f64> {
        // NOTE: solves D F = f with F(0) = 0; exact for the polynomial interpolant on the
        // Chebyshev grid and fourth-order accurate on the finite-difference grid.
        let n = self.len();
        let mut a = self.d1.clone();
        let mut rhs = nalgebra::DVector::from_column_slice(f);
        for j in 0..n {
            a[(0, j)] = 0.0;
        }
        a[(0, 0)] = 1.0;
        rhs[0] = 0.0;
        let sol = a
            .lu()
            .solve(&rhs)
            .unwrap_or_else(|| nalgebra::DVector::zeros(n));
        sol.iter().copied().collect()
    }
}

fn chebyshev(n: usize, h: f64) -> Grid {
    let n = n.max(2);
    let x: Vec<f64> = (0..=n)
        .map(|j| (std::f64::consts::PI * j as f64 / n as f64).cos())
        .collect();
    let c = |j: usize| -> f64 {
        let s = if j.is_multiple_of(2) { 1.0 } else { -1.0 };
        if j == 0 || j == n {
            2.0 * s
        } else {
            s
        }
    };
    // Derivative in x on [-1, 1] (Trefethen, Spectral Methods in MATLAB, ch. 6), diagonal by
    // negative row sums.
    let mut dx = DMatrix::<f64>::zeros(n + 1, n + 1);
    for i in 0..=n {
        for j in 0..=n {
            if i != j {
                dx[(i, j)] = c(i) / c(j) / (x[i] - x[j]);
            }
        }
        let s: f64 = (0..=n).filter(|&j| j != i).map(|j| dx[(i, j)]).sum();
        dx[(i, i)] = -s;
    }
    // z = h (1 - x) / 2: node 0 at z = 0, node n at z = h; d/dz = -(2 / h) d/dx.
    let z: Vec<f64> = x.iter().map(|x| h * (1.0 - x) / 2.0).collect();
    let d1 = dx * (-2.0 / h);
    let d2 = &d1 * &d1;
    // Clenshaw-Curtis weights (Trefethen, clencurt).
    let theta: Vec<f64> = (0..=n)
        .map(|j| std::f64::consts::PI * j as f64 / n as f64)
        .collect();
    let mut w = vec![0.0; n + 1];
    let nf = n as f64;
    let mut v = vec![1.0; n + 1];
    if n.is_multiple_of(2) {
        w[0] = 1.0 / (nf * nf - 1.0);
        w[n] = w[0];
        for k in 1..n / 2 {
            let kf = k as f64;
            for (j, vj) in v.iter_mut().enumerate().take(n).skip(1) {
                *vj -= 2.0 * (2.0 * kf * theta[j]).cos() / (4.0 * kf * kf - 1.0);
            }
        }
        for (j, vj) in v.iter_mut().enumerate().take(n).skip(1) {
            *vj -= (nf * theta[j]).cos() / (nf * nf - 1.0);
        }
    } else {
        w[0] = 1.0 / (nf * nf);
        w[n] = w[0];
        for k in 1..=(n - 1) / 2 {
            let kf = k as f64;
            for (j, vj) in v.iter_mut().enumerate().take(n).skip(1) {
                *vj -= 2.0 * (2.0 * kf * theta[j]).cos() / (4.0 * kf * kf - 1.0);
            }
        }
    }
    for j in 1..n {
        w[j] = 2.0 * v[j] / nf;
    }
    let weights = w.iter().map(|w| w * h / 2.0).collect();
    Grid {
        method: Method::Chebyshev,
        z,
        d1,
        d2,
        weights,
    }
}

#[allow(clippy::needless_range_loop)] // stencils index by node
fn finite_difference(n: usize, h: f64) -> Grid {
    // Simpson needs an even number of intervals, the stencils at least 4 of them.
    let n = n.max(4).div_ceil(2) * 2;
    let dz = h / n as f64;
    let z: Vec<f64> = (0..=n).map(|j| j as f64 * dz).collect();
    let mut d1 = DMatrix::<f64>::zeros(n + 1, n + 1);
    let s = 1.0 / (12.0 * dz);
    let first = [-25.0, 48.0, -36.0, 16.0, -3.0];
    let second = [-3.0, -10.0, 18.0, -6.0, 1.0];
    let central = [1.0, -8.0, 0.0, 8.0, -1.0];
    for k in 0..5 {
        d1[(0, k)] = first[k] * s;
        d1[(1, k)] = second[k] * s;
        d1[(n, n - k)] = -first[k] * s;
        d1[(n - 1, n - k)] = -second[k] * s;
    }
    for i in 2..n - 1 {
        for k in 0..5 {
            d1[(i, i + k - 2)] = central[k] * s;
        }
    }
    let d2 = &d1 * &d1;
    let mut weights = vec![0.0; n + 1];
    for j in 0..=n {
        weights[j] = dz / 3.0
            * if j == 0 || j == n {
                1.0
            } else if j % 2 == 1 {
                4.0
            } else {
                2.0
            };
    }
    Grid {
        method: Method::FiniteDifference,
        z,
        d1,
        d2,
        weights,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// exp(z) on [0, 2]: derivatives and integral against the exact values.
    fn check(method: Method, n: usize, tol: f64) {
        let g = Grid::new(method, n, 2.0);
        let f: Vec<f64> = g.z.iter().map(|z| z.exp()).collect();
        let fv = nalgebra::DVector::from_column_slice(&f);
        let d1 = &g.d1 * &fv;
        let d2 = &g.d2 * &fv;
        for i in 0..g.len() {
            assert!((d1[i] - f[i]).abs() < tol * f[i], "{method:?} d1 at {i}");
            assert!(
                (d2[i] - f[i]).abs() < 100.0 * tol * f[i],
                "{method:?} d2 at {i}"
            );
        }
        let exact = 2f64.exp() - 1.0;
        assert!(
            (g.integrate(&f) - exact).abs() < tol * exact,
            "{method:?} integral"
        );
        let cum = g.cumulative(&f);
        for i in 0..g.len() {
            let e = g.z[i].exp() - 1.0;
            assert!(
                (cum[i] - e).abs() < 10.0 * tol * exact,
                "{method:?} cumulative at {i}"
            );
        }
    }

    #[test]
    fn chebyshev_is_spectrally_accurate() {
        check(Method::Chebyshev, 24, 1e-11);
    }

    #[test]
    fn finite_differences_are_fourth_order() {
        check(Method::FiniteDifference, 400, 1e-7);
        // Halving the spacing divides the error of the first derivative by about 16.
        let err = |n: usize| {
            let g = Grid::new(Method::FiniteDifference, n, 2.0);
            let f = nalgebra::DVector::from_iterator(g.len(), g.z.iter().map(|z| z.sin()));
            let d = &g.d1 * &f;
            g.z.iter()
                .zip(d.iter())
                .map(|(z, d)| (d - z.cos()).abs())
                .fold(0.0, f64::max)
        };
        let ratio = err(40) / err(80);
        assert!(ratio > 12.0 && ratio < 40.0, "ratio {ratio}");
    }
}
