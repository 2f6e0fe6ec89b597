-- Streams and cancellations across replicas (SPEC 6.7, src/jobs/relay.rs), as
-- postgres/20261219190000_job_frames.sql. On SQLite one process holds the data folder, so
-- every reader reads a job in memory: the table stays empty and the columns unused (the
-- schema is the same on both backends; the notifications are PostgreSQL's alone).
CREATE TABLE job_frames (
    job_id       TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    generation   INTEGER NOT NULL,
    first_sample INTEGER NOT NULL,
    samples      INTEGER NOT NULL,
    data         BLOB NOT NULL,
    PRIMARY KEY (job_id, generation, first_sample)
);

ALTER TABLE jobs ADD COLUMN progress TEXT;
ALTER TABLE jobs ADD COLUMN watched_until INTEGER;
ALTER TABLE jobs ADD COLUMN cancel_requested INTEGER NOT NULL DEFAULT 0;
