//! Every claim of sweeps/paper can both agree and disagree. For each claim a world is made up
//! twice, once as the paper's statement predicts and once contradicting it, within what the
//! claim's measure can return (the periodic roll counter's even counts, a boundary's search
//! bracket, the claim's own points and seeds). Both run through the real evaluation
//! (`reproduce::evaluate` over a `Records` of the made-up world); the first must give
//! `agrees` and the second `disagrees`. A claim for which either world cannot be made fails
//! here, naming why: it is to be rewritten or removed. And every quote is the paper's.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use sweep::db::{DbError, JobStatus};
use sweep::engine::Lateral;
use sweep::observe::{Class, Fields, Grid, SpeciesFields, SubWindow, Transition};
use sweep::plan::{Plan, PlannedJob};
use sweep::refine::Refinement;
use sweep::reproduce::claims::{
    self, ClaimSpec, Expect, Expected, FieldName, Leg, Measure, Parity, Sign, Trend,
};
use sweep::reproduce::evidence::{BoundaryEvidence, BoundaryInterval, JobEvidence};
use sweep::reproduce::lookup;
use sweep::reproduce::verdict::{class_of, Verdict};
use sweep::reproduce::{evaluate, ClaimedPlan, Records, Refinements};

/// The paper's sweep files, the quick subset's too.
fn paper_files() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/paper");
    let mut out = Vec::new();
    for dir in [root.clone(), root.join("quick")] {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// A made-up world: the same evidence for every job (or a job's own, by its key), and one row
/// per boundary.
struct World {
    job: JobEvidence,
    by_key: BTreeMap<String, JobEvidence>,
    boundaries: BTreeMap<(PathBuf, usize), BoundaryInterval>,
}

impl Records for World {
    fn job(&self, job: &PlannedJob, _with_fields: bool) -> Result<JobEvidence, DbError> {
        Ok(JobEvidence {
            seed: job.seed,
            status: Some(JobStatus::Done),
            big_r: job.numbers.big_r,
            lz: job.scene.box_.lz,
            label: job.label.clone(),
            ..self.by_key.get(&job.key).unwrap_or(&self.job).clone()
        })
    }
    fn boundary(&self, r: &Refinement, index: usize) -> Result<BoundaryEvidence, DbError> {
        let interval = self
            .boundaries
            .get(&(r.path.clone(), index))
            .cloned()
            .unwrap_or(BoundaryInterval::None);
        Ok(BoundaryEvidence {
            status: Some(sweep::refine::search::Status::Located),
            interval,
            jobs: 20,
            cpu_s: 0.0,
            note: None,
            systematic: None,
        })
    }
}

/// A job's evidence of this class for `transition`, checked against the classifier itself.
fn class_evidence(class: Class, transition: Transition) -> Result<JobEvidence, String> {
    let (phi, rolls) = match class {
        Class::Still => (0.0, 0),
        Class::Convecting | Class::OneRoll => (10.0, 1),
        Class::TwoRolls => (0.0, 2),
    };
    let job = JobEvidence {
        phi: Some(phi),
        phi_err: Some(1.0),
        rolls: Some(rolls),
        subwindows: (0..20)
            .map(|k| SubWindow {
                t_start: 10.0 * k as f64,
                t_end: 10.0 * (k + 1) as f64,
                samples: 10,
                phi,
            })
            .collect(),
        ..JobEvidence::default()
    };
    match class_of(&job, transition) {
        Some(c) if c == class => Ok(job),
        got => Err(format!(
            "no evidence classifies as {} for {transition:?} (got {got:?})",
            class.name()
        )),
    }
}

/// The other class of a transition.
fn other(class: Class, transition: Transition) -> Class {
    match (transition, class) {
        (Transition::Onset, Class::Still) => Class::Convecting,
        (Transition::Onset, _) => Class::Still,
        (Transition::TwoRolls, Class::TwoRolls) => Class::OneRoll,
        (Transition::TwoRolls, _) => Class::TwoRolls,
    }
}

/// Whether a point's roll counter can return `n` (periodic side walls: even counts only).
fn countable(plan: &Plan, jobs: &[usize], n: i64) -> bool {
    let periodic = jobs
        .iter()
        .any(|&i| plan.jobs[i].scene.box_.lateral == Lateral::Periodic);
    n >= 0 && (!periodic || n % 2 == 0)
}

/// Every chain step's evidence from `state(leg, R)`: a single roll or two, with that |Phi|
/// (each checked against the classifier).
fn chains_world(
    plan: &Plan,
    state: impl Fn(Leg, f64) -> (Class, f64),
) -> Result<BTreeMap<String, JobEvidence>, String> {
    let mut out = BTreeMap::new();
    for ch in &plan.chains {
        let param: Vec<f64> = ch
            .jobs
            .iter()
            .map(|&i| lookup::coordinate(&plan.jobs[i], &ch.parameter).unwrap())
            .collect();
        let turn = sweep::reproduce::measure::chain::turning_point(&param);
        for (k, &i) in ch.jobs.iter().enumerate() {
            let leg = if k <= turn { Leg::Out } else { Leg::Back };
            let (class, phi) = state(leg, plan.jobs[i].numbers.big_r);
            let rolls = if class == Class::TwoRolls { 2 } else { 1 };
            let mut job = class_evidence(class, Transition::TwoRolls)?;
            job.phi = Some(phi);
            job.phi_err = Some(0.01 * phi.max(1.0));
            job.rolls = Some(rolls);
            for w in &mut job.subwindows {
                w.phi = phi;
            }
            if class_of(&job, Transition::TwoRolls) != Some(class) {
                return Err(format!(
                    "|Phi| = {phi} with {rolls} roll(s) is not {}",
                    class.name()
                ));
            }
            out.insert(plan.jobs[i].key.clone(), job);
        }
    }
    Ok(out)
}

fn rolls_evidence(n: i64) -> JobEvidence {
    JobEvidence {
        rolls: Some(n),
        ..JobEvidence::default()
    }
}

/// Fields on an 8 x 8 grid over a box `lx` x `lz`, two species. In the rows below `below` (all
/// rows without it) each named field varies across the row as `coef * p`, p = +1, -1 by
/// column, so the Pearson r of two such fields' horizontal deviations has the sign of their
/// coefficients' product. `gamma_below`: n2 / n1 in the rows below that height.
fn fields(
    lx: f64,
    lz: f64,
    coefs: &[(FieldName, f64)],
    below: Option<f64>,
    gamma_below: Option<(f64, f64)>,
) -> Fields {
    let (nx, nz) = (8, 8);
    let grid: Grid = serde_json::from_value(serde_json::json!({
        "nx": nx, "nz": nz, "z_lo": 0.0, "dx": lx / nx as f64, "dz": lz / nz as f64
    }))
    .unwrap();
    let cells = nx * nz;
    let coef = |f: FieldName| coefs.iter().find(|c| c.0 == f).map_or(0.0, |c| c.1);
    let (mut n1, mut n2, mut t, mut vz, mut gamma) = (vec![], vec![], vec![], vec![], vec![]);
    for c in 0..cells {
        let (row, col) = (c / nx, c % nx);
        let z = (row as f64 + 0.5) * grid.dz;
        let p = if below.is_none_or(|h| z < h) {
            if col % 2 == 0 {
                1.0
            } else {
                -1.0
            }
        } else {
            0.0
        };
        let a = 10.0 + coef(FieldName::Density) * p;
        let mut b = 10.0 + coef(FieldName::TotalDensity) * p - (a - 10.0);
        if let Some((h, g)) = gamma_below {
            if z < h {
                b = g * a;
            }
        }
        n1.push(a);
        n2.push(b);
        t.push(Some(5.0 + coef(FieldName::Temperature) * p));
        vz.push(Some([0.0, coef(FieldName::VerticalVelocity) * p]));
        gamma.push(Some(1.0 + 0.1 * (1.0 + coef(FieldName::Segregation) * p)));
    }
    let species = |n: Vec<f64>| SpeciesFields {
        disk_samples: vec![100; cells],
        packing_fraction: vec![0.1; cells],
        velocity: vec![None; cells],
        temperature: t.clone(),
        number_density_err: vec![Some(1e-3); cells],
        velocity_err: vec![None; cells],
        temperature_err: vec![None; cells],
        number_density: n,
    };
    Fields {
        velocity: vz,
        density_ratio: Some(gamma),
        ..Fields::of_species(grid, vec![species(n1), species(n2)])
    }
}

/// An interval inside [lo, hi] at fractions [a, b] of it.
fn at(lo: f64, hi: f64, a: f64, b: f64) -> [f64; 2] {
    [lo + a * (hi - lo), lo + b * (hi - lo)]
}

fn ensemble(ci: [f64; 2]) -> BoundaryInterval {
    BoundaryInterval::Ensemble {
        estimate: 0.5 * (ci[0] + ci[1]),
        ci,
        runs: 20,
    }
}

/// A 95 % interval inside the search bracket [lo, hi] that agrees (or disagrees) with `expect`.
fn boundary_interval(lo: f64, hi: f64, expect: &Expect, agree: bool) -> Result<[f64; 2], String> {
    let w = (hi - lo) / 100.0;
    match (expect, agree) {
        (Expect::Contains(x), true) if (lo..=hi).contains(x) => {
            Ok([(x - w).max(lo), (x + w).min(hi)])
        }
        (Expect::Contains(x), false) if x - lo > 3.0 * w => Ok([lo + w, lo + 2.0 * w]),
        (Expect::Contains(x), false) if hi - x > 3.0 * w => Ok([hi - 2.0 * w, hi - w]),
        (Expect::Within([a, b]), true) if a.max(lo) < b.min(hi) => {
            let (a, b) = (a.max(lo), b.min(hi));
            Ok(at(a, b, 0.33, 0.67))
        }
        (Expect::Within([a, _]), false) if *a > lo => Ok(at(lo, *a, 0.2, 0.8)),
        (Expect::Within([_, b]), false) if *b < hi => Ok(at(*b, hi, 0.2, 0.8)),
        _ => Err(format!(
            "no interval in the search bracket [{lo}, {hi}] {} with {expect:?}",
            if agree { "agrees" } else { "disagrees" }
        )),
    }
}

fn refinement<'a>(plan: &Plan, refines: &'a Refinements, rel: &str) -> &'a Refinement {
    let path = plan.path.parent().unwrap().join(rel);
    refines
        .get(&path)
        .unwrap_or_else(|| panic!("`{}` not read", path.display()))
}

