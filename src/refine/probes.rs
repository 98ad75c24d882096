//! A refinement's probes as planned jobs: each probe is one point of the base scene
//! (`plan::plan_point`: the `across` values and the probe's value, its seed, and for
//! continuations and two-roll chains the chain along the parameter before it), so the
//! conversions of R, F_r, K and chi and every check are those of `sweep plan`. `plan`'s typed
//! refusals are named here by the refine file's keys.
//!
//! Each probe's plan is also recorded as the sweep file it stands for (`[sweep]` with its seed,
//! `[grid]` with its point, `[chain]`, and with `run-on` the variant that sets `observe.t_max`
//! and `observe.until_decided`): its `spec` typed, and its `content_hash` the hash of that file's
//! text, which names the probe's row in the `sweeps` table.

use super::file::{BoundarySpec, RefineError, Refinement};
use super::search::Need;
use crate::config::{show_number, SceneFile};
use crate::plan::{
    self, axes, AtPoint, Axis, AxisId, ChainSpec, GridSpec, Plan, PlanError, Point, Refusal,
    SweepFile,
};

/// One probe: where it stands (`across` values, the parameter's value), its seed (None: the
/// base scene's) and the chain `prefix` of parameter values whose jobs come first.
struct ProbeAt<'a> {
    fixed: &'a [(String, f64)],
    value: f64,
    seed: Option<u64>,
    prefix: &'a [f64],
}

impl Refinement {
    /// Plans one probe: the job at `value` (seed `seed`, or the base scene's), after the chain
    /// `prefix` (values whose jobs come first, each from the previous final state). The probe is
    /// the plan's last job.
    pub fn plan_probe(
        &self,
        fixed: &[(String, f64)],
        value: f64,
        seed: Option<u64>,
        prefix: &[f64],
    ) -> Result<Plan, RefineError> {
        let at = ProbeAt {
            fixed,
            value,
            seed,
            prefix,
        };
        let param = self.parameter();
        let mut values: Vec<(AxisId, f64)> = fixed
            .iter()
            .map(|(k, v)| (AxisId::by_name(k).expect("checked: an `across` axis"), *v))
            .collect();
        let steps: Vec<f64> = prefix.iter().copied().chain([value]).collect();
        let chain = if prefix.is_empty() {
            values.push((param, value));
            None
        } else {
            Some((param, &steps[..]))
        };
        let scene = self.probe_scene();
        let planned = plan::plan_point(&Point {
            base: &scene,
            values: &values,
            seed: seed.unwrap_or(scene.init.seed),
            chain,
        })
        .map_err(|r| self.refusal(r, &values))?;
        Ok(Plan {
            name: self.section.name.clone(),
            path: self.path.clone(),
            content_hash: plan::hex_sha256(self.sweep_file_text(&at).as_bytes()),
            spec: self.sweep_file(&at),
            jobs: planned.jobs,
            chains: planned.chain.into_iter().collect(),
        })
    }

    /// Plans the job a search asks for.
    pub fn plan_need(&self, b: &BoundarySpec, n: &Need) -> Result<Plan, RefineError> {
        let mut prefix = Vec::new();
        if let Some((end, segments)) = n.from {
            prefix.extend(std::iter::repeat_n(end, segments));
        }
        prefix.extend(std::iter::repeat_n(n.value, n.segment));
        self.plan_probe(&b.fixed, n.value, Some(n.seed), &prefix)
    }

    /// The refined parameter's axis.
    fn parameter(&self) -> AxisId {
        AxisId::by_name(&self.section.parameter).expect("checked: a refine parameter is an axis")
    }

    /// The base scene a probe starts from: with `run-on`, its runs go on to `t_max` until
    /// decided.
    fn probe_scene(&self) -> SceneFile {
        let mut scene = self.base_scene.clone();
        if let (Some(t_max), Some(o)) = (self.run_on, scene.observe.as_mut()) {
            o.t_max = Some(t_max);
            o.until_decided = Some(self.transition);
        }
        scene
    }

