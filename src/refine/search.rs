//! The search for one boundary as a pure function of its probes: from the classified probes
//! (and the unfinished ones) to the current bracket, its status, and the next probes to run.
//! The same probes always give the same answer, which is what makes a refinement resumable from
//! the database alone.
//!
//! A point's class comes from its seeds, each a sequence of segments (segment 0 a run of its
//! own; segment k + 1 continues segment k's final state for another `t_end`). A seed is decided
//! by its latest segment; an undecided one is continued while `max_segments` allows (and the
//! parameter can be chained). A point runs its first `votes` seeds together and is decided when
//! `votes / 2 + 1` decided seeds agree; without such a majority its further seeds are tried one
//! at a time, and with none left it stays undecided for good (it lies in the noise of the
//! boundary). With `votes = 1` that is: the next seed only after an undecided one, the first
//! decided seed decides. Nothing is forced into a class.
//!
//! A boundary first runs its two bracket ends. Their classes must differ; then each round adds
//! `k` probes and waits for every probe of the round before the next. Where they go depends on
//! the goal:
//! - `Goal::Bracket(tolerance)` (bisection): `k` points equally spaced (in log when `log`)
//!   inside the tightest bracket of decided points; the bracket is narrow enough when
//!   `hi - lo <= tolerance * (hi + lo) / 2` (relative) or `hi - lo <= tolerance` (absolute).
//!   It is then `located`, unless the decided realisations show (at 95 %) a transition band
//!   wider than the bracket (`ensemble::narrowest_band`): one realisation's bracket inside the
//!   band is `within-band`, not a location. A band the penalty set never shows that.
//! - `Goal::Interval(ci)` (placement by information, `placement`): every (value, seed) is one
//!   realisation, each seed used once in all (no seed at two values); `k` new ones go where they shrink the threshold's posterior most, until the
//!   ensemble fit's 95 % interval is narrower than `ci` (relative to the estimate, or absolute).
//!   For a chain edge (`ProbeStart::FromLo`, `FromHi`) a realisation is one seed's own end state
//!   carried to one value: each seed runs the end, an end decided in the end's class starts one
//!   chain step, and the ends of new seeds run beside each round's steps.
//!
//! Either way the ensemble fit (`ensemble`) of every decided realisation is reported beside the
//! bracket (a chain edge's: of its chain steps alone); undecided realisations are counted, never
//! classed.

use super::ensemble::{self, Fit, Scale, Trial};
use super::placement::{self, SeedUse};
use crate::observe::{Class, Verdict};

/// How one boundary is searched.
#[derive(Clone, Debug, PartialEq)]
pub struct Search {
    /// The bracket ends as given.
    pub lo: f64,
    pub hi: f64,
    pub log: bool,
    /// When the search stops, and where its probes go.
    pub goal: Goal,
    /// The goal's width is absolute (chi) rather than relative.
    pub absolute: bool,
    /// The seeds a point may use, in order.
    pub seeds: Vec<u64>,
    /// Seeds run together at every point; `votes / 2 + 1` of them must agree (1: the first
    /// decided seed decides).
    pub votes: usize,
    /// Segments a seed may run (1: no continuation).
    pub max_segments: usize,
    /// Most jobs for this boundary, its ends included.
    pub max_jobs: usize,
    /// Where interior probes start.
    pub start: ProbeStart,
}

/// What a search aims at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Goal {
    /// A bracket of decided points, by bisection, to this width.
    Bracket(f64),
    /// The ensemble threshold's 95 % interval to this width, by placement by information.
    Interval(f64),
}

/// Where the interior probes of a boundary start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProbeStart {
    /// A fresh run at the probe's value (the onset).
    Fresh,
    /// A chain step from the lower end's final state (two-rolls, R increasing from lo).
    FromLo,
    /// A chain step from the upper end's final state.
    FromHi,
}

/// How a probe's job stands.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Pending, running or interrupted.
    Unfinished,
    Failed(String),
    Done(Verdict),
}

/// One job of a boundary: the point's value, its seed and its segment.
#[derive(Clone, Debug, PartialEq)]
pub struct Probe {
    pub value: f64,
    pub seed: u64,
    pub segment: usize,
    /// An end of the bracket (else an interior probe).
    pub end: bool,
    pub outcome: Outcome,
}

/// A job to plan.
#[derive(Clone, Debug, PartialEq)]
pub struct Need {
    pub value: f64,
    pub seed: u64,
    pub segment: usize,
    pub end: bool,
    /// For a chain from an end: the end's value and how many of its segments come first.
    pub from: Option<(f64, usize)>,
}

impl Need {
    /// A bracket end's job: a fresh run (segment 0) or a continuation of its own segments.
    fn at_end(value: f64, seed: u64, segment: usize) -> Need {
        Need {
            value,
            seed,
            segment,
            end: true,
            from: None,
        }
    }

    /// An interior probe's job, chained from an end's final state when `from` is given.
    fn interior(value: f64, seed: u64, segment: usize, from: Option<(f64, usize)>) -> Need {
        Need {
            value,
            seed,
            segment,
            end: false,
            from,
        }
    }
}

/// Where a boundary's search stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// The goal is reached: the ensemble interval (`Goal::Interval`), or a bracket no narrower
    /// than the measured transition band (`Goal::Bracket`).
    Located,
    /// The bracket reached its tolerance inside the transition band: it is one realisation's
    /// crossing, narrower than the spread between realisations (read the ensemble estimate).
    WithinBand,
    /// The two ends fall in the same class.
    Unbracketed,
    Running,
    /// `max_jobs`, or the seeds and `t_max` of an undecided point, are used up.
    Budget,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Located => "located",
            Status::WithinBand => "within-band",
            Status::Unbracketed => "unbracketed",
            Status::Running => "running",
            Status::Budget => "budget",
        }
    }

    /// The status called `name` (as the `boundaries` table stores it).
    pub fn from_name(name: &str) -> Option<Status> {
        [
            Status::Located,
            Status::WithinBand,
            Status::Unbracketed,
            Status::Running,
            Status::Budget,
        ]
        .into_iter()
        .find(|s| s.name() == name)
    }
}

