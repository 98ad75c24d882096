//! One point of a base scene, planned without a sweep file: `plan_point`, the typed planner
//! entry (what `[grid]`, `[sweep].seeds` and `[chain]` do at one grid point and one seed), and
//! the job and chain builders that the sweep-file planner shares with it. Its refusals are
//! typed (`Refusal`), so that a caller names them by its own keys.

use crate::config::{show_number, SceneFile};

use super::{
    check_scene, hex_sha256, job_key, numbers, AxisId, PlannedChain, PlannedJob, Requested,
};

/// Why one scene is refused: the key it concerns, its value, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyRefusal {
    pub key: String,
    pub value: String,
    pub reason: String,
}

/// One point of a base scene at one seed: its job alone, or the last step of a chain.
#[derive(Clone, Copy, Debug)]
pub struct Point<'a> {
    /// The base scene; its `init.seed` is replaced by `seed`.
    pub base: &'a SceneFile,
    /// The axes set at this point, each once (applied in the order of `axes::AXES`).
    pub values: &'a [(AxisId, f64)],
    pub seed: u64,
    /// A chain along one axis (not one of `values`) through these values in order, each step
    /// from the previous step's final state; the point's job is the last step.
    pub chain: Option<(AxisId, &'a [f64])>,
}

/// The jobs of one point: one job, or a chain's steps in order (`prev` and the chain's indices
/// into `jobs`).
#[derive(Clone, Debug)]
pub struct PlannedPoint {
    pub jobs: Vec<PlannedJob>,
    pub chain: Option<PlannedChain>,
}

/// Why a point cannot be planned.
#[derive(Clone, Debug, PartialEq)]
pub enum Refusal {
    /// `axis` moves the parameter `earlier` (before it in `axes::AXES`) already moves.
    Conflict { axis: AxisId, earlier: AxisId },
    /// The chain's axis moves the parameter that the point's `axis` moves.
    ChainOnGrid { axis: AxisId },
    /// A chain may not step `axis`: it moves N or the box.
    NotChainable(AxisId),
    /// A base-scene value the conversions divide by or allocate for.
    Base(KeyRefusal),
    /// At the point `label` (its axes and seed, e.g. `R = 2, seed = 1`).
    At { label: String, why: AtPoint },
}

/// Why the scene at one point is refused.
#[derive(Clone, Debug, PartialEq)]
pub enum AtPoint {
    /// `axis` cannot take `value` in this scene (the axis's own reason).
    Axis {
        axis: AxisId,
        value: f64,
        reason: String,
    },
    /// The scene fails a check of the run's (`SceneFile::into_run`, the engine's placement).
    Scene(KeyRefusal),
    /// A chain step changes N or the box.
    ChainChangesScene,
}

/// Plans one point: its job, or its chain (the point's job last). The same jobs, keys and
/// checks as a sweep file with this base scene, `[grid]` at `values`, `[sweep] seeds = [seed]`
/// and `[chain]` along the chain's axis.
pub fn plan_point(p: &Point) -> Result<PlannedPoint, Refusal> {
    let mut axes: Vec<AxisId> = p.values.iter().map(|(k, _)| *k).collect();
    axes.sort();
    if let Some((axis, earlier)) = conflict(&axes) {
        return Err(Refusal::Conflict { axis, earlier });
    }
    check_base(p.base, &axes).map_err(Refusal::Base)?;
    let mut point = p.values.to_vec();
    point.sort_by_key(|(k, _)| *k);
    let Some((param, steps)) = p.chain else {
        let label = label(&point, None, p.seed);
        let job = job(p.base.clone(), &point, p.seed, None, label)?;
        return Ok(PlannedPoint {
            jobs: vec![job],
            chain: None,
        });
    };
    if !param.def().chain {
        return Err(Refusal::NotChainable(param));
    }
    if let Some(&axis) = axes.iter().find(|k| k.def().moves == param.def().moves) {
        return Err(Refusal::ChainOnGrid { axis });
    }
    let (jobs, chain) = chain(p.base, &point, p.seed, None, (param, steps), (0, 0))?;
    Ok(PlannedPoint {
        jobs,
        chain: Some(chain),
    })
}

