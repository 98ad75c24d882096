//! Sweep files and planning: grids, the dimensionless conversions of the paper (section II),
//! chains, identities, and the refusal of impossible points with file, key and value.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use sweep::plan::{self, plan_file, plan_text, Plan};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn plan(name: &str) -> Plan {
    plan_file(&data(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Every fixture in tests/data/bad names its expected error on its first line, `# expect: ...`.
fn check_bad(name: &str) {
    let path = data(&format!("bad/{name}"));
    let text = std::fs::read_to_string(&path).unwrap();
    let expected = text
        .lines()
        .next()
        .unwrap()
        .strip_prefix("# expect: ")
        .expect("first line `# expect: ...`");
    // A sweep file's own errors come from planning it; its claims' from reading them.
    let err = match plan_text(&text, &path) {
        Err(e) => e.to_string(),
        Ok(plan) => sweep::reproduce::claims::parse(&plan)
            .expect_err(name)
            .to_string(),
    };
    assert!(
        err.contains(expected),
        "{name}:\n  error:    {err}\n  expected: {expected}"
    );
    assert!(
        err.contains(&format!("`{}`", path.display())),
        "{name}: the error names the file: {err}"
    );
}

#[test]
fn bad_inputs_give_their_expected_errors() {
    let mut names: Vec<String> = std::fs::read_dir(data("bad"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert!(names.len() >= 14);
    for name in names {
        check_bad(&name);
    }
}

#[test]
fn grid_is_the_product_of_its_axes_and_seeds() {
    let p = plan("mono.toml");
    // F_r (3) x R (2) x K (1) x seeds (2); the axes go in a fixed order, R fastest, then seeds.
    assert_eq!(p.jobs.len(), 12);
    assert!(p.chains.is_empty());
    let seeds: Vec<u64> = p.jobs.iter().map(|j| j.seed).collect();
    assert_eq!(&seeds[..4], &[1, 2, 1, 2]);
    // The log range 0.1 .. 10 in 3 steps is 0.1, 1, 10 (ends exact).
    let frs: Vec<f64> = p
        .jobs
        .iter()
        .step_by(4)
        .take(3)
        .map(|j| j.requested.froude.unwrap())
        .collect();
    assert_eq!(frs[0], 0.1);
    assert!((frs[1] - 1.0).abs() < 1e-12);
    assert_eq!(frs[2], 10.0);
}

#[test]
fn dimensionless_numbers_become_physical_parameters() {
    let p = plan("mono.toml");
    for j in &p.jobs {
        let s = &j.scene;
        let n = s.species[0].count as f64;
        // K = 0.1 moves N at L_x = 40: N_layers = 2 / (sqrt(pi) 0.1) = 11.28, N = round(451.4) = 451.
        assert_eq!(s.species[0].count, 451);
        let nl = n / 40.0;
        assert_eq!(j.numbers.n_layers, nl);
        assert!((j.numbers.knudsen - 2.0 / (PI.sqrt() * nl)).abs() < 1e-12);
        assert!(
            (j.numbers.knudsen - 0.1).abs() < 1e-3,
            "rounding N moves K by < 1e-3"
        );
        // F_r moves g at fixed L_z, A, omega: F_r = 2 g L_z / (A omega)^2.
        let fr = j.requested.froude.unwrap();
        assert!((2.0 * s.gravity * 40.0 / (0.5f64 * 20.0).powi(2) - fr).abs() < 1e-12 * fr);
        // R moves r at the realised N_layers, so the realised R is the requested one.
        let big_r = j.requested.big_r.unwrap();
        assert!((PI * (1.0 - s.restitution.r11) * nl * nl - big_r).abs() < 1e-9 * big_r);
        assert!((j.numbers.big_r - big_r).abs() < 1e-9 * big_r);
        assert_eq!(j.numbers.r_eff, s.restitution.r11);
    }
}

#[test]
fn mixtures_round_n2_and_record_r_eff() {
    let p = plan("mixture.toml");
    assert_eq!(p.jobs.len(), 3);
    let n2: Vec<usize> = p.jobs.iter().map(|j| j.scene.species[1].count).collect();
    // N = 100: chi = 0, 0.12, 0.5 give N_2 = 0, 12, 50.
    assert_eq!(n2, vec![0, 12, 50]);
    for j in &p.jobs {
        assert_eq!(j.scene.species.iter().map(|s| s.count).sum::<usize>(), 100);
        // The sweep's [restitution] replaces the base scene's.
        assert_eq!(j.scene.restitution.r11, 0.96);
        let chi = j.numbers.chi;
        let r12 = (0.96 + 0.9992) / 2.0;
        let r_eff =
            (1.0 - chi) * (1.0 - chi) * 0.96 + 2.0 * chi * (1.0 - chi) * r12 + chi * chi * 0.9992;
        assert!((j.numbers.r_eff - r_eff).abs() < 1e-12);
        let nl = 100.0 / 30.0;
        assert!((j.numbers.big_r_eff - PI * (1.0 - r_eff) * nl * nl).abs() < 1e-9);
        assert!((j.numbers.big_r - PI * 0.04 * nl * nl).abs() < 1e-9);
    }
}

#[test]
fn realised_chi_differs_from_requested_when_n2_rounds() {
    let text = std::fs::read_to_string(data("mixture.toml"))
        .unwrap()
        .replace("[0.0, 0.12, 0.5]", "[0.333]");
    let p = plan_text(&text, &data("mixture.toml")).unwrap();
    assert_eq!(p.jobs[0].requested.chi, Some(0.333));
    assert_eq!(p.jobs[0].numbers.chi, 0.33);
}

#[test]
fn chains_go_down_and_back_up_and_link_each_step() {
    let p = plan("chain.toml");
    // 2 F_r points, each a chain 0.99 0.95 0.90 0.95 0.99.
    assert_eq!(p.chains.len(), 2);
    assert_eq!(p.jobs.len(), 10);
    for c in &p.chains {
        let rs: Vec<f64> = c
            .jobs
            .iter()
            .map(|&i| p.jobs[i].scene.restitution.r11)
            .collect();
        assert_eq!(rs, vec![0.99, 0.95, 0.9, 0.95, 0.99]);
        assert_eq!(p.jobs[c.jobs[0]].prev, None);
        for w in c.jobs.windows(2) {
            assert_eq!(p.jobs[w[1]].prev, Some(w[0]));
        }
        // The same r on the way up is a different job: it starts from another state.
        assert_ne!(p.jobs[c.jobs[1]].key, p.jobs[c.jobs[3]].key);
        assert_eq!(p.jobs[c.jobs[1]].scene, p.jobs[c.jobs[3]].scene);
    }
}

#[test]
fn chains_in_chi_keep_n() {
    let text = std::fs::read_to_string(data("mixture.toml"))
        .unwrap()
        .replace(
            "[grid]\nchi = [0.0, 0.12, 0.5]",
            "[chain]\nparameter = \"chi\"\nvalues = [0.0, 0.25, 0.5]\nboth_directions = true",
        );
    let p = plan_text(&text, &data("mixture.toml")).unwrap();
    assert_eq!(p.jobs.len(), 5);
    let n2: Vec<usize> = p.jobs.iter().map(|j| j.scene.species[1].count).collect();
    assert_eq!(n2, vec![0, 25, 50, 25, 0]);
}

#[test]
fn chain_parameter_may_not_also_be_on_the_grid() {
    let text = std::fs::read_to_string(data("chain.toml"))
        .unwrap()
        .replace("F_r = [0.5, 2.0]", "R = [1.0]");
    let err = plan_text(&text, &data("chain.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("`chain.parameter` = \"r\"") && err.contains("`grid.R` also moves `r11`"),
        "{err}"
    );
}

#[test]
fn identities_are_stable_and_ignore_the_name() {
    let a = plan("mono.toml");
    let b = plan("mono.toml");
    let ka: Vec<&str> = a.jobs.iter().map(|j| j.key.as_str()).collect();
    let kb: Vec<&str> = b.jobs.iter().map(|j| j.key.as_str()).collect();
    assert_eq!(ka, kb);
    let text = std::fs::read_to_string(data("mono.toml")).unwrap();
    let renamed = plan_text(
        &text.replace("name = \"mono\"", "name = \"other\""),
        &data("mono.toml"),
    )
    .unwrap();
    assert_eq!(renamed.jobs[0].key, a.jobs[0].key);
    assert_ne!(renamed.content_hash, a.content_hash);
    // Observables are part of the identity.
    let other_obs = plan_text(
        &text.replace("rolls = true", "rolls = false"),
        &data("mono.toml"),
    )
    .unwrap();
    assert_ne!(other_obs.jobs[0].key, a.jobs[0].key);
}

#[test]
fn variants_change_boundaries_and_observables() {
    let text = std::fs::read_to_string(data("mono.toml")).unwrap().replace(
        "K = 0.1",
        "K = 0.1\nvariants = [{ box = { lateral = \"periodic\" } }, { observe = { grid = [10, 10] } }]",
    );
    let p = plan_text(&text, &data("mono.toml")).unwrap();
    assert_eq!(p.jobs.len(), 24);
    assert_eq!(
        p.jobs[0].scene.box_.lateral,
        sweep::engine::Lateral::Periodic
    );
    assert_eq!(p.jobs[12].scene.observe.as_ref().unwrap().grid, [10, 10]);
    // A variant's unknown key is refused.
    let bad = text.replace("lateral = \"periodic\"", "laterl = \"periodic\"");
    let err = plan_text(&bad, &data("mono.toml")).unwrap_err().to_string();
    assert!(
        err.contains("`grid.variants`") && err.contains("laterl"),
        "{err}"
    );
}

#[test]
fn replicas_count_up_from_the_scene_seed() {
    let text = std::fs::read_to_string(data("mono.toml"))
        .unwrap()
        .replace("seeds = [1, 2]", "replicas = 3");
    let text = text.replace("[run]", "[init]\nseed = 7\n\n[run]");
    let p = plan_text(&text, &data("mono.toml")).unwrap();
    let seeds: Vec<u64> = p.jobs.iter().take(3).map(|j| j.seed).collect();
    assert_eq!(seeds, vec![7, 8, 9]);
    assert!(p.jobs.iter().all(|j| j.scene.init.seed == j.seed));
}

#[test]
fn the_table_has_a_line_per_job() {
    let p = plan("chain.toml");
    let table = p.table();
    assert_eq!(table.lines().count(), 1 + p.jobs.len());
    assert!(table.lines().nth(1).unwrap().contains("0:0"));
}

/// Every shipped sweep file plans: the paper's figures, the studies and the benchmark sweep.
#[test]
fn example_sweeps_plan() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps");
    let mut planned = 0;
    for dir in [
        root.clone(),
        root.join("paper"),
        root.join("studies"),
        root.join("refine"),
    ] {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap_or_default();
            // refine/ holds refine files too; `refine::shipped_refine_files_validate` reads them.
            if path.extension().is_some_and(|e| e == "toml") && !text.contains("\n[refine]") {
                let p = plan::plan_file(&path).unwrap_or_else(|e| panic!("{e}"));
                assert!(!p.jobs.is_empty(), "{}", path.display());
                planned += 1;
            }
        }
    }
    assert!(
        planned >= 30,
        "only {planned} sweep files found under {}",
        root.display()
    );
}
