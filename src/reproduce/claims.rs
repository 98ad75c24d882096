//! The paper's claims as a sweep file's `[[claim]]` tables: the paper's words (`quote`), what is
//! measured (a typed `Measure`) and how it is compared (`Expect`), parsed from the tables that
//! `plan` keeps unread and checked against the sweep's plan before anything runs.
//!
//! A claim is the paper's (`source = "paper"`) only when its quote, a passage of the paper's
//! text, states the finding, and each number of its `expect` is written in that quote or derived
//! in its `note`; otherwise it is the project's (`source = "project"`) and reported apart.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::plan::Plan;

pub use super::expect::{expect_name, Expect, Expected, FieldName, Parity, PointSel, Sign, Trend};
use super::lookup::relative_to;
pub use super::measure::chain::Leg;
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
        if c.source == Source::Paper && c.note.as_deref().is_none_or(|n| n.trim().is_empty()) {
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
