//! `sweep refine --verdicts`: a sweep's finished jobs read with a refinement's classification
//! rule, one line per job, then the ensemble fit (and, for an onset, the amplitude onset) of the
//! decided jobs along the refinement's parameter inside its bracket. Pure: the rows come from
//! `store::sweep_jobs`.

use std::fmt::Write as _;

use super::amplitude::{self, Realisation, Side};
use super::ensemble::{self, Trial};
use super::store::SweepJob;
use super::{classify, Refinement, Rule, Transition, Verdict};

/// The columns of `SweepJob::point`, in order.
const COLUMNS: [&str; 4] = ["R", "F_r", "K", "chi"];

/// The table of `jobs` under `r`'s rule, with the fits below it.
pub fn table(jobs: &[SweepJob], r: &Refinement) -> String {
    let transition = r.transition;
    let rule = r.rule();
    let mut out = format!(
        "{:>6} {:>9} {:>8} {:>7} {:>6} {:>5}  {:<32} verdict\n",
        "job", "R", "F_r", "K", "chi", "seed", "measured"
    );
    let column = COLUMNS.iter().position(|p| *p == r.section.parameter);
    let scale = r.scale();
    let (mut trials, mut undecided) = (Vec::new(), Vec::new());
    let mut realisations: Vec<Realisation> = Vec::new();
    for job in jobs {
        let (ev, strength) = (&job.evidence, job.strength);
        let v = rule.verdict(ev, strength);
        let _ = writeln!(
            out,
            "{:>6} {:>9.4} {:>8.4} {:>7.4} {:>6.3} {:>5}  {:<32} {}",
            job.id,
            job.point[0],
            job.point[1],
            job.point[2],
            job.point[3],
            job.seed,
            ev.describe(),
            verdict_text(&rule, &v, job)
        );
        let Some(x) = column.map(|c| job.point[c]) else {
            continue;
        };
        if !(scale.lo..=scale.hi).contains(&x) {
            continue;
        }
        if let (Some(s), Transition::Onset) = (strength, transition) {
            realisations.push(Realisation {
                x,
                side: Side::of(&classify(transition, ev), ev.rolls),
                a: s.amplitude,
                err: s.err,
            });
        }
        match v {
            Verdict::Class(c) => trials.push(Trial {
                x,
                upper: c == transition.upper(),
            }),
            Verdict::Undecided(_) => undecided.push(x),
        }
    }
    let parameter = &r.section.parameter;
    let _ = match (column, ensemble::fit(&trials, &scale)) {
        (None, _) => writeln!(
            out,
            "ensemble: no fit along `{parameter}` (the table holds R, F_r, K and chi)"
        ),
        (Some(_), Err(_)) => writeln!(
            out,
            "ensemble: no fit ({} decided jobs in the bracket, both classes needed; {} \
             undecided)",
            trials.len(),
            undecided.len()
        ),
        (Some(_), Ok(f)) => {
            let _ = writeln!(out, "{}", f.describe(parameter, undecided.len()));
            match ensemble::sensitivity(&trials, &undecided, &scale) {
                Some(sens) => writeln!(
                    out,
                    "{}",
                    sens.describe(
                        parameter,
                        transition.lower().name(),
                        transition.upper().name()
                    )
                ),
                None => Ok(()),
            }
        }
    };
    if column.is_some() && transition == Transition::Onset {
        let _ = match amplitude::onset(&realisations) {
            Ok(f) => writeln!(out, "{}", f.describe(parameter)),
            Err(why) => writeln!(out, "amplitude: no onset ({why})"),
        };
    }
    out
}

/// A job's verdict, with its flow's amplitude when the rule has a strength criterion.
fn verdict_text(rule: &Rule, v: &Verdict, job: &SweepJob) -> String {
    let verdict = match v {
        Verdict::Class(c) => c.name().to_string(),
        Verdict::Undecided(why) => format!("undecided: {why}"),
    };
    match (job.strength, rule.min_amplitude) {
        (Some(s), Some(a)) if rule.weak(&job.evidence, job.strength) => format!(
            "{verdict} (weak: A = {:.4} +- {:.4} < {a})",
            s.amplitude, s.err
        ),
        (Some(s), Some(_)) => format!("{verdict} (A = {:.4} +- {:.4})", s.amplitude, s.err),
        _ => verdict,
    }
}
