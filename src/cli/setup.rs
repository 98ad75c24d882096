//! The start that the commands running jobs share (`run`, `resume`, `refine`, `reproduce`):
//! signals caught before anything is written, the jobs of dead owners, expired leases and
//! killed runs returned to pending, and how many jobs run at once.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use super::args::DbArgs;
use super::EXIT_INTERRUPTED;
use crate::db::ReclaimReport;

/// SIGINT and SIGTERM set the returned flag (running jobs stop at their next epoch boundary
/// with a checkpoint); a second signal exits at once with 130 (its jobs then stay `running`
/// until `sweep resume`).
pub fn catch_signals() -> anyhow::Result<Arc<AtomicBool>> {
    let cancel = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(
            sig,
            EXIT_INTERRUPTED as i32,
            Arc::clone(&cancel),
        )?;
        signal_hook::flag::register(sig, Arc::clone(&cancel))?;
    }
    Ok(cancel)
}

/// Returns to pending the jobs of dead owners, expired leases and interrupted runs (and with
/// `retry_failed` the failed ones) of the existing database `db`.
pub fn reclaim(db: &DbArgs, retry_failed: bool) -> anyhow::Result<ReclaimReport> {
    Ok(db.open()?.reclaim(retry_failed)?)
}

/// `--jobs`, or by default the number of cores: the jobs a pool runs at once (at least one).
pub fn jobs_or_cores(jobs: Option<usize>) -> usize {
    jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1)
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

    #[test]
    fn reclaim_needs_an_existing_database() {
        let db = DbArgs {
            db: std::env::temp_dir().join("sweep-setup-test-no-such.db"),
            busy_timeout: 1.0,
        };
        assert!(reclaim(&db, false).is_err());
        assert!(!db.db.exists());
    }
}
