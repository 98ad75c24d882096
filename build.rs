//! Build script: records the git commit of the checkout being built as `SWEEP_GIT_REV`, which
//! `db::code_version` stores with every result. Outside a git checkout (a tarball), or without
//! git, nothing is set and the version is the crate's alone.

use std::path::Path;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()?;
    let text = String::from_utf8(out.stdout).ok()?;
    (out.status.success() && !text.trim().is_empty()).then(|| text.trim().to_string())
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let Some(rev) = git(&["rev-parse", "--short", "HEAD"]) else {
        return;
    };
    // Build again when HEAD moves: a commit, a checkout, a reset. HEAD names the branch, the
    // branch's commit is a loose file under refs/heads (watched as a directory, so that a ref
    // written there for the first time counts) or a line of packed-refs.
    // NOTE: only paths that exist are named: cargo counts a missing one as changed, and would run
    // this script, and build the library again, at every cargo command (a clone whose refs were
    // never packed has no packed-refs).
    for path in ["HEAD", "refs/heads", "packed-refs"] {
        if let Some(p) = git(&["rev-parse", "--git-path", path]) {
            let p = absolute(&p);
            if Path::new(&p).exists() {
                println!("cargo:rerun-if-changed={p}");
            }
        }
    }
    // NOTE: no "modified" mark: the script reruns when HEAD moves, not on every edit, so such a
    // mark would go stale; the commit is what the build started from.
    println!("cargo:rustc-env=SWEEP_GIT_REV={rev}");
}

/// `git rev-parse --git-path` answers relative to the manifest's folder.
fn absolute(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(p)
        .display()
        .to_string()
}
