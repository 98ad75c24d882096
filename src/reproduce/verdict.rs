//! A claim's verdict from its evidence, a pure function: `agrees`, `disagrees` or `undecided`,
//! with the value measured and its uncertainty.
//!
//! The rules, stated once:
//! - a count or a class is the majority (more than half) of the seeds' values; fewer than
//!   `MIN_SEEDS` seeds give `undecided`, with the values measured;
//! - a value with a standard error e is decided at 2 e (a sign: |v| >= 2 e; `within`: all of
//!   [v - 2e, v + 2e] inside the bounds agrees, none of it disagrees);
//! - an interval agrees with `within` when it lies inside the bounds, disagrees when it misses
//!   them, and agrees with `contains` when it holds the paper's value;
//! - a sequence of intervals is increasing when each lies above the one before (lo >= previous
//!   hi), and non-monotone when some interval lies above (or below) one before it and one after.

use serde::{Deserialize, Serialize};

use super::evidence::{BoundaryInterval, JobEvidence};
use crate::observe::{classify, Class, Evidence, Transition, Verdict as ClassVerdict};
use crate::plot::ticks::format_significant;
use crate::reproduce::expect::{Expect, Expected, FieldName, Parity, Sign, Trend};

/// The fewest seeds a verdict on a count or a class rests on.
pub const MIN_SEEDS: usize = 3;
/// Standard errors at which a value is decided.
pub const Z_DECIDE: f64 = 2.0;

/// The verdict of a claim.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    Agrees,
    Disagrees,
    Undecided,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Agrees => "agrees",
            Verdict::Disagrees => "disagrees",
            Verdict::Undecided => "undecided",
        }
    }
}

/// What was measured and the verdict.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub verdict: Verdict,
    /// The measurement in words, e.g. `rolls 1, 1, 2 (seeds 1, 2, 3)`.
    pub measured: String,
    pub value: Option<f64>,
    /// Its standard error.
    pub err: Option<f64>,
    /// An interval measured (a window, a bracket, a 95 % interval).
    pub interval: Option<[Option<f64>; 2]>,
    /// Seeds (or runs) the verdict rests on.
    pub seeds: usize,
    /// Why undecided, or a caveat (fewer than 3 seeds, bracket only).
    pub note: Option<String>,
    /// The seeds split: a majority that some seeds contradict.
    #[serde(default)]
    pub split: bool,
}

impl Outcome {
    pub fn new(verdict: Verdict, measured: String, seeds: usize) -> Outcome {
        Outcome {
            verdict,
            measured,
            value: None,
            err: None,
            interval: None,
            seeds,
            note: None,
            split: false,
        }
    }

    pub fn noted(mut self, note: impl Into<String>) -> Outcome {
        self.note = Some(note.into());
        self
    }

    pub fn with_measured(mut self, measured: String) -> Outcome {
        self.measured = measured;
        self
    }
}

/// The majority value of `votes` (more than half of them), if any.
pub fn majority<T: PartialEq + Copy>(votes: &[Option<T>]) -> Option<T> {
    votes.iter().flatten().find_map(|v| {
        let n = votes.iter().filter(|w| **w == Some(*v)).count();
        (2 * n > votes.len()).then_some(*v)
    })
}

/// The verdict on a majority value against the expected one.
pub fn on_majority<T: PartialEq + Copy>(
    votes: &[Option<T>],
    expected: T,
    measured: String,
) -> Outcome {
    let n = votes.len();
    if n < MIN_SEEDS {
        return Outcome::new(Verdict::Undecided, measured, n).noted(format!(
            "{n} seed(s): a count or a class rests on at least {MIN_SEEDS}"
        ));
    }
    let mut o = match majority(votes) {
        Some(v) if v == expected => Outcome::new(Verdict::Agrees, measured, n),
        Some(_) => Outcome::new(Verdict::Disagrees, measured, n),
        None => Outcome::new(Verdict::Undecided, measured, n).noted("no majority among the seeds"),
    };
    let first = votes.first().copied().flatten();
    o.split = votes.iter().any(|v| *v != first);
    o
}

fn seeds_of(jobs: &[&JobEvidence]) -> String {
    let s: Vec<String> = jobs.iter().map(|j| j.seed.to_string()).collect();
    s.join(", ")
}

/// The roll count: equals `expected` by majority.
pub fn rolls(jobs: &[&JobEvidence], expected: i64) -> Outcome {
    let votes: Vec<Option<i64>> = jobs.iter().map(|j| j.rolls).collect();
    with_mean_count(on_majority(&votes, expected, rolls_measured(jobs)), jobs)
}

/// Each seed's roll count, in words: `rolls 1, 1, 2 (seeds 1, 2, 3)`.
fn rolls_measured(jobs: &[&JobEvidence]) -> String {
    let shown: Vec<String> = jobs
        .iter()
        .map(|j| j.rolls.map_or("-".into(), |v| v.to_string()))
        .collect();
    format!("rolls {} (seeds {})", shown.join(", "), seeds_of(jobs))
}

/// The mean roll count over seeds and its standard error, as the outcome's value (for the
/// record: a count that changes in one seed moves it).
fn with_mean_count(mut o: Outcome, jobs: &[&JobEvidence]) -> Outcome {
    let counts: Vec<(f64, f64)> = jobs
        .iter()
        .filter_map(|j| j.rolls.map(|n| (n as f64, 0.0)))
        .collect();
    if let Some((m, e)) = mean_with_error(&counts) {
        o.value = Some(m);
        o.err = Some(e);
    }
    o
}

/// The roll count: at least `least` by majority.
pub fn rolls_at_least(jobs: &[&JobEvidence], least: i64) -> Outcome {
    let votes: Vec<Option<bool>> = jobs.iter().map(|j| j.rolls.map(|n| n >= least)).collect();
    with_mean_count(on_majority(&votes, true, rolls_measured(jobs)), jobs)
}

/// The roll count's parity: even or odd by majority.
pub fn rolls_parity(jobs: &[&JobEvidence], expected: Parity) -> Outcome {
    let votes: Vec<Option<Parity>> = jobs
        .iter()
        .map(|j| {
            j.rolls.map(|n| {
                if n % 2 == 0 {
                    Parity::Even
                } else {
                    Parity::Odd
                }
            })
        })
        .collect();
    on_majority(&votes, expected, rolls_measured(jobs))
}

