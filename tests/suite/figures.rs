//! `sweep plot` end to end: a tiny database from tiny sweeps (tests/data/figures_*.toml), then
//! every figure kind drawn from it, and the SVGs checked for what they must show.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::sweep;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn ok(cmd: &mut Command) -> String {
    let out = cmd.output().expect("run sweep");
    assert!(
        out.status.success(),
        "{cmd:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// A database holding the two tiny sweeps, run to completion, and the figures drawn from it.
struct Drawn {
    _dir: tempfile::TempDir,
    db: PathBuf,
    out: PathBuf,
    listing: String,
}

fn drawn() -> Drawn {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("f.db");
    let out = dir.path().join("figs");
    ok(sweep()
        .arg("run")
        .arg(data("figures_grid.toml"))
        .arg(data("figures_chain.toml"))
        .arg("--db")
        .arg(&db)
        .args(["--jobs", "2", "-q"]));
    let listing = ok(sweep()
        .arg("plot")
        .arg("--db")
        .arg(&db)
        .arg("--out")
        .arg(&out)
        .args(["--format", "both", "-q"]));
    Drawn {
        _dir: dir,
        db,
        out,
        listing,
    }
}

fn svg(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Elements whose `class` attribute is exactly `class`.
fn count_class(doc: &roxmltree::Document, class: &str) -> usize {
    doc.descendants()
        .filter(|n| n.attribute("class") == Some(class))
        .count()
}

fn sql_count(db: &Path, sql: &str) -> i64 {
    let c = rusqlite::Connection::open(db).unwrap();
    c.query_row(sql, [], |r| r.get(0)).unwrap()
}

#[test]
fn plot_writes_every_figure_kind_as_svg_and_png() {
    let d = drawn();
    let kinds = [
        "velocity",
        "density",
        "density1",
        "temperature",
        "temperature-ratio",
        "density-ratio",
        "snapshot",
        "phi-time",
        "phi-vs",
        "phase-diagram",
        "hysteresis",
        "phi-vs-reff",
    ];
    for kind in kinds {
        for ext in ["svg", "png"] {
            let found = d.listing.lines().any(|l| {
                let mut w = l.split_whitespace();
                w.next() == Some(kind) && l.ends_with(&format!(".{ext}"))
            });
            assert!(found, "no {kind} .{ext} in the listing:\n{}", d.listing);
        }
    }
    for line in d.listing.lines() {
        let path = PathBuf::from(line.split_whitespace().last().unwrap());
        let bytes = std::fs::read(&path).unwrap();
        if path.extension().unwrap() == "png" {
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
        } else {
            roxmltree::Document::parse(std::str::from_utf8(&bytes).unwrap())
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        }
    }
}

#[test]
fn svgs_show_what_the_database_holds() {
    let d = drawn();
    let dir = d.out.join("figures-grid");

    // One arrow per unmasked cell of the stored velocity field.
    let job = 1;
    let fields: serde_json::Value = serde_json::from_str(
        &rusqlite::Connection::open(&d.db)
            .unwrap()
            .query_row(
                "SELECT fields_json FROM measurements WHERE job_id = ?1",
                [job],
                |r| r.get::<_, String>(0),
            )
            .unwrap(),
    )
    .unwrap();
    let unmasked = fields["velocity"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|v| !v.is_null())
        .count();
    assert!(unmasked > 0);
    let text = svg(&dir.join(format!("velocity-job{job}.svg")));
    let doc = roxmltree::Document::parse(&text).unwrap();
    assert_eq!(count_class(&doc, "arrow"), unmasked);
    assert!(text.contains("v_max"), "the normalisation is stated");
    assert!(text.contains("F_r"), "the parameters are in the title");

    // The snapshot draws every disk of the final state; a mixture has two species in its legend.
    let text = svg(&dir.join(format!("snapshot-job{job}.svg")));
    let doc = roxmltree::Document::parse(&text).unwrap();
    let n = sql_count(&d.db, "SELECT n FROM jobs WHERE id = 1");
    assert_eq!(count_class(&doc, "disk") as i64, n);

    // Phi against R: error bars on the seeds' mean, one series per (F_r, chi).
    let text = svg(&dir.join("phi-vs-R.svg"));
    let doc = roxmltree::Document::parse(&text).unwrap();
    assert!(count_class(&doc, "errorbar") >= 4, "error bars drawn");
    assert_eq!(count_class(&doc, "series"), 4, "2 F_r x 2 chi series");

    // The phase diagram: one marker per (F_r, R) point, named by the roll count.
    let text = svg(&dir.join("phase-diagram.svg"));
    let doc = roxmltree::Document::parse(&text).unwrap();
    assert_eq!(count_class(&doc, "marker"), 4);
    assert!(text.contains("rolls"));

    // The mixtures' |Phi| against r_eff over the pure gas's curve.
    let text = svg(&d.out.join("phi-vs-reff.svg"));
    assert!(text.contains("pure gas"));
    assert!(text.contains("mixtures χ = 0.5"));

    // Phi(t): one point per sub-window, and one per row of the convergence table, the rows
    // whose error is only a lower bound in a series of their own.
    let rows: Vec<serde_json::Value> = serde_json::from_str(
        &rusqlite::Connection::open(&d.db)
            .unwrap()
            .query_row(
                "SELECT convergence_json FROM results WHERE job_id = ?1",
                [job],
                |r| r.get::<_, String>(0),
            )
            .unwrap(),
    )
    .unwrap();
    let with_phi = rows.iter().filter(|r| r["phi_err"].is_number()).count();
    let bounds = rows
        .iter()
        .filter(|r| r["phi_err"].is_number() && r["phi_err_lower_bound"] == true)
        .count();
    assert!(with_phi >= 2, "{rows:?}");
    let text = svg(&dir.join(format!("phi-time-job{job}.svg")));
    let doc = roxmltree::Document::parse(&text).unwrap();
    assert_eq!(count_class(&doc, "marker"), 4 + with_phi);
    assert_eq!(
        text.contains("error only a lower bound"),
        bounds > 0,
        "{bounds} lower-bound rows"
    );
}

#[test]
fn hysteresis_shows_both_branches_distinguished() {
    let d = drawn();
    let text = svg(&d.out.join("figures-chain").join("hysteresis.svg"));
    let doc = roxmltree::Document::parse(&text).unwrap();
    let series: Vec<roxmltree::Node> = doc
        .descendants()
        .filter(|n| n.attribute("class") == Some("series"))
        .collect();
    assert_eq!(series.len(), 2, "down and back up: two legs");
    let names: Vec<&str> = series
        .iter()
        .map(|s| s.attribute("data-name").unwrap())
        .collect();
    assert!(
        names.iter().any(|n| n.contains("R increasing")),
        "{names:?}"
    );
    assert!(
        names.iter().any(|n| n.contains("R decreasing")),
        "{names:?}"
    );
    let dashed: Vec<bool> = series
        .iter()
        .map(|s| {
            s.descendants().any(|e| {
                e.attribute("class") == Some("series-line")
                    && e.attribute("stroke-dasharray").is_some_and(|d| d != "none")
            })
        })
        .collect();
    assert_eq!(
        dashed.iter().filter(|&&d| d).count(),
        1,
        "one leg dashed, one solid"
    );
    // Five chain steps (r = 0.98, 0.9, 0.8, 0.9, 0.98); the turning point belongs to both
    // legs: 3 + 3 markers.
    let markers = series
        .iter()
        .flat_map(|s| s.descendants())
        .filter(|e| e.attribute("class") == Some("marker"))
        .count();
    assert_eq!(markers, 6);
}

#[test]
fn plot_names_an_unknown_sweep() {
    let d = drawn();
    let out = sweep()
        .arg("plot")
        .arg("--db")
        .arg(&d.db)
        .args(["--sweep", "no-such-sweep", "--out"])
        .arg(d.out.join("x"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("`no-such-sweep`"));
}

/// `plot --theory`: the threshold curve over the phase diagram, and the base state beside the
/// fields of every pure-gas job without rolls (the theory refuses the mixtures).
#[test]
fn plot_theory_adds_the_threshold_curve_and_base_states() {
    let d = drawn();
    let out = d.out.with_file_name("figs-theory");
    let listing = ok(sweep()
        .arg("plot")
        .arg("--db")
        .arg(&d.db)
        .arg("--out")
        .arg(&out)
        .args([
            "--sweep",
            "figures-grid",
            "--theory",
            "--format",
            "svg",
            "-q",
        ]));
    let text = svg(&out.join("figures-grid/phase-diagram.svg"));
    let doc = roxmltree::Document::parse(&text).unwrap();
    // F_r from 0.5 to 2 at four per decade: 4 values, each a curve point (converged or not).
    assert_eq!(count_class(&doc, "curve-marker"), 4, "{text}");
    assert!(text.contains("theory"));
    let still_pure = sql_count(
        &d.db,
        "SELECT count(*) FROM jobs j JOIN results r ON r.job_id = j.id
         JOIN sweep_jobs sj ON sj.job_id = j.id JOIN sweeps s ON s.id = sj.sweep_id
         WHERE s.name = 'figures-grid' AND j.n2 = 0 AND r.rolls = 0",
    );
    assert!(
        still_pure > 0,
        "the tiny sweep has pure-gas jobs without rolls"
    );
    for kind in ["theory-density", "theory-temperature"] {
        let n = listing.lines().filter(|l| l.starts_with(kind)).count() as i64;
        assert_eq!(n, still_pure, "{kind} figures:\n{listing}");
    }
    // Per row of the 6 x 6 grid one MD marker, and at least one theory line.
    let first = listing
        .lines()
        .find(|l| l.starts_with("theory-density"))
        .unwrap();
    let text = svg(Path::new(first.split_whitespace().last().unwrap()));
    let doc = roxmltree::Document::parse(&text).unwrap();
    assert_eq!(count_class(&doc, "marker"), 6);
    assert!(count_class(&doc, "series-line") >= 1);
    // Without `--theory`, none of this.
    assert!(!d.listing.contains("theory-"));
}
