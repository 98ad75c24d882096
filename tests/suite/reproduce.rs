//! `sweep reproduce --quick`: the physics regression test. Every quick claim's verdict must be
//! the one recorded in sweeps/paper/quick/expected.json; a change of verdict names the claim
//! and both verdicts. Also: a rerun on the same database runs nothing and gives the same
//! verdicts, and the report records what it ran on.

use std::path::Path;

use sweep::reproduce::report::Reproduction;

use crate::{sweep, SMALL_VIBRATED_SCENE};

fn paper() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/paper")
}

/// `sweep reproduce --quick` over the sweep files of `sweeps`: the report, the exit code and
/// stderr.
fn reproduce_quick(sweeps: &Path, db: &Path, out: &Path) -> (Reproduction, (i32, String)) {
    let o = sweep()
        .args([
            "reproduce",
            "--quick",
            "--jobs",
            "2",
            "--no-figures",
            "--sweeps",
        ])
        .arg(sweeps)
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
    (rep, (o.status.code().unwrap_or(-1), stderr.into_owned()))
}

/// Each quick claim's verdict and value are the recorded ones (the same seeds give the same
/// bits, so a change is a change of the physics or of its measurement, never luck): the
/// command itself compares them with sweeps/paper/quick/expected.json and exits 0. A record
/// that differs makes it exit 6, naming the claim.
#[test]
fn quick_verdicts_are_the_recorded_ones() {
    let dir = tempfile::tempdir().unwrap();
    let (db, out) = (dir.path().join("q.db"), dir.path().join("out"));
    let (rep, code) = reproduce_quick(&paper(), &db, &out);
    assert_eq!(
        code.0, 0,
        "the quick reproduction differs from its record:\n{}",
        code.1
    );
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
    let (again, code) = reproduce_quick(&paper(), &db, &out);
    assert_eq!(code.0, 0, "{}", code.1);
    let outcomes = |r: &Reproduction| -> Vec<_> {
        r.claims
            .iter()
            .map(|c| (c.id.clone(), c.outcome.clone()))
            .collect()
    };
    assert_eq!(outcomes(&again), outcomes(&rep));
    // The same files beside a record with one verdict and one value changed: exit 6, each named.
    let copy = dir.path().join("sweeps");
    std::fs::create_dir_all(copy.join("quick")).unwrap();
    for e in std::fs::read_dir(paper().join("quick")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, copy.join("quick").join(p.file_name().unwrap())).unwrap();
    }
    let mut record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(copy.join("quick/expected.json")).unwrap())
            .unwrap();
    record["fig2-one-roll"]["verdict"] = "disagrees".into();
    record["fig8-no-segregation"]["value"] = 0.5.into();
    std::fs::write(copy.join("quick/expected.json"), record.to_string()).unwrap();
    let (_, code) = reproduce_quick(&copy, &db, &out);
    assert_eq!(code.0, 6, "{}", code.1);
    assert!(
        code.1
            .contains("claim `fig2-one-roll`: recorded `disagrees`, now `agrees`"),
        "{}",
        code.1
    );
    assert!(
        code.1
            .contains("claim `fig8-no-segregation`: recorded value 0.5"),
        "{}",
        code.1
    );
}

/// Every quick file plans, and declares at least one claim.
#[test]
fn quick_files_plan_with_claims() {
    let mut n = 0;
    for e in std::fs::read_dir(paper().join("quick")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let c = sweep::reproduce::ClaimedPlan::read(&p).unwrap_or_else(|e| panic!("{e}"));
            assert!(!c.claims.is_empty(), "{}", p.display());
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
             [[claim]]\nid = \"small-still\"\nfigure = \"2\"\nstatement = \"still at R = 0.5\"\n\
             quote = \"At $R=0.64$ one observes the absence of convection\"\n\
             measure = {{ kind = \"class\", point = {{ at = {{ R = 0.5 }} }}, transition = \"onset\" }}\n\
             expect = {{ equals = \"still\" }}\n\
             [[claim]]\nid = \"small-onset\"\nfigure = \"2\"\nstatement = \"R_c in [0.5, 20]\"\n\
             quote = \"convection rolls appear with increasing inelasticity\"\nsource = \"project\"\n\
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
