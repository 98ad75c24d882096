//! Engine state blobs: inline in `states.bytes` up to `INLINE_LIMIT`, else in a file beside the
//! database named by its hash. Either way the sha256 is stored and checked on every read.

use std::io::Write;
use std::path::PathBuf;

use rusqlite::{params, OptionalExtension, Transaction};

use super::{now, Db, DbError};
use crate::plan::hex_sha256;

/// States larger than this live in files in `Db::blob_dir`.
// NOTE: a 1800-disk state is ~100 kB; SQLite handles blobs of that size inline at no cost, and
// files keep the database small for 10^5-disk scenes.
pub const INLINE_LIMIT: usize = 4 << 20;

/// A state written by `put_state`; `file` is set when the bytes went to a new file, which the
/// caller removes if its transaction fails.
pub(crate) struct PutState {
    pub id: i64,
    pub file: Option<PathBuf>,
}

impl Db {
    /// Inserts a state row (and writes its file first when it is large) inside `tx`.
    pub(crate) fn put_state(
        &self,
        tx: &Transaction<'_>,
        job_id: i64,
        kind: &str,
        sim_time: f64,
        bytes: &[u8],
    ) -> Result<PutState, DbError> {
        let sha = hex_sha256(bytes);
        let mut file = None;
        let (inline, rel): (Option<&[u8]>, Option<String>) = if bytes.len() <= INLINE_LIMIT {
            (Some(bytes), None)
        } else {
            let dir = self.blob_dir();
            std::fs::create_dir_all(&dir).map_err(|source| DbError::Io {
                what: "create",
                path: dir.clone(),
                source,
            })?;
            let name = format!("{sha}.state");
            let target = dir.join(&name);
            if !target.exists() {
                write_file_atomically(&target, bytes)?;
                file = Some(target);
            }
            let dir_name = dir
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            (None, Some(format!("{dir_name}/{name}")))
        };
        let r = tx.execute(
            "INSERT INTO states (job_id, kind, sim_time, size, sha256, bytes, path, created_at)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
            params![
                job_id,
                kind,
                sim_time,
                bytes.len() as i64,
                sha,
                inline,
                rel,
                now()
            ],
        );
        if let Err(e) = r {
            if let Some(f) = &file {
                let _ = std::fs::remove_file(f);
            }
            return Err(self.err(e));
        }
        Ok(PutState {
            id: tx.last_insert_rowid(),
            file,
        })
    }

    /// Reads a state's bytes and checks its sha256.
    pub fn get_state(&self, state_id: i64) -> Result<Vec<u8>, DbError> {
        let row = self
            .conn
            .query_row(
                "SELECT s.kind, s.sha256, s.bytes, s.path, j.job_key FROM states s JOIN jobs j ON j.id = s.job_id
                 WHERE s.id = ?1",
                [state_id],
                |r| {
                    Ok((
                        r.get::<_, String>(0)?,
                        r.get::<_, String>(1)?,
                        r.get::<_, Option<Vec<u8>>>(2)?,
                        r.get::<_, Option<String>>(3)?,
                        r.get::<_, String>(4)?,
                    ))
                },
            )
            .optional()
            .map_err(|e| self.err(e))?
            .ok_or_else(|| DbError::NoSuchJob(format!("state {state_id}")))?;
        let (kind, sha, inline, rel, job) = row;
        let damaged = |why: String| DbError::StateDamaged {
            state: state_id,
            kind: kind.clone(),
            job: job.clone(),
            why,
        };
        let bytes = match (inline, rel) {
            (Some(b), _) => b,
            (None, Some(rel)) => {
                let p = self.path.with_file_name(&rel);
                std::fs::read(&p)
                    .map_err(|e| damaged(format!("cannot read its file `{}`: {e}", p.display())))?
            }
            (None, None) => return Err(damaged("it has neither bytes nor a file".into())),
        };
        let computed = hex_sha256(&bytes);
        if computed != sha {
            return Err(damaged(format!(
                "sha256 mismatch (stored {}, computed {})",
                &sha[..12],
                &computed[..12]
            )));
        }
        Ok(bytes)
    }

    /// The id of the final state of a job, if it has one.
    pub fn final_state_id(&self, job_id: i64) -> Result<Option<i64>, DbError> {
        self.conn
            .query_row(
                "SELECT id FROM states WHERE job_id = ?1 AND kind = 'final'",
                [job_id],
                |r| r.get(0),
            )
            .optional()
            .map_err(|e| self.err(e))
    }

    /// Deletes state rows of `job_id` of kind `kind` except `keep`, inside `tx`; returns the files
    /// that only they referenced, for the caller to remove after commit.
    pub(crate) fn drop_states(
        &self,
        tx: &Transaction<'_>,
        job_id: i64,
        kind: &str,
        keep: Option<i64>,
    ) -> Result<Vec<PathBuf>, DbError> {
        let e = |e| self.err(e);
        let keep = keep.unwrap_or(-1);
        let mut files = Vec::new();
        {
            let mut st = tx
                .prepare("SELECT path FROM states WHERE job_id = ?1 AND kind = ?2 AND id <> ?3 AND path IS NOT NULL")
                .map_err(e)?;
            let rows = st
                .query_map(params![job_id, kind, keep], |r| r.get::<_, String>(0))
                .map_err(e)?;
            for p in rows {
                files.push(p.map_err(e)?);
            }
        }
        tx.execute(
            "DELETE FROM states WHERE job_id = ?1 AND kind = ?2 AND id <> ?3",
            params![job_id, kind, keep],
        )
        .map_err(e)?;
        let mut orphans = Vec::new();
        for rel in files {
            let still: i64 = tx
                .query_row("SELECT count(*) FROM states WHERE path = ?1", [&rel], |r| {
                    r.get(0)
                })
                .map_err(e)?;
            if still == 0 {
                orphans.push(self.path.with_file_name(rel));
            }
        }
        Ok(orphans)
    }

    /// Corrupts a stored state in place (flips one byte, keeping the hash): for tests of the
    /// damaged-state path.
    pub fn damage_state(&self, state_id: i64) -> Result<(), DbError> {
        let e = |e| self.err(e);
        let bytes: Option<Vec<u8>> = self
            .conn
            .query_row("SELECT bytes FROM states WHERE id = ?1", [state_id], |r| {
                r.get(0)
            })
            .map_err(e)?;
        let mut bytes =
            bytes.ok_or_else(|| DbError::NoSuchJob(format!("inline state {state_id}")))?;
        let mid = bytes.len() / 2;
        if let Some(b) = bytes.get_mut(mid) {
            *b ^= 0x5a;
        }
        self.conn
            .execute(
                "UPDATE states SET bytes = ?1 WHERE id = ?2",
                params![bytes, state_id],
            )
            .map_err(e)?;
        Ok(())
    }
}

fn write_file_atomically(target: &std::path::Path, bytes: &[u8]) -> Result<(), DbError> {
    let tmp = target.with_extension(format!("tmp{}", std::process::id()));
    let io = |what, source| DbError::Io {
        what,
        path: tmp.clone(),
        source,
    };
    let mut f = std::fs::File::create(&tmp).map_err(|e| io("create", e))?;
    if let Err(e) = f.write_all(bytes).and_then(|_| f.sync_all()) {
        let _ = std::fs::remove_file(&tmp);
        return Err(if e.raw_os_error() == Some(libc::ENOSPC) {
            DbError::Full {
                path: target.into(),
            }
        } else {
            io("write", e)
        });
    }
    std::fs::rename(&tmp, target).map_err(|e| io("rename", e))
}
