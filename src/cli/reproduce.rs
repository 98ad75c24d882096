//! `sweep reproduce`: turns its arguments into `reproduce::Options`, runs `reproduce::run` under
//! one progress bar, prints the verdicts and maps the outcome to an exit code.

use std::collections::HashMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;

use clap::Args;
use indicatif::{MultiProgress, ProgressBar};

use super::{EXIT_CLAIMS_UNEVALUATED, EXIT_INTERRUPTED, EXIT_RECORD_DIFFERS};
use crate::db::Claimed;
use crate::orchestrate::{Ended, EngineRunner, Monitor, Progress, RunOptions, Workload};
use crate::reproduce;

/// Reproduce the paper: run its sweeps and check every claim against the paper.
///
/// Plans every sweep file of SWEEPS (and the refine files its claims name) into one database,
/// runs them, draws the figures, and checks every `[[claim]]` of the files: agrees, disagrees
/// or undecided, with the value measured and its uncertainty.
///
/// Writes OUT/report.md, OUT/claims.json and OUT/figures/. Resumable: after a kill the same
/// command continues where it stopped. With --quick: only the files of SWEEPS/quick (under a
/// minute on two cores), whose verdicts and values are recorded in SWEEPS/quick/expected.json;
/// without, those of SWEEPS and SWEEPS/quick.
///
/// Exit codes: 0 every claim was evaluated (a disagreement is a result, not an error) and, with
/// --quick, every verdict and value is as recorded; 5 some claims could not be evaluated (their
/// jobs failed or are left); 6 (--quick) a verdict or a value differs from the record, each
/// named on stderr; 1 error; 130 interrupted (the report so far is written; run the same
/// command again to continue).
#[derive(Args, Debug)]
pub struct ReproduceArgs {
    /// The quick subset (SWEEPS/quick): the regression test of the paper's physics.
    #[arg(long)]
    pub quick: bool,
    /// Jobs run at once [default: the number of cores].
    #[arg(short, long, value_name = "N")]
    pub jobs: Option<usize>,
    /// The job database [default: reproduce.db, or reproduce-quick.db with --quick].
    #[arg(long, value_name = "PATH")]
    pub db: Option<PathBuf>,
    /// Where the report and figures go [default: reproduction, or reproduction-quick].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// The directory of the paper's sweep files.
    #[arg(long, value_name = "SWEEPS", default_value = "sweeps/paper")]
    pub sweeps: PathBuf,
    /// Do not draw the figures.
    #[arg(long)]
    pub no_figures: bool,
    /// The paper's text (its LaTeX source): every claim's quote is checked against it before
    /// anything runs, and a quote not found there is refused.
    #[arg(long, value_name = "FILE")]
    pub paper: Option<PathBuf>,
    /// With --quick: write this run's verdicts and values as the record (SWEEPS/quick/expected.json)
    /// instead of comparing them with it.
    #[arg(long, requires = "quick")]
    pub record: bool,
}

pub fn run(args: ReproduceArgs, verbose: bool, quiet: bool) -> anyhow::Result<ExitCode> {
    let cancel = super::setup::catch_signals()?;
    let (db, out) = if args.quick {
        ("reproduce-quick.db", "reproduction-quick")
    } else {
        ("reproduce.db", "reproduction")
    };
    let opts = reproduce::Options {
        quick: args.quick,
        sweeps: args.sweeps.clone(),
        db: args.db.clone().unwrap_or_else(|| db.into()),
        out: args.out.clone().unwrap_or_else(|| out.into()),
        run: RunOptions {
            jobs: super::args::jobs_or_cores(args.jobs),
            ..RunOptions::default()
        },
        figures: !args.no_figures,
        paper: args.paper.clone(),
        write_record: args.record,
    };
    let bar = WholeBar::new(verbose || quiet);
    let done = reproduce::run(&opts, &EngineRunner, &cancel, &bar)?;
    bar.finish();
    let rep = &done.reproduction;
    if !quiet {
        for c in &rep.claims {
            println!(
                "{:<11} {:<40} {}{}",
                if c.evaluated {
                    c.outcome.verdict.name()
                } else {
                    "unevaluated"
                },
                c.id,
                c.outcome.measured,
                c.outcome
                    .note
                    .as_ref()
                    .map_or(String::new(), |n| format!(" [{n}]"))
            );
        }
        let (a, d, u, n) = rep.tally();
        eprintln!(
            "reproduce ({}): {a} agree, {d} disagree, {u} undecided, {n} not evaluated; \
             {:.0} s; report in `{}`",
            opts.mode(),
            rep.wall_s,
            opts.out.join("report.md").display()
        );
        if done.failed {
            eprintln!(
                "some jobs failed: see `sweep status --db {}`",
                opts.db.display()
            );
        }
    }
    let differs = !done.differences.is_empty();
    if differs {
        eprintln!(
            "error: the quick reproduction differs from its record `{}`:\n{}",
            opts.record_path().display(),
            done.differences.join("\n")
        );
    }
    Ok(if done.interrupted {
        ExitCode::from(EXIT_INTERRUPTED)
    } else if !rep.complete() {
        ExitCode::from(EXIT_CLAIMS_UNEVALUATED)
    } else if differs {
        ExitCode::from(EXIT_RECORD_DIFFERS)
    } else {
        ExitCode::SUCCESS
    })
}

