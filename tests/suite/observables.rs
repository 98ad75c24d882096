//! Observables against analytic values on synthetic snapshots and fields, through the public API.

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sweep::engine::{Accounts, Observer, Snapshot, Species};
use sweep::observe::{
    block_average, circulation, classify, BoxGeometry, CirclePaths, Class, Evidence, Grid,
    Measurement, MeasurementReport, ObservablesSpec, Transition, Verdict,
};

// ---------------------------------------------------------------------------------------------
// Helpers

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.gen();
    let u2: f64 = rng.gen();
    (-2.0 * (1.0 - u1).ln()).sqrt() * (2.0 * PI * u2).cos()
}

/// A spec from TOML (so defaults are the documented ones).
fn spec(toml_text: &str) -> ObservablesSpec {
    toml::from_str(toml_text).unwrap()
}

#[derive(Default)]
struct Disks {
    x: Vec<f64>,
    z: Vec<f64>,
    vx: Vec<f64>,
    vz: Vec<f64>,
    species: Vec<u8>,
}

impl Disks {
    fn push(&mut self, x: f64, z: f64, v: [f64; 2], s: u8) {
        self.x.push(x);
        self.z.push(z);
        self.vx.push(v[0]);
        self.vz.push(v[1]);
        self.species.push(s);
    }
}

/// Gives `m` the snapshot it asks for next.
fn feed(m: &mut Measurement, d: &Disks, masses: &[f64], accounts: &Accounts, events: u64) {
    let time = m.next_sample();
    assert!(time.is_finite(), "the measurement wants no more snapshots");
    let snap = Snapshot {
        time,
        x: &d.x,
        z: &d.z,
        vx: &d.vx,
        vz: &d.vz,
        species: &d.species,
        masses,
        floor_z: 0.0,
        accounts,
        events,
    };
    m.sample(&snap);
}

fn one_species() -> Vec<Species> {
    vec![Species {
        diameter: 1.0,
        mass: 1.0,
    }]
}

fn centres(grid: &Grid) -> impl Iterator<Item = (f64, f64)> + '_ {
    (0..grid.cells()).map(|c| grid.centre(c))
}

/// The report of a measurement fed `samples` snapshots of one disk at each cell centre moving
/// with the velocity field `v`.
fn measure_field_at_centres(
    s: &ObservablesSpec,
    g: BoxGeometry,
    v: impl Fn(f64, f64) -> [f64; 2],
) -> MeasurementReport {
    let mut m = Measurement::new(s, g.clone(), &one_species(), 0.0).unwrap();
    let grid = Grid::new(s.grid[0], s.grid[1], g.lx, g.z_lo, g.lz);
    let mut d = Disks::default();
    for (x, z) in centres(&grid) {
        d.push(x, z, v(x, z), 0);
    }
    while m.next_sample().is_finite() {
        feed(&mut m, &d, &[1.0], &Accounts::default(), 0);
    }
    m.finish()
}

// ---------------------------------------------------------------------------------------------
// Circulation

/// Analytic Phi of a solid-body rotation: (1/L) oint v.dl = Omega R on every circle.
#[test]
fn solid_body_rotation_has_phi_omega_times_mean_radius() {
    let s = spec("window = [0, 1]\ndt_sample = 0.25\ncirculation = true\nmin_samples = 1");
    let g = BoxGeometry {
        lx: 30.0,
        lz: 20.0,
        z_lo: 0.0,
        periodic: false,
    };
    let omega = 0.37;
    let (xc, zc) = (15.0, 10.0);
    let report = measure_field_at_centres(&s, g, |x, z| [-omega * (z - zc), omega * (x - xc)]);
    let paths = CirclePaths::new(30.0, 20.0, s.radii, s.paths, s.points_per_circle);
    let exact = omega * paths.mean_radius();
    // Bilinear interpolation is exact for a linear field inside the lattice of centres (the
    // largest circle stays 1 length unit inside it); only round-off remains.
    let phi = report.phi.unwrap();
    assert!(
        (phi - exact).abs() < 1e-12 * exact,
        "phi = {phi}, exact = {exact}"
    );
    // Every snapshot is the same field: the error is round-off.
    assert!(report.phi_err.unwrap() < 1e-12 * exact);
}

