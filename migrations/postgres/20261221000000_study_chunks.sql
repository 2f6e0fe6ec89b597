-- Chunks of studies (SPEC 6.7), as ../20261221000000_study_chunks.sql for SQLite. A study
-- job's items (ensemble members, sweep (point, member) pairs, convergence (member, level)
-- runs) are cut into chunks of consecutive items; any replica claims a `pending` chunk, or
-- a `running` one whose lease lapsed, under a lease like a job's (owner, expiry in ms,
-- generation bumped by every claim), and stores the chunk's results in `result` when it
-- is `done`. The replica holding the job reduces the stored results once every chunk is
-- done, then deletes the chunks. `runner` is the replica that ran a done chunk.
CREATE TABLE study_chunks (
    job_id           TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    chunk            BIGINT NOT NULL,
    first_item       BIGINT NOT NULL,
    items            BIGINT NOT NULL,
    status           TEXT NOT NULL DEFAULT 'pending',
    lease_owner      TEXT,
    lease_expires    BIGINT,
    lease_generation BIGINT NOT NULL DEFAULT 0,
    runner           TEXT,
    result           BYTEA,
    PRIMARY KEY (job_id, chunk)
);

CREATE INDEX study_chunks_open ON study_chunks (status, lease_expires);
ALTER TABLE study_chunks ALTER COLUMN result SET STORAGE EXTERNAL;

-- How many items each replica ran for a finished study: a JSON object, runner -> items.
ALTER TABLE jobs ADD COLUMN runners TEXT;
