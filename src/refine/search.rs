//! The search for one boundary as a pure function of its probes: from the classified probes
//! (and the unfinished ones) to the current bracket, its status, and the next probes to run.
//! The same probes always give the same answer, which is what makes a refinement resumable from
//! the database alone.
//!
//! A point's class comes from its seeds, each a sequence of segments (segment 0 a run of its
//! own; segment k + 1 continues segment k's final state for another `t_end`). A seed is decided
//! by its latest segment; an undecided one is continued while `max_segments` allows (and the
//! parameter can be chained), after which the point's next seed is tried. A point is decided
//! when its decided seeds agree; seeds that disagree leave it undecided for good (it lies in
//! the noise of the boundary). Nothing is forced into a class.
//!
//! A boundary first runs its two bracket ends. Their classes must differ; then each round puts
//! `k` points equally spaced (in log when `log`) inside the tightest bracket of decided probes,
//! and waits for every probe of the round before the next. It is located when
//! `hi - lo <= tolerance * (hi + lo) / 2` (relative) or `hi - lo <= tolerance` (absolute).

use crate::observe::{Class, Verdict};

/// How one boundary is searched.
#[derive(Clone, Debug, PartialEq)]
pub struct Search {
    /// The bracket ends as given.
    pub lo: f64,
    pub hi: f64,
    pub log: bool,
    pub tolerance: f64,
    /// `tolerance` is an absolute width (chi) rather than relative.
    pub absolute: bool,
    /// The seeds a point may use, in order.
    pub seeds: Vec<u64>,
    /// Segments a seed may run (1: no continuation).
    pub max_segments: usize,
    /// Most jobs for this boundary, its ends included.
    pub max_jobs: usize,
    /// Where interior probes start.
    pub start: ProbeStart,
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

/// Where a boundary's search stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    Located,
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
            Status::Unbracketed => "unbracketed",
            Status::Running => "running",
            Status::Budget => "budget",
        }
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
}

/// How one point stands.
#[derive(Clone, Debug, PartialEq)]
enum Point {
    Decided {
        class: Class,
        seed: u64,
        segments: usize,
    },
    Need(u64, usize),
    Exhausted(String),
}

