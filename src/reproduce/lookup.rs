//! What a claim names, looked up in a plan: a point's jobs, a grid axis, a job's coordinate, a
//! refine file (relative to the sweep file that names it) and one of its boundaries. Read by
//! `claims` (at plan time) and `measure` (at plan time and when evaluating).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::expect::PointSel;
use crate::plan::{AxisId, Plan, PlannedJob};
use crate::refine::{self, Refinement};

/// A refusal at plan time: the key (`measure.along`, `expect`) and why.
pub type KeyError = (String, String);

pub fn relative_to(file: &Path, rel: &str) -> PathBuf {
    file.parent().unwrap_or(Path::new(".")).join(rel)
}

pub fn read_refine(plan: &Plan, rel: &str) -> Result<Refinement, KeyError> {
    refine::refine_file(&relative_to(&plan.path, rel))
        .map_err(|e| ("measure.refine".to_string(), e.to_string()))
}

/// The index of the boundary of `r` with this edge and `across` point.
pub fn boundary_index(
    r: &Refinement,
    edge: &str,
    at: &BTreeMap<String, f64>,
) -> Result<usize, String> {
    let same = |fixed: &[(String, f64)]| {
        fixed.len() == at.len()
            && fixed
                .iter()
                .all(|(k, v)| at.get(k).is_some_and(|w| close(*v, *w)))
    };
    r.boundaries
        .iter()
        .position(|b| b.edge.name() == edge && same(&b.fixed))
        .ok_or_else(|| {
            let have: Vec<String> = r
                .boundaries
                .iter()
                .map(|b| format!("{} at {}", b.edge.name(), b.fixed_json()))
                .collect();
            format!(
                "{at:?} with edge \"{edge}\": `{}` has no such boundary; it has {}",
                r.path.display(),
                have.join(", ")
            )
        })
}

pub fn grid_axis(plan: &Plan, name: &str) -> Result<(), String> {
    let id = AxisId::by_name(name).ok_or_else(|| format!("\"{name}\" is not a grid axis"))?;
    if plan.spec.grid.axes.iter().any(|(k, _)| *k == id) {
        Ok(())
    } else {
        Err(format!("\"{name}\" is not an axis of this sweep's [grid]"))
    }
}

/// Two coordinates as the same grid value (written by hand against computed ones).
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-300)
}

/// The coordinate `key = value` of a job, read back from its label (`plan` writes each grid
/// coordinate there with `show_number`, which round-trips).
pub fn coordinate(job: &PlannedJob, key: &str) -> Option<f64> {
    job.label.split(", ").find_map(|part| {
        let (k, v) = part.split_once(" = ")?;
        (k == key).then(|| v.parse().ok()).flatten()
    })
}

/// The indices of the plan's jobs at `point` (every seed; with `free`, every value of that
/// axis); an error naming the key when there are none.
pub fn point_jobs(
    plan: &Plan,
    point: &PointSel,
    free: Option<&str>,
) -> Result<Vec<usize>, KeyError> {
    for key in point.at.keys() {
        grid_axis(plan, key).map_err(|r| (format!("measure.point.at.{key}"), r))?;
    }
    let variants = plan.spec.grid.variants.as_ref().map_or(0, |v| v.len());
    let variant_label = match point.variant {
        Some(v) if v >= variants => {
            return Err((
                "measure.point.variant".into(),
                format!("{v}: the sweep has {variants} variants (0-based)"),
            ))
        }
        Some(v) => {
            let table = plan.spec.grid.variants.as_ref().expect("variants")[v].clone();
            Some(format!("variant = {}", toml::Value::Table(table)))
        }
        None if variants > 1 => {
            return Err((
                "measure.point.variant".into(),
                format!("missing: the sweep has {variants} variants; name one (0-based)"),
            ))
        }
        None => None,
    };
    let chained = !plan.chains.is_empty();
    match (point.step, chained) {
        (None, true) => {
            return Err((
                "measure.point.step".into(),
                "missing: the sweep is a chain; name its step (0-based)".into(),
            ))
        }
        (Some(_), false) => {
            return Err(("measure.point.step".into(), "the sweep has no chain".into()))
        }
        _ => {}
    }
    let axes: Vec<&str> = plan.spec.grid.axes.iter().map(|(k, _)| k.name()).collect();
    let unnamed: Vec<&&str> = axes
        .iter()
        .filter(|a| !point.at.contains_key(**a) && Some(**a) != free)
        .filter(|a| {
            // An axis of one value needs no naming.
            plan.spec.grid.axis(a).is_some_and(|x| x.points() > 1)
        })
        .collect();
    if let Some(a) = unnamed.first() {
        return Err((
            "measure.point.at".into(),
            format!("names no value of the grid axis \"{a}\""),
        ));
    }
    let jobs: Vec<usize> = plan
        .jobs
        .iter()
        .enumerate()
        .filter(|(_, j)| {
            point
                .at
                .iter()
                .all(|(k, v)| coordinate(j, k).is_some_and(|c| close(c, *v)))
                // The variant's table may hold ", " itself; `seed = ` always follows it.
                && variant_label
                    .as_ref()
                    .is_none_or(|l| j.label.contains(&format!("{l}, seed = ")))
                && point
                    .step
                    .is_none_or(|s| j.chain.is_some_and(|(_, p)| p == s))
        })
        .map(|(i, _)| i)
        .collect();
    if jobs.is_empty() {
        let at: Vec<String> = point.at.iter().map(|(k, v)| format!("{k} = {v}")).collect();
        return Err((
            "measure.point".into(),
            format!(
                "({}{}): the sweep has no such point",
                at.join(", "),
                point.step.map_or(String::new(), |s| format!(", step {s}"))
            ),
        ));
    }
    Ok(jobs)
}
