//! A SQLite VFS that fails on demand: the default (unix) VFS with its files' `xRead`, `xWrite`,
//! `xSync` and `xTruncate` wrapped, so that chosen calls return an I/O error. Two ways to arm it:
//!
//! - per thread (`arm`, `arm_reads`): the `n`th write, sync or truncate (or read) from now on this
//!   thread fails (and, `sticky`, every one after it, as a disk that died would), on connections
//!   opened through it by name (`Db::open_vfs(.., Some(vfs::NAME))`); tests running beside it
//!   see a plain unix VFS;
//! - per database, from every thread (`arm_path`): the `n`th write, sync or truncate of the files
//!   whose path starts with the database's path (the database, its `-wal`, its `-journal`), on
//!   connections opened with SQLite's default VFS once `make_default` made this one the default.
//!   That reaches connections the code under test opens itself (the worker threads of
//!   `orchestrate::run_pending`) without a test hook in it; every other file passes through.
//!
//! NOTE: `unsafe` FFI, test code only: SQLite's VFS is a C interface, and rusqlite exposes it only
//! through `rusqlite::ffi`. The wrappers change nothing but the return code of the call they fail.

use std::cell::Cell;
use std::collections::HashMap;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use rusqlite::ffi;

pub const NAME: &str = "sweep-faulty";
/// The same VFS under the name it has as SQLite's default (`make_default`).
const DEFAULT_NAME: &str = "sweep-faulty-default";

/// Which calls a per-thread plan counts and fails.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Op {
    /// `xWrite`, `xSync`, `xTruncate`.
    Write,
    /// `xRead`.
    Read,
}

#[derive(Clone, Copy)]
enum Plan {
    Off,
    FailAt { n: u64, sticky: bool, op: Op },
}

thread_local! {
    static PLAN: Cell<Plan> = const { Cell::new(Plan::Off) };
    static SEEN: Cell<u64> = const { Cell::new(0) };
}

/// The `n`th write, sync or truncate from now on this thread fails (1: the next one).
pub fn arm(n: u64, sticky: bool) {
    SEEN.with(|s| s.set(0));
    PLAN.with(|p| {
        p.set(Plan::FailAt {
            n,
            sticky,
            op: Op::Write,
        })
    });
}

/// The `n`th read from now on this thread fails (1: the next one).
pub fn arm_reads(n: u64, sticky: bool) {
    SEEN.with(|s| s.set(0));
    PLAN.with(|p| {
        p.set(Plan::FailAt {
            n,
            sticky,
            op: Op::Read,
        })
    });
}

/// No more faults on this thread; returns the calls counted since `arm` or `arm_reads`.
pub fn disarm() -> u64 {
    PLAN.with(|p| p.set(Plan::Off));
    SEEN.with(|s| s.get())
}

fn thread_fault(op: Op) -> bool {
    match PLAN.with(|p| p.get()) {
        Plan::FailAt { n, sticky, op: o } if o == op => {
            let seen = SEEN.with(|s| {
                s.set(s.get() + 1);
                s.get()
            });
            seen == n || (sticky && seen > n)
        }
        _ => false,
    }
}

/// Faults on one database's files, from any thread.
struct PathPlan {
    prefix: String,
    n: u64,
    sticky: bool,
    seen: AtomicU64,
}

impl PathPlan {
    fn fault_now(&self) -> bool {
        let seen = self.seen.fetch_add(1, Ordering::SeqCst) + 1;
        seen == self.n || (self.sticky && seen > self.n)
    }
}

static PATH_PLANS: Mutex<Vec<Arc<PathPlan>>> = Mutex::new(Vec::new());

/// Armed faults on a database's files; disarmed when dropped.
pub struct PathFault(Arc<PathPlan>);

impl PathFault {
    /// Writes, syncs and truncates of the database's files counted so far.
    pub fn seen(&self) -> u64 {
        self.0.seen.load(Ordering::SeqCst)
    }
}