/// The first axis (in the order given) that moves what an earlier one moves, with that one.
pub(super) fn conflict(axes: &[AxisId]) -> Option<(AxisId, AxisId)> {
    axes.iter().enumerate().find_map(|(i, k)| {
        axes[..i]
            .iter()
            .find(|e| e.def().moves == k.def().moves)
            .map(|e| (*k, *e))
    })
}

/// Refuses, by name, base-scene values the axes' conversions divide by or allocate for, so
/// they are not reported as an odd value at some point. `axes`: the axes set at every point.
pub(super) fn check_base(base: &SceneFile, axes: &[AxisId]) -> Result<(), KeyRefusal> {
    let on_grid = |name: &str| {
        let id = AxisId::by_name(name).expect("an axis");
        axes.iter().any(|k| k.def().moves == id.def().moves)
    };
    let refuse = |key: &str, value: String, reason: String| KeyRefusal {
        key: key.into(),
        value,
        reason,
    };
    for (k, sp) in base.species.iter().enumerate() {
        let d = sp.diameter;
        let set_by_grid = k == 1 && on_grid("sigma2");
        let valid = d.is_finite() && d > 0.0;
        if !valid && !set_by_grid {
            return Err(refuse(
                &format!("species[{k}].diameter"),
                d.to_string(),
                "allowed: a finite number > 0".into(),
            ));
        }
    }
    if !on_grid("N") {
        crate::config::check_counts(&base.species).map_err(|e| match e {
            crate::engine::SceneError::OutOfRange {
                key,
                value,
                allowed,
            } => refuse(
                &key,
                show_number(value),
                format!("out of range: allowed {allowed}"),
            ),
            other => refuse("species", "-".into(), other.to_string()),
        })?;
    }
    let n = super::total_count(base);
    if n == 0 && !base.species.is_empty() && !on_grid("N") {
        return Err(refuse(
            "species[0].count",
            "0".into(),
            "the scene has no disks (N = 0): give a `count` >= 1, or a `grid.N` or `grid.K` axis"
                .into(),
        ));
    }
    Ok(())
}

/// A point's label: its axes (`key = value`), its variant if any, and its seed.
pub(super) fn label(point: &[(AxisId, f64)], variant: Option<&toml::Table>, seed: u64) -> String {
    let mut label: Vec<String> = point
        .iter()
        .map(|(k, v)| format!("{} = {}", k.name(), show_number(*v)))
        .collect();
    if let Some(v) = variant {
        label.push(format!("variant = {}", toml::Value::Table(v.clone())));
    }
    label.push(format!("seed = {seed}"));
    label.join(", ")
}

/// One job: `scene` (a variant already merged) with the axes of `point` set in their order and
/// `seed`, checked as the run will check it; `prev_key` is its chain predecessor's identity.
pub(super) fn job(
    mut scene: SceneFile,
    point: &[(AxisId, f64)],
    seed: u64,
    prev_key: Option<&str>,
    label: String,
) -> Result<PlannedJob, Refusal> {
    let at = |why: AtPoint| Refusal::At {
        label: label.clone(),
        why,
    };
    scene.init.seed = seed;
    let mut requested = Requested::default();
    for &(axis, value) in point {
        axis.set(&mut scene, value, &mut requested)
            .map_err(|reason| {
                at(AtPoint::Axis {
                    axis,
                    value,
                    reason,
                })
            })?;
    }
    let run = check_scene(&scene).map_err(|e| at(AtPoint::Scene(e)))?;
    let numbers = numbers(&run);
    let key = job_key(&scene, prev_key);
    Ok(PlannedJob {
        key,
        seed,
        scene,
        run,
        chain: None,
        prev: None,
        requested,
        numbers,
        label,
    })
}

