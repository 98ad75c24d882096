//! The refinement loop: assess every boundary from its probes, plan the jobs the searches ask
//! for, run them with `orchestrate::run_pending_with`, and again, until no boundary is
//! running. Each pass starts from the database alone, so a loop killed anywhere continues
//! where it stopped and repeats no finished probe.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use super::amplitude::{self, AmplitudeFit, NoAmplitudeFit, Realisation, Side};
use super::search::{assess, Assessment, Status};
use super::store::{self, JobState, ProbeRow};
use super::systematic::{definitions, systematic, Systematic, DEFAULT_MIN_AMPLITUDE};
use super::{per_boundary, BoundarySpec, RefineError, Refinement};
use crate::db::Db;
use crate::observe::{classify, Evidence, Transition};
use crate::orchestrate::{run_pending_with, Monitor, Replenish, RunOptions, RunStats, Runner};

/// Where one boundary stands, with the evidence at its bracket's two ends.
#[derive(Clone, Debug)]
pub struct BoundaryReport {
    pub id: i64,
    pub spec: BoundarySpec,
    pub assessment: Assessment,
    pub jobs: usize,
    pub cpu_s: f64,
    /// What the latest finished probe at `lo` and at `hi` measured.
    pub lo_evidence: Option<Evidence>,
    pub hi_evidence: Option<Evidence>,
    /// The onset from the amplitude (`onset` boundaries only).
    pub amplitude: Option<Result<AmplitudeFit, NoAmplitudeFit>>,
    /// Once it is no longer running: the threshold under each class definition.
    pub systematic: Option<Systematic>,
}

/// Every finished realisation (value, seed) of a boundary at its latest segment, for the
/// amplitude's rule: its side by `classify` (no strength criterion) and its amplitude.
pub fn realisations(rows: &[ProbeRow], transition: Transition) -> Vec<Realisation> {
    let mut latest: std::collections::BTreeMap<(u64, u64), &ProbeRow> = Default::default();
    for r in rows {
        if r.job != JobState::Done {
            continue;
        }
        let key = (r.value.to_bits(), r.seed);
        if latest
            .get(&key)
            .is_none_or(|o| (o.segment, o.job_id) < (r.segment, r.job_id))
        {
            latest.insert(key, r);
        }
    }
    latest
        .values()
        .filter_map(|r| {
            let s = r.strength?;
            Some(Realisation {
                x: r.value,
                side: Side::of(&classify(transition, &r.evidence), r.evidence.rolls),
                a: s.amplitude,
                err: s.err,
            })
        })
        .collect()
}

/// What `drive` did.
#[derive(Clone, Debug, Default)]
pub struct DriveReport {
    pub boundaries: Vec<BoundaryReport>,
    /// Summed over the rounds run here.
    pub stats: RunStats,
    /// Rounds of jobs run here.
    pub rounds: usize,
    /// Jobs planned here.
    pub planned: usize,
    /// Stopped because the jobs left are not runnable here (running in another process, or
    /// behind a failed chain step).
    pub stalled: bool,
    pub cancelled: bool,
}

fn evidence_at(rows: &[ProbeRow], value: f64) -> Option<Evidence> {
    rows.iter()
        .filter(|r| r.value == value && r.job != JobState::Unfinished)
        .max_by_key(|r| (r.segment, r.job_id))
        .map(|r| r.evidence.clone())
}

/// Every boundary's assessment from the database, written back to its row.
pub fn assess_all(
    db: &Db,
    r: &Refinement,
    ids: &[i64],
) -> Result<Vec<BoundaryReport>, RefineError> {
    let mut rows = Vec::with_capacity(ids.len());
    for &id in ids {
        rows.push(store::probes(db, id)?);
    }
    let rule = r.rule();
    let probes = |i: usize| -> Vec<_> { rows[i].iter().map(|p| rule.probe(p)).collect() };
    // The round's probes are shared among the boundaries still running.
    let running = (0..ids.len())
        .filter(|&i| {
            let b = &r.boundaries[i];
            assess(&b.search, &probes(i), rows[i].len(), 1).status == Status::Running
        })
        .count();
    let k = per_boundary(r.section.parallel, running);
    let mut out = Vec::with_capacity(ids.len());
    for (i, &id) in ids.iter().enumerate() {
        let b = &r.boundaries[i];
        let a = assess(&b.search, &probes(i), rows[i].len(), k);
        let cpu_s: f64 = rows[i].iter().map(|p| p.wall_s).sum();
        let amp = (r.transition == Transition::Onset)
            .then(|| amplitude::onset(&realisations(&rows[i], r.transition)));
        store::update(
            db,
            id,
            &a,
            amp.as_ref().and_then(|f| f.as_ref().ok()),
            rows[i].len(),
            cpu_s,
        )?;
        let systematic = (a.status != Status::Running).then(|| {
            let a_min = r.section.min_amplitude.unwrap_or(DEFAULT_MIN_AMPLITUDE);
            systematic(
                &b.search,
                r.transition,
                &rows[i],
                &definitions(r.transition, a_min),
            )
        });
        out.push(BoundaryReport {
            id,
            spec: b.clone(),
            systematic,
            lo_evidence: evidence_at(&rows[i], a.lo),
            hi_evidence: evidence_at(&rows[i], a.hi),
            assessment: a,
            jobs: rows[i].len(),
            cpu_s,
            amplitude: amp,
        });
    }
    Ok(out)
}

