//! The reproduction as one library call: plan the paper's sweep files and the refinements their
//! claims name into one database, run them on one pool, draw the figures, evaluate every claim,
//! write `report.md` and `claims.json`, and compare the quick subset with its record.
//! `cli::reproduce` only turns arguments into `Options`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::Context as _;

use super::record::{self, Record};
use super::report::{self, Machine, Reproduction, Timing};
use super::{claims, evaluate, evidence, ClaimedPlan, Refinements};
use crate::db::Db;
use crate::orchestrate::{Monitor, RunOptions, Runner};

/// What to reproduce, and where.
#[derive(Clone, Debug)]
pub struct Options {
    /// Only the quick subset (`sweeps/quick`).
    pub quick: bool,
    /// The directory of the paper's sweep files.
    pub sweeps: PathBuf,
    pub db: PathBuf,
    /// Where `report.md`, `claims.json` and `figures/` go.
    pub out: PathBuf,
    pub run: RunOptions,
    pub figures: bool,
    /// The paper's text: every quote is checked against it before anything runs.
    pub paper: Option<PathBuf>,
    /// With `quick`: write this run as the record instead of comparing it with the record.
    pub write_record: bool,
}

impl Options {
    /// "quick" or "full".
    pub fn mode(&self) -> &'static str {
        if self.quick {
            "quick"
        } else {
            "full"
        }
    }

    /// The quick subset's record of verdicts and values.
    pub fn record_path(&self) -> PathBuf {
        self.sweeps.join("quick").join("expected.json")
    }
}

/// What a reproduction did.
#[derive(Debug)]
pub struct Done {
    pub reproduction: Reproduction,
    /// A signal stopped it; the report so far is written.
    pub interrupted: bool,
    /// Some jobs failed.
    pub failed: bool,
    /// With `quick`: how the claims differ from the record, one line each (empty: as recorded).
    pub differences: Vec<String>,
}

/// Runs the reproduction (module docs). Resumable: run again after a stop and it continues.
pub fn run(
    opts: &Options,
    runner: &dyn Runner,
    cancel: &AtomicBool,
    monitor: &dyn Monitor,
) -> anyhow::Result<Done> {
    let started = Instant::now();
    let cpu0 = process_cpu_s();
    let load_start = report::load_now();
    let plans = read_plans(opts)?;
    if let Some(paper) = &opts.paper {
        check_quotes(&plans, paper)?;
    }
    let refines = refinements(&plans)?;
    let mut db = Db::open_with(&opts.db, true, opts.run.busy_timeout)?;
    for p in &plans {
        let rep = db.insert_plan(&p.plan)?;
        monitor.note(&format!(
            "sweep `{}` (`{}`): {} jobs, {} new",
            p.plan.name,
            p.plan.path.display(),
            p.plan.jobs.len(),
            rep.new_jobs
        ));
    }
    // After a kill: the jobs of dead owners go back to pending, to be run again.
    let rec = db.reclaim(false)?;
    if let Some(line) = rec.describe() {
        monitor.note(&line);
    }
    monitor.note(&format!(
        "reproduce ({}): {} sweeps, {} jobs, {} refinements",
        opts.mode(),
        plans.len(),
        plans.iter().map(|p| p.plan.jobs.len()).sum::<usize>(),
        refines.len()
    ));
    for (path, r) in &refines {
        monitor.note(&format!("refine `{}` ({})", r.name, path.display()));
    }
    // The sweeps' jobs and every refinement's rounds on one pool: a refinement's next round
    // is planned as soon as its last one ends, the probes claimed before the sweeps' jobs.
    let rs: Vec<&crate::refine::Refinement> = refines.values().collect();
    let (stats, _) = crate::refine::drive_all(&mut db, &rs, runner, &opts.run, cancel, monitor)?;
    let failed = stats.failed > 0;
    let interrupted = cancel.load(Ordering::SeqCst);
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("creating `{}`", opts.out.display()))?;
    if opts.figures && !interrupted {
        let written = crate::figures::write_figures(
            &db,
            &crate::figures::Options {
                out: opts.out.join("figures"),
                sweeps: plans.iter().map(|p| p.plan.name.clone()).collect(),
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
        results.extend(evaluate(&db, &p.plan, &p.claims, &refines)?);
    }
    let reproduction = Reproduction {
        mode: opts.mode().into(),
        code_version: crate::db::code_version(),
        machine: Machine {
            host: crate::db::hostname(),
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            load_start,
            load_end: report::load_now(),
        },
        jobs: opts.run.jobs,
        wall_s: started.elapsed().as_secs_f64(),
        cpu_s: process_cpu_s() - cpu0,
        sweeps: sweep_times(&db, &plans)?,
        refinements: refine_times(&db, &refines)?,
        claims: results,
    };
    write(
        &opts.out.join("claims.json"),
        &serde_json::to_string_pretty(&reproduction)?,
    )?;
    write(&opts.out.join("report.md"), &reproduction.markdown())?;
    let path = opts.record_path();
    let differences = if !opts.quick || interrupted {
        Vec::new()
    } else if opts.write_record {
        let text = serde_json::to_string_pretty(&Record::of(&reproduction.claims))? + "\n";
        write(&path, &text)?;
        monitor.note(&format!(
            "recorded {} claims in `{}`",
            reproduction.claims.len(),
            path.display()
        ));
        Vec::new()
    } else {
        record::differences(&Record::read(&path)?, &reproduction.claims)
    };
    Ok(Done {
        reproduction,
        interrupted,
        failed,
        differences,
    })
}

/// The sweep files of the mode: `sweeps/quick` for quick; those of `sweeps` and of
/// `sweeps/quick` for full (the quick files' claims rest on three seeds too).
fn read_plans(opts: &Options) -> anyhow::Result<Vec<ClaimedPlan>> {
    let quick = opts.sweeps.join("quick");
    let mut plans = read_dir(if opts.quick { &quick } else { &opts.sweeps })?;
    if !opts.quick && quick.is_dir() {
        plans.extend(read_dir(&quick)?);
    }
    Ok(plans)
}

/// Every `*.toml` of `dir`, in name order, planned with its claims.
fn read_dir(dir: &Path) -> anyhow::Result<Vec<ClaimedPlan>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading `{}`", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        anyhow::bail!("`{}`: no sweep files (*.toml)", dir.display());
    }
    files.iter().map(|f| Ok(ClaimedPlan::read(f)?)).collect()
}

fn check_quotes(plans: &[ClaimedPlan], paper: &Path) -> anyhow::Result<()> {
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
    Ok(())
}

/// The refinements the plans' claims name, each read once.
fn refinements(plans: &[ClaimedPlan]) -> anyhow::Result<Refinements> {
    let mut refines = Refinements::new();
    for p in plans {
        for path in claims::refine_paths(&p.plan, &p.claims) {
            if let std::collections::btree_map::Entry::Vacant(e) = refines.entry(path) {
                let r = crate::refine::refine_file(e.key())?;
                e.insert(r);
            }
        }
    }
    Ok(refines)
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing `{}`", path.display()))
}

fn sweep_times(db: &Db, plans: &[ClaimedPlan]) -> anyhow::Result<Vec<Timing>> {
    plans
        .iter()
        .map(|ClaimedPlan { plan: p, .. }| {
            let keys: Vec<&str> = p.jobs.iter().map(|j| j.key.as_str()).collect();
            let (wall_s, run_s) = evidence::times(db, &keys)?;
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
            let b = evidence::boundary(db, r, i)?;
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