fn bracket(r: &Refinement, i: usize) -> (f64, f64) {
    let s = &r.boundaries[i].search;
    (s.lo.min(s.hi), s.lo.max(s.hi))
}

/// The world in which `c` agrees (or disagrees), within what its measure can return.
fn world(plan: &Plan, refines: &Refinements, c: &ClaimSpec, agree: bool) -> Result<World, String> {
    let mut w = World {
        job: JobEvidence::default(),
        by_key: BTreeMap::new(),
        boundaries: BTreeMap::new(),
    };
    let lx = plan.jobs[0].scene.box_.lx;
    let lz = plan.jobs[0].scene.box_.lz;
    let sign_of = |s: &Sign| match (s, agree) {
        (Sign::Positive, true) | (Sign::Negative, false) => 1.0,
        _ => -1.0,
    };
    match (&c.measure, &c.expect) {
        (Measure::Rolls(m), e) => {
            let jobs = lookup::point_jobs(plan, &m.point, None).map_err(|e| e.1)?;
            let candidates: Vec<i64> = (0..12).filter(|&n| countable(plan, &jobs, n)).collect();
            let fits = |n: i64| match e {
                Expect::Equals(Expected::Count(m)) => n == *m,
                Expect::AtLeast(m) => n >= *m,
                Expect::Parity(Parity::Even) => n % 2 == 0,
                Expect::Parity(Parity::Odd) => n % 2 != 0,
                _ => false,
            };
            let n = candidates
                .into_iter()
                .find(|&n| fits(n) == agree)
                .ok_or_else(|| {
                    format!(
                        "the roll counter here returns no count that {}",
                        if agree { "agrees" } else { "disagrees" }
                    )
                })?;
            w.job = rolls_evidence(n);
        }
        (Measure::Class(m), Expect::Equals(Expected::Class(k))) => {
            let class = if agree { *k } else { other(*k, m.transition) };
            w.job = class_evidence(class, m.transition)?;
        }
        (Measure::Transient(m), Expect::Above(z)) => {
            let (from, until) = (&m.from, &m.until);
            let t_end = plan.jobs[0].scene.run.t_end;
            let mut subwindows = Vec::new();
            let mut t = 0.0;
            let mut k = 0;
            while t + 5.0 <= t_end {
                let phi = if k % 2 == 0 { 1.0 } else { -1.0 };
                subwindows.push(SubWindow {
                    t_start: t,
                    t_end: t + 5.0,
                    samples: 10,
                    phi,
                });
                t += 5.0;
                k += 1;
            }
            if agree {
                let early = subwindows
                    .iter_mut()
                    .find(|s| s.t_start >= *from && s.t_end <= *until)
                    .ok_or("no sub-window inside [from, until]")?;
                early.phi = 10.0 * z;
            }
            w.job = JobEvidence {
                subwindows,
                ..JobEvidence::default()
            };
        }
        (Measure::Correlation(m), Expect::Sign(s)) => {
            let (f, below) = (&m.fields, &m.below);
            if f[0] == f[1] {
                return Err("a field's correlation with itself cannot be negative".into());
            }
            let coefs = [(f[0], 1.0), (f[1], sign_of(s))];
            w.job.fields = Some(fields(lx, lz, &coefs, *below, None));
        }
        (Measure::DensityRatio(m), Expect::Sign(s)) => {
            let gamma = 1.0 + 0.2 * sign_of(s);
            w.job.fields = Some(fields(lx, lz, &[], None, Some((m.below, gamma))));
        }
        (Measure::SpeciesHeight(_), Expect::Within([a, b])) => {
            // Even mixing gives 0; species 1 in the lower rows and 2 in the upper gives -1/2.
            let mut f = fields(lx, lz, &[], None, None);
            if !agree {
                let (nx, nz) = (f.grid.nx, f.grid.nz);
                for c in 0..nx * nz {
                    let low = c / nx < nz / 2;
                    f.species[0].number_density[c] = if low { 10.0 } else { 0.0 };
                    f.species[1].number_density[c] = if low { 0.0 } else { 10.0 };
                }
            }
            let x = if agree { 0.0 } else { -0.5 };
            if (*a <= x && x <= *b) != agree {
                return Err(format!("the made-up heights {x} do not fit [{a}, {b}]"));
            }
            w.job.fields = Some(f);
        }
        (Measure::Boundary(m), e) => {
            let r = refinement(plan, refines, &m.refine);
            let i = lookup::boundary_index(r, &m.edge, &m.at)?;
            let (lo, hi) = bracket(r, i);
            let ci = boundary_interval(lo, hi, e, agree)?;
            w.boundaries.insert((r.path.clone(), i), ensemble(ci));
        }
        (Measure::BoundaryGap(m), Expect::Sign(s)) => {
            let r = refinement(plan, refines, &m.refine);
            let none = BTreeMap::new();
            let (il, iu) = (
                lookup::boundary_index(r, &m.lower, &none)?,
                lookup::boundary_index(r, &m.upper, &none)?,
            );
            let (ll, lh) = bracket(r, il);
            let (ul, uh) = bracket(r, iu);
            let up = sign_of(s) > 0.0;
            let (fl, fu) = if up {
                ((0.1, 0.3), (0.7, 0.9))
            } else {
                ((0.7, 0.9), (0.1, 0.3))
            };
            w.boundaries
                .insert((r.path.clone(), il), ensemble(at(ll, lh, fl.0, fl.1)));
            w.boundaries
                .insert((r.path.clone(), iu), ensemble(at(ul, uh, fu.0, fu.1)));
        }
        (Measure::BoundaryTrend(m), Expect::Trend(t)) => {
            let (edge, along) = (&m.edge, &m.along);
            let r = refinement(plan, refines, &m.refine);
            let mut idx: Vec<(f64, usize)> = r
                .boundaries
                .iter()
                .enumerate()
                .filter(|(_, b)| b.edge.name() == edge)
                .filter_map(|(i, b)| b.fixed.iter().find(|(k, _)| k == along).map(|p| (p.1, i)))
                .collect();
            idx.sort_by(|a, b| a.0.total_cmp(&b.0));
            let n = idx.len();
            let rising = |k: usize| (k as f64 + 0.2) / n as f64;
            let zigzag = |k: usize| if k.is_multiple_of(2) { 0.1 } else { 0.7 };
            for (k, &(_, i)) in idx.iter().enumerate() {
                let f = match (t, agree) {
                    (Trend::Increasing, true)
                    | (Trend::Decreasing, false)
                    | (Trend::NonMonotone, false) => rising(k),
                    (Trend::Decreasing, true) | (Trend::Increasing, false) => rising(n - 1 - k),
                    (Trend::NonMonotone, true) => zigzag(k),
                };
                let (lo, hi) = bracket(r, i);
                let width = 0.6 / n as f64;
                w.boundaries.insert(
                    (r.path.clone(), i),
                    ensemble(at(lo, hi, f, f + width.min(0.2))),
                );
            }
        }
        (Measure::BoundaryTrend(m), Expect::Changes(span)) => {
            // Agreeing: the thresholds rise apart; disagreeing: all of them at one place, each
            // interval narrower than half the span.
            let r = refinement(plan, refines, &m.refine);
            let idx: Vec<usize> = r
                .boundaries
                .iter()
                .enumerate()
                .filter(|(_, b)| {
                    b.edge.name() == m.edge && b.fixed.iter().any(|(k, _)| *k == m.along)
                })
                .map(|(i, _)| i)
                .collect();
            let n = idx.len();
            for (k, &i) in idx.iter().enumerate() {
                let (lo, hi) = bracket(r, i);
                let (f0, f1) = if agree {
                    let f = (k as f64 + 0.2) / n as f64;
                    (f, f + 0.5 / n as f64)
                } else {
                    let width = 0.4 * span / (hi - lo);
                    (0.5, 0.5 + width)
                };
                w.boundaries
                    .insert((r.path.clone(), i), ensemble(at(lo, hi, f0, f1)));
            }
        }
        (Measure::ChainGap(m), Expect::Sign(s)) => {
            // The window: one roll turns to two at R_up going out, two to one at R_lo coming
            // back; agreeing with a positive gap puts R_lo below R_up.
            let (up, lo) = if sign_of(s) > 0.0 {
                (84.0, 44.0)
            } else {
                (44.0, 120.0)
            };
            if (m.upper.leg, m.lower.leg) != (Leg::Out, Leg::Back) {
                return Err("a window other than out-leg over back-leg: extend this test".into());
            }
            w.by_key = chains_world(plan, |leg, r| {
                let edge = if leg == Leg::Out { up } else { lo };
                if r < edge {
                    (Class::OneRoll, 10.0)
                } else {
                    (Class::TwoRolls, 0.0)
                }
            })?;
        }
        (Measure::RollStrength(m), e) => {
            // Single rolls of |Phi| = 10 below R = 84, two rolls above; the leg's last step
            // (R = 7.97 coming back) gets |Phi| 2 (weak) or 9 (strong).
            let wanted_weak = matches!(e, Expect::Below(_)) == agree;
            let read = if wanted_weak { 2.0 } else { 9.0 };
            let leg_read = m.leg;
            w.by_key = chains_world(plan, move |leg, r| {
                if r >= 84.0 {
                    return (Class::TwoRolls, 0.0);
                }
                let end = leg == leg_read && r < 10.0;
                (Class::OneRoll, if end { read } else { 10.0 })
            })?;
        }
        (Measure::Switch(m), e) => {
            // One roll of |Phi| = 10 up to the edge at R = 84, two rolls above it. An abrupt
            // world jumps from 10 to 0 there; a gradual one has the roll fade over the steps
            // below the edge (by 2 a step) and leaves no more than that at the edge.
            let abrupt = matches!(e, Expect::Above(_)) == agree;
            if m.leg != Leg::Out {
                return Err("a switch on the back leg: extend this test".into());
            }
            w.by_key = chains_world(plan, move |_, r| {
                if r >= 84.0 {
                    (Class::TwoRolls, 0.0)
                } else if abrupt {
                    (Class::OneRoll, 10.0)
                } else {
                    (
                        Class::OneRoll,
                        (10.0 - 2.0 * ((r - 40.0) / 8.0).max(0.0)).max(1.0),
                    )
                }
            })?;
        }
        (Measure::RollChange(m), Expect::Equals(Expected::Count(change))) => {
            // The reference point counts 4 rolls; this point 4 + change, or 4 + change + 2 to
            // disagree (an even step, as a periodic counter would take).
            w.job = rolls_evidence(4);
            let ours = 4 + change + if agree { 0 } else { 2 };
            for i in lookup::point_jobs(plan, &m.point, None).map_err(|e| e.1)? {
                w.by_key
                    .insert(plan.jobs[i].key.clone(), rolls_evidence(ours));
            }
        }
        (Measure::EffectiveOnset(m), Expect::Contains(one)) => {
            // The pure gas's R_c interval made to hold (or miss) the R_eff that the mixture's
            // interval spans, times `one`.
            let mr = refinement(plan, refines, &m.mixture.refine);
            let pr = refinement(plan, refines, &m.pure.refine);
            for (i, b) in mr.boundaries.iter().enumerate() {
                let (lo, hi) = bracket(mr, i);
                let chi = at(lo, hi, 0.4, 0.6);
                let r_eff = chi.map(|x| {
                    mr.plan_probe(&b.fixed, x, None, &[])
                        .unwrap()
                        .jobs
                        .last()
                        .unwrap()
                        .numbers
                        .big_r_eff
                });
                let fixed: BTreeMap<String, f64> = b.fixed.iter().cloned().collect();
                let j = lookup::boundary_index(pr, &m.pure.edge, &fixed)?;
                let mid = 0.5 * (r_eff[0] + r_eff[1]) / one;
                let rc = if agree {
                    [0.9 * mid, 1.1 * mid]
                } else {
                    [3.0 * mid, 3.3 * mid]
                };
                w.boundaries.insert((mr.path.clone(), i), ensemble(chi));
                w.boundaries.insert((pr.path.clone(), j), ensemble(rc));
            }
        }
        (m, e) => {
            return Err(format!(
                "no made-up world for a `{}` measure compared by {e:?}: extend this test",
                claims::measure_name(m)
            ))
        }
    }
    Ok(w)
}

