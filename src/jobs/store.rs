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

use sqlx::any::{AnyPoolOptions, AnyRow};
use sqlx::AnyPool;
use sqlx::{Connection, Executor, Row};
use uuid::Uuid;

use super::status::JobStatus;
use crate::sim::{Spec, SpecInput, Summary, Warning};
use crate::study::convergence::Convergence;
use crate::study::design::Design;
use crate::study::Statistics;

/// What the store knows about one job. The spec is absent in listings.
#[derive(Debug, Clone, PartialEq)]
pub struct JobRecord {
    pub id: Uuid,
    pub status: JobStatus,
    pub preset: Option<String>,
    /// Milliseconds since the Unix epoch.
    pub created_at: i64,
    pub started_at: Option<i64>,
    pub finished_at: Option<i64>,
    pub spec: Option<std::sync::Arc<SpecInput>>,
    pub warnings: Vec<Warning>,
    pub t_end: f64,
    pub summary: Option<Summary>,
    pub statistics: Option<Statistics>,
    /// The result of a convergence study (SPEC 6.3).
    pub convergence: Option<Convergence>,
    /// The result of a sweep or a tuning run (SPEC 6.5); absent in listings.
    pub design: Option<Design>,
    pub error: Option<String>,
    pub attempts: u32,
    /// Samples computed so far.
    pub samples: u64,
    /// Time of the last computed sample.
    pub last_t: Option<f64>,
    /// Ensemble members done and asked for, for ensemble jobs.
    pub runs: Option<(usize, usize)>,
    /// What kind of ensemble the job is; None for a single run.
    pub ensemble: Option<EnsembleInfo>,
    /// Who submitted it (SPEC 6.6); None without `--auth`.
    pub owner: Option<super::owners::Owner>,
    /// The replica that ran it, or runs it: host and process id (SPEC 6.7).
    pub runner: Option<String>,
    /// For a finished study: how many items (members, or runs) each replica ran.
    pub runners: Option<std::collections::BTreeMap<String, u64>>,
}

/// The kind of an ensemble or comparison job, known from its submission on.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct EnsembleInfo {
    /// Members per variant (1 for a comparison without `ensemble`).
    pub runs: usize,
    /// Variant names in order: `base`, then the `compare` names.
    pub variants: Vec<String>,
}

impl EnsembleInfo {
    /// What kind of ensemble `spec` describes; None for a single run.
    pub fn of(spec: &Spec) -> Option<EnsembleInfo> {
        spec.is_ensemble().then(|| EnsembleInfo {
            runs: spec.member_count(),
            variants: spec.variant_names(),
        })
    }
}

/// A stored trajectory: the columns of `sim::column_names`, one value per sample.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Columns(pub Vec<Vec<f64>>);

impl Columns {
    pub fn samples(&self) -> usize {
        self.0.first().map_or(0, Vec::len)
    }

    /// Column after column, little-endian f64.
    pub fn encode(&self) -> Vec<u8> {
        let mut bytes = Vec::with_capacity(self.0.len() * self.samples() * 8);
        for column in &self.0 {
            for value in column {
                bytes.extend_from_slice(&value.to_le_bytes());
            }
        }
        bytes
    }

    pub fn decode(columns: usize, samples: usize, bytes: &[u8]) -> Option<Columns> {
        if bytes.len() != columns * samples * 8 {
            return None;
        }
        let values: Vec<f64> = bytes
            .chunks_exact(8)
            .map(|chunk| f64::from_le_bytes(chunk.try_into().expect("8 bytes")))
            .collect();
        if samples == 0 {
            return Some(Columns(vec![Vec::new(); columns]));
        }
        Some(Columns(
            values.chunks(samples).map(<[f64]>::to_vec).collect(),
        ))
    }
}