/// The search's answer for the probes it was given.
#[derive(Clone, Debug, PartialEq)]
pub struct Assessment {
    pub status: Status,
    pub lo: f64,
    pub hi: f64,
    pub lo_class: Option<Class>,
    pub hi_class: Option<Class>,
    /// Why the status (undecided points, exhausted budgets, inconsistent classes).
    pub note: String,
    /// The next jobs (empty unless `Running` and no job is unfinished).
    pub next: Vec<Need>,
    /// Some job of this boundary is unfinished.
    pub waiting: bool,
    /// The ensemble fit of the decided realisations (None before both classes are seen).
    pub fit: Option<Fit>,
    /// Realisations whose latest segment is undecided (never classed, not in the fit).
    pub undecided: usize,
    /// The fit with the undecided counted in each class, once the search has stopped (None
    /// while it runs, and without undecided).
    pub sensitivity: Option<ensemble::Sensitivity>,
}

/// How one point stands.
#[derive(Clone, Debug, PartialEq)]
enum Point {
    Decided {
        class: Class,
        seed: u64,
        segments: usize,
    },
    /// The jobs it needs next: (seed, segment) each.
    Need(Vec<(u64, usize)>),
    Exhausted(String),
}

/// A point from its probes (all at one value). Its seeds are tried in the order of `seeds`, the
/// first `votes` of them together, each continued while `max_segments` allows; it is decided
/// when `votes / 2 + 1` decided seeds agree. Seeds beyond the first `votes` are tried one at a
/// time, only once the earlier ones are finished without such a majority; with no seed left
/// and no majority, it is exhausted. With `votes = 1` a seed is tried only when every earlier
/// one ended undecided, and the first decided seed decides.
fn point(probes: &[&Probe], seeds: &[u64], max_segments: usize, votes: usize) -> Point {
    let needed = votes / 2 + 1;
    let mut decided: Vec<(Class, u64, usize)> = Vec::new();
    let mut why = Vec::new();
    let mut next: Vec<(u64, usize)> = Vec::new();
    let majority = |decided: &[(Class, u64, usize)]| {
        decided
            .iter()
            .find(|d| decided.iter().filter(|e| e.0 == d.0).count() >= needed)
            .copied()
    };
    for (i, &seed) in seeds.iter().enumerate() {
        if majority(&decided).is_some() || (i >= votes && !next.is_empty()) {
            break;
        }
        let mut runs: Vec<&&Probe> = probes.iter().filter(|p| p.seed == seed).collect();
        runs.sort_by_key(|p| p.segment);
        match runs.last().map(|p| (p.segment, &p.outcome)) {
            None => next.push((seed, 0)),
            // Unfinished jobs are caught before this (the whole boundary waits).
            Some((_, Outcome::Unfinished)) => return Point::Exhausted("unfinished".into()),
            Some((_, Outcome::Failed(e))) => why.push(format!("seed {seed}: the job failed: {e}")),
            Some((segment, Outcome::Done(Verdict::Class(c)))) => {
                decided.push((*c, seed, segment + 1))
            }
            Some((segment, Outcome::Done(Verdict::Undecided(w)))) => {
                if segment + 1 < max_segments {
                    next.push((seed, segment + 1));
                } else {
                    why.push(format!(
                        "seed {seed}: undecided after {} segment(s): {w}",
                        segment + 1
                    ));
                }
            }
        }
    }
    if let Some((class, seed, segments)) = majority(&decided) {
        return Point::Decided {
            class,
            seed,
            segments,
        };
    }
    if !next.is_empty() {
        return Point::Need(next);
    }
    let classes: Vec<String> = decided
        .iter()
        .map(|(c, seed, _)| format!("seed {seed} {}", c.name()))
        .collect();
    if !classes.is_empty() && (votes > 1 || decided.iter().any(|d| d.0 != decided[0].0)) {
        why.insert(
            0,
            format!("no {needed} of the seeds agree: {}", classes.join(", ")),
        );
    }
    Point::Exhausted(why.join("; "))
}

fn split(lo: f64, hi: f64, log: bool, k: usize) -> Vec<f64> {
    (1..=k)
        .map(|i| {
            let f = i as f64 / (k + 1) as f64;
            if log {
                (lo.ln() + f * (hi.ln() - lo.ln())).exp()
            } else {
                lo + f * (hi - lo)
            }
        })
        .collect()
}

/// Whether the bracket [lo, hi] is narrow enough.
pub fn is_located(lo: f64, hi: f64, tolerance: f64, absolute: bool) -> bool {
    let w = (hi - lo).abs();
    if absolute {
        w <= tolerance
    } else {
        w <= tolerance * 0.5 * (hi + lo).abs()
    }
}

/// The fewest jobs a boundary can be located with (its two ends and `k` points per round, each
/// with `votes` seeds, in the luckiest case: every round keeps the sub-interval closest to
/// being located).
/// With `Goal::Interval` no such bound exists short of the data: the two ends and one round.
pub fn fewest_jobs(s: &Search, k: usize) -> usize {
    let (mut lo, mut hi) = (s.lo.min(s.hi), s.lo.max(s.hi));
    let mut jobs = 2 * s.votes;
    let tolerance = match s.goal {
        Goal::Bracket(t) => t,
        Goal::Interval(_) => return jobs + k,
    };
    for _ in 0..200 {
        if is_located(lo, hi, tolerance, s.absolute) {
            return jobs;
        }
        let mut cuts = vec![lo];
        cuts.extend(split(lo, hi, s.log, k));
        cuts.push(hi);
        let best = cuts
            .windows(2)
            .map(|w| (w[0], w[1]))
            .min_by(|a, b| ratio(*a, tolerance, s).total_cmp(&ratio(*b, tolerance, s)))
            .expect("at least one sub-interval");
        (lo, hi) = best;
        jobs += k * s.votes;
    }
    usize::MAX
}

