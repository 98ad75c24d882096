//! The raw sweep file (serde, TOML): a base scene in the scene file's own tables, plus
//! `[sweep]`, `[grid]` and `[chain]`. `[[claim]]` tables are kept as written, unread: the plan
//! knows nothing of claims (`reproduce::claims` parses them). Nothing here is validated;
//! `plan::plan_text` does that.

use std::fmt;

use serde::de::{self, MapAccess, SeqAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::axes::{AxisId, GRID_KEYS, VARIANTS};

use crate::config::{BaseSpec, BoxSpec, InitSpec, RestitutionSpec, RunSpec, SpeciesSpec};
use crate::observe::ObservablesSpec;

/// A sweep file as written. The scene tables (`box`, `gravity`, `base`, `species`,
/// `restitution`, `init`, `run`, `observe`) are those of a scene file; with `scene = "path"`
/// they are read from that file (relative to the sweep file) and any table given here replaces
/// the one of the same name there.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// A base scene file, relative to this file.
    #[serde(default)]
    pub scene: Option<String>,
    #[serde(default)]
    pub gravity: Option<f64>,
    pub sweep: SweepSection,
    #[serde(rename = "box", default)]
    pub box_: Option<BoxSpec>,
    #[serde(default)]
    pub base: Option<BaseSpec>,
    #[serde(default)]
    pub species: Option<Vec<SpeciesSpec>>,
    #[serde(default)]
    pub restitution: Option<RestitutionSpec>,
    #[serde(default)]
    pub init: Option<InitSpec>,
    #[serde(default)]
    pub run: Option<RunSpec>,
    #[serde(default)]
    pub observe: Option<ObservablesSpec>,
    #[serde(default)]
    pub grid: GridSpec,
    #[serde(default)]
    pub chain: Option<ChainSpec>,
    /// `[[claim]]` tables, opaque here: `reproduce::claims::parse` reads and checks them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub claim: Vec<toml::Table>,
}

/// `[sweep]`: the sweep's name and its seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSection {
    pub name: String,
    #[serde(default)]
    pub description: Option<String>,
    /// Explicit seeds; every point runs once per seed.
    #[serde(default)]
    pub seeds: Option<Vec<u64>>,
    /// Or a number of replicas, with seeds `init.seed`, `init.seed + 1`, ...
    #[serde(default)]
    pub replicas: Option<u64>,
}

/// `[grid]`: the axes of the sweep. Every axis is a list `[a, b, c]`, a single number, or a
/// range `{ from = a, to = b, steps = n, log = false }` (n points including both ends).
/// The axes and their names are those of `axes::AXES`; the dimensionless numbers move one
/// physical parameter each (see `plan` module docs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GridSpec {
    /// The axes given, in the order of `axes::AXES` (the order they are applied in).
    pub axes: Vec<(AxisId, Axis)>,
    /// Anything else (boundaries, observables, laws): a list of partial scene files, each
    /// merged table by table into the base scene, e.g. `[{ box = { lateral = "periodic" } }]`.
    pub variants: Option<Vec<toml::Table>>,
}

impl GridSpec {
    /// The values of the axis named `name` (one of `axes::AXES`), if it is given.
    pub fn axis(&self, name: &str) -> Option<&Axis> {
        let id = AxisId::by_name(name)?;
        self.axes.iter().find(|(k, _)| *k == id).map(|(_, a)| a)
    }

    /// Sets the axis named `name`; an error for a name that is not an axis.
    pub fn set_axis(&mut self, name: &str, axis: Axis) -> Result<(), String> {
        let id = AxisId::by_name(name).ok_or_else(|| {
            format!(
                "`{name}` is not a grid axis; the axes are {}",
                GRID_KEYS.join(", ")
            )
        })?;
        match self.axes.iter_mut().find(|(k, _)| *k == id) {
            Some((_, a)) => *a = axis,
            None => {
                self.axes.push((id, axis));
                self.axes.sort_by_key(|(k, _)| *k);
            }
        }
        Ok(())
    }
}

impl Serialize for GridSpec {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(None)?;
        for (id, axis) in &self.axes {
            map.serialize_entry(id.name(), axis)?;
        }
        if let Some(v) = &self.variants {
            map.serialize_entry(VARIANTS, v)?;
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for GridSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<GridSpec, D::Error> {
        struct GridVisitor;
        impl<'de> Visitor<'de> for GridVisitor {
            type Value = GridSpec;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a table of grid axes")
            }
            fn visit_map<M: MapAccess<'de>>(self, mut map: M) -> Result<GridSpec, M::Error> {
                let mut grid = GridSpec::default();
                while let Some(key) = map.next_key::<String>()? {
                    if key == VARIANTS {
                        grid.variants = Some(map.next_value()?);
                        continue;
                    }
                    let id = AxisId::by_name(&key)
                        .ok_or_else(|| de::Error::unknown_field(&key, &GRID_KEYS))?;
                    if grid.axes.iter().any(|(k, _)| *k == id) {
                        return Err(de::Error::duplicate_field(id.name()));
                    }
                    grid.axes.push((id, map.next_value()?));
                }
                grid.axes.sort_by_key(|(k, _)| *k);
                Ok(grid)
            }
        }
        d.deserialize_map(GridVisitor)
    }
}

