//! Phi's printed error against the truth: one long run of the paper's fig. 2 one-roll scene cut
//! into consecutive windows of 10, 50 and 200 time units, each measured on its own as a run
//! with that window would be; the root mean square of the printed errors is set beside the
//! scatter of the windows' Phi, which is the true error of one window's Phi, and the fraction of
//! the windows whose Phi lies within 2 printed errors of the mean of them all (the coverage).

use anyhow::Context;

use super::{mean_and_error, Check, Effort};
use crate::config::SceneFile;
use crate::engine::{build, initial_state, EngineOptions, NoObserver, Observer, Snapshot};
use crate::observe::{BoxGeometry, Measurement, ObservablesSpec};

/// The scene: the paper's fig. 2 centre (F_r = 0.36, K = 0.071, R = 32), one roll.
const SCENE: &str = include_str!("../../sweeps/scenes/one-roll.toml");

/// The least coverage of +-2 printed errors accepted for windows of 50 and 200 time units
/// (15-35 and 60-140 integrated correlation times of Phi: `phi_tau` is 1.4-3.3 in the quick
/// reproduction's convecting runs), and for windows of 10 (3-7).
const COVERAGE: f64 = 0.90;
const COVERAGE_SHORT: f64 = 0.85;

/// What one window printed.
#[derive(Clone, Copy, Debug)]
struct Window {
    phi: f64,
    err: f64,
    err_blocking: f64,
    lower_bound: bool,
    /// The model's integrated correlation time, in time units (None at a plateau).
    tau_int: Option<f64>,
}

/// Consecutive windows of one length, each its own measurement.
struct Windows<'a> {
    spec: ObservablesSpec,
    geometry: &'a BoxGeometry,
    species: &'a [crate::engine::Species],
    current: Measurement,
    /// Windows wanted.
    count: usize,
    done: Vec<Window>,
}

impl<'a> Windows<'a> {
    fn new(
        base: &ObservablesSpec,
        length: f64,
        count: usize,
        t0: f64,
        geometry: &'a BoxGeometry,
        species: &'a [crate::engine::Species],
    ) -> anyhow::Result<Windows<'a>> {
        let mut spec = base.clone();
        spec.window = [0.0, length];
        spec.fields = false;
        spec.series = false;
        spec.rolls = false;
        let current = Measurement::new(&spec, geometry.clone(), species, t0)?;
        Ok(Windows {
            spec,
            geometry,
            species,
            current,
            count,
            done: Vec::new(),
        })
    }

    /// Ends the current window once it has its last snapshot, and opens the next one a
    /// snapshot interval later (so no snapshot is shared).
    fn roll_over(&mut self, t_now: f64) {
        if self.current.next_sample().is_finite() || self.done.len() >= self.count {
            return;
        }
        let next = Measurement::new(
            &self.spec,
            self.geometry.clone(),
            self.species,
            t_now + self.spec.dt_sample,
        )
        .expect("the spec was accepted for the first window");
        let r = std::mem::replace(&mut self.current, next).finish();
        if let (Some(phi), Some(e)) = (r.phi, r.phi_estimate) {
            self.done.push(Window {
                phi,
                err: e.err,
                err_blocking: e.err_blocking,
                lower_bound: e.lower_bound,
                tau_int: e.tau_samples.map(|t| t * self.spec.dt_sample),
            });
        }
    }
}

/// Every length's windows, fed from one trajectory.
struct AllWindows<'a>(Vec<Windows<'a>>);

impl Observer for AllWindows<'_> {
    fn next_sample(&self) -> f64 {
        self.0
            .iter()
            .filter(|w| w.done.len() < w.count)
            .map(|w| w.current.next_sample())
            .fold(f64::INFINITY, f64::min)
    }

    fn sample(&mut self, snap: &Snapshot<'_>) {
        for w in &mut self.0 {
            if w.done.len() < w.count && w.current.next_sample() <= snap.time {
                w.current.sample(snap);
                w.roll_over(snap.time);
            }
        }
    }
}

