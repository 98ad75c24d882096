//! Homogeneous cooling states in a periodic box: Haff's law for equal disks, and the temperature
//! ratio of a binary mixture. Each replica is equilibrated elastically (so that g(sigma) is the
//! equilibrium one) and then continued with the inelastic scene from the same state.

use std::f64::consts::PI;

use anyhow::{ensure, Context};

use super::equilibrium::periodic_box;
use super::theory::{self, Mixture};
use super::{mean_and_error, slope, species_kinetic, AtTimes, Check, Effort, Sampler};
use crate::engine::{build, initial_state, EngineOptions, NoObserver, Scene};

/// One Haff measurement: N disks at area fraction eta, restitution r, `replicas` seeds.
fn haff_case(n: usize, eta: f64, r: f64, replicas: usize) -> anyhow::Result<Check> {
    let density = eta * 4.0 / PI;
    let g = theory::g_contact(eta);
    let sc_el = periodic_box(n, eta, 1.0);
    let sc = periodic_box(n, eta, r);
    let l_c = theory::shear_critical_length(density, 1.0, g, r);
    ensure!(
        sc.lx < 0.6 * l_c,
        "box L = {} is not well below the critical size L_c = {l_c}",
        sc.lx
    );
    let expected = theory::haff_slope(density, 1.0, g, 1.0, r);
    let mut slopes = vec![];
    let mut drop = 0.0;
    for rep in 0..replicas {
        let st = initial_state(&sc_el, 100 + rep as u64, 1.0)?;
        let omega = theory::enskog_frequency(density, 1.0, g, 1.0, 1.0);
        let opts = EngineOptions {
            epoch: 2.0 / omega,
            ..EngineOptions::default()
        };
        let mut e = build(&sc_el, st, opts.clone())?;
        e.advance_to(30.0 / omega, &mut NoObserver)
            .context("equilibrating")?;
        let st = e.state();
        let t0 = st.time;
        let k0: f64 = st
            .vx
            .iter()
            .zip(&st.vz)
            .map(|(a, b)| 0.5 * (a * a + b * b))
            .sum();
        let temp0 = k0 / (n as f64 - 1.0);
        let mut e = build(&sc, st, opts)?;
        // Until T = T0 / 4, i.e. t = t0 of Haff's law; 40 samples.
        let t_haff = 1.0 / (expected * temp0.sqrt());
        let (mut ts, mut ys) = (vec![], vec![]);
        let dt = t_haff / 40.0;
        let mut sampler = Sampler::new(t0, dt, t0 + t_haff + 0.5 * dt, |s| {
            let (k, _) = species_kinetic(s);
            let temp = (k[0] + k[1]) / (n as f64 - 1.0);
            ts.push(s.time - t0);
            ys.push(1.0 / temp.sqrt());
        });
        e.advance_to(t0 + t_haff + dt, &mut sampler)?;
        drop = ys[0] * ys[0] / (ys[ys.len() - 1] * ys[ys.len() - 1]);
        slopes.push(slope(&ts, &ys));
    }
    let (mean, err) = mean_and_error(&slopes);
    let a2 = theory::sonine_a2(r, 2.0);
    Ok(Check {
        name: format!("Haff d(T^-1/2)/dt eta={eta} r={r}"),
        measured: mean,
        error: err,
        expected,
        // 4 standard errors over replicas, plus the neglected higher Sonine terms (taken as the
        // size of the a2 correction itself, 3 |a2| / 16) and 1% for g(sigma) of the cooling state
        // and the Enskog approximation.
        tolerance: 4.0 * err + (3.0 * a2.abs() / 16.0 + 0.01) * expected,
        note: format!(
            "N = {n}, {replicas} replicas, T fell by {drop:.2}; L = {:.1}, L_c = {l_c:.1} (shear \
             mode); g(sigma) = {g:.4}; a2 = {a2:.4}; without the Sonine factor {:.5}",
            sc.lx,
            expected / (1.0 + 3.0 * a2 / 16.0)
        ),
    })
}

/// Haff's law at a dilute and a moderately dense state, each in a box about half the critical size.
pub(super) fn haff(effort: Effort) -> anyhow::Result<Vec<Check>> {
    let replicas = match effort {
        Effort::Quick => 48,
        Effort::Full => 400,
    };
    Ok(vec![
        haff_case(240, 0.05, 0.9, replicas)?,
        haff_case(160, 0.25, 0.98, replicas)?,
    ])
}

/// Equal diameters, masses 1 and `mass2`, one r for all pairs, N/2 of each, area fraction eta.
fn mixture_scene(n: usize, eta: f64, mass2: f64, r: f64) -> Scene {
    let l = periodic_box(n, eta, r).lx;
    Scene::builder(l, l)
        .species(1.0, 1.0, n / 2)
        .species(1.0, mass2, n - n / 2)
        .restitution(r)
        .periodic_x()
        .periodic_z()
        .build()
}