/// One bar over the whole reproduction, in simulated time: every round of jobs (the sweeps,
/// then each refinement's rounds) adds its work to the bar's length, so the ETA is of the work
/// known so far. Lines above it say which sweep or refinement is running and each job's end.
struct WholeBar {
    multi: MultiProgress,
    bar: Option<ProgressBar>,
    state: Mutex<WholeState>,
}

#[derive(Default)]
struct WholeState {
    /// Simulated time of every round so far, and of what ended in them.
    length: f64,
    ended: f64,
    /// Jobs running in this round: where they started and where they are.
    start_t: HashMap<i64, f64>,
    now_t: HashMap<i64, f64>,
    done: u64,
    todo: u64,
}

impl WholeBar {
    fn new(hidden: bool) -> WholeBar {
        let multi = super::bars::multi();
        if hidden {
            multi.set_draw_target(indicatif::ProgressDrawTarget::hidden());
        }
        let bar = (!multi.is_hidden()).then(|| multi.add(super::bars::bar(1, "paper")));
        WholeBar {
            multi,
            bar,
            state: Mutex::new(WholeState::default()),
        }
    }

    fn say(&self, line: &str) {
        if self.multi.is_hidden() {
            tracing::info!("{line}");
        } else {
            let _ = self.multi.println(line);
        }
    }

    fn redraw(&self, s: &WholeState) {
        if let Some(b) = &self.bar {
            let running: f64 = s
                .now_t
                .iter()
                .map(|(id, t)| t - s.start_t.get(id).copied().unwrap_or(0.0))
                .sum();
            b.set_length(((s.length * super::bars::SCALE) as u64).max(1));
            b.set_position(((s.ended + running) * super::bars::SCALE) as u64);
            b.set_message(format!("{}/{} jobs", s.done, s.todo));
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

impl Monitor for WholeBar {
    fn begin(&self, todo: &Workload) {
        let mut s = self.state.lock().unwrap();
        s.length += todo.sim_time;
        s.todo += todo.jobs;
        s.start_t = todo.start_t.clone();
        s.now_t.clear();
        self.redraw(&s);
    }

    fn added(&self, more: &Workload) {
        let mut s = self.state.lock().unwrap();
        s.length += more.sim_time;
        s.todo += more.jobs;
        s.start_t.extend(more.start_t.iter().map(|(k, v)| (*k, *v)));
        self.redraw(&s);
    }

    fn progress(&self, job_id: i64, p: &Progress) {
        let mut s = self.state.lock().unwrap();
        s.now_t.insert(job_id, p.t);
        self.redraw(&s);
    }

    fn ended(&self, job: &Claimed, how: &Ended) {
        {
            let mut s = self.state.lock().unwrap();
            let from = s.start_t.get(&job.id).copied().unwrap_or(0.0);
            s.now_t.remove(&job.id);
            if matches!(how, Ended::Done { .. } | Ended::Failed(_)) {
                s.done += 1;
                s.ended += (job.t_end - from).max(0.0);
            }
            self.redraw(&s);
        }
        let line = how.line(&job.label);
        self.say(&line);
    }

    fn note(&self, line: &str) {
        self.say(line);
    }
}