    /// The `run-on` variant as a sweep file writes it.
    fn run_on_variant(&self) -> Option<toml::Table> {
        let t_max = self.run_on?;
        let mut observe = toml::Table::new();
        observe.insert("t_max".into(), toml::Value::Float(t_max));
        observe.insert(
            "until_decided".into(),
            self.transition.name().to_string().into(),
        );
        let mut variant = toml::Table::new();
        variant.insert("observe".into(), toml::Value::Table(observe));
        Some(variant)
    }

    /// The sweep file a probe stands for, typed: what its row in `sweeps` records.
    fn sweep_file(&self, p: &ProbeAt) -> SweepFile {
        let mut spec = self.base_spec.clone();
        spec.sweep.seeds = p.seed.map(|s| vec![s]);
        let mut grid = GridSpec::default();
        let mut set = |name: &str, v: f64| {
            grid.set_axis(name, Axis::List(vec![v]))
                .expect("checked: an axis")
        };
        for (k, v) in p.fixed {
            set(k, *v);
        }
        if p.prefix.is_empty() {
            set(&self.section.parameter, p.value);
        } else {
            spec.chain = Some(ChainSpec {
                parameter: self.section.parameter.clone(),
                values: Axis::List(p.prefix.iter().copied().chain([p.value]).collect()),
                both_directions: false,
            });
        }
        grid.variants = self.run_on_variant().map(|v| vec![v]);
        spec.grid = grid;
        spec
    }

    /// The text of the sweep file a probe stands for (the base tables as written, then
    /// `[sweep]`, `[grid]` and `[chain]`): its hash names the probe's row in `sweeps`.
    fn sweep_file_text(&self, p: &ProbeAt) -> String {
        let s = &self.section;
        let mut t = self.base_tables.clone();
        let mut sweep = toml::Table::new();
        sweep.insert("name".into(), s.name.clone().into());
        if let Some(seed) = p.seed {
            sweep.insert(
                "seeds".into(),
                toml::Value::Array(vec![toml::Value::Integer(seed as i64)]),
            );
        }
        t.insert("sweep".into(), toml::Value::Table(sweep));
        let mut grid = toml::Table::new();
        for (k, v) in p.fixed {
            grid.insert(k.clone(), toml::Value::Float(*v));
        }
        if p.prefix.is_empty() {
            grid.insert(s.parameter.clone(), toml::Value::Float(p.value));
        } else {
            let mut chain = toml::Table::new();
            chain.insert("parameter".into(), s.parameter.clone().into());
            let values = p.prefix.iter().chain([&p.value]);
            let values = values.map(|v| toml::Value::Float(*v)).collect();
            chain.insert("values".into(), toml::Value::Array(values));
            t.insert("chain".into(), toml::Value::Table(chain));
        }
        if let Some(variant) = self.run_on_variant() {
            let variants = vec![toml::Value::Table(variant)];
            grid.insert("variants".into(), toml::Value::Array(variants));
        }
        t.insert("grid".into(), toml::Value::Table(grid));
        toml::to_string(&t).expect("TOML tables serialise")
    }

    /// The refine file's key of an axis a probe sets: the bracket's for the parameter, else
    /// its `across` axis.
    fn key_of(&self, axis: AxisId) -> String {
        if axis == self.parameter() {
            "refine.bracket".into()
        } else {
            format!("refine.across.{}", axis.name())
        }
    }