/// Plans and records the jobs the searches ask for; returns how many probes were added.
pub fn plan_round(
    db: &mut Db,
    r: &Refinement,
    reports: &[BoundaryReport],
) -> Result<usize, RefineError> {
    // Plan everything first, so that a refused probe writes nothing.
    let mut planned = Vec::new();
    for rep in reports {
        for need in &rep.assessment.next {
            planned.push((rep.id, need.clone(), r.plan_need(&rep.spec, need)?));
        }
    }
    for (boundary, need, plan) in &planned {
        db.insert_plan(plan)?;
        let key = &plan.jobs.last().expect("a probe plan has a job").key;
        let job = store::job_id(db, key)?;
        store::add_probes(
            db,
            *boundary,
            &[(job, need.value, need.seed, need.segment, need.end)],
        )?;
    }
    Ok(planned.len())
}

/// Runs a refinement to its end (or for one planning step with `plan_only`) in `db`, where it
/// is registered if new.
pub fn drive(
    db: &mut Db,
    r: &Refinement,
    runner: &dyn Runner,
    opts: &RunOptions,
    cancel: &AtomicBool,
    monitor: &dyn Monitor,
    plan_only: bool,
) -> anyhow::Result<DriveReport> {
    let ids = store::register(db, r)?;
    let reports = assess_all(db, r, &ids)?;
    let running = reports
        .iter()
        .any(|b| b.assessment.status == Status::Running);
    if !running || plan_only {
        // Ended already (nothing is run, the database's other pending jobs neither), or one
        // planning step.
        let mut rep = DriveReport::default();
        if running {
            rep.planned = plan_round(db, r, &reports)?;
            rep.boundaries = assess_all(db, r, &ids)?;
        } else {
            rep.boundaries = reports;
        }
        return Ok(rep);
    }
    let (_, mut reps) = drive_all(db, &[r], runner, opts, cancel, monitor)?;
    Ok(reps.pop().expect("one report per refinement"))
}

/// Runs refinements to their ends on one pool, with whatever else is pending in the database.
/// Each refinement plans its next round as soon as its own last round has ended, while the
/// workers run the others' probes and the pending jobs: a round's slowest probe no longer
/// leaves a core idle. A refinement's rounds are the ones it has alone, each planned from its
/// own finished probes only, so its result does not depend on what ran beside it. Returns what
/// the run did (every job it ran) and each refinement's report (its `stats` the run's).
pub fn drive_all(
    db: &mut Db,
    rs: &[&Refinement],
    runner: &dyn Runner,
    opts: &RunOptions,
    cancel: &AtomicBool,
    monitor: &dyn Monitor,
) -> anyhow::Result<(RunStats, Vec<DriveReport>)> {
    let rounds = Rounds {
        items: rs
            .iter()
            .map(|&r| {
                Ok(Item {
                    r,
                    ids: store::register(db, r)?,
                    state: Mutex::new(ItemState::default()),
                })
            })
            .collect::<Result<_, RefineError>>()?,
    };
    let stats = run_pending_with(db, runner, opts, cancel, monitor, Some(&rounds))?;
    let cancelled = cancel.load(Ordering::SeqCst);
    let mut out = Vec::with_capacity(rounds.items.len());
    for it in rounds.items {
        let st = it.state.into_inner().unwrap();
        let boundaries = assess_all(db, it.r, &it.ids)?;
        let running = boundaries
            .iter()
            .any(|b| b.assessment.status == Status::Running);
        out.push(DriveReport {
            boundaries,
            stats: stats.clone(),
            rounds: st.rounds,
            planned: st.planned,
            stalled: running && !cancelled,
            cancelled,
        });
    }
    Ok((stats, out))
}

/// The refinements `drive_all` advances, as the workers' source of more jobs.
struct Rounds<'a> {
    items: Vec<Item<'a>>,
}

struct Item<'a> {
    r: &'a Refinement,
    ids: Vec<i64>,
    state: Mutex<ItemState>,
}

#[derive(Default)]
struct ItemState {
    rounds: usize,
    planned: usize,
    /// No boundary is running, or its last round planned nothing new.
    ended: bool,
}

impl Replenish for Rounds<'_> {
    fn replenish(&self, db: &mut Db) -> anyhow::Result<usize> {
        let mut added = 0;
        for it in &self.items {
            let mut st = it.state.lock().unwrap();
            if st.ended || store::in_flight(db, &it.ids)? {
                continue;
            }
            let reports = assess_all(db, it.r, &it.ids)?;
            if !reports
                .iter()
                .any(|b| b.assessment.status == Status::Running)
            {
                st.ended = true;
                continue;
            }
            let planned = plan_round(db, it.r, &reports)?;
            // The rows count the round's probes while it runs.
            assess_all(db, it.r, &it.ids)?;
            if planned == 0 && !store::in_flight(db, &it.ids)? {
                // Running, yet nothing to run: its jobs wait on a failed chain step.
                st.ended = true;
                continue;
            }
            st.rounds += 1;
            st.planned += planned;
            added += planned;
            tracing::info!(
                "refine `{}`: round {}, {planned} new probes",
                it.r.name,
                st.rounds
            );
        }
        Ok(added)
    }
}