fn ratio((lo, hi): (f64, f64), tolerance: f64, s: &Search) -> f64 {
    let allowed = if s.absolute {
        tolerance
    } else {
        tolerance * 0.5 * (hi + lo).abs()
    };
    (hi - lo).abs() / allowed
}

/// Interior points a fresh search scans when both ends fall in one class.
pub const SCAN_POINTS: usize = 5;
/// Seeds run at each scanned point; the majority decides it.
pub const SCAN_SEEDS: usize = 3;

/// Where a boundary stands given all its probes so far; `jobs` is the number of jobs it holds
/// and `k` the number of interior probes a round may add.
///
/// When both ends of a fresh search fall in one class, an island of the other class may lie
/// between them (two counter-rotating rolls at intermediate R, say): before it reports
/// `unbracketed`, the search scans `SCAN_POINTS` interior values with `SCAN_SEEDS` seeds each.
/// Where some scanned value's majority is the other class, the boundary is that island's lower
/// edge, searched as usual between the lower end and the lowest such value.
pub fn assess(s: &Search, probes: &[Probe], jobs: usize, k: usize) -> Assessment {
    let a = assess_bracket(s, probes, jobs, k);
    if a.status == Status::Unbracketed && s.start == ProbeStart::Fresh && !a.waiting {
        return scan_for_island(s, probes, jobs, k, a);
    }
    a
}

/// The interior scan of a fresh search whose ends share a class (`assess`).
fn scan_for_island(
    s: &Search,
    probes: &[Probe],
    jobs: usize,
    k: usize,
    mut a: Assessment,
) -> Assessment {
    let Some(end_class) = a.lo_class else {
        return a;
    };
    let seeds = &s.seeds[..SCAN_SEEDS.min(s.seeds.len())];
    let (lo, hi) = (s.lo.min(s.hi), s.lo.max(s.hi));
    let mut next = Vec::new();
    let mut island = None;
    let mut undecided = Vec::new();
    for v in split(lo, hi, s.log, SCAN_POINTS) {
        match point(&at(probes, v, false), seeds, s.max_segments, seeds.len()) {
            Point::Decided { class, .. } if class != end_class => {
                island = island.or(Some((v, class)));
            }
            Point::Decided { .. } => {}
            Point::Need(jobs) => next.extend(
                jobs.iter()
                    .map(|&(seed, segment)| Need::interior(v, seed, segment, None)),
            ),
            Point::Exhausted(why) => undecided.push(format!("{v:.4}: {why}")),
        }
    }
    let scan = format!(
        "both ends are {}; {SCAN_POINTS} interior points scanned with {} seed(s) each",
        end_class.name(),
        seeds.len()
    );
    if !next.is_empty() {
        next.truncate(s.max_jobs.saturating_sub(jobs));
        if next.is_empty() {
            a.status = Status::Budget;
            a.note = format!("{scan}: max_jobs = {} reached", s.max_jobs);
        } else {
            a.status = Status::Running;
            a.note = scan;
            a.next = next;
        }
        return a;
    }
    let Some((edge, class)) = island else {
        a.note = if undecided.is_empty() {
            format!("{scan}, all {}: widen the bracket", end_class.name())
        } else {
            format!(
                "{scan}: no other class among the decided ones; undecided {}",
                undecided.join("; ")
            )
        };
        return a;
    };
    // The island's lower edge: a bracket from the lower end to the lowest value of the other
    // class, whose scanned seeds stand as its upper end.
    let inner = Search {
        lo,
        hi: edge,
        votes: seeds.len(),
        ..s.clone()
    };
    let sub: Vec<Probe> = probes
        .iter()
        .filter(|p| p.value <= edge)
        .map(|p| Probe {
            end: p.end || p.value == edge,
            ..p.clone()
        })
        .collect();
    let mut b = assess_bracket(&inner, &sub, jobs, k);
    b.note = format!(
        "{scan}: an island of {} from {edge:.4}, whose lower edge this is{}",
        class.name(),
        if b.note.is_empty() {
            String::new()
        } else {
            format!("; {}", b.note)
        }
    );
    b
}

/// `assess` without the interior scan.
fn assess_bracket(s: &Search, probes: &[Probe], jobs: usize, k: usize) -> Assessment {
    let mut a = Assessment {
        status: Status::Running,
        lo: s.lo,
        hi: s.hi,
        lo_class: None,
        hi_class: None,
        note: String::new(),
        next: Vec::new(),
        waiting: probes.iter().any(|p| p.outcome == Outcome::Unfinished),
        fit: None,
        undecided: 0,
        sensitivity: None,
    };
    let ends = assess_ends(s, probes, &mut a);
    // The fit from every decided realisation, once the ends give the two classes (also while a
    // round runs, so that the boundary's row keeps its estimate).
    let (trials, undecided) = match (a.lo_class, a.hi_class) {
        (Some(c_lo), Some(c_hi)) if c_lo != c_hi => {
            realisations(probes, c_hi, s.start == ProbeStart::Fresh)
        }
        _ => (Vec::new(), Vec::new()),
    };
    a.fit = ensemble::fit(&trials, &s.scale()).ok();
    a.undecided = undecided.len();
    let Some((lo_end, hi_end)) = ends else {
        return a;
    };
    // Interior points: their seeds, and where their chains start.
    let (seeds, from) = match s.start {
        ProbeStart::Fresh => (s.seeds.clone(), None),
        ProbeStart::FromLo => (vec![lo_end.seed], Some((s.lo, lo_end.segments))),
        ProbeStart::FromHi => (vec![hi_end.seed], Some((s.hi, hi_end.segments))),
    };
    let classes = (lo_end.class, hi_end.class);
    let budget_left = s.max_jobs.saturating_sub(jobs);
    // For a chain edge, the end whose states start the realisations, and their class.
    let chain_start = match s.start {
        ProbeStart::Fresh => None,
        ProbeStart::FromLo => Some((s.lo, lo_end.class)),
        ProbeStart::FromHi => Some((s.hi, hi_end.class)),
    };
    match s.goal {
        Goal::Bracket(tolerance) => bisect(
            s,
            probes,
            &trials,
            &seeds,
            from,
            classes,
            tolerance,
            budget_left,
            k,
            &mut a,
        ),
        Goal::Interval(ci) => place(s, probes, &trials, chain_start, ci, budget_left, k, &mut a),
    }
    // Once the search stops (the sensitivity costs two more fits, and only the report reads it).
    if a.status != Status::Running && a.fit.is_some() {
        a.sensitivity = ensemble::sensitivity(&trials, &undecided, &s.scale());
    }
    a
}

