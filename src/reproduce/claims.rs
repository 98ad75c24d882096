//! The paper's claims as a sweep file's `[[claim]]` tables: the paper's words (`quote`), what is
//! measured (a typed `Measure`) and how it is compared (`Expect`), parsed from the tables that
//! `plan` keeps unread and checked against the sweep's plan before anything runs.
//!
//! A claim is the paper's (`source = "paper"`) only when its quote, a passage of the paper's
//! text, states the finding, and each number of its `expect` is written in that quote or derived
//! in its `note`; otherwise it is the project's (`source = "project"`) and reported apart.

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::observe::Class;
use crate::plan::{AxisId, Plan, PlannedJob};
use crate::refine::{self, Refinement};

pub use super::measure::chain::Leg;
use super::measure::KeyError;
pub use super::measure::Measure;

/// The paper's figures, numbered as the paper numbers them (in the order of its `\label`s).
pub const PAPER_FIGURES: u32 = 12;
/// The paper's sections a claim with no figure may name instead.
pub const PAPER_SECTIONS: [&str; 5] = ["II", "III", "IV", "V", "VI"];

/// Whose a claim is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Source {
    /// The paper states it: the quote says so, and every number compared is in the quote or
    /// derived in the note from the paper's parameters.
    #[default]
    Paper,
    /// This project's own finding or number, tested beside the paper's.
    Project,
}

impl Source {
    pub fn name(self) -> &'static str {
        match self {
            Source::Paper => "paper",
            Source::Project => "project",
        }
    }
}

/// One claim as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClaimSpec {
    /// Unique among the paper's files, e.g. `fig2-one-roll`.
    pub id: String,
    /// The paper's figure, 1-12 as the paper numbers them, or a section (`V`).
    pub figure: String,
    /// The finding, in this project's words.
    pub statement: String,
    /// The paper's own words that state the finding, verbatim (a passage of its text once runs
    /// of whitespace are collapsed).
    pub quote: String,
    #[serde(default)]
    pub source: Source,
    /// How this project's protocol or measure differs from the paper's, where it does: a
    /// disagreement is then one of method, not of physics.
    #[serde(default)]
    pub difference: Option<String>,
    pub measure: Measure,
    pub expect: Expect,
    /// Where the comparison's numbers come from.
    #[serde(default)]
    pub note: Option<String>,
}

/// A point of the sweep: its grid coordinates (as written in `[grid]`), and where the sweep has
/// them, its variant (index into `grid.variants`) and chain step (0-based). Every seed of the
/// point is used.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointSel {
    #[serde(default)]
    pub at: BTreeMap<String, f64>,
    #[serde(default)]
    pub variant: Option<usize>,
    #[serde(default)]
    pub step: Option<usize>,
}

/// A field a correlation is taken of.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FieldName {
    /// The number density of species 1.
    Density,
    /// The granular temperature of species 1.
    Temperature,
    /// The number density of all species.
    TotalDensity,
    /// The vertical component of the mass-weighted mean velocity (positive upwards).
    VerticalVelocity,
    /// |gamma - 1|, gamma = n_2 / n_1: how far a cell is from the mixture's even composition.
    Segregation,
}

/// An expected count or class.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Expected {
    Count(i64),
    Class(Class),
}

/// The sign a value is expected to have.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sign {
    Negative,
    Positive,
}

/// Whether a count is expected even or odd.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Parity {
    Even,
    Odd,
}

/// The shape a sequence of intervals is expected to have.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Trend {
    Increasing,
    Decreasing,
    NonMonotone,
}

/// How a claim compares what was measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum Expect {
    /// A count or class, by majority of at least `MIN_SEEDS` seeds.
    Equals(Expected),
    /// A count of at least this, by majority of at least `MIN_SEEDS` seeds.
    AtLeast(i64),
    /// A count's parity, by majority of at least `MIN_SEEDS` seeds.
    Parity(Parity),
    /// The sign of a value with an uncertainty (decided at 2 standard errors).
    Sign(Sign),
    /// A value above a threshold.
    Above(f64),
    /// A value below a threshold.
    Below(f64),
    /// A value (at 2 standard errors) or an interval inside [lo, hi].
    Within([f64; 2]),
    /// An interval that contains the paper's value.
    Contains(f64),
    /// A sequence of intervals ordered so.
    Trend(Trend),
    /// A sequence of intervals that is not constant: two of them disjoint (it disagrees when
    /// all of them lie within this span of each other).
    Changes(f64),
}

