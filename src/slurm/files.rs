//! Files written so that a reader never sees half of one: a temporary file in the same folder,
//! fsync, then rename over the target (atomic on POSIX filesystems, NFS and Lustre included).

use std::io::Write;
use std::path::Path;

use anyhow::Context as _;

/// Writes `bytes` to `target` by temporary file and rename, creating the folder if needed.
pub(crate) fn write_atomically(target: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let dir = target
        .parent()
        .with_context(|| format!("`{}` has no folder", target.display()))?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create `{}`", dir.display()))?;
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    // NOTE: the pid and host keep two tasks that write one name (a requeued task racing its
    // earlier self on another node) from sharing a temporary file.
    let tmp = dir.join(format!(
        ".{name}.tmp.{}.{}",
        crate::db::hostname(),
        std::process::id()
    ));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    };
    if let Err(e) = write() {
        let _ = std::fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("cannot write `{}`", tmp.display()));
    }
    std::fs::rename(&tmp, target).with_context(|| {
        let _ = std::fs::remove_file(&tmp);
        format!(
            "cannot rename `{}` to `{}`",
            tmp.display(),
            target.display()
        )
    })?;
    // The rename itself is durable once the folder is synced; failing to sync it (some network
    // filesystems refuse to open folders) only risks losing the file in a node crash.
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Reads `path` and checks its sha256 against `sha256`.
pub(crate) fn read_checked(path: &Path, sha256: &str) -> anyhow::Result<Vec<u8>> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read `{}`", path.display()))?;
    let found = crate::plan::hex_sha256(&bytes);
    if found != sha256 {
        anyhow::bail!(
            "`{}` is damaged: sha256 {} instead of the recorded {}",
            path.display(),
            &found[..12],
            &sha256[..sha256.len().min(12)]
        );
    }
    Ok(bytes)
}