/// A decided bracket end: its class, the seed that decided it and that seed's segments.
#[derive(Clone, Copy, Debug)]
struct End {
    class: Class,
    seed: u64,
    segments: usize,
}

/// The two ends: their classes into `a`, the jobs they still need into `a.next`, and the
/// status when the search cannot go on (waiting, an end undecided for good, one class at both
/// ends). Returns the ends when both are decided, in different classes, and nothing waits.
fn assess_ends(s: &Search, probes: &[Probe], a: &mut Assessment) -> Option<(End, End)> {
    let ends = [s.lo, s.hi].map(|v| point(&at(probes, v, true), &s.seeds, s.max_segments, s.votes));
    let decided = ends.clone().map(|e| match e {
        Point::Decided {
            class,
            seed,
            segments,
        } => Some(End {
            class,
            seed,
            segments,
        }),
        _ => None,
    });
    a.lo_class = decided[0].map(|e| e.class);
    a.hi_class = decided[1].map(|e| e.class);
    if a.waiting {
        return None;
    }
    let mut exhausted = Vec::new();
    for (e, v) in ends.iter().zip([s.lo, s.hi]) {
        match e {
            Point::Need(jobs) => a.next.extend(
                jobs.iter()
                    .map(|&(seed, segment)| Need::at_end(v, seed, segment)),
            ),
            Point::Exhausted(why) => exhausted.push(format!("end {v}: {why}")),
            Point::Decided { .. } => {}
        }
    }
    let [Some(lo_end), Some(hi_end)] = decided else {
        if !exhausted.is_empty() {
            a.status = Status::Budget;
            a.note = exhausted.join("; ");
            a.next.clear();
        }
        return None;
    };
    if lo_end.class == hi_end.class {
        a.status = Status::Unbracketed;
        a.note = format!("both ends are {}: widen the bracket", lo_end.class.name());
        return None;
    }
    Some((lo_end, hi_end))
}

/// The probes at value `v` among the ends (`end`) or the interior probes.
fn at(probes: &[Probe], v: f64, end: bool) -> Vec<&Probe> {
    probes
        .iter()
        .filter(|p| p.value == v && p.end == end)
        .collect()
}

/// Every realisation (value, seed) by its latest finished segment: the decided ones as trials
/// (`upper`: of class `upper`), and the values of the undecided ones. A failed job is neither.
/// Without `with_ends` only the interior probes count: a chain edge's realisations are its chain
/// steps (its ends are fresh runs, another protocol).
fn realisations(probes: &[Probe], upper: Class, with_ends: bool) -> (Vec<Trial>, Vec<f64>) {
    let mut latest: Vec<&Probe> = Vec::new();
    for p in probes.iter().filter(|p| with_ends || !p.end) {
        match latest
            .iter_mut()
            .find(|q| q.value == p.value && q.seed == p.seed && q.end == p.end)
        {
            Some(q) if q.segment < p.segment => *q = p,
            Some(_) => {}
            None => latest.push(p),
        }
    }
    let mut trials = Vec::new();
    let mut undecided = Vec::new();
    for p in latest {
        match &p.outcome {
            Outcome::Done(Verdict::Class(c)) => trials.push(Trial {
                x: p.value,
                upper: *c == upper,
            }),
            Outcome::Done(Verdict::Undecided(_)) => undecided.push(p.value),
            Outcome::Failed(_) | Outcome::Unfinished => {}
        }
    }
    (trials, undecided)
}

impl Search {
    /// The bracket as the ensemble fit and the placement see it.
    pub fn scale(&self) -> Scale {
        Scale {
            lo: self.lo,
            hi: self.hi,
            log: self.log,
        }
    }
}

/// The tightest bracket of decided interior points, with the lower-class points found above it.
fn tightest_bracket(
    s: &Search,
    points: &[(f64, Point)],
    (c_lo, c_hi): (Class, Class),
) -> (f64, f64, Vec<String>) {
    // The lowest point of the upper class, the highest of the lower class below it.
    let (mut lo, mut hi) = (s.lo, s.hi);
    for (v, p) in points {
        if matches!(p, Point::Decided { class, .. } if *class == c_hi) && *v < hi {
            hi = *v;
        }
    }
    for (v, p) in points {
        if matches!(p, Point::Decided { class, .. } if *class == c_lo) && *v > lo && *v < hi {
            lo = *v;
        }
    }
    let mut notes = Vec::new();
    let mixed: Vec<String> = points
        .iter()
        .filter(|(v, p)| matches!(p, Point::Decided { class, .. } if *class == c_lo) && *v > hi)
        .map(|(v, _)| format!("{v:.4}"))
        .collect();
    if !mixed.is_empty() {
        notes.push(format!(
            "{} above the bracket at {}",
            c_lo.name(),
            mixed.join(", ")
        ));
    }
    (lo, hi, notes)
}

