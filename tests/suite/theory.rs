//! `sweep theory`: the base-state profile and the threshold through the command line, and the
//! scenes the theory refuses with a message naming the value.

use std::path::Path;

use crate::sweep;

/// Runs `sweep theory ARGS`; returns (success, stdout, stderr).
fn theory(args: &[&str]) -> (bool, String, String) {
    let out = sweep().arg("theory").args(args).output().unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn scene_with(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> String {
    let text = std::fs::read_to_string("sweeps/scenes/no-roll.toml").unwrap();
    let path = dir.join(name);
    std::fs::write(&path, edit(text)).unwrap();
    path.to_str().unwrap().to_owned()
}

#[test]
fn threshold_json_has_the_documented_keys() {
    let (ok, out, err) = theory(&["threshold", "sweeps/scenes/no-roll.toml", "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let row = &v.as_array().unwrap()[0];
    for key in ["froude", "knudsen", "r_c", "mode", "method"] {
        assert!(row.get(key).is_some(), "missing `{key}` in {row}");
    }
    // The paper's fig. 2 scene: F_r = 0.3616, K = 0.0708; one roll at onset near R = 2.18
    // (docs/THEORY.md).
    assert!((row["froude"].as_f64().unwrap() - 0.3616).abs() < 1e-12);
    let rc = row["r_c"].as_f64().unwrap();
    assert!((rc - 2.18).abs() < 0.01, "R_c = {rc}");
    assert_eq!(row["mode"], 1);
    assert_eq!(row["method"], "chebyshev");
    // The resolution check: R_c again at 60 intervals, within 0.1 %.
    assert_eq!(row["n_check"], 60);
    assert_eq!(row["converged"], true);
    let rc2 = row["r_c_check"].as_f64().unwrap();
    assert!((rc2 - rc).abs() <= 1e-3 * rc, "{rc} vs {rc2}");
}

/// The `froude` of each row of `theory threshold --json`.
fn froudes(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| r["froude"].as_f64().unwrap())
        .collect()
}

#[test]
fn threshold_across_froude_gives_one_row_per_value() {
    let (ok, out, err) = theory(&[
        "threshold",
        "sweeps/scenes/no-roll.toml",
        "--across",
        "F_r=0.1,0.4",
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let f = froudes(&v);
    assert_eq!(f.len(), 2);
    assert!(
        (f[0] - 0.1).abs() < 1e-12 && (f[1] - 0.4).abs() < 1e-12,
        "{f:?}"
    );
}

/// The flux/Enskog threshold of the fig. 2 scene with one more option `flag value`.
fn flux_enskog_r_c(flag: &str, value: &str) -> f64 {
    let (ok, out, err) = theory(&[
        "threshold",
        "sweeps/scenes/no-roll.toml",
        "--base",
        "flux",
        "--transport",
        "enskog",
        flag,
        value,
        "--json",
        "--no-check",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    v[0]["r_c"].as_f64().unwrap()
}

/// The heat-flux diagnostic: a layer that conducts better is more stable, and the flux base's
/// threshold grows about in proportion to the factor; the flag refuses the dilute closure and
/// a factor that is not positive, naming itself.
#[test]
fn a_larger_heat_flux_raises_the_threshold_and_the_flag_names_its_misuse() {
    let r_c = |factor: &str| flux_enskog_r_c("--heat-flux-factor", factor);
    let (one, more) = (r_c("1"), r_c("1.1"));
    let ratio = more / one;
    assert!((1.05..1.15).contains(&ratio), "{one} -> {more}");
    for (args, says) in [
        (
            &["--transport", "dilute", "--heat-flux-factor", "1.1"][..],
            "enskog",
        ),
        (
            &["--transport", "enskog", "--heat-flux-factor", "0"][..],
            "> 0",
        ),
    ] {
        let mut all = vec!["threshold", "sweeps/scenes/no-roll.toml", "--base", "flux"];
        all.extend_from_slice(args);
        let (ok, _, err) = theory(&all);
        assert!(
            !ok && err.contains("--heat-flux-factor") && err.contains(says),
            "{err}"
        );
    }
}

/// The plate's exact injection: the flux base's threshold moves by a few per cent from the
/// expansion's (the floor gets less than the expansion gives it at onset's (A omega)^2 / (T / m)
/// of a few tenths), and the flag refuses a scene without a vibrating base, naming itself.
#[test]
fn the_exact_plate_moves_the_threshold_a_little_and_names_its_misuse() {
    let r_c = |plate: &str| flux_enskog_r_c("--plate", plate);
    let (expansion, exact) = (r_c("expansion"), r_c("exact"));
    let shift = exact / expansion - 1.0;
    assert!(shift != 0.0 && shift.abs() < 0.1, "{expansion} -> {exact}");
    let dir = tempfile::tempdir().unwrap();
    let thermal = scene_with(dir.path(), "thermal.toml", |t| {
        t.replace(
            "kind = \"vibrating\"\namplitude = 0.5\nomega = 50.0",
            "kind = \"thermal\"\ntemperature = 625.0",
        )
    });
    let (ok, _, err) = theory(&["threshold", &thermal, "--plate", "exact"]);
    assert!(
        !ok && err.contains("--plate exact") && err.contains("thermal.toml"),
        "{err}"
    );
}

/// A refine file stands for one scene per boundary: its `across` values of F_r, in order.
#[test]
fn threshold_of_a_refine_file_gives_one_row_per_boundary() {
    let (ok, out, err) = theory(&[
        "threshold",
        "sweeps/refine/doping_chi_dissipative.toml",
        "--json",
        "--no-check",
    ]);
    // A mixture's refinement: the theory covers one species; chi = 0 at the bracket's lower end
    // leaves the second species without disks, which the theory accepts.
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let f = froudes(&v);
    assert_eq!(f.len(), 3);
    for (got, want) in f.iter().zip([0.36, 1.0, 3.0]) {
        assert!((got - want).abs() < 1e-12, "{f:?}");
    }
    assert_eq!(v[0]["converged"], serde_json::Value::Null);
    // A two-rolls refinement has two boundaries at its one point: one threshold.
    let (ok, out, err) = theory(&[
        "threshold",
        "sweeps/refine/two_rolls_R_fig4.toml",
        "--json",
        "--no-check",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(froudes(&v).len(), 1, "{out}");
}

#[test]
fn base_profile_csv_is_barometric_for_elastic_disks() {
    let dir = tempfile::tempdir().unwrap();
    let elastic = scene_with(dir.path(), "elastic.toml", |t| {
        t.replace("r11 = 0.9992", "r11 = 1.0")
    });
    let (ok, out, err) = theory(&["base", &elastic, "--rows", "5"]);
    assert!(ok, "{err}");
    let mut lines = out.lines();
    assert_eq!(lines.next(), Some("z,density,temperature,pressure"));
    // T_0 = m (A omega)^2 / 2 = 312.5; n = N F / (L_x L_z (1 - e^-F)) e^(-F z / L_z).
    let f: f64 = 2.0 * 113.0 / (25.0 * 25.0);
    for line in lines {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let exact = 1800.0 / (113.0 * 113.0) * f / -(-f).exp_m1() * (-f * v[0] / 113.0).exp();
        assert!((v[2] - 312.5).abs() < 1e-8 * 312.5, "{line}");
        assert!((v[1] - exact).abs() < 1e-8 * exact, "{line}: {exact}");
    }
}

#[test]
fn base_profile_json_names_its_numbers() {
    let (ok, out, err) = theory(&["base", "sweeps/scenes/no-roll.toml", "--format", "json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!((v["dissipation"].as_f64().unwrap() - 0.638).abs() < 0.01);
    assert_eq!(v["rows"].as_array().unwrap().len(), 101);
}

/// (edit of the fig. 2 scene, expected fragment of the error message).
#[test]
fn scenes_the_theory_does_not_cover_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, fn(String) -> String, &str); 4] = [
        (
            "two-species.toml",
            |t| {
                t.replace("r11 = 0.9992", "r11 = 0.9992\nr22 = 0.9")
                    + "\n[[species]]\ndiameter = 1.0\nmass = 1.0\ncount = 10\n"
            },
            "one species; the scene has 2",
        ),
        (
            "no-gravity.toml",
            |t| t.replace("gravity = 1.0", "gravity = 0.0"),
            "`gravity` = 0",
        ),
        (
            "periodic.toml",
            |t| {
                t.replace("gravity = 1.0", "gravity = 0.0").replace(
                    "kind = \"vibrating\"\namplitude = 0.5\nomega = 50.0",
                    "kind = \"periodic\"",
                )
            },
            "periodic in z",
        ),
        (
            "still-base.toml",
            |t| t.replace("amplitude = 0.5", "amplitude = 0.0"),
            "`base.amplitude` = 0",
        ),
    ];
    for (name, edit, expected) in cases {
        let path = scene_with(dir.path(), name, edit);
        for cmd in ["base", "threshold"] {
            let (ok, out, err) = theory(&[cmd, &path]);
            assert!(!ok, "{name} {cmd}: succeeded with {out}");
            assert!(
                err.contains(expected),
                "{name} {cmd}: `{err}` lacks `{expected}`"
            );
            assert!(
                err.contains(name),
                "{name} {cmd}: `{err}` does not name the file"
            );
            assert!(!err.contains("NaN") && !err.contains("panicked"), "{err}");
        }
    }
}

#[test]
fn bad_options_are_refused_by_name() {
    for (args, expected) in [
        (vec!["--across", "F_r=0.1,x"], "`x` is not a number"),
        (vec!["--across", "N=3"], "allowed keys are `F_r` and `K`"),
        (vec!["--floor-temperature=-1"], "`--floor-temperature` = -1"),
        (vec!["--resolution", "2"], "`--resolution` = 2"),
        (vec!["--cut", "0.5"], "`--cut` = 0.5"),
    ] {
        let mut a = vec!["threshold", "sweeps/scenes/no-roll.toml"];
        a.extend(args.iter());
        let (ok, _, err) = theory(&a);
        assert!(!ok && err.contains(expected), "{args:?}: `{err}`");
    }
}

/// The input tests' tiny scene with fields on a 5 x 4 grid.
fn small_scene() -> String {
    crate::input::TINY_SCENE
        .replace("grid = [6, 6]", "grid = [5, 4]")
        .replace("circulation = true", "fields = true")
}

/// `theory base --compare`: one row per grid row, the MD values of the report's row averages,
/// the theory at the row's centre, and with `--measured-floor` T_0 from the lowest row.
#[test]
fn base_compare_puts_theory_beside_the_reports_rows() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("small.toml");
    std::fs::write(&scene, small_scene()).unwrap();
    let report = dir.path().join("small.json");
    let out = sweep()
        .arg("simulate")
        .arg(&scene)
        .arg("--report-out")
        .arg(&report)
        .arg("-q")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let sp = &r["fields"]["species"][0];
    let (nx, nz) = (5, 4);
    // The MD row averages, computed here from the report's cells.
    let row_mean = |key: &str, iz: usize| {
        let v: Vec<f64> = (0..nx)
            .filter_map(|ix| sp[key][iz * nx + ix].as_f64())
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    let (s, r) = (scene.to_str().unwrap(), report.to_str().unwrap());
    for measured in [false, true] {
        let mut args = vec!["base", s, "--compare", r, "--format", "json"];
        if measured {
            args.push("--measured-floor");
        }
        let (ok, out, err) = theory(&args);
        assert!(ok, "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let rows = v["rows"].as_array().unwrap();
        assert_eq!(rows.len(), nz);
        for (iz, row) in rows.iter().enumerate() {
            let n_md = row["density_md"].as_f64().unwrap();
            assert!((n_md - row_mean("number_density", iz)).abs() < 1e-12 * n_md);
            let (n_th, dev) = (
                row["density_theory"].as_f64().unwrap(),
                row["density_dev"].as_f64().unwrap(),
            );
            assert!((dev - (n_md - n_th) / n_th).abs() < 1e-12);
            // Row centres: the grid spans the box from the floor's lowest position.
            assert!(row["z"].as_f64().unwrap() > 0.0);
        }
        let t0 = v["t0"].as_f64().unwrap();
        if measured {
            let t_floor = row_mean("temperature", 0);
            assert!((t0 - t_floor).abs() < 1e-12 * t_floor, "{t0} vs {t_floor}");
            let t_th = rows[0]["temperature_theory"].as_f64().unwrap();
            assert!(t_th > 0.0 && t_th.is_finite());
        } else {
            // m (A omega)^2 / 2 = 50.
            assert!((t0 - 50.0).abs() < 1e-12, "{t0}");
        }
    }
    // The CSV names its columns.
    let (ok, out, err) = theory(&["base", s, "--compare", r]);
    assert!(ok, "{err}");
    assert!(out.starts_with("z,density_md,density_md_err,density_theory,density_dev,"));
    assert_eq!(out.lines().count(), 1 + nz);
}

#[test]
fn base_compare_refuses_bad_reports_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let not_json = dir.path().join("bad.json");
    std::fs::write(&not_json, "not json").unwrap();
    let no_fields = dir.path().join("nofields.json");
    std::fs::write(&no_fields, "{\"t_end\": 1.0}").unwrap();
    let missing = dir.path().join("missing.json");
    let s = "sweeps/scenes/no-roll.toml";
    for (path, expected) in [
        (&not_json, "is not a report"),
        (&no_fields, "has no `fields`"),
        (&missing, "cannot open the report"),
    ] {
        let p = path.to_str().unwrap();
        let (ok, _, err) = theory(&["base", s, "--compare", p]);
        assert!(
            !ok && err.contains(expected) && err.contains(p),
            "{p}: `{err}`"
        );
    }
    // `--measured-floor` needs a report, and excludes `--floor-temperature`.
    let (ok, _, err) = theory(&["base", s, "--measured-floor"]);
    assert!(!ok && err.contains("--compare"), "{err}");
}

/// The thermal-base dilute model is unchanged bit for bit: R_c of the paper's fig. 2 scene is
/// the number it printed before the other models existed (docs/THEORY.md: 2.1811).
#[test]
fn thermal_dilute_threshold_is_unchanged_bit_for_bit() {
    let (ok, out, err) = theory(&["threshold", "sweeps/scenes/no-roll.toml", "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let row = &v[0];
    assert_eq!(row["r_c"].as_f64().unwrap(), 2.181118156279798);
    assert_eq!(row["r_c_check"].as_f64().unwrap(), 2.18111815628084);
    assert_eq!(row["base_model"], "thermal");
    assert_eq!(row["transport"], "dilute");
    // m (A omega)^2 / 2 with A = 0.5, omega = 50.
    assert_eq!(row["t_floor"].as_f64().unwrap(), 312.5);
}

/// Lists of models: one row per (scene, base, transport), each naming its model; the flux
/// base's floor is far hotter than m (A omega)^2 / 2, and its R_c higher.
#[test]
fn threshold_prints_every_model_combination() {
    let (ok, out, err) = theory(&[
        "threshold",
        "sweeps/scenes/no-roll.toml",
        "--base",
        "thermal,flux",
        "--transport",
        "dilute,enskog",
        "--json",
        "--no-check",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rows = v.as_array().unwrap();
    let models: Vec<(String, String)> = rows
        .iter()
        .map(|r| {
            (
                r["base_model"].as_str().unwrap().to_owned(),
                r["transport"].as_str().unwrap().to_owned(),
            )
        })
        .collect();
    let want = [
        ("thermal", "dilute"),
        ("thermal", "enskog"),
        ("flux", "dilute"),
        ("flux", "enskog"),
    ];
    assert_eq!(
        models,
        want.map(|(a, b)| (a.to_owned(), b.to_owned())).to_vec()
    );
    let t = |i: usize| rows[i]["t_floor"].as_f64().unwrap();
    let rc = |i: usize| rows[i]["r_c"].as_f64().unwrap();
    assert!(t(2) > 5.0 * t(0) && t(3) > 5.0 * t(0), "{out}");
    assert!(rc(2) > rc(0) && rc(3) > rc(1), "{out}");
}

/// `theory base --base flux`: t0 is the solved floor temperature, every row names the model;
/// the model flags refuse what they cannot do, by name.
#[test]
fn base_names_its_model_and_refuses_bad_combinations() {
    let s = "sweeps/scenes/no-roll.toml";
    let (ok, out, err) = theory(&[
        "base",
        s,
        "--base",
        "flux",
        "--transport",
        "enskog",
        "--format",
        "json",
        "--rows",
        "3",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["base_model"], "flux");
    assert_eq!(v["transport"], "enskog");
    let t0 = v["t0"].as_f64().unwrap();
    assert!(t0 > 312.5 * 10.0, "t0 = {t0}");
    // The floor row's temperature is t0 (theta = 1 there).
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3);
    assert!((rows[0]["temperature"].as_f64().unwrap() - t0).abs() < 1e-9 * t0);
    for r in rows {
        assert_eq!(
            (r["base_model"].as_str(), r["transport"].as_str()),
            (Some("flux"), Some("enskog"))
        );
    }
    for (args, expected) in [
        (
            vec!["base", s, "--base", "measured"],
            "`--base measured` needs a report",
        ),
        (
            vec!["base", s, "--base", "flux", "--floor-temperature", "100"],
            "`--floor-temperature` sets a measured base",
        ),
        (vec!["base", s, "--base", "thermal,flux"], "one model"),
    ] {
        let (ok, _, err) = theory(&args);
        assert!(!ok && err.contains(expected), "{args:?}: {err}");
    }
}

/// Regression: a flux-base Enskog search at r11 = 0.96 stopped at F_r = 0.1 with "the vibrating
/// base's energy balance has no solution ... (an elastic gas on an elastic plate heats without
/// bound)": above R ~ 51 the cold layer's balance does not settle, and that error was not read
/// as "out of reach". Now every F_r of 0.1-100 ends with a threshold or none up to a named R,
/// for the flux and the thermal base with Enskog transport (the theory in process, no MD).
#[test]
fn threshold_search_ends_where_the_plate_balance_fails() {
    use sweep::config::SceneFile;
    use sweep::theory::{threshold, BaseModel, Layer, Lid, Options, TransportModel};
    let text = std::fs::read_to_string("sweeps/scenes/no-roll.toml")
        .unwrap()
        .replace("r11 = 0.9992", "r11 = 0.96");
    let scene = SceneFile::parse(&text).unwrap().into_run().unwrap().scene;
    // F_r = 2 g L_z / (A omega)^2 with A omega = 25, L_z = 113: g = F_r 625 / 226.
    let at = |froude: f64, base| {
        let scene = sweep::engine::Scene {
            gravity: froude * 625.0 / 226.0,
            ..scene.clone()
        };
        let layer = Layer::of(&scene, base, TransportModel::Enskog, Lid::Elastic).unwrap();
        threshold::threshold(&layer, Options::default())
    };
    // The flux base where its balance fails (0.1) and at the ends; the thermal base where its
    // Enskog floor passes close packing (13.9 and up: no base state at any R).
    let cases = [0.1, 1.9, 100.0].map(|f| (f, BaseModel::Flux));
    let thermal = [13.9, 100.0].map(|f| (f, BaseModel::Thermal));
    for (froude, base) in cases.into_iter().chain(thermal) {
        {
            let t = at(froude, base).unwrap_or_else(|e| panic!("F_r = {froude}, {base:?}: {e}"));
            assert!(
                t.r_c.is_some() || t.r_limit.is_some() || t.modes.iter().all(|m| m.r.is_none()),
                "F_r = {froude}, {base:?}: {t:?}"
            );
            if froude == 0.1 && base == BaseModel::Flux {
                // The case of the report: an onset, and the balance out of reach above it.
                let (r_c, limit) = (t.r_c.unwrap(), t.r_limit.unwrap());
                assert!(r_c > 5.0 && r_c < 30.0 && limit > r_c, "{t:?}");
            }
        }
    }
}

/// `theory base --compare REPORT --terms`: the budget's terms of a short run of the small
/// vibrated scene beside the model's; a report without `energy_budget` is refused by name.
#[test]
fn base_compare_terms_puts_the_models_budget_beside_the_measured_one() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("small.toml");
    let text = crate::SMALL_VIBRATED_SCENE
        .replace("t_end = 100.0", "t_end = 30.0")
        .replace(
            "window = [30.0, 100.0]",
            "window = [10.0, 30.0]\nfields = true\nenergy_budget = true",
        );
    std::fs::write(&scene, &text).unwrap();
    let report = dir.path().join("report.json");
    let out = crate::sweep()
        .args(["simulate", scene.to_str().unwrap(), "--report-out"])
        .arg(&report)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (s, r) = (scene.to_str().unwrap(), report.to_str().unwrap());
    let (ok, json, err) = theory(&[
        "base",
        s,
        "--compare",
        r,
        "--terms",
        "--transport",
        "enskog",
        "--format",
        "json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["rows"].as_array().unwrap().len(), 8);
    assert_eq!(v["edges"].as_array().unwrap().len(), 7);
    // r = 0.9: the measured loss and the model's (at the measured n, T) are of one order.
    let row = &v["rows"][3];
    let ratio = row["loss_md"].as_f64().unwrap() / row["loss_model"].as_f64().unwrap();
    assert!(ratio > 0.5 && ratio < 2.0, "{row}");
    assert!(v["injection_md"].as_f64().unwrap() > 0.0);
    // The same report without the budget.
    let mut full: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let removed = full.as_object_mut().unwrap().remove("energy_budget");
    assert!(
        removed.is_some(),
        "the report keeps the budget at its top level"
    );
    let plain = dir.path().join("plain.json");
    std::fs::write(&plain, full.to_string()).unwrap();
    let (ok, _, err) = theory(&["base", s, "--compare", plain.to_str().unwrap(), "--terms"]);
    assert!(!ok);
    assert!(
        err.contains("has no `energy_budget`") && err.contains("plain.json"),
        "{err}"
    );
}