/// `[chain]`: a hysteresis chain along one parameter. Each job starts from the previous one's
/// final state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainSpec {
    /// The name of an axis a chain may step (`axes::AxisDef::chain`).
    pub parameter: String,
    pub values: Axis,
    /// Run the values in order, then back again without repeating the turning point.
    #[serde(default)]
    pub both_directions: bool,
}

/// The values of one axis.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Axis {
    List(Vec<f64>),
    Range {
        from: f64,
        to: f64,
        steps: u32,
        log: bool,
    },
}

/// The most points one axis (or a chain) may have.
pub const MAX_AXIS_POINTS: usize = 10_000;

impl Axis {
    /// The number of points, without computing them.
    pub fn points(&self) -> usize {
        match self {
            Axis::List(v) => v.len(),
            Axis::Range { steps, .. } => *steps as usize,
        }
    }

    /// The values in order. A range of n steps has n points including both ends; at most
    /// `MAX_AXIS_POINTS`, checked before any is computed.
    pub fn values(&self) -> Result<Vec<f64>, String> {
        if self.points() > MAX_AXIS_POINTS {
            return Err(format!(
                "{} points: allowed at most {MAX_AXIS_POINTS} on one axis (split the sweep \
                 into several files)",
                self.points()
            ));
        }
        match *self {
            Axis::List(ref v) => {
                if v.is_empty() {
                    return Err("an empty list".into());
                }
                Ok(v.clone())
            }
            Axis::Range {
                from,
                to,
                steps,
                log,
            } => {
                if steps == 0 {
                    return Err("`steps` = 0 (a range needs at least 1 step)".into());
                }
                if !(from.is_finite() && to.is_finite()) {
                    return Err(format!("a non-finite range {from} to {to}"));
                }
                if log && !(from > 0.0 && to > 0.0) {
                    return Err(format!(
                        "a log range from {from} to {to} (both ends must be > 0)"
                    ));
                }
                if steps == 1 {
                    return Ok(vec![from]);
                }
                let n = steps as usize;
                Ok((0..n)
                    .map(|i| {
                        if i == 0 {
                            return from;
                        }
                        if i == n - 1 {
                            return to;
                        }
                        let f = i as f64 / (n - 1) as f64;
                        if log {
                            (from.ln() + f * (to.ln() - from.ln())).exp()
                        } else {
                            from + f * (to - from)
                        }
                    })
                    .collect())
            }
        }
    }
}

impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self {
            Axis::List(v) => write!(f, "{v:?}"),
            Axis::Range {
                from,
                to,
                steps,
                log,
            } => {
                write!(
                    f,
                    "{{ from = {from}, to = {to}, steps = {steps}, log = {log} }}"
                )
            }
        }
    }
}

impl<'de> Deserialize<'de> for Axis {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Axis, D::Error> {
        struct AxisVisitor;
        impl<'de> Visitor<'de> for AxisVisitor {
            type Value = Axis;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number, a list of numbers, or a range { from, to, steps, log }")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Axis, E> {
                Ok(Axis::List(vec![v]))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Axis, E> {
                Ok(Axis::List(vec![v as f64]))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Axis, E> {
                Ok(Axis::List(vec![v as f64]))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Axis, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = seq.next_element::<Number>()? {
                    v.push(x.0);
                }
                Ok(Axis::List(v))
            }
            fn visit_map<M: MapAccess<'de>>(self, mut map: M) -> Result<Axis, M::Error> {
                let (mut from, mut to, mut steps, mut log) = (None, None, None, false);
                while let Some(key) = map.next_key::<String>()? {
                    match key.as_str() {
                        "from" => from = Some(map.next_value::<Number>()?.0),
                        "to" => to = Some(map.next_value::<Number>()?.0),
                        "steps" => steps = Some(map.next_value::<u32>()?),
                        "log" => log = map.next_value::<bool>()?,
                        other => {
                            return Err(de::Error::unknown_field(
                                other,
                                &["from", "to", "steps", "log"],
                            ))
                        }
                    }
                }
                Ok(Axis::Range {
                    from: from.ok_or_else(|| de::Error::missing_field("from"))?,
                    to: to.ok_or_else(|| de::Error::missing_field("to"))?,
                    steps: steps.ok_or_else(|| de::Error::missing_field("steps"))?,
                    log,
                })
            }
        }
        d.deserialize_any(AxisVisitor)
    }
}

/// A TOML integer or float, as f64.
struct Number(f64);

impl<'de> Deserialize<'de> for Number {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Number, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Number;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Number, E> {
                Ok(Number(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Number, E> {
                Ok(Number(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Number, E> {
                Ok(Number(v as f64))
            }
        }
        d.deserialize_any(V)
    }
}