/// The case: windows of 10, 50 and 200 time units, as many of each as one run holds (of 8000
/// time units at full effort, 2400 quick: 40 windows of 200, 160 of 50, 800 of 10); two checks
/// per length: ln(median printed error / scatter of Phi), whose goal is [ln 0.8, ln 1.25], and the
/// coverage of +-2 printed errors, at least [`COVERAGE`] ([`COVERAGE_SHORT`] at 10).
pub fn phi_error(effort: Effort) -> anyhow::Result<Vec<Check>> {
    let longest = match effort {
        Effort::Quick => 12,
        Effort::Full => 40,
    };
    let config = SceneFile::parse(SCENE)
        .context("sweeps/scenes/one-roll.toml")?
        .into_run()
        .context("sweeps/scenes/one-roll.toml")?;
    let spec = config.observe.clone().context("the scene measures Phi")?;
    let scene = &config.scene;
    let start = initial_state(scene, config.seed, config.temperature)?;
    let mut engine = build(
        scene,
        start,
        EngineOptions {
            epoch: config.epoch,
            ..EngineOptions::default()
        },
    )?;
    // The scene's own warm-up: its window starts at t = 250.
    let t0 = spec.window[0];
    engine.advance_to(t0, &mut NoObserver)?;
    let geometry = BoxGeometry::of_scene(scene);
    let lengths = [10.0, 50.0, 200.0];
    // Every window has `length / dt_sample + 1` snapshots and the next starts one interval on,
    // so `length + dt_sample` of run per window.
    let t_run = longest as f64 * (200.0 + spec.dt_sample);
    let counts = lengths.map(|l| (t_run / (l + spec.dt_sample)).floor() as usize);
    let mut all = AllWindows(
        lengths
            .iter()
            .zip(counts)
            .map(|(&l, count)| Windows::new(&spec, l, count, t0, &geometry, &scene.species))
            .collect::<anyhow::Result<_>>()?,
    );
    engine.advance_to(t0 + t_run + 1.0, &mut all)?;
    let mut checks = Vec::new();
    for ((w, length), count) in all.0.iter().zip(lengths).zip(counts) {
        let n = w.done.len();
        if n < count {
            anyhow::bail!("windows of {length}: {n} of {count} measured");
        }
        let phis: Vec<f64> = w.done.iter().map(|x| x.phi).collect();
        let (grand, sem) = mean_and_error(&phis);
        // Coverage: the windows whose Phi is within 2 printed errors of the mean of them all.
        let covered = w
            .done
            .iter()
            .filter(|x| (x.phi - grand).abs() <= 2.0 * x.err)
            .count();
        let scatter = sem * (n as f64).sqrt();
        let rms = |f: fn(&Window) -> f64| {
            (w.done.iter().map(|x| f(x).powi(2)).sum::<f64>() / n as f64).sqrt()
        };
        let (printed, blocking) = (rms(|x| x.err), rms(|x| x.err_blocking));
        let bounds = w.done.iter().filter(|x| x.lower_bound).count();
        let median = |f: fn(&Window) -> f64| {
            let mut v: Vec<f64> = w.done.iter().map(f).collect();
            v.sort_by(f64::total_cmp);
            0.5 * (v[(n - 1) / 2] + v[n / 2])
        };
        let (med, med_blocking) = (median(|x| x.err), median(|x| x.err_blocking));
        let mut taus: Vec<f64> = w.done.iter().filter_map(|x| x.tau_int).collect();
        taus.sort_by(f64::total_cmp);
        let tau_note = match taus.len() {
            0 => "no window fitted the model".to_string(),
            k => format!(
                "median integrated correlation time {:.2} over the {k} windows the model fitted",
                0.5 * (taus[(k - 1) / 2] + taus[k / 2])
            ),
        };
        // The scatter of n values is known to 1 / sqrt(2 (n - 1)) relative (Gaussian values).
        let rel = 1.0 / (2.0 * (n as f64 - 1.0)).sqrt();
        checks.push(Check {
            name: format!("phi-error window {length}"),
            // NOTE: the median, not the rms: the t factor of a window with few effective
            // elements is large, and a few such windows set the rms (7 times the scatter at 10
            // time units, where the median is 1.2 times it; docs/VALIDATION.md, section 10).
            measured: (med / scatter).ln(),
            error: rel,
            expected: 0.0,
            tolerance: 1.25f64.ln(),
            note: format!(
                "{n} windows of {length}: rms printed error {printed:.4} against the scatter of \
                 Phi {scatter:.4} (ratio {:.2}, the scatter known to +-{:.0} %); blocking alone \
                 {blocking:.4} (ratio {:.2}); medians: printed {med:.4} (ratio {:.2}), blocking \
                 {med_blocking:.4} (ratio {:.2}); {bounds} printed as lower bounds; {:.0} % within \
                 2 printed errors of the mean of all windows; goal median ratio in [0.8, 1.25]",
                printed / scatter,
                100.0 * rel,
                blocking / scatter,
                med / scatter,
                med_blocking / scatter,
                100.0 * covered as f64 / n as f64
            ),
        });
        // The interval's coverage: at least `bound` of the windows within 2 printed errors of
        // the mean of them all, less 2 binomial standard errors of that many windows at the
        // bound (so that a correct interval fails by chance in ~2 % of runs, and 71 % fails
        // at every length at either effort).
        let bound = if length < 50.0 {
            COVERAGE_SHORT
        } else {
            COVERAGE
        };
        let spread = (bound * (1.0 - bound) / n as f64).sqrt();
        let lowest = bound - 2.0 * spread;
        let coverage = covered as f64 / n as f64;
        checks.push(Check {
            name: format!("phi-error coverage window {length}"),
            measured: coverage,
            error: (coverage * (1.0 - coverage) / n as f64).sqrt(),
            expected: 0.5 * (1.0 + lowest),
            tolerance: 0.5 * (1.0 - lowest),
            note: format!(
                "{covered} of {n} windows of {length} within 2 printed errors of the mean of all \
                 ({:.1} %); goal at least {:.0} % ({:.1} % with 2 binomial standard errors of \
                 {n} windows), {bounds} flagged as lower bounds; {tau_note}",
                100.0 * coverage,
                100.0 * bound,
                100.0 * lowest
            ),
        });
    }
    Ok(checks)
}