/// Each claim of the paper's files agrees in the world its statement predicts and disagrees in
/// one that contradicts it.
#[test]
fn every_claim_can_agree_and_can_disagree() {
    let mut failures = Vec::new();
    let mut tried = 0;
    for path in paper_files() {
        let cp = ClaimedPlan::read(&path).unwrap_or_else(|e| panic!("{e}"));
        let mut refines = Refinements::new();
        for p in claims::refine_paths(&cp.plan, &cp.claims) {
            let r = sweep::refine::refine_file(&p).unwrap();
            refines.insert(p, r);
        }
        for c in &cp.claims {
            tried += 1;
            for (agree, want) in [(true, Verdict::Agrees), (false, Verdict::Disagrees)] {
                let got = world(&cp.plan, &refines, c, agree).and_then(|w| {
                    let r = evaluate(&w, &cp.plan, std::slice::from_ref(c), &refines)
                        .map_err(|e| e.to_string())?;
                    Ok((r[0].outcome.clone(), r[0].evaluated))
                });
                match got {
                    Ok((o, true)) if o.verdict == want => {}
                    Ok((o, evaluated)) => failures.push(format!(
                        "`{}`: the world made to {} gives {} (evaluated: {evaluated}): {}{}",
                        c.id,
                        want.name(),
                        o.verdict.name(),
                        o.measured,
                        o.note.map_or(String::new(), |n| format!(" [{n}]"))
                    )),
                    Err(why) => failures.push(format!(
                        "`{}`: cannot be made to {}: {why}",
                        c.id,
                        want.name()
                    )),
                }
            }
        }
    }
    assert!(tried >= 20, "only {tried} claims found in sweeps/paper");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The test above fails for a claim that cannot disagree (a count of at least 0) and for one that
/// cannot agree (a threshold outside its search bracket).
#[test]
fn a_claim_that_cannot_disagree_is_caught() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/paper/quick/fig2_classes.toml");
    let cp = ClaimedPlan::read(&path).unwrap();
    let mut c = cp.claims[0].clone();
    c.expect = Expect::AtLeast(0);
    assert!(world(&cp.plan, &Refinements::new(), &c, false).is_err());
    // And a boundary searched in [0.5, 1] cannot agree with a threshold in [0.08, 0.16].
    let r = boundary_interval(0.5, 1.0, &Expect::Within([0.08, 0.16]), true);
    assert!(r.is_err(), "{r:?}");
}

