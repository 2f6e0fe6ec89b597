-- Jobs and their trajectories (SPEC 5.2, 5.4), as ../20261212000000_jobs.sql for SQLite:
-- the same columns, with PostgreSQL's types (BIGINT for every integer, DOUBLE PRECISION
-- for every real, BYTEA for the trajectory). Times are milliseconds since the Unix epoch.
CREATE TABLE jobs (
    seq         BIGSERIAL PRIMARY KEY,
    id          TEXT NOT NULL UNIQUE,
    status      TEXT NOT NULL,
    preset      TEXT,
    created_at  BIGINT NOT NULL,
    started_at  BIGINT,
    finished_at BIGINT,
    -- The resolved spec (SpecInput) as JSON: what a re-run needs, seed included.
    spec        TEXT NOT NULL,
    warnings    TEXT NOT NULL,
    t_end       DOUBLE PRECISION NOT NULL,
    summary     TEXT,
    statistics  TEXT,
    error       TEXT,
    -- Runs started; a job found `running` at start-up with two attempts is failed.
    attempts    BIGINT NOT NULL DEFAULT 0,
    samples     BIGINT NOT NULL DEFAULT 0,
    last_t      DOUBLE PRECISION
);

CREATE INDEX jobs_by_status ON jobs (status);

-- One row per finished job: `columns` columns of `samples` little-endian f64 each, column
-- after column, in the order of sim::column_names.
CREATE TABLE trajectories (
    job_id  TEXT PRIMARY KEY REFERENCES jobs (id) ON DELETE CASCADE,
    columns BIGINT NOT NULL,
    samples BIGINT NOT NULL,
    data    BYTEA NOT NULL
);
