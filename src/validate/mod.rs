//! Physics validation: a suite of short simulations, each compared with a theoretical value
//! (`sweep validate`); the figures and derivations are in docs/VALIDATION.md.
//!
//! Code map:
//! - `theory`: the analytic values (equations of state, Enskog rates, Haff, mixtures, ...).
//! - `equilibrium`: elastic hard disks in a periodic box (EOS, collision rate, conservation).
//! - `cooling`: homogeneous cooling states (Haff's law, the mixture temperature ratio).
//! - `gravity`: an elastic gas under gravity (barometric profile, contact theorem).
//! - `driven`: the vibrated dilute layer (temperature scaling, exact steady-state balances).
//! - `phi_error`: Phi's printed error against the scatter of independent windows of one run.
//!
//! A case returns one or more [`Check`]s; a check passes when |measured - expected| <= tolerance,
//! and every tolerance is built from the measured standard error and the stated accuracy of the
//! theory, never tuned to the outcome.

mod cooling;
mod driven;
mod equilibrium;
mod gravity;
mod phi_error;
pub mod theory;

pub use cooling::mixture_case as mixture_point;
pub use driven::layer as vibrated_layer_point;

use std::time::Instant;

use serde::Serialize;

use crate::engine::{Dynamics, Observer, Snapshot};

/// How much simulation a run of the suite may spend.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub enum Effort {
    /// The CI subset with shortened runs (about 2 minutes on 2 shared cores).
    Quick,
    /// Every case at full length (about 15 minutes).
    Full,
}

/// One comparison of a measurement with theory.
#[derive(Clone, Debug, Serialize)]
pub struct Check {
    pub name: String,
    pub measured: f64,
    /// One standard error of `measured` (0 when the figure is deterministic).
    pub error: f64,
    pub expected: f64,
    /// Largest accepted |measured - expected| (absolute).
    pub tolerance: f64,
    /// How the tolerance was built, and what else was seen.
    pub note: String,
}

impl Check {
    pub fn passed(&self) -> bool {
        self.measured.is_finite() && (self.measured - self.expected).abs() <= self.tolerance
    }
}

/// A validation case: a source, and a function that simulates and returns its checks.
pub struct Case {
    pub name: &'static str,
    /// Paper and equation the expected value comes from.
    pub source: &'static str,
    /// Part of `--quick`.
    pub quick: bool,
    /// Only with `--long` (never in the default suite).
    pub long: bool,
    pub run: fn(Effort) -> anyhow::Result<Vec<Check>>,
}

/// The outcome of one case.
#[derive(Debug, Serialize)]
pub struct CaseResult {
    pub case: String,
    pub source: String,
    pub checks: Vec<Check>,
    /// The run failed before producing its checks (engine or scene error).
    pub error: Option<String>,
    pub wall_s: f64,
}

impl CaseResult {
    pub fn passed(&self) -> bool {
        self.error.is_none() && !self.checks.is_empty() && self.checks.iter().all(Check::passed)
    }
}

/// Every case, in the order of docs/VALIDATION.md.
pub fn suite() -> Vec<Case> {
    vec![
        Case {
            name: "hard-disk-eos",
            source:
                "Z = PA/(NT) from the collision virial vs H. Liu, arXiv:2010.10624 (2020) eq. 1 \
                     (Henderson, Mol. Phys. 30, 971 (1975) in the note); collision rate vs its \
                     exact relation nu = 4 (Z - 1) sqrt(T/(pi m)) / sigma (docs/VALIDATION.md)",
            quick: true,
            long: false,
            run: equilibrium::equation_of_state,
        },
        Case {
            name: "conservation-1e7",
            source: "elastic collisions conserve momentum and energy exactly; round-off only",
            quick: true,
            long: false,
            run: equilibrium::conservation_short,
        },
        Case {
            name: "haff-cooling",
            source: "Haff, J. Fluid Mech. 134, 401 (1983); zeta = (1 - r^2) omega_E / 2 with \
                     the Sonine a2 of van Noije & Ernst, Granular Matter 1, 57 (1998)",
            quick: true,
            long: false,
            run: cooling::haff,
        },
        Case {
            name: "mixture-hcs",
            source: "T1/T2 from zeta_1 = zeta_2, Garzo & Dufty, Phys. Rev. E 60, 5706 (1999) \
                     (Maxwellian cooling rates, d = 2); chi_ij of Jenkins & Mancini (1987)",
            quick: true,
            long: false,
            run: cooling::mixture,
        },
        Case {
            name: "barometric",
            source: "hydrostatic balance dP/dz = -m g n with P = n T Z(eta) (Liu 2020); contact \
                     theorem P_wall = T n(contact)",
            quick: true,
            long: false,
            run: gravity::barometric,
        },
        Case {
            name: "vibrated-layer",
            source: "energy balance T = (2 sqrt 2/pi) m (A omega)^2/(N_layers (1 - r^2)), \
                     docs/VALIDATION.md (scaling of McNamara & Luding, PRE 58, 813 (1998)); \
                     exact balances of momentum and energy in a steady state",
            quick: true,
            long: false,
            run: driven::vibrated_layer,
        },
        Case {
            name: "phi-error",
            source: "the printed error of Phi against the scatter of Phi over consecutive \
                     windows of one long run of the fig. 2 one-roll scene (docs/VALIDATION.md)",
            quick: false,
            long: true,
            run: phi_error::phi_error,
        },
        Case {
            name: "long-drift-1e9",
            source: "elastic energy drift over 10^9 events: round-off growth only",
            quick: false,
            long: true,
            run: equilibrium::conservation_long,
        },
    ]
}