/// One job's class for `transition` (None: undecided).
pub fn class_of(job: &JobEvidence, transition: Transition) -> Option<Class> {
    let e = Evidence {
        phi: job.phi,
        phi_err: job.phi_err,
        phi_err_lower_bound: job.phi_err_lower_bound,
        rolls: job.rolls,
        subwindows: job.subwindows.iter().map(|w| w.phi).collect(),
    };
    match classify(transition, &e) {
        ClassVerdict::Class(c) => Some(c),
        ClassVerdict::Undecided(_) => None,
    }
}

/// The class: equals `expected` by majority.
pub fn class(jobs: &[&JobEvidence], transition: Transition, expected: Class) -> Outcome {
    let votes: Vec<Option<Class>> = jobs.iter().map(|j| class_of(j, transition)).collect();
    let shown: Vec<&str> = votes
        .iter()
        .map(|v| v.map_or("undecided", |c| c.name()))
        .collect();
    let measured = format!("{} (seeds {})", shown.join(", "), seeds_of(jobs));
    let mut o = on_majority(&votes, expected, measured);
    // The mean |Phi| over seeds (a roll turns either way), as the outcome's value (for the
    // record).
    let phis: Vec<(f64, f64)> = jobs
        .iter()
        .filter_map(|j| Some((j.phi?.abs(), j.phi_err?)))
        .collect();
    if let Some((m, e)) = mean_with_error(&phis) {
        o.value = Some(m);
        o.err = Some(e);
    }
    o
}

