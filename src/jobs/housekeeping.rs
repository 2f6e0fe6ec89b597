//! Housekeeping of the data folder (SPEC 6.6): deleting a job with its trajectory,
//! retention (`gc`: deleting the jobs that ended before a cut-off) and keeping the database
//! compact afterwards. The queries are plain SQL; the SQLite-only compaction step
//! (incremental vacuum and a WAL checkpoint) is [`Store::compact`] alone.

use std::time::Duration;

use uuid::Uuid;

use super::store::Store;

/// The statuses of jobs that have ended (final); gc deletes only these.
const FINAL_STATUSES: &str =
    "('completed', 'barrier_crossed', 'diverged', 'state_violation', 'cancelled', 'failed')";

/// What a gc did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, utoipa::ToSchema)]
pub struct GcReport {
    /// Jobs deleted, each with its trajectory.
    pub deleted: u64,
    /// The database's size on disk before and after (bytes; the file and its WAL).
    pub bytes_before: u64,
    pub bytes_after: u64,
}

/// Parses a retention duration: a whole number and a unit, `s`, `m`, `h`, `d` or `w`
/// (`30d`, `12h`, `90m`). The error says what was wrong and what is expected.
pub fn parse_duration(text: &str) -> Result<Duration, String> {
    let text = text.trim();
    let expected = "a whole number followed by s, m, h, d or w (e.g. 30d, 12h, 90m)";
    let split = text
        .find(|c: char| !c.is_ascii_digit())
        .unwrap_or(text.len());
    let (number, unit) = text.split_at(split);
    if number.is_empty() {
        return Err(format!("`{text}` is not a duration: expected {expected}"));
    }
    let number: u64 = number
        .parse()
        .map_err(|_| format!("`{text}`: the number is too large"))?;
    let seconds = match unit {
        "s" => 1,
        "m" => 60,
        "h" => 3600,
        "d" => 86_400,
        "w" => 7 * 86_400,
        "" => return Err(format!("`{text}` has no unit: expected {expected}")),
        other => {
            return Err(format!(
                "`{text}`: unknown unit `{other}`: expected {expected}"
            ))
        }
    };
    let total = number
        .checked_mul(seconds)
        .filter(|&s| s <= 100 * 365 * 86_400)
        .ok_or_else(|| format!("`{text}` is longer than 100 years"))?;
    if total == 0 {
        return Err(format!(
            "`{text}` is zero: gc would delete every ended job; give a duration > 0"
        ));
    }
    Ok(Duration::from_secs(total))
}

impl Store {
    /// Deletes a job and its trajectory in one transaction; false when there was none.
    pub async fn delete_job(&self, id: Uuid) -> sqlx::Result<bool> {
        let mut transaction = self.pool.begin().await?;
        sqlx::query("DELETE FROM trajectories WHERE job_id = $1")
            .bind(id.to_string())
            .execute(&mut *transaction)
            .await?;
        let deleted = sqlx::query("DELETE FROM jobs WHERE id = $1")
            .bind(id.to_string())
            .execute(&mut *transaction)
            .await?;
        transaction.commit().await?;
        Ok(deleted.rows_affected() > 0)
    }

    /// The jobs that ended before `cutoff` (ms since the epoch; a job without an end time
    /// counts from its submission), oldest first, at most `limit`.
    pub async fn ended_before(&self, cutoff: i64, limit: u32) -> sqlx::Result<Vec<Uuid>> {
        let ids: Vec<String> = sqlx::query_scalar(sqlx::AssertSqlSafe(format!(
            "SELECT id FROM jobs WHERE status IN {FINAL_STATUSES} \
             AND COALESCE(finished_at, created_at) < $1 ORDER BY seq LIMIT $2"
        )))
        .bind(cutoff)
        .bind(limit as i64)
        .fetch_all(&self.pool)
        .await?;
        Ok(ids
            .iter()
            .filter_map(|id| Uuid::parse_str(id).ok())
            .collect())
    }

