//! `sweep plot`: draws the paper's figures from a sweep database alone (SVG and PNG).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, ValueEnum};

use super::args::DbArgs;
use crate::figures::{write_figures, Formats, Options};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Format {
    Svg,
    Png,
    Both,
}

/// Draw every figure the database holds: per job the velocity field (arrows normalised by
/// v_max), density, temperature and, for mixtures, n_1, T_1/T_2 and gamma = n_2/n_1 maps, the
/// final disk positions by species and Phi(t); per sweep Phi against the swept number with
/// error bars, the (F_r, R) phase diagram with the roll count as marker, and the hysteresis
/// loop with its chain directions distinguished; per database |Phi| against r_eff for mixtures
/// over the pure gas. Files go to OUT/<sweep>/<kind>-job<id>.<ext> and OUT/<sweep>/<kind>.<ext>;
/// their paths are printed on stdout, one per line with the kind and the job.
#[derive(Args, Debug)]
pub struct PlotArgs {
    /// Output directory (created if missing).
    #[arg(long, short, value_name = "DIR", default_value = "figures")]
    pub out: PathBuf,
    /// Only this sweep (repeatable; default: every sweep, plus the r_eff figure).
    #[arg(long, value_name = "NAME")]
    pub sweep: Vec<String>,
    /// Image formats to write: SVG (vector), PNG (raster, rendered from the SVG), or both.
    #[arg(long, value_enum, default_value = "both")]
    pub format: Format,
    /// Only the per-sweep figures (Phi against a parameter, phase diagram, hysteresis).
    #[arg(long)]
    pub no_job_figures: bool,
    /// Add the hydrodynamic theory (docs/THEORY.md): its threshold R_c(F_r) over phase
    /// diagrams and over refined boundaries in R against F_r, and, for each job without rolls,
    /// its base state n(z), T(z) beside the row-averaged fields (theory-density,
    /// theory-temperature). A curve takes a few seconds per point (4 points per decade of F_r).
    #[arg(long)]
    pub theory: bool,
    #[command(flatten)]
    pub db: DbArgs,
}

pub fn run(args: PlotArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let db = args.db.open_read_only()?;
    let formats = match args.format {
        Format::Svg => Formats {
            svg: true,
            png: false,
        },
        Format::Png => Formats {
            svg: false,
            png: true,
        },
        Format::Both => Formats {
            svg: true,
            png: true,
        },
    };
    let options = Options {
        out: args.out,
        sweeps: args.sweep,
        formats,
        per_job: !args.no_job_figures,
        theory: args.theory,
    };
    let written = write_figures(&db, &options)?;
    for w in &written {
        let job = w.job.map_or("-".to_string(), |j| j.to_string());
        println!("{:<18} {:>6}  {}", w.kind.name(), job, w.path.display());
    }
    if !quiet {
        eprintln!(
            "wrote {} files under `{}`",
            written.len(),
            options.out.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
