//! A replica's hold on its jobs (SPEC 6.7): what a start recovers, the claim of jobs
//! whose lease lapsed, and the renewal loop (PostgreSQL only).

use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use super::live::LiveJob;
use super::{chunks, store, JobRecord, JobStatus, Jobs};

impl Jobs {
    /// Queues again what a previous process left unfinished: on SQLite every unfinished
    /// job (the data folder's lock says no other process runs one); on PostgreSQL those
    /// whose lease lapsed or was released. Nothing is validated here (a job queued again
    /// holds only its stored spec; its worker validates it once when the run starts), so
    /// that start-up takes no longer with many heavy jobs waiting.
    pub(super) async fn recover(&self) -> anyhow::Result<()> {
        let every = self.inner.store.backend() == store::Backend::Sqlite;
        if every {
            // Chunks a previous process was running are this one's to run again.
            self.inner.store.release_every_chunk().await?;
        }
        let claimed = self
            .inner
            .store
            .claim(&self.inner.lease(), usize::MAX, every)
            .await?;
        let (requeued, failed) = self.adopt(claimed).await?;
        if requeued + failed > 0 {
            tracing::info!(requeued, failed, "recovered unfinished jobs");
        }
        Ok(())
    }

    /// Takes over claimed jobs: a damaged row or one that was running at two attempts
    /// already is failed; the others are queued here. Answers (queued, failed).
    pub(super) async fn adopt(
        &self,
        claimed: Vec<(JobRecord, i64)>,
    ) -> anyhow::Result<(usize, usize)> {
        let (mut requeued, mut failed) = (0, 0);
        for (mut record, generation) in claimed {
            let id = record.id;
            if record.spec.is_none() {
                // A damaged row: it is failed with what is wrong; the others run on.
                let finish = store::Finish::failed(record.error.as_deref(), record.attempts);
                if let Err(error) = self
                    .inner
                    .store
                    .finish_claimed(id, &finish, Some(generation))
                    .await
                {
                    tracing::error!(%id, %error, "marking a damaged job failed");
                }
                failed += 1;
                continue;
            }
            if record.status == JobStatus::Running && record.attempts >= 2 {
                let reason = format!(
                    "the server stopped while this job was running, {} times; not trying again",
                    record.attempts
                );
                tracing::error!(%id, %reason, "marking a recovered job failed");
                let finish = store::Finish::failed(Some(&reason), record.attempts);
                self.inner
                    .store
                    .finish_claimed(id, &finish, Some(generation))
                    .await?;
                failed += 1;
                continue;
            }
            if record.status == JobStatus::Running {
                tracing::warn!(%id, attempts = record.attempts, runner = record.runner.as_deref(),
                    "re-running a job whose run stopped with its server");
            }
            self.inner.store.mark_queued(id).await?;
            record.status = JobStatus::Queued;
            record.started_at = None;
            let job = Arc::new(LiveJob::new(record));
            self.inner.held.hold(&job, generation);
            self.inner.queue.push_unbounded(job);
            requeued += 1;
        }
        Ok((requeued, failed))
    }
}

/// On PostgreSQL, while the service runs: renews this replica's leases every third of a
/// lease, and claims jobs whose lease lapsed (their replica died) or was released (it shut
/// down) while a worker here is free. A database that goes away is retried at each turn;
/// the jobs held here keep running and are stored when it answers again.
pub(super) async fn lease_loop(jobs: Jobs) {
    let inner = &jobs.inner;
    let period = (inner.config.lease / 3).max(Duration::from_millis(100));
    let mut ticker = tokio::time::interval(period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        ticker.tick().await;
        if !inner.accepting.load(Ordering::Acquire) {
            return;
        }
        let lease = inner.lease();
        if let Err(error) = inner.store.renew_leases(&lease.owner, lease.expires).await {
            tracing::warn!(%error, "renewing this replica's leases; trying again");
            continue;
        }
        if let Err(error) = inner
            .store
            .renew_chunk_leases(&lease.owner, lease.expires)
            .await
        {
            tracing::warn!(%error, "renewing this replica's chunk leases; trying again");
        }
        chunks::watch(inner).await;
        let busy = inner.queue.depth() + inner.metrics.running();
        let free = inner.config.workers.max(1).saturating_sub(busy);
        if free == 0 {
            continue;
        }
        match inner.store.claim(&lease, free, false).await {
            Ok(claimed) if claimed.is_empty() => {
                // Nothing of its own to run: help with a study held elsewhere.
                if busy == 0 {
                    if let Err(error) = chunks::help(inner).await {
                        tracing::warn!(%error, "claiming a chunk of a study; trying again");
                    }
                }
            }
            Ok(claimed) => match jobs.adopt(claimed).await {
                Ok((queued, failed)) => {
                    tracing::info!(queued, failed, "claimed jobs whose lease lapsed")
                }
                Err(error) => tracing::warn!(%error, "taking over claimed jobs"),
            },
            Err(error) => tracing::warn!(%error, "claiming jobs; trying again"),
        }
    }
}
