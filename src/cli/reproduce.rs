//! `sweep reproduce`: plans the paper's sweep files (and the refine files their claims name)
//! into one database, runs them on one pool under one progress bar, draws the figures, and
//! writes `report.md` and `claims.json` with every claim's verdict.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::Context as _;
use clap::Args;
use indicatif::{MultiProgress, ProgressBar};

use super::{EXIT_CLAIMS_UNEVALUATED, EXIT_INTERRUPTED};
use crate::db::{Claimed, Db};
use crate::orchestrate::{self, Ended, EngineRunner, Monitor, Progress, RunOptions, Workload};
use crate::reproduce::report::{self, Machine, Reproduction, Timing};
use crate::reproduce::{self, claims, ClaimedPlan, Refinements};

/// Reproduce the paper: plan every sweep file of SWEEPS (and the refine files its claims
/// name) into one database, run them, draw the figures, and check every `[[claim]]` of the
/// files: agrees, disagrees or undecided, with the value measured and its uncertainty.
///
/// Writes OUT/report.md, OUT/claims.json and OUT/figures/. Resumable: after a kill the same
/// command continues where it stopped. With --quick: only the files of SWEEPS/quick (a few
/// minutes on two cores), whose expected verdicts are in SWEEPS/quick/expected.json; without,
/// those of SWEEPS and SWEEPS/quick.
///
/// Exit codes: 0 every claim was evaluated (a disagreement is a result, not an error); 5 some
/// claims could not be evaluated (their jobs failed or are left); 1 error; 130 interrupted
/// (the report so far is written; run the same command again to continue).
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
}

pub fn run(args: ReproduceArgs, verbose: bool, quiet: bool) -> anyhow::Result<ExitCode> {
    let cancel = super::run::catch_signals()?;
    let started = Instant::now();
    let cpu0 = process_cpu_s();
    let load_start = report::load_now();
    let (mode, dir) = if args.quick {
        ("quick", args.sweeps.join("quick"))
    } else {
        ("full", args.sweeps.clone())
    };
    let db_path = args.db.clone().unwrap_or_else(|| {
        PathBuf::from(if args.quick {
            "reproduce-quick.db"
        } else {
            "reproduce.db"
        })
    });
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from(if args.quick {
            "reproduction-quick"
        } else {
            "reproduction"
        })
    });
    // The full reproduction runs the quick subset's files too: their claims rest on three seeds.
    let mut plans = plan_dir(&dir)?;
    let quick_dir = args.sweeps.join("quick");
    if !args.quick && quick_dir.is_dir() {
        plans.extend(plan_dir(&quick_dir)?);
    }
    if let Some(paper) = &args.paper {
        let text = std::fs::read_to_string(paper)
            .with_context(|| format!("reading the paper `{}`", paper.display()))?;
        let wrong: Vec<String> = plans
            .iter()
            .flat_map(|p| claims::misquoted(&p.plan.path, &p.claims, &text))
            .map(|e| e.to_string())
            .collect();
        if !wrong.is_empty() {
            anyhow::bail!(
                "{} quote(s) not in `{}`:\n{}",
                wrong.len(),
                paper.display(),
                wrong.join("\n")
            );
        }
    }
    let mut refines = Refinements::new();
    for p in &plans {
        for path in claims::refine_paths(&p.plan, &p.claims) {
            if let std::collections::btree_map::Entry::Vacant(e) = refines.entry(path) {
                let r = crate::refine::refine_file(e.key())?;
                e.insert(r);
            }
        }
    }
    let mut db = Db::open_with(&db_path, true, crate::db::DEFAULT_BUSY_TIMEOUT)?;
    for p in &plans {
        super::plan::record(&mut db, &p.plan, quiet)?;
    }
    let rec = db.reclaim(false)?;
    if rec.dead_owner + rec.expired + rec.interrupted > 0 {
        tracing::info!(
            "{} jobs of dead owners, {} expired, {} interrupted returned to pending",
            rec.dead_owner,
            rec.expired,
            rec.interrupted
        );
    }
    drop(db);
    let opts = RunOptions {
        jobs: args
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
            .max(1),
        ..RunOptions::default()
    };
    let bar = WholeBar::new(verbose || quiet);
    bar.say(format!(
        "reproduce ({mode}): {} sweeps, {} jobs, {} refinements",
        plans.len(),
        plans.iter().map(|p| p.plan.jobs.len()).sum::<usize>(),
        refines.len()
    ));
    let mut failed = false;
    let stats = orchestrate::run_pending(&db_path, &EngineRunner, &opts, &cancel, &bar)?;
    failed |= stats.failed > 0;
    for (path, r) in &refines {
        if cancel.load(Ordering::SeqCst) {
            break;
        }
        bar.say(format!("refine `{}` ({})", r.name, path.display()));
        let rep = crate::refine::drive(&db_path, r, &EngineRunner, &opts, &cancel, &bar, false)?;
        failed |= rep.stats.failed > 0;
    }
    bar.finish();
    let interrupted = cancel.load(Ordering::SeqCst);
    let db = Db::open_with(&db_path, false, crate::db::DEFAULT_BUSY_TIMEOUT)?;
    std::fs::create_dir_all(&out).with_context(|| format!("creating `{}`", out.display()))?;
    if !args.no_figures && !interrupted {
        let names: Vec<String> = plans.iter().map(|p| p.plan.name.clone()).collect();
        let written = crate::figures::write_figures(
            &db,
            &crate::figures::Options {
                out: out.join("figures"),
                sweeps: names,
                formats: crate::figures::Formats {
                    svg: true,
                    png: false,
                },
                per_job: false,
                theory: false,
            },
        )?;
        tracing::info!("{} figures written", written.len());
    }
    let mut results = Vec::new();
    for p in &plans {
        results.extend(reproduce::evaluate(&db, &p.plan, &p.claims, &refines)?);
    }
    let rep = Reproduction {
        mode: mode.into(),
        code_version: crate::db::code_version(),
        machine: Machine {
            host: crate::db::hostname(),
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            load_start,
            load_end: report::load_now(),
        },
        jobs: opts.jobs,
        wall_s: started.elapsed().as_secs_f64(),
        cpu_s: process_cpu_s() - cpu0,
        sweeps: sweep_times(&db, &plans)?,
        refinements: refine_times(&db, &refines)?,
        claims: results,
    };
    write(
        &out.join("claims.json"),
        &serde_json::to_string_pretty(&rep)?,
    )?;
    write(&out.join("report.md"), &rep.markdown())?;
    if !quiet {
        for c in &rep.claims {
            println!(
                "{:<11} {:<36} {}{}",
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
            "reproduce ({mode}): {a} agree, {d} disagree, {u} undecided, {n} not evaluated; \
             {:.0} s; report in `{}`",
            rep.wall_s,
            out.join("report.md").display()
        );
        if failed {
            eprintln!(
                "some jobs failed: see `sweep status --db {}`",
                db_path.display()
            );
        }
    }
    Ok(if interrupted {
        ExitCode::from(EXIT_INTERRUPTED)
    } else if !rep.complete() {
        ExitCode::from(EXIT_CLAIMS_UNEVALUATED)
    } else {
        ExitCode::SUCCESS
    })
}

