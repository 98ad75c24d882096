//! The raw sweep file (serde, TOML): a base scene in the scene file's own tables, plus
//! `[sweep]`, `[grid]` and `[chain]`. Nothing here is validated; `plan::plan_sweep` does that.

use std::fmt;

use serde::de::{self, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};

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
/// The dimensionless numbers move one physical parameter each (see `plan` module docs).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// Dissipation R = pi (1 - r) N_layers^2: moves `r` (r11) at the realised N_layers.
    #[serde(rename = "R", default, skip_serializing_if = "Option::is_none")]
    pub big_r: Option<Axis>,
    /// Froude F_r = 2 g L_z / (A omega)^2: moves `g` at fixed L_z, A, omega.
    #[serde(rename = "F_r", default, skip_serializing_if = "Option::is_none")]
    pub froude: Option<Axis>,
    /// Knudsen K = 2 / (sqrt(pi) N_layers): moves N at fixed L_x (and fixed chi).
    #[serde(rename = "K", default, skip_serializing_if = "Option::is_none")]
    pub knudsen: Option<Axis>,
    /// Composition chi = N_2 / N: moves N_2 at fixed N (needs two `[[species]]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chi: Option<Axis>,
    /// Restitution r11 of species 1 (r of a monodisperse gas).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r: Option<Axis>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r22: Option<Axis>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r12: Option<Axis>,
    /// Gravity g.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub g: Option<Axis>,
    /// Total number of disks N (chi kept).
    #[serde(rename = "N", default, skip_serializing_if = "Option::is_none")]
    pub n: Option<Axis>,
    #[serde(rename = "L_x", default, skip_serializing_if = "Option::is_none")]
    pub lx: Option<Axis>,
    #[serde(rename = "L_z", default, skip_serializing_if = "Option::is_none")]
    pub lz: Option<Axis>,
    /// Base amplitude A.
    #[serde(rename = "A", default, skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<Axis>,
    /// Base angular frequency omega.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub omega: Option<Axis>,
    /// Diameter and mass of species 2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma2: Option<Axis>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass2: Option<Axis>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_restitution: Option<Axis>,
    /// Temperature of a thermal base.
    #[serde(rename = "T_base", default, skip_serializing_if = "Option::is_none")]
    pub base_temperature: Option<Axis>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_end: Option<Axis>,
    /// Start and end of the averaging window `observe.window`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window_start: Option<Axis>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window_end: Option<Axis>,
    /// Anything else (boundaries, observables, laws): a list of partial scene files, each
    /// merged table by table into the base scene, e.g. `[{ box = { lateral = "periodic" } }]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variants: Option<Vec<toml::Table>>,
}

/// `[chain]`: a hysteresis chain along one parameter. Each job starts from the previous one's
/// final state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainSpec {
    /// `r`, `g`, `chi`, or `R` / `F_r` (which move `r` / `g`).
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

impl Axis {
    /// The values in order. A range of n steps has n points including both ends.
    pub fn values(&self) -> Result<Vec<f64>, String> {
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
