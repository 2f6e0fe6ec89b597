-- Jobs and their trajectories (SPEC 5.2, 5.4). Times are milliseconds since the Unix epoch.
CREATE TABLE jobs (
    seq         INTEGER PRIMARY KEY AUTOINCREMENT,
    id          TEXT NOT NULL UNIQUE,
    status      TEXT NOT NULL,
    preset      TEXT,
    created_at  INTEGER NOT NULL,
    started_at  INTEGER,
    finished_at INTEGER,
    -- The resolved spec (SpecInput) as JSON: what a re-run needs, seed included.
    spec        TEXT NOT NULL,
    warnings    TEXT NOT NULL,
    t_end       REAL NOT NULL,
    summary     TEXT,
    statistics  TEXT,
    error       TEXT,
    -- Runs started; a job found `running` at start-up with two attempts is failed.
    attempts    INTEGER NOT NULL DEFAULT 0,
    samples     INTEGER NOT NULL DEFAULT 0,
    last_t      REAL
);

CREATE INDEX jobs_by_status ON jobs (status);

-- One row per finished job: `columns` columns of `samples` little-endian f64 each, column
-- after column, in the order of sim::column_names.
CREATE TABLE trajectories (
    job_id  TEXT PRIMARY KEY REFERENCES jobs (id) ON DELETE CASCADE,
    columns INTEGER NOT NULL,
    samples INTEGER NOT NULL,
    data    BLOB NOT NULL
);
