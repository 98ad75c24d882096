//! The SQLite job database: opening and migrating it (`schema`), planning jobs into it, claiming,
//! leasing and finishing them (`jobs`), state blobs (`states`) and read-only queries (`query`).
//!
//! One `Db` is one connection; every thread opens its own. Every write is one transaction, so a
//! crash or an error leaves no partial row. Every write to a running job checks that the caller
//! still owns it, so a job whose lease was reclaimed by another process is never written twice.

mod job_status;
mod jobs;
mod query;
pub mod schema;
mod states;

use std::path::{Path, PathBuf};
use std::time::Duration;

use rusqlite::{Connection, ErrorCode, OpenFlags};
use thiserror::Error;

pub use job_status::{JobStatus, UnknownStatus};
pub use jobs::{
    Claimed, Finished, InsertReport, PendingJob, ReclaimReport, ResultFields, StartBlob,
};
pub use query::{FailedJob, Outstanding, PointRow, RunningJob, Status, SweepCounts, Table};
pub use states::INLINE_LIMIT;

/// The default wait for a lock held by another process.
pub const DEFAULT_BUSY_TIMEOUT: Duration = Duration::from_secs(10);

/// Everything that can go wrong with the database, each with the path in the message.
#[derive(Debug, Error)]
pub enum DbError {
    #[error(
        "database `{path}` does not exist (create it with `sweep plan SWEEP_FILE --db {path}`)"
    )]
    Missing { path: PathBuf },
    #[error("database `{path}` is read-only: cannot write to it")]
    ReadOnly { path: PathBuf },
    #[error(
        "database `{path}` is in a read-only folder `{folder}`: SQLite cannot create its \
         write-ahead log and lock files there; nothing was written"
    )]
    ReadOnlyFolder { path: PathBuf, folder: PathBuf },
    #[error(
        "database `{path}` is locked by another process: still busy after waiting {waited_ms} ms \
         (the busy timeout); nothing was written"
    )]
    Locked { path: PathBuf, waited_ms: u64 },
    #[error("disk full while writing to `{path}`: the transaction was rolled back and nothing was written")]
    Full { path: PathBuf },
    #[error(
        "database `{path}` has schema version {found}, newer than this `sweep` understands \
         (version {supported}): use a newer `sweep`"
    )]
    Newer {
        path: PathBuf,
        found: i64,
        supported: i64,
    },
    #[error(
        "database `{path}` is an empty file (0 bytes), not a sweep database: remove it, or create \
         the database in it with `sweep plan SWEEP_FILE --db {path}`"
    )]
    Empty { path: PathBuf },
    #[error("`{path}` is not a sweep database: {why}")]
    NotSweep { path: PathBuf, why: String },
    #[error("state {state} (the {kind} state of job `{job}`) is damaged: {why}")]
    StateDamaged {
        state: i64,
        kind: String,
        job: String,
        why: String,
    },
    #[error("job `{job}` is no longer owned by `{owner}` (it was reclaimed); nothing was written")]
    NotOwner { job: String, owner: String },
    #[error("no job matches `{0}`")]
    NoSuchJob(String),
    #[error("database `{path}` lost data underneath this process: {cause} ({error})")]
    WalGone {
        path: PathBuf,
        cause: String,
        error: String,
    },
    #[error("job {job_id} vanished from database `{path}` while this process owned it: {cause}")]
    Vanished {
        path: PathBuf,
        job_id: i64,
        cause: String,
    },
    #[error("cannot {what} `{path}`: {source}")]
    Io {
        what: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("database `{path}`: {source}")]
    Sqlite {
        path: PathBuf,
        source: rusqlite::Error,
    },
}

impl DbError {
    /// Classifies an SQLite error: busy, read-only and full get their own variants.
    pub fn from_sqlite(path: &Path, e: rusqlite::Error) -> DbError {
        Self::classify(path, e, DEFAULT_BUSY_TIMEOUT)
    }

    fn classify(path: &Path, e: rusqlite::Error, busy: Duration) -> DbError {
        if let rusqlite::Error::SqliteFailure(f, _) = &e {
            match f.code {
                ErrorCode::DatabaseBusy | ErrorCode::DatabaseLocked => {
                    return DbError::Locked {
                        path: path.into(),
                        waited_ms: busy.as_millis() as u64,
                    }
                }
                ErrorCode::ReadOnly => return DbError::ReadOnly { path: path.into() },
                ErrorCode::DiskFull => return DbError::Full { path: path.into() },
                ErrorCode::NotADatabase => {
                    return DbError::NotSweep {
                        path: path.into(),
                        why: "not an SQLite database".into(),
                    }
                }
                _ => {}
            }
        }
        DbError::Sqlite {
            path: path.into(),
            source: e,
        }
    }