/// Why a claim is refused. Each message names the file, the claim and the key.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("`{path}`: claim `{id}`: `{key}`: {reason}")]
pub struct ClaimError {
    pub path: PathBuf,
    pub id: String,
    pub key: String,
    pub reason: String,
}

/// The refine files `claims` name, relative to the current directory (`plan` is the file that
/// declares them).
pub fn refine_paths(plan: &Plan, claims: &[ClaimSpec]) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = Vec::new();
    for c in claims {
        for rel in c.measure.kind().refines() {
            let p = relative_to(&plan.path, rel);
            if !out.contains(&p) {
                out.push(p);
            }
        }
    }
    out
}

fn relative_to(file: &Path, rel: &str) -> PathBuf {
    file.parent().unwrap_or(Path::new(".")).join(rel)
}

/// Reads the `[[claim]]` tables of a plan's file and checks every claim against the plan: the
/// points, axes, chains and boundaries it names exist, the comparison fits the measure, the
/// figure is one of the paper's, and a paper's claim writes each number it compares in its
/// quote (or says in its note where the number comes from).
pub fn parse(plan: &Plan) -> Result<Vec<ClaimSpec>, ClaimError> {
    let mut ids = HashSet::new();
    let mut out = Vec::with_capacity(plan.spec.claim.len());
    for (k, table) in plan.spec.claim.iter().enumerate() {
        let id = table
            .get("id")
            .and_then(|v| v.as_str())
            .map_or_else(|| format!("#{}", k + 1), str::to_string);
        let c: ClaimSpec = table
            .clone()
            .try_into()
            .map_err(|e: toml::de::Error| ClaimError {
                path: plan.path.clone(),
                id: id.clone(),
                key: "claim".into(),
                reason: e.message().to_string(),
            })?;
        let err = |key: &str, reason: String| ClaimError {
            path: plan.path.clone(),
            id: c.id.clone(),
            key: key.into(),
            reason,
        };
        if c.id.is_empty()
            || !c
                .id
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || ch == '-' || ch == '.')
        {
            return Err(err(
                "id",
                "allowed: letters, digits, `-` and `.`, at least one".into(),
            ));
        }
        if !ids.insert(c.id.clone()) {
            return Err(err("id", "appears twice in this file".into()));
        }
        check_figure(&c.figure).map_err(|r| err("figure", r))?;
        if normalise(&c.quote).is_empty() {
            return Err(err(
                "quote",
                "empty: a claim quotes the paper's words".into(),
            ));
        }
        check_expect(&c.measure, &c.expect).map_err(|r| err("expect", r))?;
        if c.source == Source::Paper && c.note.as_deref().map_or(true, |n| n.trim().is_empty()) {
            if let Some(x) = expect_numbers(&c.expect)
                .into_iter()
                .find(|x| !quote_has_number(&c.quote, *x))
            {
                return Err(err(
                    "expect",
                    format!(
                        "{x} is not written in the quote: derive it in `note`, or make the \
                         claim `source = \"project\"`"
                    ),
                ));
            }
        }
        c.measure
            .kind()
            .check(plan, &c.expect)
            .map_err(|(k, r)| err(&k, r))?;
        out.push(c);
    }
    Ok(out)
}

fn check_figure(figure: &str) -> Result<(), String> {
    let ok = match figure.parse::<u32>() {
        Ok(n) => (1..=PAPER_FIGURES).contains(&n),
        Err(_) => PAPER_SECTIONS.contains(&figure),
    };
    if ok {
        Ok(())
    } else {
        Err(format!(
            "\"{figure}\": allowed the paper's figures 1-{PAPER_FIGURES} or its sections {}",
            PAPER_SECTIONS.join(", ")
        ))
    }
}