/// Every claim's quote is a passage of the paper. The paper's text is not shipped: the test
/// reads it from `SWEEP_PAPER` (CI sets it), and under CI it fails when the text is missing.
#[test]
fn every_quote_is_the_papers() {
    let Some(paper) = std::env::var_os("SWEEP_PAPER") else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI: SWEEP_PAPER names no file; the quotes cannot be checked"
        );
        eprintln!("every_quote_is_the_papers: SWEEP_PAPER is not set; the quotes are not checked");
        return;
    };
    let text = std::fs::read_to_string(&paper)
        .unwrap_or_else(|e| panic!("SWEEP_PAPER `{}`: {e}", Path::new(&paper).display()));
    let mut wrong = Vec::new();
    for path in paper_files() {
        let cp = ClaimedPlan::read(&path).unwrap();
        wrong.extend(
            claims::misquoted(&path, &cp.claims, &text)
                .into_iter()
                .map(|e| e.to_string()),
        );
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    // A quote that is not the paper's is caught.
    let path = paper_files().remove(0);
    let mut cp = ClaimedPlan::read(&path).unwrap();
    cp.claims[0].quote = "the paper never says this".into();
    assert_eq!(claims::misquoted(&path, &cp.claims, &text).len(), 1);
}

/// A claim of the paper's whose number is neither in its quote nor derived in its note is
/// refused, naming the number; as the project's own it is taken.
#[test]
fn a_number_the_paper_does_not_give_is_refused_as_the_papers() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/paper/quick/fig2_classes.toml"),
    )
    .unwrap();
    let head = &base[..base.find("[[claim]]").unwrap()];
    let claim = |source: &str| {
        format!(
            "{head}[[claim]]\nid = \"x\"\nfigure = \"2\"\nstatement = \"s\"\nquote = \"a single roll appears at $R=32$\"\n{source}measure = {{ kind = \"rolls\", point = {{ at = {{ r = 0.96 }} }} }}\nexpect = {{ equals = 3 }}\n"
        )
    };
    let p = dir.path().join("c.toml");
    std::fs::write(&p, claim("")).unwrap();
    let e = ClaimedPlan::read(&p).unwrap_err().to_string();
    assert!(
        e.contains("`expect`") && e.contains("3 is not written in the quote"),
        "{e}"
    );
    std::fs::write(&p, claim("source = \"project\"\n")).unwrap();
    ClaimedPlan::read(&p).unwrap();
    // A figure the paper does not have is refused.
    std::fs::write(
        &p,
        claim("source = \"project\"\n").replace("figure = \"2\"", "figure = \"13\""),
    )
    .unwrap();
    let e = ClaimedPlan::read(&p).unwrap_err().to_string();
    assert!(e.contains("`figure`") && e.contains("1-12"), "{e}");
}