/// `Goal::Bracket`: the next round of bisection (or the undecided points it must finish first),
/// or the status it ends with.
#[allow(clippy::too_many_arguments)]
fn bisect(
    s: &Search,
    probes: &[Probe],
    trials: &[Trial],
    seeds: &[u64],
    from: Option<(f64, usize)>,
    classes: (Class, Class),
    tolerance: f64,
    budget_left: usize,
    k: usize,
    a: &mut Assessment,
) {
    let mut values: Vec<f64> = probes.iter().filter(|p| !p.end).map(|p| p.value).collect();
    values.sort_by(f64::total_cmp);
    values.dedup();
    let points: Vec<(f64, Point)> = values
        .iter()
        .map(|&v| {
            (
                v,
                point(&at(probes, v, false), seeds, s.max_segments, s.votes),
            )
        })
        .collect();
    let (lo, hi, mut notes) = tightest_bracket(s, &points, classes);
    (a.lo, a.hi) = (lo, hi);
    let mut exhausted = Vec::new();
    for (v, p) in &points {
        if *v <= lo || *v >= hi {
            continue;
        }
        match p {
            Point::Need(jobs) => a.next.extend(
                jobs.iter()
                    .map(|&(seed, segment)| Need::interior(*v, seed, segment, from)),
            ),
            Point::Exhausted(why) => exhausted.push(format!("{v:.4}: {why}")),
            Point::Decided { .. } => {}
        }
    }
    let (status, next) = if !a.next.is_empty() {
        a.next.truncate(budget_left);
        if a.next.is_empty() {
            notes.push(format!("max_jobs = {} reached", s.max_jobs));
            (Status::Budget, Vec::new())
        } else {
            (Status::Running, std::mem::take(&mut a.next))
        }
    } else if !exhausted.is_empty() {
        notes.push(format!(
            "undecided inside the bracket: {}",
            exhausted.join("; ")
        ));
        (Status::Budget, Vec::new())
    } else if is_located(lo, hi, tolerance, s.absolute) {
        (
            bracket_status(lo, hi, a.fit.as_ref(), trials, &s.scale(), &mut notes),
            Vec::new(),
        )
    } else {
        // Each new point runs its first `votes` seeds at once.
        let first = &seeds[..s.votes.clamp(1, seeds.len())];
        if budget_left < first.len() {
            notes.push(format!("max_jobs = {} reached", s.max_jobs));
            (Status::Budget, Vec::new())
        } else {
            let points = k.min(budget_left / first.len());
            let next = split(lo, hi, s.log, points)
                .into_iter()
                .flat_map(|v| {
                    first
                        .iter()
                        .map(move |&seed| Need::interior(v, seed, 0, from))
                })
                .collect();
            (Status::Running, next)
        }
    };
    a.status = status;
    a.next = next;
    a.note = notes.join("; ");
}

/// A bracket at its tolerance: `located`, or `within-band` when the decided realisations show,
/// at 95 %, a transition band wider than it (`ensemble::narrowest_band`: the classes overlap
/// and the likelihood bounds the slope). A band the penalty set (separated classes, or too
/// little mixing to bound the slope) never makes a bracket `within-band`.
fn bracket_status(
    lo: f64,
    hi: f64,
    fit: Option<&Fit>,
    trials: &[Trial],
    scale: &Scale,
    notes: &mut Vec<String>,
) -> Status {
    let Some(f) = fit else {
        return Status::Located;
    };
    match ensemble::narrowest_band(trials, scale, f) {
        Some((b_lo, b_hi)) if hi - lo < b_hi - b_lo => {
            notes.push(format!(
                "the bracket is narrower than the transition band [{:.4}, {:.4}] (at least \
                 [{b_lo:.4}, {b_hi:.4}] at 95 %): one realisation's crossing; the ensemble \
                 threshold is {:.4} [{:.4}, {:.4}]",
                f.band_lo, f.band_hi, f.estimate, f.ci_lo, f.ci_hi
            ));
            Status::WithinBand
        }
        _ => Status::Located,
    }
}

/// `Goal::Interval`: undecided realisations continued first, then `k` new realisations where
/// the placement rule puts them, until the fit's interval is narrow enough. `chain_start` is a
/// chain edge's starting end and its class (None for fresh runs).
#[allow(clippy::too_many_arguments)]
fn place(
    s: &Search,
    probes: &[Probe],
    trials: &[Trial],
    chain_start: Option<(f64, Class)>,
    ci: f64,
    budget_left: usize,
    k: usize,
    a: &mut Assessment,
) {
    (a.lo, a.hi) = mixing_range(s, trials);
    let mut notes = Vec::new();
    let ends = chain_start.map(|start| {
        let e = EndStates::of(s, probes, start);
        if !e.no_start.is_empty() {
            notes.push(format!(
                "end states at {} not {} start no realisation: {}",
                e.end,
                start.1.name(),
                e.no_start.join(", ")
            ));
        }
        e
    });
    if let Some(f) = &a.fit {
        if f.width(s.absolute) <= ci {
            a.status = Status::Located;
            a.note = notes.join("; ");
            return;
        }
        if f.separated {
            notes.push(
                "the classes do not overlap yet: the band is the penalty's, not measured"
                    .to_string(),
            );
        }
    }
    let mut next = match ends {
        None => fresh_realisations(s, probes, trials, k),
        Some(e) => chained_realisations(s, probes, trials, e, k),
    };
    next.truncate(budget_left);
    if next.is_empty() {
        a.status = Status::Budget;
        notes.push(if budget_left == 0 {
            format!("max_jobs = {} reached", s.max_jobs)
        } else if chain_start.is_some() {
            "every seed's end state has started a realisation".to_string()
        } else {
            "every candidate value has used every seed".to_string()
        });
    }
    a.next = next;
    a.note = notes.join("; ");
}

/// Fresh runs: the undecided realisations continued, else `k` new (value, seed) pairs, each seed
/// once in all: a run's initial state and noise come from its seed alone, so a seed reused at
/// another value would repeat its realisation's luck there, and the fit would count one
/// realisation's tendency twice. Every realisation is independent by construction.
fn fresh_realisations(s: &Search, probes: &[Probe], trials: &[Trial], k: usize) -> Vec<Need> {
    let mut next: Vec<Need> = continuations(s, probes)
        .into_iter()
        .map(|(value, seed, segment)| Need::interior(value, seed, segment, None))
        .collect();
    if next.is_empty() {
        let used: Vec<(f64, u64)> = probes.iter().map(|p| (p.value, p.seed)).collect();
        next = placement::next_probes(&s.scale(), trials, &s.seeds, &used, SeedUse::Once, k)
            .into_iter()
            .map(|(value, seed)| Need::interior(value, seed, 0, None))
            .collect();
    }
    next
}