impl Drop for PathFault {
    fn drop(&mut self) {
        PATH_PLANS
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|p| !Arc::ptr_eq(p, &self.0));
    }
}

/// The `n`th write, sync or truncate from now on of the files of database `db` (any thread, on
/// connections through the default VFS after `make_default`) fails; with `sticky` every one
/// after it too. `n = u64::MAX` only counts.
pub fn arm_path(db: &Path, n: u64, sticky: bool) -> PathFault {
    let plan = Arc::new(PathPlan {
        prefix: db.to_str().expect("a UTF-8 path").to_string(),
        n,
        sticky,
        seen: AtomicU64::new(0),
    });
    PATH_PLANS
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(Arc::clone(&plan));
    PathFault(plan)
}

/// The real VFS, and each wrapped method table with the table it wraps (as addresses).
static REAL: OnceLock<usize> = OnceLock::new();
static TABLES: Mutex<Option<HashMap<usize, usize>>> = Mutex::new(None);
/// The VFS registered as `NAME` (files opened through it follow the per-thread plans).
static NAMED: OnceLock<usize> = OnceLock::new();

/// A file opened through this VFS: its path, and whether it was opened by the name `NAME`.
struct OpenFile {
    path: String,
    named: bool,
}

/// The open files, by the address of their `sqlite3_file`.
static FILES: Mutex<Option<HashMap<usize, OpenFile>>> = Mutex::new(None);

/// Registers the VFS `NAME` (once per process).
pub fn register() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| unsafe {
        let real = ffi::sqlite3_vfs_find(std::ptr::null());
        assert!(!real.is_null(), "SQLite has a default VFS");
        REAL.set(real as usize).unwrap();
        let named = copy_of_real(NAME);
        NAMED.set(named as usize).unwrap();
        let rc = ffi::sqlite3_vfs_register(named, 0);
        assert_eq!(rc, ffi::SQLITE_OK, "registering the VFS");
    });
}

/// Makes this VFS SQLite's default in this process (once), for `arm_path`: a connection opened
/// without a VFS name goes through it from then on, unchanged unless its path is armed.
pub fn make_default() {
    register();
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| unsafe {
        let rc = ffi::sqlite3_vfs_register(copy_of_real(DEFAULT_NAME), 1);
        assert_eq!(rc, ffi::SQLITE_OK, "registering the VFS as the default");
    });
}

/// A copy of the real VFS named `name`, with its `xOpen` wrapped (leaked: SQLite keeps it).
unsafe fn copy_of_real(name: &str) -> *mut ffi::sqlite3_vfs {
    let real = *REAL.get().unwrap() as *mut ffi::sqlite3_vfs;
    let mut v: ffi::sqlite3_vfs = *real;
    v.zName = CString::new(name).unwrap().into_raw();
    v.xOpen = Some(x_open);
    v.pNext = std::ptr::null_mut();
    Box::into_raw(Box::new(v))
}

unsafe extern "C" fn x_open(
    vfs: *mut ffi::sqlite3_vfs,
    name: *const c_char,
    file: *mut ffi::sqlite3_file,
    flags: c_int,
    out: *mut c_int,
) -> c_int {
    let real = *REAL.get().unwrap() as *mut ffi::sqlite3_vfs;
    let rc = ((*real).xOpen.unwrap())(real, name, file, flags, out);
    if rc == ffi::SQLITE_OK && !(*file).pMethods.is_null() {
        (*file).pMethods = wrapped((*file).pMethods);
        let path = if name.is_null() {
            String::new()
        } else {
            CStr::from_ptr(name).to_string_lossy().into_owned()
        };
        let named = NAMED.get().is_some_and(|n| *n == vfs as usize);
        FILES
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get_or_insert_with(HashMap::new)
            .insert(file as usize, OpenFile { path, named });
    }
    rc
}

