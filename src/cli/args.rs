//! The command-line arguments several subcommands share: the database (`DbArgs`) and how jobs
//! are run (`ExecArgs`, for `run` and `resume`).

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;

use crate::db::Db;
use crate::orchestrate::RunOptions;

/// The database every subcommand works on.
#[derive(Args, Debug, Clone)]
pub struct DbArgs {
    /// The job database.
    #[arg(long, value_name = "PATH", default_value = "sweep.db")]
    pub db: PathBuf,
    /// Seconds to wait for another process's lock before giving up.
    #[arg(long, value_name = "SECS", default_value_t = 10.0, value_parser = seconds)]
    pub busy_timeout: f64,
}

impl DbArgs {
    pub fn busy(&self) -> Duration {
        Duration::from_secs_f64(self.busy_timeout.max(0.0))
    }
    /// Opens the existing database (a missing or empty file is an error).
    pub fn open(&self) -> anyhow::Result<Db> {
        Ok(Db::open_with(&self.db, false, self.busy())?)
    }
    /// Opens the existing database for reading only: the file is neither created nor changed.
    pub fn open_read_only(&self) -> anyhow::Result<Db> {
        Ok(Db::open_read_only(&self.db, self.busy())?)
    }
}

/// How jobs are run, shared by `run` and `resume`.
#[derive(Args, Debug, Clone)]
pub struct ExecArgs {
    /// Jobs run at once [default: the number of cores].
    #[arg(short, long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Wall-clock seconds between checkpoints of a running job (0: never).
    #[arg(long, value_name = "SECS", default_value_t = 300.0, value_parser = seconds)]
    pub checkpoint_every: f64,
    /// Seconds a job stays ours without a heartbeat; another `sweep resume` may take it after.
    #[arg(long, value_name = "SECS", default_value_t = 120.0, value_parser = seconds)]
    pub lease: f64,
    /// Run failed jobs again (they keep their error message until they succeed).
    #[arg(long)]
    pub retry_failed: bool,
    /// Stop after starting this many jobs (e.g. to fit a time-limited allocation).
    #[arg(long, value_name = "N")]
    pub max_jobs: Option<usize>,
}

/// `--jobs`, or by default the number of cores: the jobs a pool runs at once (at least one).
pub fn jobs_or_cores(jobs: Option<usize>) -> usize {
    jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1)
}

impl ExecArgs {
    pub fn options(&self, busy: Duration) -> RunOptions {
        let lease = Duration::from_secs_f64(self.lease.max(1.0));
        RunOptions {
            jobs: jobs_or_cores(self.jobs),
            lease,
            heartbeat: lease / 6,
            checkpoint_every: (self.checkpoint_every > 0.0)
                .then(|| Duration::from_secs_f64(self.checkpoint_every)),
            busy_timeout: busy,
            max_jobs: self.max_jobs,
            ..RunOptions::default()
        }
    }
}

/// The longest wall-clock interval a flag may give: a year, in seconds.
pub const MAX_SECONDS: f64 = 3.2e7;

/// A flag's number of wall-clock seconds: finite, in 0..=`MAX_SECONDS` (a `Duration` cannot hold
/// an infinite or negative one).
pub fn seconds(s: &str) -> Result<f64, String> {
    let x: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number of seconds"))?;
    if !(x.is_finite() && (0.0..=MAX_SECONDS).contains(&x)) {
        return Err(format!(
            "`{s}` is not a number of seconds in 0..={MAX_SECONDS}"
        ));
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jobs_are_as_asked_and_at_least_one() {
        assert_eq!(jobs_or_cores(Some(3)), 3);
        assert_eq!(jobs_or_cores(Some(0)), 1);
        assert!(jobs_or_cores(None) >= 1);
    }
}