/// The seeds' end states at a chain edge's starting end, in the order of `seeds`.
struct EndStates {
    /// The end's value.
    end: f64,
    /// Decided in the end's class: (seed, its segments). Each starts one realisation.
    ready: Vec<(u64, usize)>,
    /// The jobs that continue undecided ends.
    to_continue: Vec<Need>,
    /// Seeds whose end has not been run.
    unrun: Vec<u64>,
    /// Seeds whose end is of the other class or undecided for good: they start nothing.
    no_start: Vec<String>,
}

impl EndStates {
    fn of(s: &Search, probes: &[Probe], (end, class): (f64, Class)) -> EndStates {
        let mut e = EndStates {
            end,
            ready: Vec::new(),
            to_continue: Vec::new(),
            unrun: Vec::new(),
            no_start: Vec::new(),
        };
        for &seed in &s.seeds {
            let runs: Vec<&Probe> = probes
                .iter()
                .filter(|p| p.end && p.value == end && p.seed == seed)
                .collect();
            if runs.is_empty() {
                e.unrun.push(seed);
                continue;
            }
            match point(&runs, &[seed], s.max_segments, 1) {
                Point::Decided {
                    class: c, segments, ..
                } if c == class => e.ready.push((seed, segments)),
                Point::Decided { class: c, .. } => {
                    e.no_start.push(format!("seed {seed} {}", c.name()))
                }
                Point::Need(jobs) => e.to_continue.extend(
                    jobs.into_iter()
                        .map(|(seed, segment)| Need::at_end(end, seed, segment)),
                ),
                Point::Exhausted(_) => e.no_start.push(format!("seed {seed} undecided")),
            }
        }
        e
    }

    /// Where seed `seed`'s chain steps start: the end and its segments.
    fn from(&self, seed: u64) -> Option<(f64, usize)> {
        self.ready
            .iter()
            .find(|r| r.0 == seed)
            .map(|&(_, n)| (self.end, n))
    }
}

/// Chain steps: every realisation is one seed's own end state carried to one value, so the
/// realisations are independent and no end state starts two. The undecided chain steps are
/// continued first, else `k` new ones go where the placement rule puts them, each on a seed
/// whose end state is unused; and the ends of new seeds are run alongside, so that the next
/// round has `k` unused end states.
fn chained_realisations(
    s: &Search,
    probes: &[Probe],
    trials: &[Trial],
    ends: EndStates,
    k: usize,
) -> Vec<Need> {
    let mut next: Vec<Need> = continuations(s, probes)
        .into_iter()
        .filter_map(|(value, seed, segment)| {
            Some(Need::interior(value, seed, segment, Some(ends.from(seed)?)))
        })
        .collect();
    if next.is_empty() {
        let starts: Vec<u64> = ends.ready.iter().map(|r| r.0).collect();
        let used: Vec<(f64, u64)> = probes
            .iter()
            .filter(|p| !p.end)
            .map(|p| (p.value, p.seed))
            .collect();
        let picks = placement::next_probes(&s.scale(), trials, &starts, &used, SeedUse::Once, k);
        next.extend(
            picks
                .into_iter()
                .map(|(value, seed)| Need::interior(value, seed, 0, ends.from(seed))),
        );
    }
    // The end states left unused after this round, and those on their way.
    let started = |seed: u64| {
        probes.iter().any(|p| !p.end && p.seed == seed) || next.iter().any(|n| n.seed == seed)
    };
    let stock = ends.ready.iter().filter(|r| !started(r.0)).count() + ends.to_continue.len();
    next.extend(ends.to_continue);
    next.extend(
        ends.unrun
            .into_iter()
            .take(k.saturating_sub(stock))
            .map(|seed| Need::at_end(ends.end, seed, 0)),
    );
    next
}

/// The undecided interior realisations with segments left: (value, seed, next segment) each.
fn continuations(s: &Search, probes: &[Probe]) -> Vec<(f64, u64, usize)> {
    let mut next = Vec::new();
    for p in probes.iter().filter(|p| !p.end) {
        let latest = probes
            .iter()
            .filter(|q| !q.end && q.value == p.value && q.seed == p.seed)
            .all(|q| q.segment <= p.segment);
        if latest
            && matches!(p.outcome, Outcome::Done(Verdict::Undecided(_)))
            && p.segment + 1 < s.max_segments
        {
            next.push((p.value, p.seed, p.segment + 1));
        }
    }
    next
}

