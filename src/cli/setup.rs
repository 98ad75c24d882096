//! The start that the commands running jobs share (`run`, `resume`, `refine`, `reproduce`):
//! signals caught before anything is written, the jobs of dead owners, expired leases and
//! killed runs returned to pending (the `--jobs` default is `args::jobs_or_cores`).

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

#[cfg(test)]
mod tests {
    use super::*;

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