    /// `plan`'s refusal of a probe, named by the refine file's keys.
    fn refusal(&self, r: Refusal, values: &[(AxisId, f64)]) -> RefineError {
        let p = &self.section.parameter;
        let named = |axis: AxisId| {
            if axis == self.parameter() {
                "`refine.parameter`".to_string()
            } else {
                format!("`refine.across.{}`", axis.name())
            }
        };
        let value_err = |key: String, value: String, reason: String| RefineError::Value {
            path: self.path.clone(),
            key,
            value,
            reason,
        };
        match r {
            Refusal::Conflict { axis, earlier } => {
                let v: Vec<f64> = values
                    .iter()
                    .filter(|(k, _)| *k == axis)
                    .map(|(_, v)| *v)
                    .collect();
                value_err(
                    self.key_of(axis),
                    format!("{v:?}"),
                    format!(
                        "{} already moves `{}`; keep one of the two",
                        named(earlier),
                        axis.def().moves
                    ),
                )
            }
            Refusal::ChainOnGrid { axis } => value_err(
                "refine.parameter".into(),
                format!("\"{p}\""),
                format!(
                    "{} also moves `{}`; a parameter is either a grid axis or the chain",
                    named(axis),
                    axis.def().moves
                ),
            ),
            Refusal::NotChainable(_) => value_err(
                "refine.parameter".into(),
                format!("\"{p}\""),
                format!(
                    "a chain may step {}, never N or the box: each step starts from the \
                     previous final state",
                    axes::chain_names()
                ),
            ),
            Refusal::Base(e) => value_err(e.key, e.value, e.reason),
            Refusal::At { label, why } => {
                let reason = match why {
                    AtPoint::Axis {
                        axis,
                        value,
                        reason,
                    } => {
                        let key = if axis == self.parameter() {
                            format!("`refine.bracket` ({p})")
                        } else {
                            format!("`refine.across.{}`", axis.name())
                        };
                        format!("{key} = {}: {reason}", show_number(value))
                    }
                    AtPoint::Scene(e) => format!("`{}` = {}: {}", e.key, e.value, e.reason),
                    AtPoint::ChainChangesScene => {
                        "a chain step changes N or the box, which a chain may not do".into()
                    }
                };
                RefineError::Plan(PlanError::Point {
                    path: self.path.clone(),
                    point: label,
                    reason,
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::refine::{refine_file, refine_text};

    /// Every identity a probe plan carries into the database: its sweep row (content hash,
    /// spec JSON) and its jobs' and chains' keys, for the bracket's ends, an interior point of
    /// another seed and, where the parameter chains, continuations and chains from an end.
    fn identities(r: &Refinement) -> String {
        let mut out = String::new();
        for (i, b) in r.boundaries.iter().enumerate() {
            let s = &b.search;
            let mid = 0.5 * (s.lo + s.hi);
            let last = *s.seeds.last().unwrap();
            let mut probes: Vec<(f64, Option<u64>, Vec<f64>)> = vec![
                (s.lo, None, vec![]),
                (s.hi, Some(s.seeds[0]), vec![]),
                (mid, Some(last), vec![]),
            ];
            if r.continues {
                probes.push((mid, Some(s.seeds[0]), vec![mid, mid]));
                probes.push((mid, Some(last), vec![s.lo, s.lo, mid]));
            }
            for (j, (v, seed, prefix)) in probes.iter().enumerate() {
                let p = match r.plan_probe(&b.fixed, *v, *seed, prefix) {
                    Ok(p) => p,
                    Err(e) => {
                        out.push_str(&format!("{i}.{j} refused: {e}\n"));
                        continue;
                    }
                };
                let spec = serde_json::to_string(&p.spec).unwrap();
                let jobs: Vec<String> = p
                    .jobs
                    .iter()
                    .map(|j| format!("{}<{:?}", j.key, j.prev))
                    .collect();
                out.push_str(&format!(
                    "{i}.{j} {} {} {} {}\n",
                    p.name,
                    p.content_hash,
                    plan::hex_sha256(spec.as_bytes()),
                    jobs.join(",")
                ));
                for c in &p.chains {
                    out.push_str(&format!("  chain {} {} {:?}\n", c.key, c.parameter, c.jobs));
                }
            }
        }
        out
    }

    /// The shipped refine files' probes plan to the identities recorded from planning each
    /// probe's sweep file with `plan::plan_text` (tests/data/refine_probe_identities.txt). A new
    /// refine file is added to the record with `SWEEP_RECORD_IDENTITIES=1`; a diff of the record
    /// that changes an existing line is a change of job identities.
    #[test]
    fn probes_plan_to_the_recorded_identities() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut files: Vec<_> = std::fs::read_dir(root.join("sweeps/refine"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        files.push(root.join("tests/data/refine_chi_upper_half.toml"));
        files.sort();
        let mut out = String::new();
        for f in files {
            let Ok(r) = refine_file(&f) else { continue };
            out.push_str(&format!("# {}\n", f.file_name().unwrap().to_string_lossy()));
            out.push_str(&identities(&r));
        }
        let record = root.join("tests/data/refine_probe_identities.txt");
        if std::env::var_os("SWEEP_RECORD_IDENTITIES").is_some() {
            // A new refine file's probes are recorded as the present code plans them.
            std::fs::write(&record, &out).unwrap();
        }
        let recorded = std::fs::read_to_string(&record).unwrap();
        assert!(out.lines().filter(|l| l.starts_with('#')).count() >= 10);
        for (got, want) in out.lines().zip(recorded.lines()) {
            assert_eq!(got, want);
        }
        assert_eq!(out.lines().count(), recorded.lines().count());
    }

    /// A probe plans as `sweep plan` plans the sweep file it stands for: same jobs, chains,
    /// spec and hash.
    #[test]
    fn a_probe_is_the_plan_of_its_sweep_file() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        for name in ["onset_R_fig2_ci.toml", "two_rolls_R_fig4.toml"] {
            let r = refine_file(&root.join("sweeps/refine").join(name)).unwrap();
            let b = &r.boundaries[0];
            let (lo, seed) = (b.search.lo, b.search.seeds[0]);
            for prefix in [vec![], vec![lo, lo]] {
                let at = ProbeAt {
                    fixed: &b.fixed,
                    value: lo,
                    seed: Some(seed),
                    prefix: &prefix,
                };
                if !r.continues && !prefix.is_empty() {
                    continue;
                }
                let typed = r.plan_probe(&b.fixed, lo, Some(seed), &prefix).unwrap();
                let text = plan::plan_text(&r.sweep_file_text(&at), &r.path).unwrap();
                // The labels differ: the typed probe's scene carries `run-on` without a variant.
                let unlabelled = |p: &Plan| {
                    let mut jobs = p.jobs.clone();
                    jobs.iter_mut().for_each(|j| j.label.clear());
                    jobs
                };
                assert_eq!(unlabelled(&typed), unlabelled(&text), "{name}");
                assert_eq!(typed.chains, text.chains, "{name}");
                assert_eq!(typed.spec, text.spec, "{name}");
                assert_eq!(typed.content_hash, text.content_hash, "{name}");
            }
        }
    }

    const BASE: &str = r#"
gravity = 1.0
box = { lx = 40.0, lz = 40.0 }
base = { amplitude = 0.1, omega = 1.0 }
species = [{ diameter = 1.0, mass = 1.0, count = 400 }]
restitution = { r11 = 0.9 }
run = { t_end = 100.0, epoch = 10.0 }
"#;

    fn refinement(refine: &str) -> Result<Refinement, RefineError> {
        refine_text(&format!("{BASE}\n[refine]\n{refine}"), Path::new("r.toml"))
    }

    #[test]
    fn a_refused_bracket_value_is_named_by_the_refine_file() {
        // R = 1e9 makes r = 1 - R / (pi N_layers^2) negative.
        let e = refinement(
            "name = \"x\"\nparameter = \"R\"\nbracket = [1.0, 1e9]\ntransition = \"onset\"\n\
             tolerance = 0.1\nmax_jobs = 40",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("`refine.bracket` (R) = 1e9: gives r = "), "{e}");
        assert!(!e.contains("grid."), "{e}");
    }

    #[test]
    fn a_two_rolls_refinement_along_an_unchainable_parameter_names_refine_parameter() {
        let e = refinement(
            "name = \"x\"\nparameter = \"K\"\nbracket = [0.1, 0.2]\ntransition = \"two-rolls\"\n\
             tolerance = 0.1\nmax_jobs = 40",
        )
        .unwrap_err();
        match e {
            RefineError::Value { key, value, .. } => {
                assert_eq!(
                    (key.as_str(), value.as_str()),
                    ("refine.parameter", "\"K\"")
                )
            }
            other => panic!("{other}"),
        }
    }

    #[test]
    fn an_across_axis_moving_the_parameter_is_refused_by_its_across_key() {
        // `r` moves what `R` moves; R comes later in the order of application.
        let e = refinement(
            "name = \"x\"\nparameter = \"R\"\nbracket = [1.0, 2.0]\ntransition = \"onset\"\n\
             tolerance = 0.1\nmax_jobs = 40\nacross = { r = [0.9] }",
        )
        .unwrap_err();
        match e {
            RefineError::Value { key, reason, .. } => {
                assert_eq!(key, "refine.bracket");
                assert!(
                    reason.contains("`refine.across.r` already moves"),
                    "{reason}"
                );
            }
            other => panic!("{other}"),
        }
    }
}