/// Runs `case` and times it; an error becomes a failed result naming the cause.
pub fn run_case(case: &Case, effort: Effort) -> CaseResult {
    let started = Instant::now();
    let outcome = (case.run)(effort);
    let wall_s = started.elapsed().as_secs_f64();
    let (checks, error) = match outcome {
        Ok(c) => (c, None),
        Err(e) => (vec![], Some(format!("{e:#}"))),
    };
    CaseResult {
        case: case.name.to_string(),
        source: case.source.to_string(),
        checks,
        error,
        wall_s,
    }
}

// ----- helpers shared by the cases -----------------------------------------------------------------

/// Calls `f` with snapshots at `t0, t0 + dt, ...` (strictly before `t_end`).
pub(crate) struct Sampler<F: FnMut(&Snapshot<'_>)> {
    next: f64,
    dt: f64,
    t_end: f64,
    f: F,
}

impl<F: FnMut(&Snapshot<'_>)> Sampler<F> {
    pub(crate) fn new(t0: f64, dt: f64, t_end: f64, f: F) -> Self {
        Sampler {
            next: t0,
            dt,
            t_end,
            f,
        }
    }
}

impl<F: FnMut(&Snapshot<'_>)> Observer for Sampler<F> {
    fn next_sample(&self) -> f64 {
        if self.next < self.t_end {
            self.next
        } else {
            f64::INFINITY
        }
    }
    fn sample(&mut self, s: &Snapshot<'_>) {
        (self.f)(s);
        self.next += self.dt;
    }
}

/// Calls `f` with snapshots at the given increasing times.
pub(crate) struct AtTimes<F: FnMut(&Snapshot<'_>)> {
    times: Vec<f64>,
    next: usize,
    f: F,
}

impl<F: FnMut(&Snapshot<'_>)> AtTimes<F> {
    pub(crate) fn new(times: Vec<f64>, f: F) -> Self {
        AtTimes { times, next: 0, f }
    }
}

impl<F: FnMut(&Snapshot<'_>)> Observer for AtTimes<F> {
    fn next_sample(&self) -> f64 {
        self.times.get(self.next).copied().unwrap_or(f64::INFINITY)
    }
    fn sample(&mut self, s: &Snapshot<'_>) {
        (self.f)(s);
        self.next += 1;
    }
}

/// Kinetic energy of each species in a snapshot, and the disk counts.
pub(crate) fn species_kinetic(s: &Snapshot<'_>) -> ([f64; 2], [usize; 2]) {
    let mut k = [0.0; 2];
    let mut c = [0usize; 2];
    for i in 0..s.x.len() {
        let sp = s.species[i] as usize;
        k[sp] += 0.5 * s.masses[sp] * (s.vx[i] * s.vx[i] + s.vz[i] * s.vz[i]);
        c[sp] += 1;
    }
    (k, c)
}

pub(crate) fn total_energy(e: &dyn Dynamics) -> f64 {
    let en = e.energies();
    en.kinetic + en.potential
}

/// Mean and standard error of the mean of independent values.
pub(crate) fn mean_and_error(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    if x.len() < 2 {
        return (mean, f64::NAN);
    }
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// Least-squares slope of y against x.
pub(crate) fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}