/// How a job ended, as the store records it.
#[derive(Debug, Clone)]
pub struct Finish<'a> {
    pub status: JobStatus,
    pub finished_at: Option<i64>,
    pub summary: Option<&'a Summary>,
    pub statistics: Option<&'a Statistics>,
    pub convergence: Option<&'a Convergence>,
    pub design: Option<&'a Design>,
    pub error: Option<&'a str>,
    pub attempts: u32,
    pub samples: u64,
    pub last_t: Option<f64>,
    /// Stored when present; an interrupted job keeps none, since it will run again.
    pub trajectory: Option<&'a Columns>,
}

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
    pub(super) pool: AnyPool,
    pub(super) backend: Backend,
    /// The SQLite file; None on PostgreSQL.
    pub(super) file: Option<PathBuf>,
}

/// The migrations of each backend, with the same versions.
static SQLITE_MIGRATIONS: sqlx::migrate::Migrator = sqlx::migrate!("./migrations");
static POSTGRES_MIGRATIONS: sqlx::migrate::Migrator = sqlx::migrate!("./migrations/postgres");

fn json_text<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string(value).expect("serialisable")
}

/// Every column but the spec and the statistics.
const LIST_COLUMNS: &str = "id, status, preset, created_at, started_at, finished_at, warnings, \
     t_end, summary, error, attempts, samples, last_t, ensemble, convergence, workspace, owner, \
     runner, runners";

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
        })
    }

    pub fn backend(&self) -> Backend {
        self.backend
    }

    pub async fn close(&self) {
        self.pool.close().await;
    }

    /// Stores a new job, held by `lease` (its first claim, generation 1).
    pub async fn insert(&self, job: &JobRecord, lease: &Lease) -> sqlx::Result<()> {
        let spec = job.spec.as_ref().expect("a new job has its spec");
        sqlx::query(
            "INSERT INTO jobs (id, status, preset, created_at, spec, warnings, t_end, attempts, \
             ensemble, workspace, owner, lease_owner, lease_generation, lease_expires) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, 1, $13)",
        )
        .bind(job.id.to_string())
        .bind(job.status.as_str())
        .bind(job.preset.as_deref())
        .bind(job.created_at)
        .bind(json_text(&**spec))
        .bind(json_text(&job.warnings))
        .bind(job.t_end)
        .bind(job.attempts as i64)
        .bind(job.ensemble.as_ref().map(json_text))
        .bind(job.owner.as_ref().map(|o| o.workspace.as_str()))
        .bind(job.owner.as_ref().map(|o| o.member.as_str()))
        .bind(&lease.owner)
        .bind(lease.expires)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Records the start of a run by `runner` under the claim of `generation`; `attempts`
    /// counts this one. False when the claim was lost (another replica holds the job).
    pub async fn mark_running(
        &self,
        id: Uuid,
        started_at: i64,
        attempts: u32,
        runner: &str,
        generation: i64,
    ) -> sqlx::Result<bool> {
        let updated = sqlx::query(
            "UPDATE jobs SET status = 'running', started_at = $1, attempts = $2, runner = $3 \
             WHERE id = $4 AND lease_generation = $5",
        )
        .bind(started_at)
        .bind(attempts as i64)
        .bind(runner)
        .bind(id.to_string())
        .bind(generation)
        .execute(&self.pool)
        .await?;
        Ok(updated.rows_affected() == 1)
    }

    /// Extends every lease of `owner` to `expires`; answers how many jobs it holds.
    pub async fn renew_leases(&self, owner: &str, expires: i64) -> sqlx::Result<u64> {
        let updated = sqlx::query(
            "UPDATE jobs SET lease_expires = $1 WHERE lease_owner = $2 \
             AND status IN ('queued', 'running', 'interrupted')",
        )
        .bind(expires)
        .bind(owner)
        .execute(&self.pool)
        .await?;
        Ok(updated.rows_affected())
    }

    /// Lets go of every job `owner` holds (a graceful shutdown), so that another replica
    /// claims it at once.
    pub async fn release_leases(&self, owner: &str) -> sqlx::Result<()> {
        sqlx::query(
            "UPDATE jobs SET lease_owner = NULL, lease_expires = NULL WHERE lease_owner = $1",
        )
        .bind(owner)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Claims up to `limit` unfinished jobs, oldest first, for `lease`: on PostgreSQL those
    /// whose lease lapsed (or was released), skipping rows another replica is claiming at
    /// the same moment (`FOR UPDATE SKIP LOCKED`); with `every`, all of them (SQLite at
    /// start-up, where the data folder's lock says no other process holds any). Each
    /// claim bumps the job's generation; the records come with their specs.
    pub async fn claim(
        &self,
        lease: &Lease,
        limit: usize,
        every: bool,
    ) -> sqlx::Result<Vec<(JobRecord, i64)>> {
        let lock = match self.backend {
            Backend::Sqlite => "",
            Backend::Postgres => " FOR UPDATE SKIP LOCKED",
        };
        let mut transaction = self.pool.begin().await?;
        let ids: Vec<String> = sqlx::query_scalar(sqlx::AssertSqlSafe(format!(
            "SELECT id FROM jobs WHERE status IN ('queued', 'running', 'interrupted') \
             AND ($1 OR lease_expires IS NULL OR lease_expires < $2) \
             ORDER BY seq LIMIT $3{lock}"
        )))
        .bind(every)
        .bind(super::now_ms())
        .bind(limit.min(i64::MAX as usize) as i64)
        .fetch_all(&mut *transaction)
        .await?;
        let mut claimed = Vec::with_capacity(ids.len());
        for id in ids {
            let row = sqlx::query(sqlx::AssertSqlSafe(format!(
                "UPDATE jobs SET lease_owner = $1, lease_expires = $2, \
                 lease_generation = lease_generation + 1 WHERE id = $3 \
                 RETURNING {LIST_COLUMNS}, statistics, spec, design, lease_generation"
            )))
            .bind(&lease.owner)
            .bind(lease.expires)
            .bind(&id)
            .fetch_one(&mut *transaction)
            .await?;
            let generation: i64 = row.try_get("lease_generation")?;
            claimed.push((record_or_damaged(&row, true), generation));
        }
        transaction.commit().await?;
        Ok(claimed)
    }

    /// Puts a job back in the queue (after a restart or a failed attempt).
    pub async fn mark_queued(&self, id: Uuid) -> sqlx::Result<()> {
        sqlx::query(
            "UPDATE jobs SET status = 'queued', started_at = NULL, samples = 0, last_t = NULL \
             WHERE id = $1",
        )
        .bind(id.to_string())
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Stores how a job ended, with its trajectory, in one transaction.
    pub async fn finish(&self, id: Uuid, finish: &Finish<'_>) -> sqlx::Result<()> {
        self.finish_claimed(id, finish, None).await.map(|_| ())
    }

    /// As [`Store::finish`], only under the claim of `generation` (when given): false,
    /// and nothing written, when another replica claimed the job since.
    pub async fn finish_claimed(
        &self,
        id: Uuid,
        finish: &Finish<'_>,
        generation: Option<i64>,
    ) -> sqlx::Result<bool> {
        let mut transaction = self.pool.begin().await?;
        let updated = sqlx::query(
            "UPDATE jobs SET status = $1, finished_at = $2, summary = $3, statistics = $4, \
             error = $5, attempts = $6, samples = $7, last_t = $8, convergence = $9, design = $10 \
             WHERE id = $11 AND ($12 IS NULL OR lease_generation = $12)",
        )
        .bind(finish.status.as_str())
        .bind(finish.finished_at)
        .bind(finish.summary.map(json_text))
        .bind(finish.statistics.map(json_text))
        .bind(finish.error)
        .bind(finish.attempts as i64)
        .bind(finish.samples as i64)
        .bind(finish.last_t)
        .bind(finish.convergence.map(json_text))
        .bind(finish.design.map(json_text))
        .bind(id.to_string())
        .bind(generation)
        .execute(&mut *transaction)
        .await?;
        if updated.rows_affected() == 0 {
            return Ok(false);
        }
        if finish.status != JobStatus::Interrupted {
            // A study's chunks were reduced into this end (an interrupted one resumes
            // from them).
            sqlx::query("DELETE FROM study_chunks WHERE job_id = $1")
                .bind(id.to_string())
                .execute(&mut *transaction)
                .await?;
        }
        if let Some(columns) = finish.trajectory {
            sqlx::query(
                "INSERT INTO trajectories (job_id, columns, samples, data) \
                 VALUES ($1, $2, $3, $4) ON CONFLICT (job_id) DO UPDATE SET \
                 columns = excluded.columns, samples = excluded.samples, data = excluded.data",
            )
            .bind(id.to_string())
            .bind(columns.0.len() as i64)
            .bind(columns.samples() as i64)
            .bind(columns.encode())
            .execute(&mut *transaction)
            .await?;
        }
        transaction.commit().await?;
        Ok(true)
    }

    /// One job with its spec.
    pub async fn get(&self, id: Uuid) -> sqlx::Result<Option<JobRecord>> {
        let row = sqlx::query(sqlx::AssertSqlSafe(format!(
            "SELECT {LIST_COLUMNS}, statistics, spec, design FROM jobs WHERE id = $1"
        )))
        .bind(id.to_string())
        .fetch_optional(&self.pool)
        .await?;
        Ok(row.map(|row| record_or_damaged(&row, true)))
    }

    /// A page of jobs, newest first, without their specs nor the bands of their
    /// statistics (SQLite drops them, so they are never parsed here); and the total count.
    pub async fn list(
        &self,
        scope: &super::owners::Scope,
        limit: u32,
        offset: u32,
    ) -> sqlx::Result<(Vec<JobRecord>, u64)> {
        use super::owners::Scope;
        // The scope as two optional filters: workspace, then member.
        let (workspace, member) = match scope {
            Scope::All => (None, None),
            Scope::Workspace(workspace) => (Some(workspace.as_str()), None),
            Scope::Owner(owner) => (Some(owner.workspace.as_str()), Some(owner.member.as_str())),
        };
        const FILTER: &str = "($1 IS NULL OR workspace = $1) AND ($2 IS NULL OR owner = $2)";
        let statistics = self.backend.statistics_without_bands();
        let rows = sqlx::query(sqlx::AssertSqlSafe(format!(
            "SELECT {LIST_COLUMNS}, {statistics} AS statistics FROM jobs \
             WHERE {FILTER} ORDER BY seq DESC LIMIT $3 OFFSET $4"
        )))
        .bind(workspace)
        .bind(member)
        .bind(limit as i64)
        .bind(offset as i64)
        .fetch_all(&self.pool)
        .await?;
        let total: i64 = sqlx::query_scalar(sqlx::AssertSqlSafe(format!(
            "SELECT COUNT(*) FROM jobs WHERE {FILTER}"
        )))
        .bind(workspace)
        .bind(member)
        .fetch_one(&self.pool)
        .await?;
        let jobs = rows
            .iter()
            .map(|row| record_or_damaged(row, false))
            .collect();
        Ok((jobs, total as u64))
    }

    /// Jobs that have not ended (queued, running or interrupted), oldest first, with specs.
    pub async fn unfinished(&self) -> sqlx::Result<Vec<JobRecord>> {
        let rows = sqlx::query(sqlx::AssertSqlSafe(format!(
            "SELECT {LIST_COLUMNS}, statistics, spec, design FROM jobs \
             WHERE status IN ('queued', 'running', 'interrupted') ORDER BY seq"
        )))
        .fetch_all(&self.pool)
        .await?;
        Ok(rows
            .iter()
            .map(|row| record_or_damaged(row, true))
            .collect())
    }

    /// The number of jobs in each status.
    pub async fn count_by_status(&self) -> sqlx::Result<Vec<(String, u64)>> {
        let rows = sqlx::query("SELECT status, COUNT(*) AS count FROM jobs GROUP BY status")
            .fetch_all(&self.pool)
            .await?;
        rows.iter()
            .map(|row| {
                Ok((
                    row.try_get("status")?,
                    row.try_get::<i64, _>("count")? as u64,
                ))
            })
            .collect()
    }

    pub async fn trajectory(&self, id: Uuid) -> sqlx::Result<Option<Columns>> {
        let row = sqlx::query("SELECT columns, samples, data FROM trajectories WHERE job_id = $1")
            .bind(id.to_string())
            .fetch_optional(&self.pool)
            .await?;
        let Some(row) = row else { return Ok(None) };
        let columns: i64 = row.try_get("columns")?;
        let samples: i64 = row.try_get("samples")?;
        let data: Vec<u8> = row.try_get("data")?;
        Columns::decode(columns as usize, samples as usize, &data)
            .map(Some)
            .ok_or_else(|| sqlx::Error::Decode("trajectory blob of the wrong size".into()))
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
    // auto_vacuum comes before journal_mode: it takes effect on a new, empty database.
    let mut pragmas = "PRAGMA auto_vacuum = INCREMENTAL; PRAGMA journal_mode = WAL; \
         PRAGMA synchronous = NORMAL; PRAGMA foreign_keys = ON; PRAGMA busy_timeout = 10000;"
        .to_string();
    if let Some(bytes) = max_bytes {
        // The WAL counts against the limit: a quarter of it (at most 64 MiB) is kept for the
        // WAL, which is checkpointed at half that and truncated back to it afterwards; the
        // rest bounds the database file's pages.
        let wal = (bytes / 4).min(64 << 20);
        pragmas.push_str(&format!(
            " PRAGMA max_page_count = {}; PRAGMA journal_size_limit = {wal}; \
             PRAGMA wal_autocheckpoint = {};",
            ((bytes - wal) / 4096).max(1),
            (wal / 4096 / 2).max(1)
        ));
    }
    let pragmas: std::sync::Arc<str> = pragmas.into();
    let url = format!("sqlite://{path}?mode=rwc");
    // One connection first, with the pragmas: a damaged file fails here at once.
    let mut probe = sqlx::AnyConnection::connect(&url)
        .await
        .map_err(|e| anyhow::anyhow!("opening the database {}: {e}", file.display()))?;
    probe
        .execute(sqlx::AssertSqlSafe(pragmas.to_string()))
        .await
        .map_err(|e| anyhow::anyhow!("opening the database {}: {e}", file.display()))?;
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

fn decode_json<T: serde::de::DeserializeOwned>(text: &str, column: &str) -> sqlx::Result<T> {
    serde_json::from_str(text).map_err(|e| sqlx::Error::ColumnDecode {
        index: column.to_string(),
        source: Box::new(e),
    })
}

/// The prefix of the error of a job whose row does not decode.
pub const DAMAGED: &str = "damaged row: ";

/// A row as a record; a row that does not decode (a JSON column that does not parse, an
/// unknown status) is answered as a `failed` job whose error starts with [`DAMAGED`] and
/// says what is wrong, so that the damage costs that row only.
fn record_or_damaged(row: &AnyRow, with_spec: bool) -> JobRecord {
    record(row, with_spec).unwrap_or_else(|error| {
        let id: String = row.try_get("id").unwrap_or_default();
        tracing::error!(%id, %error, "a damaged row in the database");
        JobRecord {
            id: Uuid::parse_str(&id).unwrap_or_default(),
            status: JobStatus::Failed,
            preset: None,
            created_at: row.try_get("created_at").unwrap_or(0),
            started_at: None,
            finished_at: None,
            spec: None,
            warnings: Vec::new(),
            t_end: row.try_get("t_end").unwrap_or(0.0),
            summary: None,
            statistics: None,
            convergence: None,
            error: Some(format!("{DAMAGED}{error}")),
            attempts: row
                .try_get::<i64, _>("attempts")
                .map_or(0, |a| a.clamp(0, u32::MAX as i64) as u32),
            samples: 0,
            last_t: None,
            runs: None,
            ensemble: None,
            design: None,
            runner: row.try_get("runner").ok().flatten(),
            runners: None,
            // The owner columns are plain text: kept, so that a damaged row stays private.
            owner: match (
                row.try_get::<Option<String>, _>("workspace").ok().flatten(),
                row.try_get::<Option<String>, _>("owner").ok().flatten(),
            ) {
                (Some(workspace), Some(member)) => Some(super::owners::Owner { workspace, member }),
                _ => None,
            },
        }
    })
}

fn record(row: &AnyRow, with_spec: bool) -> sqlx::Result<JobRecord> {
    let id: String = row.try_get("id")?;
    let status: String = row.try_get("status")?;
    let decode_error = |what: String| sqlx::Error::Decode(what.into());
    let summary: Option<String> = row.try_get("summary")?;
    let statistics: Option<String> = row.try_get("statistics")?;
    let warnings: String = row.try_get("warnings")?;
    let spec = if with_spec {
        let text: String = row.try_get("spec")?;
        Some(std::sync::Arc::new(decode_json::<SpecInput>(
            &text, "spec",
        )?))
    } else {
        None
    };
    let statistics: Option<Statistics> = statistics
        .map(|text| decode_json(&text, "statistics"))
        .transpose()?;
    let ensemble: Option<String> = row.try_get("ensemble")?;
    let ensemble: Option<EnsembleInfo> = ensemble
        .map(|text| decode_json(&text, "ensemble"))
        .transpose()?;
    let convergence: Option<String> = row.try_get("convergence")?;
    let convergence: Option<Convergence> = convergence
        .map(|text| decode_json(&text, "convergence"))
        .transpose()?;
    let design: Option<Design> = if with_spec {
        let text: Option<String> = row.try_get("design")?;
        text.map(|text| decode_json(&text, "design")).transpose()?
    } else {
        None
    };
    // Members done: the statistics say over how many members they were taken; a finished
    // convergence study ran every member at every level.
    let runs = match &convergence {
        Some(study) => Some((
            study.members * study.levels.len(),
            study.members * study.levels.len(),
        )),
        None => ensemble.as_ref().map(|ensemble| {
            let done = statistics.as_ref().map_or(0, |s| s.runs);
            (done, ensemble.runs)
        }),
    };
    Ok(JobRecord {
        id: Uuid::parse_str(&id).map_err(|e| decode_error(format!("job id `{id}`: {e}")))?,
        status: JobStatus::parse(&status)
            .ok_or_else(|| decode_error(format!("job status `{status}`")))?,
        preset: row.try_get("preset")?,
        created_at: row.try_get("created_at")?,
        started_at: row.try_get("started_at")?,
        finished_at: row.try_get("finished_at")?,
        spec,
        warnings: decode_json(&warnings, "warnings")?,
        t_end: row.try_get("t_end")?,
        summary: summary
            .map(|text| decode_json(&text, "summary"))
            .transpose()?,
        statistics,
        convergence,
        design,
        error: row.try_get("error")?,
        attempts: row.try_get::<i64, _>("attempts")? as u32,
        samples: row.try_get::<i64, _>("samples")? as u64,
        last_t: row.try_get("last_t")?,
        runs,
        ensemble,
        owner: match (
            row.try_get::<Option<String>, _>("workspace")?,
            row.try_get::<Option<String>, _>("owner")?,
        ) {
            (Some(workspace), Some(member)) => Some(super::owners::Owner { workspace, member }),
            _ => None,
        },
        runner: row.try_get("runner")?,
        runners: row
            .try_get::<Option<String>, _>("runners")?
            .map(|text| decode_json(&text, "runners"))
            .transpose()?,
    })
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
