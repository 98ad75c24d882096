//! `sweep reproduce --quick`: the physics regression test. Every quick claim's verdict must be
//! the one recorded in sweeps/paper/quick/expected.json; a change of verdict names the claim
//! and both verdicts. Also: a rerun on the same database runs nothing and gives the same
//! verdicts, and the report records what it ran on.

use std::collections::BTreeMap;
use std::path::Path;

use sweep::reproduce::report::Reproduction;

use crate::{sweep, SMALL_VIBRATED_SCENE};

fn paper() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/paper")
}

fn reproduce_quick(db: &Path, out: &Path) -> (Reproduction, i32) {
    let o = sweep()
        .args([
            "reproduce",
            "--quick",
            "--jobs",
            "2",
            "--no-figures",
            "--sweeps",
        ])
        .arg(paper())
        .arg("--db")
        .arg(db)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    let text = std::fs::read_to_string(out.join("claims.json"))
        .unwrap_or_else(|e| panic!("no claims.json ({e}); stderr:\n{stderr}"));
    let rep: Reproduction = serde_json::from_str(&text).unwrap();
    (rep, o.status.code().unwrap_or(-1))
}

/// Each quick claim's verdict is the recorded one (the same seeds give the same bits, so a
/// change is a change of the physics or of its measurement, never luck), and every recorded
/// claim is evaluated.
#[test]
fn quick_verdicts_are_the_recorded_ones() {
    let dir = tempfile::tempdir().unwrap();
    let (db, out) = (dir.path().join("q.db"), dir.path().join("out"));
    let (rep, code) = reproduce_quick(&db, &out);
    let expected: BTreeMap<String, String> = serde_json::from_str(
        &std::fs::read_to_string(paper().join("quick/expected.json")).unwrap(),
    )
    .unwrap();
    let got: BTreeMap<String, String> = rep
        .claims
        .iter()
        .map(|c| (c.id.clone(), c.outcome.verdict.name().to_string()))
        .collect();
    let mut changed = Vec::new();
    for (id, want) in &expected {
        match got.get(id) {
            Some(v) if v == want => {}
            Some(v) => changed.push(format!("claim `{id}`: recorded `{want}`, now `{v}`")),
            None => changed.push(format!(
                "claim `{id}`: recorded `{want}`, no longer declared"
            )),
        }
    }
    for id in got.keys().filter(|id| !expected.contains_key(*id)) {
        changed.push(format!(
            "claim `{id}`: no recorded verdict in quick/expected.json"
        ));
    }
    assert!(
        changed.is_empty(),
        "quick verdicts changed:\n{}",
        changed.join("\n")
    );
    assert_eq!(code, 0, "every claim evaluated gives exit code 0");
    assert!(rep.complete());
    assert_eq!(rep.mode, "quick");
    assert_eq!(rep.sweeps.len(), 3);
    assert!(rep.sweeps.iter().all(|s| s.jobs > 0 && s.run_s > 0.0));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for c in &rep.claims {
        assert!(
            md.contains(&format!("`{}`", c.id)),
            "report.md lists {}",
            c.id
        );
    }
    // Run again on the same database: nothing is left to run, the verdicts are the same.
    let (again, code) = reproduce_quick(&db, &out);
    assert_eq!(code, 0);
    let outcomes = |r: &Reproduction| -> Vec<_> {
        r.claims
            .iter()
            .map(|c| (c.id.clone(), c.outcome.clone()))
            .collect()
    };
    assert_eq!(outcomes(&again), outcomes(&rep));
}

/// Every quick file plans, and declares at least one claim.
#[test]
fn quick_files_plan_with_claims() {
    let mut n = 0;
    for e in std::fs::read_dir(paper().join("quick")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let plan = sweep::plan::plan_file(&p).unwrap_or_else(|e| panic!("{e}"));
            assert!(!plan.spec.claim.is_empty(), "{}", p.display());
            n += 1;
        }
    }
    assert!(n >= 3);
}

