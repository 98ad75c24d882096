//! `sweep validate`: runs the physics validation suite and prints its table (or JSON).

use std::process::ExitCode;

use clap::Args;

use crate::validate::{run_case, suite, CaseResult, Effort};

/// Exit code 0 when every check passed, 1 when any failed or a case stopped with an error.
#[derive(Args, Debug)]
pub struct ValidateArgs {
    /// The CI subset with shortened runs (about 20 s on one core).
    #[arg(long)]
    quick: bool,
    /// Also run the opt-in long cases (10^9 events, about 10 minutes).
    #[arg(long)]
    long: bool,
    /// Only cases whose name contains this text.
    #[arg(long)]
    only: Option<String>,
    /// Print a JSON array of case results instead of the table.
    #[arg(long)]
    json: bool,
}

fn fmt(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.abs() >= 1e-3 && x.abs() < 1e5 {
        format!("{x:.5}")
    } else {
        format!("{x:.3e}")
    }
}

fn print_rows(r: &CaseResult) {
    if let Some(e) = &r.error {
        println!(
            "{:<16} {:<46} {:>24} {:>12} {:>10} {:>5} {:>7.1}",
            r.case, "(stopped)", "-", "-", "-", "FAIL", r.wall_s
        );
        println!("    error: {e}");
        return;
    }
    for (k, c) in r.checks.iter().enumerate() {
        let measured = if c.error > 0.0 {
            format!("{} ± {}", fmt(c.measured), fmt(c.error))
        } else {
            fmt(c.measured)
        };
        let wall = if k == 0 {
            format!("{:.1}", r.wall_s)
        } else {
            String::new()
        };
        println!(
            "{:<16} {:<46} {:>24} {:>12} {:>10} {:>5} {:>7}",
            if k == 0 { r.case.as_str() } else { "" },
            c.name,
            measured,
            fmt(c.expected),
            fmt(c.tolerance),
            if c.passed() { "ok" } else { "FAIL" },
            wall
        );
    }
}

pub fn run(args: ValidateArgs) -> anyhow::Result<ExitCode> {
    let effort = if args.quick {
        Effort::Quick
    } else {
        Effort::Full
    };
    let cases: Vec<_> = suite()
        .into_iter()
        .filter(|c| !args.quick || c.quick)
        .filter(|c| args.long || !c.long)
        .filter(|c| args.only.as_deref().is_none_or(|f| c.name.contains(f)))
        .collect();
    if cases.is_empty() {
        anyhow::bail!("no validation case matches the selection");
    }
    if !args.json {
        println!(
            "{:<16} {:<46} {:>24} {:>12} {:>10} {:>5} {:>7}",
            "case", "check", "measured ± std err", "expected", "tolerance", "pass", "wall s"
        );
    }
    let mut results = vec![];
    for case in &cases {
        tracing::info!("validate: running `{}`", case.name);
        let r = run_case(case, effort);
        if !args.json {
            print_rows(&r);
        }
        results.push(r);
    }
    let failed: Vec<&str> = results
        .iter()
        .filter(|r| !r.passed())
        .map(|r| r.case.as_str())
        .collect();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&results)?);
    } else {
        println!();
        for r in &results {
            println!("{}: {}", r.case, r.source);
            for c in &r.checks {
                println!("    {}: {}", c.name, c.note);
            }
        }
        let total: f64 = results.iter().map(|r| r.wall_s).sum();
        println!(
            "\n{} of {} cases passed in {total:.0} s{}",
            results.len() - failed.len(),
            results.len(),
            if failed.is_empty() {
                String::new()
            } else {
                format!("; failed: {}", failed.join(", "))
            }
        );
    }
    Ok(if failed.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