/// The copy of `orig` with the wrapped methods (made once per table).
fn wrapped(orig: *const ffi::sqlite3_io_methods) -> *const ffi::sqlite3_io_methods {
    let mut tables = TABLES.lock().unwrap_or_else(|e| e.into_inner());
    let tables = tables.get_or_insert_with(HashMap::new);
    if let Some((copy, _)) = tables.iter().find(|(_, o)| **o == orig as usize) {
        return *copy as *const _;
    }
    let mut copy = unsafe { *orig };
    copy.xClose = Some(x_close);
    copy.xRead = Some(x_read);
    copy.xWrite = Some(x_write);
    copy.xSync = Some(x_sync);
    copy.xTruncate = Some(x_truncate);
    let copy = Box::into_raw(Box::new(copy)) as usize;
    tables.insert(copy, orig as usize);
    copy as *const _
}

/// The real method table of a file opened through this VFS.
unsafe fn original(file: *mut ffi::sqlite3_file) -> &'static ffi::sqlite3_io_methods {
    let tables = TABLES.lock().unwrap_or_else(|e| e.into_inner());
    let orig = tables.as_ref().unwrap()[&((*file).pMethods as usize)];
    &*(orig as *const ffi::sqlite3_io_methods)
}

/// Whether this call on `file` fails: by the thread's plan (files opened by `NAME`), or, for a
/// write, by an armed database whose path the file's starts with.
fn fault_now(file: *mut ffi::sqlite3_file, op: Op) -> bool {
    let (named, path) = {
        let files = FILES.lock().unwrap_or_else(|e| e.into_inner());
        match files.as_ref().and_then(|f| f.get(&(file as usize))) {
            Some(f) => (f.named, f.path.clone()),
            None => return false,
        }
    };
    let mut fault = named && thread_fault(op);
    if op == Op::Write && !path.is_empty() {
        let plans: Vec<Arc<PathPlan>> = PATH_PLANS
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter()
            .filter(|p| path.starts_with(&p.prefix))
            .cloned()
            .collect();
        for p in plans {
            fault |= p.fault_now();
        }
    }
    fault
}

unsafe extern "C" fn x_close(file: *mut ffi::sqlite3_file) -> c_int {
    let close = original(file).xClose.unwrap();
    // Forgotten before it is closed: once closed, its memory may hold another thread's file.
    if let Some(f) = FILES.lock().unwrap_or_else(|e| e.into_inner()).as_mut() {
        f.remove(&(file as usize));
    }
    close(file)
}

unsafe extern "C" fn x_read(
    file: *mut ffi::sqlite3_file,
    buf: *mut c_void,
    amount: c_int,
    offset: ffi::sqlite3_int64,
) -> c_int {
    if fault_now(file, Op::Read) {
        return ffi::SQLITE_IOERR_READ;
    }
    (original(file).xRead.unwrap())(file, buf, amount, offset)
}

unsafe extern "C" fn x_write(
    file: *mut ffi::sqlite3_file,
    buf: *const c_void,
    amount: c_int,
    offset: ffi::sqlite3_int64,
) -> c_int {
    if fault_now(file, Op::Write) {
        return ffi::SQLITE_IOERR_WRITE;
    }
    (original(file).xWrite.unwrap())(file, buf, amount, offset)
}

unsafe extern "C" fn x_sync(file: *mut ffi::sqlite3_file, flags: c_int) -> c_int {
    if fault_now(file, Op::Write) {
        return ffi::SQLITE_IOERR_FSYNC;
    }
    (original(file).xSync.unwrap())(file, flags)
}

unsafe extern "C" fn x_truncate(file: *mut ffi::sqlite3_file, size: ffi::sqlite3_int64) -> c_int {
    if fault_now(file, Op::Write) {
        return ffi::SQLITE_IOERR_TRUNCATE;
    }
    (original(file).xTruncate.unwrap())(file, size)
}