/// A claim naming a point the sweep does not have is refused when planning, naming the file
/// and the claim (the fixtures of tests/data/bad cover the messages; this runs the command).
#[test]
fn a_claim_on_a_missing_point_is_refused_at_plan_time() {
    let bad = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bad/claim_unknown_point.toml");
    let o = sweep()
        .args(["plan", "--dry-run"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("claim_unknown_point.toml") && err.contains("claim `no-roll`"),
        "{err}"
    );
}

/// A boundary claim reads the refinement's row: the ensemble estimate's 95 % interval where the
/// fit closed one, else only the bracket, and then the verdict is `undecided` with the note
/// "bracket only"; the claim counts as evaluated either way, and the exit code is 0.
#[test]
fn a_boundary_claim_on_a_bracket_alone_is_undecided() {
    let dir = tempfile::tempdir().unwrap();
    let (paper, refine) = (dir.path().join("paper"), dir.path().join("refine"));
    std::fs::create_dir_all(&paper).unwrap();
    std::fs::create_dir_all(&refine).unwrap();
    std::fs::write(
        refine.join("onset.toml"),
        format!(
            "{SMALL_VIBRATED_SCENE}\n[refine]\nname = \"small-onset\"\nparameter = \"R\"\nbracket = [0.5, 20.0]\n\
             log = true\ntransition = \"onset\"\ntolerance = 1.0\nmax_jobs = 12\nt_max = 200.0\n"
        ),
    )
    .unwrap();
    std::fs::write(
        paper.join("small.toml"),
        format!(
            "{SMALL_VIBRATED_SCENE}\n[sweep]\nname = \"small\"\nseeds = [1, 2, 3]\n[grid]\nR = [0.5]\n\
             [[claim]]\nid = \"small-still\"\nfigure = \"-\"\nstatement = \"still at R = 0.5\"\n\
             measure = {{ kind = \"class\", point = {{ at = {{ R = 0.5 }} }}, transition = \"onset\" }}\n\
             expect = {{ equals = \"still\" }}\n\
             [[claim]]\nid = \"small-onset\"\nfigure = \"-\"\nstatement = \"R_c in [0.5, 20]\"\n\
             measure = {{ kind = \"boundary\", refine = \"../refine/onset.toml\", edge = \"onset\" }}\n\
             expect = {{ within = [0.5, 20.0] }}\n"
        ),
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = sweep()
        .args(["reproduce", "--jobs", "2", "--no-figures", "--sweeps"])
        .arg(&paper)
        .arg("--db")
        .arg(dir.path().join("r.db"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{stderr}");
    let rep: Reproduction =
        serde_json::from_str(&std::fs::read_to_string(out.join("claims.json")).unwrap()).unwrap();
    let onset = rep.claims.iter().find(|c| c.id == "small-onset").unwrap();
    assert!(onset.evaluated);
    let (ci, closed): (Option<[f64; 2]>, bool) =
        rusqlite::Connection::open(dir.path().join("r.db"))
            .unwrap()
            .query_row(
                "SELECT ci_lo, ci_hi, ci_open, estimate IS NOT NULL FROM boundaries",
                [],
                |r| {
                    let (lo, hi): (Option<f64>, Option<f64>) = (r.get(0)?, r.get(1)?);
                    let open: Option<String> = r.get(2)?;
                    Ok((
                        lo.zip(hi).map(|(a, b)| [a, b]),
                        r.get::<_, bool>(3)? && open.is_none(),
                    ))
                },
            )
            .unwrap();
    let [lo, hi] = onset.outcome.interval.unwrap();
    let (lo, hi) = (lo.unwrap(), hi.unwrap());
    if closed {
        assert_eq!(
            Some([lo, hi]),
            ci,
            "the claim measures the ensemble's interval"
        );
        assert_ne!(onset.outcome.note.as_deref(), Some("bracket only"));
    } else {
        assert_eq!(onset.outcome.verdict.name(), "undecided");
        assert_eq!(onset.outcome.note.as_deref(), Some("bracket only"));
        assert!(0.5 <= lo && lo < hi && hi <= 20.0, "[{lo}, {hi}]");
    }
    assert_eq!(rep.refinements.len(), 1);
    assert!(rep.refinements[0].jobs >= 2);
    let still = rep.claims.iter().find(|c| c.id == "small-still").unwrap();
    assert!(still.evaluated);
    assert_eq!(still.outcome.seeds, 3);
}
