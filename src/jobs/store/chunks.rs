//! The chunks of studies in the database (SPEC 6.7): created by the replica holding a study
//! job, claimed by any replica under a lease, done with their stored results, deleted once
//! the holder reduced them. The same SQL runs on SQLite and PostgreSQL; PostgreSQL's claim
//! skips rows another replica is claiming at the same moment (`FOR UPDATE SKIP LOCKED`).

use std::collections::BTreeMap;

use sqlx::Row;
use uuid::Uuid;

use super::{Backend, Lease, Store};

/// A chunk claimed for running: items `first..first + count` of job `job`'s plan.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ClaimedChunk {
    pub job: Uuid,
    pub chunk: i64,
    pub first: usize,
    pub count: usize,
    /// The claim's generation: the chunk's result is stored only under it.
    pub generation: i64,
}

/// A chunk that is done, without its result.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DoneChunk {
    pub chunk: i64,
    pub first: usize,
    pub count: usize,
}

impl Store {
    /// Cuts a study's `items` into chunks of `size` for job `id`, unless it has chunks
    /// already (a study taken over from a replica that died, or resumed after a restart,
    /// keeps the chunks that are done). Answers the number of chunks.
    pub async fn create_chunks(&self, id: Uuid, items: usize, size: usize) -> sqlx::Result<i64> {
        let mut transaction = self.pool.begin().await?;
        let existing: i64 =
            sqlx::query_scalar("SELECT COUNT(*) FROM study_chunks WHERE job_id = $1")
                .bind(id.to_string())
                .fetch_one(&mut *transaction)
                .await?;
        if existing > 0 {
            transaction.commit().await?;
            return Ok(existing);
        }
        let size = size.max(1);
        let mut chunk = 0i64;
        let mut first = 0usize;
        while first < items {
            let count = size.min(items - first);
            sqlx::query(
                "INSERT INTO study_chunks (job_id, chunk, first_item, items) \
                 VALUES ($1, $2, $3, $4) ON CONFLICT (job_id, chunk) DO NOTHING",
            )
            .bind(id.to_string())
            .bind(chunk)
            .bind(first as i64)
            .bind(count as i64)
            .execute(&mut *transaction)
            .await?;
            chunk += 1;
            first += count;
        }
        transaction.commit().await?;
        Ok(chunk)
    }

    /// Claims one chunk for `lease`: of job `job` when given (the holder running its own
    /// study), else of any running study (a replica with nothing else to do); a `pending`
    /// chunk, or a `running` one whose lease lapsed, lowest first. Every claim bumps the
    /// chunk's generation.
    pub async fn claim_chunk(
        &self,
        job: Option<Uuid>,
        lease: &Lease,
        now: i64,
    ) -> sqlx::Result<Option<ClaimedChunk>> {
        let lock = match self.backend {
            Backend::Sqlite => "",
            Backend::Postgres => " FOR UPDATE OF c SKIP LOCKED",
        };
        // One statement, one round trip: the chosen row is locked by its subquery.
        let row = sqlx::query(sqlx::AssertSqlSafe(format!(
            "UPDATE study_chunks SET status = 'running', lease_owner = $1, lease_expires = $2, \
             lease_generation = lease_generation + 1 WHERE (job_id, chunk) = (\
             SELECT c.job_id, c.chunk FROM study_chunks c JOIN jobs j ON j.id = c.job_id \
             WHERE j.status = 'running' AND ($3 IS NULL OR c.job_id = $3) \
             AND (c.status = 'pending' OR (c.status = 'running' AND c.lease_expires < $4)) \
             ORDER BY j.seq, c.chunk LIMIT 1{lock}) \
             RETURNING job_id, chunk, first_item, items, lease_generation"
        )))
        .bind(&lease.owner)
        .bind(lease.expires)
        .bind(job.map(|id| id.to_string()))
        .bind(now)
        .fetch_optional(&self.pool)
        .await?;
        let Some(row) = row else {
            return Ok(None);
        };
        let job_id: String = row.try_get("job_id")?;
        Ok(Some(ClaimedChunk {
            job: Uuid::parse_str(&job_id).map_err(|e| sqlx::Error::Decode(e.into()))?,
            chunk: row.try_get("chunk")?,
            first: row.try_get::<i64, _>("first_item")? as usize,
            count: row.try_get::<i64, _>("items")? as usize,
            generation: row.try_get("lease_generation")?,
        }))
    }

    /// Stores a claimed chunk's result by `runner`: false, and nothing written, when the
    /// claim was lost (its lease lapsed and another replica claimed it, or the study ended
    /// and its chunks are gone).
    pub async fn finish_chunk(
        &self,
        claimed: &ClaimedChunk,
        runner: &str,
        result: &[u8],
    ) -> sqlx::Result<bool> {
        let updated = sqlx::query(
            "UPDATE study_chunks SET status = 'done', result = $1, runner = $2, \
             lease_owner = NULL, lease_expires = NULL \
             WHERE job_id = $3 AND chunk = $4 AND lease_generation = $5 AND status = 'running'",
        )
        .bind(result)
        .bind(runner)
        .bind(claimed.job.to_string())
        .bind(claimed.chunk)
        .bind(claimed.generation)
        .execute(&self.pool)
        .await?;
        Ok(updated.rows_affected() == 1)
    }

