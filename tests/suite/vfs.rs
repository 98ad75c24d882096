//! A SQLite VFS that fails on demand: the default (unix) VFS with its files' `xWrite`, `xSync`
//! and `xTruncate` wrapped, so that the `n`th of them on this thread returns an I/O error (and,
//! `sticky`, every one after it, as a disk that died would). Connections opened through it
//! (`Db::open_vfs(.., Some(vfs::NAME))`) are the only ones it touches; the faults are armed per
//! thread, so tests running beside it see a plain unix VFS.
//!
//! NOTE: `unsafe` FFI, test code only: SQLite's VFS is a C interface, and rusqlite exposes it only
//! through `rusqlite::ffi`. The wrappers change nothing but the return code of the call they fail.

use std::cell::Cell;
use std::collections::HashMap;
use std::ffi::{c_char, c_int, c_void, CString};
use std::sync::{Mutex, OnceLock};

use rusqlite::ffi;

pub const NAME: &str = "sweep-faulty";

#[derive(Clone, Copy)]
enum Plan {
    Off,
    FailAt { n: u64, sticky: bool },
}

thread_local! {
    static PLAN: Cell<Plan> = const { Cell::new(Plan::Off) };
    static SEEN: Cell<u64> = const { Cell::new(0) };
}

/// The `n`th write, sync or truncate from now on this thread fails (1: the next one).
pub fn arm(n: u64, sticky: bool) {
    SEEN.with(|s| s.set(0));
    PLAN.with(|p| p.set(Plan::FailAt { n, sticky }));
}

/// No more faults; returns the writes, syncs and truncates seen since `arm`.
pub fn disarm() -> u64 {
    PLAN.with(|p| p.set(Plan::Off));
    SEEN.with(|s| s.get())
}

fn fault_now() -> bool {
    match PLAN.with(|p| p.get()) {
        Plan::Off => false,
        Plan::FailAt { n, sticky } => {
            let seen = SEEN.with(|s| {
                s.set(s.get() + 1);
                s.get()
            });
            seen == n || (sticky && seen > n)
        }
    }
}

/// The real VFS, and each wrapped method table with the table it wraps (as addresses).
static REAL: OnceLock<usize> = OnceLock::new();
static TABLES: Mutex<Option<HashMap<usize, usize>>> = Mutex::new(None);

/// Registers the VFS `NAME` (once per process).
pub fn register() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| unsafe {
        let real = ffi::sqlite3_vfs_find(std::ptr::null());
        assert!(!real.is_null(), "SQLite has a default VFS");
        REAL.set(real as usize).unwrap();
        let mut v: ffi::sqlite3_vfs = *real;
        v.zName = CString::new(NAME).unwrap().into_raw();
        v.xOpen = Some(x_open);
        v.pNext = std::ptr::null_mut();
        let rc = ffi::sqlite3_vfs_register(Box::into_raw(Box::new(v)), 0);
        assert_eq!(rc, ffi::SQLITE_OK, "registering the VFS");
    });
}

unsafe extern "C" fn x_open(
    _vfs: *mut ffi::sqlite3_vfs,
    name: *const c_char,
    file: *mut ffi::sqlite3_file,
    flags: c_int,
    out: *mut c_int,
) -> c_int {
    let real = *REAL.get().unwrap() as *mut ffi::sqlite3_vfs;
    let rc = ((*real).xOpen.unwrap())(real, name, file, flags, out);
    if rc == ffi::SQLITE_OK && !(*file).pMethods.is_null() {
        (*file).pMethods = wrapped((*file).pMethods);
    }
    rc
}

/// The copy of `orig` with the three wrapped methods (made once per table).
fn wrapped(orig: *const ffi::sqlite3_io_methods) -> *const ffi::sqlite3_io_methods {
    let mut tables = TABLES.lock().unwrap();
    let tables = tables.get_or_insert_with(HashMap::new);
    if let Some((copy, _)) = tables.iter().find(|(_, o)| **o == orig as usize) {
        return *copy as *const _;
    }
    let mut copy = unsafe { *orig };
    copy.xWrite = Some(x_write);
    copy.xSync = Some(x_sync);
    copy.xTruncate = Some(x_truncate);
    let copy = Box::into_raw(Box::new(copy)) as usize;
    tables.insert(copy, orig as usize);
    copy as *const _
}

/// The real method table of a file opened through this VFS.
unsafe fn original(file: *mut ffi::sqlite3_file) -> &'static ffi::sqlite3_io_methods {
    let tables = TABLES.lock().unwrap();
    let orig = tables.as_ref().unwrap()[&((*file).pMethods as usize)];
    &*(orig as *const ffi::sqlite3_io_methods)
}

unsafe extern "C" fn x_write(
    file: *mut ffi::sqlite3_file,
    buf: *const c_void,
    amount: c_int,
    offset: ffi::sqlite3_int64,
) -> c_int {
    if fault_now() {
        return ffi::SQLITE_IOERR_WRITE;
    }
    (original(file).xWrite.unwrap())(file, buf, amount, offset)
}

unsafe extern "C" fn x_sync(file: *mut ffi::sqlite3_file, flags: c_int) -> c_int {
    if fault_now() {
        return ffi::SQLITE_IOERR_FSYNC;
    }
    (original(file).xSync.unwrap())(file, flags)
}

unsafe extern "C" fn x_truncate(file: *mut ffi::sqlite3_file, size: ffi::sqlite3_int64) -> c_int {
    if fault_now() {
        return ffi::SQLITE_IOERR_TRUNCATE;
    }
    (original(file).xTruncate.unwrap())(file, size)
}