    /// True for errors that a later attempt may not meet (lock contention).
    pub fn is_transient(&self) -> bool {
        matches!(self, DbError::Locked { .. })
    }
}

/// A connection to a sweep database, migrated to the current schema (or, opened read-only,
/// as it is).
pub struct Db {
    conn: Connection,
    path: PathBuf,
    busy: Duration,
    /// The write-ahead log's file identity when this connection opened it (None: read-only or
    /// not in WAL mode): a different or missing `-wal` later means it was deleted or replaced.
    wal: Option<FileId>,
}

/// A file's device and inode.
type FileId = (u64, u64);

fn file_id(path: &Path) -> Option<FileId> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
}

/// `PATH-wal`, SQLite's write-ahead log beside the database.
pub fn wal_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_os_string();
    name.push("-wal");
    PathBuf::from(name)
}

impl Db {
    /// Opens the database at `path`, creating it if it does not exist.
    pub fn create(path: &Path) -> Result<Db, DbError> {
        Self::open_with(path, true, DEFAULT_BUSY_TIMEOUT)
    }

    /// Opens an existing database for reading and writing.
    pub fn open(path: &Path) -> Result<Db, DbError> {
        Self::open_with(path, false, DEFAULT_BUSY_TIMEOUT)
    }

    /// Opens with an explicit busy timeout; `create` makes a missing database.
    ///
    /// An empty (0-byte) file is refused unless `create` is set: SQLite would take it for a new
    /// database. Commands that create databases (`plan`, `run` with sweep files) treat an empty
    /// file as new, since it holds nothing to lose (an interrupted creation leaves one).
    pub fn open_with(path: &Path, create: bool, busy: Duration) -> Result<Db, DbError> {
        Self::open_vfs(path, create, busy, None)
    }

    /// As `open_with`, through the SQLite VFS registered as `vfs` (None: the default one). For
    /// tests that put a VFS which fails on demand between SQLite and the file.
    pub fn open_vfs(
        path: &Path,
        create: bool,
        busy: Duration,
        vfs: Option<&str>,
    ) -> Result<Db, DbError> {
        if !create {
            refuse_missing_or_empty(path)?;
        }
        Self::open_writable(path, create, busy, vfs).map_err(|e| match e {
            DbError::Sqlite { .. } | DbError::ReadOnly { .. } => {
                read_only_folder(path).unwrap_or(e)
            }
            e => e,
        })
    }

