//! Job storage: an embedded SQLite database in the data folder (the default), or a
//! PostgreSQL server that many replicas share (`--database postgres://...`, SPEC 6.7),
//! created with its migrations on first start. Trajectories are one BLOB (BYTEA) of
//! little-endian f64 columns.
//!
//! Both backends run through sqlx's `Any` driver with the same SQL text for every query:
//! placeholders are `$1`, `$2`, ... (which SQLite reads as numbered parameters too), and
//! the few expressions the two dialects spell differently come from [`Backend`].

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use sqlx::any::AnyPoolOptions;
use sqlx::AnyPool;
use sqlx::{Connection, Executor};

pub mod chunks;
pub mod column;
mod jobs;
pub use jobs::DAMAGED;
mod frames;
mod gc;
mod lab;
mod leases;
mod workspaces;

pub use super::model::{Blob, Columns, EnsembleInfo, Finish, JobRecord};

/// Where the jobs are stored (`--database`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Database {
    /// An SQLite file (the default: `jobs.sqlite` in the data folder).
    Sqlite(PathBuf),
    /// A PostgreSQL server, by its URL (`postgres://USER:PASSWORD@HOST:PORT/DATABASE`).
    Postgres(String),
}

impl Database {
    /// Reads a `--database` URL: `sqlite://PATH` (`sqlite:PATH` too) or `postgres://...`
    /// (`postgresql://...` too).
    pub fn parse(url: &str) -> Result<Database, String> {
        let url = url.trim();
        if let Some(path) = url
            .strip_prefix("sqlite://")
            .or_else(|| url.strip_prefix("sqlite:"))
        {
            if path.is_empty() || path.contains('?') {
                return Err(format!(
                    "`{url}`: an SQLite URL is sqlite://PATH, a file path without options"
                ));
            }
            return Ok(Database::Sqlite(PathBuf::from(path)));
        }
        if url.starts_with("postgres://") || url.starts_with("postgresql://") {
            url.parse::<sqlx::postgres::PgConnectOptions>()
                .map_err(|e| format!("`{}`: {e}", redact(url)))?;
            return Ok(Database::Postgres(url.to_string()));
        }
        Err(format!(
            "`{}`: not a database URL; use sqlite://PATH or postgres://USER@HOST:PORT/DATABASE",
            redact(url)
        ))
    }

    pub fn backend(&self) -> Backend {
        match self {
            Database::Sqlite(_) => Backend::Sqlite,
            Database::Postgres(_) => Backend::Postgres,
        }
    }

    /// The URL without its password, for logs and errors.
    pub fn display(&self) -> String {
        match self {
            Database::Sqlite(path) => format!("sqlite://{}", path.display()),
            Database::Postgres(url) => redact(url),
        }
    }
}

/// A URL with its password (`scheme://user:PASSWORD@host/...`) replaced by `***`.
fn redact(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_string();
    };
    let authority_end = rest.find(['/', '?']).unwrap_or(rest.len());
    let (authority, tail) = rest.split_at(authority_end);
    match authority.rsplit_once('@') {
        Some((user_info, host)) => {
            let user = user_info.split(':').next().unwrap_or_default();
            let hidden = if user_info.contains(':') { ":***" } else { "" };
            format!("{scheme}://{user}{hidden}@{host}{tail}")
        }
        None => url.to_string(),
    }
}

/// The SQL dialect of a store: the few expressions SQLite and PostgreSQL spell differently.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    Sqlite,
    Postgres,
}

impl Backend {
    /// The `statistics` column as text without its `bands` (listings never parse them).
    fn statistics_without_bands(self) -> &'static str {
        match self {
            Backend::Sqlite => "json_remove(statistics, '$.bands')",
            Backend::Postgres => "(statistics::jsonb - 'bands')::text",
        }
    }

    /// A JSON array (as text) of the member names of workspace `w`, instructor first.
    pub(super) fn workspace_members(self) -> &'static str {
        match self {
            Backend::Sqlite => {
                "(SELECT json_group_array(member) FROM (SELECT member FROM tokens t \
                 WHERE t.workspace_id = w.id ORDER BY role, member))"
            }
            Backend::Postgres => {
                "(SELECT coalesce(json_agg(member ORDER BY role, member), '[]'::json)::text \
                 FROM tokens t WHERE t.workspace_id = w.id)"
            }
        }
    }
}

