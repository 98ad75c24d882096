//! The quick reproduction's record (`sweeps/paper/quick/expected.json`): each claim's verdict
//! and, where it measures one, its value and error. A later run must give the same verdicts and
//! values within their errors: the same code gives the same bits, and a change that moves a
//! trajectory (a speed-up, another rounding) must leave the statistics where they were.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::verdict::Verdict;
use super::ClaimResult;

/// One claim as recorded.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Recorded {
    pub verdict: Verdict,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub err: Option<f64>,
}

/// Every quick claim's record, by id.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Record(pub BTreeMap<String, Recorded>);

/// Standard errors (of the difference) within which a value is as recorded.
pub const Z_SAME: f64 = 2.0;

impl Record {
    pub fn read(path: &Path) -> anyhow::Result<Record> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("reading the record `{}`: {e}", path.display()))?;
        serde_json::from_str(&text)
            .map_err(|e| anyhow::anyhow!("the record `{}`: {e}", path.display()))
    }

    /// The record of these results.
    pub fn of(claims: &[ClaimResult]) -> Record {
        Record(
            claims
                .iter()
                .map(|c| {
                    let r = Recorded {
                        verdict: c.outcome.verdict,
                        value: c.outcome.value,
                        err: c.outcome.err,
                    };
                    (c.id.clone(), r)
                })
                .collect(),
        )
    }
}

/// How `claims` differ from the record, a line each naming the claim: a verdict changed, a value
/// moved by more than `Z_SAME` standard errors of the difference (exactly, where neither has an
/// error), a claim missing from either.
pub fn differences(record: &Record, claims: &[ClaimResult]) -> Vec<String> {
    let mut out = Vec::new();
    for c in claims {
        let Some(r) = record.0.get(&c.id) else {
            out.push(format!("claim `{}`: not in the record", c.id));
            continue;
        };
        if r.verdict != c.outcome.verdict {
            out.push(format!(
                "claim `{}`: recorded `{}`, now `{}` ({})",
                c.id,
                r.verdict.name(),
                c.outcome.verdict.name(),
                c.outcome.measured
            ));
        }
        match (r.value, c.outcome.value) {
            (None, None) => {}
            (Some(a), Some(b)) => {
                let e =
                    (r.err.unwrap_or(0.0).powi(2) + c.outcome.err.unwrap_or(0.0).powi(2)).sqrt();
                let same = if e > 0.0 {
                    (a - b).abs() <= Z_SAME * e
                } else {
                    a == b
                };
                if !same {
                    out.push(format!(
                        "claim `{}`: recorded value {a} +- {}, now {b} +- {}",
                        c.id,
                        r.err.unwrap_or(0.0),
                        c.outcome.err.unwrap_or(0.0)
                    ));
                }
            }
            (a, b) => out.push(format!("claim `{}`: recorded value {a:?}, now {b:?}", c.id)),
        }
    }
    for id in record.0.keys() {
        if !claims.iter().any(|c| &c.id == id) {
            out.push(format!("claim `{id}`: recorded, no longer declared"));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::claims::{Expect, Source};
    use crate::reproduce::verdict::Outcome;

    fn result(id: &str, verdict: Verdict, value: Option<(f64, f64)>) -> ClaimResult {
        ClaimResult {
            id: id.into(),
            figure: "2".into(),
            file: "f.toml".into(),
            statement: "s".into(),
            quote: "q".into(),
            source: Source::Paper,
            difference: None,
            expect: Expect::Above(0.0),
            outcome: Outcome {
                verdict,
                measured: "m".into(),
                value: value.map(|v| v.0),
                err: value.map(|v| v.1),
                interval: None,
                seeds: 3,
                note: None,
                split: false,
            },
            evaluated: true,
        }
    }

    #[test]
    fn a_record_holds_its_own_results() {
        let claims = vec![
            result("a", Verdict::Agrees, Some((1.0, 0.1))),
            result("b", Verdict::Disagrees, None),
        ];
        let rec = Record::of(&claims);
        assert!(differences(&rec, &claims).is_empty());
        let text = serde_json::to_string(&rec).unwrap();
        assert_eq!(serde_json::from_str::<Record>(&text).unwrap(), rec);
    }

    #[test]
    fn a_changed_verdict_or_a_moved_value_is_named() {
        let rec = Record::of(&[
            result("a", Verdict::Agrees, Some((1.0, 0.1))),
            result("b", Verdict::Agrees, None),
            result("gone", Verdict::Agrees, None),
        ]);
        // Within 2 errors of the difference (0.1 * sqrt 2 each side): as recorded.
        let near = vec![
            result("a", Verdict::Agrees, Some((1.28, 0.1))),
            result("b", Verdict::Agrees, None),
            result("gone", Verdict::Agrees, None),
        ];
        assert!(differences(&rec, &near).is_empty());
        let far = vec![
            result("a", Verdict::Agrees, Some((1.3, 0.1))),
            result("b", Verdict::Disagrees, None),
            result("new", Verdict::Agrees, None),
        ];
        let d = differences(&rec, &far);
        assert_eq!(d.len(), 4, "{d:?}");
        assert!(
            d[0].contains("`a`") && d[0].contains("recorded value 1"),
            "{d:?}"
        );
        assert!(d[1].contains("`b`") && d[1].contains("recorded `agrees`, now `disagrees`"));
        assert!(d[2].contains("`new`") && d[2].contains("not in the record"));
        assert!(d[3].contains("`gone`") && d[3].contains("no longer declared"));
    }
}