/// The mean of per-seed values with their errors, and its standard error: the larger of the
/// propagated error and the scatter between seeds (with two or more).
pub fn mean_with_error(values: &[(f64, f64)]) -> Option<(f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let n = values.len() as f64;
    let mean = values.iter().map(|v| v.0).sum::<f64>() / n;
    let propagated = values.iter().map(|v| v.1 * v.1).sum::<f64>().sqrt() / n;
    let scatter = if values.len() >= 2 {
        let var = values.iter().map(|v| (v.0 - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (var / n).sqrt()
    } else {
        0.0
    };
    Some((mean, propagated.max(scatter)))
}

/// A value with its error against a sign or bounds.
pub fn value(v: Option<(f64, f64)>, seeds: usize, expect: &Expect, what: &str) -> Outcome {
    let Some((x, e)) = v else {
        return Outcome::new(Verdict::Undecided, format!("no {what}"), seeds)
            .noted("nothing to measure it from");
    };
    let verdict = match expect {
        Expect::Sign(s) => {
            let signed = match s {
                Sign::Positive => x,
                Sign::Negative => -x,
            };
            if signed >= Z_DECIDE * e && signed > 0.0 {
                Verdict::Agrees
            } else if -signed >= Z_DECIDE * e && signed < 0.0 {
                Verdict::Disagrees
            } else {
                Verdict::Undecided
            }
        }
        Expect::Within([lo, hi]) => {
            let (a, b) = (x - Z_DECIDE * e, x + Z_DECIDE * e);
            if a >= *lo && b <= *hi {
                Verdict::Agrees
            } else if b < *lo || a > *hi {
                Verdict::Disagrees
            } else {
                Verdict::Undecided
            }
        }
        _ => Verdict::Undecided,
    };
    let d = decimals(e);
    let mut o = Outcome::new(verdict, format!("{what} = {x:+.d$} +- {e:.d$}"), seeds);
    o.value = Some(x);
    o.err = Some(e);
    o
}

/// Phi over seeds.
pub fn phi(jobs: &[&JobEvidence], expect: &Expect) -> Outcome {
    let v: Vec<(f64, f64)> = jobs
        .iter()
        .filter_map(|j| Some((j.phi?, j.phi_err?)))
        .collect();
    value(mean_with_error(&v), v.len(), expect, "Phi")
}

/// The Pearson correlation of `a` and `b` over the cells where both are known, with the
/// Fisher standard error 1 / sqrt(n - 3) (cells taken as independent, so a lower bound).
pub fn pearson(a: &[Option<f64>], b: &[Option<f64>]) -> Option<(f64, f64)> {
    let pairs: Vec<(f64, f64)> = a
        .iter()
        .zip(b)
        .filter_map(|(x, y)| Some(((*x)?, (*y)?)))
        .collect();
    let n = pairs.len();
    if n < 4 {
        return None;
    }
    let (mx, my) = (
        pairs.iter().map(|p| p.0).sum::<f64>() / n as f64,
        pairs.iter().map(|p| p.1).sum::<f64>() / n as f64,
    );
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (x, y) in &pairs {
        sxy += (x - mx) * (y - my);
        sxx += (x - mx).powi(2);
        syy += (y - my).powi(2);
    }
    if sxx <= 0.0 || syy <= 0.0 {
        return None;
    }
    let r = sxy / (sxx * syy).sqrt();
    Some((r, 1.0 / ((n - 3) as f64).sqrt()))
}

fn field(job: &JobEvidence, f: FieldName) -> Option<Vec<Option<f64>>> {
    let fields = job.fields.as_ref()?;
    let s = fields.species.first()?;
    Some(match f {
        FieldName::Density => s.number_density.iter().map(|x| Some(*x)).collect(),
        FieldName::Temperature => s.temperature.clone(),
        FieldName::TotalDensity => (0..s.number_density.len())
            .map(|c| Some(fields.species.iter().map(|k| k.number_density[c]).sum()))
            .collect(),
        FieldName::VerticalVelocity => fields.velocity.iter().map(|v| v.map(|v| v[1])).collect(),
        FieldName::Segregation => fields
            .density_ratio
            .as_ref()?
            .iter()
            .map(|g| g.map(|g| (g - 1.0).abs()))
            .collect(),
    })
}

/// A field's value in each cell (None where undefined).
type Field = Vec<Option<f64>>;

/// Each cell's deviation from the mean of its row, for the rows whose centre lies below
/// `height` (cells where either field is undefined are left out of both fields' means, and stay
/// undefined); the other rows' cells are undefined.
fn row_deviations(
    job: &JobEvidence,
    a: &[Option<f64>],
    b: &[Option<f64>],
    height: f64,
) -> Option<(Field, Field)> {
    let g = &job.fields.as_ref()?.grid;
    let (mut da, mut db) = (vec![None; a.len()], vec![None; b.len()]);
    for row in 0..g.nz {
        if g.z_lo + (row as f64 + 0.5) * g.dz >= height {
            continue;
        }
        let cells: Vec<(usize, f64, f64)> = (row * g.nx..(row + 1) * g.nx)
            .filter_map(|c| Some((c, (*a.get(c)?)?, (*b.get(c)?)?)))
            .collect();
        if cells.is_empty() {
            continue;
        }
        let n = cells.len() as f64;
        let ma = cells.iter().map(|c| c.1).sum::<f64>() / n;
        let mb = cells.iter().map(|c| c.2).sum::<f64>() / n;
        for (c, x, y) in cells {
            da[c] = Some(x - ma);
            db[c] = Some(y - mb);
        }
    }
    Some((da, db))
}

/// The correlation of two fields of species 1 (of their horizontal deviations in the rows below
/// `below`, when given), over seeds.
pub fn correlation(
    jobs: &[&JobEvidence],
    fields: [FieldName; 2],
    below: Option<f64>,
    expect: &Expect,
) -> Outcome {
    let v: Vec<(f64, f64)> = jobs
        .iter()
        .filter_map(|j| {
            let (a, b) = (field(j, fields[0])?, field(j, fields[1])?);
            match below {
                None => pearson(&a, &b),
                Some(h) => {
                    let (a, b) = row_deviations(j, &a, &b, h)?;
                    pearson(&a, &b)
                }
            }
        })
        .collect();
    value(mean_with_error(&v), v.len(), expect, "correlation")
}

/// (z_1 - z_2) / L_z: the mean heights of the two species from their number densities, with
/// the error propagated from the per-cell density errors (cells taken as independent).
pub fn species_height(job: &JobEvidence) -> Option<(f64, f64)> {
    let f = job.fields.as_ref()?;
    let g = &f.grid;
    let height = |k: usize| -> Option<(f64, f64)> {
        let s = f.species.get(k)?;
        let z = |c: usize| g.z_lo + ((c / g.nx) as f64 + 0.5) * g.dz;
        let total: f64 = s.number_density.iter().sum();
        if total <= 0.0 {
            return None;
        }
        let mean = s
            .number_density
            .iter()
            .enumerate()
            .map(|(c, n)| n * z(c))
            .sum::<f64>()
            / total;
        let var = s
            .number_density_err
            .iter()
            .enumerate()
            .map(|(c, e)| ((z(c) - mean) / total * e.unwrap_or(0.0)).powi(2))
            .sum::<f64>();
        Some((mean, var))
    };
    let (z1, v1) = height(0)?;
    let (z2, v2) = height(1)?;
    Some(((z1 - z2) / job.lz, (v1 + v2).sqrt() / job.lz))
}

/// (z_1 - z_2) / L_z over seeds.
pub fn height_difference(jobs: &[&JobEvidence], expect: &Expect) -> Outcome {
    let v: Vec<(f64, f64)> = jobs.iter().filter_map(|j| species_height(j)).collect();
    value(mean_with_error(&v), v.len(), expect, "(z1 - z2) / L_z")
}

/// gamma - 1 near the base: gamma = n_2 / n_1 the ratio of the species' numbers in the rows
/// whose centre lies below `below`, with its error propagated from the cells' density errors
/// (cells taken as independent).
pub fn density_ratio_below(job: &JobEvidence, below: f64) -> Option<(f64, f64)> {
    let f = job.fields.as_ref()?;
    let g = &f.grid;
    let rows = (0..g.nz)
        .take_while(|&row| g.z_lo + (row as f64 + 0.5) * g.dz < below)
        .count();
    let cells = 0..rows * g.nx;
    let sum = |k: usize| -> Option<(f64, f64)> {
        let s = f.species.get(k)?;
        let n: f64 = s.number_density.get(cells.clone())?.iter().sum();
        let var: f64 = s
            .number_density_err
            .get(cells.clone())?
            .iter()
            .map(|e| e.unwrap_or(0.0).powi(2))
            .sum();
        Some((n, var))
    };
    let ((n1, v1), (n2, v2)) = (sum(0)?, sum(1)?);
    if n1 <= 0.0 || n2 <= 0.0 {
        return None;
    }
    let gamma = n2 / n1;
    let err = gamma * (v1 / (n1 * n1) + v2 / (n2 * n2)).sqrt();
    Some((gamma - 1.0, err))
}

/// gamma - 1 near the base over seeds.
pub fn density_ratio(jobs: &[&JobEvidence], below: f64, expect: &Expect) -> Outcome {
    let v: Vec<(f64, f64)> = jobs
        .iter()
        .filter_map(|j| density_ratio_below(j, below))
        .collect();
    value(
        mean_with_error(&v),
        v.len(),
        expect,
        &format!("n2 / n1 - 1 below z = {below}"),
    )
}

/// Fewest sub-windows after `until` that the later state's scatter is taken from.
const MIN_LATER_SUBWINDOWS: usize = 5;

/// How far the sub-windows inside [`from`, `until`] depart from the later state: max |Phi_j - m| / s,
/// m and s the mean and standard deviation of Phi_j over the sub-windows that start at or after
/// `until`. The yardstick is the later state's own scatter at the sub-window's scale, which the
/// transient does not feed (phi_err, the error of the whole window's mean, grows with the
/// correlation that the transient itself puts into the series). None with fewer than
/// `MIN_LATER_SUBWINDOWS` later sub-windows or none early, or no scatter.
pub fn transient_z(job: &JobEvidence, from: f64, until: f64) -> Option<f64> {
    let later: Vec<f64> = job
        .subwindows
        .iter()
        .filter(|w| w.t_start >= until)
        .map(|w| w.phi)
        .collect();
    if later.len() < MIN_LATER_SUBWINDOWS {
        return None;
    }
    let n = later.len() as f64;
    let mean = later.iter().sum::<f64>() / n;
    let sd = (later.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    // A NaN scatter is no scatter: `is_finite` and `> 0` both refuse it.
    if !sd.is_finite() || sd <= 0.0 {
        return None;
    }
    job.subwindows
        .iter()
        .filter(|w| w.t_start >= from && w.t_end <= until)
        .map(|w| (w.phi - mean).abs() / sd)
        .fold(None, |m: Option<f64>, z| Some(m.map_or(z, |m| m.max(z))))
}

/// A transient's significance against `threshold`, by majority of the seeds.
pub fn transient(jobs: &[&JobEvidence], from: f64, until: f64, threshold: f64) -> Outcome {
    let zs: Vec<Option<f64>> = jobs.iter().map(|j| transient_z(j, from, until)).collect();
    let votes: Vec<Option<bool>> = zs.iter().map(|z| z.map(|z| z >= threshold)).collect();
    let shown: Vec<String> = zs
        .iter()
        .map(|z| z.map_or("-".into(), |z| format!("{z:.1}")))
        .collect();
    let measured = format!(
        "largest departure of a sub-window in [{from}, {until}] from the later state, in its \
         sub-window deviations: {} (seeds {})",
        shown.join(", "),
        seeds_of(jobs)
    );
    let mut o = on_majority(&votes, true, measured);
    let mut known: Vec<f64> = zs.iter().flatten().copied().collect();
    known.sort_by(f64::total_cmp);
    o.value = known.get(known.len() / 2).copied();
    o
}

/// Decimals that print a number to the precision of an uncertainty `err`: two significant
/// digits of it (at most 6 decimals; 2 for no uncertainty).
pub fn decimals(err: f64) -> usize {
    if !(err.is_finite() && err > 0.0) {
        return 2;
    }
    (1 - err.log10().floor() as i64).clamp(0, 6) as usize
}

/// An interval with possibly open ends (None: beyond the values measured).
pub type Interval = [Option<f64>; 2];

fn show(i: &Interval) -> String {
    let d = match i {
        [Some(a), Some(b)] => decimals(b - a),
        _ => decimals(i[0].or(i[1]).map_or(1.0, |x| 0.01 * x.abs())),
    };
    let f = |x: Option<f64>, inf: &str| x.map_or(inf.to_string(), |x| format!("{x:.d$}"));
    format!("[{}, {}]", f(i[0], "-inf"), f(i[1], "inf"))
}

/// An interval against `within` or `contains`.
pub fn interval(i: Interval, seeds: usize, expect: &Expect, what: &str) -> Outcome {
    let lo = i[0].unwrap_or(f64::NEG_INFINITY);
    let hi = i[1].unwrap_or(f64::INFINITY);
    let verdict = match expect {
        Expect::Within([a, b]) => {
            if lo >= *a && hi <= *b {
                Verdict::Agrees
            } else if hi < *a || lo > *b {
                Verdict::Disagrees
            } else {
                Verdict::Undecided
            }
        }
        Expect::Contains(p) => {
            if lo <= *p && *p <= hi {
                Verdict::Agrees
            } else {
                Verdict::Disagrees
            }
        }
        _ => Verdict::Undecided,
    };
    let mut o = Outcome::new(verdict, format!("{what} {}", show(&i)), seeds);
    o.interval = Some(i);
    o
}

/// Where along sorted `values` the class is `class` (majority per value): the interval from the
/// first to the last such value, widened to the nearest values of another class (open where
/// there is none). None when no value has the class.
pub fn window(values: &[(f64, Option<Class>)], class: Class) -> Option<(Interval, Interval)> {
    let inside: Vec<f64> = values
        .iter()
        .filter(|v| v.1 == Some(class))
        .map(|v| v.0)
        .collect();
    let (first, last) = (*inside.first()?, *inside.last()?);
    let other = |v: &&(f64, Option<Class>)| v.1.is_some() && v.1 != Some(class);
    let below = values
        .iter()
        .filter(other)
        .map(|v| v.0)
        .filter(|x| *x < first);
    let above = values
        .iter()
        .filter(other)
        .map(|v| v.0)
        .filter(|x| *x > last);
    let outer = [below.reduce(f64::max), above.reduce(f64::min)];
    Some(([Some(first), Some(last)], outer))
}

/// The window's verdict: `contains` agrees when the paper's value lies among the values of the
/// class, disagrees when it lies beyond the neighbouring values of another class, and is
/// undecided between the two; `within` compares the outer interval.
pub fn window_outcome(
    values: &[(f64, Option<Class>)],
    class: Class,
    expect: &Expect,
    seeds: usize,
) -> Outcome {
    let shown: Vec<String> = values
        .iter()
        .map(|(x, c)| format!("{x}: {}", c.map_or("undecided", |c| c.name())))
        .collect();
    let measured = shown.join(", ");
    let Some((inner, outer)) = window(values, class) else {
        let undecided = values.iter().any(|v| v.1.is_none());
        let v = if undecided {
            Verdict::Undecided
        } else {
            Verdict::Disagrees
        };
        return Outcome::new(
            v,
            format!("no value is {}: {measured}", class.name()),
            seeds,
        );
    };
    let mut o = match expect {
        Expect::Contains(p) => {
            let (a, b) = (inner[0].unwrap(), inner[1].unwrap());
            let v = if a <= *p && *p <= b {
                Verdict::Agrees
            } else if outer[0].is_some_and(|x| *p <= x) || outer[1].is_some_and(|x| *p >= x) {
                Verdict::Disagrees
            } else {
                Verdict::Undecided
            };
            Outcome::new(v, String::new(), seeds)
        }
        Expect::Within([a, b]) => {
            // The values of the class must lie inside the bounds, and so must their edges.
            let lo = outer[0].unwrap_or(f64::NEG_INFINITY);
            let hi = outer[1].unwrap_or(f64::INFINITY);
            let (x, y) = (inner[0].unwrap(), inner[1].unwrap());
            let v = if lo >= *a && hi <= *b {
                Verdict::Agrees
            } else if x < *a || y > *b {
                Verdict::Disagrees
            } else {
                Verdict::Undecided
            };
            Outcome::new(v, String::new(), seeds)
        }
        _ => interval(outer, seeds, expect, ""),
    };
    o.measured = format!(
        "{} at {} (edges within {}): {measured}",
        class.name(),
        show(&inner),
        show(&outer)
    );
    o.interval = Some(inner);
    if seeds < MIN_SEEDS {
        o.verdict = Verdict::Undecided;
        o.note = Some(format!(
            "{seeds} seed(s) per value: a class rests on at least {MIN_SEEDS}"
        ));
    }
    o
}

/// The onset's bracket along sorted `values` (majority classes): from the highest still value
/// below the lowest convecting one to that one; open ends where there is none.
pub fn onset_bracket(values: &[(f64, Option<Class>)]) -> Option<Interval> {
    let first = values
        .iter()
        .find(|v| v.1 == Some(Class::Convecting))
        .map(|v| v.0);
    let Some(c) = first else {
        // Still everywhere decided: the onset lies above the last value.
        let last = values.iter().rev().find(|v| v.1 == Some(Class::Still))?;
        return Some([Some(last.0), None]);
    };
    let below = values
        .iter()
        .filter(|v| v.0 < c && v.1 == Some(Class::Still))
        .map(|v| v.0)
        .reduce(f64::max);
    Some([below, Some(c)])
}

/// Whether interval `a` lies above `b` (`a`'s low end at or above `b`'s high end).
fn above(a: &Interval, b: &Interval) -> bool {
    matches!((a[0], b[1]), (Some(x), Some(y)) if x >= y)
}

/// A sequence of intervals (in the order of the axis) against a trend.
pub fn trend(seq: &[Interval], expected: Trend) -> Verdict {
    let n = seq.len();
    let increasing = (1..n).all(|i| above(&seq[i], &seq[i - 1]));
    let decreasing = (1..n).all(|i| above(&seq[i - 1], &seq[i]));
    let some_rise = (0..n).any(|i| (i + 1..n).any(|j| above(&seq[j], &seq[i])));
    let some_fall = (0..n).any(|i| (i + 1..n).any(|j| above(&seq[i], &seq[j])));
    let peak_or_dip = (0..n).any(|j| {
        let before = |f: &dyn Fn(&Interval) -> bool| (0..j).any(|i| f(&seq[i]));
        let after = |f: &dyn Fn(&Interval) -> bool| (j + 1..n).any(|k| f(&seq[k]));
        (before(&|x| above(&seq[j], x)) && after(&|x| above(&seq[j], x)))
            || (before(&|x| above(x, &seq[j])) && after(&|x| above(x, &seq[j])))
    });
    match expected {
        Trend::Increasing if increasing && n >= 2 => Verdict::Agrees,
        Trend::Increasing if some_fall => Verdict::Disagrees,
        Trend::Decreasing if decreasing && n >= 2 => Verdict::Agrees,
        Trend::Decreasing if some_rise => Verdict::Disagrees,
        Trend::NonMonotone if peak_or_dip => Verdict::Agrees,
        Trend::NonMonotone if n >= 2 && (increasing || decreasing) => Verdict::Disagrees,
        _ => Verdict::Undecided,
    }
}

/// A sequence of intervals against "it changes": two of them disjoint agrees; all of them
/// closed and within `span` of each other (the highest high end minus the lowest low end)
/// disagrees; anything else is undecided.
pub fn changes(seq: &[Interval], span: f64) -> Verdict {
    let n = seq.len();
    let disjoint = |a: &Interval, b: &Interval| matches!((a[0], b[1]), (Some(x), Some(y)) if x > y);
    if (0..n).any(|i| (0..n).any(|j| disjoint(&seq[j], &seq[i]))) {
        return Verdict::Agrees;
    }
    let lo = seq
        .iter()
        .map(|i| i[0])
        .try_fold(f64::INFINITY, |m, x| x.map(|x| m.min(x)));
    let hi = seq
        .iter()
        .map(|i| i[1])
        .try_fold(f64::NEG_INFINITY, |m, x| x.map(|x| m.max(x)));
    match (lo, hi) {
        (Some(lo), Some(hi)) if n >= 2 && hi - lo <= span => Verdict::Disagrees,
        _ => Verdict::Undecided,
    }
}

/// A trend's outcome, with the intervals shown.
pub fn trend_outcome(seq: &[(f64, Interval)], expected: Trend, what: &str) -> Outcome {
    let intervals: Vec<Interval> = seq.iter().map(|s| s.1).collect();
    sequence_outcome(seq, trend(&intervals, expected), what)
}

/// The outcome `verdict` of a sequence of intervals, with the intervals shown and, when it is
/// undecided, the neighbours that overlap.
pub fn sequence_outcome(seq: &[(f64, Interval)], verdict: Verdict, what: &str) -> Outcome {
    let shown: Vec<String> = seq
        .iter()
        .map(|(x, i)| format!("{}: {}", format_significant(*x, 3), show(i)))
        .collect();
    let intervals: Vec<Interval> = seq.iter().map(|s| s.1).collect();
    let mut o = Outcome::new(verdict, format!("{what}: {}", shown.join("; ")), seq.len());
    if verdict == Verdict::Undecided {
        // Why: the neighbours whose intervals overlap, so that neither lies above the other.
        let overlapping: Vec<String> = (1..seq.len())
            .filter(|&i| {
                !above(&intervals[i], &intervals[i - 1]) && !above(&intervals[i - 1], &intervals[i])
            })
            .map(|i| {
                format!(
                    "{} and {}",
                    format_significant(seq[i - 1].0, 3),
                    format_significant(seq[i].0, 3)
                )
            })
            .collect();
        if !overlapping.is_empty() {
            o.note = Some(format!(
                "the intervals at {} overlap",
                overlapping.join(", ")
            ));
        }
    }
    o
}

/// A boundary's threshold against `within` or `contains`: on its 95 % interval; a bracket
/// alone gives `undecided` ("bracket only").
pub fn boundary(b: &BoundaryInterval, expect: &Expect) -> Outcome {
    match b {
        BoundaryInterval::Ensemble { estimate, ci, runs } => {
            let mut o = interval(
                [Some(ci[0]), Some(ci[1])],
                *runs as usize,
                expect,
                "95 % interval",
            );
            o.value = Some(*estimate);
            let d = decimals(ci[1] - ci[0]);
            o.measured = format!("estimate {estimate:.d$}, {}", o.measured);
            o
        }
        BoundaryInterval::Bound { estimate, ci, runs } => {
            let mut o = interval(
                *ci,
                *runs as usize,
                expect,
                "95 % interval, open on one side",
            );
            o.value = Some(*estimate);
            let d = decimals(
                ci.iter()
                    .flatten()
                    .map(|c| (c - estimate).abs())
                    .fold(0.0, f64::max),
            );
            o.measured = format!("estimate {estimate:.d$}, {}", o.measured);
            o
        }
        BoundaryInterval::Bracket([lo, hi]) => {
            let mut o = interval([Some(*lo), Some(*hi)], 1, expect, "bracket");
            o.verdict = Verdict::Undecided;
            o.noted("bracket only")
        }
        BoundaryInterval::None => Outcome::new(Verdict::Undecided, "no bracket".into(), 0)
            .noted("not located, or both ends in one class"),
    }
}

/// The gap `upper - lower` between two boundaries: its estimate from theirs, and as interval
/// the far ends of their 95 % intervals (`upper.lo - lower.hi`, `upper.hi - lower.lo`, at least
/// 95 % when the two are independent). A sign agrees when the whole interval has it, and
/// disagrees when the whole interval has the other; a bracket alone decides nothing.
pub fn gap(lower: &BoundaryInterval, upper: &BoundaryInterval, expect: &Expect) -> Outcome {
    let (
        BoundaryInterval::Ensemble {
            estimate: l,
            ci: lci,
            runs: ln,
        },
        BoundaryInterval::Ensemble {
            estimate: u,
            ci: uci,
            runs: un,
        },
    ) = (lower, upper)
    else {
        return Outcome::new(Verdict::Undecided, "no ensemble interval".into(), 0)
            .noted("both edges need an ensemble interval");
    };
    let (lo, hi) = (uci[0] - lci[1], uci[1] - lci[0]);
    let d = decimals((lci[1] - lci[0]).min(uci[1] - uci[0]));
    let (a, b) = match expect {
        Expect::Sign(Sign::Negative) => (-hi, -lo),
        _ => (lo, hi),
    };
    let verdict = if a > 0.0 {
        Verdict::Agrees
    } else if b < 0.0 {
        Verdict::Disagrees
    } else {
        Verdict::Undecided
    };
    let mut o = Outcome::new(
        verdict,
        format!(
            "{:.d$} [{lo:.d$}, {hi:.d$}] (edges {l:.d$} [{:.d$}, {:.d$}] and {u:.d$} [{:.d$}, {:.d$}])",
            u - l,
            lci[0],
            lci[1],
            uci[0],
            uci[1]
        ),
        (*ln).min(*un) as usize,
    );
    o.value = Some(u - l);
    o.interval = Some([Some(lo), Some(hi)]);
    o
}

/// Expected count, class: for messages.
pub fn expected_name(e: &Expected) -> String {
    match e {
        Expected::Count(n) => n.to_string(),
        Expected::Class(c) => c.name().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::SubWindow;

    #[test]
    fn numbers_are_printed_to_their_error() {
        assert_eq!(decimals(0.0324), 3);
        assert_eq!(decimals(8.0), 1);
        assert_eq!(decimals(0.74), 2);
        assert_eq!(decimals(150.0), 0);
        // A trend's positions: three significant digits.
        let at = |x| trend_outcome(&[(x, [Some(1.0), Some(2.0)])], Trend::Increasing, "t").measured;
        assert_eq!(at(0.26826957952797265), "t: 0.268: [1.0, 2.0]");
        assert_eq!(at(13.894954943731378), "t: 13.9: [1.0, 2.0]");
        assert_eq!(at(100.0), "t: 100: [1.0, 2.0]");
        assert_eq!(
            value(
                Some((-0.7597, 0.0324)),
                3,
                &Expect::Sign(Sign::Negative),
                "r"
            )
            .measured,
            "r = -0.760 +- 0.032"
        );
    }

    fn job(seed: u64, phi: f64, err: f64, rolls: i64) -> JobEvidence {
        JobEvidence {
            seed,
            phi: Some(phi),
            phi_err: Some(err),
            rolls: Some(rolls),
            ..JobEvidence::default()
        }
    }

    fn check_rolls(counts: &[i64], expected: i64, verdict: Verdict) {
        let jobs: Vec<JobEvidence> = counts
            .iter()
            .enumerate()
            .map(|(i, &n)| job(i as u64 + 1, 0.0, 1.0, n))
            .collect();
        let refs: Vec<&JobEvidence> = jobs.iter().collect();
        assert_eq!(
            rolls(&refs, expected).verdict,
            verdict,
            "{counts:?} vs {expected}"
        );
    }

    #[test]
    fn a_count_is_the_majority_of_at_least_three_seeds() {
        check_rolls(&[1, 1, 2], 1, Verdict::Agrees);
        check_rolls(&[1, 2, 2], 1, Verdict::Disagrees);
        check_rolls(&[0, 1, 2], 1, Verdict::Undecided);
        check_rolls(&[1, 1, 2, 2], 1, Verdict::Undecided);
        check_rolls(&[1, 1], 1, Verdict::Undecided);
        check_rolls(&[5], 5, Verdict::Undecided);
        let jobs: Vec<JobEvidence> = [4, 6, 5].iter().map(|&n| job(1, 0.0, 1.0, n)).collect();
        let refs: Vec<&JobEvidence> = jobs.iter().collect();
        assert_eq!(rolls_parity(&refs, Parity::Even).verdict, Verdict::Agrees);
        assert_eq!(rolls_parity(&refs, Parity::Odd).verdict, Verdict::Disagrees);
    }

    /// Exact cases: a perfectly anti-correlated pair of fields has r = -1, a linear one +1.
    #[test]
    fn pearson_of_linear_fields_is_plus_or_minus_one() {
        let a: Vec<Option<f64>> = (0..10).map(|i| Some(i as f64)).collect();
        let b: Vec<Option<f64>> = (0..10).map(|i| Some(3.0 - 2.0 * i as f64)).collect();
        let (r, e) = pearson(&a, &b).unwrap();
        assert!((r + 1.0).abs() < 1e-12, "{r}");
        assert!((e - 1.0 / 7f64.sqrt()).abs() < 1e-12);
        let mut c = a.clone();
        c[3] = None;
        let (r, _) = pearson(&a, &c).unwrap();
        assert!((r - 1.0).abs() < 1e-12);
    }

    /// Fields over `grid` with these species, the mixture's own fields left empty.
    fn fields_of(
        grid: crate::observe::Grid,
        species: Vec<crate::observe::SpeciesFields>,
    ) -> Fields {
        Fields::of_species(grid, species)
    }

    /// Two species of uniform density in the lower and upper halves of a 1 x 4 grid of unit
    /// cells: mean heights 1 and 3, so (z1 - z2) / L_z = -2 / 4, exactly.
    #[test]
    fn species_height_of_stacked_layers() {
        let grid: crate::observe::Grid = serde_json::from_value(serde_json::json!({
            "nx": 1, "nz": 4, "z_lo": 0.0, "dx": 1.0, "dz": 1.0
        }))
        .unwrap();
        let species = |n: [f64; 4]| crate::observe::SpeciesFields {
            disk_samples: vec![1; 4],
            number_density: n.to_vec(),
            packing_fraction: vec![0.0; 4],
            velocity: vec![None; 4],
            temperature: vec![None; 4],
            number_density_err: vec![Some(0.0); 4],
            velocity_err: vec![None; 4],
            temperature_err: vec![None; 4],
        };
        let fields = fields_of(
            grid,
            vec![species([1.0, 1.0, 0.0, 0.0]), species([0.0, 0.0, 1.0, 1.0])],
        );
        let j = JobEvidence {
            fields: Some(fields),
            lz: 4.0,
            ..JobEvidence::default()
        };
        assert_eq!(species_height(&j), Some((-0.5, 0.0)));
    }

    use crate::observe::Fields;

    /// A 3 x 4 grid of unit cells: density and temperature both fall with height (row means 4,
    /// 3, 2, 1 and 8, 6, 4, 2), and across each of the two lowest rows the denser cells are the
    /// colder (deviations +1, 0, -1 against -1, 0, +1); the upper rows are uniform. Over the
    /// box the fields correlate positively; their horizontal deviations below z = 2 are exactly
    /// anti-correlated, and the rows above it are left out.
    #[test]
    fn horizontal_deviations_leave_the_stratification_out() {
        let grid: crate::observe::Grid = serde_json::from_value(serde_json::json!({
            "nx": 3, "nz": 4, "z_lo": 0.0, "dx": 1.0, "dz": 1.0
        }))
        .unwrap();
        let (mut n, mut t) = (Vec::new(), Vec::new());
        for (row, (mn, mt)) in [(4.0, 8.0), (3.0, 6.0), (2.0, 4.0), (1.0, 2.0)]
            .into_iter()
            .enumerate()
        {
            for d in [1.0, 0.0, -1.0] {
                let lateral = if row < 2 { d } else { 0.0 };
                n.push(mn + lateral);
                t.push(Some(mt - lateral));
            }
        }
        let species = crate::observe::SpeciesFields {
            disk_samples: vec![1; 12],
            number_density: n,
            packing_fraction: vec![0.0; 12],
            velocity: vec![None; 12],
            temperature: t,
            number_density_err: vec![Some(0.0); 12],
            velocity_err: vec![None; 12],
            temperature_err: vec![None; 12],
        };
        let job = JobEvidence {
            fields: Some(fields_of(grid, vec![species])),
            ..JobEvidence::default()
        };
        let fields = [FieldName::Density, FieldName::Temperature];
        let neg = Expect::Sign(Sign::Negative);
        let whole = correlation(&[&job], fields, None, &neg);
        assert!(whole.value.unwrap() > 0.7, "{whole:?}");
        let lateral = correlation(&[&job], fields, Some(2.0), &neg);
        assert!((lateral.value.unwrap() + 1.0).abs() < 1e-12, "{lateral:?}");
        // Six cells in two rows: the Pearson error 1 / sqrt(6 - 3).
        let (a, b) = (
            field(&job, fields[0]).unwrap(),
            field(&job, fields[1]).unwrap(),
        );
        let (da, _) = row_deviations(&job, &a, &b, 2.0).unwrap();
        assert_eq!(da.iter().filter(|x| x.is_some()).count(), 6);
    }

    #[test]
    fn a_value_is_decided_at_two_standard_errors() {
        let neg = Expect::Sign(Sign::Negative);
        assert_eq!(
            value(Some((-0.5, 0.2)), 3, &neg, "x").verdict,
            Verdict::Agrees
        );
        assert_eq!(
            value(Some((-0.3, 0.2)), 3, &neg, "x").verdict,
            Verdict::Undecided
        );
        assert_eq!(
            value(Some((0.5, 0.2)), 3, &neg, "x").verdict,
            Verdict::Disagrees
        );
        let w = Expect::Within([-0.1, 0.1]);
        assert_eq!(
            value(Some((0.0, 0.04)), 3, &w, "x").verdict,
            Verdict::Agrees
        );
        assert_eq!(
            value(Some((0.05, 0.04)), 3, &w, "x").verdict,
            Verdict::Undecided
        );
        assert_eq!(
            value(Some((0.3, 0.04)), 3, &w, "x").verdict,
            Verdict::Disagrees
        );
    }

    /// The mean's error is the larger of the propagated errors and the scatter: three equal
    /// values with error 0.3 give 0.3 / sqrt(3); values 0, 1, 2 without errors give
    /// sd / sqrt(3) = 1 / sqrt(3).
    #[test]
    fn the_mean_error_takes_the_larger_of_propagation_and_scatter() {
        let (m, e) = mean_with_error(&[(1.0, 0.3), (1.0, 0.3), (1.0, 0.3)]).unwrap();
        assert_eq!(m, 1.0);
        assert!((e - 0.3 / 3f64.sqrt()).abs() < 1e-15);
        let (m, e) = mean_with_error(&[(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)]).unwrap();
        assert_eq!(m, 1.0);
        assert!((e - 1.0 / 3f64.sqrt()).abs() < 1e-15);
    }

    use Class::{Convecting as C, Still as S};

    #[test]
    fn the_window_of_convection_along_an_axis() {
        let v = [
            (1.0, Some(S)),
            (5.0, Some(C)),
            (21.0, Some(C)),
            (50.0, Some(S)),
        ];
        assert_eq!(
            window(&v, C),
            Some(([Some(5.0), Some(21.0)], [Some(1.0), Some(50.0)]))
        );
        let at = |p: f64| window_outcome(&v, C, &Expect::Contains(p), 3).verdict;
        assert_eq!(at(10.0), Verdict::Agrees);
        assert_eq!(at(30.0), Verdict::Undecided);
        assert_eq!(at(60.0), Verdict::Disagrees);
        assert_eq!(at(1.0), Verdict::Disagrees);
        let still = [(1.0, Some(S)), (5.0, Some(S))];
        assert_eq!(
            window_outcome(&still, C, &Expect::Contains(3.0), 3).verdict,
            Verdict::Disagrees
        );
        let w = |a: f64, b: f64| window_outcome(&v, C, &Expect::Within([a, b]), 3).verdict;
        assert_eq!(w(0.5, 60.0), Verdict::Agrees);
        assert_eq!(w(3.0, 60.0), Verdict::Undecided);
        assert_eq!(w(6.0, 60.0), Verdict::Disagrees);
        // One seed per value: the class does not rest on enough seeds.
        assert_eq!(
            window_outcome(&v, C, &Expect::Contains(10.0), 1).verdict,
            Verdict::Undecided
        );
    }

    #[test]
    fn the_onset_bracket_along_a_grid_axis() {
        let v = [
            (1.0, Some(S)),
            (5.0, None),
            (10.0, Some(C)),
            (20.0, Some(C)),
        ];
        assert_eq!(onset_bracket(&v), Some([Some(1.0), Some(10.0)]));
        assert_eq!(onset_bracket(&[(1.0, Some(C))]), Some([None, Some(1.0)]));
        assert_eq!(
            onset_bracket(&[(1.0, Some(S)), (2.0, Some(S))]),
            Some([Some(2.0), None])
        );
        assert_eq!(onset_bracket(&[(1.0, None)]), None);
    }

    #[test]
    fn trends_of_intervals() {
        let i = |a: f64, b: f64| [Some(a), Some(b)];
        let rising = [i(1.0, 2.0), i(2.0, 3.0), i(5.0, 6.0)];
        let peak = [i(1.0, 2.0), i(5.0, 6.0), i(2.0, 3.0)];
        let overlapping = [i(1.0, 4.0), i(2.0, 5.0), i(3.0, 6.0)];
        assert_eq!(changes(&rising, 0.01), Verdict::Agrees);
        assert_eq!(changes(&overlapping, 0.01), Verdict::Undecided);
        let flat = [[Some(0.500), Some(0.505)], [Some(0.502), Some(0.508)]];
        assert_eq!(changes(&flat, 0.01), Verdict::Disagrees);
        assert_eq!(changes(&flat, 0.005), Verdict::Undecided);
        assert_eq!(
            changes(&[[None, Some(0.5)], [Some(0.49), Some(0.5)]], 0.1),
            Verdict::Undecided
        );
        assert_eq!(trend(&rising, Trend::Increasing), Verdict::Agrees);
        assert_eq!(trend(&rising, Trend::NonMonotone), Verdict::Disagrees);
        assert_eq!(trend(&rising, Trend::Decreasing), Verdict::Disagrees);
        assert_eq!(trend(&peak, Trend::NonMonotone), Verdict::Agrees);
        assert_eq!(trend(&peak, Trend::Increasing), Verdict::Disagrees);
        assert_eq!(trend(&overlapping, Trend::Increasing), Verdict::Undecided);
        assert_eq!(trend(&overlapping, Trend::NonMonotone), Verdict::Undecided);
        // An open end: the onset above the grid lies above every closed interval below it.
        let open = [i(1.0, 2.0), [Some(100.0), None], i(3.0, 4.0)];
        assert_eq!(trend(&open, Trend::NonMonotone), Verdict::Agrees);
    }

    /// An unknown point (a boundary with a bracket only, [None, None]) leaves standing only a
    /// verdict that no value of it could overturn: a peak elsewhere, a fall, two disjoint
    /// intervals.
    #[test]
    fn an_unknown_point_leaves_only_the_verdicts_it_cannot_overturn() {
        let i = |a: f64, b: f64| [Some(a), Some(b)];
        let unknown = [None, None];
        let peak = [unknown, i(1.0, 2.0), i(5.0, 6.0), i(2.0, 3.0)];
        assert_eq!(trend(&peak, Trend::NonMonotone), Verdict::Agrees);
        assert_eq!(trend(&peak, Trend::Increasing), Verdict::Disagrees);
        let rising = [unknown, i(1.0, 2.0), i(2.0, 3.0), i(5.0, 6.0)];
        assert_eq!(trend(&rising, Trend::Increasing), Verdict::Undecided);
        assert_eq!(trend(&rising, Trend::NonMonotone), Verdict::Undecided);
        assert_eq!(trend(&rising, Trend::Decreasing), Verdict::Disagrees);
        assert_eq!(changes(&rising, 0.01), Verdict::Agrees);
        let flat = [
            unknown,
            [Some(0.500), Some(0.505)],
            [Some(0.502), Some(0.508)],
        ];
        assert_eq!(changes(&flat, 0.01), Verdict::Undecided);
    }

    #[test]
    fn a_bracket_alone_leaves_a_boundary_undecided() {
        let b = BoundaryInterval::Bracket([10.0, 12.0]);
        let o = boundary(&b, &Expect::Within([5.0, 20.0]));
        assert_eq!(o.verdict, Verdict::Undecided);
        assert_eq!(o.note.as_deref(), Some("bracket only"));
        let e = BoundaryInterval::Ensemble {
            estimate: 11.0,
            ci: [10.0, 12.0],
            runs: 6,
        };
        assert_eq!(
            boundary(&e, &Expect::Within([5.0, 20.0])).verdict,
            Verdict::Agrees
        );
        assert_eq!(
            boundary(&e, &Expect::Within([13.0, 20.0])).verdict,
            Verdict::Disagrees
        );
        assert_eq!(
            boundary(&e, &Expect::Contains(11.5)).verdict,
            Verdict::Agrees
        );
    }

    /// The later state (sub-windows from t = 10 on): Phi_j = 1, -1, 1, -1, 1, -1, a mean of 0 and
    /// a standard deviation of sqrt(6 / 5); the early ones (6 and -9, ending by t = 10) depart
    /// from it by 6 and 9.
    #[test]
    fn a_transient_is_measured_against_the_later_states_scatter() {
        let w = |t: f64, phi: f64| SubWindow {
            t_start: t - 5.0,
            t_end: t,
            samples: 10,
            phi,
        };
        let mut subwindows = vec![w(5.0, 6.0), w(10.0, -9.0)];
        for (i, phi) in [1.0, -1.0, 1.0, -1.0, 1.0, -1.0].into_iter().enumerate() {
            subwindows.push(w(15.0 + 5.0 * i as f64, phi));
        }
        let j = JobEvidence {
            // The whole window's error plays no part.
            phi_err: Some(100.0),
            subwindows,
            ..JobEvidence::default()
        };
        let sd = (6.0f64 / 5.0).sqrt();
        assert!((transient_z(&j, 0.0, 10.0).unwrap() - 9.0 / sd).abs() < 1e-12);
        // From t = 5 on, only the second early sub-window counts; from 6 on, none does.
        assert!((transient_z(&j, 5.0, 10.0).unwrap() - 9.0 / sd).abs() < 1e-12);
        assert_eq!(transient_z(&j, 6.0, 10.0), None);
        // Too few later sub-windows (three start at or after t = 25): no yardstick.
        assert_eq!(transient_z(&j, 0.0, 25.0), None);
        let flat = JobEvidence {
            subwindows: (1..=8).map(|i| w(5.0 * i as f64, 2.0)).collect(),
            ..JobEvidence::default()
        };
        assert_eq!(transient_z(&flat, 0.0, 5.0), None);
        let _ = job(1, 0.0, 1.0, 0);
    }
}