/// Plans every `*.toml` of `dir`, in name order.
fn plan_dir(dir: &Path) -> anyhow::Result<Vec<ClaimedPlan>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading `{}`", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        anyhow::bail!("`{}`: no sweep files (*.toml)", dir.display());
    }
    files
        .iter()
        .map(|f| Ok(ClaimedPlan::read(f)?))
        .collect()
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing `{}`", path.display()))
}

fn sweep_times(db: &Db, plans: &[ClaimedPlan]) -> anyhow::Result<Vec<Timing>> {
    plans
        .iter()
        .map(|ClaimedPlan { plan: p, .. }| {
            let keys: Vec<&str> = p.jobs.iter().map(|j| j.key.as_str()).collect();
            let (wall_s, run_s) = reproduce::evidence::times(db, &keys)?;
            Ok(Timing {
                name: p.name.clone(),
                file: p.path.display().to_string(),
                jobs: p.jobs.len(),
                wall_s: Some(wall_s),
                run_s,
            })
        })
        .collect()
}

fn refine_times(db: &Db, refines: &Refinements) -> anyhow::Result<Vec<Timing>> {
    let mut out = Vec::new();
    for (path, r) in refines {
        let (mut jobs, mut cpu_s) = (0usize, 0.0);
        for i in 0..r.boundaries.len() {
            let b = reproduce::evidence::boundary(db, r, i)?;
            jobs += b.jobs as usize;
            cpu_s += b.cpu_s;
        }
        out.push(Timing {
            name: r.name.clone(),
            file: path.display().to_string(),
            jobs,
            wall_s: None,
            run_s: cpu_s,
        });
    }
    Ok(out)
}

/// User + system CPU seconds of this process, its threads included (NaN where
/// `/proc/self/stat` is not there).
// NOTE: /proc reports these in USER_HZ ticks, which Linux fixes at 100 on every architecture
// it exports them on; reading them here avoids an `unsafe` call to getrusage.
fn process_cpu_s() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // The fields after the command name (which may hold spaces) start at field 3, `state`.
    let Some(rest) = stat.rsplit_once(')').map(|(_, r)| r) else {
        return f64::NAN;
    };
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|f| f.parse::<f64>().ok());
    // utime and stime are fields 14 and 15 of the line, 12 and 13 after `)`.
    match (ticks(11), ticks(12)) {
        (Some(u), Some(s)) => (u + s) / 100.0,
        _ => f64::NAN,
    }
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

    fn say(&self, line: String) {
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
        self.say(line);
    }
}