/// A replica's hold on the jobs it claimed (SPEC 6.7).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Lease {
    /// The replica's id, unique to this process.
    pub owner: String,
    /// Milliseconds since the Unix epoch.
    pub expires: i64,
}

/// How long a start waits for a database server that does not answer (yet).
pub const CONNECT_WAIT: Duration = Duration::from_secs(30);

/// The database of jobs.
#[derive(Debug, Clone)]
pub struct Store {
    pool: AnyPool,
    backend: Backend,
    /// The SQLite file; None on PostgreSQL.
    file: Option<PathBuf>,
    /// The bytes kept for SQLite's write-ahead log under `--max-db-bytes` (see
    /// [`Store::hold_wal`]); None without a limit.
    wal_budget: Option<u64>,
}

/// The migrations of each backend, with the same versions.
static SQLITE_MIGRATIONS: sqlx::migrate::Migrator = sqlx::migrate!("./migrations");
static POSTGRES_MIGRATIONS: sqlx::migrate::Migrator = sqlx::migrate!("./migrations/postgres");

impl Store {
    /// Opens (creating if needed) `jobs.sqlite` in `data` and runs the migrations.
    pub async fn open(data: &Path) -> anyhow::Result<Store> {
        Store::open_limited(data, None).await
    }

    /// [`Store::open`], with the database held to at most `max_bytes` (`--max-db-bytes`):
    /// past it a write fails as on a full disk.
    pub async fn open_limited(data: &Path, max_bytes: Option<u64>) -> anyhow::Result<Store> {
        std::fs::create_dir_all(data)
            .map_err(|e| anyhow::anyhow!("creating the data folder {}: {e}", data.display()))?;
        Store::connect(
            &Database::Sqlite(data.join("jobs.sqlite")),
            CONNECT_WAIT,
            max_bytes,
        )
        .await
    }

    /// Opens `database` and runs its migrations; an SQLite file is held to at most
    /// `max_bytes`. A server that cannot be reached is tried again with a growing pause
    /// for up to `wait`; a schema newer than this build's migrations is refused with its
    /// version.
    pub async fn connect(
        database: &Database,
        wait: Duration,
        max_bytes: Option<u64>,
    ) -> anyhow::Result<Store> {
        sqlx::any::install_default_drivers();
        let (pool, migrator) = match database {
            Database::Sqlite(file) => (open_sqlite(file, max_bytes).await?, &SQLITE_MIGRATIONS),
            Database::Postgres(url) => (
                open_postgres(url, &database.display(), wait).await?,
                &POSTGRES_MIGRATIONS,
            ),
        };
        migrate(&pool, migrator, &database.display()).await?;
        Ok(Store {
            pool,
            backend: database.backend(),
            file: match database {
                Database::Sqlite(file) => Some(file.clone()),
                Database::Postgres(_) => None,
            },
            wal_budget: match database {
                Database::Sqlite(_) => max_bytes.map(wal_budget),
                Database::Postgres(_) => None,
            },
        })
    }

    /// Keeps SQLite's write-ahead log inside its share of `--max-db-bytes`. SQLite's own
    /// checkpoints cannot restart the log while readers keep arriving, so under a steady
    /// stream of reads it grows past any limit; past a quarter of its budget the log is
    /// checkpointed and truncated here (waiting for the readers of the moment), which leaves
    /// three quarters for the writes of other connections until their next call. An error that reads as a
    /// full disk when it cannot be brought back inside its budget, so a caller refuses the
    /// write rather than grow the files past the limit.
    pub async fn hold_wal(&self) -> sqlx::Result<()> {
        let (Some(budget), Some(file)) = (self.wal_budget, self.file.as_ref()) else {
            return Ok(());
        };
        let mut wal = file.clone().into_os_string();
        wal.push("-wal");
        let size = || std::fs::metadata(&wal).map_or(0, |m| m.len());
        if size() <= budget / 4 {
            return Ok(());
        }
        let mut connection = self.pool.acquire().await?;
        for _ in 0..40 {
            let (busy, _, _): (i64, i64, i64) = sqlx::query_as("PRAGMA wal_checkpoint(TRUNCATE)")
                .fetch_one(&mut *connection)
                .await?;
            if busy == 0 || size() <= budget / 4 {
                return Ok(());
            }
            tokio::time::sleep(Duration::from_millis(25)).await;
        }
        if size() <= budget {
            return Ok(());
        }
        Err(sqlx::Error::Io(std::io::Error::new(
            std::io::ErrorKind::StorageFull,
            format!(
                "the write-ahead log holds {} bytes, past its {budget} of --max-db-bytes, \
                 and readers keep it from being truncated",
                size()
            ),
        )))
    }