    fn open_writable(
        path: &Path,
        create: bool,
        busy: Duration,
        vfs: Option<&str>,
    ) -> Result<Db, DbError> {
        let mut flags = OpenFlags::SQLITE_OPEN_READ_WRITE
            | OpenFlags::SQLITE_OPEN_NO_MUTEX
            | OpenFlags::SQLITE_OPEN_URI;
        if create {
            flags |= OpenFlags::SQLITE_OPEN_CREATE;
        }
        let err = |e| wal_short_read(path, e).unwrap_or_else(|e| DbError::classify(path, e, busy));
        let mut conn = match vfs {
            None => Connection::open_with_flags(path, flags),
            Some(vfs) => Connection::open_with_flags_and_vfs(path, flags, vfs),
        }
        .map_err(err)?;
        if conn
            .is_readonly(rusqlite::DatabaseName::Main)
            .map_err(err)?
        {
            return Err(DbError::ReadOnly { path: path.into() });
        }
        conn.busy_timeout(busy).map_err(err)?;
        // WAL: readers never block the writer. synchronous = FULL: a committed result survives
        // power loss, at ~1 fsync per transaction (a few per job).
        let mode: String = conn
            .query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))
            .map_err(err)?;
        if !mode.eq_ignore_ascii_case("wal") {
            tracing::warn!(
                "database `{}` is in journal mode `{mode}`, not WAL",
                path.display()
            );
        }
        conn.execute_batch("PRAGMA synchronous = FULL; PRAGMA foreign_keys = ON;")
            .map_err(err)?;
        add_math_functions(&conn).map_err(err)?;
        schema::migrate(&mut conn, path)?;
        let db = Db {
            conn,
            path: path.into(),
            busy,
            wal: file_id(&wal_path(path)),
        };
        db.remove_dead_temp_files();
        Ok(db)
    }

    /// Opens an existing database for reading only: nothing in the file is created or changed
    /// (no schema, no migration, no journal mode). For `status`, `export` and `plot`.
    // NOTE: read-write with `query_only`, not SQLite's read-only mode: a read-only connection
    // to a WAL database leaves a `-wal` and a `-shm` file behind when it is the last to close;
    // this one removes them like any connection. Files without write permission are opened
    // read-only.
    pub fn open_read_only(path: &Path, busy: Duration) -> Result<Db, DbError> {
        refuse_missing_or_empty(path)?;
        let err = |e| wal_short_read(path, e).unwrap_or_else(|e| DbError::classify(path, e, busy));
        let open = |flags: OpenFlags| {
            Connection::open_with_flags(
                path,
                flags | OpenFlags::SQLITE_OPEN_NO_MUTEX | OpenFlags::SQLITE_OPEN_URI,
            )
        };
        let conn = match open(OpenFlags::SQLITE_OPEN_READ_WRITE) {
            Ok(c) if !c.is_readonly(rusqlite::DatabaseName::Main).map_err(err)? => c,
            _ => open(OpenFlags::SQLITE_OPEN_READ_ONLY).map_err(err)?,
        };
        conn.busy_timeout(busy).map_err(err)?;
        conn.pragma_update(None, "query_only", true).map_err(err)?;
        add_math_functions(&conn).map_err(err)?;
        schema::check_readable(&conn, path)?;
        Ok(Db {
            conn,
            path: path.into(),
            busy,
            wal: None,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The underlying connection, for queries the methods here do not cover.
    pub fn conn(&self) -> &Connection {
        &self.conn
    }

    fn err(&self, e: rusqlite::Error) -> DbError {
        match self.wal_gone() {
            Some(cause) => DbError::WalGone {
                path: self.path.clone(),
                cause,
                error: e.to_string(),
            },
            None => DbError::classify(&self.path, e, self.busy),
        }
    }

    /// What happened to the write-ahead log since this connection opened it, if it is gone or
    /// another file now.
    fn wal_gone(&self) -> Option<String> {
        let wal = wal_path(&self.path);
        match (self.wal, file_id(&wal)) {
            (Some(_), None) => Some(format!(
                "its write-ahead log `{}` was deleted while the database was in use, which loses \
                 every transaction not yet copied into the database file",
                wal.display()
            )),
            (Some(before), Some(now)) if before != now => Some(format!(
                "its write-ahead log `{}` was deleted or replaced while the database was in use, \
                 which loses every transaction not yet copied into the database file",
                wal.display()
            )),
            _ => None,
        }
    }

    /// The error for a job that this process owns but the database no longer has: the database
    /// lost committed transactions underneath it. Names the `-wal` file when it is gone or
    /// another file now.
    pub(crate) fn vanished(&self, job_id: i64) -> DbError {
        DbError::Vanished {
            path: self.path.clone(),
            job_id,
            cause: self.wal_gone().unwrap_or_else(|| {
                "the database file was replaced, or rows deleted, by another program".into()
            }),
        }
    }

    /// Removes the temporary files (`<sha>.tmp<pid>`) that a process killed while writing a large
    /// state left in the blob folder, when that pid no longer runs on this host. (All processes
    /// of one database run on one host: SQLite's WAL needs shared memory.)
    fn remove_dead_temp_files(&self) {
        let Ok(entries) = std::fs::read_dir(self.blob_dir()) else {
            return;
        };
        let host = hostname();
        for entry in entries.flatten() {
            let name = entry.file_name();
            let Some(pid) = name
                .to_str()
                .and_then(|n| n.rsplit_once(".tmp"))
                .map(|(_, pid)| pid)
                .filter(|pid| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
            else {
                continue;
            };
            if owner_is_dead(&format!("{host}:{pid}"), &host) {
                match std::fs::remove_file(entry.path()) {
                    Ok(()) => tracing::info!(
                        "removed `{}`, left by process {pid} which no longer runs",
                        entry.path().display()
                    ),
                    Err(e) => tracing::warn!("cannot remove `{}`: {e}", entry.path().display()),
                }
            }
        }
    }

    /// Limits the database file to `pages` pages: writes beyond it fail as on a full disk.
    /// (For tests of the full-disk path; a real full disk gives the same SQLite error.)
    pub fn limit_pages(&self, pages: u64) -> Result<(), DbError> {
        self.conn
            .query_row(&format!("PRAGMA max_page_count = {pages}"), [], |_| Ok(()))
            .map_err(|e| self.err(e))
    }

    /// The folder beside the database where large blobs live.
    pub fn blob_dir(&self) -> PathBuf {
        let mut name = self
            .path
            .file_name()
            .map(|n| n.to_os_string())
            .unwrap_or_default();
        name.push(".blobs");
        self.path.with_file_name(name)
    }
}

/// SQLite's "disk I/O error" on opening, when it read the write-ahead log short of what its
/// index (`-shm`) says: the log was deleted or truncated under a running process.
fn wal_short_read(path: &Path, e: rusqlite::Error) -> Result<DbError, rusqlite::Error> {
    const SQLITE_IOERR_SHORT_READ: i32 = 522;
    match &e {
        rusqlite::Error::SqliteFailure(f, _) if f.extended_code == SQLITE_IOERR_SHORT_READ => {
            Ok(DbError::WalGone {
                path: path.into(),
                cause: format!(
                    "its write-ahead log `{}` is shorter than its index says: it was deleted or \
                     truncated while the database was in use, which loses every transaction not \
                     yet copied into the database file",
                    wal_path(path).display()
                ),
                error: e.to_string(),
            })
        }
        _ => Err(e),
    }
}

/// `ReadOnlyFolder` when the folder of `path` takes no new file (SQLite needs to create its
/// `-wal` and `-shm` files beside the database), tried by creating and removing one.
fn read_only_folder(path: &Path) -> Option<DbError> {
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let probe = folder.join(format!(".sweep-probe.{}", std::process::id()));
    match std::fs::File::create(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            None
        }
        Err(_) => Some(DbError::ReadOnlyFolder {
            path: path.into(),
            folder,
        }),
    }
}

/// A missing path and an empty file are not databases to open.
fn refuse_missing_or_empty(path: &Path) -> Result<(), DbError> {
    match std::fs::metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(DbError::Missing { path: path.into() })
        }
        Err(source) => Err(DbError::Io {
            what: "read",
            path: path.into(),
            source,
        }),
        Ok(m) if m.is_dir() => Err(DbError::NotSweep {
            path: path.into(),
            why: "it is a directory".into(),
        }),
        Ok(m) if m.len() == 0 => Err(DbError::Empty { path: path.into() }),
        Ok(_) => Ok(()),
    }
}