/// Text with every run of whitespace made one space, trimmed: how a quote is found in the
/// paper whatever its line breaks.
pub fn normalise(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Whether `quote` is a passage of `paper` (both normalised).
pub fn quoted_in(paper: &str, quote: &str) -> bool {
    let q = normalise(quote);
    !q.is_empty() && normalise(paper).contains(&q)
}

/// The claims whose quote is not a passage of the paper's text, as errors naming them.
pub fn misquoted(path: &Path, claims: &[ClaimSpec], paper: &str) -> Vec<ClaimError> {
    claims
        .iter()
        .filter(|c| !quoted_in(paper, &c.quote))
        .map(|c| ClaimError {
            path: path.into(),
            id: c.id.clone(),
            key: "quote".into(),
            reason: format!("\"{}\" is not in the paper's text", normalise(&c.quote)),
        })
        .collect()
}

/// The numbers a comparison names.
fn expect_numbers(e: &Expect) -> Vec<f64> {
    match e {
        Expect::Equals(Expected::Count(n)) | Expect::AtLeast(n) => vec![*n as f64],
        Expect::Above(x) | Expect::Below(x) | Expect::Contains(x) | Expect::Changes(x) => {
            vec![*x]
        }
        Expect::Within([a, b]) => vec![*a, *b],
        Expect::Equals(Expected::Class(_))
        | Expect::Parity(_)
        | Expect::Sign(_)
        | Expect::Trend(_) => vec![],
    }
}

/// Whether `x` is written in the quote, as a number (`32`, `0.12`, `$R=159$`) or, for a small
/// count, as a word (`five`, `two`).
fn quote_has_number(quote: &str, x: f64) -> bool {
    const WORDS: [&str; 11] = [
        "zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
    ];
    let q = normalise(quote).to_lowercase();
    let numbers = q
        .split(|ch: char| !(ch.is_ascii_digit() || ch == '.'))
        .filter_map(|t| t.trim_end_matches('.').parse::<f64>().ok());
    let as_word = (x.fract() == 0.0 && (0.0..=10.0).contains(&x)).then(|| WORDS[x as usize]);
    numbers.into_iter().any(|n| n == x)
        || as_word.is_some_and(|w| {
            q.split(|ch: char| !ch.is_ascii_alphabetic())
                .any(|t| t == w)
        })
}

fn check_expect(m: &Measure, e: &Expect) -> Result<(), String> {
    if let Expect::Within([lo, hi]) = e {
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(format!("within = [{lo}, {hi}]: allowed finite lo < hi"));
        }
    }
    if let Expect::Changes(span) = e {
        if !(span.is_finite() && *span > 0.0) {
            return Err(format!("changes = {span}: allowed a finite span > 0"));
        }
    }
    let k = m.kind();
    if k.accepts(e) {
        Ok(())
    } else {
        Err(format!(
            "{} cannot compare a `{}` measure (it takes {})",
            expect_name(e),
            k.name(),
            k.takes()
        ))
    }
}

/// The measure's `kind`, as written.
pub fn measure_name(m: &Measure) -> &'static str {
    m.kind().name()
}

pub fn expect_name(e: &Expect) -> String {
    match e {
        Expect::Equals(Expected::Count(n)) => format!("equals = {n}"),
        Expect::Equals(Expected::Class(c)) => format!("equals = \"{}\"", c.name()),
        Expect::Sign(_) => "sign".into(),
        Expect::Parity(_) => "parity".into(),
        Expect::AtLeast(n) => format!("at-least = {n}"),
        Expect::Above(_) => "above".into(),
        Expect::Below(_) => "below".into(),
        Expect::Within(_) => "within".into(),
        Expect::Contains(_) => "contains".into(),
        Expect::Trend(_) => "trend".into(),
        Expect::Changes(_) => "changes".into(),
    }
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
                    .map_or(true, |l| j.label.contains(&format!("{l}, seed = ")))
                && point
                    .step
                    .map_or(true, |s| j.chain.is_some_and(|(_, p)| p == s))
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
