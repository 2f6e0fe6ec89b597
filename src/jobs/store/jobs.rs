//! The `jobs` and `trajectories` tables: a job's row from its submission to its end, and
//! the trajectory of a single run. Every JSON column is read and written by
//! [`super::column`].

use sqlx::any::AnyRow;
use sqlx::Row;
use uuid::Uuid;

use super::{column, Columns, EnsembleInfo, Finish, JobRecord, Lease, Store};
use crate::jobs::owners::Owner;
use crate::jobs::status::JobStatus;
use crate::sim::SpecInput;
use crate::study::convergence::Convergence;
use crate::study::design::Design;
use crate::study::Statistics;

fn json_text<T: serde::Serialize>(value: &T) -> String {
    column::text(value)
}

/// Every column but the spec and the statistics.
pub(super) const LIST_COLUMNS: &str =
    "id, status, preset, created_at, started_at, finished_at, warnings, \
     t_end, summary, error, attempts, samples, last_t, ensemble, convergence, workspace, owner, \
     runner, runners";

impl Store {
    /// Stores a new job, held by `lease` (its first claim, generation 1).
    pub async fn insert(&self, job: &JobRecord, lease: &Lease) -> sqlx::Result<()> {
        self.hold_wal().await?;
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

    /// Stores how a job ended, with its trajectory, in one transaction, under the claim of
    /// `generation` (when given): false, and nothing written, when another replica claimed
    /// the job since.
    pub async fn finish_claimed(
        &self,
        id: Uuid,
        finish: &Finish<'_>,
        generation: Option<i64>,
    ) -> sqlx::Result<bool> {
        // Room in the log first (an end is stored even when it cannot be made: it is only
        // refused when the database itself is full).
        let _ = self.hold_wal().await;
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
        if let Some(blob) = finish.trajectory {
            sqlx::query(
                "INSERT INTO trajectories (job_id, columns, samples, data) \
                 VALUES ($1, $2, $3, $4) ON CONFLICT (job_id) DO UPDATE SET \
                 columns = excluded.columns, samples = excluded.samples, data = excluded.data",
            )
            .bind(id.to_string())
            .bind(blob.columns as i64)
            .bind(blob.samples as i64)
            .bind(blob.bytes.as_slice())
            .execute(&mut *transaction)
            .await?;
        }
        transaction.commit().await?;
        // A trajectory is the largest write: the log it leaves is truncated at once (a log
        // that cannot be is left for the next write to report).
        let _ = self.hold_wal().await;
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
        scope: &crate::jobs::owners::Scope,
        limit: u32,
        offset: u32,
    ) -> sqlx::Result<(Vec<JobRecord>, u64)> {
        use crate::jobs::owners::Scope;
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

    /// A page of at most `limit` jobs older than the cursor `before` (None: from the
    /// newest), newest first, as [`Store::list`] has them, and the cursor of the next page
    /// (None after the last). The cursor is the insertion order, so that paging through
    /// while jobs are submitted or deleted shows each job at most once: an export reads
    /// what existed when it began.
    pub async fn page(
        &self,
        scope: &crate::jobs::owners::Scope,
        limit: u32,
        before: Option<i64>,
    ) -> sqlx::Result<(Vec<JobRecord>, Option<i64>)> {
        use crate::jobs::owners::Scope;
        let (workspace, member) = match scope {
            Scope::All => (None, None),
            Scope::Workspace(workspace) => (Some(workspace.as_str()), None),
            Scope::Owner(owner) => (Some(owner.workspace.as_str()), Some(owner.member.as_str())),
        };
        let statistics = self.backend.statistics_without_bands();
        let rows = sqlx::query(sqlx::AssertSqlSafe(format!(
            "SELECT {LIST_COLUMNS}, {statistics} AS statistics, seq FROM jobs \
             WHERE ($1 IS NULL OR workspace = $1) AND ($2 IS NULL OR owner = $2) \
             AND seq < $3 ORDER BY seq DESC LIMIT $4"
        )))
        .bind(workspace)
        .bind(member)
        .bind(before.unwrap_or(i64::MAX))
        .bind(limit.max(1) as i64)
        .fetch_all(&self.pool)
        .await?;
        let next = match rows.last() {
            Some(row) if rows.len() >= limit.max(1) as usize => Some(row.try_get::<i64, _>("seq")?),
            _ => None,
        };
        let jobs = rows
            .iter()
            .map(|row| record_or_damaged(row, false))
            .collect();
        Ok((jobs, next))
    }

    /// The owner of a job: None when there is no such job, Some(None) for a job without
    /// an owner.
    pub async fn owner_of(&self, id: Uuid) -> sqlx::Result<Option<Option<Owner>>> {
        let row: Option<(Option<String>, Option<String>)> =
            sqlx::query_as("SELECT workspace, owner FROM jobs WHERE id = $1")
                .bind(id.to_string())
                .fetch_optional(&self.pool)
                .await?;
        Ok(row.map(|(workspace, member)| match (workspace, member) {
            (Some(workspace), Some(member)) => Some(Owner { workspace, member }),
            _ => None,
        }))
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

fn decode_json<T: serde::de::DeserializeOwned>(text: &str, column: &str) -> sqlx::Result<T> {
    column::decode(text).map_err(|e| sqlx::Error::ColumnDecode {
        index: column.to_string(),
        source: Box::new(e),
    })
}

/// The prefix of the error of a job whose row does not decode.
pub const DAMAGED: &str = "damaged row: ";

/// A row as a record; a row that does not decode (a JSON column that does not parse, an
/// unknown status) is answered as a `failed` job whose error starts with [`DAMAGED`] and
/// says what is wrong, so that the damage costs that row only.
pub(super) fn record_or_damaged(row: &AnyRow, with_spec: bool) -> JobRecord {
    record(row, with_spec).unwrap_or_else(|error| {
        let id: String = row.try_get("id").unwrap_or_default();
        tracing::error!(%id, %error, "a damaged row in the database");
        JobRecord {
            status: JobStatus::Failed,
            error: Some(format!("{DAMAGED}{error}")),
            attempts: row
                .try_get::<i64, _>("attempts")
                .map_or(0, |a| a.clamp(0, u32::MAX as i64) as u32),
            runner: row.try_get("runner").ok().flatten(),
            // The owner columns are plain text: kept, so that a damaged row stays private.
            owner: match (
                row.try_get::<Option<String>, _>("workspace").ok().flatten(),
                row.try_get::<Option<String>, _>("owner").ok().flatten(),
            ) {
                (Some(workspace), Some(member)) => Some(Owner { workspace, member }),
                _ => None,
            },
            ..JobRecord::new(
                Uuid::parse_str(&id).unwrap_or_default(),
                row.try_get("created_at").unwrap_or(0),
                row.try_get("t_end").unwrap_or(0.0),
            )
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
            (Some(workspace), Some(member)) => Some(Owner { workspace, member }),
            _ => None,
        },
        runner: row.try_get("runner")?,
        runners: row
            .try_get::<Option<String>, _>("runners")?
            .map(|text| decode_json(&text, "runners"))
            .transpose()?,
    })
}
