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
    if !is_sha256(sha256) {
        anyhow::bail!(
            "the sha256 recorded for `{}`, `{}`, is not 64 hex digits",
            path.display(),
            sha256.escape_debug()
        );
    }
    // A regular file only (a damaged record naming `/dev/zero` would read forever).
    let bytes = read_limited(path, u64::MAX)?;
    let found = crate::plan::hex_sha256(&bytes);
    if found != sha256 {
        anyhow::bail!(
            "`{}` is damaged: sha256 {} instead of the recorded {}",
            path.display(),
            &found[..12],
            &sha256[..12]
        );
    }
    Ok(bytes)
}

/// Parses the JSON `text` of the file `path` as a `T`, refusing it with the file, the key (its
/// path in the document, e.g. `tasks[0].jobs[1].key`) and serde's account of the value.
pub(crate) fn parse_json<T: serde::de::DeserializeOwned>(
    path: &Path,
    what: &str,
    text: &[u8],
) -> anyhow::Result<T> {
    let de = &mut serde_json::Deserializer::from_slice(text);
    let v = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
        let at = e.path().to_string();
        let inner = e.into_inner();
        if at == "." || at.is_empty() {
            anyhow::anyhow!("`{}` is not {what}: {inner}", path.display())
        } else {
            anyhow::anyhow!("`{}` is not {what}: key `{at}`: {inner}", path.display())
        }
    })?;
    // Nothing after the value (a record written twice into one file).
    de.end()
        .map_err(|e| anyhow::anyhow!("`{}` is not {what}: {e}", path.display()))?;
    Ok(v)
}

/// A record or manifest is never this large (a manifest of 10^5 jobs is a few hundred MB at
/// most; a result record with its fields a few MB): a larger file is refused before it is read.
pub(crate) const MAX_RECORD_BYTES: u64 = 1 << 30;

/// The bytes of the regular file `path`, refused if larger than `limit`.
pub(crate) fn read_limited(path: &Path, limit: u64) -> anyhow::Result<Vec<u8>> {
    let meta =
        std::fs::metadata(path).with_context(|| format!("cannot read `{}`", path.display()))?;
    if !meta.is_file() {
        anyhow::bail!("`{}` is not a regular file", path.display());
    }
    if meta.len() > limit {
        anyhow::bail!(
            "`{}` is {} bytes, larger than the {limit} bytes allowed",
            path.display(),
            meta.len()
        );
    }
    std::fs::read(path).with_context(|| format!("cannot read `{}`", path.display()))
}

/// Whether `key` is a job key: 64 lowercase hex digits (the sha256 of the job's identity), so
/// that it names a file inside the folder and nothing else.
pub(crate) fn is_job_key(key: &str) -> bool {
    is_sha256(key)
}

/// 64 lowercase hex digits, as `plan::hex_sha256` writes them.
pub(crate) fn is_sha256(s: &str) -> bool {
    s.len() == 64
        && s.bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
}