    pub fn backend(&self) -> Backend {
        self.backend
    }

    pub async fn close(&self) {
        self.pool.close().await;
    }
}

/// The SQLite file as a single server opens it: incremental auto-vacuum (deleted jobs give
/// their pages back, see `Store::compact`), WAL journal, normal sync, foreign keys, a 10 s
/// busy timeout, four connections; at most `max_bytes` (`--max-db-bytes`), past which a
/// write fails as on a full disk.
async fn open_sqlite(file: &Path, max_bytes: Option<u64>) -> anyhow::Result<AnyPool> {
    if std::fs::metadata(file).is_ok_and(|m| m.len() == 0) {
        anyhow::bail!(
            "the database {} is empty (0 bytes): it was truncated or lost, and starting would \
             lose every job it held; restore it from a backup, or delete it to start anew",
            file.display()
        );
    }
    // A file that is not SQLite's is said at once, naming it (a pool would try to open it
    // again and again until its acquire timeout).
    if let Ok(mut opened) = std::fs::File::open(file) {
        let mut header = [0u8; 16];
        let read = std::io::Read::read(&mut opened, &mut header).unwrap_or(0);
        if read > 0 && (read < 16 || &header != b"SQLite format 3\0") {
            anyhow::bail!(
                "the database {} is not an SQLite database (its first bytes are not SQLite's \
                 header): restore it from a backup, or move it away to start anew",
                file.display()
            );
        }
    }
    let folder = file.parent().unwrap_or(Path::new("."));
    // The path is percent-encoded where an URL would read it otherwise.
    let path = file
        .to_string_lossy()
        .replace('%', "%25")
        .replace('?', "%3F")
        .replace('#', "%23");
    // page_size, then auto_vacuum, then journal_mode: the first two take effect on a new,
    // empty database only (an existing file keeps its own), page_size only before any
    // other pragma marks the file.
    let page_size = new_page_size(max_bytes);
    let base = format!(
        "PRAGMA page_size = {page_size}; PRAGMA auto_vacuum = INCREMENTAL; \
         PRAGMA journal_mode = WAL; PRAGMA synchronous = NORMAL; PRAGMA foreign_keys = ON; \
         PRAGMA busy_timeout = 10000;"
    );
    let url = format!("sqlite://{path}?mode=rwc");
    let opening = |e: sqlx::Error| anyhow::anyhow!("opening the database {}: {e}", file.display());
    // One connection first, with the pragmas: a damaged file fails here at once.
    let mut probe = sqlx::AnyConnection::connect(&url).await.map_err(opening)?;
    probe
        .execute(sqlx::AssertSqlSafe(base.clone()))
        .await
        .map_err(opening)?;
    let mut pragmas = base;
    if let Some(bytes) = max_bytes {
        // The file's own page size (an older database keeps the one it was made with).
        let page: i64 = sqlx::query_scalar("PRAGMA page_size")
            .fetch_one(&mut probe)
            .await
            .map_err(opening)?;
        let page = page.max(512) as u64;
        // The WAL counts against the limit: a quarter of it (at most 64 MiB) is kept for the
        // WAL, which is checkpointed at half that and truncated back to it afterwards; the
        // rest bounds the database file's pages.
        let wal = wal_budget(bytes);
        let limits = format!(
            " PRAGMA max_page_count = {}; PRAGMA journal_size_limit = {wal}; \
             PRAGMA wal_autocheckpoint = {};",
            ((bytes - wal) / page).max(1),
            (wal / page / 2).max(1)
        );
        probe
            .execute(sqlx::AssertSqlSafe(limits.clone()))
            .await
            .map_err(opening)?;
        pragmas.push_str(&limits);
    }
    let pragmas: std::sync::Arc<str> = pragmas.into();
    let _ = probe.close().await;
    AnyPoolOptions::new()
        .max_connections(4)
        .after_connect(move |connection, _| {
            let pragmas = std::sync::Arc::clone(&pragmas);
            Box::pin(async move {
                connection
                    .execute(sqlx::AssertSqlSafe(pragmas.to_string()))
                    .await?;
                Ok(())
            })
        })
        .connect(&url)
        .await
        .map_err(|e| anyhow::anyhow!("opening the database in {}: {e}", folder.display()))
}

