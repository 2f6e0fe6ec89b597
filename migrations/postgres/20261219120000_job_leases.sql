-- Claims of jobs by replicas (SPEC 6.7). `runner` is the replica that ran (or runs) the
-- job: host and process id. A replica holds a queued or running job under a lease: its
-- `lease_owner` id until `lease_expires` (ms since the Unix epoch), renewed while the
-- replica lives; a lapsed lease lets another replica claim the job. Every claim bumps
-- `lease_generation`, and a replica writes a job only under the generation it claimed, so
-- one whose lease lapsed never writes over a newer claim.
ALTER TABLE jobs ADD COLUMN runner TEXT;
ALTER TABLE jobs ADD COLUMN lease_owner TEXT;
ALTER TABLE jobs ADD COLUMN lease_generation BIGINT NOT NULL DEFAULT 0;
ALTER TABLE jobs ADD COLUMN lease_expires BIGINT;

-- Trajectories are f64 columns, which compress poorly: stored out of line without
-- compression, the store's work for an example1 job (a 520 KB trajectory) fell from about
-- 21 ms to 7 ms (benches/store.rs, loaded 2-core machine).
ALTER TABLE trajectories ALTER COLUMN data SET STORAGE EXTERNAL;