    /// The bytes of stored trajectories and specs of the jobs in `scope`: what an export
    /// of them holds before compression.
    pub async fn stored_bytes(&self, scope: &super::owners::Scope) -> sqlx::Result<u64> {
        use super::owners::Scope;
        let (workspace, member) = match scope {
            Scope::All => (None, None),
            Scope::Workspace(workspace) => (Some(workspace.as_str()), None),
            Scope::Owner(owner) => (Some(owner.workspace.as_str()), Some(owner.member.as_str())),
        };
        let bytes: i64 = sqlx::query_scalar(
            "SELECT COALESCE(SUM(LENGTH(j.spec) + COALESCE(LENGTH(j.statistics), 0)              + COALESCE(LENGTH(j.design), 0) + COALESCE(LENGTH(t.data), 0)), 0)              FROM jobs j LEFT JOIN trajectories t ON t.job_id = j.id              WHERE ($1 IS NULL OR j.workspace = $1) AND ($2 IS NULL OR j.owner = $2)",
        )
        .bind(workspace)
        .bind(member)
        .fetch_one(&self.pool)
        .await?;
        Ok(bytes.max(0) as u64)
    }

    /// The database's size on disk: the file and its write-ahead log.
    pub fn disk_size(&self) -> u64 {
        let Some(file) = self.file() else { return 0 };
        let size = |path: &std::path::Path| std::fs::metadata(path).map_or(0, |m| m.len());
        let mut wal = file.clone().into_os_string();
        wal.push("-wal");
        size(&file) + size(std::path::Path::new(&wal))
    }

    /// The database file, if the store is one (SQLite).
    fn file(&self) -> Option<std::path::PathBuf> {
        self.file.clone()
    }