/// The page size of a new SQLite database: 16 KiB, so that a trajectory (about 520 KB for
/// a preset run) is written in a quarter of the system calls 4 KiB pages take (each page
/// is written to the log, read back and written to the file at a checkpoint); 4 KiB under
/// a `--max-db-bytes` below 64 MiB, where the empty schema's pages (one a table and index)
/// would take a large share of the limit.
fn new_page_size(max_bytes: Option<u64>) -> u32 {
    match max_bytes {
        Some(bytes) if bytes < 64 << 20 => 4096,
        _ => 16384,
    }
}

/// The share of `--max-db-bytes` kept for SQLite's write-ahead log: a quarter, at most
/// 64 MiB.
fn wal_budget(max_bytes: u64) -> u64 {
    (max_bytes / 4).min(64 << 20)
}

/// A pool on a PostgreSQL server, waiting up to `wait` for it to answer.
async fn open_postgres(url: &str, shown: &str, wait: Duration) -> anyhow::Result<AnyPool> {
    let began = Instant::now();
    let mut pause = Duration::from_millis(100);
    loop {
        // One connection first: it fails at once when nobody listens, where a pool would
        // keep trying until its acquire timeout.
        let attempt = match sqlx::AnyConnection::connect(url).await {
            Ok(connection) => {
                let _ = connection.close().await;
                AnyPoolOptions::new()
                    .max_connections(8)
                    .acquire_timeout(Duration::from_secs(30))
                    .connect(url)
                    .await
            }
            Err(error) => Err(error),
        };
        match attempt {
            Ok(pool) => return Ok(pool),
            // A refused password or an unknown database will not change by waiting.
            Err(sqlx::Error::Database(error)) => {
                anyhow::bail!("the database {shown} refused the connection: {error}")
            }
            Err(error) if began.elapsed() + pause > wait => anyhow::bail!(
                "cannot reach the database {shown} (tried for {:.0} s): {error}",
                began.elapsed().as_secs_f64()
            ),
            Err(error) => {
                tracing::warn!(database = shown, %error, retry_in_ms = pause.as_millis() as u64,
                    "the database does not answer yet; trying again");
                tokio::time::sleep(pause).await;
                pause = (pause * 2).min(Duration::from_secs(2));
            }
        }
    }
}

/// Runs the migrations; a schema that a newer backstep migrated is refused with its version.
async fn migrate(
    pool: &AnyPool,
    migrator: &sqlx::migrate::Migrator,
    shown: &str,
) -> anyhow::Result<()> {
    let latest = migrator.iter().map(|m| m.version).max().unwrap_or(0);
    match migrator.run(pool).await {
        Ok(()) => Ok(()),
        Err(sqlx::migrate::MigrateError::VersionMissing(version)) if version > latest => {
            anyhow::bail!(
                "the database {shown} has schema version {version}, newer than this backstep's \
                 (latest {latest}): it was upgraded by a newer backstep; run that version (or \
                 newer) against it"
            )
        }
        Err(error) => anyhow::bail!("migrating the database {shown}: {error}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectory_blob_round_trips() {
        let columns = Columns(vec![
            vec![0.0, 0.5, -1.25],
            vec![1e300, f64::MIN_POSITIVE, 3.0],
        ]);
        let bytes = columns.encode();
        assert_eq!(bytes.len(), 2 * 3 * 8);
        assert_eq!(Columns::decode(2, 3, &bytes), Some(columns));
        assert_eq!(Columns::decode(2, 2, &bytes), None);
        assert_eq!(Columns::decode(3, 0, &[]), Some(Columns(vec![vec![]; 3])));
    }
}
