//! README's claims about the binary, checked against the binary.

use super::sweep;

/// The lines of README's demonstration table: the fenced block that follows the sentence
/// announcing what the demonstration prints.
fn readme_demo_table() -> Vec<String> {
    let readme = include_str!("../../README.md");
    let after = readme
        .split_once("The demonstration itself")
        .expect("README announces the demonstration's output")
        .1;
    let block = after
        .split("```")
        .nth(1)
        .expect("a fenced block follows the announcement");
    block
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(str::to_string)
        .collect()
}

#[test]
fn the_demonstration_prints_readmes_table() {
    let dir = tempfile::tempdir().unwrap();
    let out = sweep()
        .args(["run", "--demo", "--jobs", "2", "--db"])
        .arg(dir.path().join("demo.db"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The table is on stdout, the closing `jobs:` line on stderr (as README shows them, one
    // after the other).
    let stdout = String::from_utf8(out.stdout).unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    let (jobs, table): (Vec<String>, Vec<String>) = readme_demo_table()
        .into_iter()
        .partition(|l| l.starts_with("jobs:"));
    let printed: Vec<&str> = stdout.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(
        printed, table,
        "README's demonstration table differs from what `sweep run --demo` prints"
    );
    assert_eq!(jobs.len(), 1, "README shows the closing line");
    assert!(
        stderr.lines().any(|l| l == jobs[0]),
        "README's `{}` is not in stderr:\n{stderr}",
        jobs[0]
    );
}
