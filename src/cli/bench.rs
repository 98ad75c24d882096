//! `sweep bench`: prints the engine benchmark as a table, or as JSON with `--json`.

use std::process::ExitCode;

use clap::Args;

use crate::bench::{
    measure_alternatives, measure_default, scaling_cases, scaling_table, scene_case,
    standard_cases, Row,
};

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Print a JSON array (one object per case) instead of a table.
    #[arg(long)]
    json: bool,
    /// Short runs (a smoke test of the benchmark, not figures to quote).
    #[arg(long)]
    quick: bool,
    /// Add N = 10^6 (needs about 1 GB and a few minutes).
    #[arg(long)]
    large: bool,
    /// Also run every case with the other event queues (binary, 4-ary and 16-ary trees, lazy heap).
    #[arg(long)]
    queues: bool,
    /// Repeats per case; the median is reported.
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Compare the bare engine with `run()` without and with observables (the measurement cost).
    #[arg(long)]
    overhead: bool,
    /// Cost per collision against N (10^4 to 10^6, area fraction 0.3), relative to N = 10^4 and
    /// to the log N bound; needs about 1 GB and several minutes. With --json: an object with
    /// `cases` (the rows) and `scaling` (the table).
    #[arg(long, conflicts_with_all = ["overhead", "queues", "large"])]
    scaling: bool,
    /// Only cases whose name contains this text.
    #[arg(long)]
    only: Option<String>,
    /// Time this scene file's run (its seed, temperature, epochs and `run.t_end`, without
    /// observables) instead of the standard cases, e.g. `sweeps/scenes/one-roll.toml`.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["overhead", "scaling", "large", "only"])]
    scene: Option<std::path::PathBuf>,
}

pub fn run(args: BenchArgs) -> anyhow::Result<ExitCode> {
    let mut rows: Vec<Row> = vec![];
    if !args.json {
        println!(
            "{:<58} {:>15} {:>8} {:>6} {:>12} {:>12} {:>8}",
            "case", "queue", "N", "phi", "coll/s", "events/s", "wall s"
        );
    }
    if args.overhead {
        for r in crate::bench::overhead_rows(args.repeats, args.quick)? {
            if !args.json {
                print_row(&r);
            }
            rows.push(r);
        }
    }
    let cases = if let Some(path) = &args.scene {
        let file = crate::cli::simulate::load_scene(path)?;
        let mut config = file
            .into_run()
            .map_err(|e| anyhow::anyhow!("in scene file `{}`: {e}", path.display()))?;
        if config.name.is_empty() {
            config.name = path.display().to_string();
        }
        vec![scene_case(&config)]
    } else if args.overhead {
        vec![]
    } else if args.scaling {
        scaling_cases(args.quick)
    } else {
        standard_cases(args.quick, args.large)
    };
    for case in cases {
        if let Some(f) = &args.only {
            if !case.name.contains(f.as_str()) {
                continue;
            }
        }
        let mut measured = vec![measure_default(&case, args.repeats)?];
        if args.queues {
            measured.extend(measure_alternatives(&case, args.repeats)?);
        }
        for r in measured {
            if !args.json {
                print_row(&r);
            }
            rows.push(r);
        }
    }
    if args.scaling {
        let table = scaling_table(&rows);
        if args.json {
            println!(
                "{}",
                serde_json::to_string_pretty(
                    &serde_json::json!({ "cases": rows, "scaling": table })
                )?
            );
        } else {
            println!();
            println!(
                "{:>8} {:>14} {:>18} {:>18}",
                "N", "ns/collision", "cost / cost(N0)", "ln N / ln N0"
            );
            for s in table {
                println!(
                    "{:>8} {:>14.1} {:>18.2} {:>18.2}",
                    s.n, s.ns_per_collision, s.cost_ratio, s.log_n_ratio
                );
            }
        }
    } else if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        print_breakdown(&rows);
    }
    Ok(ExitCode::SUCCESS)
}

/// The events of each row by kind, per collision of every kind (counts, not times: the same on
/// any machine and at any load); `rebuilt` is the disks predicted afresh at epoch boundaries (not
/// events of the queue), `steps/srch` the steps per search for a contact with a vibrating base.
fn print_breakdown(rows: &[Row]) {
    let tallied: Vec<_> = rows
        .iter()
        .filter_map(|r| r.tally.map(|t| (r, t)))
        .collect();
    if tallied.is_empty() {
        return;
    }
    println!();
    println!("events per collision, by kind (deterministic counts of the timed interval):");
    println!(
        "{:<58} {:>15} {:>7} {:>6} {:>6} {:>6} {:>7} {:>6} {:>6} {:>8} {:>8} {:>10}",
        "case",
        "queue",
        "events",
        "pair",
        "stale",
        "floor",
        "recheck",
        "wall",
        "lid",
        "crossing",
        "rebuilt",
        "steps/srch"
    );
    for (r, t) in tallied {
        let per = |n: u64| n as f64 / r.collisions.max(1) as f64;
        let steps = if t.floor_searches > 0 {
            format!("{:.2}", t.floor_steps as f64 / t.floor_searches as f64)
        } else {
            "-".into()
        };
        println!(
            "{:<58} {:>15} {:>7.3} {:>6.3} {:>6.3} {:>6.3} {:>7.3} {:>6.3} {:>6.3} {:>8.3} {:>8.3} {:>10}",
            r.name,
            r.queue,
            per(t.events()),
            per(t.pair),
            per(t.stale),
            per(t.floor),
            per(t.recheck),
            per(t.wall),
            per(t.lid),
            per(t.crossing),
            per(t.rebuild_predictions),
            steps
        );
    }
}

fn print_row(r: &Row) {
    println!(
        "{:<58} {:>15} {:>8} {:>6.3} {:>12.3e} {:>12.3e} {:>8.2}",
        r.name, r.queue, r.n, r.area_fraction, r.collisions_per_s, r.events_per_s, r.wall_s
    );
}