    /// Gives the pages that deletions freed back to the disk: SQLite's incremental vacuum
    /// (the database is created with `auto_vacuum = INCREMENTAL`; an older one is vacuumed
    /// whole once to become so) and a checkpoint that truncates the write-ahead log. The
    /// one SQLite-specific step of housekeeping.
    pub async fn compact(&self) -> sqlx::Result<()> {
        // PostgreSQL's autovacuum gives deleted rows' space back by itself.
        if self.backend == super::store::Backend::Postgres {
            return Ok(());
        }
        let mut connection = self.pool.acquire().await?;
        let mode: i64 = sqlx::query_scalar("PRAGMA auto_vacuum")
            .fetch_one(&mut *connection)
            .await?;
        if mode != 2 {
            sqlx::query("PRAGMA auto_vacuum = INCREMENTAL")
                .execute(&mut *connection)
                .await?;
            sqlx::query("VACUUM").execute(&mut *connection).await?;
        } else {
            sqlx::query("PRAGMA incremental_vacuum")
                .execute(&mut *connection)
                .await?;
        }
        // A checkpoint waits for readers that are mid-transaction (answering busy = 1
        // rather than failing): try a few times.
        for _ in 0..20 {
            let (busy, _, _): (i64, i64, i64) = sqlx::query_as("PRAGMA wal_checkpoint(TRUNCATE)")
                .fetch_one(&mut *connection)
                .await?;
            if busy == 0 {
                break;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        Ok(())
    }

    /// Deletes every job that ended more than `older_than` before `now`, except those in
    /// `keep` (jobs still in memory), then compacts the database.
    pub async fn gc(
        &self,
        older_than: Duration,
        now: i64,
        keep: &std::collections::HashSet<Uuid>,
    ) -> sqlx::Result<GcReport> {
        let bytes_before = self.disk_size();
        let cutoff = now.saturating_sub(older_than.as_millis().min(i64::MAX as u128) as i64);
        let mut deleted = 0;
        let mut skipped = std::collections::HashSet::new();
        loop {
            let batch = self
                .ended_before(cutoff, 256 + skipped.len() as u32)
                .await?;
            let mut progressed = false;
            for id in batch {
                if skipped.contains(&id) {
                    continue;
                }
                if keep.contains(&id) {
                    skipped.insert(id);
                    continue;
                }
                if self.delete_job(id).await? {
                    deleted += 1;
                    progressed = true;
                }
            }
            if !progressed {
                break;
            }
        }
        if deleted > 0 {
            self.compact().await?;
        }
        Ok(GcReport {
            deleted,
            bytes_before,
            bytes_after: self.disk_size(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_parse_with_their_units_and_bad_ones_say_why() {
        assert_eq!(parse_duration("30d"), Ok(Duration::from_secs(30 * 86_400)));
        assert_eq!(parse_duration("12h"), Ok(Duration::from_secs(12 * 3600)));
        assert_eq!(parse_duration("90m"), Ok(Duration::from_secs(90 * 60)));
        assert_eq!(parse_duration("45s"), Ok(Duration::from_secs(45)));
        assert_eq!(parse_duration("2w"), Ok(Duration::from_secs(14 * 86_400)));
        for bad in [
            "",
            "d",
            "30",
            "30x",
            "1.5d",
            "-3d",
            "0d",
            "99999999999999999999d",
            "999999w",
        ] {
            let error = parse_duration(bad).unwrap_err();
            assert!(error.contains('`'), "{bad:?}: {error}");
        }
        assert!(parse_duration("30x")
            .unwrap_err()
            .contains("unknown unit `x`"));
        assert!(parse_duration("30").unwrap_err().contains("no unit"));
    }
}

#[cfg(test)]
mod size_tests {
    use super::*;

    #[tokio::test]
    async fn a_limited_store_refuses_to_grow_past_its_size() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open_limited(dir.path(), Some(256 * 1024))
            .await
            .unwrap();
        let pages: i64 = sqlx::query_scalar("PRAGMA max_page_count")
            .fetch_one(&store.pool)
            .await
            .unwrap();
        // A quarter of the 256 KiB is kept for the WAL.
        assert_eq!(pages, 48);
        let wal: i64 = sqlx::query_scalar("PRAGMA journal_size_limit")
            .fetch_one(&store.pool)
            .await
            .unwrap();
        assert_eq!(wal, 64 * 1024);
        sqlx::query("CREATE TABLE scratch (x BLOB)")
            .execute(&store.pool)
            .await
            .unwrap();
        let small = sqlx::query("INSERT INTO scratch VALUES (zeroblob(1000))")
            .execute(&store.pool)
            .await;
        assert!(small.is_ok(), "{small:?}");
        let error = sqlx::query("INSERT INTO scratch VALUES (zeroblob(1000000))")
            .execute(&store.pool)
            .await
            .unwrap_err();
        assert!(crate::jobs::is_full(&error), "{error:?}");
    }

    /// A file that is not a database, or one whose pages are damaged, is refused at once
    /// with the file's name, not after the pool's acquire timeout.
    #[tokio::test]
    async fn a_damaged_database_file_is_named_within_a_second() {
        let mut damaged_pages = b"SQLite format 3\0".to_vec();
        damaged_pages.extend(std::iter::repeat_n(0xA5u8, 8192));
        for contents in [b"{\"not\": \"a database\"}\n".to_vec(), damaged_pages] {
            let dir = tempfile::tempdir().unwrap();
            let file = dir.path().join("jobs.sqlite");
            std::fs::write(&file, &contents).unwrap();
            let began = std::time::Instant::now();
            let error = Store::open(dir.path()).await.err().expect("refused");
            assert!(began.elapsed() < std::time::Duration::from_secs(1));
            let message = format!("{error:#}");
            assert!(message.contains(&file.display().to_string()), "{message}");
            assert_eq!(
                std::fs::read(&file).unwrap(),
                contents,
                "the file is left as it was"
            );
        }
    }

    #[tokio::test]
    async fn a_deleted_trajectory_gives_its_pages_back_to_the_disk() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).await.unwrap();
        let mode: i64 = sqlx::query_scalar("PRAGMA auto_vacuum")
            .fetch_one(&store.pool)
            .await
            .unwrap();
        assert_eq!(mode, 2, "incremental");
        let id = Uuid::new_v4();
        sqlx::query(
            "INSERT INTO jobs (id, status, created_at, spec, warnings, t_end) \
             VALUES (?, 'completed', 0, '{}', '[]', 1)",
        )
        .bind(id.to_string())
        .execute(&store.pool)
        .await
        .unwrap();
        sqlx::query("INSERT INTO trajectories VALUES (?, 1, 250000, zeroblob(2000000))")
            .bind(id.to_string())
            .execute(&store.pool)
            .await
            .unwrap();
        let scope = crate::jobs::owners::Scope::All;
        assert_eq!(store.stored_bytes(&scope).await.unwrap(), 2 + 2_000_000);
        let before = store.disk_size();
        assert!(before > 2_000_000, "{before}");
        assert!(store.delete_job(id).await.unwrap());
        assert!(!store.delete_job(id).await.unwrap());
        store.compact().await.unwrap();
        let after = store.disk_size();
        assert!(after < 200_000, "{before} -> {after}");
        assert_eq!(store.stored_bytes(&scope).await.unwrap(), 0);
    }
}
