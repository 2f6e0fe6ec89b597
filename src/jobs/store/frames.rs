//! The tables and columns by which replicas on one PostgreSQL database follow each other's
//! runs (SPEC 6.7): `job_frames` (a run's samples in rows), and the `progress`,
//! `watched_until` and `cancel_requested` columns of `jobs`.

use sqlx::Row;
use uuid::Uuid;

use super::Store;

/// What a mirror reads of a job's row that runs elsewhere.
#[derive(Debug, Clone)]
pub struct MirrorRow {
    pub status: String,
    pub started_at: Option<i64>,
    pub attempts: i64,
    pub runner: Option<String>,
    /// The run's progress as its replica last wrote it (JSON).
    pub progress: Option<String>,
}

/// A row of `job_frames`: `samples` samples from `first_sample`, little-endian f64 columns.
#[derive(Debug, Clone)]
pub struct Frame {
    pub first_sample: usize,
    pub samples: usize,
    pub data: Vec<u8>,
}

impl Store {
    /// True once the store closed (a shutdown).
    pub fn is_closed(&self) -> bool {
        self.pool.is_closed()
    }

    /// The status of a job; None when there is no such job.
    pub async fn status_of(&self, id: Uuid) -> sqlx::Result<Option<String>> {
        sqlx::query_scalar("SELECT status FROM jobs WHERE id = $1")
            .bind(id.to_string())
            .fetch_optional(&self.pool)
            .await
    }

    /// What a mirror follows of a job's row; None when the row is gone.
    pub async fn mirror_row(&self, id: Uuid) -> sqlx::Result<Option<MirrorRow>> {
        let row = sqlx::query(
            "SELECT status, started_at, attempts, runner, progress FROM jobs WHERE id = $1",
        )
        .bind(id.to_string())
        .fetch_optional(&self.pool)
        .await?;
        row.map(|row| {
            Ok(MirrorRow {
                status: row.try_get("status")?,
                started_at: row.try_get("started_at")?,
                attempts: row.try_get("attempts")?,
                runner: row.try_get("runner")?,
                progress: row.try_get("progress")?,
            })
        })
        .transpose()
    }

    /// Marks a job watched from another replica until `until` (ms since the epoch).
    pub async fn watch(&self, id: Uuid, until: i64) -> sqlx::Result<()> {
        sqlx::query("UPDATE jobs SET watched_until = $1 WHERE id = $2")
            .bind(until)
            .bind(id.to_string())
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    /// Until when a job is watched from another replica, if it ever was.
    pub async fn watched_until(&self, id: Uuid) -> sqlx::Result<Option<i64>> {
        let until: Option<Option<i64>> =
            sqlx::query_scalar("SELECT watched_until FROM jobs WHERE id = $1")
                .bind(id.to_string())
                .fetch_optional(&self.pool)
                .await?;
        Ok(until.flatten())
    }

    /// The frames of a job that go on past sample `cursor`, in order of their first
    /// sample, the newest claim's first where runs overlap.
    pub async fn frames_after(&self, id: Uuid, cursor: usize) -> sqlx::Result<Vec<Frame>> {
        let rows = sqlx::query(
            "SELECT first_sample, samples, data FROM job_frames \
             WHERE job_id = $1 AND first_sample + samples > $2 \
             ORDER BY first_sample, generation DESC",
        )
        .bind(id.to_string())
        .bind(cursor as i64)
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|row| {
                Ok(Frame {
                    first_sample: row.try_get::<i64, _>("first_sample")?.max(0) as usize,
                    samples: row.try_get::<i64, _>("samples")?.max(0) as usize,
                    data: row.try_get("data")?,
                })
            })
            .collect()
    }

    /// Stores a frame of the run of claim `generation` (once: a frame written again is
    /// the same).
    pub async fn insert_frame(
        &self,
        id: Uuid,
        generation: i64,
        first_sample: usize,
        samples: usize,
        data: Vec<u8>,
    ) -> sqlx::Result<()> {
        sqlx::query(
            "INSERT INTO job_frames (job_id, generation, first_sample, samples, data) \
             VALUES ($1, $2, $3, $4, $5) ON CONFLICT DO NOTHING",
        )
        .bind(id.to_string())
        .bind(generation)
        .bind(first_sample as i64)
        .bind(samples as i64)
        .bind(data)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Deletes the frames of a job's runs of claims before `generation` (`through`: up
    /// to and including it).
    pub async fn delete_frames(
        &self,
        id: Uuid,
        generation: i64,
        through: bool,
    ) -> sqlx::Result<()> {
        let query = if through {
            "DELETE FROM job_frames WHERE job_id = $1 AND generation <= $2"
        } else {
            "DELETE FROM job_frames WHERE job_id = $1 AND generation < $2"
        };
        sqlx::query(query)
            .bind(id.to_string())
            .bind(generation)
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    /// Writes a run's progress (JSON) under the claim of `generation`.
    pub async fn set_progress(
        &self,
        id: Uuid,
        generation: i64,
        progress: &str,
    ) -> sqlx::Result<()> {
        sqlx::query("UPDATE jobs SET progress = $1 WHERE id = $2 AND lease_generation = $3")
            .bind(progress)
            .bind(id.to_string())
            .bind(generation)
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    /// Asks the replica that holds an unfinished job to cancel it, and notifies
    /// `channel`; false when the job has ended (or is gone).
    pub async fn request_cancel(&self, id: Uuid, channel: &str) -> sqlx::Result<bool> {
        let asked = sqlx::query(
            "UPDATE jobs SET cancel_requested = 1 WHERE id = $1 \
             AND status IN ('queued', 'running', 'interrupted')",
        )
        .bind(id.to_string())
        .execute(&self.pool)
        .await?;
        if asked.rows_affected() == 0 {
            return Ok(false);
        }
        sqlx::query("SELECT pg_notify($1, $2)")
            .bind(channel)
            .bind(id.to_string())
            .execute(&self.pool)
            .await?;
        Ok(true)
    }

    /// Ends an unfinished job `cancelled` at `now` when nobody holds it (its lease lapsed
    /// or was released). A replica claiming it at the same moment holds the row locked;
    /// this update then finds the new lease and leaves the job to it.
    pub async fn cancel_unheld(&self, id: Uuid, now: i64) -> sqlx::Result<()> {
        sqlx::query(
            "UPDATE jobs SET status = 'cancelled', finished_at = $1, \
             lease_generation = lease_generation + 1, lease_owner = NULL, lease_expires = NULL \
             WHERE id = $2 AND status IN ('queued', 'running', 'interrupted') \
             AND (lease_expires IS NULL OR lease_expires < $1)",
        )
        .bind(now)
        .bind(id.to_string())
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// The unfinished jobs held by `owner` whose cancellation was asked elsewhere.
    pub async fn cancel_requests(&self, owner: &str) -> sqlx::Result<Vec<Uuid>> {
        let ids: Vec<String> = sqlx::query_scalar(
            "SELECT id FROM jobs WHERE cancel_requested = 1 \
             AND status IN ('queued', 'running', 'interrupted') AND lease_owner = $1",
        )
        .bind(owner)
        .fetch_all(&self.pool)
        .await?;
        Ok(ids
            .iter()
            .filter_map(|id| Uuid::parse_str(id).ok())
            .collect())
    }
}