/// `sqrt` for the views, which the bundled SQLite is built without (the sqlite3 shell has it).
fn add_math_functions(conn: &Connection) -> rusqlite::Result<()> {
    use rusqlite::functions::FunctionFlags;
    conn.create_scalar_function(
        "sqrt",
        1,
        FunctionFlags::SQLITE_UTF8 | FunctionFlags::SQLITE_DETERMINISTIC,
        |ctx| {
            Ok(ctx
                .get::<Option<f64>>(0)?
                .filter(|x| *x >= 0.0)
                .map(f64::sqrt))
        },
    )
}

/// Unix time in seconds.
pub fn now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// This machine's host name.
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "localhost".into())
}

/// The owner string of this process: `host:pid`.
pub fn this_owner() -> String {
    format!("{}:{}", hostname(), std::process::id())
}

/// Whether the owner `host:pid` is certainly dead: same host and no such process. Where
/// `/proc` is missing nobody is declared dead; their leases still expire.
pub fn owner_is_dead(owner: &str, host: &str) -> bool {
    let Some((h, pid)) = owner.rsplit_once(':') else {
        return false;
    };
    let Ok(pid) = pid.parse::<u32>() else {
        return false;
    };
    if h != host || pid == 0 || !Path::new("/proc/self").exists() {
        return false;
    }
    !Path::new(&format!("/proc/{pid}")).exists()
}

/// The version of this code, recorded with every result.
pub fn code_version() -> String {
    match option_env!("SWEEP_GIT_REV") {
        Some(rev) => format!("sweep {} ({rev})", env!("CARGO_PKG_VERSION")),
        None => format!("sweep {}", env!("CARGO_PKG_VERSION")),
    }
}