/// One mixture measurement: N disks (half each), area fraction eta, masses 1 and `mass2`, one r
/// for all pairs, `replicas` seeds.
pub fn mixture_case(
    n: usize,
    eta: f64,
    mass2: f64,
    r: f64,
    replicas: usize,
) -> anyhow::Result<Check> {
    let sc = mixture_scene(n, eta, mass2, r);
    let sc_el = mixture_scene(n, eta, mass2, 1.0);
    let density = eta * 4.0 / PI;
    let half = [0.5 * density, 0.5 * density];
    let chi = theory::chi_mixture(eta, 1.0, 1.0, half, [1.0, 1.0]);
    let mix = Mixture {
        n: half,
        sigma: [1.0, 1.0],
        m: [1.0, mass2],
        r: [r; 4],
        chi: [chi; 4],
    };
    let expected = mix.hcs_temperature_ratio();
    let l_c = theory::shear_critical_length(density, 1.0, chi, r);
    ensure!(
        sc.lx < 0.6 * l_c,
        "box L = {} is not well below L_c = {l_c}",
        sc.lx
    );
    let (mut ratios, mut middle, mut early) = (vec![], vec![], vec![]);
    let mut a2s = [vec![], vec![]];
    for rep in 0..replicas {
        let st = initial_state(&sc_el, 300 + rep as u64, 1.0)?;
        // Collision frequency of the lighter species, at T = 1.
        let omega = theory::enskog_frequency(density, 1.0, chi, 1.0, 1.0);
        let opts = EngineOptions {
            epoch: 2.0 / omega,
            ..EngineOptions::default()
        };
        let mut e = build(&sc_el, st, opts.clone())?;
        e.advance_to(30.0 / omega, &mut NoObserver)?;
        let st = e.state();
        let t0 = st.time;
        // The ratio relaxes from 1 in a number of collisions that grows with the mass ratio, and
        // the collisions per disk grow only as ln(T0 / T) / ((1 - r^2) / 2): run until T has
        // fallen 10^6-fold (t = 1000 t0 of Haff's law), sampling uniformly in ln(1 + t / t0).
        let zeta0 = mix.cooling_rate(0, [1.0, 1.0]);
        let t_haff = 2.0 / zeta0;
        let t_max = 1000.0 * t_haff;
        let samples = 90;
        let times: Vec<f64> = (1..=samples)
            .map(|k| t0 + t_haff * ((1001f64.ln() * k as f64 / samples as f64).exp() - 1.0))
            .collect();
        let mut series = vec![];
        let mut e = build(
            &sc,
            st,
            EngineOptions {
                epoch: t_max / 300.0,
                ..opts
            },
        )?;
        let mut kurt = vec![];
        let mut sampler = AtTimes::new(times, |s| {
            let (k, c) = species_kinetic(s);
            series.push((k[0] / c[0] as f64) / (k[1] / c[1] as f64));
            // a2 = <v^4> / (2 <v^2>^2) - 1 per species (0 for a 2D Maxwellian).
            let (mut v2, mut v4) = ([0.0; 2], [0.0; 2]);
            for i in 0..s.x.len() {
                let sp = s.species[i] as usize;
                let w = s.vx[i] * s.vx[i] + s.vz[i] * s.vz[i];
                v2[sp] += w;
                v4[sp] += w * w;
            }
            kurt.push([0, 1].map(|sp| {
                let m2 = v2[sp] / c[sp] as f64;
                v4[sp] / c[sp] as f64 / (2.0 * m2 * m2) - 1.0
            }));
        });
        e.advance_to(t0 + t_max, &mut sampler)?;
        // Thirds in ln t: T/T0 from 1 to 1e-2, 1e-2 to 1e-4, 1e-4 to 1e-6.
        let third = series.len() / 3;
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        early.push(mean(&series[..third]));
        middle.push(mean(&series[third..2 * third]));
        ratios.push(mean(&series[2 * third..]));
        for sp in 0..2 {
            let late: Vec<f64> = kurt[third..].iter().map(|a| a[sp]).collect();
            a2s[sp].push(mean(&late));
        }
    }
    let a2 = [0, 1].map(|sp| mean_and_error(&a2s[sp]));
    let (mean, err) = mean_and_error(&ratios);
    let (early_mean, early_err) = mean_and_error(&early);
    let (middle_mean, middle_err) = mean_and_error(&middle);
    Ok(Check {
        name: format!("T1/T2 m2/m1={mass2} r={r} eta={eta}"),
        measured: mean,
        error: err,
        expected,
        // 4 standard errors over replicas plus 1% for the Maxwellian approximation (its Sonine
        // corrections to T1/T2 are of the order of a2 times |1 - T1/T2|, well below 1% here).
        tolerance: 4.0 * err + 0.01 * expected,
        note: format!(
            "N = {n} (half each), {replicas} replicas; mean while T/T0 fell from 1e-4 to 1e-6; \
             from 1 to 1e-2: {early_mean:.4} +- {early_err:.4}, from 1e-2 to 1e-4: \
             {middle_mean:.4} +- {middle_err:.4}; a2 of the species {:.4} +- {:.4}, {:.4} +- \
             {:.4}; chi = {chi:.4}; L = {:.1}, L_c ~ {l_c:.1}",
            a2[0].0, a2[0].1, a2[1].0, a2[1].1, sc.lx
        ),
    })
}

/// The temperature ratio of a mixture of equal-size disks with masses 1 and 4 (and 1 and 10).
/// (`mixture_case` with N = 160 or 300 at eta = 0.05 shows the finite-N bias.)
pub(super) fn mixture(effort: Effort) -> anyhow::Result<Vec<Check>> {
    // NOTE: large N at a low density (T1/T2 of the Maxwellian theory does not depend on the
    // density for equal diameters): K_i / N_i includes the kinetic energy of species i's centre of
    // mass, an O(1/N_i) excess that is 10 times larger for the light species when m2/m1 = 10.
    // At N = 160 and 300 it biased T1/T2 up by 1.0% and 0.7% (docs/VALIDATION.md).
    let replicas = match effort {
        Effort::Quick => 12,
        Effort::Full => 100,
    };
    let mut checks = vec![mixture_case(1200, 0.01, 4.0, 0.9, replicas)?];
    if effort == Effort::Full {
        checks.push(mixture_case(800, 0.01, 10.0, 0.8, replicas)?);
    }
    Ok(checks)
}