/// The values between which single realisations' classes mix: every decided realisation below
/// `lo` is of the lower class, every one above `hi` of the upper (the bracket's ends when they
/// do not mix).
fn mixing_range(s: &Search, trials: &[Trial]) -> (f64, f64) {
    let lowest_upper = trials
        .iter()
        .filter(|t| t.upper)
        .map(|t| t.x)
        .fold(s.hi, f64::min);
    let highest_lower = trials
        .iter()
        .filter(|t| !t.upper)
        .map(|t| t.x)
        .fold(s.lo, f64::max);
    // Without mixing the bracket is the gap between the classes.
    if highest_lower < lowest_upper {
        (highest_lower, lowest_upper)
    } else {
        (lowest_upper, highest_lower)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn search(lo: f64, hi: f64) -> Search {
        Search {
            lo,
            hi,
            log: false,
            goal: Goal::Bracket(0.1),
            absolute: true,
            seeds: vec![1, 2],
            votes: 1,
            max_segments: 2,
            max_jobs: 100,
            start: ProbeStart::Fresh,
        }
    }

    fn done(value: f64, seed: u64, segment: usize, end: bool, v: Verdict) -> Probe {
        Probe {
            value,
            seed,
            segment,
            end,
            outcome: Outcome::Done(v),
        }
    }

    fn class(x: f64, threshold: f64) -> Verdict {
        Verdict::Class(if x < threshold {
            Class::Still
        } else {
            Class::Convecting
        })
    }

    /// Runs the search against an exact threshold until it stops; returns it and the jobs.
    fn drive(s: &Search, k: usize, threshold: f64) -> (Assessment, Vec<Probe>) {
        drive_with(s, k, |x| class(x, threshold))
    }

    /// Runs the search against a classification `truth` of each value until it stops.
    fn drive_with(
        s: &Search,
        k: usize,
        truth: impl Fn(f64) -> Verdict,
    ) -> (Assessment, Vec<Probe>) {
        let mut probes = Vec::new();
        for _ in 0..100 {
            let a = assess(s, &probes, probes.len(), k);
            if a.status != Status::Running {
                return (a, probes);
            }
            assert!(!a.next.is_empty());
            for n in a.next {
                probes.push(done(n.value, n.seed, n.segment, n.end, truth(n.value)));
            }
        }
        panic!("no end");
    }

    #[test]
    fn bisection_brackets_an_exact_threshold_to_the_tolerance() {
        for k in [1, 2, 3] {
            let s = search(0.0, 1.0);
            let (a, probes) = drive(&s, k, 0.3719);
            assert_eq!(a.status, Status::Located, "k = {k}");
            assert!(a.lo < 0.3719 && 0.3719 <= a.hi, "{a:?}");
            assert!(a.hi - a.lo <= 0.1);
            assert_eq!(a.lo_class, Some(Class::Still));
            // Every job was needed: no value probed twice.
            let mut v: Vec<f64> = probes.iter().map(|p| p.value).collect();
            v.dedup();
            assert_eq!(v.len(), probes.len());
            assert!(probes.len() >= fewest_jobs(&s, k));
        }
    }

    #[test]
    fn bisection_in_log_with_a_relative_tolerance() {
        let mut s = search(1.0, 100.0);
        (s.log, s.absolute, s.goal) = (true, false, Goal::Bracket(0.2));
        let (a, _) = drive(&s, 2, 13.7);
        assert_eq!(a.status, Status::Located);
        assert!(a.lo < 13.7 && 13.7 <= a.hi);
        assert!(a.hi - a.lo <= 0.2 * (a.hi + a.lo) / 2.0);
    }

    /// Both ends still and nothing else inside: unbracketed once the ends and the interior
    /// scan (`SCAN_POINTS` values, each with the search's two seeds) are run.
    #[test]
    fn same_class_at_both_ends_is_unbracketed_after_the_interior_scan() {
        let s = search(0.0, 1.0);
        let (a, probes) = drive(&s, 2, 5.0);
        assert_eq!(a.status, Status::Unbracketed);
        assert_eq!(probes.len(), 2 + SCAN_POINTS * 2);
        assert_eq!(
            (a.lo_class, a.hi_class),
            (Some(Class::Still), Some(Class::Still))
        );
        assert!(a.note.contains("interior points scanned"), "{}", a.note);
    }

    /// Both ends still, convection only in [0.3, 0.6] (an island, as two counter-rotating rolls
    /// at intermediate R are): the scan finds it at 1/3 and the search locates its lower edge,
    /// 0.3, to the tolerance.
    #[test]
    fn an_island_between_ends_of_one_class_is_found_and_its_lower_edge_located() {
        let mut s = search(0.0, 1.0);
        s.seeds = vec![1, 2, 3, 4];
        let island = |x: f64| {
            Verdict::Class(if (0.3..0.6).contains(&x) {
                Class::Convecting
            } else {
                Class::Still
            })
        };
        let (a, probes) = drive_with(&s, 2, island);
        assert_eq!(a.status, Status::Located, "{a:?}");
        assert!(a.lo < 0.3 && 0.3 <= a.hi && a.hi - a.lo <= 0.1, "{a:?}");
        assert_eq!(
            (a.lo_class, a.hi_class),
            (Some(Class::Still), Some(Class::Convecting))
        );
        assert!(a.note.contains("island of convecting"), "{}", a.note);
        // The scan ran three seeds at each of its points.
        let at_third = probes
            .iter()
            .filter(|p| (p.value - 1.0 / 3.0).abs() < 1e-12)
            .count();
        assert!(at_third >= SCAN_SEEDS, "{at_third}");
        // A chain edge does not scan: its ends' states start its realisations.
        let mut c = search(0.0, 1.0);
        c.start = ProbeStart::FromLo;
        let (a, probes) = drive_with(&c, 2, island);
        assert_eq!(a.status, Status::Unbracketed);
        assert_eq!(probes.len(), 2);
    }

    #[test]
    fn an_undecided_point_is_continued_then_reseeded_then_given_up() {
        let s = search(0.0, 1.0);
        let und = || Verdict::Undecided("weak".into());
        let mut probes = vec![
            done(0.0, 1, 0, true, class(0.0, 0.5)),
            done(1.0, 1, 0, true, class(1.0, 0.5)),
        ];
        let a = assess(&s, &probes, 2, 1);
        assert_eq!(a.next.len(), 1);
        assert_eq!((a.next[0].value, a.next[0].segment), (0.5, 0));
        probes.push(done(0.5, 1, 0, false, und()));
        let a = assess(&s, &probes, 3, 1);
        assert_eq!(
            a.next[0],
            Need {
                value: 0.5,
                seed: 1,
                segment: 1,
                end: false,
                from: None
            }
        );
        probes.push(done(0.5, 1, 1, false, und()));
        let a = assess(&s, &probes, 4, 1);
        assert_eq!((a.next[0].seed, a.next[0].segment), (2, 0));
        probes.push(done(0.5, 2, 0, false, und()));
        probes.push(done(0.5, 2, 1, false, und()));
        let a = assess(&s, &probes, 6, 1);
        assert_eq!(a.status, Status::Budget, "{a:?}");
        assert!(a.note.contains("undecided"), "{}", a.note);
        // A seed that decides after a continuation decides the point.
        probes.pop();
        probes.push(done(0.5, 2, 1, false, class(0.5, 0.5)));
        let a = assess(&s, &probes, 6, 1);
        assert_eq!(a.status, Status::Running);
        assert_eq!((a.lo, a.hi), (0.0, 0.5));
    }

    fn still() -> Verdict {
        Verdict::Class(Class::Still)
    }

    fn convecting() -> Verdict {
        Verdict::Class(Class::Convecting)
    }

    fn seeds_of(next: &[Need], value: f64) -> Vec<(u64, usize)> {
        next.iter()
            .filter(|n| n.value == value)
            .map(|n| (n.seed, n.segment))
            .collect()
    }

    #[test]
    fn votes_run_together_and_a_majority_decides() {
        let mut s = search(0.0, 1.0);
        (s.seeds, s.votes, s.max_segments) = (vec![1, 2, 3, 4], 3, 1);
        // Every end and every new point asks for its first three seeds at once.
        let a = assess(&s, &[], 0, 1);
        assert_eq!(seeds_of(&a.next, 0.0), [(1, 0), (2, 0), (3, 0)]);
        assert_eq!(seeds_of(&a.next, 1.0), [(1, 0), (2, 0), (3, 0)]);
        let mut probes: Vec<Probe> = (1..=3)
            .flat_map(|seed| {
                [
                    done(0.0, seed, 0, true, still()),
                    done(1.0, seed, 0, true, convecting()),
                ]
            })
            .collect();
        let a = assess(&s, &probes, probes.len(), 1);
        assert_eq!(
            (a.lo_class, a.hi_class),
            (Some(Class::Still), Some(Class::Convecting))
        );
        assert_eq!(seeds_of(&a.next, 0.5), [(1, 0), (2, 0), (3, 0)]);
        // Two of three convecting: the point is convecting, the bracket [0, 0.5].
        probes.push(done(0.5, 1, 0, false, convecting()));
        probes.push(done(0.5, 2, 0, false, still()));
        probes.push(done(0.5, 3, 0, false, convecting()));
        let a = assess(&s, &probes, probes.len(), 1);
        assert_eq!((a.lo, a.hi), (0.0, 0.5));
        // One each and one undecided: the fourth seed is tried, alone.
        probes.push(done(0.25, 1, 0, false, convecting()));
        probes.push(done(0.25, 2, 0, false, still()));
        probes.push(done(0.25, 3, 0, false, Verdict::Undecided("weak".into())));
        let a = assess(&s, &probes, probes.len(), 1);
        assert_eq!(
            a.next,
            vec![Need {
                value: 0.25,
                seed: 4,
                segment: 0,
                end: false,
                from: None
            }]
        );
        // It breaks the tie.
        probes.push(done(0.25, 4, 0, false, still()));
        let a = assess(&s, &probes, probes.len(), 1);
        assert_eq!((a.lo, a.hi), (0.25, 0.5));
        // Had it been undecided too, the point could not be decided: the boundary stops.
        probes.pop();
        probes.push(done(0.25, 4, 0, false, Verdict::Undecided("weak".into())));
        let a = assess(&s, &probes, probes.len(), 1);
        assert_eq!(a.status, Status::Budget, "{a:?}");
        assert!(
            a.note
                .contains("no 2 of the seeds agree: seed 1 convecting, seed 2 still"),
            "{}",
            a.note
        );
    }

    #[test]
    fn a_point_with_more_votes_than_jobs_left_is_not_begun() {
        let mut s = search(0.0, 1.0);
        (s.seeds, s.votes, s.max_jobs) = (vec![1, 2, 3], 3, 8);
        let (a, probes) = drive(&s, 1, 0.3719);
        assert_eq!(a.status, Status::Budget, "{a:?}");
        // The two ends (6 jobs) and no point of 3 with 2 jobs left.
        assert_eq!(probes.len(), 6);
        assert!(a.note.contains("max_jobs = 8 reached"), "{}", a.note);
    }

    #[test]
    fn votes_converge_around_a_threshold_and_count_their_jobs() {
        let mut s = search(0.0, 1.0);
        (s.seeds, s.votes) = (vec![1, 2, 3], 3);
        let (a, probes) = drive(&s, 1, 0.3719);
        assert_eq!(a.status, Status::Located, "{a:?}");
        assert!(a.lo < 0.3719 && 0.3719 <= a.hi);
        assert_eq!(probes.len() % 3, 0);
        assert!(probes.len() >= fewest_jobs(&s, 1));
        assert_eq!(fewest_jobs(&s, 1), 3 * fewest_jobs(&search(0.0, 1.0), 1));
    }

    #[test]
    fn an_unfinished_job_makes_the_boundary_wait() {
        let s = search(0.0, 1.0);
        let mut p = done(0.0, 1, 0, true, class(0.0, 0.5));
        p.outcome = Outcome::Unfinished;
        let a = assess(&s, &[p], 1, 1);
        assert!(a.waiting && a.next.is_empty() && a.status == Status::Running);
    }

    #[test]
    fn chains_start_from_the_deciding_segment_of_their_end() {
        let mut s = search(0.0, 1.0);
        s.start = ProbeStart::FromHi;
        let probes = vec![
            done(0.0, 1, 0, true, class(0.0, 0.5)),
            done(1.0, 1, 0, true, Verdict::Undecided("weak".into())),
            done(1.0, 1, 1, true, class(1.0, 0.5)),
        ];
        let a = assess(&s, &probes, 3, 1);
        assert_eq!(a.next[0].from, Some((1.0, 2)));
    }

    #[test]
    fn the_budget_stops_the_search() {
        let mut s = search(0.0, 1.0);
        s.max_jobs = 4;
        let (a, probes) = drive(&s, 1, 0.3);
        assert_eq!(a.status, Status::Budget);
        assert_eq!(probes.len(), 4);
        assert!(fewest_jobs(&search(0.0, 1.0), 1) > 4);
    }
}