    /// Gives a claimed chunk back (its run was stopped), so that it is claimed again at once.
    pub async fn release_chunk(&self, claimed: &ClaimedChunk) -> sqlx::Result<()> {
        sqlx::query(
            "UPDATE study_chunks SET status = 'pending', lease_owner = NULL, lease_expires = NULL \
             WHERE job_id = $1 AND chunk = $2 AND lease_generation = $3 AND status = 'running'",
        )
        .bind(claimed.job.to_string())
        .bind(claimed.chunk)
        .bind(claimed.generation)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// True while `claimed` is still this claim's to run: its study runs and nobody
    /// claimed the chunk since.
    pub async fn chunk_held(&self, claimed: &ClaimedChunk) -> sqlx::Result<bool> {
        let held: Option<i64> = sqlx::query_scalar(
            "SELECT c.chunk FROM study_chunks c JOIN jobs j ON j.id = c.job_id \
             WHERE c.job_id = $1 AND c.chunk = $2 AND c.lease_generation = $3 \
             AND c.status = 'running' AND j.status = 'running'",
        )
        .bind(claimed.job.to_string())
        .bind(claimed.chunk)
        .bind(claimed.generation)
        .fetch_optional(&self.pool)
        .await?;
        Ok(held.is_some())
    }

    /// Extends the leases of every chunk `owner` runs to `expires`.
    pub async fn renew_chunk_leases(&self, owner: &str, expires: i64) -> sqlx::Result<u64> {
        let updated = sqlx::query(
            "UPDATE study_chunks SET lease_expires = $1 \
             WHERE lease_owner = $2 AND status = 'running' \
             AND job_id IN (SELECT id FROM jobs WHERE status = 'running')",
        )
        .bind(expires)
        .bind(owner)
        .execute(&self.pool)
        .await?;
        Ok(updated.rows_affected())
    }

    /// Gives back every chunk `owner` runs (a graceful shutdown).
    pub async fn release_chunk_leases(&self, owner: &str) -> sqlx::Result<()> {
        sqlx::query(
            "UPDATE study_chunks SET status = 'pending', lease_owner = NULL, lease_expires = NULL \
             WHERE lease_owner = $1 AND status = 'running'",
        )
        .bind(owner)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// The chunks of job `id` that are done, and the number of chunks it has.
    pub async fn done_chunks(&self, id: Uuid) -> sqlx::Result<(Vec<DoneChunk>, i64)> {
        let rows = sqlx::query(
            "SELECT chunk, first_item, items, status FROM study_chunks WHERE job_id = $1 \
             ORDER BY chunk",
        )
        .bind(id.to_string())
        .fetch_all(&self.pool)
        .await?;
        let total = rows.len() as i64;
        let mut done = Vec::new();
        for row in rows {
            let status: String = row.try_get("status")?;
            if status == "done" {
                done.push(DoneChunk {
                    chunk: row.try_get("chunk")?,
                    first: row.try_get::<i64, _>("first_item")? as usize,
                    count: row.try_get::<i64, _>("items")? as usize,
                });
            }
        }
        Ok((done, total))
    }

    /// The stored result of a done chunk.
    pub async fn chunk_result(&self, id: Uuid, chunk: i64) -> sqlx::Result<Option<Vec<u8>>> {
        sqlx::query_scalar(
            "SELECT result FROM study_chunks WHERE job_id = $1 AND chunk = $2 AND status = 'done'",
        )
        .bind(id.to_string())
        .bind(chunk)
        .fetch_optional(&self.pool)
        .await
        .map(Option::flatten)
    }

    /// How many items each replica ran of job `id`'s done chunks.
    pub async fn chunk_runners(&self, id: Uuid) -> sqlx::Result<BTreeMap<String, u64>> {
        let rows: Vec<(Option<String>, i64)> = sqlx::query_as(
            "SELECT runner, items FROM study_chunks WHERE job_id = $1 AND status = 'done'",
        )
        .bind(id.to_string())
        .fetch_all(&self.pool)
        .await?;
        let mut runners = BTreeMap::new();
        for (runner, items) in rows {
            *runners.entry(runner.unwrap_or_default()).or_insert(0) += items.max(0) as u64;
        }
        Ok(runners)
    }

    /// Records a study's `runners` under the claim of `generation` (fencing, as the end
    /// of a run): false when another replica holds the job now. The chunks go with the
    /// job's end ([`Store::finish_claimed`]).
    pub async fn record_runners(
        &self,
        id: Uuid,
        runners: &BTreeMap<String, u64>,
        generation: Option<i64>,
    ) -> sqlx::Result<bool> {
        let updated = sqlx::query(
            "UPDATE jobs SET runners = $1 WHERE id = $2 \
             AND ($3 IS NULL OR lease_generation = $3)",
        )
        .bind(serde_json::to_string(runners).expect("a map of counts"))
        .bind(id.to_string())
        .bind(generation)
        .execute(&self.pool)
        .await?;
        Ok(updated.rows_affected() == 1)
    }

    /// Puts a chunk whose stored result cannot be read back to run again.
    pub async fn reset_chunk(&self, id: Uuid, chunk: i64) -> sqlx::Result<()> {
        sqlx::query(
            "UPDATE study_chunks SET status = 'pending', result = NULL, lease_owner = NULL, \
             lease_expires = NULL WHERE job_id = $1 AND chunk = $2",
        )
        .bind(id.to_string())
        .bind(chunk)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Gives back every running chunk (SQLite at start-up, where the data folder's lock
    /// says no other process runs one).
    pub async fn release_every_chunk(&self) -> sqlx::Result<()> {
        sqlx::query(
            "UPDATE study_chunks SET status = 'pending', lease_owner = NULL, lease_expires = NULL \
             WHERE status = 'running'",
        )
        .execute(&self.pool)
        .await?;
        Ok(())
    }
}