/// A chain at `point`: one job per step of `param` through `steps`, each from the previous
/// one's final state. `(chain_index, first)`: the chain's index among the plan's chains and its
/// first job's index among the plan's jobs.
pub(super) fn chain(
    scene: &SceneFile,
    point: &[(AxisId, f64)],
    seed: u64,
    variant: Option<&toml::Table>,
    (param, steps): (AxisId, &[f64]),
    (chain_index, first): (usize, usize),
) -> Result<(Vec<PlannedJob>, PlannedChain), Refusal> {
    let mut jobs: Vec<PlannedJob> = Vec::with_capacity(steps.len());
    for (pos, &v) in steps.iter().enumerate() {
        let mut p = point.to_vec();
        // The chained key is applied with the others, in its place in the order.
        p.push((param, v));
        p.sort_by_key(|(k, _)| *k);
        let label = label(&p, variant, seed);
        let prev_key = jobs.last().map(|j| j.key.as_str());
        let mut job = job(scene.clone(), &p, seed, prev_key, label)?;
        if let Some(prev) = jobs.last() {
            let (a, b) = (&prev.scene, &job.scene);
            let n = |s: &SceneFile| s.species.iter().map(|s| s.count).sum::<usize>();
            if n(a) != n(b) || a.box_ != b.box_ {
                return Err(Refusal::At {
                    label: job.label,
                    why: AtPoint::ChainChangesScene,
                });
            }
        }
        job.chain = Some((chain_index, pos));
        job.prev = pos.checked_sub(1).map(|i| first + i);
        jobs.push(job);
    }
    let keys: String = jobs.iter().map(|j| j.key.as_str()).collect();
    let chain = PlannedChain {
        key: hex_sha256(keys.as_bytes()),
        parameter: param.name().to_string(),
        jobs: (first..first + jobs.len()).collect(),
    };
    Ok((jobs, chain))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SceneFile;

    fn base() -> SceneFile {
        SceneFile::parse(include_str!("../../sweeps/scenes/one-roll.toml")).expect("a scene")
    }

    fn axis(name: &str) -> AxisId {
        AxisId::by_name(name).expect("an axis")
    }

    #[test]
    fn a_point_is_one_job_with_its_seed_and_values() {
        let b = base();
        let values = [(axis("R"), 2.0)];
        let p = plan_point(&Point {
            base: &b,
            values: &values,
            seed: 7,
            chain: None,
        })
        .unwrap();
        assert_eq!(p.jobs.len(), 1);
        assert!(p.chain.is_none());
        let j = &p.jobs[0];
        assert_eq!(
            (j.seed, j.scene.init.seed, j.requested.big_r),
            (7, 7, Some(2.0))
        );
        assert_eq!(j.label, "R = 2, seed = 7");
        assert_eq!(j.key, job_key(&j.scene, None));
    }

    #[test]
    fn a_chain_links_its_steps_and_ends_at_the_last_value() {
        let b = base();
        let steps = [1.0, 2.0, 3.0];
        let p = plan_point(&Point {
            base: &b,
            values: &[],
            seed: 1,
            chain: Some((axis("R"), &steps)),
        })
        .unwrap();
        let c = p.chain.expect("a chain");
        assert_eq!(c.jobs, vec![0, 1, 2]);
        assert_eq!(c.parameter, "R");
        assert_eq!(p.jobs[2].prev, Some(1));
        assert_eq!(p.jobs[0].prev, None);
        assert_eq!(p.jobs[2].requested.big_r, Some(3.0));
        assert_eq!(
            p.jobs[2].key,
            job_key(&p.jobs[2].scene, Some(p.jobs[1].key.as_str()))
        );
        assert_ne!(p.jobs[0].key, job_key(&p.jobs[0].scene, Some("x")));
    }

    #[test]
    fn refusals_are_typed() {
        let b = base();
        let two = [(axis("r"), 0.9), (axis("R"), 2.0)];
        let refusal = |values: &[(AxisId, f64)], chain: Option<(AxisId, &[f64])>| {
            plan_point(&Point {
                base: &b,
                values,
                seed: 1,
                chain,
            })
            .unwrap_err()
        };
        // R comes after r in AXES and moves r too.
        assert_eq!(
            refusal(&two, None),
            Refusal::Conflict {
                axis: axis("R"),
                earlier: axis("r")
            }
        );
        assert_eq!(
            refusal(&[], Some((axis("N"), &[100.0, 200.0]))),
            Refusal::NotChainable(axis("N"))
        );
        assert_eq!(
            refusal(&[(axis("r"), 0.9)], Some((axis("R"), &[1.0]))),
            Refusal::ChainOnGrid { axis: axis("r") }
        );
        match refusal(&[(axis("R"), -1e9)], None) {
            Refusal::At { label, why } => {
                assert!(label.starts_with("R = "), "{label}");
                assert!(
                    matches!(why, AtPoint::Axis { .. } | AtPoint::Scene(_)),
                    "{why:?}"
                );
            }
            other => panic!("{other:?}"),
        }
    }
}
