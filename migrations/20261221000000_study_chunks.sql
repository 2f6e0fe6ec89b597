-- Chunks of studies (SPEC 6.7). A study job's items (ensemble members, sweep (point,
-- member) pairs, convergence (member, level) runs) are cut into chunks of consecutive
-- items; the replica that holds the job runs them (on SQLite there is one) and stores each
-- chunk's results in `result` when it is `done`, so that a restart resumes the study from
-- the stored chunks. The results are reduced once every chunk is done, then the chunks are
-- deleted. `runner` is the replica that ran a done chunk.
CREATE TABLE study_chunks (
    job_id           TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    chunk            INTEGER NOT NULL,
    first_item       INTEGER NOT NULL,
    items            INTEGER NOT NULL,
    status           TEXT NOT NULL DEFAULT 'pending',
    lease_owner      TEXT,
    lease_expires    INTEGER,
    lease_generation INTEGER NOT NULL DEFAULT 0,
    runner           TEXT,
    result           BLOB,
    PRIMARY KEY (job_id, chunk)
);

CREATE INDEX study_chunks_open ON study_chunks (status, lease_expires);

-- How many items each replica ran for a finished study: a JSON object, runner -> items.
ALTER TABLE jobs ADD COLUMN runners TEXT;
