//! Deleting jobs (one, or every one that ended before a cut-off) and keeping the database
//! compact afterwards (SPEC 6.6). The SQLite-only compaction step (incremental vacuum and
//! a WAL checkpoint) is [`Store::compact`] alone.

use std::time::Duration;

use uuid::Uuid;

use super::Store;
use crate::jobs::housekeeping::GcReport;

/// The statuses of jobs that have ended (final); gc deletes only these.
const FINAL_STATUSES: &str =
    "('completed', 'barrier_crossed', 'diverged', 'state_violation', 'cancelled', 'failed')";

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
    pub async fn stored_bytes(&self, scope: &crate::jobs::owners::Scope) -> sqlx::Result<u64> {
        use crate::jobs::owners::Scope;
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
        if self.backend == super::Backend::Postgres {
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

    /// A new database takes 16 KiB pages (4 KiB under a limit below 64 MiB); one made with
    /// 4 KiB pages keeps them, and its page budget under a limit is counted in its own pages.
    #[tokio::test]
    async fn new_databases_take_16_kib_pages_and_old_ones_keep_theirs() {
        let pragma = |store: &Store, name: &'static str| {
            let pool = store.pool.clone();
            async move {
                sqlx::query_scalar::<_, i64>(sqlx::AssertSqlSafe(format!("PRAGMA {name}")))
                    .fetch_one(&pool)
                    .await
                    .unwrap()
            }
        };
        let gib = 1u64 << 30;
        let wal = 64u64 << 20;
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open_limited(dir.path(), Some(gib)).await.unwrap();
        assert_eq!(pragma(&store, "page_size").await, 16384);
        assert_eq!(pragma(&store, "auto_vacuum").await, 2, "incremental");
        assert_eq!(
            pragma(&store, "max_page_count").await as u64,
            (gib - wal) / 16384
        );
        store.close().await;
        let small = tempfile::tempdir().unwrap();
        let store = Store::open_limited(small.path(), Some(32 << 20))
            .await
            .unwrap();
        assert_eq!(pragma(&store, "page_size").await, 4096);
        store.close().await;
        let unlimited = tempfile::tempdir().unwrap();
        let store = Store::open(unlimited.path()).await.unwrap();
        assert_eq!(pragma(&store, "page_size").await, 16384);
        store.close().await;

        // A database made with 4 KiB pages (as before 16 KiB became the default).
        let old = tempfile::tempdir().unwrap();
        {
            use sqlx::ConnectOptions;
            let mut made = sqlx::sqlite::SqliteConnectOptions::new()
                .filename(old.path().join("jobs.sqlite"))
                .create_if_missing(true)
                .page_size(4096)
                .journal_mode(sqlx::sqlite::SqliteJournalMode::Wal)
                .connect()
                .await
                .unwrap();
            sqlx::query("CREATE TABLE scratch (x)")
                .execute(&mut made)
                .await
                .unwrap();
            sqlx::Connection::close(made).await.unwrap();
        }
        let store = Store::open_limited(old.path(), Some(gib)).await.unwrap();
        assert_eq!(pragma(&store, "page_size").await, 4096);
        assert_eq!(
            pragma(&store, "max_page_count").await as u64,
            (gib - wal) / 4096
        );
        store.close().await;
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
            let error = Store::open(dir.path()).await.expect_err("refused");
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
        // The empty schema: one 16 KiB page a table and index.
        let empty = store.disk_size();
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
        assert!(after < empty + 100_000, "{empty}: {before} -> {after}");
        assert_eq!(store.stored_bytes(&scope).await.unwrap(), 0);
    }
}