/// Phi's error is that of a ratio (momentum over mass): a steady velocity field carried by a
/// number of disks that changes from snapshot to snapshot and cell to cell has the same cell
/// velocities in every snapshot, so Phi does not fluctuate and its error is round-off. (From
/// the momentum alone, whose fluctuations follow the disk count, it would not be.)
#[test]
fn a_steady_field_carried_by_a_fluctuating_mass_has_no_error_of_phi() {
    let s = spec("window = [0, 25.5]\ndt_sample = 0.1\ncirculation = true\nmin_samples = 1");
    let g = BoxGeometry {
        lx: 30.0,
        lz: 20.0,
        z_lo: 0.0,
        periodic: false,
    };
    let omega = 0.37;
    let (xc, zc) = (15.0, 10.0);
    let grid = Grid::new(s.grid[0], s.grid[1], g.lx, g.z_lo, g.lz);
    let mut m = Measurement::new(&s, g.clone(), &one_species(), 0.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    while m.next_sample().is_finite() {
        let mut d = Disks::default();
        for (x, z) in centres(&grid) {
            for _ in 0..rng.gen_range(1..=4) {
                d.push(x, z, [-omega * (z - zc), omega * (x - xc)], 0);
            }
        }
        feed(&mut m, &d, &[1.0], &Accounts::default(), 0);
    }
    let report = m.finish();
    let exact =
        omega * CirclePaths::new(30.0, 20.0, s.radii, s.paths, s.points_per_circle).mean_radius();
    let phi = report.phi.unwrap();
    assert!(
        (phi - exact).abs() < 1e-12 * exact,
        "phi = {phi}, exact = {exact}"
    );
    let e = report.phi_estimate.unwrap();
    assert!(e.err < 1e-9 * exact, "{e:?}");
    assert!(e.err_blocking < 1e-9 * exact, "{e:?}");
}

/// Velocity of the single roll psi = sin(pi x / L) sin(pi z / L), v = (d psi/dz, -d psi/dx).
fn single_roll(l: f64) -> impl Fn(f64, f64) -> [f64; 2] {
    move |x, z| {
        let k = PI / l;
        [
            k * (k * x).sin() * (k * z).cos(),
            -k * (k * x).cos() * (k * z).sin(),
        ]
    }
}

#[test]
fn single_roll_phi_matches_the_quadrature_of_the_analytic_field() {
    let l = 1.0;
    let v = single_roll(l);
    let s = spec("window = [0, 1]\ncirculation = true");
    let grid = Grid::new(s.grid[0], s.grid[1], l, 0.0, l);
    let paths = CirclePaths::new(l, l, s.radii, s.paths, s.points_per_circle);
    let field: Vec<Option<[f64; 2]>> = centres(&grid).map(|(x, z)| Some(v(x, z))).collect();
    let estimate = circulation(&grid, &paths, &field).unwrap();
    // The exact line integrals, by a 10^5-point rule on the analytic field (spectrally
    // accurate for a smooth periodic integrand).
    let n = 100_000;
    let exact = paths
        .radii
        .iter()
        .map(|&r| {
            (0..n)
                .map(|k| {
                    let t = 2.0 * PI * k as f64 / n as f64;
                    let w = v(0.5 * l + r * t.cos(), 0.5 * l + r * t.sin());
                    -w[0] * t.sin() + w[1] * t.cos()
                })
                .sum::<f64>()
                / n as f64
        })
        .sum::<f64>()
        / paths.radii.len() as f64;
    // Bilinear interpolation error bound (h_x^2 |f_xx| + h_z^2 |f_zz|) / 8 per component, with
    // |f_xx|, |f_zz| <= (pi / L)^3 here; sqrt(2) for v . t; the 64-point rule on the
    // analytic field adds only round-off.
    let bound = 2f64.sqrt() * (grid.dx.powi(2) + grid.dz.powi(2)) / 8.0 * (PI / l).powi(3) + 1e-12;
    assert!(exact > 0.1, "a counter-clockwise roll: exact = {exact}");
    assert!(
        (estimate - exact).abs() < bound,
        "estimate {estimate}, exact {exact}, bound {bound}"
    );
}

#[test]
fn two_mirrored_rolls_have_zero_circulation() {
    // psi = sin(2 pi x / L) sin(pi z / L) is odd about x = L/2: the two rolls cancel exactly.
    let l = 1.0;
    let k = PI / l;
    let v = |x: f64, z: f64| {
        [
            k * (2.0 * k * x).sin() * (k * z).cos(),
            -2.0 * k * (2.0 * k * x).cos() * (k * z).sin(),
        ]
    };
    let s = spec("window = [0, 1]\ndt_sample = 0.5\ncirculation = true\nmin_samples = 1");
    let report = measure_field_at_centres(
        &s,
        BoxGeometry {
            lx: l,
            lz: l,
            z_lo: 0.0,
            periodic: false,
        },
        v,
    );
    let phi = report.phi.unwrap();
    // Round-off of sums of O(10) terms of size O(2 pi).
    assert!(phi.abs() < 1e-12, "phi = {phi}");
    // While one roll alone has Phi of order 1.
    let one = measure_field_at_centres(
        &s,
        BoxGeometry {
            lx: l,
            lz: l,
            z_lo: 0.0,
            periodic: false,
        },
        single_roll(l),
    );
    assert!(one.phi.unwrap() > 0.1);
}

// ---------------------------------------------------------------------------------------------
// Roll count

const ROLL_LX: f64 = 24.0;
const ROLL_LZ: f64 = 12.0;

/// Velocity of psi = sin(k pi x / L_x + phase) sin(pi z / L_z), scaled to a largest speed `amp`.
fn rolls_field(k: f64, phase: f64, amp: f64) -> impl Fn(f64, f64) -> [f64; 2] {
    let (a, b) = (k * PI / ROLL_LX, PI / ROLL_LZ);
    let scale = if k == 0.0 { 0.0 } else { amp / a.max(b) };
    move |x, z| {
        [
            scale * b * (a * x + phase).sin() * (b * z).cos(),
            -scale * a * (a * x + phase).cos() * (b * z).sin(),
        ]
    }
}

/// Roll count of a measurement over 1024 snapshots of 2 disks per cell (on average) moving with
/// the field plus Gaussian noise of unit variance per component (thermal speed 1, mean flow
/// `amp`). Without noise the disks sit at fixed positions.
fn count(k: f64, phase: f64, amp: f64, noise: bool, periodic: bool, seed: u64) -> usize {
    let s = spec("window = [0, 102.3]\ngrid = [24, 12]\nrolls = true");
    let g = BoxGeometry {
        lx: ROLL_LX,
        lz: ROLL_LZ,
        z_lo: 0.0,
        periodic,
    };
    let mut m = Measurement::new(&s, g, &one_species(), 0.0).unwrap();
    let v = rolls_field(k, phase, amp);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = 2 * 24 * 12;
    let fixed: Vec<(f64, f64)> = (0..n)
        .map(|i| ((i % 48) as f64 * 0.5 + 0.25, (i / 48) as f64 * 2.0 + 0.7))
        .collect();
    while m.next_sample().is_finite() {
        let mut d = Disks::default();
        for &(fx, fz) in &fixed {
            let (x, z) = if noise {
                (rng.gen::<f64>() * ROLL_LX, rng.gen::<f64>() * ROLL_LZ)
            } else {
                (fx, fz)
            };
            let mut w = v(x, z);
            if noise {
                w[0] += gauss(&mut rng);
                w[1] += gauss(&mut rng);
            }
            d.push(x, z, w, 0);
        }
        feed(&mut m, &d, &[1.0], &Accounts::default(), 0);
    }
    let report = m.finish();
    let profile = report.roll_profile.as_ref().unwrap();
    let rolls = report.rolls.unwrap();
    assert_eq!(rolls, profile.rolls);
    rolls
}

#[test]
fn roll_count_of_clean_fields_is_the_number_of_rolls() {
    for k in 0..=6 {
        assert_eq!(count(k as f64, 0.0, 0.3, false, false, 0), k, "k = {k}");
    }
}

#[test]
fn roll_count_of_noisy_fields_is_the_number_of_rolls() {
    // Mean flow 0.3 against thermal noise 1: the roll lobes are many standard errors strong.
    for k in 0..=6 {
        assert_eq!(
            count(k as f64, 0.0, 0.3, true, false, 10 + k),
            k as usize,
            "k = {k}"
        );
    }
}

#[test]
fn pure_noise_has_no_rolls() {
    for seed in 0..8 {
        assert_eq!(
            count(0.0, 0.0, 0.0, true, false, 100 + seed),
            0,
            "seed {seed}"
        );
        assert_eq!(
            count(0.0, 0.0, 0.0, true, true, 200 + seed),
            0,
            "periodic, seed {seed}"
        );
    }
}

#[test]
fn periodic_walls_give_even_counts() {
    // psi = sin(2 pi m x / L_x + phase): 2m rolls whatever the phase.
    for m in 1..=3 {
        for (i, phase) in [0.0, 0.7, 2.1].into_iter().enumerate() {
            let k = 2.0 * m as f64;
            assert_eq!(
                count(k, phase, 0.3, false, true, 0),
                2 * m,
                "m = {m}, phase = {phase}"
            );
            assert_eq!(
                count(k, phase, 0.3, true, true, 300 + i as u64),
                2 * m,
                "noisy, m = {m}, phase = {phase}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Block averaging

/// Stationary AR(1) x_t = a x_{t-1} + e_t, e ~ N(0, 1): var = 1 / (1 - a^2).
fn ar1(a: f64, n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut x = gauss(&mut rng) / (1.0 - a * a).sqrt();
    (0..n)
        .map(|_| {
            x = a * x + gauss(&mut rng);
            x
        })
        .collect()
}

#[test]
fn block_average_of_ar1_matches_the_analytic_standard_error() {
    let n = 1 << 17;
    for (a, seed) in [(0.0, 1), (0.5, 2), (0.9, 3)] {
        let x = ar1(a, n, seed);
        let b = block_average(&x).unwrap();
        let var = 1.0 / (1.0 - a * a);
        let analytic = (var / n as f64 * (1.0 + a) / (1.0 - a)).sqrt();
        // Systematic part: blocks of B samples underestimate the variance of the mean by the
        // factor 1 - 2a(1 - a^B) / (B (1 - a)^2) / ((1 + a) / (1 - a)).
        let bs = b.block_size as f64;
        let shrink =
            1.0 - 2.0 * a * (1.0 - a.powf(bs)) / (bs * (1.0 - a).powi(2)) * (1.0 - a) / (1.0 + a);
        let bias = analytic * (1.0 - shrink.sqrt());
        // Statistical part: three standard errors of the error estimate.
        let tol = 3.0 * b.std_err_err + bias;
        assert!(b.plateau, "a = {a}: {b:?}");
        assert!(
            (b.std_err - analytic).abs() < tol,
            "a = {a}: {b:?}, analytic {analytic}, tol {tol}"
        );
        // And the mean is zero within its error.
        assert!(b.mean.abs() < 4.0 * analytic, "a = {a}: mean {}", b.mean);
    }
}

#[test]
fn block_average_of_a_too_short_correlated_series_has_no_plateau() {
    // Correlation time ~ 1000 samples in a series of 4096: no plateau with 8 blocks or more.
    let b = block_average(&ar1(0.999, 1 << 12, 4)).unwrap();
    assert!(!b.plateau, "{b:?}");
}

// ---------------------------------------------------------------------------------------------
// Fields and temperatures

#[test]
fn maxwellian_temperatures_and_their_ratio_are_recovered() {
    // Species 0: m = 1, T = 1; species 1: m = 4, T = 0.5 (so T_1 / T_2 = 2).
    let species = vec![
        Species {
            diameter: 1.0,
            mass: 1.0,
        },
        Species {
            diameter: 1.5,
            mass: 4.0,
        },
    ];
    let masses: [f64; 2] = [1.0, 4.0];
    let temps: [f64; 2] = [1.0, 0.5];
    let s = spec("window = [0, 39.9]\ngrid = [4, 4]\nfields = true");
    let g = BoxGeometry {
        lx: 8.0,
        lz: 8.0,
        z_lo: 0.0,
        periodic: false,
    };
    let mut m = Measurement::new(&s, g, &species, 0.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let per_species = 100;
    while m.next_sample().is_finite() {
        let mut d = Disks::default();
        for sp in 0..2u8 {
            let sd = (temps[sp as usize] / masses[sp as usize]).sqrt();
            for _ in 0..per_species {
                let (x, z) = (rng.gen::<f64>() * 8.0, rng.gen::<f64>() * 8.0);
                d.push(x, z, [sd * gauss(&mut rng), sd * gauss(&mut rng)], sp);
            }
        }
        feed(&mut m, &d, &masses, &Accounts::default(), 0);
    }
    let r = m.finish();
    let samples = r.samples as f64;
    assert_eq!(samples, 400.0);
    let total = samples * per_species as f64;
    let fields = r.fields.as_ref().unwrap();
    for (sp, t) in r.temperature.as_ref().unwrap().iter().enumerate() {
        let t = t.as_ref().unwrap();
        let exact = temps[sp];
        // In 2D (m/2)|v|^2 is exponential with mean and standard deviation T, so the mean of
        // `total` independent disk-samples has standard error T / sqrt(total). Subtracting the
        // cell mean velocity biases by a factor 1 - 1/n_c (n_c ~ 2500 per cell), below 0.1 sigma.
        let analytic_err = exact / total.sqrt();
        assert!(
            (t.value - exact).abs() < 4.0 * analytic_err,
            "species {sp}: {t:?}"
        );
        assert!(
            (t.err - analytic_err).abs() < 3.0 * t.err_err,
            "species {sp}: {t:?} vs {analytic_err}"
        );
        // Every cell within 5 standard errors of T.
        for (c, tc) in fields.species[sp].temperature.iter().enumerate() {
            let n = fields.species[sp].disk_samples[c] as f64;
            assert!(
                (tc.unwrap() - exact).abs() < 5.0 * exact / n.sqrt(),
                "species {sp} cell {c}: {tc:?}"
            );
        }
    }
    // Per-cell errors against their analytic values, averaged over the 16 cells: each estimate
    // is good to 1/sqrt(2 (blocks - 1)) <= 27% (>= 8 blocks), so the mean of 16 to ~7%; 20% is
    // three of those.
    for (sp, t) in temps.iter().enumerate() {
        let f = &fields.species[sp];
        let ratios = |err: &dyn Fn(usize) -> f64, analytic: &dyn Fn(usize) -> f64| {
            (0..16).map(|c| err(c) / analytic(c)).sum::<f64>() / 16.0
        };
        let n = |c: usize| f.disk_samples[c] as f64;
        let t_ratio = ratios(&|c| f.temperature_err[c].unwrap(), &|c| t / n(c).sqrt());
        let sd = (t / masses[sp]).sqrt();
        let v_ratio = ratios(&|c| f.velocity_err[c].unwrap()[0], &|c| sd / n(c).sqrt());
        // Count per cell per snapshot is binomial(100, 1/16); cell area 4.
        let p = 1.0 / 16.0;
        let rho_err = (per_species as f64 * p * (1.0 - p) / samples).sqrt() / 4.0;
        let rho_ratio = ratios(&|c| f.number_density_err[c].unwrap(), &|_| rho_err);
        for (what, ratio) in [
            ("temperature", t_ratio),
            ("velocity", v_ratio),
            ("density", rho_ratio),
        ] {
            assert!(
                (ratio - 1.0).abs() < 0.2,
                "species {sp}: {what} error / analytic = {ratio}"
            );
        }
    }
    let ratio = r.temperature_ratio.as_ref().unwrap();
    // Relative errors of independent species add in quadrature.
    let analytic_ratio_err = 2.0 * (2.0 / total).sqrt();
    assert!(
        (ratio.value - 2.0).abs() < 4.0 * analytic_ratio_err,
        "{ratio:?}"
    );
    assert!(
        (ratio.err - analytic_ratio_err).abs() < 3.0 * ratio.err_err,
        "{ratio:?} vs {analytic_ratio_err}"
    );
}

#[test]
fn uniform_placement_gives_the_exact_count_per_cell_area() {
    // 5 x 4 cells of 2 x 2 over [0, 10] x [-0.5, 7.5]; 3 disks of species 0 and 1 of species 1
    // in every cell in every snapshot, at random positions inside the cell.
    let species = vec![
        Species {
            diameter: 1.0,
            mass: 1.0,
        },
        Species {
            diameter: 0.5,
            mass: 2.0,
        },
    ];
    let s = spec("window = [0, 0.9]\ngrid = [5, 4]\nfields = true\nmin_samples = 20");
    let g = BoxGeometry {
        lx: 10.0,
        lz: 7.5,
        z_lo: -0.5,
        periodic: false,
    };
    let mut m = Measurement::new(&s, g.clone(), &species, 0.0).unwrap();
    let grid = Grid::new(5, 4, 10.0, -0.5, 7.5);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    while m.next_sample().is_finite() {
        let mut d = Disks::default();
        for (x, z) in centres(&grid) {
            for sp in [0, 0, 0, 1] {
                let (ox, oz) = (
                    rng.gen::<f64>() * 1.98 - 0.99,
                    rng.gen::<f64>() * 1.98 - 0.99,
                );
                d.push(x + ox, z + oz, [gauss(&mut rng), gauss(&mut rng)], sp);
            }
        }
        feed(&mut m, &d, &[1.0, 2.0], &Accounts::default(), 0);
    }
    let r = m.finish();
    assert_eq!(r.samples, 10);
    let f = r.fields.unwrap();
    for c in 0..20 {
        // Exact counts: 3 and 1 per cell per snapshot; area 4. Round-off only.
        assert!((f.species[0].number_density[c] - 0.75).abs() < 1e-15);
        assert!((f.species[1].number_density[c] - 0.25).abs() < 1e-15);
        assert!((f.species[1].packing_fraction[c] - 0.25 * PI * 0.25 / 4.0).abs() < 1e-15);
        assert!((f.mass_density[c] - (0.75 + 0.5)).abs() < 1e-15);
        assert!((f.density_ratio.as_ref().unwrap()[c].unwrap() - 1.0 / 3.0).abs() < 1e-15);
        // 30 disk-samples of species 0 pass min_samples = 20; the 10 of species 1 are masked.
        assert!(f.species[0].velocity[c].is_some() && f.species[0].temperature[c].is_some());
        assert!(f.species[1].velocity[c].is_none() && f.species[1].temperature[c].is_none());
        assert!(f.velocity[c].is_some());
        assert!(f.temperature_ratio.as_ref().unwrap()[c].is_none());
    }
    assert_eq!(r.outside, 0);
}

// ---------------------------------------------------------------------------------------------
// Series, convergence, stopping rule, checkpoints, report shape

/// A synthetic run: 2 species with a weak roll and noise, accounts growing linearly in time.
struct Synthetic {
    rng: ChaCha8Rng,
    events: u64,
}

impl Synthetic {
    fn step(&mut self, m: &mut Measurement) {
        self.step_with(m, 0.2);
    }

    /// One snapshot with a roll of mean speed `amp`.
    fn step_with(&mut self, m: &mut Measurement, amp: f64) {
        let t = m.next_sample();
        let v = rolls_field(1.0, 0.0, amp);
        let mut d = Disks::default();
        for i in 0..200 {
            let (x, z) = (
                self.rng.gen::<f64>() * ROLL_LX,
                self.rng.gen::<f64>() * ROLL_LZ,
            );
            let w = v(x, z);
            d.push(
                x,
                z,
                [w[0] + gauss(&mut self.rng), w[1] + gauss(&mut self.rng)],
                (i % 2) as u8,
            );
        }
        let accounts = Accounts {
            injected: 3.0 * t,
            dissipated: 2.0 * t,
            pair_collisions: (100.0 * t) as u64,
            floor_collisions: (10.0 * t) as u64,
            ..Accounts::default()
        };
        self.events += 1000;
        feed(m, &d, &[1.0, 2.0], &accounts, self.events);
    }
}

fn synthetic_spec() -> ObservablesSpec {
    spec(
        "window = [1, 52.1]\ndt_sample = 0.1\ngrid = [12, 6]\nfields = true\ncirculation = true\nrolls = true\n\
         series = true\nsubwindows = 8\ntarget_phi_err = 1e-9\nt_max = 60",
    )
}

fn synthetic_measurement() -> Measurement {
    let (species, g) = two_species_box();
    Measurement::new(&synthetic_spec(), g, &species, 100.0).unwrap()
}

/// The species and box of the synthetic runs.
fn two_species_box() -> (Vec<Species>, BoxGeometry) {
    (
        vec![
            Species {
                diameter: 1.0,
                mass: 1.0,
            },
            Species {
                diameter: 1.0,
                mass: 2.0,
            },
        ],
        BoxGeometry {
            lx: ROLL_LX,
            lz: ROLL_LZ,
            z_lo: -0.5,
            periodic: false,
        },
    )
}

fn deterministic_json(mut r: MeasurementReport) -> String {
    r.convergence
        .iter_mut()
        .flatten()
        .for_each(|row| row.wall_s = 0.0);
    serde_json::to_string(&r).unwrap()
}

#[test]
fn checkpoint_and_resume_give_a_bit_identical_report() {
    let mut straight = synthetic_measurement();
    let mut run = Synthetic {
        rng: ChaCha8Rng::seed_from_u64(11),
        events: 0,
    };
    while straight.next_sample().is_finite() {
        run.step(&mut straight);
    }
    let mut first = synthetic_measurement();
    let mut run = Synthetic {
        rng: ChaCha8Rng::seed_from_u64(11),
        events: 0,
    };
    // Stop at an odd point (mid-block, between convergence checkpoints).
    for _ in 0..333 {
        run.step(&mut first);
    }
    let text = serde_json::to_string(&first).unwrap();
    drop(first);
    let mut resumed: Measurement = serde_json::from_str(&text).unwrap();
    while resumed.next_sample().is_finite() {
        run.step(&mut resumed);
    }
    let (a, b) = (
        deterministic_json(straight.finish()),
        deterministic_json(resumed.finish()),
    );
    assert!(a == b, "reports differ after resume");
    // A real difference would show: a different seed changes the report.
    let mut other = synthetic_measurement();
    let mut run = Synthetic {
        rng: ChaCha8Rng::seed_from_u64(12),
        events: 0,
    };
    while other.next_sample().is_finite() {
        run.step(&mut other);
    }
    assert!(deterministic_json(other.finish()) != a);
}

#[test]
fn report_has_the_documented_keys_and_convergence_rows() {
    let mut m = synthetic_measurement();
    let mut run = Synthetic {
        rng: ChaCha8Rng::seed_from_u64(5),
        events: 0,
    };
    while m.next_sample().is_finite() {
        run.step(&mut m);
    }
    // The target 1e-9 is never met: the window runs to t_max = 60 (591 snapshots from t = 1).
    assert!(!m.target_reached());
    assert_eq!(m.samples(), 591);
    let r = m.finish();
    let json = serde_json::to_value(&r).unwrap();
    for key in [
        "phi",
        "phi_err",
        "phi_abs",
        "rolls",
        "convergence",
        "phi_series",
        "temperature",
        "series",
    ] {
        assert!(json.get(key).is_some(), "missing `{key}`");
    }
    let rows = json["convergence"].as_array().unwrap();
    // 1/8, 1/4, 1/2 and all of the nominal 512 snapshots, then the extended end.
    let samples: Vec<u64> = rows
        .iter()
        .map(|r| r["samples"].as_u64().unwrap())
        .collect();
    assert_eq!(samples, vec![64, 128, 256, 512, 591]);
    for (row, &n) in rows.iter().zip(&samples) {
        for key in ["t_avg", "phi", "phi_err", "events", "wall_s"] {
            assert!(row.get(key).is_some(), "row without `{key}`: {row}");
        }
        assert_eq!(row["events"].as_u64().unwrap(), 1000 * n);
        assert!((row["t_avg"].as_f64().unwrap() - (n - 1) as f64 * 0.1).abs() < 1e-9);
    }
    // The synthetic single roll (counter-clockwise) is seen by Phi and the roll count.
    assert_eq!(r.rolls, Some(1));
    assert!(
        r.phi.unwrap() > 5.0 * r.phi_err.unwrap(),
        "{:?} {:?}",
        r.phi,
        r.phi_err
    );
    // Sub-window Phi's, weighted by their snapshots, average to the window's Phi.
    let sub = r.phi_series.as_ref().unwrap();
    assert_eq!(sub.len(), 8);
    let mean = sub.iter().map(|s| s.phi * s.samples as f64).sum::<f64>() / r.samples as f64;
    assert!((mean - r.phi.unwrap()).abs() < 1e-12 * r.phi.unwrap().abs());
    // Rates from account differences: injected 3 t and dissipated 2 t give 3 and 2 exactly up
    // to round-off of differences of numbers of order 100.
    let summary = r.series_summary.as_ref().unwrap();
    assert!((summary.injected_rate.as_ref().unwrap().mean - 3.0).abs() < 1e-9);
    assert!((summary.dissipated_rate.as_ref().unwrap().mean - 2.0).abs() < 1e-9);
    assert!((summary.event_rate.as_ref().unwrap().mean - 1000.0 / 0.1).abs() < 1e-6);
    let series = r.series.as_ref().unwrap();
    assert_eq!(series.time.len(), 591);
    assert_eq!(series.injected_rate.len(), 590);
}

#[test]
fn unrequested_parts_are_absent() {
    let s = spec("window = [0, 1]\nseries = true");
    let mut m = Measurement::new(
        &s,
        BoxGeometry {
            lx: 1.0,
            lz: 1.0,
            z_lo: 0.0,
            periodic: false,
        },
        &one_species(),
        0.0,
    )
    .unwrap();
    let mut d = Disks::default();
    d.push(0.5, 0.5, [1.0, 0.0], 0);
    while m.next_sample().is_finite() {
        feed(&mut m, &d, &[1.0], &Accounts::default(), 0);
    }
    let json = serde_json::to_value(m.finish()).unwrap();
    for key in [
        "phi",
        "phi_err",
        "phi_abs",
        "rolls",
        "convergence",
        "fields",
        "temperature",
    ] {
        assert!(json.get(key).is_none(), "unexpected `{key}`");
    }
    assert!(json.get("series").is_some());
}

#[test]
fn stopping_rule_stops_after_the_nominal_window_once_the_target_is_met() {
    let mut s = synthetic_spec();
    s.target_phi_err = Some(10.0);
    let (species, g) = two_species_box();
    let mut m = Measurement::new(&s, g, &species, 100.0).unwrap();
    let mut run = Synthetic {
        rng: ChaCha8Rng::seed_from_u64(5),
        events: 0,
    };
    while m.next_sample().is_finite() {
        run.step(&mut m);
    }
    // A generous target is met at the first check: the end of the nominal window (512).
    assert!(m.target_reached());
    assert_eq!(m.samples(), 512);
    let r = m.finish();
    assert_eq!(r.target_reached, Some(true));
    assert!(r.phi_err.unwrap() <= 10.0);
}

fn decided_spec(until: bool) -> ObservablesSpec {
    let mut s = spec(
        "window = [1, 52.1]\ndt_sample = 0.1\ngrid = [12, 6]\ncirculation = true\nrolls = true\n\
         subwindows = 8",
    );
    if until {
        s.until_decided = Some(Transition::Onset);
        s.t_max = Some(200.0);
    }
    s
}

/// The run-on measurement and the plain one of the same stream (roll speed `amp`, noise seed
/// `seed`): until the run-on one stops, and the plain one over its window.
fn run_on_and_plain(amp: f64, seed: u64) -> (Measurement, Measurement) {
    let (species, g) = two_species_box();
    let feed_all = |spec: ObservablesSpec| {
        let mut m = Measurement::new(&spec, g.clone(), &species, 100.0).unwrap();
        let mut run = Synthetic {
            rng: ChaCha8Rng::seed_from_u64(seed),
            events: 0,
        };
        while m.next_sample().is_finite() {
            run.step_with(&mut m, amp);
        }
        m
    };
    (feed_all(decided_spec(true)), feed_all(decided_spec(false)))
}

fn onset_class(r: &MeasurementReport) -> Verdict {
    classify(Transition::Onset, &Evidence::of_report(r))
}

#[test]
fn a_run_decided_at_its_window_end_stops_there_with_the_plain_report() {
    // A clear roll (mean speed 0.2 against thermal speed 1), and no flow at all.
    for (amp, class) in [(0.2, Class::Convecting), (0.0, Class::Still)] {
        let (on, plain) = run_on_and_plain(amp, 1);
        assert_eq!((on.samples(), plain.samples()), (512, 512), "amp {amp}");
        assert!(on.target_reached());
        let mut r = on.finish();
        assert_eq!(
            (r.until_decided, r.target_reached),
            (Some(Transition::Onset), Some(true))
        );
        assert_eq!(onset_class(&r), Verdict::Class(class), "amp {amp}");
        (r.until_decided, r.target_reached) = (None, None);
        assert_eq!(deterministic_json(r), deterministic_json(plain.finish()));
    }
}

#[test]
fn an_undecided_run_runs_on_until_its_class_is_decided() {
    // A weak roll (0.05): undecided over the window, decided after it.
    let (on, plain) = run_on_and_plain(0.05, 1);
    assert!(
        matches!(onset_class(&plain.finish()), Verdict::Undecided(_)),
        "the window alone decides"
    );
    assert!(
        on.samples() > 512 && on.samples() < 1991,
        "{} samples",
        on.samples()
    );
    assert_eq!(
        on.evidence(),
        Evidence::of_report(&on.report()),
        "the rule reads what the report says"
    );
    let r = on.finish();
    assert_eq!(r.target_reached, Some(true));
    assert_eq!(onset_class(&r), Verdict::Class(Class::Convecting));
}

#[test]
fn a_run_that_runs_on_stops_at_the_same_snapshot_after_a_resume() {
    let (species, g) = two_species_box();
    let new = || Measurement::new(&decided_spec(true), g.clone(), &species, 100.0).unwrap();
    let stream = || Synthetic {
        rng: ChaCha8Rng::seed_from_u64(1),
        events: 0,
    };
    let (mut straight, mut run) = (new(), stream());
    while straight.next_sample().is_finite() {
        run.step_with(&mut straight, 0.05);
    }
    // Interrupted after the window (512 snapshots), while running on (it stops at 928).
    let (mut first, mut run) = (new(), stream());
    for _ in 0..700 {
        run.step_with(&mut first, 0.05);
    }
    assert!(!first.target_reached());
    let mut resumed: Measurement =
        serde_json::from_str(&serde_json::to_string(&first).unwrap()).unwrap();
    while resumed.next_sample().is_finite() {
        run.step_with(&mut resumed, 0.05);
    }
    assert_eq!(resumed.samples(), straight.samples());
    assert!(straight.samples() > 700);
    assert_eq!(
        deterministic_json(resumed.finish()),
        deterministic_json(straight.finish())
    );
}

#[test]
fn a_run_never_decided_stops_at_t_max_and_says_so() {
    // A weak flow that the roll counter never passes: |Phi| grows in significance, no roll.
    let (on, _) = run_on_and_plain(0.03, 1);
    // t_max = 200 from the start at 100: snapshots at 101, 101.1, ..., 300.
    assert_eq!(on.samples(), 1991);
    assert!(!on.target_reached());
    let r = on.finish();
    assert_eq!(r.target_reached, Some(false));
    assert!(matches!(onset_class(&r), Verdict::Undecided(_)));
}