/// A point from its probes (all at one value), using `seeds` in order.
fn point(probes: &[&Probe], seeds: &[u64], max_segments: usize) -> Point {
    let mut decided: Vec<(Class, u64, usize)> = Vec::new();
    let mut why = Vec::new();
    for &seed in seeds {
        let mut runs: Vec<&&Probe> = probes.iter().filter(|p| p.seed == seed).collect();
        if runs.is_empty() {
            if decided.is_empty() {
                return Point::Need(seed, 0);
            }
            break;
        }
        runs.sort_by_key(|p| p.segment);
        let last = runs[runs.len() - 1];
        match &last.outcome {
            // Unfinished jobs are caught before this (the whole boundary waits).
            Outcome::Unfinished => return Point::Exhausted("unfinished".into()),
            Outcome::Failed(e) => why.push(format!("seed {seed}: the job failed: {e}")),
            Outcome::Done(Verdict::Class(c)) => decided.push((*c, seed, last.segment + 1)),
            Outcome::Done(Verdict::Undecided(w)) => {
                if last.segment + 1 < max_segments {
                    return Point::Need(seed, last.segment + 1);
                }
                why.push(format!(
                    "seed {seed}: undecided after {} segment(s): {w}",
                    last.segment + 1
                ));
            }
        }
    }
    match decided.first() {
        Some(&(class, seed, segments)) => {
            if let Some(other) = decided.iter().find(|d| d.0 != class) {
                return Point::Exhausted(format!(
                    "seeds disagree: seed {seed} {}, seed {} {}",
                    class.name(),
                    other.1,
                    other.0.name()
                ));
            }
            Point::Decided {
                class,
                seed,
                segments,
            }
        }
        None => Point::Exhausted(why.join("; ")),
    }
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

/// The fewest jobs a boundary can be located with (its two ends and `k` probes per round, in
/// the luckiest case: every round keeps the sub-interval closest to being located).
pub fn fewest_jobs(s: &Search, k: usize) -> usize {
    let (mut lo, mut hi) = (s.lo.min(s.hi), s.lo.max(s.hi));
    let mut jobs = 2;
    for _ in 0..200 {
        if is_located(lo, hi, s.tolerance, s.absolute) {
            return jobs;
        }
        let mut cuts = vec![lo];
        cuts.extend(split(lo, hi, s.log, k));
        cuts.push(hi);
        let best = cuts
            .windows(2)
            .map(|w| (w[0], w[1]))
            .min_by(|a, b| ratio(*a, s).total_cmp(&ratio(*b, s)))
            .expect("at least one sub-interval");
        (lo, hi) = best;
        jobs += k;
    }
    usize::MAX
}

fn ratio((lo, hi): (f64, f64), s: &Search) -> f64 {
    let allowed = if s.absolute {
        s.tolerance
    } else {
        s.tolerance * 0.5 * (hi + lo).abs()
    };
    (hi - lo).abs() / allowed
}

/// Where a boundary stands given all its probes so far; `jobs` is the number of jobs it holds
/// and `k` the number of interior probes a round may add.
pub fn assess(s: &Search, probes: &[Probe], jobs: usize, k: usize) -> Assessment {
    let mut a = Assessment {
        status: Status::Running,
        lo: s.lo,
        hi: s.hi,
        lo_class: None,
        hi_class: None,
        note: String::new(),
        next: Vec::new(),
        waiting: probes.iter().any(|p| p.outcome == Outcome::Unfinished),
    };
    let at = |v: f64, end: bool| -> Vec<&Probe> {
        probes
            .iter()
            .filter(|p| p.value == v && p.end == end)
            .collect()
    };
    let ends = [
        point(&at(s.lo, true), &s.seeds, s.max_segments),
        point(&at(s.hi, true), &s.seeds, s.max_segments),
    ];
    if a.waiting {
        // Classes of decided ends are still worth showing.
        for (i, e) in ends.iter().enumerate() {
            if let Point::Decided { class, .. } = e {
                *[&mut a.lo_class, &mut a.hi_class][i] = Some(*class);
            }
        }
        return a;
    }
    let mut exhausted = Vec::new();
    for (e, v) in ends.iter().zip([s.lo, s.hi]) {
        match e {
            Point::Need(seed, segment) => a.next.push(Need {
                value: v,
                seed: *seed,
                segment: *segment,
                end: true,
                from: None,
            }),
            Point::Exhausted(why) => exhausted.push(format!("end {v}: {why}")),
            Point::Decided { .. } => {}
        }
    }
    let (lo_end, hi_end) = match (&ends[0], &ends[1]) {
        (
            Point::Decided {
                class: c0,
                seed: s0,
                segments: n0,
            },
            Point::Decided {
                class: c1,
                seed: s1,
                segments: n1,
            },
        ) => ((*c0, *s0, *n0), (*c1, *s1, *n1)),
        _ => {
            if let Point::Decided { class, .. } = ends[0] {
                a.lo_class = Some(class);
            }
            if let Point::Decided { class, .. } = ends[1] {
                a.hi_class = Some(class);
            }
            if !exhausted.is_empty() {
                a.status = Status::Budget;
                a.note = exhausted.join("; ");
                a.next.clear();
            }
            return a;
        }
    };
    a.lo_class = Some(lo_end.0);
    a.hi_class = Some(hi_end.0);
    if lo_end.0 == hi_end.0 {
        a.status = Status::Unbracketed;
        a.note = format!("both ends are {}: widen the bracket", lo_end.0.name());
        return a;
    }
    // Interior points: their seeds, and where their chains start.
    let (seeds, from) = match s.start {
        ProbeStart::Fresh => (s.seeds.clone(), None),
        ProbeStart::FromLo => (vec![lo_end.1], Some((s.lo, lo_end.2))),
        ProbeStart::FromHi => (vec![hi_end.1], Some((s.hi, hi_end.2))),
    };
    let mut values: Vec<f64> = probes.iter().filter(|p| !p.end).map(|p| p.value).collect();
    values.sort_by(f64::total_cmp);
    values.dedup();
    let points: Vec<(f64, Point)> = values
        .iter()
        .map(|&v| (v, point(&at(v, false), &seeds, s.max_segments)))
        .collect();
    // The tightest bracket: the lowest point of the upper class, the highest of the lower class
    // below it.
    let (c_lo, c_hi) = (lo_end.0, hi_end.0);
    let (mut lo, mut hi) = (s.lo, s.hi);
    for (v, p) in &points {
        if matches!(p, Point::Decided { class, .. } if *class == c_hi) && *v < hi {
            hi = *v;
        }
    }
    for (v, p) in &points {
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
    (a.lo, a.hi) = (lo, hi);
    for (v, p) in &points {
        if *v <= lo || *v >= hi {
            continue;
        }
        match p {
            Point::Need(seed, segment) => a.next.push(Need {
                value: *v,
                seed: *seed,
                segment: *segment,
                end: false,
                from,
            }),
            Point::Exhausted(why) => exhausted.push(format!("{v:.4}: {why}")),
            Point::Decided { .. } => {}
        }
    }
    let budget_left = s.max_jobs.saturating_sub(jobs);
    if !a.next.is_empty() {
        if a.next.len() > budget_left {
            a.next.truncate(budget_left);
            if a.next.is_empty() {
                a.status = Status::Budget;
                notes.push(format!("max_jobs = {} reached", s.max_jobs));
            }
        }
        a.note = notes.join("; ");
        return a;
    }
    if !exhausted.is_empty() {
        a.status = Status::Budget;
        notes.push(format!(
            "undecided inside the bracket: {}",
            exhausted.join("; ")
        ));
        a.note = notes.join("; ");
        return a;
    }
    if is_located(lo, hi, s.tolerance, s.absolute) {
        a.status = Status::Located;
        a.note = notes.join("; ");
        return a;
    }
    if budget_left == 0 {
        a.status = Status::Budget;
        notes.push(format!("max_jobs = {} reached", s.max_jobs));
        a.note = notes.join("; ");
        return a;
    }
    let seed = seeds[0];
    a.next = split(lo, hi, s.log, k.min(budget_left).max(1))
        .into_iter()
        .map(|v| Need {
            value: v,
            seed,
            segment: 0,
            end: false,
            from,
        })
        .collect();
    a.note = notes.join("; ");
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    fn search(lo: f64, hi: f64) -> Search {
        Search {
            lo,
            hi,
            log: false,
            tolerance: 0.1,
            absolute: true,
            seeds: vec![1, 2],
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
        let mut probes = Vec::new();
        for _ in 0..100 {
            let a = assess(s, &probes, probes.len(), k);
            if a.status != Status::Running {
                return (a, probes);
            }
            assert!(!a.next.is_empty());
            for n in a.next {
                probes.push(done(
                    n.value,
                    n.seed,
                    n.segment,
                    n.end,
                    class(n.value, threshold),
                ));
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
        (s.log, s.absolute, s.tolerance) = (true, false, 0.2);
        let (a, _) = drive(&s, 2, 13.7);
        assert_eq!(a.status, Status::Located);
        assert!(a.lo < 13.7 && 13.7 <= a.hi);
        assert!(a.hi - a.lo <= 0.2 * (a.hi + a.lo) / 2.0);
    }

    #[test]
    fn same_class_at_both_ends_is_unbracketed_after_two_jobs() {
        let s = search(0.0, 1.0);
        let (a, probes) = drive(&s, 2, 5.0);
        assert_eq!(a.status, Status::Unbracketed);
        assert_eq!(probes.len(), 2);
        assert_eq!(
            (a.lo_class, a.hi_class),
            (Some(Class::Still), Some(Class::Still))
        );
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
