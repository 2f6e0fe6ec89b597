//! Leases (SPEC 6.7): a replica's claim on the jobs it runs, renewed while it runs them,
//! released at a graceful shutdown, taken over when it lapses.

use sqlx::Row;

use super::jobs::{record_or_damaged, LIST_COLUMNS};
use super::{Backend, JobRecord, Lease, Store};

impl Store {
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
        .bind(crate::jobs::now_ms())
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
}
